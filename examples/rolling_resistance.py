"""Piles with rotation and rolling resistance: the angle of repose against mu_r.

    python examples/rolling_resistance.py                        # 4 runs of 600 discs, one at a time
    python examples/rolling_resistance.py --mu-r 0 0.1 --n-discs 300

The paper's polydisperse deposition (the defaults: 600 discs of 0.015-0.05 m from 3 m, a release
every 0.1 s, mu_s = 0.5, mu_d = 0.4, e = 0.5, dt = 1e-5 s) with `rotation = true`, the
tangential damping at gamma_t = --gamma-t N s/m (the paper's 2 sqrt(m k_t) = 141 N s/m makes a
rotating disc with 6 static contacts unstable at dt = 1e-5 s, MODEL.md section 6), and the
rolling law --law ("elastic-plastic" by default, docs/laws.md 3.2, damping ratio --eta-r) at
each --mu-r; mu_r = 0 is rolling = "none", the reference. Discs and floor share the material.

Each run goes to --out/mu_r_<value>/ (a complete run is not run again), is analysed with
taichi_pile.analysis.analyze on its final state and the rows are printed and written to
--out/results.json; the figure (the angle against mu_r, and the four piles) goes to --figure.
Time: 199-248 s of wall time a 600-disc run on one core of a shared 2-core machine, 16 minutes
for the default four runs (589 s of CPU time).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import taichi_pile as tp
from taichi_pile.analysis import analyze
from taichi_pile.viz.figures import plot_pile, save_figure


def config(mu_r: float, args) -> tp.Config:
    mat = {"gamma_t": args.gamma_t}
    if mu_r > 0:
        mat.update(rolling=args.law, mu_r=mu_r, eta_r=args.eta_r)
    return tp.Config().replace(rotation=True, seed=args.seed, material=mat,
                               deposition={"n_discs": args.n_discs},
                               output={"snapshot_every": 0.05, "movie": False})


def fmt(v, spec: str) -> str:
    """A number for the table; None (NaN in the analysis) as "-"."""
    return "-" if v is None else format(v, spec)


def one_run(mu_r: float, args, out: Path) -> dict:
    path = out / f"mu_r_{mu_r:g}"
    row = {"mu_r": mu_r, "law": args.law if mu_r > 0 else "none", "path": str(path)}
    try:
        run = tp.load_run(path)
    except Exception:
        if path.exists():
            import shutil
            shutil.rmtree(path)
        t0 = time.perf_counter()
        try:
            run = tp.deposit(config(mu_r, args), out=path, progress=False)
        except tp.SimulationError as exc:
            row.update(status="stopped", error=str(exc).splitlines()[0],
                       wall_s=time.perf_counter() - t0)
            return row
    res = analyze(run.final)
    s = run.summary
    row.update(status="ran", wall_s=s["wall_time_s"], simulated_time=s["simulated_time"],
               settled=s["settled"], max_stability_index=s["max_stability_index"],
               n_apart=res["n_apart"], angle_left=res["angle_left"], angle_right=res["angle_right"],
               angle_left_err=res["angle_left_err"], angle_right_err=res["angle_right_err"],
               angle=res["angle_mean"], packing=res["packing_fraction"], height=res["height"],
               width=res["width"], z_pile=res["coordination"]["mean"], z_core=res["coordination"].get("mean_core"),
               static=res.get("static_fraction"), kinetic_energy=res["kinetic_energy"])
    return row


def figure(rows: list[dict], out: Path, path: Path, args) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ok = [r for r in rows if r["status"] == "ran"]
    n_rows = (len(ok) + 1) // 2
    fig = Figure(figsize=(11.0, 3.6 + 2.0 * n_rows), layout="constrained")
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(1 + n_rows, 2, height_ratios=[1.6] + [1.0] * n_rows)
    ax = fig.add_subplot(grid[0, :])
    mu = [r["mu_r"] for r in ok]

    def col(key):
        return [np.nan if r[key] is None else r[key] for r in ok]

    ax.plot(mu, col("angle"), "o-", label="mean of both flanks")
    ax.plot(mu, col("angle_left"), "v", alpha=0.6, label="left flank")
    ax.plot(mu, col("angle_right"), "^", alpha=0.6, label="right flank")
    for r in ok:
        ax.annotate(f"{r['n_apart']} apart", (r["mu_r"], r["angle"] or 0.0), textcoords="offset points",
                    xytext=(6, -12), fontsize=8)
    ax.set_xlabel(f"rolling resistance mu_r ({args.law}, eta_r = {args.eta_r:g}; 0: none)")
    ax.set_ylabel("angle of repose (deg)")
    ax.set_title(f"rotation on, {args.n_discs} polydisperse discs, mu_s = 0.5, mu_d = 0.4, "
                 f"gamma_t = {args.gamma_t:g} N s/m, seed {args.seed}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    half = max(r["width"] for r in ok) / 2 + 0.05
    top = max(r["height"] for r in ok) + 0.08
    for k, r in enumerate(ok):
        a = fig.add_subplot(grid[1 + k // 2, k % 2])
        final = tp.load_run(r["path"]).final
        outside = int((np.abs(final.position[:, 0]) > half).sum())
        plot_pile(final, ax=a, colorbar=False,
                  title=f"mu_r = {r['mu_r']:g}: {r['angle']:.1f} deg, {r['n_apart']} discs apart"
                        + (f", {outside} beyond the frame" if outside else ""))
        a.set_xlim(-half, half)
        a.set_ylim(-0.02, top)
    save_figure(fig, path, dpi=130)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mu-r", type=float, nargs="+", default=[0.0, 0.05, 0.1, 0.2])
    ap.add_argument("--law", default="elastic-plastic", choices=["constant", "elastic-plastic"])
    ap.add_argument("--eta-r", type=float, default=0.3)
    ap.add_argument("--gamma-t", type=float, default=40.0)
    ap.add_argument("--n-discs", type=int, default=600)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="runs/rolling_resistance")
    ap.add_argument("--figure", default="docs/rolling_resistance.png")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for mu_r in args.mu_r:
        rows.append(one_run(mu_r, args, out))
        print(json.dumps(rows[-1]), flush=True)
        (out / "results.json").write_text(json.dumps(rows, indent=1))
    print(f"{'mu_r':>6} {'angle L/R (deg)':>16} {'mean':>6} {'packing':>8} {'z core':>7} {'apart':>6} {'wall s':>7}")
    for r in rows:
        if r["status"] != "ran":
            print(f"{r['mu_r']:6g} stopped: {r['error']}")
            continue
        print(f"{r['mu_r']:6g} {fmt(r['angle_left'], '7.1f')}/{fmt(r['angle_right'], '<8.1f')} {fmt(r['angle'], '6.1f')} "
              f"{fmt(r['packing'], '8.3f')} {fmt(r['z_core'], '7.2f')} {r['n_apart']:6d} {fmt(r['wall_s'], '7.0f')}")
    if any(r["status"] == "ran" for r in rows) and args.figure:
        figure(rows, out, Path(args.figure), args)
        print(f"wrote {args.figure}")


if __name__ == "__main__":
    main()
