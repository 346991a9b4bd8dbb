"""Packing of the pile's core on a pixel map (packing fraction, voids) and hexagonal order."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..io.snapshot import Snapshot
from .context import PileContext
from .pile import near_pairs, pile_mask
from .surface import eroded_profile, surface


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
    """The (ny, nx) pixel map, True where a pixel's centre lies in one of `discs`.

    Coarse pixels (every disc's bounding box at most _BLOCK_BOX pixels a side) are tested for
    a block of discs at once; fine ones one disc at a time (a padded block would cost more).
    Both do the same arithmetic, so the map is the same."""
    img = np.zeros((ny, nx), dtype=bool)
    discs = np.asarray(discs, dtype=np.int64)
    if len(discs) == 0:
        return img
    px = snap.position[discs, 0].astype(float)
    py = snap.position[discs, 1].astype(float)
    r = snap.radius[discs].astype(float)
    a0 = np.maximum(((px - r - x0) / pixel).astype(np.int64) - 1, 0)
    a1 = np.minimum(((px + r - x0) / pixel).astype(np.int64) + 2, nx)
    b0 = np.maximum(((py - r - y0) / pixel).astype(np.int64) - 1, 0)
    b1 = np.minimum(((py + r - y0) / pixel).astype(np.int64) + 2, ny)
    keep = (a0 < a1) & (b0 < b1)
    px, py, r, a0, a1, b0, b1 = (v[keep] for v in (px, py, r, a0, a1, b0, b1))
    xc = x0 + pixel * (np.arange(nx) + 0.5)
    yc = y0 + pixel * (np.arange(ny) + 0.5)
    if len(r) == 0 or max(int((a1 - a0).max()), int((b1 - b0).max())) > _BLOCK_BOX:
        for k in range(len(r)):
            inside = (xc[None, a0[k]:a1[k]] - px[k]) ** 2 + (yc[b0[k]:b1[k], None] - py[k]) ** 2 <= r[k] * r[k]
            img[b0[k]:b1[k], a0[k]:a1[k]] |= inside
        return img
    for s0 in range(0, len(r), 256):
        sl = slice(s0, s0 + 256)
        ia = np.minimum(a0[sl, None] + np.arange(int((a1[sl] - a0[sl]).max()))[None, :], nx - 1)
        ib = np.minimum(b0[sl, None] + np.arange(int((b1[sl] - b0[sl]).max()))[None, :], ny - 1)
        inside = ((xc[ia][:, None, :] - px[sl, None, None]) ** 2 + (yc[ib][:, :, None] - py[sl, None, None]) ** 2
                  <= (r[sl] * r[sl])[:, None, None])
        inside &= (ia < a1[sl, None])[:, None, :] & (ib < b1[sl, None])[:, :, None]  # the box's padding
        k, row, col = np.nonzero(inside)
        img[ib[k, row], ia[k, col]] = True
    return img


# the largest bounding box (pixels a side) that _raster tests a block of discs at a time
_BLOCK_BOX = 40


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
    ctx: PileContext | None = None,
    voids: bool = True,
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
    distribution; every void pixel counts in the packing fraction. ctx: the snapshot's
    PileContext, if made already. voids=False: the fraction only (the voids are not found,
    which is most of the cost: a time series of a thousand frames wants only the fraction).
    """
    if region is None:
        pile = pile_mask(snap) if ctx is None else ctx.pile
    else:
        pile = np.ones(snap.n_discs, dtype=bool)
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
    if not (x1 > x0 and y1 > y0):  # a pile wholly below y = 0 (no floor): nothing to pixelise
        return Packing(math.nan, 0.0, 0.0, 0.0, 0.0, np.zeros(0), 0, np.zeros((0, 0), dtype=np.int8))
    pix = float(pixel) if pixel else float(r.min()) / 10.0
    pix = max(pix, math.sqrt((x1 - x0) * (y1 - y0) / max_pixels))
    nx, ny = max(int(math.ceil((x1 - x0) / pix)), 1), max(int(math.ceil((y1 - y0) / pix)), 1)
    xc = x0 + pix * (np.arange(nx) + 0.5)
    yc = y0 + pix * (np.arange(ny) + 0.5)
    if region is None:
        # sampled at the pixel size, not the default; the context's when that is the pixel
        default_dx = 0.25 * float(r.min())
        s = ctx.surface if ctx is not None and pix == default_dx else surface(snap, dx=pix, pile=pile)
        g = np.interp(xc, s.xs, eroded_profile(s, sd), left=-np.inf, right=-np.inf)
        core = (yc[:, None] > fd) & (yc[:, None] < g[None, :])
        gd = np.interp(p[:, 0], s.xs, eroded_profile(s, sd), left=-np.inf, right=-np.inf)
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
    if not voids:
        return Packing(frac, n_core * pix * pix, pix, sd, fd, np.zeros(0), 0, np.zeros((0, 0), dtype=np.int8),
                       (x0, x0 + nx * pix, y0, y0 + ny * pix), core_discs)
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


def void_histogram(rel: np.ndarray, bins: int = 20) -> dict[str, Any]:
    """Histogram of void areas `rel` given in units of the mean disc area."""
    if len(rel) == 0:
        return {"n_voids": 0, "edges": [], "counts": [], "mean": math.nan, "median": math.nan, "max": math.nan}
    counts, edges = np.histogram(rel, bins=bins)
    return {"n_voids": int(len(rel)), "edges": edges.tolist(), "counts": counts.tolist(),
            "mean": float(rel.mean()), "median": float(np.median(rel)), "max": float(rel.max())}


def void_size_distribution(snap: Snapshot, bins: int = 20, ctx: PileContext | None = None, **kw) -> dict[str, Any]:
    """Histogram of the closed void areas in the core, in units of the mean disc area; the
    other keywords go to `packing`."""
    ctx = PileContext.of(snap) if ctx is None else ctx
    pk = packing(snap, ctx=ctx, **kw)
    return void_histogram(pk.void_areas / ctx.mean_disc_area, bins)


def psi6(snap: Snapshot, neighbours: str = "near", gap_tol: float = 0.1, pile: np.ndarray | None = None,
         ctx: PileContext | None = None) -> np.ndarray:
    """Local hexagonal order psi6_k = (1/n_k) sum_j exp(6 i theta_kj) of every disc (complex).

    neighbours = "near": discs whose gap is below gap_tol (R_k + R_j); "contacts": the disc-disc
    contacts of the snapshot. Discs with fewer than 2 neighbours get NaN. Only pile discs count
    (`pile`: a mask to use instead of the pile of `ctx` or `pile_mask`).
    """
    if pile is None:
        pile = pile_mask(snap) if ctx is None else ctx.pile
    pile = np.asarray(pile, dtype=bool)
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
    """Mean |psi6| over the pile (and over `core` discs if given), and the global |<psi6>|;
    the other keywords go to `psi6`."""
    z = psi6(snap, **kw)
    ok = ~np.isnan(z)
    out = {"psi6": float(np.mean(np.abs(z[ok]))) if ok.any() else math.nan,
           "psi6_global": float(np.abs(np.mean(z[ok]))) if ok.any() else math.nan}
    if core is not None:
        okc = ok & core
        out["psi6_core"] = float(np.mean(np.abs(z[okc]))) if okc.any() else math.nan
    return out
