"""The paper's experiment (docs/MODEL.md section 7): discs dropped one by one until a pile forms.

deposit() drives a Simulation from event to event, every event counted in time steps (no float
drift), the way HOOMD's writers run on triggers: a release of the next disc, a snapshot written
to the run directory, a settling check. Between events the engine runs without Python work.
The run directory (io/rundir.py) is marked complete only after the final state and
summary.json are written.

Checkpoints: every `output.checkpoint_every` seconds of wall time, and when the process gets
SIGINT or SIGTERM, the run writes `checkpoint.npz` into its directory: the Simulation's exact
state (engine/checkpoint.py) with the deposition's own state and the run writer's manifest
as extra arrays. It is taken at an event boundary, before the events of that step, so
deposit(cfg, out=..., resume=True) goes on from it exactly: with the serial kernel a run
killed at any moment and resumed ends with the same frames, manifest and final.npz as a run
never interrupted. The checkpoint is removed once the run is complete.

Time series: each frame's row of timeseries.csv (analysis/timeseries.py) is computed from the
arrays handed over, by whoever writes the frame (the helper process, when there is one).

Frames: the loop reads each snapshot back from the engine and hands its arrays to a helper
process that compresses and writes the file (io/frame_writer.py; on a machine with one CPU
the loop writes them itself), so the next stretch of stepping runs meanwhile. A checkpoint
waits until every frame handed over is on disk. The profile's frames_s is the loop's time on
frames: reading back, handing over, and waiting when the helper is behind.
"""

from __future__ import annotations

import json
import math
import platform
import signal
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..analysis.timeseries import FILE as TIMESERIES, TimeseriesRecorder
from ..config import Config
from ..io.rundir import Run, RunWriter
from ..io.snapshot import RunError
from .. import processes
from ..progress import ProgressBar

# The time a disc takes to fall from the drop point and come to rest, for the ETA only.
_FALL_TIME_GUESS = 1.0
# While the drop point is occupied (release = "interval"), try again after this many steps.
_BLOCKED_RETRY = 20
# The latest checkpoint of a run, in its directory.
CHECKPOINT = "checkpoint.npz"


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
            simulation=None, resume: bool = False, start_from: str | Path | None = None,
            overwrite: bool = False) -> Run:
    """Run the deposition of cfg and return the Run written to `out`.

    out must not hold a run already. progress: a progress bar on stderr (simulated time, discs
    released, steps/s, ETA). simulation: an empty Simulation to run in instead of a new one
    (its kernels are compiled already: `sim.reset(cfg)` between runs of one process).
    The returned Run is the same object tp.load_run(out) gives.
    resume: go on with the interrupted run in `out` from its latest checkpoint (cfg may be
    None, else it must be the run's configuration; `simulation` is not used).
    start_from: a complete run directory whose final pile (float64, with its contact
    records) is the start of this run: cfg's discs are dropped onto it, their ids and drop
    order following the pile's (a layered deposit: fine onto coarse, one material onto
    another); the frames and the analysis of the new run show both layers.
    overwrite: replace a run that `out` holds already (only a run directory, one with a
    manifest.json, is removed; any other non-empty directory is refused).
    """
    from ..engine.simulation import Simulation

    if resume:
        if overwrite:
            raise RunError("overwrite: cannot be combined with resume (a resumed run goes on in its directory)")
        return _resume(cfg, Path(out), progress)
    if overwrite:
        _remove_run(Path(out), start_from)
    cfg = cfg if cfg is not None else Config()
    if start_from is not None:
        if simulation is not None:
            raise RunError("simulation: cannot be given with start_from (the world holds the old pile)")
        pile = Run(start_from).final  # a missing or incomplete run raises, naming it
        if len(cfg.glued_discs[1]):  # they would come first and shift the pile's ids and records
            raise RunError("start_from: cannot be combined with a rough bed (container.rough = true); "
                           "the pile of the first run keeps its own glued discs")
        sim = Simulation(cfg, capacity=pile.n_discs + cfg.deposition.n_discs)
        sim.add_discs(pile.position, pile.radius, velocities=pile.velocity, masses=pile.mass,
                      omegas=pile.omega if cfg.rotation else None, angles=pile.angle, frozen=pile.frozen)
        sim.restore_contacts(pile.contacts)
    else:
        sim = simulation if simulation is not None else Simulation(cfg)
        glued = len(cfg.glued_discs[1])  # the rough bed's discs, which the world starts with
        if sim.n_discs != glued or sim.capacity < glued + cfg.deposition.n_discs or sim.cfg != cfg:
            raise RunError("simulation: must be empty, hold n_discs discs and run this cfg "
                           "(pass simulation.reset(cfg))")
    manifest = _manifest(cfg, sim)
    if start_from is not None:
        manifest["start_from"] = {"run": str(start_from), "discs": int(pile.n_discs)}
    recorder = TimeseriesRecorder(Path(out) / TIMESERIES, cfg.gravity)
    with RunWriter(out, manifest=manifest, background=background_frames(), frame_hook=recorder) as writer:
        _Deposition(cfg, sim, writer, progress).run()
    return _checked(Run(out))


