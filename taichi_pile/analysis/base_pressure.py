"""The load on the pile's base: the floor's contact forces as a pressure profile p(x) and a
shear traction, binned (`base_pressure`) or smoothed with a Gaussian of a stated width
(`smoothed_base_pressure`), and the dip under the apex measured on the smoothed profile with
its sensitivity to the width (`pressure_dip`). `floor_pressure`, the older binned summary,
is kept for the code and results that use it.

The base is the floor y = 0 (contacts j = -1); in a world without the floor, a container's
bottom: the lowest horizontal wall (base_key). Side walls are never part of it.
p is the normal force the discs put on the floor per unit length (N/m), shear the tangential
force on the floor along +x per unit length: with t = (-n_y, n_x) = (-1, 0) for the floor
(io/snapshot.py), the force on a disc is (-F_t, F_n) and on the floor (F_t, -F_n).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..io.snapshot import Snapshot
from .context import PileContext

# The widths (in mean diameters of the pile) at which pressure_dip reports the dip ratio, to
# show how much it depends on the width; DIP_WIDTH is the one it reports as the dip.
DIP_WIDTHS = (1.0, 2.0, 3.0, 5.0)
DIP_WIDTH = 2.0


def base_key(snap: Snapshot) -> int:
    """The contact key j of the base: -1 for the floor y = 0; without the floor, the lowest
    horizontal active wall (a container's bottom, -2 - w); 0 (no contact has it) if none."""
    if snap.floor:
        return -1
    walls = np.asarray(snap.walls, dtype=float).reshape(-1, 4)
    flat = np.flatnonzero(np.asarray(snap.wall_active, bool) & (np.abs(walls[:, 1] - walls[:, 3])
                                                               <= 1e-9 * (1 + np.abs(walls[:, 0] - walls[:, 2]))))
    return 0 if len(flat) == 0 else -2 - int(flat[np.argmin(walls[flat, 1])])


def floor_contacts(snap: Snapshot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x of each contact with the base (base_key; the disc's centre: its contact point lies
    straight below it), its normal force and its tangential force on the base along +x."""
    c = snap.contacts
    fl = c.j == base_key(snap)
    x = np.asarray(snap.position, dtype=float)[np.asarray(c.i[fl], dtype=np.int64), 0]
    return x, np.asarray(c.normal_force, dtype=float)[fl], np.asarray(c.tangential_force, dtype=float)[fl]


def apex_x(snap: Snapshot, ctx: PileContext | None = None) -> float:
    """The x of the pile's apex: the middle of the part of its surface above 90 % of its height."""
    ctx = PileContext.of(snap) if ctx is None else ctx
    if not ctx.pile.any():
        return math.nan
    s = ctx.surface
    top = s.xs[s.h >= 0.9 * s.height]
    return 0.5 * float(top.min() + top.max())


def mean_diameter(snap: Snapshot, ctx: PileContext | None = None) -> float:
    pile = (PileContext.of(snap) if ctx is None else ctx).pile
    r = np.asarray(snap.radius, dtype=float)
    return 2.0 * float(np.mean(r[pile] if pile.any() else r))


def base_pressure(snap: Snapshot, bins=None, centre: float | None = None,
                  ctx: PileContext | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x (bin centres, m), p (N/m) and shear (N/m) of the floor's contact forces, binned.

    bins: a bin width (m, float), a number of bins (int) over the floor contacts, or the bin
    edges (an array). Default: bins one mean diameter wide, one of them centred on the apex
    (`centre`, default apex_x). Every floor contact falls in exactly one bin, so
    sum(p * bin widths) is the floor's whole load.
    """
    x, fn, ft = floor_contacts(snap)
    if len(x) == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    if bins is None or isinstance(bins, float):
        w = mean_diameter(snap, ctx) if bins is None else float(bins)
        if not w > 0:
            raise ValueError(f"bins: a bin width must be positive (m), got {bins!r}")
        c = apex_x(snap, ctx) if centre is None else float(centre)
        c = float(np.mean(x)) if math.isnan(c) else c
        k0 = math.floor((x.min() - c) / w - 0.5)
        k1 = math.ceil((x.max() - c) / w + 0.5)
        edges = c + w * (np.arange(k0, k1 + 1) + 0.5)
    elif isinstance(bins, (int, np.integer)):
        pad = 1e-9 * max(1.0, float(np.ptp(x)))  # the last contact inside the last bin
        edges = np.linspace(x.min() - pad, x.max() + pad, int(bins) + 1)
    else:
        edges = np.asarray(bins, dtype=float)
    width = np.diff(edges)
    p = np.histogram(x, bins=edges, weights=fn)[0] / width
    shear = np.histogram(x, bins=edges, weights=ft)[0] / width
    return 0.5 * (edges[1:] + edges[:-1]), p, shear


def smoothed_base_pressure(snap: Snapshot, width: float, x: np.ndarray | None = None,
                           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x, p and shear of the floor's forces coarse-grained along x with a Gaussian of standard
    deviation `width` (m): p(x) = sum_c F_n,c g(x - x_c). No bins; it integrates to the floor's
    load. x: where (default: the contacts' span and 3 widths around it, width / 4 apart)."""
    xc, fn, ft = floor_contacts(snap)
    if x is None:
        if len(xc) == 0:
            return np.zeros(0), np.zeros(0), np.zeros(0)
        x = np.arange(xc.min() - 3 * width, xc.max() + 3 * width + 0.125 * width, 0.25 * width)
    x = np.asarray(x, dtype=float)
    g = np.exp(-0.5 * ((x[:, None] - xc[None, :]) / width) ** 2) / (math.sqrt(2 * math.pi) * width)
    return x, g @ fn, g @ ft


def pressure_dip(snap: Snapshot, width: float | None = None, widths=None, centre: float | None = None,
                 ctx: PileContext | None = None) -> dict[str, Any]:
    """The dip of the base pressure under the apex: dip_ratio = p_w(centre) / max p_w on the
    profile smoothed at `width` (default DIP_WIDTH mean diameters), below 1 a dip; and the
    same ratio at each of `widths` (default DIP_WIDTHS, in mean diameters) as its sensitivity.
    Also the load (N), the maximum and where, and the centre (default apex_x)."""
    ctx = PileContext.of(snap) if ctx is None else ctx
    xc, fn, _ = floor_contacts(snap)
    out: dict[str, Any] = {"width": math.nan if width is None else float(width), "centre": math.nan,
                           "load": float(fn.sum()), "max": math.nan, "x_max": math.nan, "dip_ratio": math.nan,
                           "sensitivity": {}}
    if len(xc) == 0:  # nothing on the floor (a drum, a silo above it, discs in flight)
        return out
    d = mean_diameter(snap, ctx)
    w = DIP_WIDTH * d if width is None else float(width)
    c = apex_x(snap, ctx) if centre is None else float(centre)
    out.update(width=w, centre=c)
    if math.isnan(c):
        return out

    def ratio(width_m: float) -> tuple[float, float, float]:
        xs = np.union1d(np.arange(xc.min(), xc.max() + 0.125 * width_m, 0.25 * width_m), [c])
        _, p, _ = smoothed_base_pressure(snap, width_m, xs)
        k = int(np.argmax(p))
        return float(p[np.searchsorted(xs, c)] / p[k]), float(p[k]), float(xs[k])

    out["dip_ratio"], out["max"], out["x_max"] = ratio(w)
    for k in (DIP_WIDTHS if widths is None else widths):
        out["sensitivity"][f"{k:g}d"] = ratio(k * d)[0]
    return out


def field_base_pressure(cg, y: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """x, p and shear from a coarse-grained field (analysis.coarse_grain) on its grid row
    nearest height y: p = sigma_yy, the downward load through the line, and shear = -sigma_yx,
    the force along +x that the material above the line puts on what is below it, as
    base_pressure's shear is the discs' on the floor (sigma_yx, branch vector up and force on
    the upper disc, is the force on the material above)."""
    k = int(np.argmin(np.abs(cg.y - y)))
    s = cg.stress[k]
    return cg.x.copy(), s[:, 1, 1].copy(), -s[:, 1, 0]


def floor_pressure(snap: Snapshot, bin_width: float | None = None, centre: float | None = None,
                   ctx: PileContext | None = None) -> dict[str, Any]:
    """The older binned summary of base_pressure: the profile in bins of `bin_width` (default
    one mean diameter of the pile) with a bin centred on the apex (`centre`, default apex_x);
    the total (the floor's load), the maximum and where on a 3-bin moving average, and
    dip_ratio = p(centre) / max p on it. Its dip depends on the bin width (docs/analysis.md):
    pressure_dip is the measure that does not."""
    ctx = PileContext.of(snap) if ctx is None else ctx
    _, fn, _ = floor_contacts(snap)
    if len(fn) == 0 or not ctx.pile.any():
        return {"x": [], "pressure": [], "total": 0.0, "max": math.nan, "x_max": math.nan,
                "centre": math.nan, "dip_ratio": math.nan}
    centre = apex_x(snap, ctx) if centre is None else centre
    w = float(bin_width) if bin_width else mean_diameter(snap, ctx)
    xc, p, _ = base_pressure(snap, bins=w, centre=centre, ctx=ctx)
    smooth = np.convolve(p, np.ones(3) / 3.0, mode="same")
    kc = int(np.argmin(np.abs(xc - centre)))
    return {"x": xc.tolist(), "pressure": p.tolist(), "total": float(fn.sum()),
            "max": float(smooth.max()), "x_max": float(xc[int(np.argmax(smooth))]), "centre": float(centre),
            "dip_ratio": float(smooth[kc] / smooth.max()) if smooth.max() > 0 else math.nan}
