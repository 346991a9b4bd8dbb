"""Measurements on snapshots (numpy only): the pile's structure, contacts, forces and events.

Every function takes `Snapshot` objects (see snapshots.py) and returns plain numbers, numpy
arrays or small dataclasses; `analyze(snap)` and `analyze_run(run)` gather everything into a
JSON-serialisable dict. The methods and their defaults are documented in docs/analysis.md.

Conventions: the floor is y = 0; lengths in m, forces in N, angles in degrees. "The pile" is the
largest group of discs connected by disc-disc contacts (`pile_mask`): discs splashed away and
the disc still falling from the drop point are not part of it and are left out of every measure
of the pile's structure.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..io.snapshot import Snapshot

# --------------------------------------------------------------------------------------------
# Groups of discs: the pile and what is apart from it
# --------------------------------------------------------------------------------------------


def _components(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Connected components of the graph (n nodes, edges a-b): the smallest index of each."""
    labels = np.arange(n, dtype=np.int64)
    if n == 0 or len(a) == 0:
        return labels
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    while True:
        lo = np.minimum(labels[a], labels[b])
        new = labels.copy()
        np.minimum.at(new, a, lo)
        np.minimum.at(new, b, lo)
        new = new[new]  # pointer jumping: a label is the index of a node in the same group
        while True:
            nxt = new[new]
            if np.array_equal(nxt, new):
                break
            new = nxt
        if np.array_equal(new, labels):
            return labels
        labels = new


def contact_components(snap: Snapshot) -> np.ndarray:
    """Label of the connected group of each disc through disc-disc contacts.

    The label of a group is the smallest disc index in it (a disc with no disc-disc contact is
    its own group).
    """
    c = snap.contacts
    keep = c.j >= 0
    return _components(snap.n_discs, c.i[keep], c.j[keep])


def discs_apart_from_pile(snap: Snapshot) -> int:
    """How many discs are not in the pile (see pile_mask): splashed away, or still falling."""
    return int(snap.n_discs - pile_mask(snap).sum())


def pile_mask(snap: Snapshot) -> np.ndarray:
    """True for the discs of the pile: the largest group connected by disc-disc contacts, and
    the discs caged inside it (a small disc under the pile's surface touching nothing but the
    floor, or nothing at all).

    Without any disc-disc contact the pile is the discs touching the floor (by their floor
    contacts, or, with no contacts listed at all, by geometry: within 1 % of R of the floor).
    """
    n = snap.n_discs
    if n == 0:
        return np.zeros(0, dtype=bool)
    c = snap.contacts
    if len(c) == 0:
        return np.asarray(snap.position[:, 1] - snap.radius <= 0.01 * snap.radius)
    labels = contact_components(snap)
    counts = np.bincount(labels, minlength=n)
    if counts.max() <= 1:
        on_floor = np.zeros(n, dtype=bool)
        on_floor[c.i[c.j < 0].astype(np.int64)] = True
        return on_floor
    main = labels == np.argmax(counts)
    s = surface(snap, pile=main)
    caged = ~main & (snap.position[:, 1] + snap.radius < s.at(snap.position[:, 0]))
    return main | caged


def near_pairs(snap: Snapshot, gap_tol: float = 0.1, mask: np.ndarray | None = None):
    """Pairs (i, j), i < j, of discs whose gap is below gap_tol * (R_i + R_j) (geometry only)."""
    idx = np.arange(snap.n_discs) if mask is None else np.flatnonzero(mask)
    if len(idx) < 2:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    p = np.asarray(snap.position, dtype=float)[idx]
    r = np.asarray(snap.radius, dtype=float)[idx]
    cell = 2.0 * r.max() * (1.0 + gap_tol)
    keys = np.floor(p / cell).astype(np.int64)
    out_i, out_j = [], []
    order = np.lexsort((keys[:, 1], keys[:, 0]))
    ks = keys[order]
    # cells -> ranges in the sorted order
    uniq, start, cnt = np.unique(ks, axis=0, return_index=True, return_counts=True)
    where = {(int(a), int(b)): (int(s), int(c)) for (a, b), s, c in zip(uniq, start, cnt)}
    for (cx, cy), (s, c) in where.items():
        mine = order[s:s + c]
        for dx, dy in ((0, 0), (1, -1), (1, 0), (1, 1), (0, 1)):
            other = where.get((cx + dx, cy + dy))
            if other is None:
                continue
            theirs = order[other[0]:other[0] + other[1]]
            ii, jj = np.meshgrid(mine, theirs, indexing="ij")
            ii, jj = ii.ravel(), jj.ravel()
            if dx == 0 and dy == 0:
                sel = ii < jj
                ii, jj = ii[sel], jj[sel]
            d = np.hypot(*(p[ii] - p[jj]).T)
            rs = r[ii] + r[jj]
            sel = d - rs < gap_tol * rs
            out_i.append(ii[sel])
            out_j.append(jj[sel])
    a = idx[np.concatenate(out_i)] if out_i else np.zeros(0, dtype=np.int64)
    b = idx[np.concatenate(out_j)] if out_j else np.zeros(0, dtype=np.int64)
    return np.minimum(a, b), np.maximum(a, b)


# --------------------------------------------------------------------------------------------
# The surface: upper envelope of the pile
# --------------------------------------------------------------------------------------------


@dataclass
class Surface:
    """The upper envelope of the pile sampled every dx: h[k] is the highest disc top at xs[k]
    (0 where no pile disc covers xs[k]) and owner[k] the disc it belongs to (-1 if none)."""

    xs: np.ndarray
    h: np.ndarray
    owner: np.ndarray
    pile: np.ndarray  # bool (N,): the pile's discs
    discs: np.ndarray  # indices of the surface discs (owners of at least one sample)

    @property
    def height(self) -> float:
        return float(self.h.max()) if len(self.h) else 0.0

    def at(self, x) -> np.ndarray:
        """The envelope height at x (linear interpolation; 0 outside the pile)."""
        return np.interp(x, self.xs, self.h, left=0.0, right=0.0)


def surface(snap: Snapshot, dx: float | None = None, pile: np.ndarray | None = None) -> Surface:
    """The pile's surface: the top-most disc over every column of width dx.

    dx defaults to a quarter of the smallest pile radius. A disc is a surface disc if it is the
    top-most one over at least one column, i.e. it is seen from straight above.
    """
    pile = pile_mask(snap) if pile is None else np.asarray(pile, dtype=bool)
    idx = np.flatnonzero(pile)
    if len(idx) == 0:
        z = np.zeros(0)
        return Surface(z, z.copy(), np.zeros(0, dtype=np.int64), pile, np.zeros(0, dtype=np.int64))
    x = snap.position[idx, 0].astype(float)
    y = snap.position[idx, 1].astype(float)
    r = snap.radius[idx].astype(float)
    dx = float(dx) if dx else 0.25 * float(r.min())
    x0 = float((x - r).min())
    n = int(math.ceil(((x + r).max() - x0) / dx)) + 1
    xs = x0 + dx * np.arange(n)
    i0 = np.clip(np.ceil((x - r - x0) / dx - 1e-9).astype(np.int64), 0, n - 1)
    i1 = np.clip(np.floor((x + r - x0) / dx + 1e-9).astype(np.int64), 0, n - 1)
    cnt = np.maximum(i1 - i0 + 1, 0)
    disc = np.repeat(np.arange(len(idx)), cnt)
    offs = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    col = i0[disc] + offs
    top = y[disc] + np.sqrt(np.maximum(r[disc] ** 2 - (xs[col] - x[disc]) ** 2, 0.0))
    order = np.lexsort((-top, col))
    col_s, first = np.unique(col[order], return_index=True)
    h = np.zeros(n)
    owner = np.full(n, -1, dtype=np.int64)
    h[col_s] = top[order][first]
    owner[col_s] = idx[disc[order][first]]
    return Surface(xs, h, owner, pile, np.unique(owner[owner >= 0]))


