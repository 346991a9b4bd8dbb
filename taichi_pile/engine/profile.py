"""Where a time step spends its time: each phase of Stepper.step_phases() (the phases
advance() runs, in its order) run as its own kernel, synchronised and timed. For benchmarks and
`taichi-pile bench`, not for production runs: a launch and a synchronisation per phase cost
some 20-100 us, which is small against a dense step of 1e4 discs and more, but dominates a
step of a few hundred discs.
"""

import time

import taichi as ti

from .lanes import cut_in_two


@ti.data_oriented
class PhaseProfiler:
    """Steps a world phase by phase; its kernels run the Stepper's own phase funcs,
    serialised in serial mode as inside the many-steps kernel."""

    def __init__(self, stepper):
        self.stepper = stepper
        self.serial = stepper.kernel_mode == "serial"

    def run(self, steps: int) -> dict:
        """Advance 1 + `steps` steps: one untimed (the kernels compile at their first call),
        then `steps` timed; seconds per phase, and the neighbour rebuilds among them. The state
        is left corrected, as advance() leaves it."""
        st = self.stepper
        phases = st.step_phases()
        walls = st.kernel_walls()
        two = self.serial and cut_in_two(st.n_discs)  # which serial kernel advance() runs
        if not self.serial:  # the parallel mode predicts before its first step (advance)
            self._kernel_phase(st.phase_predict, walls, two)
        st.table.record[None] = int(steps == 0)
        # the untimed step runs every phase, so that all compile here (a build with no
        # request runs loops of no trips)
        self._step(phases, walls, two, last=steps == 0)
        seconds = {name: 0.0 for name, _ in phases}
        builds = int(st.grid.builds[None])
        ti.sync()
        for k in range(int(steps)):
            st.table.record[None] = int(k + 1 == steps)  # as in advance(): the last step's forces
            self._step(phases, walls, two, last=k + 1 == steps, seconds=seconds)
        st.steps += 1 + int(steps)
        st.check()
        return {"steps": int(steps), "seconds": seconds, "rebuilds": int(st.grid.builds[None]) - builds}

    def _step(self, phases, walls, two, last: bool, seconds: dict | None = None) -> None:
        """One step, phase by phase, each timed into `seconds` (if given). The parallel mode's
        last step corrects without predicting, as advance()'s last step does."""
        for k, (name, phase) in enumerate(phases):
            t0 = time.perf_counter()
            if name == "correct+predict" and last:
                phase = self.stepper.phase_correct
            if self._runs(name):
                self._kernel_phase(phase, walls, two)
            if k + 1 == len(phases):  # the step's end
                self._kernel_flip()
            if seconds is not None:
                ti.sync()
                seconds[name] += time.perf_counter() - t0

    def _runs(self, name: str) -> bool:
        """Whether the phase runs now: as in advance(), the parallel mode launches the build
        only when the predictor requested one (the serial kernel's build loops then have no
        trips)."""
        return name != "rebuild" or self.serial or bool(self.stepper.grid.rebuild_requested[None])

    @ti.kernel
    def _kernel_phase(self, phase: ti.template(), walls: ti.template(), two: ti.template()):
        """One phase; two: the world is cut in two lanes (Stepper.phase_predict)."""
        n = self.stepper.discs.n[None]
        if ti.static(self.serial):  # as inside the many-steps kernel: every loop serial
            ti.loop_config(serialize=True)
            for _ in range(1):
                phase(n, walls, two)
        else:
            phase(n, walls, two)

    @ti.kernel
    def _kernel_flip(self):
        self.stepper.table.parity[None] = 1 - self.stepper.table.parity[None]
        self.stepper.clock[None] += 1  # as at the end of Stepper._step
