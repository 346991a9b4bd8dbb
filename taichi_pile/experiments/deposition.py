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

import dataclasses
import json
import math
import platform
import signal
import time
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..analysis.timeseries import FILE as TIMESERIES, TimeseriesRecorder
from ..config import Config
from ..config.checks import fail
from ..config.deposition import release_plan, species_plan  # (also imported from here by tests and examples)
from .. import geometry
from ..io import lock
from ..io.rundir import Run, RunWriter
from ..io.snapshot import RunError, file_digest
from .. import processes
from ..progress import ProgressBar

# The time a disc takes to fall from the drop point and come to rest, for the ETA only.
_FALL_TIME_GUESS = 1.0
# While the drop point is occupied (release = "interval"), try again after this many steps.
_BLOCKED_RETRY = 20
# The latest checkpoint of a run, in its directory.
CHECKPOINT = "checkpoint.npz"
# A run whose contacts overlap by more than this fraction of the smaller radius has tunnelled or
# exploded and stops (the paper run peaks at 0.48; the normal force of a linear spring at 0.9
# of a radius is far beyond what a pile's weight gives): see docs/validation.md.
MAX_OVERLAP_RATIO = 0.9
# Above this fraction the run goes on but says so once: contacts that deep are far from the
# small overlaps the linear spring stands for (the paper run stays below, at 0.48).
OVERLAP_WARN = 0.5
# A disc faster than RUNAWAY_FACTOR times the largest speed the configuration can give it, plus
# RUNAWAY_MARGIN, has been thrown out by an explosion: the bound is the fall from the drop point
# to where the disc is (energy) plus the fastest point of any wall (its speed and its turning).
RUNAWAY_FACTOR = 3.0
RUNAWAY_MARGIN = 1.0  # m/s


class RunawayError(RunError):
    """The run blew up: a contact overlaps beyond MAX_OVERLAP_RATIO, or a disc moves faster
    than any configured motion can make it. The message names the disc, the step and the cause;
    the run directory stays incomplete."""


def wall_speed(cfg: Config) -> float:
    """The largest speed (m/s) a point of any wall of cfg reaches: its velocity plus its turning
    about its centre at the farther end."""
    return max((math.hypot(*w.velocity) + abs(w.omega) * max(math.dist(w.a, w.centre), math.dist(w.b, w.centre))
                for w in cfg.all_walls), default=0.0)


def speed_bound(cfg: Config, position: np.ndarray, time: float) -> np.ndarray:
    """The largest speed a disc at `position` (N, 2) can have come by: the energy of its fall
    from the drop point there (with a periodic x the x-part of gravity instead gives g_x t:
    the wrap takes no energy), and the walls' motion. With release = "fill" a disc may start
    anywhere in the fill region: the fall is from its highest corner (along gravity) then."""
    g = np.asarray(cfg.gravity, float)
    drop = np.asarray(cfg.deposition.drop_point, float)
    if cfg.deposition.release == "fill":
        starts = np.vstack([drop, cfg.container.fill_region(cfg.deposition.drop_point)])
        drop = starts[int(np.argmin(starts @ g))]
    if cfg.domain.periodic_x:
        fall = g[1] * (position[:, 1] - drop[1])  # the work of gravity per unit mass
        extra = abs(g[0]) * time
    else:
        fall = (position - drop) @ g
        extra = 0.0
    return np.sqrt(2 * np.maximum(fall, 0.0)) + extra + wall_speed(cfg)


def escaped(cfg: Config, position: np.ndarray, radius: np.ndarray) -> tuple[np.ndarray, str]:
    """The discs wholly outside a closed container (a drum; a box with a lid), which no disc
    leaves but through its wall, and that container in words; all False for any other."""
    c, drop = cfg.container, cfg.deposition.drop_point
    if c.kind == "drum":
        cx, cy = c.drum_centre(drop)
        return (np.hypot(position[:, 0] - cx, position[:, 1] - cy) - radius > c.radius,
                f"the drum (centre ({cx:g}, {cy:g}), radius {c.radius:g} m)")
    if c.kind == "box" and c.lid:
        x, bottom, half, top = c.centre_x(drop), c.value("bottom"), c.value("width") / 2, c.top()
        gap = np.maximum(np.abs(position[:, 0] - x) - half,
                         np.maximum(bottom - position[:, 1], position[:, 1] - top))
        return gap > radius, f"the box with a lid (x in {x:g} +- {half:g} m, y in [{bottom:g}, {top:g}] m)"
    return np.zeros(len(position), bool), ""