def _semicircle_filter(h: np.ndarray, dx: float, radius: float, op: str) -> np.ndarray:
    """min_u (h(x+u) - c(u)) ('erode') or max_u (h(x+u) + c(u)) ('dilate'), c(u) =
    sqrt(radius^2 - u^2), |u| <= radius; outside the samples h is 0 (the floor)."""
    k = int(radius / dx)
    hp = np.concatenate([np.zeros(k), h, np.zeros(k)])
    out = np.full(len(h), np.inf if op == "erode" else -np.inf)
    for u in range(-k, k + 1):
        cap = math.sqrt(max(radius * radius - (u * dx) ** 2, 0.0))
        seg = hp[k + u:k + u + len(h)]
        out = np.minimum(out, seg - cap) if op == "erode" else np.maximum(out, seg + cap)
    return out


def _eroded(s: Surface, depth: float) -> np.ndarray:
    """g(x): the highest y at which a disc of radius `depth` centred at (x, y) lies below the
    envelope everywhere (the envelope eroded by a semicircle)."""
    if len(s.xs) < 2:
        return s.h - depth
    return _semicircle_filter(s.h, s.xs[1] - s.xs[0], depth, "erode")


def opened_profile(h: np.ndarray, dx: float, radius: float) -> np.ndarray:
    """h as a ball of `radius` pushed up from below sees it (morphological opening): peaks
    narrower than the ball (a single column of discs balancing on the top) are cut off."""
    if len(h) < 2 or radius <= 0:
        return h.copy()
    k = int(radius / dx) + 1
    hp = np.concatenate([np.zeros(2 * k), h, np.zeros(2 * k)])
    centre = _semicircle_filter(hp, dx, radius, "erode")  # highest centre of the ball below h
    opened = _semicircle_filter(centre, dx, radius, "dilate")  # the ball's upper edge
    return np.clip(opened[2 * k:2 * k + len(h)], 0.0, h)


def closed_profile(s: Surface, radius: float) -> np.ndarray:
    """The envelope as a ball of `radius` rolling over it sees it (morphological closing):
    the cusps and valleys narrower than the ball are filled."""
    if len(s.xs) < 2 or radius <= 0:
        return s.h.copy()
    dx = s.xs[1] - s.xs[0]
    k = int(radius / dx) + 1
    hp = np.concatenate([np.zeros(2 * k), s.h, np.zeros(2 * k)])
    centre = _semicircle_filter(hp, dx, radius, "dilate")  # lowest centre height of the ball
    closed = _semicircle_filter(centre, dx, radius, "erode")  # the ball's lower edge
    return np.maximum(closed[2 * k:2 * k + len(s.h)], s.h)


def depth_below_surface(snap: Snapshot, s: Surface | None = None) -> np.ndarray:
    """Distance of every disc centre to the surface envelope (m); surface discs have about
    their radius. Points above the envelope get a negative depth."""
    s = surface(snap) if s is None else s
    p = snap.position.astype(float)
    if len(s.xs) == 0:
        return np.full(snap.n_discs, np.nan)
    pts = np.stack([s.xs, s.h], axis=1)
    # keep the envelope samples that are real corners of the profile (every sample is fine)
    out = np.empty(snap.n_discs)
    for a in range(0, snap.n_discs, 256):
        q = p[a:a + 256]
        d2 = ((q[:, None, :] - pts[None, :, :]) ** 2).sum(axis=2)
        out[a:a + 256] = np.sqrt(d2.min(axis=1))
    above = p[:, 1] > s.at(p[:, 0])
    out[above] *= -1.0
    return out


# --------------------------------------------------------------------------------------------
# 1. Angle of repose
# --------------------------------------------------------------------------------------------


@dataclass
class FlankFit:
    """A straight-line fit to one flank's surface discs (total least squares on the centres)."""

    side: str
    angle: float  # degrees, positive: the slope rising towards the top
    error: float  # one standard error of the angle (degrees)
    n_points: int
    points: np.ndarray  # (n, 2): the centres used in the fit
    centre: tuple[float, float]  # a point on the line
    direction: tuple[float, float]  # unit vector along the line
    x_range: tuple[float, float]
    residual: float  # rms perpendicular distance of the points to the line (m)


@dataclass
class ReposeFit:
    left: FlankFit
    right: FlankFit
    height: float  # pile height: the top of the envelope (m)
    toe_height: float  # points below this height are the toe (excluded)
    top_left: float  # x where the left flank ends (first peak from the left)
    top_right: float
    apex_height_left: float
    apex_height_right: float
    surface: Surface = field(repr=False)

    @property
    def angles(self) -> tuple[float, float]:
        return (self.left.angle, self.right.angle)


def _tls(points: np.ndarray):
    c = points.mean(axis=0)
    cov = np.cov((points - c).T, bias=True)
    w, v = np.linalg.eigh(cov)
    d = v[:, 1]
    if d[0] < 0:
        d = -d
    perp = (points - c) @ v[:, 0]
    n = len(points)
    lam_min, lam_max = max(w[0], 0.0), max(w[1], 1e-300)
    err = math.sqrt(lam_min / ((n - 2) * lam_max)) if n > 2 else math.inf
    return c, d, perp, err


def _flank(points: np.ndarray, side: str, reject: float, min_points: int, floor_sigma: float):
    nan = FlankFit(side, math.nan, math.nan, len(points), points, (math.nan,) * 2, (math.nan,) * 2,
                   (math.nan, math.nan), math.nan)
    if len(points) < max(min_points, 3):
        return nan
    keep = np.ones(len(points), dtype=bool)
    for _ in range(3):
        c, d, perp, err = _tls(points[keep])
        mad = 1.4826 * np.median(np.abs(perp - np.median(perp)))
        sigma = max(mad, floor_sigma)
        res = np.abs((points - c) @ np.array([-d[1], d[0]]))
        new = res <= reject * sigma
        if new.sum() < max(min_points, 3) or np.array_equal(new, keep):
            break
        keep = new
    c, d, perp, err = _tls(points[keep])
    slope = math.degrees(math.atan2(d[1], d[0]))  # in (-90, 90]
    angle = slope if side == "left" else -slope
    pts = points[keep]
    return FlankFit(side, angle, math.degrees(err), int(keep.sum()), pts, (float(c[0]), float(c[1])),
                    (float(d[0]), float(d[1])), (float(pts[:, 0].min()), float(pts[:, 0].max())),
                    float(np.sqrt(np.mean(perp**2))))


