"""Silo discharge: the mass through the orifice over time, its steady rate, and the 2D Beverloo
law fitted to the steady rates of several orifice widths (docs/analysis.md, "Silo discharge").

Pure numpy (no scipy): the Beverloo fit solves C by linear least squares for each k and finds k
by a scan refined by golden-section search.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import numpy as np

from ..io.snapshot import Snapshot

STEADY_RANGE = (0.2, 0.8)  # the steady part: between these fractions of the finally discharged mass


@dataclass(frozen=True)
class Orifice:
    """The orifice of a silo: the line y = y (the silo's floor) between x_min and x_max (m)."""

    y: float
    x_min: float
    x_max: float

    def __post_init__(self) -> None:
        if not self.x_max > self.x_min:
            raise ValueError(f"Orifice: x_max ({self.x_max}) must be greater than x_min ({self.x_min})")

    @property
    def width(self) -> float:
        return self.x_max - self.x_min


@dataclass
class SiloDischarge:
    """The discs that passed through the orifice, and when.

    times, mass: the frame times (s) and the mass discharged by each (kg).
    crossing_times: (K,) when each discharged disc crossed the orifice level, sorted (s);
    crossing_mass: (K,) the discharged mass just after each crossing (kg); discs: (K,) their
    indices. initial_mass: the largest mass of mobile discs above the orifice level in any frame
    (the filled silo). outside: discharged discs whose last position above the level was further than one
    radius outside [x_min, x_max] (0 for a silo without leaks). mean_diameter: of the
    discharged discs (m).
    """

    orifice: Orifice
    times: np.ndarray
    mass: np.ndarray
    crossing_times: np.ndarray
    crossing_mass: np.ndarray
    discs: np.ndarray
    initial_mass: float
    mean_diameter: float
    outside: int

    @property
    def total_mass(self) -> float:
        return float(self.crossing_mass[-1]) if len(self.crossing_mass) else 0.0

    @property
    def fraction(self) -> float:
        """The share of the initial mass that was discharged (well below 1: a jammed silo, or a
        run stopped early)."""
        return self.total_mass / self.initial_mass if self.initial_mass > 0 else math.nan

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.update(total_mass=self.total_mass, fraction=self.fraction, width=self.orifice.width)
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in d.items()}