def fill_plan(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """deposition.release = "fill": the discs' positions (N, 2) and diameters (N,) in drop order,
    at random places inside the container's fill region, none overlapping another or a wall
    (geometry.random_placement, seeded by cfg.seed). The diameters are release_plan's.

    Refused (ConfigError naming deposition.n_discs) when the discs cover more of the region than
    any random placement can (geometry.RSA_LIMIT), or when the placement finds no room for one
    of them within its bounded tries: the region's capacity for these discs is then the number
    it placed."""
    dep, c = cfg.deposition, cfg.container
    diameters, _ = release_plan(cfg)
    region = c.fill_region(dep.drop_point)
    radii = diameters / 2
    area, covered = geometry.polygon_area(region), float(np.sum(np.pi * radii**2))
    where = f"the {c.kind}'s fill region ({area:.4g} m^2)"
    if covered > geometry.RSA_LIMIT * area:
        capacity = int(geometry.RSA_LIMIT * area / (covered / len(radii)))
        fail("deposition.n_discs", f"{dep.n_discs} discs cover {covered:.4g} m^2, more than the {geometry.RSA_LIMIT} "
              f"of {where} that random placement can fill: about {capacity} of these sizes fit at most; "
              f"lower n_discs or enlarge the container")
    positions, placed = geometry.random_placement(region, radii, np.random.default_rng([cfg.seed, 3]))
    if placed < len(radii):
        fail("deposition.n_discs", f"{dep.n_discs} discs do not fit {where}: random placement found room for "
              f"only {placed} of them (largest first), its capacity for these sizes; lower n_discs or "
              f"enlarge the container")
    return positions, diameters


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
            overwrite: bool = False, movie: str | Path | None = None, show: bool | str | Path = False) -> Run:
    """Run the deposition of cfg and return the Run written to `out`.

    out must not hold a run already. progress: a progress bar on stderr (simulated time, discs
    released, steps/s, ETA). simulation: an empty Simulation to run in instead of a new one
    (its kernels are compiled already: `sim.reset(cfg)` between runs of one process).
    The returned Run is the same object tp.load_run(out) gives.
    resume: go on with the interrupted run in `out` from its latest checkpoint (cfg may be
    None, else it must be the run's configuration; `simulation` is not used).
    start_from: a complete run directory whose final pile (float64, with its contact
    records) is the start of this run: cfg's discs are dropped onto it, their ids and drop
    order following the pile's (a layered deposit: fine onto coarse); cfg's material must be
    the old run's (the world has one disc material); the frames and the analysis of the new
    run show both layers.
    overwrite: replace a run that `out` holds already (only a run directory, one with a
    manifest.json, is emptied, under its lock; any other non-empty directory is refused).
    movie: a movie file (.mp4 or .gif) of the run, drawn with the configuration's output.fps and
    output.colour_by (output.force_network) and camera="grow" (the framing of the frames so
    far: docs/rendering.md). Where a second CPU is free and the options need nothing of the
    final state (viz/live_movie.py) a helper process draws it while the run steps, so it is
    ready a moment after the simulation; else it is drawn once the run is complete. Either way
    it is the file write_movie(run, movie, camera="grow", ...) gives. It is written under a
    hidden temporary name and put in place only once complete (an existing file is
    replaced): a failed or interrupted run leaves none. The returned Run then has
    run.movie (its path) and run.movie_after_s (seconds from the simulation's end until the
    movie was in place).
    show: a window (Taichi's GUI) that shows the run as it steps (viz/window.py: play, pause,
    step, scrub, a disc's id, speed and contacts on click); deposit() returns once the run is
    complete and the window has been closed. A PNG path instead of True: the window saves its
    image of the last frame there when the run is complete and closes (tests, documentation).
    """
    out = Path(out)
    if resume:
        if overwrite:
            raise RunError("overwrite: cannot be combined with resume (a resumed run goes on in its directory)")
        if not out.is_dir():
            raise RunError(f"{out}: no such run directory")
        with lock.locked(out, "resume the run"):
            return _resume(cfg, out, progress, movie, show)
    created = not out.exists()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunError(f"{out}: cannot create the run directory ({exc.strerror or exc})") from None
    try:
        with lock.locked(out, "overwrite it" if overwrite else "start a run"):  # one writer per run directory
            if overwrite:
                _remove_run(out, start_from)
            return _deposit(cfg, out, progress, simulation, start_from, movie, show)
    finally:
        if created and out.is_dir() and not any(out.iterdir()):
            out.rmdir()  # refused before anything was written: leave nothing behind


