"""Engine throughput where users feel it: a dense settled bed at 1e4, 1e5 and 1e6 discs in both
kernel modes, free flight as its own labelled row, and the paper's run whole, with where the
time goes. A script that prints a table (`taichi-pile bench`), not a timed test.

The bed (data/dense_bed_10k.npz, from LAMMPS with the paper's materials: 10,000 polydisperse
discs at rest on the floor, packing about 0.83, periodic in x with period 7 m) is replicated k
times side by side in x, as LAMMPS `replicate k 1 1` does: the copies interlock and only the
two outer edges are free. It is built with Simulation.add_discs, whose time is reported.
Where the serial kernel steps its lanes on two threads, the bed is timed again on one
(Simulation.lane_threads = 1): what the second core is worth.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

BED = Path(__file__).parent / "data" / "dense_bed_10k.npz"
SIZES = (10_000, 100_000, 1_000_000)
# steps measured per size: each row is a few times 1e7 disc-steps
STEPS = {10_000: 2000, 100_000: 300, 1_000_000: 40}
# each row times its steps this many times in a row and reports the best and the median: on
# a shared machine another process can take a CPU for part of one stretch, and the best is the
# engine's own speed (what timeit reports); the median says how much the machine took
REPEATS = 3


def settling_block(n: int, seed: int = 0):
    """The paper's materials: n polydisperse discs on a loose lattice just above the floor."""
    cols = max(1, int(math.sqrt(n) * 2))
    spacing = 0.052
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    x = (k % cols) * spacing + rng.uniform(-1e-3, 1e-3, n)
    y = 0.026 + (k // cols) * spacing
    r = rng.uniform(0.0075, 0.025, n)
    return x, y, r


def dense_bed(n: int, path: Path = BED) -> dict[str, np.ndarray]:
    """The shared bed replicated side by side in x up to n discs (n a multiple of its size)."""
    with np.load(path) as bed:
        pos, r, v, m, period = (bed[k] for k in ("position", "radius", "velocity", "mass", "period_x"))
    copies = int(math.ceil(n / len(r)))
    if copies * len(r) != n:
        raise ValueError(f"n: the bed holds {len(r)} discs; n must be a multiple of it, got {n}")
    shift = np.repeat(np.arange(copies) * float(period), len(r))
    return {
        "positions": np.tile(pos, (copies, 1)) + np.c_[shift, np.zeros(n)],
        "radii": np.tile(r, copies),
        "velocities": np.tile(v, (copies, 1)),
        "masses": np.tile(m, copies),
    }


def _config(n: int, mode: str):
    import taichi_pile as tp

    # the bed was made with mu = 0.5 for static and dynamic friction, as LAMMPS has one mu
    return tp.Config().replace(deposition={"n_discs": n}, numerics={"kernel_mode": mode},
                               material={"mu_s": 0.5, "mu_d": 0.5})


def measure_bed(n: int, mode: str, steps: int, profile: bool = False, lane_threads: int | None = None) -> dict:
    """Build the bed of n discs, warm up (compilation, first rebuild), time `steps` steps.
    lane_threads: Simulation.lane_threads (1: the serial kernel's lanes on one thread)."""
    import taichi_pile as tp

    sim = tp.Simulation(_config(n, mode))
    sim.lane_threads = lane_threads
    bed = dense_bed(n)
    t0 = time.perf_counter()
    sim.add_discs(**bed)  # includes compiling its two kernels, once a process
    build = time.perf_counter() - t0
    sim.advance(10)  # compiles, and builds the lists once
    contacts = sim.contact_count()
    row = {"n": n, "mode": mode, "threads": sim.stepping_threads, "contacts_per_disc": contacts / n,
           "build_s": build, **_timed(sim, n, steps)}
    if profile:
        p = sim.profile(max(10, steps // 4))
        row["profile"] = p
    return row


def measure_free_flight(n: int, mode: str, steps: int) -> dict:
    """n discs falling apart in the air (no contacts): the cheapest case, labelled as such."""
    import taichi_pile as tp

    sim = tp.Simulation(_config(n, mode))
    x, y, r = settling_block(n)
    sim.add_discs(np.c_[x * 2.0, y * 2.0 + 50.0], r)
    sim.advance(10)
    timed = _timed(sim, n, steps)
    return {"n": n, "mode": mode, "threads": sim.stepping_threads,
            "contacts_per_disc": sim.contact_count() / n, "build_s": math.nan, **timed}


def _timed(sim, n: int, steps: int) -> dict:
    """`steps` steps REPEATS times in a row: the best stretch's wall time and rate, and the
    median rate."""
    walls = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        sim.advance(steps)
        sim.kinetic_energy()  # a read-back synchronises
        walls.append(time.perf_counter() - t0)
    wall = min(walls)
    return {"steps": steps, "wall_s": wall, "rate": n * steps / wall,
            "median_rate": n * steps / float(np.median(walls))}


def paper_run(movie: bool = True) -> dict:
    """The paper's run with the defaults, as `taichi-pile run` does it, timed part by part."""
    import taichi_pile as tp

    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the run's stability notes
        t0 = time.perf_counter()
        run = tp.deposit(tp.Config(), out=f"{tmp}/paper", progress=True)
        sim_wall = time.perf_counter() - t0
        t1 = time.perf_counter()
        if movie:
            tp.write_movie(run, f"{tmp}/paper.mp4", progress=False)
        movie_wall = time.perf_counter() - t1
        s = run.summary
    return {"total": sim_wall + movie_wall, "deposit": sim_wall, "stepping": s["wall_time_s"],
            "movie": movie_wall, "steps": s["steps"], "rate": s["disc_steps_per_s"],
            "builds": s["neighbour_builds"], "profile": s.get("profile")}


def _threads() -> str:
    import taichi as ti

    from ..engine import runtime

    if runtime.current_arch() != "cpu":
        return runtime.current_arch()
    return str(ti.lang.impl.current_cfg().cpu_max_num_threads)


def _print_row(r: dict, threads: str, label: str = "dense bed") -> None:
    build = f"{r['build_s']:8.2f}" if not math.isnan(r["build_s"]) else f"{'-':>8}"
    print(f"{label:<12} {r['n']:>9} {r['mode']:>9} {threads:>7} {r['contacts_per_disc']:>8.2f} {build} "
          f"{r['steps']:>6} {r['wall_s']:>8.2f} {r['rate']:>13.3e} {r['median_rate']:>10.3e} "
          f"{1e9 / r['rate']:>8.1f}", flush=True)


def _print_profile(r: dict) -> None:
    p = r["profile"]
    total = sum(p["seconds"].values())
    parts = "  ".join(f"{k} {100 * v / total:4.1f}%" for k, v in p["seconds"].items())
    print(f"{'':<12} {'':>9} profile over {p['steps']} steps: {parts}  ({p['rebuilds']} rebuilds)")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The options of `taichi-pile bench` (and benchmarks/bench_engine.py)."""
    p.add_argument("--sizes", default=",".join(str(s) for s in SIZES),
                   help="bed sizes, multiples of 10000 (default 10000,100000,1000000)")
    p.add_argument("--modes", default="serial,parallel", help="kernel modes (default both)")
    p.add_argument("--quick", action="store_true", help="10,000 discs only")
    p.add_argument("--profile", action="store_true", help="also time each phase of a step")
    p.add_argument("--paper", action="store_true", help="also time the paper run whole (minutes)")
    p.add_argument("--threads", type=int, default=None,
                   help="CPU threads for Taichi's pool and the serial kernel's lanes (default: all cores, "
                        "the lanes' threads measured)")
    p.add_argument("--bed-only", action="store_true", help="the dense bed alone: no free-flight rows")
    p.add_argument("--json", metavar="FILE", default=None, help="also write the dense-bed rows to FILE as JSON")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="bench_engine", description=__doc__.split("\n\n")[0])
    add_arguments(p)
    return run(p.parse_args(argv))


def run(args: argparse.Namespace) -> int:
    import taichi_pile as tp
    from ..engine.lanes import LANES

    warnings.simplefilter("ignore", tp.StabilityWarning)
    warnings.simplefilter("ignore", RuntimeWarning)  # the bed's rest overlaps and stability notes
    if args.threads is not None and args.threads < 1:
        raise SystemExit(f"--threads: must be >= 1, got {args.threads}")
    arch = tp.init(threads=args.threads)
    threads = _threads()
    lane_threads = None if args.threads is None else min(args.threads, LANES)
    rows = []
    sizes = [10_000] if args.quick else [int(float(s)) for s in args.sizes.split(",")]
    modes = args.modes.split(",")
    print(f"taichi-pile engine benchmark: arch = {arch}, f64, threads = {threads}")
    print(f"disc-steps/s: the best of {REPEATS} stretches of `steps` steps in a row (wall s: its "
          f"time), and their median")
    print(f"{'case':<12} {'N':>9} {'mode':>9} {'threads':>7} {'contacts':>8} {'build s':>8} "
          f"{'steps':>6} {'wall s':>8} {'disc-steps/s':>13} {'median':>10} {'ns/disc':>8}")
    for n in sizes:
        steps = STEPS.get(n, max(10, int(2e7 / n)))
        for mode in modes:
            r = measure_bed(n, mode, steps, profile=args.profile, lane_threads=lane_threads)
            _print_row(r, str(r["threads"]))
            rows.append(r)
            if args.profile:
                _print_profile(r)
            if mode == "serial" and r["threads"] == LANES and args.threads is None:  # what the second core is worth
                one = measure_bed(n, mode, steps, lane_threads=1)
                _print_row(one, str(one["threads"]))
                rows.append(one)
                print(f"{'':<12} {'':>9} the serial kernel on {LANES} threads: {r['rate'] / one['rate']:.2f}x "
                      f"its rate on one")
    if args.json:
        Path(args.json).write_text(json.dumps([{k: v for k, v in r.items() if k != "profile"} for r in rows]))
    for mode in () if args.bed_only else modes:
        r = measure_free_flight(10_000, mode, 2000)
        _print_row(r, str(r["threads"]), label="free flight")
    if args.paper:
        r = paper_run()
        print(f"\npaper run (600 polydisperse discs, 0.1 s interval, {r['steps']} steps, "
              f"{r['builds']} neighbour rebuilds): {r['total']:.1f} s whole = deposit {r['deposit']:.1f} s "
              f"(stepping {r['stepping']:.1f} s, {r['rate']:.3e} disc-steps/s) + movie {r['movie']:.1f} s")
        if r["profile"]:
            print("  where the deposit's time went: " + ", ".join(
                f"{k.removesuffix('_s').replace('_', ' ')} {v:.1f} s" for k, v in r["profile"].items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