def fit_angle_of_repose(
    snap: Snapshot,
    toe_fraction: float = 0.1,
    toe_diameters: float = 1.0,
    top_fraction: float = 0.8,
    dip_diameters: float = 2.0,
    ball_diameters: float = 1.0,
    reject: float = 3.0,
    min_points: int = 4,
    dx: float | None = None,
) -> ReposeFit:
    """The angle of repose of each flank, fitted to the surface discs between toe and top.

    Method (docs/analysis.md): the surface is the upper envelope of the pile (`surface`).
    Scanning from the left toe towards the right, the left flank ends at its first peak: the
    highest point reached before the envelope, smoothed by a ball of `ball_diameters` times the
    largest pile diameter rolled over it and pushed up under it (the cusps between large
    surface discs filled, a single column balancing on the top cut off), falls more than `dip_diameters` mean diameters below it (a crater, or the valley of a
    two-peaked pile), or the pile's highest point if it comes first. The surface discs of the
    flank whose centre lies above the toe height (max(toe_fraction * H, toe_diameters mean
    diameters)) and below top_fraction times the flank's peak height are fitted by a straight
    line (total least squares on their centres,
    outliers beyond `reject` robust sigmas removed). The right flank is the mirror image.
    Returns angles in degrees with one standard error each; NaN where fewer than `min_points`
    discs are left.
    """
    s = surface(snap, dx=dx)
    nan_fit = FlankFit("left", math.nan, math.nan, 0, np.zeros((0, 2)), (math.nan,) * 2,
                       (math.nan,) * 2, (math.nan, math.nan), math.nan)
    if len(s.xs) == 0:
        return ReposeFit(nan_fit, FlankFit(**{**asdict(nan_fit), "side": "right"}), 0.0, 0.0,
                         math.nan, math.nan, 0.0, 0.0, s)
    pile = s.pile
    d_mean = 2.0 * float(np.mean(snap.radius[pile]))
    H = s.height
    toe = max(toe_fraction * H, toe_diameters * d_mean)
    dip = dip_diameters * d_mean
    covered = s.owner >= 0

    ball = ball_diameters * 2.0 * float(snap.radius[pile].max())
    hc = opened_profile(closed_profile(s, ball), s.xs[1] - s.xs[0] if len(s.xs) > 1 else 1.0, ball)

    def first_peak(h: np.ndarray) -> int:
        run = np.maximum.accumulate(h)
        top = h.max()
        fall = np.flatnonzero((run - h > dip) | (h >= top - 1e-12))
        if len(fall) == 0:
            return int(np.argmax(h))
        k = int(fall[0])
        if h[k] >= top - 1e-12:
            return k
        return int(np.argmax(h[:k + 1]))

    kl = first_peak(hc)
    kr = len(s.h) - 1 - first_peak(hc[::-1])
    x = snap.position[:, 0].astype(float)
    y = snap.position[:, 1].astype(float)

    def flank_points(cols: np.ndarray, peak_h: float) -> np.ndarray:
        discs = np.unique(s.owner[cols[covered[cols]]])
        discs = discs[(y[discs] >= toe) & (y[discs] <= top_fraction * peak_h)]
        return np.stack([x[discs], y[discs]], axis=1) if len(discs) else np.zeros((0, 2))

    hl, hr = float(hc[kl]), float(hc[kr])
    floor_sigma = 0.05 * d_mean
    left = _flank(flank_points(np.arange(0, kl + 1), hl), "left", reject, min_points, floor_sigma)
    right = _flank(flank_points(np.arange(kr, len(s.h)), hr), "right", reject, min_points, floor_sigma)
    return ReposeFit(left, right, H, toe, float(s.xs[kl]), float(s.xs[kr]), hl, hr, s)


def angle_of_repose(snap: Snapshot, **kw) -> tuple[float, float]:
    """(left, right) angle of repose in degrees; see `fit_angle_of_repose`."""
    return fit_angle_of_repose(snap, **kw).angles


# --------------------------------------------------------------------------------------------
# 2. Packing: packing fraction, voids, hexagonal order
# --------------------------------------------------------------------------------------------


@dataclass
class Packing:
    fraction: float  # area covered by discs / area of the core region
    core_area: float  # m^2
    pixel: float  # pixel size (m)
    surface_depth: float  # the core is this far below the surface envelope (m)
    floor_depth: float  # ... and this far above the floor (m)
    void_areas: np.ndarray  # areas (m^2) of the closed voids inside the core
    n_voids_cut: int  # voids that touch the core's boundary (left out of void_areas)
    void_map: np.ndarray = field(repr=False)  # (ny, nx) int: 0 disc, 1 void, -1 outside the core
    extent: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # x0, x1, y0, y1 of the map
    core_discs: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool), repr=False)


def _raster(snap: Snapshot, discs: np.ndarray, x0: float, y0: float, pixel: float, nx: int, ny: int):
    img = np.zeros((ny, nx), dtype=bool)
    xc = x0 + pixel * (np.arange(nx) + 0.5)
    yc = y0 + pixel * (np.arange(ny) + 0.5)
    for k in discs:
        px, py = float(snap.position[k, 0]), float(snap.position[k, 1])
        r = float(snap.radius[k])
        a0 = max(int((px - r - x0) / pixel) - 1, 0)
        a1 = min(int((px + r - x0) / pixel) + 2, nx)
        b0 = max(int((py - r - y0) / pixel) - 1, 0)
        b1 = min(int((py + r - y0) / pixel) + 2, ny)
        if a0 >= a1 or b0 >= b1:
            continue
        inside = (xc[None, a0:a1] - px) ** 2 + (yc[b0:b1, None] - py) ** 2 <= r * r
        img[b0:b1, a0:a1] |= inside
    return img


def _label4(mask: np.ndarray) -> np.ndarray:
    """4-connected components of a boolean image: labels (-1 outside), pure numpy."""
    ny, nx = mask.shape
    big = ny * nx
    lab = np.where(mask, np.arange(big).reshape(ny, nx), big)
    flat_mask = mask.ravel()
    while True:
        new = lab.copy()
        new[1:, :] = np.minimum(new[1:, :], lab[:-1, :])
        new[:-1, :] = np.minimum(new[:-1, :], lab[1:, :])
        new[:, 1:] = np.minimum(new[:, 1:], lab[:, :-1])
        new[:, :-1] = np.minimum(new[:, :-1], lab[:, 1:])
        new = np.where(mask, new, big)
        f = new.ravel()
        ext = np.append(f, big)
        for _ in range(20):  # pointer jumping
            g = np.where(flat_mask, ext[f], big)
            if np.array_equal(g, f):
                break
            f = g
            ext = np.append(f, big)
        new = f.reshape(ny, nx)
        if np.array_equal(new, lab):
            break
        lab = new
    return np.where(mask, lab, -1)


