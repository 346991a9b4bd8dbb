"""Stratification of a poured mixture (Makse, Havlin, King and Stanley, Nature 386, 379, 1997):
a 50/50 mixture of large and small discs poured from a point next to the left wall of a box,
the heap sloping down to the right wall; case A with the large discs rough and the small
smooth (Makse's stratifying mixture), case B with the small discs rough and the large smooth
(Makse's segregating one). Same geometry, sizes, masses and flow rate in both.

    python examples/stratification.py --out /tmp/strat                  # both cases, ~8 min each
    python examples/stratification.py --out /tmp/strat --line 0.06       # and both poured over 6 cm
    python examples/stratification.py --out /tmp/strat --line 0.06 --rolling 0.2 0.05   # docs/results.md
    python examples/stratification.py --out /tmp/strat_q --quick --docs /tmp/strat_q   # a check (~3 min)

Setup (the defaults): large discs 0.04 m (0.2 kg), small 0.02 m (0.05 kg, the paper's mass:
the same areal density), half of the discs of each, drawn at random (seed 0); rough = mu_s 0.9,
mu_d 0.8, smooth = mu_s 0.2, mu_d 0.15, a rough-smooth contact the geometric means (0.42, 0.35);
every other contact constant the paper's (k_n = k_t = 1e5 N/m, e = 0.5, eps = 0.01 m/s), no
rotation; floor and walls mu_s 0.5, mu_d 0.4. A box 0.6 m wide (x from 0 to 0.6 m, 15 large
diameters), walls 1.6 m high; `--discs` (420) discs released at (0.05 m, 1.4 m), 1.25 large
diameters from the left wall, jitter 2 mm, one every 0.02 s at most: a disc
released from rest blocks the drop point until it has fallen clear, so the rate is about
12.5 discs/s (printed: the measured one); dt = 1e-5 s, at most 3 s of final settling.
`--interval T ...`: case A once more for each release interval T (s), a lower flow rate.
`--line W`: both cases once more, the discs released uniformly over a line W m wide whose
left end is one large diameter from the wall, for consecutive discs to block each other less
(16 discs/s measured with W = 0.06 m, against 12.5 at the point). `--rolling R S`: case A once more
with rotation, the elastic-plastic rolling law (eta_r 0.3) at mu_r = R for the rough species and
S for the smooth one (floor and walls 0) and gamma_t = 40 N s/m (the paper's 2 sqrt(m k_t) is
unstable for a rotating disc with several static contacts). `--quick`: 120 discs in a box
0.4 m wide, walls 1.0 m, drop height 0.8 m.

The layering is measured on the final pile (`measure`): the discs are painted on a 2 mm grid;
the free surface is the line fitted through the highest disc tops of the columns (one large
diameter wide) between 20 % and 80 % of the box's width. In vertical columns 2 large diameters
wide between 10 % and 90 % of the width, the large-disc area fraction phi = large / (large +
small) in bins of 5 mm of vertical depth below that line, from one large diameter below it
down to the floor, each column's profile detrended by a least-squares line. Layers parallel
to the surface of wavelength lambda (across the layers) repeat every lambda / cos(angle) down
a column; depths and lags are given across the layers (vertical ones times cos(angle)).
Printed: the contrast (std of the detrended phi, mean over the columns); the autocorrelation
pooled over the columns and its largest value at lags of 2 to 12 large diameters with its lag
(lambda), against the noise 1 / sqrt(n_eff) (n_eff: one independent value per large diameter
of depth); the same for the columns' mean profile at equal depth (layers parallel to the
surface survive that average, noise does not). The segregation: phi against x in 5 columns
of the whole pile and phi(far fifth) - phi(near fifth). Everything is written to
OUT/stratification.json.

Figures (--docs, default docs/): stratification_piles.png (the final piles side by side,
coloured by species), stratification_stills.png (the point-poured cases at four times), stratification_profiles.png
(phi across the layers, the autocorrelations and phi(x)). The movie of both cases side by side
(coloured by species) goes to OUT/stratification.mp4 (--no-movie: none).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import taichi_pile as tp
from taichi_pile.viz.camera import View

ROOT = Path(__file__).resolve().parent.parent
ROUGH = {"mu_s": 0.9, "mu_d": 0.8}
SMOOTH = {"mu_s": 0.2, "mu_d": 0.15}
D_LARGE, D_SMALL = 0.04, 0.02
M_LARGE, M_SMALL = 0.2, 0.05
COLOURS = {"large": "#d62728", "small": "#1f77b4"}


def config(case: str, discs: int, interval: float, width: float, height: float, drop: float,
           dt: float, line: float = 0.0, rolling: tuple | None = None) -> tp.Config:
    """line > 0: the discs are released uniformly over a line this wide (m) whose left end is
    one large diameter from the wall, instead of at the point: consecutive discs rarely block
    each other, so the flow rate can reach 1 / interval."""
    large_mat, small_mat = (ROUGH, SMOOTH) if case == "A" else (SMOOTH, ROUGH)
    extra, material = {}, {"mu_s": 0.5, "mu_d": 0.4}
    if rolling:  # rotation with elastic-plastic rolling resistance: mu_r (rough, smooth)
        rough, smooth = ({**ROUGH, "mu_r": rolling[0]}, {**SMOOTH, "mu_r": rolling[1]})
        large_mat, small_mat = (rough, smooth) if case == "A" else (smooth, rough)
        extra = {"rotation": True}
        material.update(gamma_t=40.0, rolling="elastic-plastic", mu_r=0.0, eta_r=0.3)
    species = [
        {"name": "large", "material": large_mat, "diameters": {"distribution": "mono", "value": D_LARGE},
         "mass": M_LARGE, "colour": COLOURS["large"]},
        {"name": "small", "material": small_mat, "diameters": {"distribution": "mono", "value": D_SMALL},
         "mass": M_SMALL, "colour": COLOURS["small"]},
    ]
    return tp.Config().replace(
        seed=0, dt=dt, species=species, material=material, **extra,
        container={"kind": "box", "width": width, "height": height, "x": width / 2},
        deposition={"n_discs": discs, "jitter": 0.002,
                    "drop_point": [D_LARGE + line / 2 if line else 1.25 * D_LARGE, drop],
                    **({"source": "line", "source_width": line} if line else {}),
                    "release": "interval", "interval": interval,
                    "species": {"large": 0.5, "small": 0.5}, "final_settle_max": 3.0},
        output={"snapshot_every": 0.1, "movie": False})


def run_or_load(cfg: tp.Config, path: Path) -> tuple[tp.Run, float | None]:
    try:
        return tp.load_run(path), None
    except tp.RunError:
        t0 = time.time()
        run = tp.deposit(cfg, out=path, progress=False, overwrite=path.exists())
        return run, time.time() - t0


# ---- the layering measure ---------------------------------------------------------------------

def paint(snap: tp.Snapshot, large: int, width: float, h: float = 2e-3):
    """Grids of the area of large and of small discs (1 where a disc covers the point) over the box."""
    ytop = float((snap.position[:, 1] + snap.radius).max()) + h
    xs = np.arange(0.0, width, h) + h / 2
    ys = np.arange(0.0, ytop, h) + h / 2
    grid = np.zeros((len(ys), len(xs)), dtype=np.int8)  # 0 void, 1 large, 2 small
    for (x, y), r, sp in zip(snap.position, snap.radius, snap.species):
        i0, i1 = max(int((y - r) / h), 0), min(int((y + r) / h) + 1, len(ys))
        j0, j1 = max(int((x - r) / h), 0), min(int((x + r) / h) + 1, len(xs))
        if i0 >= i1 or j0 >= j1:
            continue
        yy, xx = np.meshgrid(ys[i0:i1], xs[j0:j1], indexing="ij")
        inside = (xx - x) ** 2 + (yy - y) ** 2 <= r * r
        grid[i0:i1, j0:j1][inside] = 1 if sp == large else 2
    return xs, ys, grid


def surface_line(snap: tp.Snapshot, width: float):
    """The free surface: a line through the highest disc top in columns of one large diameter
    between 20 % and 80 % of the width; returns (slope dy/dx, intercept, angle in degrees)."""
    top = snap.position[:, 1] + snap.radius
    edges = np.arange(0.2 * width, 0.8 * width + 1e-9, D_LARGE)
    cx, cy = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        sel = (snap.position[:, 0] >= a) & (snap.position[:, 0] < b)
        if sel.any():
            k = np.argmax(np.where(sel, top, -np.inf))
            cx.append(snap.position[k, 0])
            cy.append(top[k])
    slope, icpt = np.polyfit(cx, cy, 1)
    return float(slope), float(icpt), float(np.degrees(np.arctan(-slope)))


def acf(profile: np.ndarray, lags: int):
    """Autocorrelation of the detrended profile (a least-squares line removed) for lags 0..lags-1,
    as sums of products (with the pair counts), to be pooled over profiles."""
    k = np.arange(len(profile))
    d = profile - np.polyval(np.polyfit(k, profile, 1), k)
    num = np.array([np.sum(d[: len(d) - j] * d[j:]) if j < len(d) else 0.0 for j in range(lags)])
    cnt = np.array([max(len(d) - j, 0) for j in range(lags)], dtype=float)
    return d, num, cnt


def peak_beyond(c: np.ndarray, j0: int):
    """The lag (index) of the largest autocorrelation at lags from j0 on (NaN lags left out), or
    None: for layers of wavelength lambda it is near lambda, with a clearly positive value."""
    c = c[: int(np.argmax(np.isnan(c)))] if np.isnan(c).any() else c
    if len(c) <= j0:
        return None
    return j0 + int(np.argmax(c[j0:]))


def measure(snap: tp.Snapshot, cfg: tp.Config, width: float, dz: float = 5e-3) -> dict:
    large = [s.name for s in cfg.species].index("large")
    xs, ys, grid = paint(snap, large, width)
    slope, icpt, angle = surface_line(snap, width)
    cos = float(np.cos(np.arctan(-slope)))
    lags = int(round(12 * D_LARGE / cos / dz))  # up to 12 d_L across the layers
    col = 2 * D_LARGE
    x_edges = np.arange(0.1 * width, 0.9 * width - col + 1e-9, col)
    profiles, num, cnt, contrasts = [], np.zeros(lags), np.zeros(lags), []
    z_grid = ys[:, None]
    for x0 in x_edges:
        sel_x = (xs >= x0) & (xs < x0 + col)
        xc = x0 + col / 2
        depth = icpt + slope * xs[sel_x][None, :] - z_grid  # vertical depth below the surface line
        g = grid[:, sel_x]
        zb = np.floor((depth - D_LARGE) / dz).astype(int)
        keep = zb >= 0
        nb = int(max((icpt + slope * xc - D_LARGE) / dz, 0))  # bins down to the floor
        if nb < 8:
            continue
        keep &= zb < nb
        tot = np.bincount(zb[keep], weights=(g[keep] > 0).astype(float), minlength=nb)
        big = np.bincount(zb[keep], weights=(g[keep] == 1).astype(float), minlength=nb)
        p = big / np.maximum(tot, 1)
        d, a_num, a_cnt = acf(p, lags)
        num += a_num
        cnt += a_cnt
        contrasts.append(float(np.std(d)))
        profiles.append({"x": float(xc), "phi": p.tolist()})
    c = num / np.maximum(cnt, 1)
    c = np.where(cnt >= 0.3 * cnt[0], c / c[0], np.nan)  # lags with at least 30 % of the pairs
    j0 = int(np.ceil(2 * D_LARGE / cos / dz))  # 2 d_L: beyond the discs' own packing order
    j = peak_beyond(c, j0)
    # the profiles on one axis: the depth perpendicular to the surface, averaged over columns
    nmax = max(len(q["phi"]) for q in profiles)
    n_axis = (D_LARGE + dz * (np.arange(nmax) + 0.5)) * cos
    stack = np.full((len(profiles), nmax), np.nan)
    for i, q in enumerate(profiles):
        stack[i, : len(q["phi"])] = q["phi"]
    with np.errstate(all="ignore"):
        mean_prof = np.nanmean(stack, axis=0)
    good = np.sum(~np.isnan(stack), axis=0) >= max(3, len(profiles) // 2)
    dm, m_num, m_cnt = acf(mean_prof[good], lags)
    cm = m_num / np.maximum(m_cnt, 1)
    cm = np.where(m_cnt >= 0.3 * m_cnt[0], cm / cm[0], np.nan)
    jm = peak_beyond(cm, j0)
    # segregation: phi against x over the whole pile, 5 columns
    cols = np.linspace(0.0, width, 6)
    seg = []
    for a, b in zip(cols[:-1], cols[1:]):
        sel = (xs >= a) & (xs < b)
        g = grid[:, sel]
        seg.append(float((g == 1).sum() / max((g > 0).sum(), 1)))
    lag_n = np.arange(lags) * dz * cos  # lag as distance across the layers
    return {
        "surface_angle_deg": angle, "columns": len(profiles), "depth_bin_m": dz,
        "phi_mean": float(np.nanmean(stack)),
        "contrast": float(np.mean(contrasts)),
        "wavelength_m": None if j is None else float(lag_n[j]),
        "acf_at_peak": None if j is None else float(c[j]),
        # the noise of an autocorrelation of n_eff independent values, 1 / sqrt(n_eff), with one
        # value per large diameter of vertical depth (the bins within one disc are correlated)
        "acf_noise": float(1 / np.sqrt(max(cnt[0] * dz / D_LARGE, 1))),
        "acf_noise_mean_profile": float(1 / np.sqrt(max(m_cnt[0] * dz / D_LARGE, 1))),
        "contrast_mean_profile": float(np.std(dm)),
        "wavelength_mean_profile_m": None if jm is None else float(lag_n[jm]),
        "acf_mean_profile_at_peak": None if jm is None else float(cm[jm]),
        "phi_x_columns": seg, "segregation": seg[-1] - seg[0],
        "lag_m": lag_n.tolist(), "acf": [None if np.isnan(v) else float(v) for v in c],
        "acf_mean_profile": [None if np.isnan(v) else float(v) for v in cm],
        "n_m": n_axis.tolist(), "mean_profile": [None if np.isnan(v) else float(v) for v in mean_prof],
        "profiles": profiles,
    }


# ---- figures ------------------------------------------------------------------------------------

def still(run: tp.Run, snap: tp.Snapshot, width: int, height: int) -> np.ndarray:
    """snap drawn in the run's fixed view (the final pile's framing, the species' own colours)."""
    view = View.for_run(run, width=width, height=height)
    return tp.render(snap, width=width, height=height, colour_by="species", view=view)