def _deposit(cfg, out: Path, progress: bool, simulation, start_from, movie=None, show=False) -> Run:
    from ..engine.simulation import Simulation

    cfg = cfg if cfg is not None else Config()
    if (out / "manifest.json").exists():  # before the kernels compile (RunWriter checks again)
        raise RunError(f"{out}: a run already exists here; write to another directory or replace it "
                       f"(tp.deposit(..., overwrite=True); taichi-pile run --overwrite)")
    fill = None
    if cfg.deposition.release == "fill":  # placed before anything is built: a refusal leaves nothing
        if start_from is not None:
            raise RunError("start_from: cannot be combined with deposition.release = 'fill' "
                           "(the discs would be placed over the old pile)")
        fill = fill_plan(cfg)
    if start_from is not None:
        if simulation is not None:
            raise RunError("simulation: cannot be given with start_from (the world holds the old pile)")
        old = Run(start_from)  # a missing or incomplete run raises, naming it
        species = _old_species(cfg, old)
        pile = old.final
        _check_pile_fits(cfg, old, pile)
        if len(cfg.glued_discs[1]):  # they would come first and shift the pile's ids and records
            raise RunError("start_from: cannot be combined with a rough bed (container.rough = true); "
                           "the pile of the first run keeps its own glued discs")
        sim = Simulation(cfg, capacity=pile.n_discs + cfg.deposition.n_discs)
        sim.add_discs(pile.position, pile.radius, velocities=pile.velocity, masses=pile.mass,
                      omegas=pile.omega if cfg.rotation else None, angles=pile.angle, frozen=pile.frozen,
                      species=species[pile.species])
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
    n_order = sim.n_discs + cfg.deposition.n_discs  # the rough bed's and the old pile's discs first
    with _MovieOfRun(movie, cfg, n_order, show) as film:
        with RunWriter(out, manifest=manifest, background=background_frames(),
                       frame_hook=film.hook(recorder)) as writer:
            film.start()
            _Deposition(cfg, sim, writer, progress, fill).run()
            film.simulated(writer.frame_count)
        return film.finish(_checked(Run(out)))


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
    """Make room for a new run in `out` (deposit(..., overwrite=True)), whose lock the caller
    holds: everything but the lock file goes."""
    if not any(p.name != lock.LOCK_FILE for p in out.iterdir()):
        return
    if not (out / "manifest.json").exists():
        raise RunError(f"{out}: overwrite only replaces a run directory (this one has no manifest.json)")
    if start_from is not None and Path(start_from).resolve() == out.resolve():
        raise RunError(f"start_from: {start_from} is the run that overwrite would replace")
    lock.empty(out)


def _old_species(cfg: Config, old: Run) -> np.ndarray:
    """The species of this run (indices in cfg.species) that the old pile's species become,
    by name; each must be here with the material it had there, so that no disc of the old
    pile silently changes material (a rough pile made slippery). Without [[species]] in
    either run, the one species is the discs' material, which must then be the same."""
    theirs = old.config
    if not cfg.species and not theirs.species:
        mine, was = cfg.material, theirs.material
        differ = [f"material.{f.name} = {getattr(was, f.name)!r} there, {getattr(mine, f.name)!r} here"
                  for f in dataclasses.fields(mine) if getattr(mine, f.name) != getattr(was, f.name)]
        if differ:
            raise RunError(f"start_from: the pile of {old.path} is of another material ({'; '.join(differ)}); "
                           f"its discs would take this run's material: use the old run's material, or give "
                           f"each its own species ([[species]])")
        return np.zeros(1, dtype=np.int32)
    names, index = cfg.species_names, []
    for s, name in enumerate(theirs.species_names):
        if not cfg.species or name not in names:
            raise RunError(f"start_from: the pile of {old.path} has discs of species {name!r}, which this "
                           f"configuration lacks: add a [[species]] named {name!r} with the material it had "
                           f"there, so that its discs keep it")
        k = names.index(name)
        if cfg.species_material(k) != theirs.species_material(s):
            raise RunError(f"start_from: species {name!r} has another material here than in {old.path}; its "
                           f"discs would change material: give species[{k}] the old run's keys")
        index.append(k)
    return np.array(index, dtype=np.int32)


