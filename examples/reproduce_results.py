"""Rerun every experiment behind the README's results table and rewrite the table.

    python examples/reproduce_results.py                       # 600 discs, 3 seeds: the README's table
    python examples/reproduce_results.py --seeds 5             # more seeds
    python examples/reproduce_results.py --small --readme none --markdown /tmp/table.md
                                                               # a check that it works (under a minute)

The experiments: the paper's deposition (examples/paper_monodisperse.toml and
examples/paper_polydisperse.toml, MODEL.md section 7), seeds 0 .. N-1 each, every run analysed
by taichi_pile.analysis.analyze_run with its events. For each kind of pile the table gives, over
the seeds, the mean and the sample standard deviation (ddof 1) of:

- the angle of repose of the left and of the right flank, and their mean;
- the packing fraction of the core and psi6 (mean |psi6| over the pile);
- the contact-orientation peaks (the peaks each seed's orientation distribution has, and in how
  many of the seeds);
- the mean size of the internal landslides (discs) and the number of internal rearrangements;
- the floor's load over the discs' weight.

With one seed there is no spread and the table says so. A run directory that is complete
already (OUT/<kind>_s<seed>) is reused, not rerun: delete OUT to start again.

Written: OUT/results.json (every run's numbers and the statistics), OUT/results_per_seed.md
(one row a run), the table as markdown
(--markdown, default OUT/results_table.md) and, with --readme PATH (default: the README.md next
to examples/), the table rewritten in place between the lines `<!-- results-table -->` and
`<!-- /results-table -->` of that file (--readme none: not at all). --small (a few discs, one
seed, a coarse frame interval) checks that the script works, not the numbers, and writes no
README unless --readme is given.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

import taichi_pile as tp
from taichi_pile.analysis import analyze_run

EXAMPLES = Path(__file__).resolve().parent
README = EXAMPLES.parent / "README.md"
KINDS = {"mono": ("monodisperse (3 cm)", EXAMPLES / "paper_monodisperse.toml"),
         "poly": ("polydisperse (1.5-5 cm)", EXAMPLES / "paper_polydisperse.toml")}
BEGIN, END = "<!-- results-table -->", "<!-- /results-table -->"
SMALL_DISCS = 80


def config(kind: str, seed: int, small: bool) -> tp.Config:
    cfg = tp.Config.from_toml(KINDS[kind][1]).replace(seed=seed, output={"movie": False})
    if small:  # a few discs from low down, few frames: minutes of simulated time become seconds
        cfg = cfg.replace(deposition={"n_discs": SMALL_DISCS, "drop_point": [0.0, 1.0], "final_settle_max": 2.0},
                          output={"snapshot_every": 0.1})
    return cfg


def cpu_name() -> str:
    """The CPU's model name (Linux), else the machine type."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.machine() or "an unknown CPU"


def run_or_load(cfg: tp.Config, path: Path, sim) -> tp.Run:
    try:
        return tp.load_run(path)
    except tp.RunError:
        if path.exists():  # an interrupted run: start it again
            shutil.rmtree(path)
        return tp.deposit(cfg, out=path, progress=False, simulation=sim.reset(cfg))


def numbers(res: dict) -> dict:
    """The table's numbers of one analyze_run result (None where a run has none)."""
    f = res["final"]
    ev = (res.get("events") or {}).get("summary", {})
    land, rearr = ev.get("internal_landslide", {}), ev.get("internal_rearrangement", {})
    load = (f.get("base_pressure") or {}).get("load_over_weight")
    return {"angle_left": f.get("angle_left"), "angle_right": f.get("angle_right"), "angle_mean": f.get("angle_mean"),
            "packing": f.get("packing_fraction"), "psi6": f.get("psi6"),
            "peaks": [round(p) for p in (f.get("orientation") or {}).get("peaks", [])],
            "landslide_mean": land.get("mean_size"), "landslides": land.get("count"),
            "rearrangements": rearr.get("count"), "load_over_weight": load}