def discharge(frames: Sequence[Snapshot], orifice: Orifice) -> SiloDischarge:
    """The mass discharged through `orifice` over a series of snapshots.

    Disc k is the same disc in every frame (new discs are appended). A mobile disc is
    discharged once its centre has passed below the orifice level y, after having been seen
    above it; it counts once, at its first crossing, even if it bounces back up. Its crossing
    time is interpolated linearly in y between the last frame above and the first below. Frozen
    discs never count, nor discs that were below the level when first seen (they were never in
    the silo).
    """
    if len(frames) == 0:
        raise ValueError("discharge: the series has no frames")
    y0 = float(orifice.y)
    times: list[float] = []
    seen_above = np.zeros(0, dtype=bool)
    last_y = np.zeros(0)
    last_x = np.zeros(0)
    last_t = np.zeros(0)
    t_cross = np.zeros(0)
    out = np.zeros(0, dtype=bool)
    initial_mass = 0.0
    snap = None
    for snap in frames:
        t = float(snap.time)
        times.append(t)
        n = snap.n_discs
        if n > len(seen_above):  # discs added since the last frame
            grow = n - len(seen_above)
            seen_above = np.concatenate([seen_above, np.zeros(grow, dtype=bool)])
            last_y, last_x, last_t = (np.concatenate([a, np.full(grow, np.nan)]) for a in (last_y, last_x, last_t))
            t_cross = np.concatenate([t_cross, np.full(grow, np.nan)])
            out = np.concatenate([out, np.zeros(grow, dtype=bool)])
        p = np.asarray(snap.position, dtype=float)
        mobile = ~np.asarray(snap.frozen, dtype=bool)
        above = (p[:, 1] >= y0) & mobile
        initial_mass = max(initial_mass, float(np.asarray(snap.mass, dtype=float)[above].sum()))
        new = np.flatnonzero(mobile[:n] & ~above & seen_above[:n] & np.isnan(t_cross[:n]))
        if len(new):
            ya, yb = last_y[new], p[new, 1]
            frac = np.where(ya > yb, (ya - y0) / np.where(ya > yb, ya - yb, 1.0), 1.0)
            t_cross[new] = last_t[new] + np.clip(frac, 0.0, 1.0) * (t - last_t[new])
            r = np.asarray(snap.radius, dtype=float)[new]
            xa = last_x[new]
            out[new] = (xa < orifice.x_min - r) | (xa > orifice.x_max + r)
        seen_above[:n] |= above
        last_y[:n][above] = p[above, 1]
        last_x[:n][above] = p[above, 0]
        last_t[:n][above] = t
    idx = np.flatnonzero(~np.isnan(t_cross))
    order = idx[np.argsort(t_cross[idx], kind="stable")]
    mass = np.asarray(snap.mass, dtype=float)
    ct = t_cross[order]
    cm = np.cumsum(mass[order])
    times_a = np.asarray(times)
    at_frame = np.concatenate([[0.0], cm])[np.searchsorted(ct, times_a, side="right")]
    diam = 2.0 * float(np.mean(np.asarray(snap.radius, dtype=float)[order])) if len(order) else math.nan
    return SiloDischarge(orifice, times_a, at_frame, ct, cm, order.astype(np.int64), initial_mass, diam,
                         int(out[order].sum()))


@dataclass
class DischargeRate:
    """The discharge rate in time bins: edges (B + 1,) s, rate (B,) kg/s (the mass that crossed
    in a bin over its width)."""

    edges: np.ndarray
    rate: np.ndarray

    @property
    def centres(self) -> np.ndarray:
        return 0.5 * (self.edges[1:] + self.edges[:-1])


def discharge_rate(d: SiloDischarge, bin_width: float | None = None) -> DischargeRate:
    """The discharge rate over time in bins of `bin_width` (s; default: the frame span in 20
    bins) from the first frame to the last."""
    t0, t1 = float(d.times[0]), float(d.times[-1])
    span = max(t1 - t0, 1e-12)
    w = span / 20 if bin_width is None else float(bin_width)
    if not w > 0:
        raise ValueError(f"discharge_rate: bin_width must be positive; got {bin_width}")
    nb = max(int(math.ceil(span / w - 1e-9)), 1)
    edges = t0 + w * np.arange(nb + 1)
    dm = np.diff(np.concatenate([[0.0], d.crossing_mass]))
    m, _ = np.histogram(d.crossing_times, bins=edges, weights=dm)
    return DischargeRate(edges, m / w)


@dataclass
class SteadyRate:
    """The steady discharge rate: the slope of a straight line fitted (least squares) to the
    discharged mass against time over the crossings between lo and hi of the finally discharged
    mass. rate (kg/s) and error: the standard error of the mean of the rates in n_blocks equal
    time blocks of the window (the crossings are correlated, so the fit's own standard error,
    fit_error, understates the spread of the flow). intercept: mass at t = 0 of the line."""

    rate: float
    error: float
    fit_error: float
    intercept: float
    t_start: float
    t_end: float
    lo: float
    hi: float
    n_points: int
    block_rates: np.ndarray = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["block_rates"] = self.block_rates.tolist()
        return d


