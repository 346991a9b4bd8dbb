"""The engine against the per-core limit of its own physics: `taichi-pile bench` on the dense
bed and the hand-written C step of the same physics (the anchor folder's limit.c, which gives
the same positions to 1e-12 m), run in turn, size by size and thread count by thread count,
and their rates as a ratio (what holds across machines and evenings; the rates do not).

    python benchmarks/bench_anchor.py --anchor ../shared/bench/limit [--sizes 10000,100000,1000000]
                                      [--threads 1,2] [--rounds 2] [--modes serial,parallel]

The anchor folder is copied to a temporary folder and built there with gcc (its run.sh
`build`); the package itself knows nothing of it. Each row: the best of its rounds for each
code (each round the best of three stretches, as both codes time them).
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

STEPS = {10_000: 2000, 100_000: 300, 1_000_000: 40}  # the anchor's and the bench's counts


def build_anchor(anchor: Path, work: Path) -> Path:
    """limit.c and its bed, copied into `work` and built there; the folder of the program."""
    if not (anchor / "limit.c").is_file() or not (anchor / "run.sh").is_file():
        raise SystemExit(f"--anchor: {anchor} has no limit.c and run.sh")
    if shutil.which("gcc") is None:
        raise SystemExit("--anchor: gcc is needed to build limit.c (apt-get install gcc)")
    bed = anchor.parent / "dense_bed_10k.npz"
    if not bed.is_file():
        raise SystemExit(f"--anchor: the bed {bed} is missing (run.sh reads ../dense_bed_10k.npz)")
    folder = work / "limit"
    shutil.copytree(anchor, folder, ignore=shutil.ignore_patterns("limit", "bw", "*.bin", "results"))
    shutil.copy(bed, work / bed.name)
    subprocess.run(["bash", "run.sh", "build"], cwd=folder, check=True, stdout=subprocess.DEVNULL)
    return folder


def anchor_rate(folder: Path, n: int, threads: int) -> float:
    """The anchor's best disc-steps/s on the bed of n discs (10 warm-up steps, 3 stretches)."""
    out = subprocess.run(["./limit", "bed10k.bin", str(n // 10_000), str(threads), "10", str(STEPS[n]), "3"],
                         cwd=folder, check=True, capture_output=True, text=True).stdout
    best = re.search(r"best ([0-9.eE+-]+) disc-steps/s", out)
    if best is None:
        raise SystemExit(f"the anchor printed no rate:\n{out}")
    return float(best.group(1))


def engine_rates(n: int, threads: int, modes: str, work: Path) -> dict[str, float]:
    """`taichi-pile bench` on the bed of n discs on `threads` threads: best rate per kernel mode."""
    out = work / f"bench_{n}_{threads}.json"
    subprocess.run([sys.executable, "-m", "taichi_pile.cli", "bench", "--sizes", str(n), "--modes", modes,
                    "--threads", str(threads), "--bed-only", "--json", str(out)], check=True,
                   stdout=subprocess.DEVNULL)
    return {r["mode"]: r["rate"] for r in json.loads(out.read_text())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--anchor", type=Path, required=True, help="the anchor's folder (limit.c, run.sh)")
    ap.add_argument("--sizes", default="10000,100000,1000000")
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--modes", default="serial,parallel")
    args = ap.parse_args(argv)
    sizes = [int(float(s)) for s in args.sizes.split(",")]
    unknown = [n for n in sizes if n not in STEPS]
    if unknown:
        raise SystemExit(f"--sizes: the anchor times {', '.join(map(str, STEPS))}; got {unknown}")
    threads = [int(t) for t in args.threads.split(",")]
    modes = args.modes.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        folder = build_anchor(args.anchor.resolve(), Path(tmp))
        print(f"{'N':>9} {'threads':>7} {'C anchor':>11} " + " ".join(f"{m:>11} {'ratio':>6}" for m in modes))
        for n in sizes:
            for t in threads:
                c, ours = 0.0, {m: 0.0 for m in modes}
                for _ in range(args.rounds):  # in turn: the anchor, then the engine
                    c = max(c, anchor_rate(folder, n, t))
                    for m, rate in engine_rates(n, t, args.modes, Path(tmp)).items():
                        ours[m] = max(ours[m], rate)
                print(f"{n:>9} {t:>7} {c:>11.3e} " + " ".join(f"{ours[m]:>11.3e} {ours[m] / c:>6.2f}" for m in modes),
                      flush=True)
    print("disc-steps/s, the best of each code's rounds; ratio: taichi-pile / anchor")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