def packing(
    snap: Snapshot,
    surface_depth: float | None = None,
    floor_depth: float | None = None,
    region: tuple[float, float, float, float] | None = None,
    pixel: float | None = None,
    max_pixels: int = 4_000_000,
    min_void_pixels: int = 3,
) -> Packing:
    """Packing fraction and voids of the pile core, on a pixel map.

    The core is the part of the pile more than `surface_depth` (default: 2 mean diameters) from
    the surface envelope (a disc of that radius around the point stays below the envelope) and
    more than `floor_depth` (default: 2 mean diameters) above the floor. With `region`
    (x0, x1, y0, y1) the core is that rectangle instead. Pixels of size `pixel` (default: the
    smallest pile radius / 10, coarsened so that the map has at most max_pixels) are disc when
    their centre lies in a disc, void otherwise. Voids are the 4-connected void regions; the
    closed ones (not touching the core's boundary) and larger than `min_void_pixels` (smaller
    ones are the pixelised cusps of the gaps between touching discs) give the void size
    distribution; every void pixel counts in the packing fraction.
    """
    pile = pile_mask(snap) if region is None else np.ones(snap.n_discs, dtype=bool)
    idx = np.flatnonzero(pile)
    if len(idx) == 0:
        return Packing(math.nan, 0.0, 0.0, 0.0, 0.0, np.zeros(0), 0, np.zeros((0, 0), dtype=np.int8))
    r = snap.radius[idx].astype(float)
    d_mean = 2.0 * float(r.mean())
    sd = 2.0 * d_mean if surface_depth is None else float(surface_depth)
    fd = 2.0 * d_mean if floor_depth is None else float(floor_depth)
    p = snap.position.astype(float)
    if region is None:
        x0, x1 = float((p[idx, 0] - r).min()), float((p[idx, 0] + r).max())
        y0, y1 = 0.0, float((p[idx, 1] + r).max())
    else:
        x0, x1, y0, y1 = map(float, region)
    pix = float(pixel) if pixel else float(r.min()) / 10.0
    pix = max(pix, math.sqrt((x1 - x0) * (y1 - y0) / max_pixels))
    nx, ny = max(int(math.ceil((x1 - x0) / pix)), 1), max(int(math.ceil((y1 - y0) / pix)), 1)
    xc = x0 + pix * (np.arange(nx) + 0.5)
    yc = y0 + pix * (np.arange(ny) + 0.5)
    if region is None:
        s = surface(snap, dx=pix, pile=pile)
        g = np.interp(xc, s.xs, _eroded(s, sd), left=-np.inf, right=-np.inf)
        core = (yc[:, None] > fd) & (yc[:, None] < g[None, :])
        gd = np.interp(p[:, 0], s.xs, _eroded(s, sd), left=-np.inf, right=-np.inf)
        core_discs = pile & (p[:, 1] > fd) & (p[:, 1] < gd)
    else:
        core = np.ones((ny, nx), dtype=bool)
        core_discs = pile & (p[:, 0] > x0) & (p[:, 0] < x1) & (p[:, 1] > y0) & (p[:, 1] < y1)
    near = idx[(p[idx, 0] + snap.radius[idx] > x0) & (p[idx, 0] - snap.radius[idx] < x1)]
    if region is not None:  # any disc of the snapshot covers the rectangle
        near = np.arange(snap.n_discs)
    img = _raster(snap, near, x0, y0, pix, nx, ny)
    n_core = int(core.sum())
    if n_core == 0:
        return Packing(math.nan, 0.0, pix, sd, fd, np.zeros(0), 0, np.full((ny, nx), -1, np.int8),
                       (x0, x1, y0, y1), core_discs)
    frac = float((img & core).sum() / n_core)
    void = core & ~img
    lab = _label4(void)
    vmap = np.where(core, np.where(img, 0, 1), -1).astype(np.int8)
    areas, n_cut = np.zeros(0), 0
    if void.any():
        ids, counts = np.unique(lab[void], return_counts=True)
        # a void is cut when one of its pixels touches a pixel outside the core (or the map edge)
        edge = np.zeros_like(core)
        outside = np.pad(~core, 1, constant_values=True)
        edge |= outside[:-2, 1:-1] | outside[2:, 1:-1] | outside[1:-1, :-2] | outside[1:-1, 2:]
        cut_ids = np.unique(lab[void & edge])
        closed = ~np.isin(ids, cut_ids) & (counts >= min_void_pixels)
        areas = counts[closed] * pix * pix
        n_cut = int(len(cut_ids))
    return Packing(frac, n_core * pix * pix, pix, sd, fd, areas, n_cut, vmap, (x0, x0 + nx * pix, y0, y0 + ny * pix),
                   core_discs)


def packing_fraction(snap: Snapshot, **kw) -> float:
    """Packing fraction of the pile core; see `packing`."""
    return packing(snap, **kw).fraction


def void_size_distribution(snap: Snapshot, bins: int = 20, **kw) -> dict[str, Any]:
    """Histogram of the closed void areas in the core, in units of the mean disc area."""
    pk = packing(snap, **kw)
    pile = pile_mask(snap)
    a_disc = float(np.mean(np.pi * snap.radius[pile] ** 2)) if pile.any() else math.nan
    rel = pk.void_areas / a_disc
    if len(rel) == 0:
        return {"n_voids": 0, "edges": [], "counts": [], "mean": math.nan, "median": math.nan, "max": math.nan}
    counts, edges = np.histogram(rel, bins=bins)
    return {"n_voids": int(len(rel)), "edges": edges.tolist(), "counts": counts.tolist(),
            "mean": float(rel.mean()), "median": float(np.median(rel)), "max": float(rel.max())}


def psi6(snap: Snapshot, neighbours: str = "near", gap_tol: float = 0.1, pile: np.ndarray | None = None) -> np.ndarray:
    """Local hexagonal order psi6_k = (1/n_k) sum_j exp(6 i theta_kj) of every disc (complex).

    neighbours = "near": discs whose gap is below gap_tol (R_k + R_j); "contacts": the disc-disc
    contacts of the snapshot. Discs with fewer than 2 neighbours get NaN. Only pile discs count
    (`pile`: a mask to use instead of `pile_mask`).
    """
    pile = pile_mask(snap) if pile is None else np.asarray(pile, dtype=bool)
    if neighbours == "contacts":
        c = snap.contacts
        keep = (c.j >= 0)
        a, b = c.i[keep].astype(np.int64), c.j[keep].astype(np.int64)
        keep = pile[a] & pile[b]
        a, b = a[keep], b[keep]
    elif neighbours == "near":
        a, b = near_pairs(snap, gap_tol=gap_tol, mask=pile)
    else:
        raise ValueError(f"neighbours: must be 'near' or 'contacts', got {neighbours!r}")
    n = snap.n_discs
    d = snap.position[a].astype(float) - snap.position[b].astype(float)
    z = np.exp(6j * np.arctan2(d[:, 1], d[:, 0]))
    acc = np.zeros(n, dtype=complex)
    cnt = np.zeros(n)
    np.add.at(acc, a, z)
    np.add.at(acc, b, z)  # theta + 180 deg gives the same exp(6 i theta)
    np.add.at(cnt, a, 1)
    np.add.at(cnt, b, 1)
    out = np.full(n, np.nan + 0j)
    ok = cnt >= 2
    out[ok] = acc[ok] / cnt[ok]
    return out


def hexagonal_order(snap: Snapshot, core: np.ndarray | None = None, **kw) -> dict[str, float]:
    """Mean |psi6| over the pile (and over `core` discs if given), and the global |<psi6>|."""
    z = psi6(snap, **kw)
    ok = ~np.isnan(z)
    out = {"psi6": float(np.mean(np.abs(z[ok]))) if ok.any() else math.nan,
           "psi6_global": float(np.abs(np.mean(z[ok]))) if ok.any() else math.nan}
    if core is not None:
        okc = ok & core
        out["psi6_core"] = float(np.mean(np.abs(z[okc]))) if okc.any() else math.nan
    return out


# --------------------------------------------------------------------------------------------
# 3. Contacts and forces
# --------------------------------------------------------------------------------------------


def coordination(snap: Snapshot, core: np.ndarray | None = None, min_force: float | None = None) -> dict[str, Any]:
    """Coordination numbers of the pile's discs: disc-disc contacts per disc (floor apart).

    min_force: count only contacts with normal_force > min_force (default: every listed
    contact). Returns the mean over the pile, over `core` discs (when given), over the discs
    not touching the floor, the distribution {z: number of discs}, the mean number of floor
    contacts of the discs on the floor and the fraction of rattlers (z <= 1).
    """
    pile = pile_mask(snap)
    c = snap.contacts
    keep = np.ones(len(c), dtype=bool) if min_force is None else c.normal_force > min_force
    dd = keep & (c.j >= 0)
    fl = keep & (c.j < 0)
    z = np.zeros(snap.n_discs, dtype=np.int64)
    np.add.at(z, c.i[dd].astype(np.int64), 1)
    np.add.at(z, c.j[dd].astype(np.int64), 1)
    zf = np.zeros(snap.n_discs, dtype=np.int64)
    np.add.at(zf, c.i[fl].astype(np.int64), 1)
    zp = z[pile]
    out: dict[str, Any] = {
        "mean": float(zp.mean()) if len(zp) else math.nan,
        "mean_off_floor": float(z[pile & (zf == 0)].mean()) if (pile & (zf == 0)).any() else math.nan,
        "distribution": {int(k): int(v) for k, v in zip(*np.unique(zp, return_counts=True))},
        "n_floor_discs": int((zf[pile] > 0).sum()),
        "floor_contacts": int(fl.sum()),
        "rattler_fraction": float(np.mean(zp <= 1)) if len(zp) else math.nan,
        "mean_with_floor": float((zp + zf[pile]).mean()) if len(zp) else math.nan,
    }
    if core is not None:
        zc = z[core & pile]
        out["mean_core"] = float(zc.mean()) if len(zc) else math.nan
    return out


