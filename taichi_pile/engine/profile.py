"""Where a time step spends its time: each phase of Simulation._step run as its own kernel,
synchronised and timed. For benchmarks and `taichi-pile bench`, not for production runs:
a launch and a synchronisation per phase cost some 20-100 us, which is small against a dense
step of 1e4 discs and more, but dominates a step of a few hundred discs.
"""

import time

import taichi as ti

from .lanes import cut_in_two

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
        phases = dict(zip(PHASES, (sim._phase_predict, sim._phase_rebuild, sim._phase_forces, sim._phase_correct)))
        sim.table.record[None] = int(steps == 0)
        # the untimed step runs every phase, so that all compile here (a build with no
        # request runs loops of no trips)
        walls = sim._kernel_walls()
        two = self.serial and cut_in_two(sim.n_discs)  # which serial kernel advance() runs
        for name, phase in phases.items():
            self._kernel_phase(phase, walls, name != "correct", two)
        self._kernel_flip()
        sim._steps += 1
        seconds = dict.fromkeys(PHASES, 0.0)
        builds = sim.neighbour_builds
        ti.sync()
        for k in range(int(steps)):
            sim.table.record[None] = int(k + 1 == steps)  # as in advance(): the last step's forces
            for name, phase in phases.items():
                t0 = time.perf_counter()
                if self._runs(name):
                    self._kernel_phase(phase, walls, name != "correct", two)
                if name == "correct":
                    self._kernel_flip()
                ti.sync()
                seconds[name] += time.perf_counter() - t0
        sim._steps += int(steps)
        sim._check()
        return {"steps": int(steps), "seconds": seconds, "rebuilds": sim.neighbour_builds - builds}

    def _runs(self, name: str) -> bool:
        """Whether the phase runs now: as in advance(), the parallel mode launches the build
        only when the predictor requested one (the serial kernel's build loops then have no
        trips)."""
        return name != "rebuild" or self.serial or bool(self.sim.grid.rebuild_requested[None])

    @ti.kernel
    def _kernel_phase(self, phase: ti.template(), walls: ti.template(), meets_walls: ti.template(),
                      two: ti.template()):
        """One phase; meets_walls: it takes the walls (every phase but the corrector); two: the
        world is cut in two lanes (Simulation._phase_predict)."""
        n = self.sim.discs.n[None]
        if ti.static(self.serial):  # as inside the many-steps kernel: every loop serial
            ti.loop_config(serialize=True)
            for _ in range(1):
                self._run_phase(phase, n, walls, meets_walls, two)
        else:
            self._run_phase(phase, n, walls, meets_walls, two)

    @ti.func
    def _run_phase(self, phase: ti.template(), n, walls: ti.template(), meets_walls: ti.template(),
                   two: ti.template()):
        if ti.static(meets_walls):
            phase(n, walls, two)
        else:
            phase(n, two)

    @ti.kernel
    def _kernel_flip(self):
        self.sim.table.parity[None] = 1 - self.sim.table.parity[None]
        self.sim._clock[None] += 1  # as at the end of Simulation._step
