"""The rasteriser: discs and force lines, given in pixels, composited into an RGB image by
one Taichi kernel.

Discs and segments are first binned into TILE x TILE pixel screen tiles on the host (numpy,
vectorised); each pixel then loops over the few items of its own tile only, so the cost is
about (pixels + covered tiles), not pixels x discs. A tile that no item touches shows the
backdrop alone, which depends on the row only: the whole image is first filled with it by
copying rows (numpy), and the kernel draws only the tiles that items touch. In a movie frame
most tiles are sky, and the kernel's byte-wise stores cost more than the row copies. Items
are composited in index order, so a frame is deterministic with any number of threads. Edges are anti-aliased analytically
(coverage = clamp(r - d + 1/2, 0, 1) with d the distance from the pixel centre).

The kernel takes numpy arrays through `ti.types.ndarray`, one named array per quantity, so it
compiles once per process whatever the image size or the number of items, and it holds no
Taichi field (the runtime may be re-initialised after a picture; see engine.runtime).
This module knows pixels only; render.py turns snapshots into DiscRows and SegmentRows.
"""

from dataclasses import dataclass, fields

import numpy as np
import taichi as ti

TILE = 8  # screen tile (pixels) for binning discs and segments

_vec2 = ti.types.vector(2, ti.f32)
_vec3 = ti.types.vector(3, ti.f32)


@dataclass(frozen=True)
class DiscRows:
    """The discs of a frame, in drawing order (the last on top); pixels, y down.

    Any float dtype: rasterise() bins the discs from these values as they are and gives the
    kernel float32 copies.
    """

    centre: np.ndarray  # (N, 2) x, y
    radius: np.ndarray  # (N,)
    fill: np.ndarray  # (N, 3) RGB 0..255
    angle: np.ndarray  # (N,) of the rotation line (rad, counter-clockwise as in the world)

    def __post_init__(self):
        lengths = {len(self.centre), len(self.radius), len(self.fill), len(self.angle)}
        if len(lengths) > 1:  # the kernel reads every quantity of a disc by its index
            raise ValueError(f"DiscRows: quantities of different lengths {sorted(lengths)}")

    @classmethod
    def zeros(cls, n: int) -> "DiscRows":
        return cls(np.zeros((n, 2)), np.zeros(n), np.zeros((n, 3)), np.zeros(n))


@dataclass(frozen=True)
class SegmentRows:
    """Force lines a -> b of a frame, in drawing order (the last on top); pixels, y down."""

    start: np.ndarray  # (M, 2) float32: a
    along: np.ndarray  # (M, 2) float32: b - a
    inv_length2: np.ndarray  # (M,) float32: 1 / |b - a|^2, 0 for a point
    half_width: np.ndarray  # (M,) float32
    colour: np.ndarray  # (M, 3) float32 RGB 0..255
    box_lo: np.ndarray  # (M, 2) float32: the pixel box the line can touch, low corner
    box_hi: np.ndarray  # (M, 2) float32: high corner

    @classmethod
    def between(cls, ax, ay, bx, by, half_width, colour) -> "SegmentRows":
        """Lines from (ax, ay) to (bx, by) (pixel arrays) of the given half widths and colours
        ((M, 3) or one RGB)."""
        ux, uy = bx - ax, by - ay
        len2 = ux * ux + uy * uy
        reach = np.maximum(half_width, 0.5) + 0.5  # a thin line still touches its pixel
        m = len(half_width)
        f32 = np.float32
        return cls(
            start=np.column_stack([ax, ay]).astype(f32),
            along=np.column_stack([ux, uy]).astype(f32),
            inv_length2=np.where(len2 > 0, 1.0 / np.maximum(len2, 1e-30), 0.0).astype(f32),
            half_width=np.asarray(half_width, f32),
            colour=np.ascontiguousarray(np.broadcast_to(np.asarray(colour, f32), (m, 3))),
            box_lo=np.column_stack([np.minimum(ax, bx) - reach, np.minimum(ay, by) - reach]).astype(f32),
            box_hi=np.column_stack([np.maximum(ax, bx) + reach, np.maximum(ay, by) + reach]).astype(f32),
        )

    @classmethod
    def none(cls) -> "SegmentRows":
        return cls.between(*(np.zeros(0),) * 5, np.zeros((0, 3)))

    def __len__(self) -> int:
        return len(self.half_width)

    def then(self, other: "SegmentRows") -> "SegmentRows":
        """These lines, then `other` drawn over them (either may be empty)."""
        if len(other) == 0:
            return self
        if len(self) == 0:
            return other
        return SegmentRows(*(np.concatenate([getattr(self, f.name), getattr(other, f.name)])
                             for f in fields(SegmentRows)))