def _check_pile_fits(cfg: Config, old: Run, pile) -> None:
    """A pile started from in a periodic x other than its own must lie within [0, L): wrapped
    into a narrower period its discs would overlap and blow the pile apart."""
    length = cfg.domain.periodic_x
    if not length or length == old.config.domain.periodic_x or pile.n_discs == 0:
        return
    lo = float(np.min(pile.position[:, 0] - pile.radius))
    hi = float(np.max(pile.position[:, 0] + pile.radius))
    if lo < 0.0 or hi > length:
        raise RunError(f"domain.periodic_x: the pile of {old.path} spans x from {lo:g} to {hi:g} m, "
                       f"which does not fit [0, {length:g}) m; its discs would be wrapped onto each "
                       f"other: use a periodic_x that holds it (or the old run's own)")


def _resume(cfg: Config | None, out: Path, progress: bool, movie=None, show=False) -> Run:
    """Continue the run in `out` from its checkpoint (see the module docstring)."""
    from ..engine.checkpoint import read_extra
    from ..engine.simulation import Simulation

    path = out / CHECKPOINT
    if not path.exists():
        run = Run(out, allow_incomplete=True)  # a missing or foreign directory raises here
        if run.complete:
            raise RunError(f"{out}: the run is complete; there is nothing to resume")
        raise RunError(f"{path}: missing; the run stopped before its first checkpoint: start it again")
    try:
        state = json.loads(str(read_extra(path)["deposition"]))
        manifest = state.pop("manifest")
        frames = manifest["frames"]
        if not isinstance(frames, list) or not all(isinstance(e, dict) and "file" in e for e in frames):
            raise ValueError("its manifest has no list of frames")
    except (KeyError, ValueError, TypeError, AttributeError) as exc:
        raise RunError(f"{path}: incomplete or corrupt checkpoint (the deposition's state: {exc})") from None
    _check_listed_frames(out, frames, path)  # before the kernels compile
    sim = Simulation.load(path)
    if cfg is not None and cfg != sim.cfg:
        raise ValueError(f"cfg: differs from the configuration of the run in {out}; "
                         f"resume with cfg=None (or the run's own configuration)")
    # the time series keeps the rows of the frames the checkpoint lists; later ones come again
    recorder = TimeseriesRecorder(out / TIMESERIES, sim.cfg.gravity, keep=len(manifest["frames"]))
    start = manifest.get("start_from") or {}
    n_order = len(sim.cfg.glued_discs[1]) + int(start.get("discs", 0)) + sim.cfg.deposition.n_discs
    with _MovieOfRun(movie, sim.cfg, n_order, show) as film:
        with RunWriter.reopen(out, manifest, background=background_frames(),
                              frame_hook=film.hook(recorder)) as writer:
            film.start([out / e["file"] for e in manifest["frames"]])  # drawn again from the first
            deposition = _Deposition(sim.cfg, sim, writer, progress)
            deposition.restore(state)
            deposition.run()
            film.simulated(writer.frame_count)
        return film.finish(_checked(Run(out)))


def _check_listed_frames(out: Path, frames: list[dict], checkpoint: Path) -> None:
    """Every frame the checkpoint's manifest lists is on disk as it was written (its size and
    SHA-256, where the manifest has them): a resumed run goes on after those frames and
    would otherwise end 'complete' with a frame missing or damaged. Refuses naming the first."""
    bad = []
    for entry in frames:
        path = out / entry["file"]
        if not path.is_file():
            bad.append((path, "missing"))
        elif "sha256" in entry:
            digest = file_digest(path)
            if digest["bytes"] != entry.get("bytes"):
                bad.append((path, f"{digest['bytes']} bytes, {entry.get('bytes')} when written"))
            elif digest["sha256"] != entry["sha256"]:
                bad.append((path, "its checksum differs from the one recorded when it was written"))
    if bad:
        (path, why), more = bad[0], len(bad) - 1
        raise RunError(f"{path}: listed by {checkpoint.name} but {why}"
                       f"{f' (and {more} more frames)' if more else ''}; the run cannot be resumed "
                       f"with its frames whole: start it again")


