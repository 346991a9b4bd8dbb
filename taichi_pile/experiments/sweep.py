"""Parameter sweeps: every (point, seed) a deposition run, as independent tasks on Dask.

A sweep file (SWEEP.toml):

    [sweep]
    name = "friction"                      # optional; the default output folder is runs/<name>
    base = "paper_polydisperse.toml"       # optional: a config file, relative to this file
    seeds = [0, 1, 2]                      # every point is run once per seed (default [0])
    out = "runs/sweep_friction"            # optional, relative to the current directory
    plot_x = "material.mu_s"               # optional: the x axis of the plot (default: the first key)

    [sweep.grid]                           # every combination of these values (Cartesian)
    "floor.mu_s" = [0.3, 0.6]

    [sweep.zip]                            # these lists go together, element by element
    "material.mu_s" = [0.2, 0.4, 0.8]
    "material.mu_d" = [0.16, 0.32, 0.64]

    [base]                                 # optional inline config (over `base` if both)
    deposition = { n_discs = 200 }

Keys are the dotted keys of Config.with_values (the CLI's --set). `[sweep.parameters]` is a
synonym of `[sweep.grid]`. The points are grid x zip.

Each (point, seed) writes its own run directory out/runs/<slug> and an analysis.json in it. A
run directory whose manifest says complete is not run again: an interrupted sweep started again
only runs what is missing (an incomplete run directory is removed and run again). The sweep
writes out/results.csv (one row per point and seed, rewritten as results come in) and
out/angle_vs_<key>.png (the paper's Figure 4: angle of repose against the swept value, mean over
seeds with the standard deviation as error bars).

Tasks run on a Dask LocalCluster on this machine (one single-threaded worker process per core,
or `workers`), or on an existing cluster given by its scheduler address; every worker needs
taichi_pile importable and the output folder on a shared file system.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import logging
import math
import os
import re
import shutil
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..analysis import SCHEMA, analyze_run, result_columns
from ..analysis import aggregate  # noqa: F401 - re-exported: sweeps are summarised with it
from ..config import Config, ConfigError, StabilityWarning
from ..io.atomic import write_json_atomic, write_text_atomic
from ..io.toml import read_toml
from ..io.rundir import load_run
from ..viz.figures import plot_angle_vs

# the columns of results.csv after the swept keys: the analysis schema's, between the run's
# own and its wall time
RESULT_COLUMNS = ["seed", "run", "status", *(f.key for f in SCHEMA if f.column), "wall_time"]


class SweepError(ValueError):
    """The sweep file is invalid. The message names the file and the key."""


@dataclass
class Sweep:
    path: Path | None
    name: str
    base: Config
    keys: list[str]
    points: list[dict[str, Any]]
    seeds: list[int]
    out: Path
    plot_x: str
    events: bool = True
    zipped: list[str] = field(default_factory=list)  # the [sweep.zip] keys (they move together)


def _fail(path, msg):
    raise SweepError(f"{path}: {msg}")


def load_sweep(path: str | Path, out: str | Path | None = None) -> Sweep:
    """Read and validate a sweep file; every point's config is built (and validated) here."""
    path = Path(path)
    data = read_toml(path, "sweep file", SweepError)
    sw = data.get("sweep")
    if not isinstance(sw, dict):
        _fail(path, "needs a [sweep] table")
    unknown = set(sw) - {"name", "base", "seeds", "out", "plot_x", "grid", "zip", "parameters", "events"}
    if unknown:
        _fail(path, f"sweep.{sorted(unknown)[0]}: unknown key; allowed: name, base, seeds, out, plot_x, "
                    f"grid, zip, parameters, events")
    unknown_top = set(data) - {"sweep", "base"}
    if unknown_top:
        _fail(path, f"{sorted(unknown_top)[0]}: unknown table; allowed: [sweep], [base]")
    base = Config()
    try:
        if "base" in sw:
            bp = Path(sw["base"])
            base = Config.from_toml(bp if bp.is_absolute() else path.parent / bp)
        if "base" in data:
            if not isinstance(data["base"], dict):
                _fail(path, "[base] must be a table of config keys")
            base = base.replace(**data["base"])
    except ConfigError as exc:
        _fail(path, f"base config: {exc}")
    grid = dict(sw.get("grid", {}))
    grid.update(sw.get("parameters", {}))
    zipped = dict(sw.get("zip", {}))
    for table, d in (("grid", grid), ("zip", zipped)):
        for k, v in d.items():
            if not isinstance(v, list) or not v:
                _fail(path, f"sweep.{table}.{k}: must be a non-empty list of values")
    lengths = {len(v) for v in zipped.values()}
    if len(lengths) > 1:
        _fail(path, f"sweep.zip: the lists must have the same length, got {sorted(lengths)}")
    keys = list(grid) + list(zipped)
    if not keys:
        _fail(path, "sweep: no parameter to sweep (add [sweep.grid] or [sweep.zip])")
    zip_rows = [dict(zip(zipped, vals)) for vals in zip(*zipped.values())] if zipped else [{}]
    points = []
    for combo in itertools.product(*grid.values()):
        for zr in zip_rows:
            points.append({**dict(zip(grid, combo)), **zr})
    with warnings.catch_warnings():  # the base config has warned already, if it does
        warnings.simplefilter("ignore", StabilityWarning)
        for p in points:
            try:
                base.with_values(p)
            except ConfigError as exc:
                _fail(path, f"point {p}: {exc}")
    seeds = sw.get("seeds", [0])
    if isinstance(seeds, int):
        seeds = list(range(seeds))
    if not isinstance(seeds, list) or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        _fail(path, "sweep.seeds: must be a list of integers (or a count)")
    name = str(sw.get("name", path.stem))
    out_dir = Path(out) if out is not None else Path(sw.get("out", Path("runs") / name))
    plot_x = sw.get("plot_x", keys[0])
    if plot_x not in keys:
        _fail(path, f"sweep.plot_x: {plot_x!r} is not a swept key ({', '.join(keys)})")
    return Sweep(path, name, base, keys, points, list(seeds), out_dir, plot_x, bool(sw.get("events", True)),
                 list(zipped))