def steady_rate(d: SiloDischarge, lo: float = STEADY_RANGE[0], hi: float = STEADY_RANGE[1],
                n_blocks: int = 5) -> SteadyRate:
    """The steady discharge rate of `d` (see SteadyRate); NaN with fewer than 3 crossings in
    the window."""
    if not 0.0 <= lo < hi <= 1.0:
        raise ValueError(f"steady_rate: need 0 <= lo < hi <= 1; got lo={lo}, hi={hi}")
    total = d.total_mass
    sel = (d.crossing_mass >= lo * total) & (d.crossing_mass <= hi * total)
    t, m = d.crossing_times[sel], d.crossing_mass[sel]
    nan = SteadyRate(math.nan, math.nan, math.nan, math.nan, math.nan, math.nan, lo, hi, int(sel.sum()),
                     np.zeros(0))
    if len(t) < 3 or t[-1] <= t[0]:
        return nan
    A = np.stack([t, np.ones_like(t)], axis=1)
    (slope, icpt), *_ = np.linalg.lstsq(A, m, rcond=None)
    res = m - A @ np.array([slope, icpt])
    sxx = float(np.sum((t - t.mean()) ** 2))
    fit_err = math.sqrt(float(res @ res) / (len(t) - 2) / sxx) if len(t) > 2 else math.inf
    edges = np.linspace(t[0], t[-1], n_blocks + 1)
    dm = np.diff(np.concatenate([[m[0]], m]))  # the first crossing of the window opens it
    blocks = np.histogram(t, bins=edges, weights=dm)[0] / np.diff(edges)
    err = float(np.std(blocks, ddof=1) / math.sqrt(n_blocks)) if n_blocks > 1 else math.nan
    return SteadyRate(float(slope), err, fit_err, float(icpt), float(t[0]), float(t[-1]), lo, hi, len(t), blocks)


# ---- the Beverloo law ------------------------------------------------------------------------


@dataclass
class BeverlooFit:
    """W = C (D - k d)^(3/2) fitted to steady rates W (kg/s) at orifice widths D (m).

    C: kg s^-1 m^-3/2; k: the empty annulus in disc diameters d. C_error, k_error: one
    standard error from the linearised covariance (with the rates' errors sigma given: from
    them; without: scaled by the residual variance). residual: rms of W - fit (kg/s);
    chi2: sum ((W - fit) / sigma)^2 (NaN without sigma). k_at_bound: the best k lies at an end
    of the scanned range (the fit is then not a minimum). c_dimensionless: C / (rho sqrt(g))
    when a bulk (areal) density rho was given.
    """

    C: float
    k: float
    C_error: float
    k_error: float
    residual: float
    relative_residual: float
    chi2: float
    d: float
    widths: np.ndarray
    rates: np.ndarray
    sigma: np.ndarray | None
    covariance: np.ndarray
    k_at_bound: bool
    c_dimensionless: float = math.nan

    def predict(self, widths) -> np.ndarray:
        x = np.asarray(widths, dtype=float) - self.k * self.d
        return self.C * np.where(x > 0, x, 0.0) ** 1.5

    def to_dict(self) -> dict[str, Any]:
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in asdict(self).items()}


def _best_c(D: np.ndarray, W: np.ndarray, w: np.ndarray, k: float, d: float) -> tuple[float, float]:
    """For one k: C by weighted linear least squares and the weighted sum of squared residuals."""
    x = np.clip(D - k * d, 0.0, None) ** 1.5
    sxx = float(np.sum(w * x * x))
    if sxx <= 0:
        return 0.0, float(np.sum(w * W * W))
    c = float(np.sum(w * x * W)) / sxx
    r = W - c * x
    return c, float(np.sum(w * r * r))


