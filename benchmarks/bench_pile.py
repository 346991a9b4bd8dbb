"""Disc-steps per second on a settled paper pile: the state the paper run spends most of its steps
in (a few hundred discs at rest, about three contacts each), with none of the run's frames,
releases or start-up. Steadier than timing the whole run on a shared machine, so it is the one
used to compare two versions of the engine: run it from each tree, alternately.

    python benchmarks/bench_pile.py runs/paper_polydisperse/final.npz [--steps 20000] [--repeats 7]

Prints the best and the median of `repeats` advances of `steps` steps (serial kernel).
"""

import argparse
import time
import warnings

import taichi_pile as tp


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("pile", help="a final.npz (or frame) of a finished run")
    p.add_argument("--steps", type=int, default=20000)
    p.add_argument("--repeats", type=int, default=7)
    args = p.parse_args()
    pile = tp.Snapshot.from_npz(args.pile)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sim = tp.Simulation(tp.Config(), capacity=pile.n_discs)
        sim.add_discs(pile.position, pile.radius, velocities=pile.velocity, masses=pile.mass)
    sim.restore_contacts(pile.contacts)
    sim.advance(args.steps)  # compiles, and lets the restored pile take up its forces
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        sim.advance(args.steps)
        times.append(time.perf_counter() - t0)
    times.sort()
    work = pile.n_discs * args.steps
    print(f"{pile.n_discs} discs, {sim.contact_count()} contacts: best {work / times[0]:.3e}, "
          f"median {work / times[len(times) // 2]:.3e} disc-steps/s")


if __name__ == "__main__":
    main()