def point_slug(params: dict[str, Any], seed: int) -> str:
    """A readable directory name of one point and seed, e.g. material.mu_s=0.5_seed=0."""
    parts = [f"{k}={v}" for k, v in params.items()] + [f"seed={seed}"]
    return re.sub(r"[^A-Za-z0-9_.=+-]", "-", "_".join(parts))


def _complete(run_dir: Path) -> bool:
    try:
        return bool(json.loads((run_dir / "manifest.json").read_text()).get("complete"))
    except (OSError, ValueError):
        return False


def run_point(base: dict[str, Any], params: dict[str, Any], seed: int, run_dir: str, events: bool = True,
              threads: int | None = 1) -> dict[str, Any]:
    """One task: run (unless complete already) and analyse one point; returns its CSV row.

    base: the base config as a dict (Config.to_dict()), so that the task is plain data.
    """
    import time

    run_dir = Path(run_dir)
    cfg = Config.from_dict(base).with_values(params).replace(seed=int(seed))
    status = "cached"
    wall = math.nan
    if not _complete(run_dir):
        if run_dir.exists():
            shutil.rmtree(run_dir)  # an interrupted run: start it again
        from ..engine import runtime
        from . import deposition

        if not runtime.is_initialised():
            runtime.init(arch=cfg.arch if cfg.arch != "gpu" else "gpu", threads=threads)
        t0 = time.time()
        deposition.deposit(cfg, out=run_dir, progress=False)
        wall = time.time() - t0
        status = "ran"
    run = load_run(run_dir)
    apath = run_dir / "analysis.json"
    res = None
    if status == "cached" and apath.exists():
        try:
            res = json.loads(apath.read_text())
        except ValueError:
            res = None
    if res is None or ("events" not in res and events):
        res = analyze_run(run, events=events)
        write_json_atomic(apath, res)
    if status == "cached":  # the time of the run that made it, as its summary says
        wall = float(run.summary["wall_time_s"])
    return {**params, **result_columns(res), "seed": int(seed), "run": str(run_dir), "status": status,
            "wall_time": wall}


def write_results(rows: list[dict[str, Any]], keys: list[str], path: Path) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys + RESULT_COLUMNS, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None or (isinstance(r.get(k), float) and math.isnan(r[k])) else r[k])
                    for k in keys + RESULT_COLUMNS})
    write_text_atomic(path, buf.getvalue())


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """results.csv back as dicts (numbers as float where they parse)."""
    rows = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            row = {}
            for k, v in r.items():
                try:
                    row[k] = float(v) if v != "" else math.nan
                except ValueError:
                    row[k] = v
            rows.append(row)
    return rows