class _Hooks:
    """Frame hooks called in turn (the time series' recorder, the live movie's notice)."""

    def __init__(self, *hooks):
        self.hooks = hooks

    def __call__(self, frame_path, arrays) -> None:
        for hook in self.hooks:
            hook(frame_path, arrays)


class _MovieOfRun:
    """deposit(movie=...): the run's movie, drawn while it steps (viz/live_movie.py) where a
    second CPU is free and the options allow, else after it; nothing of it is left when the
    run fails or is interrupted. Without a movie it does nothing."""

    def __init__(self, path, cfg: Config, n_order: int, show=False):
        self.path, self.cfg, self.n_order = (None if path is None else Path(path)), cfg, n_order
        self.live = None
        self.window = None
        self.show = show
        self.ended: float | None = None  # when the simulation ended (perf_counter)

    def __enter__(self) -> "_MovieOfRun":
        if self.show:  # deposit(show=True): the window of the run as it steps
            from ..viz.window import LiveWindow

            self.window = LiveWindow(self.cfg, n_order=self.n_order,
                                     screenshot=None if self.show is True else str(self.show))
        if self.path is None:
            return self
        from ..viz.live_movie import LiveMovie, can_draw_live
        from ..viz.movie import MOVIE_FORMATS, _check_path

        _check_path(self.path, MOVIE_FORMATS, "movie")  # before the run, not after it
        out = self.cfg.output
        if background_frames() and can_draw_live(out.colour_by, out.force_network):
            self.live = LiveMovie(self.cfg, self.path, fps=out.fps, colour_by=out.colour_by,
                                  n_order=self.n_order)
        return self

    def hook(self, recorder):
        hooks = [h.hook for h in (self.live, self.window) if h is not None]
        return _Hooks(recorder, *hooks) if hooks else recorder

    def start(self, existing=()) -> None:
        if self.live is not None:
            self.live.start(existing)

    def simulated(self, n_frames: int) -> None:
        self.ended, self.n_frames = time.perf_counter(), n_frames

    def finish(self, run: Run) -> Run:
        if self.window is not None:
            self.window.ended()
        if self.path is None:
            self._wait_for_window()
            return run
        if self.live is not None:
            run.movie = self.live.finish(self.n_frames)
        else:
            from ..viz.movie import write_movie

            out = self.cfg.output
            run.movie = write_movie(run, self.path, fps=out.fps, colour_by=out.colour_by,
                                    force_network=out.force_network, camera="grow",
                                    progress=False)
        run.movie_after_s = time.perf_counter() - self.ended
        self._wait_for_window()
        return run

    def _wait_for_window(self) -> None:
        if self.window is not None:
            self.window.wait()  # the run is complete; the window stays until it is closed

    def __exit__(self, *exc) -> None:
        if self.live is not None:
            self.live.abort()  # after finish(): nothing left to do
        if self.window is not None:
            self.window.close()


def background_frames() -> bool:
    """Whether a run's frames are written by a helper process: when a second CPU can run it
    and this process may have children (not in a sweep's worker process)."""
    return processes.usable_cpus() > 1 and processes.allowed()


