"""The paper's comparison of a monodisperse and a polydisperse pile (Figures 3 and 5).

    python examples/compare_mono_poly.py                  # 600 discs each, as in the paper
    python examples/compare_mono_poly.py --n-discs 150    # a quick look (about a minute)
    python examples/compare_mono_poly.py --runs runs/paper_monodisperse runs/paper_polydisperse \
        --no-events --figure docs/figure3_5.png           # reuse two finished runs (seconds)

Runs both depositions (skipped when the run directory is complete already), then writes into
--out: compare_piles.png (Figure 3: the two piles with the fitted angles of repose),
compare_forces.png (Figure 5: the two force networks), compare_measures.png (rose diagram of
contact orientations, normal-force distribution, coordination distribution of each) and
compare.json (every number of both), and prints the table of both side by side.
The monodisperse discs have the polydisperse range's mean diameter (0.0325 m), so both piles
hold the same mass in about the same area. With --runs MONO POLY nothing is run: the two run
directories given (e.g. examples/paper_monodisperse.toml, 0.03 m discs, and
examples/paper_polydisperse.toml) are compared. --figure PATH also writes Figures 3 and 5
together (top: the piles, bottom: their force networks) with taichi_pile.viz.figures.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import taichi_pile as tp
from taichi_pile import analysis as an
from taichi_pile.viz import figures as plots


def run_or_load(cfg, path: Path):
    try:
        return tp.load_run(path)
    except tp.RunError:
        if (path / "manifest.json").exists():  # an interrupted run: start again
            import shutil

            shutil.rmtree(path)
        return tp.deposit(cfg, out=path, progress=True)


def _n(v, digits=1) -> str:
    return "nan" if v is None else f"{v:.{digits}f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-discs", type=int, default=600)
    ap.add_argument("--out", default="runs/compare_mono_poly")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mu-s", type=float, default=0.5)
    ap.add_argument("--mu-d", type=float, default=0.4)
    ap.add_argument("--no-events", action="store_true", help="skip the event detection over the frames")
    ap.add_argument("--runs", nargs=2, metavar=("MONO", "POLY"), help="compare these finished run directories")
    ap.add_argument("--figure", help="also write Figures 3 and 5 side by side (PNG/PDF/SVG) here")
    args = ap.parse_args(argv)
    out = Path(args.out)
    base = tp.Config().replace(seed=args.seed, material={"mu_s": args.mu_s, "mu_d": args.mu_d},
                               deposition={"n_discs": args.n_discs}, output={"movie": False})
    cfgs = {
        "monodisperse": base.replace(deposition={"diameters": {"distribution": "mono", "value": 0.0325}}),
        "polydisperse": base.replace(deposition={"diameters": {"distribution": "uniform", "min": 0.015, "max": 0.05}}),
    }
    if args.runs:
        runs = {name: tp.load_run(path) for name, path in zip(cfgs, args.runs)}
    else:
        runs = {name: run_or_load(cfg, out / name) for name, cfg in cfgs.items()}
    results = {name: an.analyze_run(run, events=not args.no_events) for name, run in runs.items()}
    for name, res in results.items():
        res["run"] = name
    out.mkdir(parents=True, exist_ok=True)
    (out / "compare.json").write_text(json.dumps(results, indent=2) + "\n")
    print(an.format_table(list(results.values())))

    from matplotlib.figure import Figure

    finals = {name: run.final for name, run in runs.items()}
    fig = Figure(figsize=(14, 4.5), layout="constrained")
    for ax, (name, snap) in zip(fig.subplots(1, 2), finals.items()):
        plots.plot_angle_fit(snap, ax, title=f"({'ab'[list(finals).index(name)]}) {name}")
    fig.suptitle("Figure 3: the piles (dark: surface discs) and their angles of repose")
    plots.save_figure(fig, out / "compare_piles.png", dpi=130)

    fig = Figure(figsize=(14, 4.5), layout="constrained")
    for ax, (name, snap) in zip(fig.subplots(1, 2), finals.items()):
        plots.plot_force_network(snap, ax=ax, title=f"({'ab'[list(finals).index(name)]}) {name}")
    fig.suptitle("Figure 5: force networks (line width ~ normal force)")
    plots.save_figure(fig, out / "compare_forces.png", dpi=130)

    fig = Figure(figsize=(14, 9), layout="constrained")
    for k, (name, res) in enumerate(results.items()):
        f = res["final"]
        ax = fig.add_subplot(2, 3, 3 * k + 1, projection="polar")
        plots.plot_rose(f["orientation"], ax, color=f"C{k}")
        ax.set_title(f"{name}: contact orientations", fontsize=10)
        ax = fig.add_subplot(2, 3, 3 * k + 2)
        plots.plot_force_distribution(f["normal_force"], ax, label=name)
        ax.set_title(f"{name}: normal forces", fontsize=10)
        ax = fig.add_subplot(2, 3, 3 * k + 3)
        dist = {int(z): n for z, n in f["coordination"]["distribution"].items()}
        zs = np.arange(0, max(dist) + 1)
        ax.bar(zs, [dist.get(int(z), 0) / sum(dist.values()) for z in zs], color=f"C{k}")
        ax.set_xlabel("contacts per disc (floor apart)")
        ax.set_ylabel("fraction of discs")
        ax.set_title(f"{name}: angle {_n(f['angle_left'])} / {_n(f['angle_right'])} deg, packing "
                     f"{_n(f['packing_fraction'], 3)}, psi6 {_n(f['psi6'], 2)}, "
                     f"z {_n(f['coordination']['mean'], 2)}", fontsize=9)
    plots.save_figure(fig, out / "compare_measures.png", dpi=120)
    if args.figure:
        write_figure3_5(runs, args.figure)
        print(f"wrote {args.figure}")
    print(f"figures and compare.json in {out}")


def write_figure3_5(runs, path, dpi=90):
    """Figures 3 and 5 together: the piles coloured by drop order (top) and their force networks
    (bottom), monodisperse left, polydisperse right, on the same scale."""
    from matplotlib.figure import Figure

    finals = {name: run.final for name, run in runs.items()}
    n_order = max(s.n_discs for s in finals.values())
    fig = Figure(figsize=(13, 6.6), layout="constrained")
    axes = fig.subplots(2, 2)
    for k, (name, snap) in enumerate(finals.items()):
        d = 2 * snap.radius.mean()
        plots.plot_pile(snap, ax=axes[0, k], n_order=n_order, colorbar=False,
                        title=f"({'ab'[k]}) {name}, {snap.n_discs} discs (d = {d * 100:.2f} cm mean)")
        plots.plot_force_network(snap, ax=axes[1, k], max_linewidth=2.0,
                                 title=f"({'ab'[k]}) {name}: force network (width ~ F_n)")
    xs = [ax.get_xlim() for ax in axes.ravel()]
    ys = [ax.get_ylim() for ax in axes.ravel()]
    lim_x = (min(x[0] for x in xs), max(x[1] for x in xs))
    lim_y = (min(y[0] for y in ys), max(y[1] for y in ys))
    for ax in axes.ravel():
        ax.set_xlim(*lim_x)
        ax.set_ylim(*lim_y)
    fig.suptitle("Figure 3 (top): the piles, coloured by drop order (dark first, viridis); "
                 "Figure 5 (bottom): force networks")
    plots.save_figure(fig, path, dpi=dpi)
    if str(path).lower().endswith(".png"):
        try:  # an adaptive 256-colour palette: a third of the size, no visible change
            from PIL import Image

            Image.open(path).convert("RGB").quantize(colors=256, dither=Image.Dither.NONE).save(path, optimize=True)
        except ImportError:
            pass


if __name__ == "__main__":
    main()
