"""Figure 4 for both tangential laws: the angle of repose against friction, stick-slip (the
paper's law) and the Coulomb-limited history spring, side by side.

    python examples/angle_vs_friction_laws.py                   # 2 laws x 5 points x 1 seed
    python examples/angle_vs_friction_laws.py --seeds 0 1 2 --mu 0.3 0.5

The paper's polydisperse deposition (the defaults: 600 discs of 0.015-0.05 m from 3 m, a release
every 0.1 s, e = 0.5, no rotation, dt = 1e-5 s), the discs' and the floor's friction together,
as in examples/sweep_friction.toml: material.mu_s in --mu and material.mu_d = --ratio * mu_s.
For "coulomb-spring" mu_s is the law's one coefficient (the cap) and mu_d is unused
(docs/laws.md 2), so the two laws share the static cap mu_s at every point.

Runs one deposition at a time, in this process (no Dask), each to --out/<law>/mu_<mu>_seed_<s>/;
a complete run is not run again. Each is analysed with taichi_pile.analysis.analyze on its final
state; the rows go to --out/results.json and the figure (angle against mu_s, one panel a law and
both curves together) to --figure. Time: 118-579 s of wall time a 600-disc run on one core of a
shared 2-core machine, 39 minutes for the default 10 runs (1141 s of CPU time).
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np

import taichi_pile as tp
from taichi_pile.analysis import analyze
from taichi_pile.viz.figures import save_figure

LAWS = ("stick-slip", "coulomb-spring")


def fmt(v, spec: str) -> str:
    """A number for the table; None (NaN in the analysis) as "-"."""
    return "-" if v is None else format(v, spec)


def one_run(law: str, mu: float, seed: int, args, out: Path) -> dict:
    path = out / law / f"mu_{mu:g}_seed_{seed}"
    row = {"law": law, "mu_s": mu, "mu_d": round(args.ratio * mu, 6), "seed": seed, "path": str(path)}
    try:
        run = tp.load_run(path)
    except Exception:
        if path.exists():
            shutil.rmtree(path)
        cfg = tp.Config().replace(seed=seed, material={"tangential": law, "mu_s": mu, "mu_d": row["mu_d"]},
                                  deposition={"n_discs": args.n_discs},
                                  output={"snapshot_every": 0.05, "movie": False})
        try:
            run = tp.deposit(cfg, out=path, progress=False)
        except tp.SimulationError as exc:
            row.update(status="stopped", error=str(exc).splitlines()[0])
            return row
    res = analyze(run.final)
    row.update(status="ran", wall_s=run.summary["wall_time_s"], angle_left=res["angle_left"],
               angle_right=res["angle_right"], angle=res["angle_mean"], packing=res["packing_fraction"],
               height=res["height"], n_apart=res["n_apart"], z_core=res["coordination"].get("mean_core"))
    return row


def figure(rows: list[dict], path: Path, args) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12.0, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3, sharey=True)
    mus = np.linspace(0.0, max(args.mu), 50)
    for k, law in enumerate(LAWS):
        pts = {}
        for r in rows:
            if r["law"] == law and r["status"] == "ran" and r["angle"] is not None:
                pts.setdefault(r["mu_s"], []).append(r["angle"])
        if not pts:
            continue
        x = sorted(pts)
        y = [float(np.mean(pts[m])) for m in x]
        e = [float(np.std(pts[m], ddof=1)) if len(pts[m]) > 1 else 0.0 for m in x]
        for ax in (axes[k], axes[2]):
            ax.errorbar(x, y, yerr=e, marker="os"[k], color=f"C{k}", capsize=3, label=law)
        axes[k].set_title(law)
    for ax in axes:
        ax.plot(mus, np.degrees(np.arctan(mus)), "k:", lw=1, label="atan(mu_s)")
        ax.set_xlabel(f"static friction mu_s (stick-slip: mu_d = {args.ratio:g} mu_s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("angle of repose, mean of both flanks (deg)")
    axes[2].set_title("both laws")
    fig.suptitle(f"angle of repose against friction, {args.n_discs} polydisperse discs, no rotation, "
                 f"seed{'s' if len(args.seeds) > 1 else ''} {', '.join(map(str, args.seeds))}")
    save_figure(fig, path, dpi=130)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--laws", nargs="+", default=list(LAWS), choices=LAWS)
    ap.add_argument("--mu", type=float, nargs="+", default=[0.1, 0.3, 0.5, 0.7, 0.9])
    ap.add_argument("--ratio", type=float, default=0.8, help="mu_d / mu_s at every point")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    ap.add_argument("--n-discs", type=int, default=600)
    ap.add_argument("--out", default="runs/angle_vs_friction_laws")
    ap.add_argument("--figure", default="docs/angle_vs_friction_laws.png")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for law in args.laws:
        for mu in args.mu:
            for seed in args.seeds:
                rows.append(one_run(law, mu, seed, args, out))
                print(json.dumps(rows[-1]), flush=True)
                (out / "results.json").write_text(json.dumps(rows, indent=1))
    print(f"{'law':>15} {'mu_s':>5} {'seed':>4} {'L / R (deg)':>12} {'mean':>6} {'packing':>8} {'z core':>7} {'apart':>5}")
    for r in rows:
        if r["status"] != "ran":
            print(f"{r['law']:>15} {r['mu_s']:5g} {r['seed']:4d} stopped: {r['error']}")
            continue
        print(f"{r['law']:>15} {r['mu_s']:5g} {r['seed']:4d} {fmt(r['angle_left'], '5.1f')} / {fmt(r['angle_right'], '<5.1f')} "
              f"{fmt(r['angle'], '6.1f')} {fmt(r['packing'], '8.3f')} {fmt(r['z_core'], '7.2f')} {r['n_apart']:5d}")
    if args.figure:
        figure(rows, Path(args.figure), args)
        print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
