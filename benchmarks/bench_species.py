"""What species cost: the dense bed (taichi_pile/experiments/bench.py) stepped as one species
and as two (every disc drawn at random, half each, the pair table compiled in and every
contact looking its material up), in turn, a few rounds; and optionally the paper's run with
its 600 discs split between two species of the paper's material.

    python benchmarks/bench_species.py [--sizes 10000,100000] [--rounds 3] [--paper]

Prints disc-steps per second of each and their ratio. Two species of one material step the
same numbers as one (tests/test_species.py), so the difference is the lookup alone.
"""

from __future__ import annotations

import argparse
import platform
import time
import warnings

import numpy as np


def species_config(n: int, mode: str, species: int):
    from taichi_pile.experiments.bench import _config

    cfg = _config(n, mode)
    if species == 1:
        return cfg
    names = [f"s{k}" for k in range(species)]
    return cfg.replace(species=[{"name": name} for name in names],
                       deposition={"species": {name: 1.0 / species for name in names}})


def bed_rate(n: int, mode: str, species: int, steps: int) -> float:
    import taichi_pile as tp
    from taichi_pile.experiments.bench import _timed, dense_bed

    sim = tp.Simulation(species_config(n, mode, species))
    bed = dense_bed(n)
    kinds = np.random.default_rng(0).integers(0, species, size=n) if species > 1 else None
    sim.add_discs(**bed, species=kinds)
    sim.advance(10)
    return _timed(sim, n, steps)["rate"]


def paper_wall(species: int) -> float:
    import taichi_pile as tp
    import tempfile

    cfg = species_config(600, "auto", species).replace(output={"movie": False})
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        tp.deposit(cfg, out=f"{tmp}/run", progress=False)
        return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10000,100000")
    ap.add_argument("--mode", default="auto", choices=("auto", "serial", "parallel"))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--paper", action="store_true", help="also time the paper's run with two species")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    import taichi_pile as tp
    from taichi_pile.experiments.bench import STEPS

    tp.init(arch="cpu")
    print(f"# {platform.processor() or platform.machine()}, taichi-pile {tp.__version__}, mode {args.mode}")
    print("| N | 1 species (disc-steps/s) | 2 species | 2 / 1 |")
    print("|---|---|---|---|")
    for n in (int(s) for s in args.sizes.split(",") if s.strip()):  # --sizes "": the paper run alone
        one, two = [], []
        for _ in range(args.rounds):  # in turn, so that a busy stretch of the machine hits both
            one.append(bed_rate(n, args.mode, 1, STEPS.get(n, 300)))
            two.append(bed_rate(n, args.mode, 2, STEPS.get(n, 300)))
        print(f"| {n:,} | {max(one):.3e} | {max(two):.3e} | {max(two) / max(one):.3f} |", flush=True)
    if args.paper:
        walls = {1: [], 2: []}
        for _ in range(args.rounds):
            for species in (1, 2):
                walls[species].append(paper_wall(species))
        print(f"paper run (600 discs, no movie): 1 species {min(walls[1]):.1f} s, 2 species "
              f"{min(walls[2]):.1f} s, ratio {min(walls[2]) / min(walls[1]):.3f} (best of {args.rounds})")


if __name__ == "__main__":
    main()
