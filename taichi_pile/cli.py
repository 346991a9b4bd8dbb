"""`taichi-pile ...`: parses, calls the API, prints progress; nothing else.

Every error a user can cause (a bad key, a refused dt, a missing run directory, a path that
cannot be written) ends in one line on stderr naming the key or file, and exit status 2.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import re
import sys
import tomllib
import warnings
from pathlib import Path

PAPER_RUN = "paper_polydisperse"


def _parse_value(text: str):
    """A --set value as TOML (numbers, booleans, strings, lists); a bare word as a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _finite(value) -> bool:
    """No NaN or infinity anywhere in a parsed value (TOML has nan and inf)."""
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, (list, tuple)):
        return all(map(_finite, value))
    if isinstance(value, dict):
        return all(map(_finite, value.values()))
    return True


def _parse_sets(groups: list[list[str]] | None) -> dict:
    from .config import ConfigError

    out = {}
    for pair in (p for group in groups or [] for p in group):
        key, sep, value = pair.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"--set {pair!r}: expected KEY=VALUE, e.g. material.mu_s=0.8")
        parsed = _parse_value(value.strip())
        if not _finite(parsed):
            raise ConfigError(f"{key}: must be finite; --set {pair!r} gives {parsed!r}")
        out[key] = parsed
    return out


def _error(message: str) -> int:
    from .progress import end_line

    end_line()  # a progress bar cut short by the error: the error gets a line of its own
    print(f"taichi-pile: error: {message}", file=sys.stderr)
    return 2


def _free_run_dir(name: str) -> Path:
    base = Path("runs") / name
    path, k = base, 2
    while path.exists():
        path = base.with_name(f"{base.name}-{k}")
        k += 1
    return path


# ---- commands --------------------------------------------------------------------------------


def cmd_run(args) -> int:
    import taichi_pile as tp
    from .io import lock

    if args.resume:
        return cmd_resume(args)
    cfg = tp.Config.from_toml(args.config) if args.config else tp.Config()
    overrides = _parse_sets(args.set)
    if overrides:
        cfg = cfg.with_values(overrides)
    name = Path(args.config).stem if args.config else PAPER_RUN
    out = Path(args.out) if args.out else _free_run_dir(name)
    if not out.is_dir():
        return _start(tp, cfg, out, args)  # the run creates and locks it
    # held from the checks to the end of the new run: a live run is never deleted or mixed
    with lock.locked(out, "overwrite it" if args.overwrite else "start a run"):
        if any(p.name != lock.LOCK_FILE for p in out.iterdir()):
            if not args.overwrite:
                return _error(f"{out}: exists and is not empty; choose another --out or pass --overwrite")
            if not (out / "manifest.json").exists():
                return _error(f"{out}: --overwrite only replaces a run directory (it has no manifest.json)")
            lock.empty(out)
        return _start(tp, cfg, out, args)


def _start(tp, cfg, out: Path, args) -> int:
    d = cfg.deposition
    if not args.quiet:
        print(f"taichi-pile: {d.n_discs} discs, dt = {cfg.dt:g} s, release {d.release}"
              f"{f' every {d.interval:g} s' if d.release == 'interval' else ''}, writing {out}", file=sys.stderr)
    with _deposition():
        run = tp.deposit(cfg, out=out, progress=not args.quiet, start_from=args.start_from,
                         movie=_run_movie(cfg, out, args), show=args.show)
    return _report(tp, run, cfg, args)


def _run_movie(cfg, out: Path, args) -> Path | None:
    """The movie of `taichi-pile run` (drawn while it steps where a CPU is free: deposit's
    movie): movies/<run name>.mp4, or the next free name unless --overwrite."""
    if not cfg.output.movie or args.no_movie:
        return None
    path = Path(cfg.output.movie_dir) / f"{out.name}.mp4"
    return path if getattr(args, "overwrite", False) else _free_path(path)


# whether a deposition is running in this process (what Ctrl-C interrupts)
_depositing = False


@contextlib.contextmanager
def _deposition():
    """Marks the deposition as running; an exception (Ctrl-C) leaves the mark for main()."""
    global _depositing
    _depositing = True
    yield
    _depositing = False