def contact_modes(snap: Snapshot) -> dict[str, float]:
    """Fractions of static (sticking) contacts: disc-disc, disc-floor and all."""
    c = snap.contacts
    st = np.asarray(c.static, dtype=bool)
    dd, fl = c.j >= 0, c.j < 0

    def frac(m):
        return float(st[m].mean()) if m.any() else math.nan

    return {"static_fraction": frac(dd), "static_fraction_floor": frac(fl),
            "static_fraction_all": frac(np.ones(len(c), dtype=bool)),
            "sliding_fraction": 1.0 - frac(dd) if dd.any() else math.nan,
            "n_contacts": int(dd.sum()), "n_floor_contacts": int(fl.sum())}


def normal_force_distribution(snap: Snapshot, bins: int = 25, f_max: float = 5.0) -> dict[str, Any]:
    """Distribution P(f) of f = F_n / <F_n> over the disc-disc contacts with F_n > 0."""
    c = snap.contacts
    fn = np.asarray(c.normal_force, dtype=float)[(c.j >= 0)]
    fn = fn[fn > 0]
    if len(fn) == 0:
        return {"n": 0, "mean_force": math.nan, "edges": [], "density": [], "std": math.nan,
                "fraction_above_2": math.nan, "max": math.nan}
    f = fn / fn.mean()
    density, edges = np.histogram(f, bins=bins, range=(0.0, f_max), density=False)
    density = density / (len(f) * (edges[1] - edges[0]))
    return {"n": int(len(f)), "mean_force": float(fn.mean()), "edges": edges.tolist(),
            "density": density.tolist(), "std": float(f.std()), "fraction_above_2": float(np.mean(f > 2.0)),
            "max": float(f.max())}


def contact_angles(snap: Snapshot, weight: str | None = None):
    """Orientation of every disc-disc contact normal in [0, 180) degrees (and weights)."""
    c = snap.contacts
    dd = c.j >= 0
    a, b = c.i[dd].astype(np.int64), c.j[dd].astype(np.int64)
    d = snap.position[a].astype(float) - snap.position[b].astype(float)
    ang = np.degrees(np.arctan2(d[:, 1], d[:, 0])) % 180.0
    w = np.ones(len(ang)) if weight is None else np.asarray(c.normal_force, dtype=float)[dd]
    return ang, w


def orientation_distribution(snap: Snapshot, bin_width: float = 5.0, weight: str | None = None) -> dict[str, Any]:
    """Rose diagram of the contact normals: fraction of contacts per bin of `bin_width`
    degrees, bins centred on 0, bin_width, ... (contacts are undirected: [0, 180) covers all;
    the rose plot mirrors it). weight="force" weights each contact by its normal force.
    Peaks: bins that are local maxima holding more than twice the uniform share."""
    ang, w = contact_angles(snap, weight)
    nb = int(round(180.0 / bin_width))
    centres = np.arange(nb) * (180.0 / nb)
    k = np.floor((ang + 90.0 / nb) / (180.0 / nb)).astype(np.int64) % nb
    counts = np.bincount(k, weights=w, minlength=nb)
    total = counts.sum()
    frac = counts / total if total > 0 else counts
    peaks = [float(centres[i]) for i in range(nb)
             if frac[i] > 2.0 / nb and frac[i] >= frac[(i - 1) % nb] and frac[i] >= frac[(i + 1) % nb]]
    return {"bin_centres": centres.tolist(), "fraction": frac.tolist(), "n": int(len(ang)), "peaks": peaks}


def fabric_tensor(snap: Snapshot, weight: str | None = None) -> dict[str, Any]:
    """Fabric tensor F = <n n^T> over disc-disc contacts (trace 1); anisotropy
    a = 2 (l1 - l2) / (l1 + l2) of its eigenvalues (0 isotropic, 2 all along one direction)
    and the major direction (degrees in [0, 180))."""
    ang, w = contact_angles(snap, weight)
    if len(ang) == 0 or w.sum() <= 0:
        return {"tensor": [[math.nan] * 2] * 2, "anisotropy": math.nan, "direction": math.nan}
    t = np.radians(ang)
    n = np.stack([np.cos(t), np.sin(t)], axis=1)
    F = (w[:, None, None] * n[:, :, None] * n[:, None, :]).sum(axis=0) / w.sum()
    ev, vec = np.linalg.eigh(F)
    a = 2.0 * (ev[1] - ev[0]) / (ev[1] + ev[0])
    direction = math.degrees(math.atan2(vec[1, 1], vec[0, 1])) % 180.0
    return {"tensor": F.tolist(), "anisotropy": float(a), "direction": float(direction)}


def floor_pressure(snap: Snapshot, bin_width: float | None = None, centre: float | None = None) -> dict[str, Any]:
    """Normal force on the floor per unit length along x (N/m), in bins of `bin_width`
    (default: one mean diameter of the pile). centre: the x of the apex (default: the middle of
    the pile's top, where the envelope exceeds 90 % of the height). Reports the profile, the
    total (the weight carried by the floor), the maximum and where, and
    dip_ratio = p(centre) / max(p) on a 3-bin moving average (below 1: a stress dip)."""
    c = snap.contacts
    fl = c.j < 0
    pile = pile_mask(snap)
    if not fl.any() or not pile.any():
        return {"x": [], "pressure": [], "total": 0.0, "max": math.nan, "x_max": math.nan,
                "centre": math.nan, "dip_ratio": math.nan}
    xi = snap.position[c.i[fl].astype(np.int64), 0].astype(float)
    fn = np.asarray(c.normal_force, dtype=float)[fl]
    w = float(bin_width) if bin_width else 2.0 * float(np.mean(snap.radius[pile]))
    if centre is None:
        s = surface(snap, pile=pile)
        top = s.xs[s.h >= 0.9 * s.height]
        centre = 0.5 * (top.min() + top.max())
    k0 = math.floor((xi.min() - centre) / w - 0.5)
    k1 = math.ceil((xi.max() - centre) / w + 0.5)
    edges = centre + w * (np.arange(k0, k1 + 1) + 0.5)  # a bin centred on the apex
    p, _ = np.histogram(xi, bins=edges, weights=fn)
    p = p / w
    xc = 0.5 * (edges[1:] + edges[:-1])
    smooth = np.convolve(p, np.ones(3) / 3.0, mode="same")
    kc = int(np.argmin(np.abs(xc - centre)))
    return {"x": xc.tolist(), "pressure": p.tolist(), "total": float(fn.sum()),
            "max": float(smooth.max()), "x_max": float(xc[int(np.argmax(smooth))]), "centre": float(centre),
            "dip_ratio": float(smooth[kc] / smooth.max()) if smooth.max() > 0 else math.nan}


# --------------------------------------------------------------------------------------------
# 4. Events between frames
# --------------------------------------------------------------------------------------------