def _client(workers: int | None, scheduler: str | None):
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise RuntimeError("sweeps need Dask distributed: pip install 'taichi-pile[distributed]' "
                           "(or pip install 'dask[distributed]')") from None
    if scheduler:
        return Client(scheduler), None
    n = workers or os.cpu_count() or 1
    # taichi_pile must be importable in the worker processes, also when it is not installed
    root = str(Path(__file__).resolve().parent.parent)
    pp = os.environ.get("PYTHONPATH", "")
    if root not in pp.split(os.pathsep):
        os.environ["PYTHONPATH"] = root + (os.pathsep + pp if pp else "")
    # Dask's own log lines (a worker shut down at Ctrl-C, heartbeats) are not the user's business:
    # errors only; taichi-pile's progress and one-line warnings say what happens
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    logging.getLogger("distributed").setLevel(logging.ERROR)
    return Client(cluster), cluster


def run_sweep(sweep_toml_path: str | Path, workers: int | None = None, scheduler: str | None = None,
              out: str | Path | None = None, progress: bool = True) -> Path:
    """Run every (point, seed) of a sweep file on Dask; returns the output folder holding
    results.csv and the angle plot. Points whose run directory is complete are not run again."""
    sw = load_sweep(sweep_toml_path, out=out)
    out_dir = sw.out.resolve()
    (out_dir / "runs").mkdir(parents=True, exist_ok=True)
    base = sw.base.to_dict()
    tasks = []
    for p in sw.points:
        for s in sw.seeds:
            tasks.append((p, s, str(out_dir / "runs" / point_slug(p, s))))
    n_done = sum(_complete(Path(t[2])) for t in tasks)
    if progress:
        print(f"sweep {sw.name}: {len(tasks)} runs ({len(sw.points)} points x {len(sw.seeds)} seeds), "
              f"{n_done} complete already; output {out_dir}", file=sys.stderr, flush=True)
    rows: dict[int, dict[str, Any]] = {}
    csv_path = out_dir / "results.csv"
    client, cluster = _client(workers, scheduler)  # says how to install Dask if it is missing
    from dask.distributed import as_completed

    errors = []
    started = time.perf_counter()
    try:
        futures = {}
        for k, (p, s, d) in enumerate(tasks):
            fut = client.submit(run_point, base, p, s, d, sw.events, 1, key=f"point-{k}-{Path(d).name}", pure=False)
            futures[fut] = k
        for fut in as_completed(futures):
            k = futures[fut]
            try:
                rows[k] = fut.result()
            except Exception as exc:  # noqa: BLE001 - one failed point does not stop the sweep
                p, s, d = tasks[k]
                errors.append(f"{Path(d).name}: {type(exc).__name__}: {exc}")
                rows[k] = {**p, "seed": s, "run": d, "status": f"failed: {type(exc).__name__}: {exc}"}
            write_results([rows[i] for i in sorted(rows)], sw.keys, csv_path)
            if progress:
                r = rows[k]
                print(f"  [{len(rows)}/{len(tasks)}] {Path(tasks[k][2]).name}: {r.get('status')}, "
                      f"angle {_f(r.get('angle_left'))} / {_f(r.get('angle_right'))} deg, "
                      f"{_eta(started, rows, tasks)}", file=sys.stderr, flush=True)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    ordered = [rows[i] for i in sorted(rows)]
    write_results(ordered, sw.keys, csv_path)
    together = sw.zipped if sw.plot_x in sw.zipped else []
    plot_angle_vs([r for r in ordered if not str(r.get("status", "")).startswith("failed")], sw.plot_x, sw.keys,
                  out_dir / f"angle_vs_{sw.plot_x}.png", title=f"{sw.name}: angle of repose", together=together)
    if errors:
        raise RuntimeError(f"{len(errors)} of {len(tasks)} sweep runs failed (see {csv_path}): " + "; ".join(errors))
    return out_dir


def _eta(started: float, rows: dict, tasks: list) -> str:
    """Elapsed and the time left, from the mean time of the runs made so far (cached points,
    which take no time, do not count)."""
    from ..progress import clock

    elapsed = time.perf_counter() - started
    ran = sum(1 for r in rows.values() if r.get("status") != "cached")
    left = len(tasks) - len(rows)
    eta = elapsed / ran * left if ran else (0.0 if not left else float("nan"))
    return f"elapsed {clock(elapsed)} ETA {clock(eta)}"


def _f(v) -> str:
    return "nan" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.2f}"