def fit_beverloo(widths, rates, d: float, sigma=None, k_range: tuple[float, float | None] = (-3.0, None),
                 bulk_density: float | None = None, g: float = 9.81) -> BeverlooFit:
    """Fit the 2D Beverloo law W = C (D - k d)^(3/2) (see BeverlooFit).

    widths D (m), rates W (kg/s), d: the mean disc diameter (m); sigma: the rates' standard
    errors (weights 1/sigma^2), optional. k is searched in k_range; its upper end defaults to
    just below min(D)/d (beyond it the smallest orifice would have no flow). For each k, C is
    the linear least-squares solution; k minimises the residual, by a scan of 2001 values
    refined by golden-section search. At least 3 widths are needed (two parameters).
    """
    D = np.asarray(widths, dtype=float).reshape(-1)
    W = np.asarray(rates, dtype=float).reshape(-1)
    if len(D) != len(W):
        raise ValueError(f"fit_beverloo: {len(D)} widths but {len(W)} rates")
    if len(D) < 3:
        raise ValueError(f"fit_beverloo: needs at least 3 orifice widths to fit C and k; got {len(D)}")
    if not d > 0:
        raise ValueError(f"fit_beverloo: the disc diameter d must be positive; got {d}")
    if not (np.all(np.isfinite(D)) and np.all(np.isfinite(W))):
        raise ValueError("fit_beverloo: every width and rate must be finite (a NaN steady rate: too few "
                         "crossings in its window; leave that width out)")
    if sigma is not None:
        s = np.asarray(sigma, dtype=float).reshape(-1) * np.ones(len(D))
        if not np.all(s > 0):
            raise ValueError("fit_beverloo: every sigma must be positive")
        w = 1.0 / s**2
    else:
        s, w = None, np.ones(len(D))
    k_hi_max = float(D.min() / d) * (1.0 - 1e-9)
    k_lo = float(k_range[0])
    k_hi = k_hi_max if k_range[1] is None else min(float(k_range[1]), k_hi_max)
    if not k_hi > k_lo:
        raise ValueError(f"fit_beverloo: empty k range [{k_lo}, {k_hi}] (min(D)/d = {D.min() / d:.3g})")
    ks = np.linspace(k_lo, k_hi, 2001)
    ss = np.array([_best_c(D, W, w, k, d)[1] for k in ks])
    i = int(np.argmin(ss))
    a, b = ks[max(i - 1, 0)], ks[min(i + 1, len(ks) - 1)]
    phi = (math.sqrt(5.0) - 1.0) / 2.0
    c1, c2 = b - phi * (b - a), a + phi * (b - a)
    f1, f2 = _best_c(D, W, w, c1, d)[1], _best_c(D, W, w, c2, d)[1]
    while b - a > 1e-12 * max(1.0, abs(a)):
        if f1 <= f2:
            b, c2, f2 = c2, c1, f1
            c1 = b - phi * (b - a)
            f1 = _best_c(D, W, w, c1, d)[1]
        else:
            a, c1, f1 = c1, c2, f2
            c2 = a + phi * (b - a)
            f2 = _best_c(D, W, w, c2, d)[1]
    k = 0.5 * (a + b)
    C, ssr = _best_c(D, W, w, k, d)
    at_bound = i == 0 or i == len(ks) - 1
    x = np.clip(D - k * d, 0.0, None)
    J = np.stack([x**1.5, -1.5 * C * d * np.sqrt(x)], axis=1)
    JtJ = J.T @ (w[:, None] * J)
    try:
        cov = np.linalg.inv(JtJ)
    except np.linalg.LinAlgError:
        cov = np.full((2, 2), np.nan)
    dof = len(D) - 2
    if s is None:
        cov = cov * (ssr / dof if dof > 0 else math.nan)
    fit = C * x**1.5
    rms = math.sqrt(float(np.mean((W - fit) ** 2)))
    rel = math.sqrt(float(np.mean(((W - fit) / W) ** 2))) if np.all(W != 0) else math.nan
    chi2 = float(np.sum(((W - fit) / s) ** 2)) if s is not None else math.nan
    cdl = C / (bulk_density * math.sqrt(g)) if bulk_density else math.nan
    return BeverlooFit(C, k, math.sqrt(max(cov[0, 0], 0.0)), math.sqrt(max(cov[1, 1], 0.0)), rms, rel, chi2,
                       float(d), D, W, s, cov, at_bound, cdl)