class DropPointBlocked(RunError):
    """The pile (or a tower of discs) reached the drop point before every disc was released."""


def _checked(run: Run) -> Run:
    """The run, or DropPointBlocked when it could not release all its discs: an error, not a
    pile (the run directory is complete all the same, so the pile it made can be looked at)."""
    why = run.summary.get("stopped_early")
    if why:
        dep = run.config.deposition
        raise DropPointBlocked(
            f"deposition.drop_point: {why}, so only {run.summary['discs_released']} of {dep.n_discs} "
            f"discs were released (the pile in {run.path}); raise the drop point, move it off the "
            f"pile's top or release fewer discs (deposition.n_discs)")
    return run


def _remove_run(out: Path, start_from) -> None:
    """Make room for a new run in `out` (deposit(..., overwrite=True))."""
    import shutil

    if not out.exists() or (out.is_dir() and not any(out.iterdir())):
        return
    if not (out / "manifest.json").exists():
        raise RunError(f"{out}: overwrite only replaces a run directory (this one has no manifest.json)")
    if start_from is not None and Path(start_from).resolve() == out.resolve():
        raise RunError(f"start_from: {start_from} is the run that overwrite would replace")
    shutil.rmtree(out)


def _resume(cfg: Config | None, out: Path, progress: bool) -> Run:
    """Continue the run in `out` from its checkpoint (see the module docstring)."""
    from ..engine.checkpoint import read_extra
    from ..engine.simulation import Simulation

    path = out / CHECKPOINT
    if not path.exists():
        run = Run(out, allow_incomplete=True)  # a missing or foreign directory raises here
        if run.complete:
            raise RunError(f"{out}: the run is complete; there is nothing to resume")
        raise RunError(f"{path}: missing; the run stopped before its first checkpoint: start it again")
    sim = Simulation.load(path)
    if cfg is not None and cfg != sim.cfg:
        raise ValueError(f"cfg: differs from the configuration of the run in {out}; "
                         f"resume with cfg=None (or the run's own configuration)")
    state = json.loads(str(read_extra(path)["deposition"]))
    manifest = state.pop("manifest")
    # the time series keeps the rows of the frames the checkpoint lists; later ones come again
    recorder = TimeseriesRecorder(out / TIMESERIES, sim.cfg.gravity, keep=len(manifest["frames"]))
    with RunWriter.reopen(out, manifest, background=background_frames(), frame_hook=recorder) as writer:
        deposition = _Deposition(sim.cfg, sim, writer, progress)
        deposition.restore(state)
        deposition.run()
    return _checked(Run(out))


def background_frames() -> bool:
    """Whether a run's frames are written by a helper process: when a second CPU can run it
    and this process may have children (not in a sweep's worker process)."""
    return processes.usable_cpus() > 1 and processes.allowed()


