"""The paper's experiment (MODEL.md section 7): discs dropped one by one until a pile forms.

deposit() drives a Simulation from event to event, every event counted in time steps (no float
drift), the way HOOMD's writers run on triggers: a release of the next disc, a snapshot written
to the run directory, a settling check. Between events the engine runs without Python work.
The run directory (io/rundir.py) is marked complete only after the final state and
summary.json are written.
"""

from __future__ import annotations

import math
import platform
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import Config
from ..io.rundir import Run, RunWriter
from ..io.snapshot import RunError
from ..progress import ProgressBar

# The time a disc takes to fall from the drop point and come to rest, for the ETA only.
_FALL_TIME_GUESS = 1.0
# While the drop point is occupied (release = "interval"), try again after this many steps.
_BLOCKED_RETRY = 20


def release_plan(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """The diameters and horizontal offsets of the discs in drop order (seeded)."""
    dep = cfg.deposition
    # one stream each, so that disc k does not depend on how many discs follow it
    sizes, jitter = (np.random.default_rng([cfg.seed, k]) for k in (0, 1))
    diameters = np.asarray(dep.diameters.sample(dep.n_discs, sizes), dtype=float)
    offsets = jitter.uniform(-dep.jitter, dep.jitter, size=dep.n_discs)
    return diameters, offsets


def steps_of(seconds: float, dt: float) -> int:
    """A period in whole time steps (at least one)."""
    return max(1, int(round(seconds / dt)))


@dataclass(frozen=True)
class Periodic:
    """A trigger that fires on every step divisible by `period`."""

    period: int

    def fires(self, step: int) -> bool:
        return step % self.period == 0

    def next_after(self, step: int) -> int:
        return (step // self.period + 1) * self.period


def deposit(cfg: Config | None = None, out: str | Path = "runs/deposition", progress: bool = True,
            simulation=None) -> Run:
    """Run the deposition of cfg and return the Run written to `out`.

    out must not hold a run already. progress: a progress bar on stderr (simulated time, discs
    released, steps/s, ETA). simulation: an empty Simulation to run in instead of a new one
    (its kernels are compiled already: `sim.reset(cfg)` between runs of one process).
    The returned Run is the same object tp.load_run(out) gives.
    """
    from ..engine.simulation import Simulation

    cfg = cfg if cfg is not None else Config()
    sim = simulation if simulation is not None else Simulation(cfg)
    if sim.n_discs or sim.capacity < cfg.deposition.n_discs or sim.cfg != cfg:
        raise RunError("simulation: must be empty, hold n_discs discs and run this cfg "
                       "(pass simulation.reset(cfg))")
    writer = RunWriter(out, manifest=_manifest(cfg, sim))
    _Deposition(cfg, sim, writer, progress).run()
    return Run(out)


class _Deposition:
    """The state of one deposition between events: what has been released and when, whether
    the drop point is blocked, and when the final settling must end."""

    def __init__(self, cfg: Config, sim, writer: RunWriter, progress: bool):
        self.cfg, self.sim, self.writer = cfg, sim, writer
        dep, dt = cfg.deposition, cfg.dt
        self.dep = dep
        self.diameters, self.offsets = release_plan(cfg)
        self.snapshots = Periodic(steps_of(cfg.output.snapshot_every, dt))
        self.checks = Periodic(steps_of(dep.settle_check, dt))
        self.interval = steps_of(dep.interval, dt)
        self.max_wait = steps_of(dep.max_wait, dt)
        self.final_cap = int(round(dep.final_settle_max / dt))
        self.released = 0
        self.last_release = 0
        self.blocked_since: int | None = None  # step since which the drop point is occupied
        self.stopped_early: str | None = None
        self.settled = False
        self.disc_steps = 0
        self.by_time = dep.release == "interval"  # progress in simulated time, else in discs
        total = (dep.n_discs - 1) * dep.interval + _FALL_TIME_GUESS if self.by_time else dep.n_discs
        self.bar = ProgressBar(total, label="deposition", enabled=progress)

    # ---- the loop --------------------------------------------------------------------------
    def run(self) -> None:
        sim = self.sim
        wall0 = time.perf_counter()
        end_step = None
        while True:
            step = sim.step_count
            if self._releasing() and self._release_due(step):
                self._release()
            all_out = not self._releasing()
            if self.snapshots.fires(step):
                self.writer.add_frame(sim.snapshot())
            if all_out:
                end_step = step + self.final_cap if end_step is None else end_step
                if self.checks.fires(step) and step > self.last_release and self._is_settled():
                    self.settled = True
                    break
                if step >= end_step:
                    break
            target = self._next_event(step, all_out)
            n_before = sim.n_discs
            sim.advance(target - step)
            self.disc_steps += n_before * (target - step)
            self._progress(time.perf_counter() - wall0)
        wall = time.perf_counter() - wall0
        self.bar.close(self._status())
        final = sim.snapshot()
        if self.writer.last_frame_time != final.time:  # the last frame is the final state
            self.writer.add_frame(final)
        self.writer.finish(final, self._summary(final, wall))

    def _releasing(self) -> bool:
        return self.released < self.dep.n_discs and self.stopped_early is None

    def _release_due(self, step: int) -> bool:
        if self.by_time:
            return self.blocked_since is not None or step >= self.released * self.interval
        # release = "settled": a blocked drop point is retried on the same test, never sooner
        return self.released == 0 or (
            self.checks.fires(step) and (step - self.last_release >= self.max_wait or self._is_settled()))

    def _next_event(self, step: int, all_out: bool) -> int:
        """The next step at which something happens: a snapshot, a check, a release."""
        targets = [self.snapshots.next_after(step), self.checks.next_after(step)]
        if not all_out and self.by_time:
            retry = self.blocked_since is not None
            targets.append(step + _BLOCKED_RETRY if retry else self.released * self.interval)
        return min(t for t in targets if t > step)

    # ---- events ----------------------------------------------------------------------------
    def _release(self) -> None:
        """Release the next disc if the drop point is clear; else note since when it is blocked."""
        sim, k = self.sim, self.released
        x0, h0 = self.dep.drop_point
        r = self.diameters[k] / 2
        where = (x0 + self.offsets[k], h0)
        blocker = sim.overlapping_disc(where, r)
        if blocker >= 0:  # the previous disc has not fallen clear yet, or the pile is this high
            if self.blocked_since is None:
                self.blocked_since = sim.step_count
            if sim.step_count - self.blocked_since >= self.max_wait:
                self.stopped_early = (f"disc {k} could not be released: disc {blocker} has "
                                      f"occupied the drop point for {self.dep.max_wait} s (the pile "
                                      f"reached h0 = {h0} m); raise deposition.drop_point")
                warnings.warn(self.stopped_early, RuntimeWarning, stacklevel=4)
            return
        self.blocked_since = None
        sim.add_disc(position=where, radius=r)
        self.released += 1
        self.last_release = sim.step_count

    def _is_settled(self) -> bool:
        """MODEL.md section 7: every disc at rest, none in flight (each has a contact) and the
        kinetic energy of each below deposition.settle_energy; not a mean over the discs."""
        sim = self.sim
        return sim.n_discs > 0 and bool(sim.all_at_rest(self.dep.settle_energy))

    # ---- reporting -------------------------------------------------------------------------
    def _status(self) -> str:
        return f"t = {self.sim.time:7.2f} s  discs {self.released}/{self.dep.n_discs}"

    def _progress(self, wall: float) -> None:
        rate = self.sim.step_count / wall if wall > 0 else 0.0
        done = self.sim.time if self.by_time else self.released
        self.bar.update(done, f"{self._status()}  {rate:,.0f} steps/s")

    def _summary(self, final, wall: float) -> dict:
        from ..analysis import discs_apart_from_pile

        sim = self.sim
        return {
            "n_discs": final.n_discs,
            "simulated_time": sim.time,
            "steps": sim.step_count,
            "wall_time_s": wall,
            "disc_steps": self.disc_steps,
            "disc_steps_per_s": self.disc_steps / wall if wall > 0 else math.nan,
            "steps_per_s": sim.step_count / wall if wall > 0 else math.nan,
            "settled": self.settled,
            "final_kinetic_energy": final.kinetic_energy(),
            "max_overlap_m": sim.max_overlap,
            "max_overlap_ratio": sim.max_overlap_ratio,
            "max_stability_index": sim.max_stability_index,
            "discs_apart_from_pile": discs_apart_from_pile(final),
            "neighbour_builds": sim.neighbour_builds,
            "kernel_mode": sim.kernel_mode,
            "frames": self.writer.frame_count,
            "stopped_early": self.stopped_early,
        }


def _manifest(cfg: Config, sim) -> dict:
    """What a run directory records about how it was made."""
    import taichi as ti

    from .. import __version__
    from ..engine import runtime

    return {
        "config": cfg.to_dict(),
        "versions": {"taichi_pile": __version__, "taichi": ".".join(map(str, ti.__version__)),
                     "numpy": np.__version__, "python": platform.python_version()},
        "arch": runtime.current_arch(),
        "precision": runtime.precision(),
        "kernel_mode": sim.kernel_mode,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
