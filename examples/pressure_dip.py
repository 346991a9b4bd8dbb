"""The pressure dip under the apex: piles poured from a point against piles rained through a
sieve (Vanel et al., PRE 60 R5040, 1999), mono- and polydisperse, over seeds and frictions.

    python examples/pressure_dip.py                            # the study: 600 discs, 5 seeds, mu 0.3 0.5 0.8
    python examples/pressure_dip.py --discs 40 --seeds 2 --mu 0.5 --out runs/pressure_dip_tiny
                                                               # a check that it works (a minute or two)

Each (size, source, mu, seed) is one run of the paper's deposition (examples/paper_*.toml:
mono = every disc 0.03 m, poly = 0.015-0.05 m) with deposition.source = "point" or "sieve"
(the sieve's width: the base of the expected pile, Deposition.rain_width) and mu_s = mu,
mu_d = 0.8 mu; a run directory that is complete already is reused. With --relax TOL (default
1e-3) each run goes on after settling until the floor carries the discs' weight within TOL
(deposition.relax_tolerance): the base pressure of a pile at rest.

For each run: the floor's load smoothed with a Gaussian of --width mean diameters
(analysis.pressure_dip, default 2 d), normalised as p / p_max against x / half-width (the
half-width: half the pile's base on the floor), and the dip ratio p(apex) / p_max at 1, 2, 3
and 5 d (its sensitivity to the width). Written into --out: pressure_dip.json (every number,
and per condition the mean and the standard error of the dip depth 1 - ratio over the seeds),
pressure_dip.csv (one row a run), the dip of the seeds' mean profile (mean_profile_dip: a
single pile's dip depth is never negative, so noise alone makes its mean positive) and the figure (--figure, default OUT/pressure_dip.png):
the normalised profiles, the seeds' mean with a band of +- one standard deviation.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import time
from pathlib import Path

import numpy as np

import taichi_pile as tp
from taichi_pile import analysis as an

EXAMPLES = Path(__file__).resolve().parent
SIZES = {"mono": EXAMPLES / "paper_monodisperse.toml", "poly": EXAMPLES / "paper_polydisperse.toml"}
U = np.linspace(-1.2, 1.2, 121)  # x / half-width, where the profiles are compared


def config(size: str, source: str, mu: float, seed: int, discs: int, relax: float | None) -> tp.Config:
    cfg = tp.Config.from_toml(SIZES[size])
    return cfg.replace(seed=seed, material={"mu_s": mu, "mu_d": 0.8 * mu},
                       deposition={"n_discs": discs, "source": source, "relax_tolerance": relax},
                       output={"movie": False, "snapshot_every": 1.0})


def run_or_load(cfg: tp.Config, path: Path, sim) -> tp.Run:
    try:
        return tp.load_run(path)
    except tp.RunError:
        if path.exists():  # an interrupted run: start again
            shutil.rmtree(path)
        return tp.deposit(cfg, out=path, progress=False, simulation=sim.reset(cfg))


def measure(run: tp.Run, width_d: float) -> dict:
    """The normalised base pressure profile and the dip of one run's final pile."""
    snap = run.final
    ctx = an.PileContext.of(snap)
    d = 2.0 * float(np.mean(snap.radius[ctx.pile]))
    dip = an.pressure_dip(snap, width=width_d * d, ctx=ctx)
    on_floor = snap.contacts.i[snap.contacts.j == -1]
    xs = snap.position[on_floor[ctx.pile[on_floor]], 0]  # the pile's base: no disc splashed away
    half = 0.5 * float(xs.max() - xs.min() + d)
    x = dip["centre"] + half * U
    _, p, _ = an.smoothed_base_pressure(snap, width_d * d, x)
    summary = json.loads((Path(run.path) / "summary.json").read_text())
    return {"dip_ratio": dip["dip_ratio"], "sensitivity": dip["sensitivity"], "load": dip["load"],
            "weight": float(snap.mass.sum() * 9.81), "half_width": half, "profile": (p / p.max()).tolist(),
            "relax": summary.get("relax"), "settled": summary.get("settled")}