@dataclass
class EventParams:
    """Thresholds of the event detector (docs/analysis.md). Lengths in units of the disc's own
    radius (move) or of the pile's mean diameter (d)."""

    move: float = 0.2  # a disc moved when |displacement| > move * its radius between frames
    surface_depth: float = 1.0  # a disc is at the surface when its centre is within this many d
    landslide_depth: float = 2.0  # a group reaching deeper than this many d below the surface ...
    landslide_min_size: int = 3  # ... with at least this many discs ...
    coherence: float = 0.6  # ... moving together (|mean d| / mean |d|) is a landslide
    avalanche_min_size: int = 2  # surface groups of at least this many discs moving down
    avalanche_surface_fraction: float = 0.5
    rearrangement_max_size: int = 2  # at most this many discs below the surface, descending
    crater_radius: float = 3.0  # groups within this many d of an impact are a crater ...
    crater_min_size: int = 2  # ... when they have at least this many discs ...
    crater_fraction: float = 0.5  # ... and at least this fraction of them lies within crater_radius
    # (a large group that an impact set going, most of it far from the impact, is classified as
    # a landslide or avalanche, not a crater)
    landing_frames: int = 1  # a disc is a candidate once it has been in the pile this many frames
    link_gap: float = 0.25  # moving discs closer than link_gap * (R_i + R_j) form one group
    merge: bool = True  # an event going on over consecutive frame pairs is one event


@dataclass
class Event:
    kind: str  # surface_avalanche | internal_landslide | internal_rearrangement | crater | other
    t_start: float
    t_end: float
    frame: int  # index of the frame at the start of the interval
    size: int  # number of discs that moved
    depth: float  # the deepest disc's centre below the surface (m)
    mean_depth: float
    x: float  # centroid of the group (m)
    y: float
    displacement: float  # mean displacement of the group's discs (m)
    direction: float  # direction of the mean displacement (degrees, 0 = +x, -90 = down)
    discs: list[int] = field(default_factory=list)
    slip_angle: float = math.nan  # landslides: the slip line's angle (degrees)

    def to_dict(self) -> dict[str, Any]:
        return {k: v for k, v in asdict(self).items()}


def _groups(snap: Snapshot, moving: np.ndarray, link_gap: float) -> list[np.ndarray]:
    idx = np.flatnonzero(moving)
    if len(idx) == 0:
        return []
    a, b = near_pairs(snap, gap_tol=link_gap, mask=moving)
    pos = {k: n for n, k in enumerate(idx)}
    la = np.array([pos[k] for k in a], dtype=np.int64)
    lb = np.array([pos[k] for k in b], dtype=np.int64)
    lab = _components(len(idx), la, lb)
    return [idx[lab == u] for u in np.unique(lab)]


def _slip_angle(snap: Snapshot, group: np.ndarray, moving: np.ndarray, pile: np.ndarray) -> float:
    """Angle of the line between the group and the resting discs below it (TLS fit of the
    midpoints of the near pairs moving-resting)."""
    m = pile.copy()
    a, b = near_pairs(snap, gap_tol=0.25, mask=m)
    g = np.zeros(snap.n_discs, dtype=bool)
    g[group] = True
    rest = pile & ~moving
    sel = (g[a] & rest[b]) | (g[b] & rest[a])
    if sel.sum() < 3:
        return math.nan
    mid = 0.5 * (snap.position[a[sel]] + snap.position[b[sel]]).astype(float)
    c, d, _, _ = _tls(mid)
    return math.degrees(math.atan2(d[1], d[0]))


def detect_events(frames: Sequence[Snapshot], params: EventParams | None = None, **kw) -> list[Event]:
    """Rearrangements between consecutive frames of a series, classified.

    Disc k is the same disc in every frame (new discs are appended). Between frames a and b
    the candidates are the discs that have been in the pile (`pile_mask`) for the last
    `landing_frames` + 1 frames up to a: the disc falling from the drop point, and the disc that
    has just landed and still bounces, are not candidates. A disc moved if its displacement
    exceeds move * R. Moving discs closer than link_gap * (R_i + R_j) (in frame a) form a group.
    A group is, in this order:
      crater               >= crater_min_size discs, at least crater_fraction of them within
                           crater_radius of an impact (a disc that joined the pile between a
                           and b; only its landing point is used, it is not counted in the
                           size); a group mostly far from the impact goes on to the next classes;
      internal_landslide   >= landslide_min_size discs, reaching deeper than landslide_depth
                           below the surface, moving coherently;
      surface_avalanche    >= avalanche_min_size discs, mostly surface discs, moving down;
      internal_rearrangement <= rearrangement_max_size discs, all below the surface layer,
                           moving down while their neighbours stay;
      other                anything else that moved (e.g. a single surface disc rolling).
    Depths are measured in frame a. With params.merge, events of the same kind sharing a disc
    in consecutive intervals are one event.
    """
    P = params or EventParams(**kw)
    events: list[Event] = []
    prev_frame = None
    streak = np.zeros(0, dtype=np.int64)  # frames in a row each disc has been in the pile
    pile_b = None
    for fi in range(len(frames)):
        cur = frames[fi]
        if prev_frame is None:
            prev_frame = cur
            pile_b = pile_mask(cur)
            streak = pile_b.astype(np.int64) * (P.landing_frames + 1)  # the first frame: settled
            continue
        a, b = prev_frame, cur
        prev_frame = cur
        na = a.n_discs
        pile_a = pile_b
        pile_b = pile_mask(b)
        grown = np.zeros(b.n_discs, dtype=np.int64)
        grown[:min(len(streak), b.n_discs)] = streak[:b.n_discs]
        streak_a = grown[:na].copy()
        streak = np.where(pile_b, grown + 1, 0)
        if na == 0 or b.n_discs < na or not pile_a.any():
            continue
        d_mean = 2.0 * float(np.mean(a.radius[pile_a]))
        disp = b.position[:na].astype(float) - a.position.astype(float)
        dist = np.hypot(disp[:, 0], disp[:, 1])
        moving = pile_a & (streak_a > P.landing_frames) & (dist > P.move * a.radius)
        # impacts: discs that were not in the pile in a (falling, or new) and are in b
        joined = np.flatnonzero(pile_b[:na] & ~pile_a)
        new = np.arange(na, b.n_discs)
        joined = np.concatenate([joined, new[pile_b[na:]]])
        impacts = b.position[joined].astype(float) if len(joined) else np.zeros((0, 2))
        if not moving.any():
            continue
        s = surface(a, pile=pile_a)
        depth = depth_below_surface(a, s)
        at_surface = depth <= P.surface_depth * d_mean
        for g in _groups(a, moving, P.link_gap):
            cen = a.position[g].astype(float).mean(axis=0)
            md = disp[g].mean(axis=0)
            coh = float(np.hypot(*md) / dist[g].mean())
            dmax, dmean = float(depth[g].max()), float(depth[g].mean())
            surf_frac = float(at_surface[g].mean())
            kind = "other"
            near = np.zeros(len(g), dtype=bool)
            if len(impacts):
                gap = np.hypot(*(a.position[g][:, None, :] - impacts[None, :, :]).transpose(2, 0, 1))
                near = gap.min(axis=1) <= P.crater_radius * d_mean
            if len(g) >= P.crater_min_size and near.any() and near.mean() >= P.crater_fraction:
                kind = "crater"
            elif len(g) >= P.landslide_min_size and dmax > P.landslide_depth * d_mean and coh >= P.coherence:
                kind = "internal_landslide"
            elif len(g) >= P.avalanche_min_size and surf_frac >= P.avalanche_surface_fraction and md[1] < 0:
                kind = "surface_avalanche"
            elif len(g) <= P.rearrangement_max_size and not at_surface[g].any() and md[1] < 0:
                kind = "internal_rearrangement"
            ev = Event(kind, float(a.time), float(b.time), fi - 1, int(len(g)), dmax, dmean, float(cen[0]),
                       float(cen[1]), float(np.hypot(*md)), float(math.degrees(math.atan2(md[1], md[0]))),
                       [int(k) for k in g])
            if kind == "internal_landslide":
                ev.slip_angle = _slip_angle(a, g, moving, pile_a)
            events.append(ev)
    if P.merge:
        events = _merge_events(events)
    return events


