"""Engine throughput: disc-steps per second for settling blocks of discs, both kernel modes,
and the wall time of the paper's run. A script that prints a table, not a timed test."""

from __future__ import annotations

import argparse
import math
import tempfile
import time
import warnings

import numpy as np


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


def measure(n: int, mode: str, steps: int, settle_steps: int) -> tuple[float, float]:
    """(disc-steps per second, wall seconds) for `steps` steps of a settling block."""
    import taichi_pile as tp

    cfg = tp.Config().replace(deposition={"n_discs": n}, numerics={"kernel_mode": mode})
    sim = tp.Simulation(cfg)
    for xi, yi, ri in zip(*settling_block(n)):
        sim.add_disc((xi, yi), ri)
    sim.advance(settle_steps)  # compiles, and lets the block land (contacts form)
    t0 = time.perf_counter()
    sim.advance(steps)
    sim.kinetic_energy()  # a read-back synchronises
    wall = time.perf_counter() - t0
    return n * steps / wall, wall


def paper_run() -> dict:
    import taichi_pile as tp

    with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the run's stability notes
        t0 = time.perf_counter()
        run = tp.deposit(tp.Config(), out=f"{tmp}/paper", progress=True)
        total = time.perf_counter() - t0
        s = run.summary
    return {"wall": total, "sim": s["wall_time_s"], "steps": s["steps"], "rate": s["disc_steps_per_s"]}


def main(argv: list[str] | None = None) -> int:
    import taichi_pile as tp

    p = argparse.ArgumentParser(prog="bench_engine")
    p.add_argument("--quick", action="store_true", help="N = 600 only")
    p.add_argument("--paper", action="store_true", help="also time the full paper run")
    args = p.parse_args(argv)
    warnings.simplefilter("ignore", tp.StabilityWarning)
    arch = tp.init()
    sizes = [(600, 20000, 20000), (10_000, 2000, 3000), (100_000, 200, 300)]
    if args.quick:
        sizes = sizes[:1]
    print(f"taichi-pile engine benchmark (arch = {arch}, f64, settling polydisperse blocks)")
    print(f"{'N':>8} {'mode':>9} {'steps':>7} {'wall s':>8} {'disc-steps/s':>14}")
    for n, steps, settle in sizes:
        for mode in ("serial", "parallel"):
            rate, wall = measure(n, mode, steps, settle)
            print(f"{n:>8} {mode:>9} {steps:>7} {wall:>8.3f} {rate:>14.3e}", flush=True)
    if args.paper:
        r = paper_run()
        print(f"\npaper run (600 polydisperse discs, 0.1 s interval, {r['steps']} steps): "
              f"{r['wall']:.1f} s wall ({r['sim']:.1f} s stepping, {r['rate']:.3e} disc-steps/s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