def mean_profile_dip(mean: np.ndarray) -> dict:
    """The dip of the seeds' mean profile: 1 - its value over the apex (u = 0) / its largest
    value within half the half-width (|u| <= 0.5), and where that largest value lies. A single
    pile's dip depth is never below 0 (the profile's maximum is at least its centre value), so
    noise alone gives it a positive mean; the mean profile's dip is the systematic part."""
    inner = np.abs(U) <= 0.5
    k = int(np.flatnonzero(inner)[np.argmax(mean[inner])])
    return {"mean_profile_dip": float(1.0 - mean[np.argmin(np.abs(U))] / mean[k]), "mean_profile_peak_at": float(U[k])}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--discs", type=int, default=600)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--mu", type=float, nargs="+", default=[0.3, 0.5, 0.8])
    ap.add_argument("--sizes", nargs="+", choices=sorted(SIZES), default=["mono", "poly"])
    ap.add_argument("--sources", nargs="+", choices=["point", "line", "sieve"], default=["point", "sieve"])
    ap.add_argument("--relax", type=float, default=1e-3, help="relax_tolerance (0: none)")
    ap.add_argument("--width", type=float, default=an.DIP_WIDTH, help="smoothing width (mean diameters)")
    ap.add_argument("--out", type=Path, default=Path("runs/pressure_dip"))
    ap.add_argument("--figure", type=Path, default=None)
    args = ap.parse_args(argv)
    relax = args.relax if args.relax > 0 else None
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    sim = None
    rows, results = [], {}
    for size in args.sizes:
        for source in args.sources:
            for mu in args.mu:
                key = f"{size}/{source}/mu={mu:g}"
                per_seed = []
                for seed in range(args.seeds):
                    cfg = config(size, source, mu, seed, args.discs, relax)
                    if sim is None:
                        sim = tp.Simulation(cfg)
                    m = measure(run_or_load(cfg, args.out / "runs" / f"{size}_{source}_mu{mu:g}_s{seed}", sim),
                                args.width)
                    per_seed.append(m)
                    rows.append({"size": size, "source": source, "mu": mu, "seed": seed,
                                 "dip_ratio": m["dip_ratio"], **{f"dip_{k}": v for k, v in m["sensitivity"].items()},
                                 "load_over_weight": m["load"] / m["weight"], "half_width": m["half_width"]})
                    print(f"{key} seed {seed}: dip ratio {m['dip_ratio']:.3f}, load / weight "
                          f"{m['load'] / m['weight']:.5f}", flush=True)
                depth = 1.0 - np.array([m["dip_ratio"] for m in per_seed])
                profiles = np.array([m["profile"] for m in per_seed])
                results[key] = {
                    "dip_depth_mean": float(depth.mean()),
                    "dip_depth_err": float(depth.std(ddof=1) / np.sqrt(len(depth))) if len(depth) > 1 else None,
                    "sensitivity_mean": {k: float(np.mean([m["sensitivity"][k] for m in per_seed]))
                                         for k in per_seed[0]["sensitivity"]},
                    "profile_mean": profiles.mean(axis=0).tolist(), "profile_std": profiles.std(axis=0).tolist(),
                    **mean_profile_dip(profiles.mean(axis=0)),
                    "seeds": per_seed}
                err = results[key]["dip_depth_err"]
                print(f"{key}: dip depth {depth.mean():.3f} +- {err if err is not None else float('nan'):.3f} "
                      f"({len(depth)} seeds); the mean profile's dip {results[key]['mean_profile_dip']:.3f}, its "
                      f"peak at x / half-width {results[key]['mean_profile_peak_at']:+.2f}", flush=True)
    wall = time.perf_counter() - t0
    (args.out / "pressure_dip.json").write_text(json.dumps(
        {"discs": args.discs, "seeds": args.seeds, "width_d": args.width, "relax_tolerance": relax,
         "wall_time_s": wall, "u": U.tolist(), "results": results}, indent=1))
    with open(args.out / "pressure_dip.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    figure = args.figure or args.out / "pressure_dip.png"
    plot(results, args, figure)
    print(f"wrote {args.out / 'pressure_dip.json'}, {args.out / 'pressure_dip.csv'}, {figure} ({wall:.0f} s)")
    return 0


def plot(results: dict, args, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(args.mu), len(args.sizes), figsize=(5 * len(args.sizes), 3.2 * len(args.mu)),
                             squeeze=False, sharex=True, sharey=True)
    for r, mu in enumerate(args.mu):
        for c, size in enumerate(args.sizes):
            ax = axes[r, c]
            for source in args.sources:
                res = results[f"{size}/{source}/mu={mu:g}"]
                mean, std = np.array(res["profile_mean"]), np.array(res["profile_std"])
                err = res["dip_depth_err"]
                label = f"{source}: dip depth {res['dip_depth_mean']:.2f}" + (f" +- {err:.2f}" if err is not None else "")
                line, = ax.plot(U, mean, label=label)
                ax.fill_between(U, mean - std, mean + std, color=line.get_color(), alpha=0.25, lw=0)
            ax.set_title(f"{size}disperse, mu = {mu:g}", fontsize=9)
            ax.legend(fontsize=8, loc="lower center")
            ax.set_ylim(0, 1.15)
            if r == len(args.mu) - 1:
                ax.set_xlabel("x / half-width")
            if c == 0:
                ax.set_ylabel(f"p / p_max (smoothed at {args.width:g} d)")
    fig.suptitle(f"base pressure, {args.discs} discs, {args.seeds} seeds (mean +- std)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