@dataclass(frozen=True)
class Backdrop:
    """What a frame draws besides its discs and lines, and how it draws the discs."""

    background: tuple[float, float, float]  # RGB above the floor
    floor: tuple[float, float, float]  # RGB below y = 0
    floor_y: float  # the pixel row of y = 0
    fade: float  # how far discs fade towards the background, 0..1
    outline: float  # width (pixels) of a darkened rim on each disc, 0 for none
    outline_dark: float  # brightness of the rim, 0..1
    rotation: bool  # a radius line on each disc at its angle
    rotation_colour: tuple[float, float, float]
    rotation_half_width: float  # pixels


def bin_tiles(x0, y0, x1, y1, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Screen-tile lists of pixel bounding boxes: (start (ntiles + 1,), items), items of a tile
    in ascending index order."""
    ntx, nty = -(-width // TILE), -(-height // TILE)
    ntiles = ntx * nty
    n = len(x0)
    if n == 0:
        return np.zeros(ntiles + 1, np.int32), np.zeros(1, np.int32)
    visible = (x1 >= 0) & (y1 >= 0) & (x0 < width) & (y0 < height)
    tx0 = np.clip(np.floor(x0 / TILE), 0, ntx - 1).astype(np.int64)
    tx1 = np.clip(np.floor(x1 / TILE), 0, ntx - 1).astype(np.int64)
    ty0 = np.clip(np.floor(y0 / TILE), 0, nty - 1).astype(np.int64)
    ty1 = np.clip(np.floor(y1 / TILE), 0, nty - 1).astype(np.int64)
    w = tx1 - tx0 + 1
    counts = np.where(visible, w * (ty1 - ty0 + 1), 0)
    total = int(counts.sum())
    if total == 0:
        return np.zeros(ntiles + 1, np.int32), np.zeros(1, np.int32)
    item = np.repeat(np.arange(n), counts)
    offs = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    wi = w[item]
    tiles = (ty0[item] + offs // wi) * ntx + tx0[item] + offs % wi
    order = np.argsort(tiles, kind="stable")
    start = np.zeros(ntiles + 1, np.int32)
    start[1:] = np.cumsum(np.bincount(tiles, minlength=ntiles))
    return start, item[order].astype(np.int32)


def _for_kernel(a: np.ndarray) -> np.ndarray:
    """float32, contiguous, at least one row (the kernel never reads the padding: no tile
    lists it)."""
    a = np.ascontiguousarray(a, np.float32)
    return a if len(a) else np.zeros((1, *a.shape[1:]), np.float32)


def backdrop_rows(height: int, backdrop: Backdrop) -> np.ndarray:
    """The backdrop's colour of each pixel row, (height, 3) float32 RGB: the sky, the floor
    below floor_y and the row that the floor's edge crosses blended by its coverage. The kernel
    composites a busy tile's pixels over these, and fill_backdrop rounds them for the others,
    so both kinds of tile show the same backdrop."""
    f32 = np.float32
    bg, floor = np.asarray(backdrop.background, f32), np.asarray(backdrop.floor, f32)
    below = np.clip(np.arange(height, dtype=f32) + f32(1.0) - f32(backdrop.floor_y), f32(0.0), f32(1.0))
    return np.ascontiguousarray(bg + (floor - bg) * below[:, None], dtype=f32)


def fill_backdrop(img: np.ndarray, rows: np.ndarray) -> None:
    """Fill img ((H, W, 3) uint8, C-contiguous) with the backdrop_rows `rows`, rounded as the
    kernel rounds a pixel: runs of rows of one colour (the sky, the floor) as one broadcast
    copy of a row each, since a broadcast of 3-byte pixels is ten times slower than copying
    whole rows."""
    height, width = img.shape[:2]
    rows = (np.clip(rows, np.float32(0.0), np.float32(255.0)) + np.float32(0.5)).astype(np.uint8)
    flat = img.reshape(height, width * 3)
    change = np.flatnonzero(np.any(rows[1:] != rows[:-1], axis=1)) + 1
    for lo, hi in zip(np.r_[0, change], np.r_[change, height]):
        flat[lo:hi] = np.tile(rows[lo], width)


def rasterise(img: np.ndarray, discs: DiscRows, segments: SegmentRows, backdrop: Backdrop) -> None:
    """Draw into img ((H, W, 3) uint8, C-contiguous) the backdrop, then the discs in index
    order, then the segments in index order, each over what is drawn before it."""
    height, width = img.shape[:2]
    cx, cy, r = discs.centre[:, 0], discs.centre[:, 1], discs.radius
    disc_start, disc_items = bin_tiles(cx - r - 1, cy - r - 1, cx + r + 1, cy + r + 1, width, height)
    seg_start, seg_items = bin_tiles(segments.box_lo[:, 0], segments.box_lo[:, 1],
                                     segments.box_hi[:, 0], segments.box_hi[:, 1], width, height)
    rows = backdrop_rows(height, backdrop)
    fill_backdrop(img, rows)
    busy = np.flatnonzero((np.diff(disc_start) > 0) | (np.diff(seg_start) > 0)).astype(np.int32)
    if len(busy) == 0:
        return
    b = backdrop
    _draw(img, busy, rows, _for_kernel(discs.centre), _for_kernel(discs.radius), _for_kernel(discs.fill),
          _for_kernel(discs.angle), disc_start, disc_items,
          _for_kernel(segments.start), _for_kernel(segments.along), _for_kernel(segments.inv_length2),
          _for_kernel(segments.half_width), _for_kernel(segments.colour), _for_kernel(segments.box_lo),
          _for_kernel(segments.box_hi), seg_start, seg_items,
          -(-width // TILE), b.background, b.fade, b.outline, b.outline_dark,
          int(b.rotation), b.rotation_colour, b.rotation_half_width)


@ti.func
def line_coverage(dist, half_width):
    """Coverage of a pixel at distance dist from a line of width 2 half_width; a line thinner
    than a pixel keeps its area (a tent of height 2 half_width)."""
    w = ti.f32(2.0) * half_width
    hw = ti.max(half_width, ti.f32(0.5))
    return ti.min(w, ti.f32(1.0)) * ti.math.clamp(hw + ti.f32(0.5) - dist, ti.f32(0.0), ti.f32(1.0))


@ti.func
def segment_distance(px, py, ax, ay, bx, by):
    """Distance from (px, py) to the segment (ax, ay) - (bx, by)."""
    ux, uy = bx - ax, by - ay
    len2 = ux * ux + uy * uy
    t = ti.f32(0.0)
    if len2 > ti.f32(0.0):
        t = ti.math.clamp(((px - ax) * ux + (py - ay) * uy) / len2, ti.f32(0.0), ti.f32(1.0))
    ex, ey = px - ax - t * ux, py - ay - t * uy
    return ti.sqrt(ex * ex + ey * ey)


@ti.kernel
def _draw(img: ti.types.ndarray(dtype=ti.u8, ndim=3),
          busy: ti.types.ndarray(dtype=ti.i32, ndim=1),
          backdrop: ti.types.ndarray(dtype=_vec3, ndim=1),
          disc_centre: ti.types.ndarray(dtype=_vec2, ndim=1),
          disc_radius: ti.types.ndarray(dtype=ti.f32, ndim=1),
          disc_fill: ti.types.ndarray(dtype=_vec3, ndim=1),
          disc_angle: ti.types.ndarray(dtype=ti.f32, ndim=1),
          disc_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
          disc_items: ti.types.ndarray(dtype=ti.i32, ndim=1),
          seg_a: ti.types.ndarray(dtype=_vec2, ndim=1),
          seg_along: ti.types.ndarray(dtype=_vec2, ndim=1),
          seg_inv_length2: ti.types.ndarray(dtype=ti.f32, ndim=1),
          seg_half_width: ti.types.ndarray(dtype=ti.f32, ndim=1),
          seg_colour: ti.types.ndarray(dtype=_vec3, ndim=1),
          seg_box_lo: ti.types.ndarray(dtype=_vec2, ndim=1),
          seg_box_hi: ti.types.ndarray(dtype=_vec2, ndim=1),
          seg_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
          seg_items: ti.types.ndarray(dtype=ti.i32, ndim=1),
          ntx: ti.i32, bg: _vec3, fade: ti.f32, outline: ti.f32,
          dark: ti.f32, rotation: ti.i32, rot: _vec3, rot_hw: ti.f32):
    """One parallel task per busy screen tile (one that items touch), its TILE x TILE pixels
    in turn (see rasterise)."""
    height, width = img.shape[0], img.shape[1]
    for k_tile in range(busy.shape[0]):
        t = busy[k_tile]
        ty, tx = t // ntx, t % ntx
        d0, d1 = disc_start[t], disc_start[t + 1]
        s0, s1 = seg_start[t], seg_start[t + 1]
        for ly, lx in ti.ndrange(TILE, TILE):
            py, px = ty * TILE + ly, tx * TILE + lx
            if py < height and px < width:
                fx = ti.cast(px, ti.f32) + ti.f32(0.5)
                fy = ti.cast(py, ti.f32) + ti.f32(0.5)
                c = backdrop[py]
                for k in range(d0, d1):
                    d = disc_items[k]
                    dx = fx - disc_centre[d][0]
                    dy = fy - disc_centre[d][1]
                    r = disc_radius[d]
                    d2 = dx * dx + dy * dy
                    if d2 < (r + ti.f32(0.5)) * (r + ti.f32(0.5)):
                        dist = ti.sqrt(d2)
                        cov = ti.math.clamp(r - dist + ti.f32(0.5), ti.f32(0.0), ti.f32(1.0))
                        fill = disc_fill[d]
                        if outline > ti.f32(0.0):
                            inner = ti.math.clamp(r - outline - dist + ti.f32(0.5), ti.f32(0.0), ti.f32(1.0))
                            fill = fill * (dark + (ti.f32(1.0) - dark) * inner)
                        if rotation != 0:
                            a = disc_angle[d]
                            cx, cy = disc_centre[d][0], disc_centre[d][1]
                            ld = segment_distance(fx, fy, cx, cy, cx + r * ti.cos(a), cy - r * ti.sin(a))
                            fill = fill + (rot - fill) * line_coverage(ld, rot_hw)
                        fill = fill + (bg - fill) * fade
                        c = c + (fill - c) * cov
                for k in range(s0, s1):
                    s = seg_items[k]
                    lo, hi = seg_box_lo[s], seg_box_hi[s]
                    if lo[0] <= fx <= hi[0] and lo[1] <= fy <= hi[1]:
                        a, u = seg_a[s], seg_along[s]
                        ex, ey = fx - a[0], fy - a[1]
                        w = ti.math.clamp((ex * u[0] + ey * u[1]) * seg_inv_length2[s], ti.f32(0.0), ti.f32(1.0))
                        ex, ey = ex - w * u[0], ey - w * u[1]
                        cov = line_coverage(ti.sqrt(ex * ex + ey * ey), seg_half_width[s])
                        if cov > ti.f32(0.0):
                            c = c + (seg_colour[s] - c) * cov
                for ch in ti.static(range(3)):
                    img[py, px, ch] = ti.cast(ti.math.clamp(c[ch], ti.f32(0.0), ti.f32(255.0)) + ti.f32(0.5), ti.u8)