def _merge_events(events: list[Event]) -> list[Event]:
    out: list[Event] = []
    open_: list[Event] = []  # events that ended at the previous interval
    by_frame: dict[int, list[Event]] = {}
    for e in events:
        by_frame.setdefault(e.frame, []).append(e)
    last_frame = None
    for f in sorted(by_frame):
        still = []
        for e in by_frame[f]:
            host = None
            if last_frame == f - 1:
                for o in open_:
                    if o.kind == e.kind and set(o.discs) & set(e.discs):
                        host = o
                        break
            if host is None:
                out.append(e)
                still.append(e)
            else:
                merged = sorted(set(host.discs) | set(e.discs))
                host.t_end = e.t_end
                host.depth = max(host.depth, e.depth)
                host.displacement += e.displacement
                host.size = len(merged)
                host.discs = merged
                if host not in still:
                    still.append(host)
        open_ = still
        last_frame = f
    return out


def event_summary(events: list[Event]) -> dict[str, Any]:
    kinds = ("surface_avalanche", "internal_landslide", "internal_rearrangement", "crater", "other")
    out: dict[str, Any] = {}
    for k in kinds:
        ev = [e for e in events if e.kind == k]
        out[k] = {"count": len(ev), "mean_size": float(np.mean([e.size for e in ev])) if ev else math.nan,
                  "max_size": int(max((e.size for e in ev), default=0))}
    return out


# --------------------------------------------------------------------------------------------
# Everything together
# --------------------------------------------------------------------------------------------


def analyze(snap: Snapshot) -> dict[str, Any]:
    """Every measure of one snapshot, as a JSON-serialisable dict (NaN written as null)."""
    pile = pile_mask(snap)
    fit = fit_angle_of_repose(snap)
    pk = packing(snap)
    a_disc = float(np.mean(np.pi * snap.radius[pile] ** 2)) if pile.any() else math.nan
    voids = pk.void_areas / a_disc if len(pk.void_areas) else np.zeros(0)
    out = {
        "time": float(snap.time),
        "n_discs": int(snap.n_discs),
        "n_pile": int(pile.sum()),
        "n_apart": int(snap.n_discs - pile.sum()),
        "height": fit.height,
        "width": float((snap.position[pile, 0] + snap.radius[pile]).max()
                       - (snap.position[pile, 0] - snap.radius[pile]).min()) if pile.any() else math.nan,
        "angle_left": fit.left.angle, "angle_left_err": fit.left.error, "angle_left_n": fit.left.n_points,
        "angle_right": fit.right.angle, "angle_right_err": fit.right.error, "angle_right_n": fit.right.n_points,
        "angle_mean": float(np.nanmean([fit.left.angle, fit.right.angle]))
        if not (math.isnan(fit.left.angle) and math.isnan(fit.right.angle)) else math.nan,
        "packing_fraction": pk.fraction,
        "core_area": pk.core_area,
        "n_core_discs": int(pk.core_discs.sum()) if len(pk.core_discs) else 0,
        "voids": {"n_closed": int(len(voids)), "n_cut": pk.n_voids_cut,
                  "mean_area_rel": float(voids.mean()) if len(voids) else math.nan,
                  "median_area_rel": float(np.median(voids)) if len(voids) else math.nan,
                  "max_area_rel": float(voids.max()) if len(voids) else math.nan,
                  "histogram": void_size_distribution(snap) if len(voids) else {}},
        **hexagonal_order(snap, core=pk.core_discs if len(pk.core_discs) else None),
        "coordination": coordination(snap, core=pk.core_discs if len(pk.core_discs) else None),
        **contact_modes(snap),
        "normal_force": normal_force_distribution(snap),
        "orientation": orientation_distribution(snap),
        "fabric": fabric_tensor(snap),
        "floor_pressure": floor_pressure(snap),
        "kinetic_energy": snap.kinetic_energy(),
    }
    return _jsonable(out)


def analyze_run(run, events: bool = True, event_params: EventParams | None = None, stride: int = 1,
                progress: bool = False) -> dict[str, Any]:
    """All numbers of a run: the final state (`analyze`) and the events of its snapshot series
    (every `stride`-th frame; a progress bar on stderr with progress=True). JSON-serialisable."""
    final = run.final
    out: dict[str, Any] = {"run": str(getattr(run, "path", "")), "final": analyze(final)}
    try:
        cfg = run.config
        out["config"] = {"mu_s": cfg.material.mu_s, "mu_d": cfg.material.mu_d,
                         "floor_mu_s": cfg.floor_material.mu_s, "floor_mu_d": cfg.floor_material.mu_d,
                         "restitution": cfg.material.restitution, "seed": cfg.seed,
                         "n_discs": cfg.deposition.n_discs, "diameters": cfg.deposition.diameters.distribution}
    except Exception:  # noqa: BLE001 - a run without a readable config still has numbers
        out["config"] = {}
    if events:
        series = run.snapshots
        frames = _Strided(series, stride, progress)
        ev = detect_events(frames, event_params)
        frames.close()
        out["events"] = {"n_frames": len(frames), "summary": event_summary(ev),
                         "list": [e.to_dict() for e in ev]}
    return _jsonable(out)


class _Strided(Sequence):
    """Every stride-th frame of a series; reports the frames read on a progress bar."""

    def __init__(self, seq, stride, progress=False):
        from ..progress import ProgressBar

        self.seq, self.stride = seq, max(int(stride), 1)
        self.bar = ProgressBar(len(self), label="events", enabled=progress)

    def __len__(self):
        return (len(self.seq) + self.stride - 1) // self.stride

    def __getitem__(self, k):
        self.bar.update(k + 1, f"frame {k + 1}/{len(self)}")
        return self.seq[k * self.stride]

    def close(self):
        self.bar.close(f"{len(self)} frames")


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.bool_, bool)):
        return bool(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        return None if (math.isnan(v) or math.isinf(v)) else v
    return x


def _fmt(v, spec=".3f") -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else format(v, spec)
    return str(v)


_TABLE = [
    ("discs (pile / apart)", lambda r: f"{r['n_pile']} / {r['n_apart']}"),
    ("height (m)", lambda r: _fmt(r["height"])),
    ("angle of repose left (deg)", lambda r: f"{_fmt(r['angle_left'], '.2f')} +- {_fmt(r['angle_left_err'], '.2f')}"),
    ("angle of repose right (deg)", lambda r: f"{_fmt(r['angle_right'], '.2f')} +- {_fmt(r['angle_right_err'], '.2f')}"),
    ("packing fraction (core)", lambda r: _fmt(r["packing_fraction"], ".4f")),
    ("closed voids / mean area (disc areas)", lambda r: f"{r['voids']['n_closed']} / {_fmt(r['voids']['mean_area_rel'])}"),
    ("psi6 (pile / core)", lambda r: f"{_fmt(r['psi6'])} / {_fmt(r.get('psi6_core'))}"),
    ("coordination (pile / core)", lambda r: f"{_fmt(r['coordination']['mean'], '.2f')} / "
                                            f"{_fmt(r['coordination'].get('mean_core'), '.2f')}"),
    ("floor contacts", lambda r: str(r["coordination"]["floor_contacts"])),
    ("rattlers (z <= 1)", lambda r: _fmt(r["coordination"]["rattler_fraction"])),
    ("static contacts", lambda r: _fmt(r["static_fraction"])),
    ("F_n / <F_n>: std, P(f > 2)", lambda r: f"{_fmt(r['normal_force']['std'])}, "
                                             f"{_fmt(r['normal_force']['fraction_above_2'])}"),
    ("orientation peaks (deg)", lambda r: ", ".join(f"{p:.0f}" for p in r["orientation"]["peaks"]) or "-"),
    ("fabric anisotropy / direction", lambda r: f"{_fmt(r['fabric']['anisotropy'])} / "
                                                f"{_fmt(r['fabric']['direction'], '.1f')}"),
    ("floor load (N), dip ratio", lambda r: f"{_fmt(r['floor_pressure']['total'], '.2f')}, "
                                            f"{_fmt(r['floor_pressure']['dip_ratio'])}"),
]


def format_table(results) -> str:
    """A plain-text table of `analyze_run` (or `analyze`) results; a list of them gives one
    column each."""
    many = results if isinstance(results, (list, tuple)) else [results]
    finals = [r.get("final", r) for r in many]
    rows = [[name] + [fn(f) for f in finals] for name, fn in _TABLE]
    evs = [r.get("events") for r in many]
    if any(evs):
        for k in ("surface_avalanche", "internal_landslide", "internal_rearrangement", "crater"):
            rows.append([f"events: {k.replace('_', ' ')}"] +
                        [str(e["summary"][k]["count"]) if e else "-" for e in evs])
    if len(many) > 1:
        rows.insert(0, ["run"] + [Path(r.get("run", "")).name or f"#{k}" for k, r in enumerate(many)])
    widths = [max(len(row[c]) for row in rows) for c in range(len(rows[0]))]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in rows)