class _Deposition:
    """The state of one deposition between events: what has been released and when, whether
    the drop point is blocked, and when the final settling must end."""

    # what a checkpoint keeps of it (the rest follows from the configuration)
    STATE = ("released", "last_release", "blocked_since", "stopped_early", "settled", "disc_steps",
             "end_step", "wall_before", "profile")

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
        self.end_step: int | None = None  # when the final settling must end
        self.wall_before = 0.0  # wall time spent before a resume
        # where the wall time goes (summary.json "profile"); the first advance compiles the kernels
        self.profile = {"first_advance_s": None, "stepping_s": 0.0, "frames_s": 0.0,
                        "settle_checks_s": 0.0, "releases_s": 0.0}
        self.interrupted: int | None = None  # the signal that asks for a checkpoint and a stop
        self.by_time = dep.release == "interval"  # progress in simulated time, else in discs
        total = (dep.n_discs - 1) * dep.interval + _FALL_TIME_GUESS if self.by_time else dep.n_discs
        self.bar = ProgressBar(total, label="deposition", enabled=progress)

    # ---- the loop --------------------------------------------------------------------------
    def run(self) -> None:
        with self._signals_noted():
            self._loop()
        (self.writer.path / CHECKPOINT).unlink(missing_ok=True)

    def _loop(self) -> None:
        sim = self.sim
        wall0 = time.perf_counter()
        checkpointed = time.monotonic()
        while True:
            step = sim.step_count
            if self.interrupted or time.monotonic() - checkpointed >= self.cfg.output.checkpoint_every:
                self.checkpoint(self.wall_before + time.perf_counter() - wall0)
                checkpointed = time.monotonic()
                if self.interrupted == signal.SIGINT:
                    raise KeyboardInterrupt
                if self.interrupted:
                    raise SystemExit(128 + self.interrupted)
            if self._releasing() and self._release_due(step):
                with self._timed("releases_s"):
                    self._release()
            all_out = not self._releasing()
            if self.snapshots.fires(step):
                with self._timed("frames_s"):
                    self.writer.add_frame(sim.snapshot())
            if all_out:
                self.end_step = step + self.final_cap if self.end_step is None else self.end_step
                if self.checks.fires(step) and step > self.last_release and self._is_settled():
                    self.settled = True
                    break
                if step >= self.end_step:
                    break
            target = self._next_event(step, all_out)
            n_before = sim.n_discs
            t0 = time.perf_counter()
            sim.advance(target - step)
            seconds = time.perf_counter() - t0
            if self.profile["first_advance_s"] is None:
                self.profile["first_advance_s"] = seconds
            self.profile["stepping_s"] += seconds
            self.disc_steps += n_before * (target - step)
            self._progress(time.perf_counter() - wall0)
        wall = self.wall_before + time.perf_counter() - wall0
        self.bar.close(self._status())
        final = sim.snapshot()
        if self.writer.last_frame_time != final.time:  # the last frame is the final state
            self.writer.add_frame(final)
        self.writer.finish(final, self._summary(final, wall))

    @contextmanager
    def _timed(self, key: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.profile[key] += time.perf_counter() - t0

    # ---- checkpoints -----------------------------------------------------------------------
    def checkpoint(self, wall: float) -> None:
        """Write the run's checkpoint: the simulation, this object's STATE and the manifest."""
        from ..engine import checkpoint

        self.writer.drain()  # the manifest recorded lists only frames that are on disk
        state = {k: getattr(self, k) for k in self.STATE}
        state.update(wall_before=wall, manifest=self.writer.manifest)
        checkpoint.save(self.sim, self.writer.path / CHECKPOINT, extra={"deposition": json.dumps(state)})

    def restore(self, state: dict) -> None:
        for k in self.STATE:
            setattr(self, k, state[k])

    @contextmanager
    def _signals_noted(self):
        """SIGINT and SIGTERM only note themselves; the loop checkpoints and stops at its next
        event. (Outside the main thread no handler can be set: signals act as usual there.)"""
        def note(signum, _frame):
            self.interrupted = signum

        previous = {}
        try:
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, note)
        except ValueError:
            pass
        try:
            yield
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)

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
                # deposit() raises it once the run directory is written (a loadable pile)
                self.stopped_early = (f"disc {k} could not be released: disc {blocker} has "
                                      f"occupied the drop point {tuple(self.dep.drop_point)} for "
                                      f"{self.dep.max_wait} s")
            return
        self.blocked_since = None
        sim.add_disc(position=where, radius=r)
        self.released += 1
        self.last_release = sim.step_count

    def _is_settled(self) -> bool:
        """docs/MODEL.md section 7: every disc at rest, none in flight (each has a contact) and the
        kinetic energy of each below deposition.settle_energy; not a mean over the discs."""
        with self._timed("settle_checks_s"):
            return self.sim.all_at_rest(self.dep.settle_energy)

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
            "discs_released": self.released,
            "profile": self.profile,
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
        # where it ran, for the report's provenance (a run's speed depends on it)
        "machine": {"host": platform.node(), "platform": platform.platform(),
                    "processor": platform.processor() or platform.machine(), "cpus": processes.usable_cpus()},
    }