def stats(values) -> dict:
    """Mean, sample standard deviation (ddof 1), min and max of the finite values."""
    v = np.array([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    if not len(v):
        return {"n": 0, "mean": None, "std": None, "min": None, "max": None}
    return {"n": int(len(v)), "mean": float(v.mean()), "std": float(v.std(ddof=1)) if len(v) > 1 else None,
            "min": float(v.min()), "max": float(v.max())}


def fmt(s: dict, spec: str) -> str:
    if s["mean"] is None:
        return "-"
    m = format(s["mean"], spec)
    return m if s["std"] is None else f"{m} ± {format(s['std'], spec)}"


def peaks_text(per_seed: list[list[int]]) -> str:
    """The orientation peaks (deg) and in how many seeds each is found; peaks within 5 deg of
    each other count as one."""
    n = len(per_seed)
    groups: list[tuple[list[int], set[int]]] = []  # (the peaks, the seeds that have one)
    for seed, peaks in enumerate(per_seed):
        for p in peaks:
            for g, who in groups:
                if abs(np.mean(g) - p) <= 5:
                    g.append(p)
                    who.add(seed)
                    break
            else:
                groups.append(([p], {seed}))
    none = sum(1 for p in per_seed if not p)
    if not groups:
        return f"none ({n}/{n} seeds)"
    groups.sort(key=lambda gw: np.mean(gw[0]))
    if all(len(who) == n for _, who in groups):
        return ", ".join(f"{np.mean(g):.0f}" for g, _ in groups) + f" deg ({n}/{n} seeds)"
    text = ", ".join(f"{np.mean(g):.0f} ({len(who)}/{n})" for g, who in groups) + " deg (seeds with the peak)"
    return text + (f"; none in {none}/{n}" if none else "")


ROWS = [  # (row name, the cell of one kind from its statistics)
    ("angle of repose, left / right (deg)",
     lambda s: f"{fmt(s['angle_left'], '.1f')} / {fmt(s['angle_right'], '.1f')}"),
    ("angle of repose, mean of the flanks (deg)", lambda s: fmt(s["angle_mean"], ".1f")),
    ("packing fraction of the core, psi6", lambda s: f"{fmt(s['packing'], '.3f')}, {fmt(s['psi6'], '.2f')}"),
    ("contact-orientation peaks", lambda s: s["peaks"]),
    ("mean internal landslide (discs) / internal rearrangements",
     lambda s: f"{fmt(s['landslide_mean'], '.0f')} / {fmt(s['rearrangements'], '.0f')}"),
    ("floor load / weight of the discs", lambda s: fmt(s["load_over_weight"], ".3f")),
]


def table(summary: dict) -> str:
    kinds = [k for k in KINDS if k in summary["stats"]]
    seeds, n_discs = summary["seeds"], summary["n_discs"]
    spread = "mean ± standard deviation (ddof 1) over the seeds" if seeds > 1 else "one seed: no spread"
    head = f"| {n_discs} discs, seeds 0-{seeds - 1} |" if seeds > 1 else f"| {n_discs} discs, seed 0 |"
    lines = [head + "".join(f" {KINDS[k][0]} |" for k in kinds), "|---|" + "---|" * len(kinds)]
    for name, cell in ROWS:
        lines.append(f"| {name} |" + "".join(f" {cell(summary['stats'][k])} |" for k in kinds))
    lines += ["", f"taichi-pile {summary['version']}, {seeds} seed{'s' if seeds > 1 else ''} each, {spread}; "
              f"`python examples/reproduce_results.py{' --small' if summary['small'] else ''}"
              f"{f' --seeds {seeds}' if seeds != 3 and not summary['small'] else ''}` "
              f"({summary['date']}, {summary['wall_time_s'] / 60:.1f} min of wall time on {summary['machine']})."]
    return "\n".join(lines) + "\n"


def _f(x, spec: str = ".1f") -> str:
    return "-" if x is None else format(x, spec)


def per_seed_table(summary: dict) -> str:
    """One row a run: the numbers behind the table's statistics."""
    lines = ["| run | angle left / right (deg) | mean (deg) | core packing | psi6 | orientation peaks (deg) "
             "| landslides: count, mean size | rearrangements | floor load / weight | run's wall time (s) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for key, r in summary["runs"].items():
        peaks = ", ".join(str(p) for p in r["peaks"]) or "none"
        lines.append(f"| {key} | {_f(r['angle_left'])} / {_f(r['angle_right'])} | {_f(r['angle_mean'])} "
                     f"| {_f(r['packing'], '.3f')} | {_f(r['psi6'], '.2f')} | {peaks} "
                     f"| {_f(r['landslides'], 'd')}, {_f(r['landslide_mean'], '.1f')} | {_f(r['rearrangements'], 'd')} "
                     f"| {_f(r['load_over_weight'], '.4f')} | {_f(r.get('run_wall_time_s'), '.0f')} |")
    return "\n".join(lines) + "\n"


def rewrite_readme(path: Path, text: str) -> None:
    """Replace what lies between the results-table markers of `path` by `text`."""
    src = path.read_text()
    a, b = src.find(BEGIN), src.find(END)
    if a < 0 or b < a:
        raise SystemExit(f"{path}: no '{BEGIN}' ... '{END}' markers to write the table between")
    path.write_text(src[:a + len(BEGIN)] + "\n" + text + src[b:])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3, help="seeds 0 .. N-1 of each kind (default 3)")
    ap.add_argument("--small", action="store_true",
                    help=f"{SMALL_DISCS} discs, one seed: checks the script, not the numbers")
    ap.add_argument("--kinds", nargs="+", choices=sorted(KINDS), default=list(KINDS))
    ap.add_argument("--out", type=Path, default=None,
                    help="run directories and results.json (default runs/reproduce[_small])")
    ap.add_argument("--markdown", type=Path, default=None, help="the table as markdown (default OUT/results_table.md)")
    ap.add_argument("--readme", default=None, help="file whose results-table markers get the table "
                    "(default: README.md, not with --small; 'none': no file)")
    ap.add_argument("--no-events", action="store_true", help="skip the event detection (no landslide row)")
    args = ap.parse_args(argv)
    seeds = 1 if args.small else args.seeds
    out = args.out or Path("runs/reproduce_small" if args.small else "runs/reproduce")
    readme = None if args.readme == "none" or (args.readme is None and args.small) else Path(args.readme or README)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    sim, runs, per_kind = None, {}, {}
    for kind in args.kinds:
        per_kind[kind] = []
        for seed in range(seeds):
            cfg = config(kind, seed, args.small)
            sim = sim or tp.Simulation(cfg)
            t = time.perf_counter()
            run = run_or_load(cfg, out / f"{kind}_s{seed}", sim)
            res = analyze_run(run, events=not args.no_events)
            (Path(run.path) / "analysis.json").write_text(json.dumps(res))
            nums = numbers(res)
            nums["wall_time_s"] = time.perf_counter() - t  # this call's: the run (unless reused) and its analysis
            nums["run_wall_time_s"] = json.loads((Path(run.path) / "summary.json").read_text()).get("wall_time_s")
            per_kind[kind].append(nums)
            runs[f"{kind}_s{seed}"] = nums
            print(f"{kind} seed {seed}: angles {_f(nums['angle_left'])} / {_f(nums['angle_right'])} deg, packing "
                  f"{_f(nums['packing'], '.3f')}, psi6 {_f(nums['psi6'], '.2f')} ({nums['wall_time_s']:.0f} s)",
                  flush=True)
    st = {}
    for kind, rows in per_kind.items():
        st[kind] = {k: stats([r[k] for r in rows]) for k in rows[0]
                    if k not in ("peaks", "wall_time_s", "run_wall_time_s")}
        st[kind]["peaks"] = peaks_text([r["peaks"] for r in rows])
    wall = time.perf_counter() - t0
    summary = {"version": tp.__version__, "seeds": seeds, "small": args.small,
               "n_discs": config(args.kinds[0], 0, args.small).deposition.n_discs,
               "date": datetime.now(timezone.utc).strftime("%Y-%m-%d"), "wall_time_s": wall,
               "machine": f"{cpu_name()}, {os.cpu_count()} cores, one process", "runs": runs, "stats": st}
    text = table(summary)
    (out / "results.json").write_text(json.dumps(summary, indent=1))
    md = args.markdown or out / "results_table.md"
    md.parent.mkdir(parents=True, exist_ok=True)
    md.write_text(text)
    (out / "results_per_seed.md").write_text(per_seed_table(summary))
    if readme is not None:
        rewrite_readme(readme, text)
    print(text)
    print(f"wrote {out / 'results.json'}, {md}" + (f", {readme}" if readme else "") + f" ({wall:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