def cmd_resume(args) -> int:
    """`taichi-pile run --resume RUN_DIR`: go on from the run's latest checkpoint."""
    import taichi_pile as tp

    if args.config or args.set or args.out or args.overwrite:
        return _error("--resume RUN_DIR: takes no CONFIG, --set, --out or --overwrite (the run keeps its own)")
    if not args.quiet:
        print(f"taichi-pile: resuming {args.resume} from its checkpoint", file=sys.stderr)
    with _deposition():
        cfg = tp.load_run(args.resume, allow_incomplete=True).config
        run = tp.deposit(None, out=args.resume, progress=not args.quiet, resume=True,
                         movie=_run_movie(cfg, Path(args.resume), args), show=args.show)
    return _report(tp, run, run.config, args)


def _report(tp, run, cfg, args) -> int:
    s = run.summary
    print(f"run:           {run.path}")
    print(f"discs:         {s['n_discs']} ({s['discs_apart_from_pile']} apart from the pile)")
    print(f"simulated:     {s['simulated_time']:.3f} s in {s['steps']} steps, settled: {s['settled']}")
    print(f"wall time:     {s['wall_time_s']:.1f} s ({s['disc_steps_per_s']:.3e} disc-steps/s)")
    print(f"max overlap:   {s['max_overlap_m'] * 1e3:.3f} mm ({100 * s['max_overlap_ratio']:.1f}% of the smaller radius)")
    print(f"max stability: C = {s['max_stability_index']:.3f}")
    if s.get("stopped_early"):
        print(f"stopped early: {s['stopped_early']}")
    if getattr(run, "movie", None) is not None:
        print(f"movie:         {run.movie} (ready {run.movie_after_s:.1f} s after the simulation)")
    return 0


def _free_path(path: Path) -> Path:
    """path, or the first of path-2, path-3, ... (same suffix) that does not exist."""
    k = 2
    free = path
    while free.exists():
        free = path.with_name(f"{path.stem}-{k}{path.suffix}")
        k += 1
    return free


def movie_name(args, cfg) -> str:
    """The default movie file name: the runs' names and what the options change, so that
    `movie runs/rough --colour-by displacement` writes rough_displacement.mp4 beside rough.mp4."""
    parts = ["_vs_".join(Path(d).name for d in args.run_dir)]
    if args.colour_by and args.colour_by != cfg.output.colour_by:
        parts.append(args.colour_by)
    parts += [tag for on, tag in ((args.force_network, "forces"), (args.events, "events"),
                                  (args.reference_frame == "drum", "drum_frame"), (args.follow, "follow"))
              if on]
    if args.camera != "pile":
        parts.append("camera_" + re.sub(r"[^0-9A-Za-z.-]+", "_", args.camera))
    if args.t_from is not None or args.t_to is not None:
        parts.append(f"{args.t_from or 0:g}-{'end' if args.t_to is None else format(args.t_to, 'g')}s")
    if args.speed is not None:
        parts.append(f"speed{args.speed:g}")
    layout = getattr(args, "layout", None)
    if layout is not None and not (layout == "columns" and len(args.run_dir) == 2):  # not the default
        parts.append(layout)
    return "_".join(parts) + ".mp4"


def cmd_movie(args) -> int:
    import taichi_pile as tp

    runs = [tp.load_run(d) for d in args.run_dir]
    cfg = runs[0].config
    out = Path(args.out) if args.out else Path(cfg.output.movie_dir) / movie_name(args, cfg)
    if out.exists() and not args.overwrite:
        return _error(f"{out}: exists; pass --overwrite to replace it, or choose another --out")
    with _writing_analysis(runs, args.events):
        path = tp.write_movie(runs if len(runs) > 1 else runs[0], out,
                              fps=cfg.output.fps if args.fps is None else args.fps,
                              colour_by=args.colour_by or cfg.output.colour_by,
                              force_network=args.force_network, width=args.width, progress=True,
                              camera=args.camera, follow=args.follow, events=args.events,
                              t_from=args.t_from, t_to=args.t_to, speed=args.speed,
                              reference_frame=args.reference_frame, layout=args.layout)
    print(path)
    return 0