class _Deposition:
    """The state of one deposition between events: what has been released and when, whether
    the drop point is blocked, and when the final settling must end."""

    # what a checkpoint keeps of it (the rest follows from the configuration)
    STATE = ("released", "last_release", "blocked_since", "stopped_early", "settled", "disc_steps",
             "end_step", "wall_before", "profile", "relax_end", "relaxed", "settled_at")

    def __init__(self, cfg: Config, sim, writer: RunWriter, progress: bool, fill=None):
        self.cfg, self.sim, self.writer = cfg, sim, writer
        dep, dt = cfg.deposition, cfg.dt
        self.dep = dep
        self.diameters, self.offsets = release_plan(cfg)
        self.species = species_plan(cfg)
        self.fill = fill  # release = "fill": fill_plan(cfg), made when the run starts if not given
        # a gate (silo, hopper) that opens: the run does not end before it has
        opens = cfg.container.gate_opens_at()
        self.gate_step = int(math.ceil(opens / dt)) if opens is not None and math.isfinite(opens) else 0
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
        # deposition.relax_tolerance: when the relaxation after settling must end, whether the
        # load reached the weight, and the step the pile first settled
        self.relax_end: int | None = None
        self.relaxed: bool | None = None
        self.settled_at: int | None = None
        self.overlap_warned = False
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
                    snap = sim.snapshot()
                    self._check_runaway(snap)
                    self.writer.add_frame(snap)
            if all_out:
                if self.end_step is None:
                    self.end_step = max(step, self.gate_step) + self.final_cap
                after = step > self.last_release and step > self.gate_step
                if self.checks.fires(step) and after and (self.settled or self._is_settled()):
                    self.settled = True
                    if self.dep.relax_tolerance is None or self._relaxed(step):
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
            self._check_overlap()
            self._progress(time.perf_counter() - wall0)
        wall = self.wall_before + time.perf_counter() - wall0
        self.bar.close(self._status())
        final = sim.snapshot()
        self._check_runaway(final)  # and the summary's max overlap is under the limit: checked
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

    # ---- blow-ups -------------------------------------------------------------------------
    def _check_overlap(self) -> None:
        """Stop the run once any contact has overlapped beyond MAX_OVERLAP_RATIO (the running
        maximum, the summary's max_overlap_ratio), naming the contact that overlaps most now."""
        ratio = self.sim.max_overlap_ratio
        if ratio > OVERLAP_WARN and not self.overlap_warned:
            self.overlap_warned = True
            warnings.warn(f"a contact overlapped by {100 * ratio:.0f} % of the smaller radius at t = "
                          f"{self.sim.time:.4f} s, over {100 * OVERLAP_WARN:.0f} % (the paper run peaks at 48 %; "
                          f"the run stops above {100 * MAX_OVERLAP_RATIO:.0f} %): the contact law is far from "
                          f"small overlaps there; raise {self._stiffness_key()} or lower the drop height",
                          RuntimeWarning, stacklevel=2)
        if not ratio > MAX_OVERLAP_RATIO:
            return
        snap = self.sim.snapshot()
        c, where = snap.contacts, ""
        now = np.zeros(0)
        if len(c):
            other = np.where(c.j >= 0, snap.radius[np.maximum(c.j, 0)], np.inf)
            now = c.overlap / np.minimum(snap.radius[c.i], other)
            k = int(np.argmax(now))
            j = int(c.j[k])
            partner = f"disc {j}" if j >= 0 else ("the floor" if j == -1 else f"wall {-2 - j}")
            where = f"; disc {int(c.i[k])} and {partner} overlap by {100 * now[k]:.0f} % now"
        if not (len(now) and now.max() > MAX_OVERLAP_RATIO) and snap.n_discs:
            # the overlap was between two events and is gone: the disc it threw is the fastest
            i = int(np.argmax(np.nan_to_num(np.hypot(*snap.velocity.T), nan=np.inf)))
            where += (f"; the fastest disc now is disc {i}, at {np.hypot(*snap.velocity[i]):.3g} m/s "
                      f"at {tuple(np.round(snap.position[i], 3).tolist())}")
        raise RunawayError(
            f"{self.writer.path}: the run stops at step {snap.step} (t = {snap.time:.4f} s), incomplete: "
            f"a contact has overlapped by "
            f"{100 * ratio:.0f} % of the smaller radius, over the {100 * MAX_OVERLAP_RATIO:.0f} % "
            f"allowed (the paper run peaks at 48 %){where}: discs tunnelled through each other or "
            f"the world exploded; lower dt or raise {self._stiffness_key()}")

    def _stiffness_key(self) -> str:
        """The key that stiffens the discs' contacts: k_n, or a Hertzian material's Young's modulus."""
        return "material.youngs_modulus" if self.cfg.material.normal == "hertz" else "material.k_n"

    def _check_runaway(self, snap) -> None:
        """Stop the run when a disc is outside the closed container that holds it, or moves
        faster than anything configured can make it move."""
        if snap.n_discs == 0:
            return
        out, container = escaped(self.cfg, snap.position, snap.radius)
        if out.any():  # the discs this run released (an old pile's, --start-from, lie anywhere)
            out &= ~snap.frozen & (np.arange(snap.n_discs) >= snap.n_discs - self.released)
        if out.any():
            i = int(np.flatnonzero(out)[0])
            raise RunawayError(
                f"{self.writer.path}: the run stops at step {snap.step} (t = {snap.time:.4f} s), incomplete: "
                f"disc {i} is at {tuple(np.round(snap.position[i], 3).tolist())}, outside {container}, which "
                f"no disc leaves but through its wall: it tunnelled (a wall moving about a disc's width "
                f"in a step) or the world exploded; lower dt, or the walls' speed (container.omega)")
        speed = np.hypot(*snap.velocity.T)
        bound = RUNAWAY_FACTOR * speed_bound(self.cfg, snap.position, snap.time) + RUNAWAY_MARGIN
        over = np.where(~snap.frozen & ~(speed <= bound))[0]  # NaN counts as over
        if len(over):
            i = int(over[np.argmax(np.nan_to_num(speed[over] / bound[over], nan=np.inf))])
            raise RunawayError(
                f"{self.writer.path}: the run stops at step {snap.step} (t = {snap.time:.4f} s), "
                f"incomplete: disc {i} moves at "
                f"{speed[i]:.3g} m/s at {tuple(np.round(snap.position[i], 3).tolist())}, faster than a fall from "
                f"the drop point and the walls' motion can make it ({bound[i]:.3g} m/s allowed): the "
                f"world exploded; lower dt, or the walls' speed (container.omega, walls[k])")

    # ---- checkpoints -----------------------------------------------------------------------
    def checkpoint(self, wall: float) -> None:
        """Write the run's checkpoint: the simulation, this object's STATE and the manifest."""
        from ..engine import checkpoint

        self.writer.drain()  # the manifest recorded lists only frames that are on disk
        state = {k: getattr(self, k) for k in self.STATE}
        state.update(wall_before=wall, manifest=self.writer.manifest)
        checkpoint.save(self.sim, self.writer.path / CHECKPOINT, extra={"deposition": json.dumps(state)})

    def restore(self, state: dict) -> None:
        for k in self.STATE:  # a checkpoint from before the relaxation has none of its keys
            setattr(self, k, state.get(k, getattr(self, k)))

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
        if self.dep.release == "fill":
            return self.released == 0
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
        """Release the next disc if the drop point is clear; else note since when it is blocked.
        release = "fill": place them all, at rest, in one pass."""
        sim, k = self.sim, self.released
        if self.dep.release == "fill":
            positions, diameters = self.fill if self.fill is not None else fill_plan(self.cfg)
            sim.add_discs(positions, diameters / 2, species=self.species)
            self.released, self.last_release = len(diameters), sim.step_count
            return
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
        sim.add_disc(position=where, radius=r, species=int(self.species[k]))
        self.released += 1
        self.last_release = sim.step_count

    def load_error(self) -> float:
        """|sum of the contact forces on the discs + M g| / (M |g|): 0 when the floor and walls
        carry the discs' weight exactly (every disc at rest and nothing in flight)."""
        snap = self.sim.snapshot()
        g = np.asarray(self.cfg.gravity, dtype=float)
        weight = float(np.sum(snap.mass)) * float(np.hypot(*g))
        return float(np.hypot(*(snap.force.sum(axis=0) + np.sum(snap.mass) * g))) / weight

    def _relaxed(self, step: int) -> bool:
        """deposition.relax_tolerance: whether the relaxation after settling is over (the load
        within the tolerance of the weight, or final_settle_max seconds of it spent)."""
        if self.settled_at is None:
            self.settled_at = step
            self.relax_end = step + self.final_cap
        with self._timed("settle_checks_s"):
            if self.load_error() <= self.dep.relax_tolerance:
                self.relaxed = True
                return True
        if step >= self.relax_end:
            self.relaxed = False
            return True
        self.end_step = max(self.end_step, self.relax_end)  # the relaxation's own cap
        return False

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
            **self._relax_summary(),
        }

    def _relax_summary(self) -> dict:
        """What the relaxation did (deposition.relax_tolerance set; else nothing)."""
        if self.dep.relax_tolerance is None:
            return {}
        seconds = None if self.settled_at is None else (self.sim.step_count - self.settled_at) * self.cfg.dt
        return {"relax": {"tolerance": self.dep.relax_tolerance, "relaxed": bool(self.relaxed),
                          "seconds_after_settling": seconds, "load_error": self.load_error()}}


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