def write_analysis(run, out: str | Path | None = None, figures: bool = True, events: bool = True,
                   stride: int = 1, progress: bool = False) -> dict[str, Any]:
    """Analyse a run and write analysis.json and the figures (rose diagram, normal-force
    distribution, angle fit over the pile, event timeline) into `out` (default: the run
    directory). Returns {"results": the dict, "files": [paths written]}."""
    from ..io.atomic import write_json_atomic

    res = analyze_run(run, events=events, stride=stride, progress=progress)
    out = Path(out) if out is not None else Path(run.path)
    out.mkdir(parents=True, exist_ok=True)
    files = [out / "analysis.json"]
    write_json_atomic(files[0], res)
    if figures:
        files += write_figures(run.final, res, out)
    return {"results": res, "files": [str(f) for f in files]}


def write_figures(snap: Snapshot, results: dict[str, Any], out: str | Path) -> list[Path]:
    """The analysis figures of one run as PNG files in `out`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    final = results.get("final", results)
    files = []

    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="polar")
    plot_rose(final["orientation"], ax)
    files.append(_save(fig, out / "analysis_rose.png"))

    fig, ax = plt.subplots(figsize=(5, 4))
    plot_force_distribution(final["normal_force"], ax)
    files.append(_save(fig, out / "analysis_forces.png"))

    fig, ax = plt.subplots(figsize=(9, 4.5))
    plot_angle_fit(snap, ax)
    files.append(_save(fig, out / "analysis_angle.png"))

    if "events" in results:
        fig, ax = plt.subplots(figsize=(9, 3.5))
        plot_event_timeline(results["events"]["list"], ax)
        files.append(_save(fig, out / "analysis_events.png"))
    return files


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_rose(orientation: dict[str, Any], ax, label: str | None = None, color: str = "C0") -> None:
    """Rose diagram of contact normals on a polar axis (the [0, 180) bins mirrored)."""
    c = np.radians(np.asarray(orientation["bin_centres"], dtype=float))
    f = np.asarray(orientation["fraction"], dtype=float)
    if len(c) == 0:
        return
    width = c[1] - c[0] if len(c) > 1 else np.pi
    ax.bar(np.concatenate([c, c + np.pi]), np.concatenate([f, f]), width=width, bottom=0.0,
           color=color, alpha=0.7, edgecolor="k", linewidth=0.3, label=label)
    ax.set_title(f"contact orientations (n = {orientation['n']})")


def plot_force_distribution(nf: dict[str, Any], ax, label: str | None = None) -> None:
    e = np.asarray(nf.get("edges") or [], dtype=float)
    d = np.asarray(nf.get("density") or [], dtype=float)
    if len(e) < 2:
        return
    xc = 0.5 * (e[1:] + e[:-1])
    ok = d > 0
    ax.semilogy(xc[ok], d[ok], "o-", ms=3, label=label or f"n = {nf['n']}")
    ax.semilogy(xc, np.exp(-xc), "k--", lw=0.8, label="exp(-f)")
    ax.set_xlabel("f = F_n / <F_n>")
    ax.set_ylabel("P(f)")
    ax.legend()


def plot_angle_fit(snap: Snapshot, ax, title: str | None = None) -> ReposeFit:
    """The pile (discs of the pile grey, surface discs dark, apart discs light) with the two
    fitted flanks and their angles."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    fit = fit_angle_of_repose(snap)
    s = fit.surface
    colours = np.where(s.pile, "0.7", "0.92").astype(object)
    colours[s.discs] = "0.35"
    circles = [Circle((float(p[0]), float(p[1])), float(r)) for p, r in zip(snap.position, snap.radius)]
    ax.add_collection(PatchCollection(circles, facecolors=list(colours), edgecolors="none"))
    for f, col in ((fit.left, "C3"), (fit.right, "C0")):
        if math.isnan(f.angle):
            continue
        ax.plot(f.points[:, 0], f.points[:, 1], ".", color=col, ms=4)
        xa, xb = f.x_range
        cx, cy = f.centre
        dx, dy = f.direction
        ts = np.array([(xa - cx) / dx, (xb - cx) / dx])
        ax.plot(cx + ts * dx, cy + ts * dy, "-", color=col, lw=1.5,
                label=f"{f.side}: {f.angle:.1f} +- {f.error:.1f} deg")
    ax.axhline(0.0, color="k", lw=0.8)
    if len(snap.radius):
        pad = float(snap.radius.max())
        pile = s.pile if s.pile.any() else np.ones(snap.n_discs, dtype=bool)
        ax.set_xlim(float((snap.position[pile, 0]).min()) - 3 * pad, float((snap.position[pile, 0]).max()) + 3 * pad)
        ax.set_ylim(-pad, max(fit.height, pad) * 1.15 + pad)
    ax.set_aspect("equal")
    if ax.get_legend_handles_labels()[0]:  # no flank could be fitted on a tiny pile
        ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title or "angle of repose")
    return fit


def plot_event_timeline(events: list[dict[str, Any]], ax) -> None:
    kinds = ["surface_avalanche", "internal_landslide", "internal_rearrangement", "crater", "other"]
    for k, kind in enumerate(kinds):
        ev = [e for e in events if e["kind"] == kind]
        if not ev:
            continue
        t = [0.5 * (e["t_start"] + e["t_end"]) for e in ev]
        sz = [e["size"] for e in ev]
        ax.scatter(t, [k] * len(t), s=8 + 6 * np.asarray(sz, dtype=float), alpha=0.5, label=f"{kind} ({len(ev)})")
    ax.set_yticks(range(len(kinds)))
    ax.set_yticklabels([k.replace("_", " ") for k in kinds])
    ax.set_xlabel("time (s)")
    ax.set_title("events (marker area ~ size)")