def _writing_analysis(runs, events: bool) -> contextlib.ExitStack:
    """The locks of the run directories that --events may write analysis.json into."""
    from .io import lock

    stack = contextlib.ExitStack()
    try:
        for run in runs if events else []:
            stack.enter_context(lock.locked(run.path, "write its analysis for --events"))
    except BaseException:
        stack.close()
        raise
    return stack


def cmd_still(args) -> int:
    import taichi_pile as tp
    from .viz.movie import write_still

    runs = [tp.load_run(d) for d in args.run_dir]
    with _writing_analysis(runs, args.events):
        path = write_still(runs if len(runs) > 1 else runs[0], args.out, time=args.time, width=args.width,
                           colour_by=args.colour_by or runs[0].config.output.colour_by,
                           force_network=args.force_network, frame=args.frame, camera=args.camera,
                           events=args.events, reference_frame=args.reference_frame, layout=args.layout)
    print(path)
    return 0


def cmd_view(args) -> int:
    import taichi_pile as tp
    from .viz.window import view_run

    run = tp.load_run(args.run_dir)
    view_run(run, width=args.width, colour_by=args.colour_by, time=args.time, screenshot=args.screenshot,
             camera=args.camera)
    if args.screenshot:
        print(args.screenshot)
    return 0


def cmd_report(args) -> int:
    import taichi_pile as tp
    from .io import lock
    from .viz.report import write_report

    run = tp.load_run(args.run_dir)
    with lock.locked(run.path, "write its report"):  # report.html and its files go into the run
        path = write_report(run, width=args.width, progress=True, single_file=args.single_file)
    print(path)
    return 0


def cmd_analyze(args) -> int:
    import taichi_pile as tp
    from . import analysis
    from .analysis.timeseries import FILE, write_timeseries
    from .io import lock
    from .viz.figures import write_figures

    run = tp.load_run(args.run_dir)
    with lock.locked(run.path, "write its analysis"):  # analysis.json and the figures go into the run
        report = analysis.write_analysis(run, progress=True)
        if not (run.path / FILE).exists():  # a run from before runs wrote their time series
            report["files"].append(str(write_timeseries(run, progress=True)))
        figures = write_figures(run.final, report["results"], run.path)
    print(analysis.format_table(report["results"]))
    print("\nwrote " + ", ".join(str(f) for f in report["files"] + figures))
    return 0


def cmd_sweep(args) -> int:
    from .experiments.sweep import run_sweep

    path = run_sweep(args.sweep, workers=args.workers, scheduler=args.scheduler, out=args.out,
                     progress=True)
    print(path)
    return 0


def cmd_export(args) -> int:
    import taichi_pile as tp
    from .io import lock
    from .io.export import EXTENSIONS

    run = tp.load_run(args.run_dir)
    out = Path(args.out) if args.out else run.path / "export" / f"{run.path.name}{EXTENSIONS[args.format]}"
    inside = out.resolve().is_relative_to(run.path.resolve())  # then it writes into the run
    with lock.locked(run.path, "export into it") if inside else contextlib.nullcontext():
        path = tp.export(run, out, format=args.format, frames=args.frames, progress=True)
    print(path)
    return 0


def cmd_bench(args) -> int:
    from .experiments.bench import run

    return run(args)


# ---- parser ----------------------------------------------------------------------------------


def _view_arguments(p) -> None:
    p.add_argument("--camera", default="pile", metavar="pile|all|grow|X0,Y0,X1,Y1",
                   help="pile (default): the final pile fills the frame, an inset shows the drop column; "
                        "all: the pile and the drop point; grow: the pile so far (the framing of the "
                        "movie `taichi-pile run` draws while it steps); or a box in metres")
    p.add_argument("--layout", choices=("rows", "columns"),
                   help="several runs: columns (left and right; the default for two) or rows (stacked)")
    p.add_argument("--events", action="store_true",
                   help="light up the analysed events (analysis.json, written when missing), with "
                        "captions and a timeline")
    p.add_argument("--reference-frame", choices=("lab", "drum"), default="lab",
                   help="lab (default), or drum: every frame turned by -omega t about the drum's centre "
                        "(the run's [container] of kind \"drum\"), so the drum stands still")


