"""How long the paper's pile takes to come to rest: deposition.relax_tolerance on a paper run.

    python examples/relax_time.py                          # polydisperse, seed 0, tolerance 1e-3
    python examples/relax_time.py --kind mono --tol 1e-4 --out runs/relax_mono

One deposition of the paper (examples/paper_<kind>.toml) with deposition.relax_tolerance = TOL:
after the engine's settling criterion (MODEL.md section 7) it goes on until the floor carries
the discs' weight within TOL, at most final_settle_max (10 s) more. Up to settling the run is
the paper run of the same seed bit for bit; the frames (every 0.05 s) go on through the
relaxation. From them: the floor's load error |F_floor - M g| / (M g), the kinetic energy and the
largest disc speed against the time after settling, printed, written to OUT/relax.json and
drawn in --figure (default OUT/relax.png).
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

import numpy as np

import taichi_pile as tp

EXAMPLES = Path(__file__).resolve().parent


def floor_error(snap, g: float) -> float:
    c = snap.contacts
    load = float(np.asarray(c.normal_force, dtype=float)[c.j == -1].sum())
    weight = float(snap.mass.sum()) * g
    return abs(load - weight) / weight


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kind", choices=["mono", "poly"], default="poly")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tol", type=float, default=1e-3)
    ap.add_argument("--discs", type=int, default=None, help="fewer discs than the paper's 600 (a check)")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--figure", type=Path, default=None)
    args = ap.parse_args(argv)
    out = args.out or Path(f"runs/relax_{args.kind}_s{args.seed}")
    cfg = tp.Config.from_toml(EXAMPLES / f"paper_{args.kind}disperse.toml").replace(
        seed=args.seed, output={"movie": False}, deposition={"relax_tolerance": args.tol})
    if args.discs:
        cfg = cfg.replace(deposition={"n_discs": args.discs})
    t0 = time.perf_counter()
    try:
        run = tp.load_run(out)
    except tp.RunError:
        if out.exists():
            shutil.rmtree(out)
        run = tp.deposit(cfg, out=out, progress=False)
    wall = time.perf_counter() - t0
    summary = json.loads((out / "summary.json").read_text())
    relax = summary["relax"]
    g = float(np.hypot(*cfg.gravity))
    t_end = float(run.final.time)
    t_settled = t_end - float(relax["seconds_after_settling"])
    rows = []
    for k in range(len(run.snapshots)):
        s = run.snapshots[k]
        if s.time < t_settled - 1.0 or s.n_discs < cfg.deposition.n_discs:
            continue
        v = np.hypot(*s.velocity.T) if s.n_discs else np.zeros(0)
        rows.append({"t_after_settling": float(s.time - t_settled), "floor_error": floor_error(s, g),
                     "kinetic_energy": float(s.kinetic_energy()), "max_speed": float(v.max())})
    res = {"kind": args.kind, "seed": args.seed, "tolerance": args.tol, "n_discs": cfg.deposition.n_discs,
           "settled_at_s": t_settled, "relax": relax, "wall_time_s": summary.get("wall_time_s", wall),
           "frames": rows}
    (out / "relax.json").write_text(json.dumps(res, indent=1))
    for r in rows[:: max(1, len(rows) // 25)] + rows[-1:]:
        print(f"t - t_settled {r['t_after_settling']:7.2f} s  floor error {r['floor_error']:.2e}  "
              f"E_kin {r['kinetic_energy']:.2e} J  max speed {r['max_speed'] * 1e3:.2f} mm/s")
    print(f"settled at t = {t_settled:.2f} s; relaxed: {relax['relaxed']}, {relax['seconds_after_settling']:.2f} s "
          f"after settling, load error {relax['load_error']:.2e} (tolerance {args.tol:g}); "
          f"run wall time {res['wall_time_s']:.0f} s")
    plot(res, args.figure or out / "relax.png")
    return 0


def plot(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array([r["t_after_settling"] for r in res["frames"]])
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2))
    for ax, key, label in zip(axes, ("floor_error", "kinetic_energy", "max_speed"),
                              ("|F_floor - Mg| / Mg", "kinetic energy (J)", "largest speed (m/s)")):
        ax.semilogy(t, np.maximum([r[key] for r in res["frames"]], 1e-16), ".-", ms=3)
        ax.axvline(0.0, color="grey", lw=0.8, ls=":")
        ax.set_xlabel("time after settling (s)")
        ax.set_ylabel(label)
    axes[0].axhline(res["tolerance"], color="red", lw=0.8, ls="--")
    fig.suptitle(f"relaxation of the paper's {res['kind']}disperse pile ({res['n_discs']} discs, seed {res['seed']}), "
                 f"tolerance {res['tolerance']:g}", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