def fmt(v, scale=1.0, spec=".1f"):
    return "none" if v is None else format(v / scale, spec)


def figures(runs: dict, results: dict, docs: Path, width: float) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    docs.mkdir(parents=True, exist_ok=True)
    written = []
    # the final piles side by side
    fig, axes = plt.subplots(1, len(runs), figsize=(5.5 * len(runs), 6.4))
    for ax, (name, run) in zip(np.atleast_1d(axes), runs.items()):
        ax.imshow(still(run, run.final, 900, 1000))
        r = results[name]
        big, small = ("rough", "smooth") if r["case"] == "A" else ("smooth", "rough")
        ax.set_title(f"{name}: large (red) {big}, small (blue) {small}\n"
                     f"surface {r['surface_angle_deg']:.1f} deg, phi(x) {r['phi_x_columns'][0]:.2f} -> "
                     f"{r['phi_x_columns'][-1]:.2f}", fontsize=10)
        ax.axis("off")
    fig.tight_layout()
    written.append(docs / "stratification_piles.png")
    fig.savefig(written[-1], dpi=100, bbox_inches="tight")
    plt.close(fig)
    # each case at four times
    first = dict(list(runs.items())[:2])  # the point-poured A and B
    fig, axes = plt.subplots(len(first), 4, figsize=(16, 4.8 * len(first)))
    for row, (name, run) in zip(np.atleast_2d(axes), first.items()):
        times = run.snapshots.times
        picks = [int(round(f * (len(times) - 1))) for f in (0.25, 0.5, 0.75, 1.0)]
        for ax, k in zip(row, picks):
            ax.imshow(still(run, run.snapshots[k], 640, 720))
            ax.set_title(f"{name}, t = {times[k]:.1f} s", fontsize=10)
            ax.axis("off")
    fig.tight_layout()
    written.append(docs / "stratification_stills.png")
    fig.savefig(written[-1], dpi=80)
    plt.close(fig)
    # profiles, autocorrelations and segregation
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.8))
    for name, r in results.items():
        nn = np.array(r["n_m"]) / D_LARGE
        mp = np.array([np.nan if v is None else v for v in r["mean_profile"]])
        line, = axes[0].plot(nn, mp, lw=1.5, label=f"{name}: mean of {r['columns']} columns")
        lag = np.array(r["lag_m"]) / D_LARGE
        axes[1].plot(lag, np.array(r["acf"], dtype=float), color=line.get_color(), label=f"{name}: pooled over columns")
        axes[1].plot(lag, np.array(r["acf_mean_profile"], dtype=float), color=line.get_color(), ls=":", label=f"{name}: mean profile")
        xc = (np.arange(5) + 0.5) / 5 * width
        axes[2].plot(xc, r["phi_x_columns"], "o-", color=line.get_color(), label=name)
    axes[0].set_xlabel("depth below the surface, across the layers, n / d_large")
    axes[0].set_ylabel("large-disc area fraction phi")
    axes[0].legend(fontsize=8)
    axes[1].axhline(0, color="k", lw=0.5)
    axes[1].set_xlabel("lag across the layers / d_large")
    axes[1].set_ylabel("autocorrelation of detrended phi")
    axes[1].legend(fontsize=8)
    axes[2].set_xlabel("x, distance from the pour wall (m)")
    axes[2].set_ylabel("phi over the column's depth")
    axes[2].legend(fontsize=8)
    fig.tight_layout()
    written.append(docs / "stratification_profiles.png")
    fig.savefig(written[-1], dpi=100)
    plt.close(fig)
    return written


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=Path("runs/stratification"))
    ap.add_argument("--docs", type=Path, default=ROOT / "docs")
    ap.add_argument("--discs", type=int, default=420)
    ap.add_argument("--interval", type=float, nargs="*", default=[],
                    help="more release intervals (s) for case A, the flow-rate dependence")
    ap.add_argument("--line", type=float, default=0.0,
                    help="also both cases poured over a line this wide (m), at up to 1/0.02 s = 50 discs/s")
    ap.add_argument("--rolling", type=float, nargs=2, metavar=("MU_R_ROUGH", "MU_R_SMOOTH"),
                    help="also case A with rotation and elastic-plastic rolling resistance (gamma_t 40 N s/m)")
    ap.add_argument("--quick", action="store_true", help="120 discs in a 0.4 m box: a check")
    ap.add_argument("--no-movie", action="store_true")
    a = ap.parse_args()
    width, height, drop, discs = (0.4, 1.0, 0.8, 120) if a.quick else (0.6, 1.6, 1.4, a.discs)
    base_interval, dt = 0.02, 1e-5
    cases = [("A", base_interval, 0.0, "point"), ("B", base_interval, 0.0, "point")]
    cases += [(c, base_interval, a.line, "line") for c in "AB" if a.line]
    cases += [("A", iv, 0.0, f"point_{iv:g}s") for iv in a.interval]
    rolls = {}
    if a.rolling:
        cases += [("A", base_interval, 0.0, "rolling")]
        rolls["rolling"] = tuple(a.rolling)
    runs, results = {}, {}
    for case, interval, line, label in cases:
        name = f"{case}_{label}"
        cfg = config(case, discs, interval, width, height, drop, dt, line, rolls.get(label))
        run, wall = run_or_load(cfg, a.out / name)
        runs[name] = run
        r = measure(run.final, cfg, width)
        ts = run.timeseries
        t_last = float(ts["time"][np.argmax(ts["n_discs"] >= discs)])  # the last release (frame)
        r.update(case=case, source=label, line_m=line, interval_s=interval, flow_rate_per_s=discs / max(t_last, 1e-9), discs=discs,
                 t_last_release_s=t_last,
                 wall_s=wall, simulated_s=float(run.final.time))
        results[name] = r
        print(f"{name}: wall {wall if wall is None else round(wall, 1)} s, simulated {run.final.time:.2f} s",
              flush=True)
    head = ("run", "discs/s", "angle (deg)", "phi", "contrast", "lambda/d_L", "acf(lambda)",
            "mean-profile contrast", "lambda/d_L", "acf(lambda)", "phi(x) pour wall .. far wall", "far - near")
    print(" | ".join(head))
    for name, r in results.items():
        print(" | ".join([
            name, f"{r['flow_rate_per_s']:.1f}", f"{r['surface_angle_deg']:.1f}", f"{r['phi_mean']:.3f}",
            f"{r['contrast']:.3f}", fmt(r["wavelength_m"], D_LARGE), fmt(r["acf_at_peak"], 1, ".2f") + f" ± {r['acf_noise']:.2f}",
            f"{r['contrast_mean_profile']:.3f}", fmt(r["wavelength_mean_profile_m"], D_LARGE),
            fmt(r["acf_mean_profile_at_peak"], 1, ".2f") + f" ± {r['acf_noise_mean_profile']:.2f}",
            " ".join(f"{v:.2f}" for v in r["phi_x_columns"]), f"{r['segregation']:+.3f}"]))
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "stratification.json").write_text(json.dumps(results, indent=1))
    for p in figures(runs, results, a.docs, width):
        print("wrote", p)
    if not a.no_movie:
        t0 = time.time()
        two = [runs[n] for n in list(runs)[:2]]
        movie = tp.write_movie(two, a.out / "stratification.mp4", colour_by="species", width=1280)
        print(f"wrote {movie} ({time.time() - t0:.0f} s)")


if __name__ == "__main__":
    main()