def build_parser() -> argparse.ArgumentParser:
    from . import __version__
    from .config import COLOUR_MODES

    p = argparse.ArgumentParser(prog="taichi-pile", description="2D granular deposition with stick-slip contacts")
    p.add_argument("--version", action="version", version=f"taichi-pile {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a deposition (default: the paper's polydisperse run)")
    r.add_argument("config", nargs="?", help="a TOML configuration (see examples/)")
    r.add_argument("--out", help="run directory (default: runs/<config name>, numbered if taken)")
    r.add_argument("--set", nargs="+", action="append", metavar="KEY=VALUE",
                   help="override dotted keys, e.g. --set material.mu_s=0.8 deposition.n_discs=100")
    r.add_argument("--overwrite", action="store_true", help="replace an existing run directory at --out")
    r.add_argument("--no-movie", action="store_true", help="do not write the movie")
    r.add_argument("--quiet", action="store_true", help="no start line and no progress bar (warnings, errors "
                   "and the summary still print)")
    r.add_argument("--show", action="store_true",
                   help="a window that shows the run as it steps (play, pause, step, scrub, click a disc); "
                        "the command ends when the run is done and the window is closed")
    r.add_argument("--resume", metavar="RUN_DIR", help="go on with an interrupted run from its latest checkpoint")
    r.add_argument("--start-from", metavar="RUN_DIR",
                   help="drop this run's discs onto the final pile of a complete run (layered deposits)")
    r.set_defaults(func=cmd_run)

    m = sub.add_parser("movie", help="render one run, or several side by side, into a movie (.mp4 or .gif)")
    m.add_argument("run_dir", nargs="+", help="run directories; two or more are shown side by side "
                   "on one time axis and at one scale (a shorter run holds its last frame)")
    m.add_argument("--colour-by", choices=COLOUR_MODES, metavar="MODE",
                   help=f"what the discs' colour shows: {', '.join(COLOUR_MODES)} "
                        "(default: the run's output.colour_by)")
    m.add_argument("--force-network", action="store_true",
                   help="draw the contact force network over the discs (line width ~ normal force)")
    m.add_argument("--fps", type=int, help="frames per second of the movie (default: the run's output.fps)")
    m.add_argument("--width", type=int, default=1280, help="movie width in pixels (default: 1280)")
    m.add_argument("--out", help="movie file, .mp4 or .gif (default: movies/<run name>[_<options>].mp4, "
                                 "e.g. rough_displacement.mp4)")
    m.add_argument("--overwrite", action="store_true", help="replace the movie file if it exists")
    _view_arguments(m)
    m.add_argument("--follow", action="store_true",
                   help="the frame starts small and grows with the pile, smoothly (with --camera pile)")
    m.add_argument("--from", dest="t_from", type=float, metavar="T0", help="first simulated time shown (s)")
    m.add_argument("--to", dest="t_to", type=float, metavar="T1", help="last simulated time shown (s)")
    m.add_argument("--speed", type=float, help="simulated seconds per second of movie, e.g. 0.1 for slow "
                   "motion; only stored frames are shown (each is held), none are invented between "
                   "snapshots: set output.snapshot_every finer for such a run")
    m.set_defaults(func=cmd_movie)

    s = sub.add_parser("still", help="one frame of a run, or of several side by side, as a PNG")
    s.add_argument("run_dir", nargs="+", help="run directories; two or more are shown side by side")
    s.add_argument("--time", type=float, help="simulated time of the frame (default: the final state)")
    s.add_argument("--out", required=True, help="PNG file")
    s.add_argument("--colour-by", choices=COLOUR_MODES)
    s.add_argument("--force-network", action="store_true")
    s.add_argument("--width", type=int, default=1280)
    s.add_argument("--frame", choices=("pile", "run"), default="pile",
                   help="frame the final pile tightly (default) or use the movie's frame (--camera)")
    _view_arguments(s)
    s.set_defaults(func=cmd_still)

    v = sub.add_parser("view", help="play a run directory in a window: space play/pause, arrows step, "
                                    "click or drag the timeline to scrub, click a disc for its id, speed, contacts")
    v.add_argument("run_dir")
    v.add_argument("--time", type=float, help="start at the frame nearest this simulated time (s), paused")
    v.add_argument("--width", type=int, default=960, help="picture width in pixels (default: 960)")
    v.add_argument("--colour-by", choices=COLOUR_MODES, metavar="MODE",
                   help="what the discs' colour shows (default: the run's output.colour_by)")
    v.add_argument("--camera", default="pile", metavar="pile|all|grow|X0,Y0,X1,Y1",
                   help="the framing, as for movie (default: pile)")
    v.add_argument("--screenshot", metavar="PNG",
                   help="save the window's first image to this PNG and close it")
    v.set_defaults(func=cmd_view)

    rp = sub.add_parser("report", help="write RUN_DIR/report.html: movie, stills, time series, analysis, "
                                       "events, parameters, provenance")
    rp.add_argument("run_dir")
    rp.add_argument("--width", type=int, default=960, help="movie and still width in pixels")
    rp.add_argument("--single-file", action="store_true",
                    help="write report_single.html instead: one file with its images and the movie in it "
                         "(base64), to send by mail")
    rp.set_defaults(func=cmd_report)

    a = sub.add_parser("analyze", help="measure a run: angle of repose, packing, contacts, events")
    a.add_argument("run_dir")
    a.set_defaults(func=cmd_analyze)

    w = sub.add_parser("sweep", help="run a parameter sweep (Dask) and plot angle of repose vs friction")
    w.add_argument("sweep", help="a sweep TOML (see examples/sweep_friction.toml)")
    w.add_argument("--workers", type=int, help="local worker processes (default: the cores)")
    w.add_argument("--scheduler", help="address of an existing Dask scheduler, tcp://host:port")
    w.add_argument("--out", help="sweep directory (default: from the sweep file)")
    w.set_defaults(func=cmd_sweep)

    x = sub.add_parser("export", help="write a run for OVITO, ParaView or LAMMPS (xyz, vtk, lammps-dump, lammps-data)")
    x.add_argument("run_dir")
    x.add_argument("--format", required=True, choices=("xyz", "vtk", "lammps-dump", "lammps-data"))
    x.add_argument("--frames", help="all (default), final (default for lammps-data), or T0:T1 in seconds")
    x.add_argument("--out", help="file to write (default: RUN_DIR/export/<run name>.<xyz|pvd|dump|data>)")
    x.set_defaults(func=cmd_export)

    from .experiments.bench import add_arguments as add_bench_arguments

    b = sub.add_parser("bench", help="print engine throughput on a dense bed and the paper run")
    add_bench_arguments(b)
    b.set_defaults(func=cmd_bench)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run a command; the project's own errors (bad input, a run that cannot go on) end in one
    line and exit status 2, anything else is a bug and shows its traceback."""
    from .analysis.report import AnalysisError
    from .config import ConfigError, StabilityWarning
    from .engine.errors import SimulationError
    from .experiments.sweep import SweepError
    from .io.snapshot import RunError
    from .progress import one_line
    from .viz.figures import PlotError
    from .viz.render import RenderError  # MovieError is a RenderError

    global _depositing
    _depositing = False
    args = build_parser().parse_args(argv)
    plain_format = warnings.formatwarning
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default", StabilityWarning)
            # every warning one line of its own, also in the middle of a progress bar
            warnings.formatwarning = lambda msg, cat, *a, **k: one_line(msg, cat)
            return args.func(args)
    except (ConfigError, RunError, SimulationError, SweepError, RenderError, PlotError, AnalysisError) as exc:
        return _error(str(exc))
    except KeyboardInterrupt:
        from .progress import end_line

        end_line()
        if _depositing:  # the deposition itself was stopped (after its checkpoint)
            print("taichi-pile: interrupted; the run directory is marked incomplete (a run goes on with "
                  "taichi-pile run --resume RUN_DIR)", file=sys.stderr)
        else:  # a movie, a still, an analysis: the run directory is as it was
            print("taichi-pile: interrupted; nothing partial was left (files are written whole or "
                  "not at all), the run directory is as it was", file=sys.stderr)
        return 130
    finally:
        warnings.formatwarning = plain_format


if __name__ == "__main__":
    sys.exit(main())
