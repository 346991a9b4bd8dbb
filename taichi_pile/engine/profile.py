"""Where a time step spends its time: each phase of Simulation._step run as its own kernel,
synchronised and timed. For benchmarks and `taichi-pile bench`, not for production runs:
a launch and a synchronisation per phase cost some 20-100 us, which is small against a dense
step of 1e4 discs and more, but dominates a step of a few hundred discs.
"""

import time

import taichi as ti

PHASES = ("predict", "rebuild", "forces", "correct")


@ti.data_oriented
class PhaseProfiler:
    """Steps a Simulation phase by phase; its kernels run the Simulation's own phase funcs,
    serialised in serial mode as inside the many-steps kernel."""

    def __init__(self, sim):
        self.sim = sim
        self.serial = sim.kernel_mode == "serial"

    def run(self, steps: int) -> dict:
        """Advance 1 + `steps` steps: one untimed (the kernels compile at their first call),
        then `steps` timed; seconds per phase, and the neighbour rebuilds among them."""
        sim = self.sim
        kernels = dict(zip(PHASES, (self._predict, self._rebuild, self._forces, self._correct)))
        for kernel in kernels.values():
            kernel()
        sim._steps += 1
        seconds = dict.fromkeys(PHASES, 0.0)
        builds = sim.neighbour_builds
        ti.sync()
        for _ in range(int(steps)):
            for name, kernel in kernels.items():
                t0 = time.perf_counter()
                kernel()
                ti.sync()
                seconds[name] += time.perf_counter() - t0
        sim._steps += int(steps)
        sim._check()
        return {"steps": int(steps), "seconds": seconds, "rebuilds": sim.neighbour_builds - builds}

    @ti.kernel
    def _predict(self):
        n = self.sim.discs.n[None]
        if ti.static(self.serial):
            ti.loop_config(serialize=True)
            for _ in range(1):
                self.sim._phase_predict(n)
        else:
            self.sim._phase_predict(n)

    @ti.kernel
    def _rebuild(self):
        n = self.sim.discs.n[None]
        if ti.static(self.serial):
            ti.loop_config(serialize=True)
            for _ in range(1):
                self.sim.grid.build(n, self.sim.discs)
        else:
            self.sim.grid.build(n, self.sim.discs)

    @ti.kernel
    def _forces(self):
        n = self.sim.discs.n[None]
        if ti.static(self.serial):
            ti.loop_config(serialize=True)
            for _ in range(1):
                self.sim._phase_forces(n)
        else:
            self.sim._phase_forces(n)

    @ti.kernel
    def _correct(self):
        n = self.sim.discs.n[None]
        if ti.static(self.serial):
            ti.loop_config(serialize=True)
            for _ in range(1):
                self.sim._phase_correct(n)
        else:
            self.sim._phase_correct(n)
        self.sim.table.parity[None] = 1 - self.sim.table.parity[None]
