"""The paper's Figure 4: the angle of repose against friction, of the discs and of the medium.

    python examples/angle_vs_friction.py                          # 200 discs, 3 seeds a point
    python examples/angle_vs_friction.py --n-discs 600 --seeds 5  # the paper's pile size
    python examples/angle_vs_friction.py --scheduler tcp://host:8786   # on an existing cluster

Two sweeps through taichi_pile.experiments.sweep (Dask; one run directory per point and seed; start it
again after an interruption and only the missing runs are made):
  discs:  material.mu_s in --mu (mu_d = --ratio * mu_s), the medium following the discs;
  medium: floor.mu_s in --mu (floor.mu_d = --ratio * floor.mu_s), the discs at mu_s = 0.5,
          mu_d = 0.4.
Writes --out/discs/ and --out/medium/ (results.csv, the sweep's own plot, the runs), and
--out/angle_vs_friction.png: both curves, the mean of the two flanks over the seeds with one
standard deviation as error bars.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from taichi_pile.experiments import sweep as sw
from taichi_pile.viz.figures import new_axes, save_figure


def sweep_file(path: Path, name: str, zipped: dict, args) -> Path:
    lines = [
        "[sweep]", f'name = "{name}"', f"seeds = {list(range(args.seeds))}", f'out = "{path.parent / name}"',
        "", "[sweep.zip]", *[f'"{k}" = {v}' for k, v in zipped.items()], "",
        "[base]", f"deposition = {{ n_discs = {args.n_discs}, interval = {args.interval} }}",
        "output = { snapshot_every = 0.05, movie = false }",
    ]
    if name == "medium":
        lines.append("material = { mu_s = 0.5, mu_d = 0.4 }")
    path.write_text("\n".join(lines) + "\n")
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-discs", type=int, default=200)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--mu", type=float, nargs="+", default=[0.1, 0.3, 0.5, 0.7, 0.9])
    ap.add_argument("--ratio", type=float, default=0.8, help="mu_d / mu_s at every point")
    ap.add_argument("--interval", type=float, default=0.1, help="release interval (s)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")
    ap.add_argument("--out", default="runs/angle_vs_friction")
    args = ap.parse_args(argv)
    out = Path(args.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    mus = [round(m, 6) for m in args.mu]
    mds = [round(args.ratio * m, 6) for m in args.mu]
    files = {
        "discs": sweep_file(out / "discs.toml", "discs", {"material.mu_s": mus, "material.mu_d": mds}, args),
        "medium": sweep_file(out / "medium.toml", "medium", {"floor.mu_s": mus, "floor.mu_d": mds}, args),
    }
    dirs = {k: sw.run_sweep(f, workers=args.workers, scheduler=args.scheduler) for k, f in files.items()}

    ax = new_axes((6.5, 4.5))
    for k, (name, key) in enumerate((("discs", "material.mu_s"), ("medium", "floor.mu_s"))):
        rows = [r for r in sw.read_results(dirs[name] / "results.csv") if r.get("status") in ("ran", "cached")]
        for _, pts in sw.aggregate(rows, key, []).items():
            ax.errorbar([p[0] for p in pts], [p[1] for p in pts], yerr=[p[2] for p in pts], marker="os"[k],
                        capsize=3, label=f"friction of the {name} ({key})")
    ax.set_xlabel("static friction coefficient mu_s (mu_d = %.2f mu_s)" % args.ratio)
    ax.set_ylabel("angle of repose (deg)")
    ax.set_title(f"angle of repose, {args.n_discs} discs, {args.seeds} seeds a point (+- 1 std)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(ax, out / "angle_vs_friction.png", dpi=130)
    print(f"wrote {out / 'angle_vs_friction.png'}")
    for name, d in dirs.items():
        print(f"{name}: {d / 'results.csv'}")


if __name__ == "__main__":
    main()
