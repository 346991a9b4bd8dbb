"""Silo discharge through orifices of several widths, and the 2D Beverloo law fitted to them.

    python examples/silo_discharge.py                       # -> runs/silo_discharge/, docs/silo*.png
    python examples/silo_discharge.py --widths 4 5 6 7 8 9 10 --discs 600 --silo-width 0.9

For each orifice width D (given in mean disc diameters d) one flat-bottomed silo
(container.kind = "silo": 0.9 m = 30 d wide, walls 1.3 m high, its floor 1.5 m above the
floor y = 0, the orifice in the middle closed by a gate) is filled with `--discs` discs placed
in rows inside it (a few mm apart, so no disc starts in contact; `lattice`) and left to fall
and settle under gravity for `--open-at` s; the gate is then removed (container.open_at) and the
discharge is followed in snapshots every `--frame` s. Discs leave through the orifice and fall
1.5 m onto the floor below, where their heap stays well under the silo. One Simulation
serves every width (Simulation.reset: the kernels are compiled once). A run stops when no
disc has crossed the orifice for `--quiet` s (the silo has emptied down to its dead zones, or
an arch has clogged the orifice) or `--t-max` s after the opening. A run that clogged before
`--min-fraction` of the filled silo was out is reported but left out of the fit; a later clog
leaves the steady window (a share of what did come out) in the flow before it.

The discs are nearly monodisperse, diameters uniform in 0.027-0.033 m (d = 0.03 m; the spread
keeps them from crystallising, which in 2D makes the flow intermittent), of areal density
0.05 / (pi 0.015^2) kg/m^2 so that a 0.03 m disc has the paper's 0.05 kg; every other
parameter is the paper's (k_n = k_t = 1e5 N/m, e = 0.5, mu_s = 0.5, mu_d = 0.4, dt = 1e-5 s,
walls of the discs' material, no rotation).

The discharge is measured with taichi_pile.analysis.silo (discharge, steady_rate: the slope of
the discharged mass between 20 % and 80 % of the finally discharged mass, its error from 5
time blocks) and fitted with fit_beverloo, W = C (D - k d)^(3/2), weighted by the rates'
errors. Writes <out>/results.json (every number), <docs>/silo_discharge.png (the discharge
curves), <docs>/silo_beverloo.png (W against D with the fit) and <docs>/silo.png (the silo
of the `--still` width half-way through its discharge).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

import taichi_pile as tp
from taichi_pile.analysis.silo import Orifice, discharge, discharge_rate, fit_beverloo, steady_rate
from taichi_pile.experiments.deposition import release_plan
from taichi_pile.viz.container_figures import plot_beverloo, plot_discharge, save_figure
from readme_stills import shrink_png  # examples/ is on the path of its scripts

D_MIN, D_MAX = 0.027, 0.033
D_MEAN = 0.5 * (D_MIN + D_MAX)
DENSITY = 0.05 / (math.pi * 0.015**2)  # kg/m^2: the paper's 0.05 kg for the mean disc
SILO = {"width": 0.9, "height": 2.3, "bottom": 1.5}  # width: --silo-width


def config(orifice: float, n_discs: int, open_at: float, seed: int) -> tp.Config:
    return tp.Config().replace(
        seed=seed,
        deposition={"n_discs": n_discs, "density": DENSITY, "drop_point": [0.0, SILO["bottom"] + 0.5],
                    "diameters": {"distribution": "uniform", "min": D_MIN, "max": D_MAX}},
        container={"kind": "silo", "orifice": orifice, "open_at": open_at, **SILO},
        output={"movie": False},
    )


def lattice(cfg: tp.Config, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The discs' centres in rows filling the silo from its floor up, a few mm apart, each row
    shifted sideways by a random fraction of the leftover width, and their radii (the seeded
    diameters of release_plan). Unshifted rows would be a square lattice, which frictional
    discs keep as stacked columns (they then fall through the orifice column by column);
    shifted, each row settles into the gaps of the one below, a disordered bed as if poured."""
    diameters, _ = release_plan(cfg)
    n = len(diameters)
    gap = 0.003
    pitch = D_MAX + gap
    width = SILO["width"]
    cols = int((width - 2 * gap - 0.5 * pitch) // pitch)
    slack = width - 2 * gap - cols * pitch
    k = np.arange(n)
    row = k // cols
    shift = rng.uniform(0.0, slack, int(row.max()) + 1)[row]
    x = -0.5 * width + gap + 0.5 * pitch + shift + pitch * (k % cols)
    y = SILO["bottom"] + 0.5 * pitch + pitch * row
    if y.max() + 0.5 * D_MAX > SILO["bottom"] + SILO["height"]:
        raise SystemExit(f"{n} discs do not fit in the silo's lattice ({cols} a row): use fewer --discs")
    return np.stack([x, y], axis=1), 0.5 * diameters


def run_width(ratio: float, args, sim=None) -> dict:
    """Fill, settle and discharge one silo; returns its frames and numbers. sim: the
    Simulation of an earlier width, emptied and reused (its kernels are compiled already)."""
    width = ratio * D_MEAN
    cfg = config(width, args.discs, args.open_at, args.seed)
    t0 = time.perf_counter()
    sim = tp.Simulation(cfg) if sim is None else sim.reset(cfg)
    pos, rad = lattice(cfg, np.random.default_rng([args.seed, 2]))
    sim.add_discs(pos, rad)
    steps = max(1, int(round(args.frame / cfg.dt)))
    level = SILO["bottom"]
    frames = []
    last_count, last_change = 0, args.open_at
    while True:
        sim.advance(steps)
        snap = sim.snapshot()
        if snap.time >= args.open_at - args.frame - 1e-9:  # the settled silo and everything after
            frames.append(snap)
        t = snap.time
        below = int((snap.position[:, 1] < level).sum())
        if below != last_count:
            last_count, last_change = below, t
        if t > args.open_at and (t - last_change > args.quiet or t - args.open_at > args.t_max):
            break
        if below >= args.stop_fraction * len(rad):  # the rest would drain a shallow bed
            break
    wall = time.perf_counter() - t0
    ke_open = frames[0].kinetic_energy()  # the settled silo, one frame before the gate goes
    orifice = Orifice(y=level, x_min=-0.5 * width, x_max=0.5 * width)
    d = discharge(frames, orifice)
    st = steady_rate(d, *args.window)
    last = frames[-1]
    p = last.position
    mobile = ~np.asarray(last.frozen, dtype=bool)
    # an arch: discs at rest right above the orifice when the flow has stopped
    # (a disc whose centre lies over the opening, more than a radius from its edges, can only be
    # held there by an arch; the dead zones' slopes start at the edges)
    over = (mobile & (p[:, 1] > level) & (p[:, 1] < level + 0.5 * width + 2 * D_MEAN)
            & (np.abs(p[:, 0]) < 0.5 * (width - D_MEAN)))
    stopped = last.time - last_change > args.quiet
    res = {
        "ratio": ratio, "orifice_m": width, "n_discs": args.discs,
        "mean_diameter_m": d.mean_diameter, "initial_mass_kg": d.initial_mass,
        "discharged_mass_kg": d.total_mass, "fraction": d.fraction, "discs_discharged": int(len(d.discs)),
        "outside": d.outside, "rate_kg_s": st.rate, "rate_error_kg_s": st.error, "fit_error_kg_s": st.fit_error,
        "window_s": [st.t_start, st.t_end], "block_rates": st.block_rates.tolist(),
        "kinetic_energy_at_opening_J": ke_open, "t_end_s": last.time, "flow_stopped": bool(stopped),
        "clogged": bool(stopped and over.any()), "max_overlap_m": sim.max_overlap,
        "max_stability_index": sim.max_stability_index, "wall_time_s": wall,
        "frames": len(frames), "steps": sim.step_count,
    }
    return {"res": res, "discharge": d, "steady": st, "frames": frames, "sim": sim}


def still(frames, d, path: Path, width_px: int = 900) -> None:
    """The frame half-way through the discharge (half of the finally discharged mass out)."""
    from taichi_pile.viz.movie import write_png

    k = int(np.searchsorted(d.mass, 0.5 * d.total_mass))
    snap = frames[min(k, len(frames) - 1)]
    img = tp.render(snap, width=width_px, height=int(width_px * 1.1), colour_by="speed")
    write_png(img, path)
    shrink_png(path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--widths", type=float, nargs="+", default=[6, 7, 8, 9, 10], help="D / d")
    ap.add_argument("--discs", type=int, default=1400)
    ap.add_argument("--stop-fraction", type=float, default=0.6, help="stop once this share of the discs is out")
    ap.add_argument("--window", type=float, nargs=2, default=[0.15, 0.85],
                    help="the steady window: shares of the discharged mass (steady_rate lo, hi)")
    ap.add_argument("--silo-width", type=float, default=SILO["width"], help="m")
    ap.add_argument("--min-fraction", type=float, default=0.5,
                    help="runs that discharged less of the filled silo (an early clog) stay out of the fit")
    ap.add_argument("--open-at", type=float, default=1.5, help="s: the settling time before the gate opens")
    ap.add_argument("--frame", type=float, default=0.01, help="s between snapshots")
    ap.add_argument("--quiet", type=float, default=0.5, help="s without a crossing that end a run")
    ap.add_argument("--t-max", type=float, default=12.0, help="s of discharge at most")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--still", type=float, default=8, help="D / d of the run drawn in docs/silo.png")
    ap.add_argument("--out", default="runs/silo_discharge")
    ap.add_argument("--docs", default="docs")
    args = ap.parse_args(argv)
    out, docs = Path(args.out), Path(args.docs)
    SILO["width"] = args.silo_width
    out.mkdir(parents=True, exist_ok=True)
    docs.mkdir(parents=True, exist_ok=True)

    runs = []
    sim = None
    for ratio in args.widths:
        r = run_width(ratio, args, sim)
        sim = r.pop("sim")
        res = r["res"]
        print(f"D = {ratio:g} d = {res['orifice_m']:.3f} m: W = {res['rate_kg_s']:.3f} +- {res['rate_error_kg_s']:.3f} "
              f"kg/s, discharged {res['fraction']:.3f} of {res['initial_mass_kg']:.2f} kg, "
              f"stopped {res['flow_stopped']} clogged {res['clogged']}, t_end {res['t_end_s']:.2f} s, "
              f"wall {res['wall_time_s']:.0f} s", flush=True)
        if abs(ratio - args.still) < 1e-9:
            still(r["frames"], r["discharge"], docs / "silo.png")
        r.pop("frames")
        runs.append(r)

    ok = [r for r in runs if math.isfinite(r["res"]["rate_kg_s"]) and r["res"]["fraction"] >= args.min_fraction]
    left_out = [r["res"] for r in runs if r not in ok]
    for r in runs:
        r["res"]["in_fit"] = r in ok
    D = np.array([r["res"]["orifice_m"] for r in ok])
    W = np.array([r["res"]["rate_kg_s"] for r in ok])
    sig = np.array([r["res"]["rate_error_kg_s"] for r in ok])
    d_mean = float(np.mean([r["res"]["mean_diameter_m"] for r in ok]))
    fits = {}
    if len(ok) >= 3:
        fit = fit_beverloo(D, W, d_mean, sigma=sig)
        fit_u = fit_beverloo(D, W, d_mean)  # unweighted, for comparison
        fits = {"weighted": fit.to_dict(), "unweighted": fit_u.to_dict()}
        print(f"Beverloo (weighted): C = {fit.C:.2f} +- {fit.C_error:.2f} kg s^-1 m^-3/2, k = {fit.k:.2f} +- "
              f"{fit.k_error:.2f}, chi2 = {fit.chi2:.2f} ({len(D) - 2} dof), rel. residual {fit.relative_residual:.3f}")
        print(f"Beverloo (unweighted): C = {fit_u.C:.2f} +- {fit_u.C_error:.2f}, k = {fit_u.k:.2f} +- "
              f"{fit_u.k_error:.2f}, rel. residual {fit_u.relative_residual:.3f}")
        ax = plot_beverloo(fit, title=f"2D Beverloo law, {args.discs} discs, d = {1000 * d_mean:.1f} mm")
        if left_out:
            ax.plot([r["orifice_m"] for r in left_out], [r["rate_kg_s"] for r in left_out], "x", color="0.4",
                    label=f"clogged before {100 * args.min_fraction:.0f} % was out (left out)")
            ax.legend(loc="upper left", fontsize=8)
        save_figure(ax, docs / "silo_beverloo.png", dpi=120)

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n = len(runs)
    cols = min(n, 3)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(5.2 * cols, 3.6 * rows), layout="constrained")
    FigureCanvasAgg(fig)
    for k, r in enumerate(runs):
        ax = fig.add_subplot(rows, cols, k + 1)
        res = r["res"]
        plot_discharge(r["discharge"], r["steady"], rate=discharge_rate(r["discharge"], 0.1), ax=ax,
                       title=f"D = {res['ratio']:g} d = {1000 * res['orifice_m']:.0f} mm")
    save_figure(fig, docs / "silo_discharge.png", dpi=100)

    doc = {"args": vars(args), "silo": SILO, "density_kg_m2": DENSITY, "diameters_m": [D_MIN, D_MAX],
           "runs": [r["res"] for r in runs], "beverloo": fits}
    (out / "results.json").write_text(json.dumps(doc, indent=1, default=float))
    print(f"wrote {out / 'results.json'}, {docs / 'silo_discharge.png'}, {docs / 'silo_beverloo.png'}, {docs / 'silo.png'}")


if __name__ == "__main__":
    main()
