"""Off-screen rasteriser: discs, colours and force lines into an RGB image (no window).

One Taichi kernel over pixels draws a frame. Discs and force segments are first binned into
8 x 8 pixel screen tiles on the host (numpy, vectorised); each pixel then loops over the few
items of its own tile only, so the cost is about (pixels + covered tiles), not pixels x discs.
Items are composited in index order (discs in drop order, segments by rising force), so a
frame is deterministic with any number of threads. Edges are anti-aliased analytically
(coverage = clamp(r - d + 1/2, 0, 1) with d the distance from the pixel centre).

Text (time stamp, scale bar, colour bar) is drawn on the host from a small glyph atlas that
matplotlib's Agg font machinery renders once per font size, offline.

The kernel takes numpy arrays through `ti.types.ndarray`, so it compiles once per process
whatever the image size or the number of discs. `View` holds everything that must stay fixed
for a whole movie: the camera, the colour ranges and the force scale (see docs/rendering.md).
"""



import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np
import taichi as ti

from ..config import COLOUR_MODES
from ..engine.runtime import ensure_init
from ..io.snapshot import Snapshot

TILE = 8  # screen tile (pixels) for binning discs and segments

BACKGROUND = (250.0, 250.0, 247.0)
FLOOR = (150.0, 146.0, 138.0)
TEXT = (25, 25, 25)
FIXED_COLOUR = (74.0, 123.0, 183.0)
CONTACT_COLOURS = {  # contact_mode legend: (label, RGB)
    "sliding": (214.0, 69.0, 65.0),
    "static": (70.0, 110.0, 170.0),
    "no contact": (190.0, 190.0, 190.0),
}
FORCE_LINE = (20.0, 20.0, 20.0)
ROTATION_LINE = (15.0, 15.0, 15.0)
FADE = 0.75  # how far discs fade towards the background under a force network

_CMAPS = {"order": "viridis", "speed": "plasma", "size": "cividis", "force": "inferno"}
_TITLES = {
    "order": "drop order",
    "speed": "speed (m/s)",
    "displacement": "moved (mm/frame)",
    "size": "diameter (mm)",
}


class RenderError(ValueError):
    """Bad input to the renderer or a movie writer; the message names the argument or file."""


def check_colour_by(colour_by: str) -> str:
    if colour_by not in COLOUR_MODES:
        raise RenderError(
            f"colour_by: must be one of {', '.join(map(repr, COLOUR_MODES))}; got {colour_by!r}"
        )
    return colour_by


def _check_force_network(force_network) -> None:
    if force_network not in (False, True, "only"):
        raise RenderError(f"force_network: must be False, True or 'only'; got {force_network!r}")


# --------------------------------------------------------------------------------------------
# Camera and view (what stays fixed for a whole movie)
# --------------------------------------------------------------------------------------------


def default_height(width: int) -> int:
    """16:9, rounded to an even number (H.264 wants even sizes)."""
    return max(2, int(round(width * 9 / 16 / 2)) * 2)


@dataclass(frozen=True)
class Camera:
    """World rectangle [x0, x1] x [y0, y1] (m) shown on width x height pixels, equal scale."""

    x0: float
    y0: float
    x1: float
    y1: float
    width: int
    height: int

    @property
    def scale(self) -> float:
        """Pixels per metre."""
        return self.width / (self.x1 - self.x0)

    def to_pixels(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (x right, y down; pixel k spans [k, k+1]) of world points."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        s = self.scale
        return (xy[:, 0] - self.x0) * s, (self.y1 - xy[:, 1]) * s

    @classmethod
    def framing(cls, lo: Sequence[float], hi: Sequence[float], width: int, height: int | None = None,
                pad: float = 0.06) -> "Camera":
        """The camera that shows the box lo..hi (m) and the floor, padded, at width x height.

        The floor (y = 0) is always in view with a band below it; extra room from the aspect
        ratio goes to the sides (centred) or to the top, so the floor stays near the bottom.
        """
        width = int(width)
        height = default_height(width) if height is None else int(height)
        if width < 16 or height < 16:
            raise RenderError(f"width/height: must be at least 16 pixels; got {width} x {height}")
        bx0, by0 = float(lo[0]), min(0.0, float(lo[1]))
        bx1, by1 = float(hi[0]), max(float(hi[1]), by0 + 1e-3)
        if not bx1 > bx0:
            bx0, bx1 = bx0 - 0.5e-3, bx1 + 0.5e-3
        size = max(bx1 - bx0, by1 - by0)
        p = pad * size
        x0, x1 = bx0 - p, bx1 + p
        y0, y1 = by0 - 0.8 * p, by1 + 1.6 * p  # the floor band below, room for text above
        aspect = width / height
        if (x1 - x0) / (y1 - y0) < aspect:
            extra = (y1 - y0) * aspect - (x1 - x0)
            x0, x1 = x0 - extra / 2, x1 + extra / 2
        else:
            y1 = y0 + (x1 - x0) / aspect
        return cls(x0, y0, x1, y1, width, height)


@dataclass(frozen=True)
class View:
    """Everything fixed for a whole movie: camera, colour ranges, force scale, rotation.

    n_order: discs in the whole run (drop order k maps to k / (n_order - 1)); speed_max (m/s),
    radius_range (m), displacement_range (m per frame, log scale), force_scale (N at full line
    width; larger forces saturate), rotation: draw a radius line on each disc.
    """

    camera: Camera
    n_order: int
    speed_max: float
    radius_range: tuple[float, float]
    displacement_range: tuple[float, float]
    force_scale: float
    rotation: bool = False

    @classmethod
    def for_snapshots(cls, final: Snapshot, width: int = 1280, height: int | None = None,
                      config=None, extra: Sequence[Snapshot] = (), force_scale: float | None = None,
                      show_rotation: bool | None = None) -> "View":
        """The view of a run whose last state is `final`.

        The camera frames the final pile, the drop point of `config` (if given) and every disc
        of the snapshots in `extra`. Without a config, speed_max is the largest speed seen
        in final and extra.
        """
        snaps = [final, *extra]
        los, his = [], []
        for s in snaps:
            if s.n_discs:
                los.append((s.position - s.radius[:, None]).min(axis=0))
                his.append((s.position + s.radius[:, None]).max(axis=0))
        r_all = final.radius if final.n_discs else np.array([0.01])
        r_lo, r_hi = float(r_all.min()), float(r_all.max())
        speed_max = 0.0
        n_order = max(final.n_discs, 1)
        rotation = any(np.any(s.angle != 0) or np.any(s.omega != 0) for s in snaps)
        if config is not None:
            dep = config.deposition
            x0, h0 = dep.drop_point
            r_cfg = dep.diameters.largest / 2
            los.append((x0 - r_cfg - dep.jitter, 0.0))
            his.append((x0 + r_cfg + dep.jitter, h0 + r_cfg))
            r_lo, r_hi = dep.diameters.smallest / 2, dep.diameters.largest / 2
            g = math.hypot(*config.gravity)
            speed_max = math.sqrt(2.0 * g * max(h0, 1e-6))
            n_order = max(dep.n_discs, n_order)
            rotation = bool(config.rotation)
        if not los:
            los, his = [(-0.5, 0.0)], [(0.5, 1.0)]
        lo, hi = np.min(np.array(los), axis=0), np.max(np.array(his), axis=0)
        if speed_max <= 0:
            v = [np.linalg.norm(s.velocity, axis=1).max() for s in snaps if s.n_discs]
            speed_max = max(v, default=0.0) or 1.0
        if force_scale is None:
            fn = final.contacts.normal_force
            force_scale = float(np.max(fn)) if len(fn) and np.max(fn) > 0 else 1.0
        if not force_scale > 0:
            raise RenderError(f"force_scale: must be a positive number (N); got {force_scale!r}")
        if show_rotation is not None:
            rotation = bool(show_rotation)
        diameter = 2.0 * float(np.mean(r_all))
        cam = Camera.framing(lo, hi, width, height)
        return cls(cam, int(n_order), float(speed_max), (r_lo, max(r_hi, r_lo * (1 + 1e-9))),
                   (1e-3 * diameter, diameter), float(force_scale), rotation)

    @classmethod
    def for_run(cls, run_or_snapshots, width: int = 1280, height: int | None = None,
                force_scale: float | None = None, show_rotation: bool | None = None) -> "View":
        """The fixed view of a taichi_pile.snapshots.Run (final state + config's drop point)
        or of a list of Snapshot (every disc of every frame)."""
        from ..io.rundir import Run

        if isinstance(run_or_snapshots, Run):
            run = run_or_snapshots
            import warnings

            try:
                with warnings.catch_warnings():  # the run's dt warnings are not the movie's business
                    warnings.simplefilter("ignore")
                    config = run.config
            except Exception:  # a run written without a readable config: frame the frames
                config = None
            extra = [] if config is not None or len(run.snapshots) == 0 else [run.snapshots[0]]
            return cls.for_snapshots(run.final, width, height, config, extra, force_scale, show_rotation)
        snaps = list(run_or_snapshots)
        if not snaps:
            raise RenderError("run_or_snapshots: no snapshots to show")
        return cls.for_snapshots(snaps[-1], width, height, None, snaps[:-1], force_scale, show_rotation)

    @classmethod
    def for_pile(cls, run, width: int = 1280, force_scale: float | None = None,
                 show_rotation: bool | None = None) -> "View":
        """A view of a Run's final pile alone (not the drop point), with a height that fits
        the pile's aspect plus room for the time stamp and colour bar: for stills, where the
        movie's view (which holds the drop point 3 m up) leaves the pile small. Colour and
        size scales are the movie's."""
        import dataclasses

        snap = run.final
        lo = (snap.position - snap.radius[:, None]).min(axis=0)
        hi = (snap.position + snap.radius[:, None]).max(axis=0)
        w, h = max(hi[0] - lo[0], 1e-9), hi[1] - min(lo[1], 0.0)
        height = int(2 * math.ceil(width * (1.45 * h + 0.05 * w) / (1.12 * w) / 2))
        view = cls.for_snapshots(snap, width, max(height, 2), None, (), force_scale, show_rotation)
        movie = cls.for_run(run, width, None, force_scale, show_rotation)
        return dataclasses.replace(view, n_order=movie.n_order, radius_range=movie.radius_range,
                                   speed_max=movie.speed_max)


# --------------------------------------------------------------------------------------------
# Colours
# --------------------------------------------------------------------------------------------


@lru_cache(maxsize=None)
def _lut(name: str) -> np.ndarray:
    """256 x 3 colour table (0..255 float32)."""
    if name == "displacement":  # muted grey at rest, orange then red when moving
        stops = np.array([[178, 178, 184], [245, 160, 40], [200, 20, 20]], dtype=np.float64)
        t = np.linspace(0, 1, 256)
        out = np.stack([np.interp(t, [0, 0.5, 1], stops[:, c]) for c in range(3)], axis=1)
        return out.astype(np.float32)
    import matplotlib

    cmap = matplotlib.colormaps[name]
    lo, hi = (0.0, 0.95) if name in ("viridis", "plasma", "cividis") else (0.1, 0.9)
    return (cmap(np.linspace(lo, hi, 256))[:, :3] * 255).astype(np.float32)


def _map(t: np.ndarray, lut: str) -> np.ndarray:
    idx = np.clip(np.nan_to_num(t) * 255 + 0.5, 0, 255).astype(np.intp)
    return _lut(lut)[idx]


def displacement(snap: Snapshot, previous: Snapshot) -> np.ndarray:
    """How far (m) each disc moved since `previous`, matched by index (0 for new discs)."""
    d = np.zeros(snap.n_discs)
    n = min(previous.n_discs, snap.n_discs)
    if n:
        d[:n] = np.linalg.norm(snap.position[:n] - previous.position[:n], axis=1)
    return d


def contact_mode(snap: Snapshot) -> np.ndarray:
    """Per disc: 0 no contact, 1 all contacts static, 2 at least one sliding contact."""
    mode = np.zeros(snap.n_discs, dtype=np.int8)
    c = snap.contacts
    if len(c):
        ends = [(c.i, np.ones(len(c), bool)), (c.j, c.j >= 0)]
        for idx, ok in ends:
            mode[idx[ok]] = np.maximum(mode[idx[ok]], 1)
        slide = ~np.asarray(c.static, bool)
        for idx, ok in ends:
            mode[idx[ok & slide]] = 2
    return mode


def disc_colours(snap: Snapshot, colour_by: str, view: View, previous: Snapshot | None = None,
                 colour=FIXED_COLOUR) -> np.ndarray:
    """(N, 3) float32 RGB (0..255) of each disc for one colour mode."""
    check_colour_by(colour_by)
    n = snap.n_discs
    if colour_by == "order":
        return _map(snap.order / max(view.n_order - 1, 1), _CMAPS["order"])
    if colour_by == "speed":
        return _map(np.linalg.norm(snap.velocity, axis=1) / view.speed_max, _CMAPS["speed"])
    if colour_by == "size":
        lo, hi = view.radius_range
        return _map((snap.radius - lo) / (hi - lo), _CMAPS["size"])
    if colour_by == "displacement":
        if previous is None:
            raise RenderError("previous: colour_by='displacement' needs the previous snapshot")
        lo, hi = view.displacement_range
        d = displacement(snap, previous)
        t = np.log(np.maximum(d, lo) / lo) / np.log(hi / lo)
        return _map(t, "displacement")
    if colour_by == "contact_mode":
        table = np.array([CONTACT_COLOURS["no contact"], CONTACT_COLOURS["static"],
                          CONTACT_COLOURS["sliding"]], dtype=np.float32)
        return table[contact_mode(snap)]
    rgb = np.asarray(_parse_colour(colour), dtype=np.float32)
    return np.repeat(rgb[None, :], n, axis=0)


def _parse_colour(colour) -> tuple[float, float, float]:
    if isinstance(colour, str):
        import matplotlib.colors as mcolors

        try:
            return tuple(float(v) * 255 for v in mcolors.to_rgb(colour))
        except ValueError:
            raise RenderError(f"colour: not a colour name or #rrggbb; got {colour!r}") from None
    c = tuple(float(v) for v in colour)
    if len(c) != 3:
        raise RenderError(f"colour: must be a name, #rrggbb or (r, g, b); got {colour!r}")
    return c if max(c) > 1.0 else tuple(v * 255 for v in c)


# --------------------------------------------------------------------------------------------
# The kernel
# --------------------------------------------------------------------------------------------

# params layout
_P_TILE, _P_NTX, _P_BG, _P_FLOOR_Y, _P_FLOOR, _P_FADE, _P_OUTLINE, _P_OUTLINE_DARK, _P_ROT_HW, \
    _P_ROT = 0, 1, 2, 5, 6, 9, 10, 11, 12, 13
_N_PARAMS = 16
_SEG_COLUMNS = 13


@ti.func
def _line_coverage(dist, half_width):
    """Coverage of a pixel at distance dist from a line of width 2 half_width; a line thinner
    than a pixel keeps its area (a tent of height 2 half_width)."""
    w = ti.f32(2.0) * half_width
    hw = ti.max(half_width, ti.f32(0.5))
    return ti.min(w, ti.f32(1.0)) * ti.math.clamp(hw + ti.f32(0.5) - dist, ti.f32(0.0), ti.f32(1.0))


@ti.func
def _segment_distance(px, py, ax, ay, bx, by):
    ux, uy = bx - ax, by - ay
    len2 = ux * ux + uy * uy
    t = ti.f32(0.0)
    if len2 > ti.f32(0.0):
        t = ti.math.clamp(((px - ax) * ux + (py - ay) * uy) / len2, ti.f32(0.0), ti.f32(1.0))
    ex, ey = px - ax - t * ux, py - ay - t * uy
    return ti.sqrt(ex * ex + ey * ey)


@ti.kernel
def _kernel_draw(img: ti.types.ndarray(dtype=ti.u8, ndim=3),
                 discs: ti.types.ndarray(dtype=ti.f32, ndim=2),
                 disc_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 disc_items: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 segs: ti.types.ndarray(dtype=ti.f32, ndim=2),
                 seg_start: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 seg_items: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 params: ti.types.ndarray(dtype=ti.f32, ndim=1)):
    """One parallel task per screen tile, its TILE x TILE pixels in turn.

    discs rows: cx, cy, r (pixels), R, G, B, angle (rad), rotation line (0/1);
    segs rows: ax, ay, bx - ax, by - ay, half width (pixels), R, G, B, 1 / |b - a|^2,
    then the pixel box the line can touch: xmin, xmax, ymin, ymax (see force_segments)."""
    height, width = img.shape[0], img.shape[1]
    ntx = ti.cast(params[_P_NTX], ti.i32)
    bg = ti.Vector([params[_P_BG], params[_P_BG + 1], params[_P_BG + 2]], dt=ti.f32)
    floor = ti.Vector([params[_P_FLOOR], params[_P_FLOOR + 1], params[_P_FLOOR + 2]], dt=ti.f32)
    rot = ti.Vector([params[_P_ROT], params[_P_ROT + 1], params[_P_ROT + 2]], dt=ti.f32)
    floor_y = params[_P_FLOOR_Y]
    fade = params[_P_FADE]
    outline = params[_P_OUTLINE]
    dark = params[_P_OUTLINE_DARK]
    rot_hw = params[_P_ROT_HW]
    for t in range(disc_start.shape[0] - 1):
        ty, tx = t // ntx, t % ntx
        d0, d1 = disc_start[t], disc_start[t + 1]
        s0, s1 = seg_start[t], seg_start[t + 1]
        for ly, lx in ti.ndrange(TILE, TILE):
            py, px = ty * TILE + ly, tx * TILE + lx
            if py < height and px < width:
                fx = ti.cast(px, ti.f32) + ti.f32(0.5)
                fy = ti.cast(py, ti.f32) + ti.f32(0.5)
                c = bg + (floor - bg) * ti.math.clamp(ti.cast(py, ti.f32) + ti.f32(1.0) - floor_y, ti.f32(0.0), ti.f32(1.0))
                for k in range(d0, d1):
                    d = disc_items[k]
                    dx = fx - discs[d, 0]
                    dy = fy - discs[d, 1]
                    r = discs[d, 2]
                    d2 = dx * dx + dy * dy
                    if d2 < (r + ti.f32(0.5)) * (r + ti.f32(0.5)):
                        dist = ti.sqrt(d2)
                        cov = ti.math.clamp(r - dist + ti.f32(0.5), ti.f32(0.0), ti.f32(1.0))
                        fill = ti.Vector([discs[d, 3], discs[d, 4], discs[d, 5]], dt=ti.f32)
                        if outline > ti.f32(0.0):
                            inner = ti.math.clamp(r - outline - dist + ti.f32(0.5), ti.f32(0.0), ti.f32(1.0))
                            fill = fill * (dark + (ti.f32(1.0) - dark) * inner)
                        if discs[d, 7] > ti.f32(0.0):
                            a = discs[d, 6]
                            ld = _segment_distance(fx, fy, discs[d, 0], discs[d, 1],
                                                   discs[d, 0] + r * ti.cos(a), discs[d, 1] - r * ti.sin(a))
                            fill = fill + (rot - fill) * _line_coverage(ld, rot_hw)
                        fill = fill + (bg - fill) * fade
                        c = c + (fill - c) * cov
                for k in range(s0, s1):
                    s = seg_items[k]
                    if segs[s, 9] <= fx <= segs[s, 10] and segs[s, 11] <= fy <= segs[s, 12]:
                        ex, ey = fx - segs[s, 0], fy - segs[s, 1]
                        ux, uy = segs[s, 2], segs[s, 3]
                        u = ti.math.clamp((ex * ux + ey * uy) * segs[s, 8], ti.f32(0.0), ti.f32(1.0))
                        ex, ey = ex - u * ux, ey - u * uy
                        cov = _line_coverage(ti.sqrt(ex * ex + ey * ey), segs[s, 4])
                        if cov > ti.f32(0.0):
                            col = ti.Vector([segs[s, 5], segs[s, 6], segs[s, 7]], dt=ti.f32)
                            c = c + (col - c) * cov
                for ch in ti.static(range(3)):
                    img[py, px, ch] = ti.cast(ti.math.clamp(c[ch], ti.f32(0.0), ti.f32(255.0)) + ti.f32(0.5), ti.u8)


def _bin_tiles(x0, y0, x1, y1, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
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


def force_segments(snap: Snapshot, view: View, colour: bool = False, max_width: float | None = None):
    """(rows, M): float32 segment rows for the kernel (layout in _kernel_draw), M of them.

    Width = max_width * min(F / view.force_scale, 1); max_width defaults to 0.8 of the mean
    disc radius in pixels (at least 1.5 px). Floor contacts (j = -1) go straight down to y = 0.
    """
    cam = view.camera
    c = snap.contacts
    if len(c) == 0 or snap.n_discs == 0:
        return np.zeros((1, _SEG_COLUMNS), np.float32), 0
    fn = np.maximum(np.asarray(c.normal_force, dtype=np.float64), 0.0)
    keep = fn > 0
    order = np.argsort(fn[keep], kind="stable")  # strongest drawn last, on top
    i = np.asarray(c.i)[keep][order]
    j = np.asarray(c.j)[keep][order]
    fn = fn[keep][order]
    a = snap.position[i]
    b = np.where((j >= 0)[:, None], snap.position[np.maximum(j, 0)], np.stack([a[:, 0], 0 * a[:, 0]], 1))
    ax, ay = cam.to_pixels(a)
    bx, by = cam.to_pixels(b)
    if max_width is None:
        max_width = max(1.5, 0.8 * float(np.mean(snap.radius)) * cam.scale)
    hw = 0.5 * max_width * np.minimum(fn / view.force_scale, 1.0)
    rows = np.empty((len(fn), _SEG_COLUMNS), np.float32)
    ux, uy = bx - ax, by - ay
    len2 = ux * ux + uy * uy
    reach = np.maximum(hw, 0.5) + 0.5
    rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3], rows[:, 4] = ax, ay, ux, uy, hw
    rows[:, 5:8] = _map(fn / view.force_scale, _CMAPS["force"]) if colour else FORCE_LINE
    rows[:, 8] = np.where(len2 > 0, 1.0 / np.maximum(len2, 1e-30), 0.0)
    rows[:, 9], rows[:, 10] = np.minimum(ax, bx) - reach, np.maximum(ax, bx) + reach
    rows[:, 11], rows[:, 12] = np.minimum(ay, by) - reach, np.maximum(ay, by) + reach
    return rows, len(fn)


def render(snapshot: Snapshot, width: int = 1280, height: int | None = None, colour_by: str = "order",
           force_network: bool | str = False, previous: Snapshot | None = None, view: View | None = None,
           show_rotation: bool | None = None, colour=FIXED_COLOUR, force_colour: bool = False,
           overlays: bool = True, outline: bool = True, out: np.ndarray | None = None) -> np.ndarray:
    """Draw one snapshot off-screen; returns a (height, width, 3) uint8 RGB image.

    colour_by: one of config.COLOUR_MODES ("displacement" needs `previous`). force_network:
    False, True (force lines over faded discs) or "only" (lines without discs). view: the fixed
    camera/colour/force scales of a movie (View.for_run); without it the camera frames this
    snapshot alone (width x height, height default 16:9). show_rotation: a radius line on each
    disc (default: when any angle or omega is non-zero, or the view says so). overlays: time
    stamp, scale bar, colour bar or legend. out: an image array to draw into (reused by movies).
    """
    check_colour_by(colour_by)
    _check_force_network(force_network)
    ensure_init()
    if view is None:
        view = View.for_snapshots(snapshot, width, height, show_rotation=show_rotation)
    cam = view.camera
    rotation = view.rotation if show_rotation is None else bool(show_rotation)
    n = snapshot.n_discs
    if out is None:
        out = np.empty((cam.height, cam.width, 3), np.uint8)
    elif out.shape != (cam.height, cam.width, 3) or out.dtype != np.uint8 or not out.flags.c_contiguous:
        raise RenderError(f"out: must be a C-contiguous uint8 array of shape {(cam.height, cam.width, 3)}")

    discs = np.zeros((max(n, 1), 8), np.float32)
    if n and force_network != "only":
        cx, cy = cam.to_pixels(snapshot.position)
        r = snapshot.radius * cam.scale
        discs[:n, 0], discs[:n, 1], discs[:n, 2] = cx, cy, r
        discs[:n, 3:6] = disc_colours(snapshot, colour_by, view, previous, colour)
        discs[:n, 6] = snapshot.angle
        discs[:n, 7] = 1.0 if rotation else 0.0
        disc_start, disc_items = _bin_tiles(cx - r - 1, cy - r - 1, cx + r + 1, cy + r + 1,
                                            cam.width, cam.height)
        mean_r = float(np.mean(r))
    else:
        disc_start, disc_items = _bin_tiles([], [], [], [], cam.width, cam.height)
        mean_r = 0.0
    if force_network:
        segs, m = force_segments(snapshot, view, colour=force_colour)
        seg_start, seg_items = _bin_tiles(segs[:m, 9], segs[:m, 11], segs[:m, 10], segs[:m, 12],
                                          cam.width, cam.height)
    else:
        segs = np.zeros((1, _SEG_COLUMNS), np.float32)
        seg_start, seg_items = _bin_tiles([], [], [], [], cam.width, cam.height)

    params = np.zeros(_N_PARAMS, np.float32)
    params[_P_TILE] = TILE
    params[_P_NTX] = -(-cam.width // TILE)
    params[_P_BG:_P_BG + 3] = BACKGROUND
    params[_P_FLOOR_Y] = cam.to_pixels([(0.0, 0.0)])[1][0]
    params[_P_FLOOR:_P_FLOOR + 3] = FLOOR
    params[_P_FADE] = FADE if force_network else 0.0
    params[_P_OUTLINE] = 1.0 if outline and mean_r >= 3.0 else 0.0
    params[_P_OUTLINE_DARK] = 0.6
    params[_P_ROT_HW] = max(0.5, 0.08 * mean_r)
    params[_P_ROT:_P_ROT + 3] = ROTATION_LINE
    _kernel_draw(out, discs, disc_start, disc_items, segs, seg_start, seg_items, params)
    if overlays:
        draw_overlays(out, snapshot, view, colour_by, force_network, force_colour)
    return out


# --------------------------------------------------------------------------------------------
# Overlays: text from a glyph atlas, scale bar, colour bar, legend
# --------------------------------------------------------------------------------------------

_ATLAS_CHARS = "".join(chr(c) for c in range(32, 127))


@lru_cache(maxsize=8)
def glyph_atlas(size_px: int) -> tuple[np.ndarray, int, int]:
    """Coverage (0..1 float32) of each printable ASCII character in a monospace cell:
    (atlas (n_chars, cell_h, cell_w), cell_w, cell_h), rendered once with matplotlib's Agg."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    cw, ch = int(math.ceil(0.62 * size_px)) + 1, int(math.ceil(1.3 * size_px))
    cols = 16
    rows = -(-len(_ATLAS_CHARS) // cols)
    fig = Figure(figsize=(cols * cw / 72, rows * ch / 72), dpi=72)
    canvas = FigureCanvasAgg(fig)
    for k, char in enumerate(_ATLAS_CHARS):
        r, c = divmod(k, cols)
        fig.text((c * cw + 0.5) / (cols * cw), 1 - (r * ch + 1.0 * size_px) / (rows * ch), char,
                 family="DejaVu Sans Mono", fontsize=size_px, va="baseline", ha="left", color="black")
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())[: rows * ch, : cols * cw]
    cov = 1.0 - rgba[..., 0].astype(np.float32) / 255.0
    atlas = cov.reshape(rows, ch, cols, cw).transpose(0, 2, 1, 3).reshape(rows * cols, ch, cw)
    return atlas[: len(_ATLAS_CHARS)].copy(), cw, ch


def text_size(text: str, size_px: int) -> tuple[int, int]:
    _, cw, ch = glyph_atlas(size_px)
    return cw * len(text), ch


def draw_text(img: np.ndarray, x: int, y: int, text: str, size_px: int, colour=TEXT,
              anchor: str = "left") -> None:
    """Blend `text` into img with its top-left (anchor "left") or top-right ("right") at x, y."""
    atlas, cw, ch = glyph_atlas(size_px)
    if anchor == "right":
        x -= cw * len(text)
    col = np.asarray(colour, np.float32)
    H, W = img.shape[:2]
    for k, char in enumerate(text):
        code = ord(char) - 32
        if not 0 <= code < len(_ATLAS_CHARS) or char == " ":
            continue
        gx = x + k * cw
        x0, y0, x1, y1 = max(gx, 0), max(y, 0), min(gx + cw, W), min(y + ch, H)
        if x1 <= x0 or y1 <= y0:
            continue
        a = atlas[code, y0 - y: y1 - y, x0 - gx: x1 - gx, None]
        region = img[y0:y1, x0:x1].astype(np.float32)
        img[y0:y1, x0:x1] = (region + (col - region) * a + 0.5).astype(np.uint8)


def _fill(img, x0, y0, x1, y1, colour) -> None:
    H, W = img.shape[:2]
    x0, y0, x1, y1 = max(int(x0), 0), max(int(y0), 0), min(int(x1), W), min(int(y1), H)
    if x1 > x0 and y1 > y0:
        img[y0:y1, x0:x1] = np.asarray(colour, np.float32).round().astype(np.uint8)


def _nice_length(limit: float) -> float:
    """The largest 1, 2 or 5 x 10^k not above limit."""
    e = math.floor(math.log10(limit))
    for m in (5, 2, 1):
        if m * 10**e <= limit:
            return m * 10**e
    return 10**e


def _fmt(v: float) -> str:
    return f"{v:.3g}"


def _colour_bar(img, x_right, y, title, lut, lo_label, hi_label, fs) -> int:
    """Vertical colour bar (high at the top) with a title; returns the y below it."""
    draw_text(img, x_right, y, title, fs, anchor="right")
    y += int(1.4 * fs)
    bw, bh = max(6, int(0.7 * fs)), max(24, int(img.shape[0] * 0.22))
    table = _lut(lut)
    ramp = table[np.linspace(255, 0, bh).astype(int)]
    H, W = img.shape[:2]
    x0 = x_right - bw
    if 0 <= x0 and y + bh <= H:
        img[y:y + bh, x0:x_right] = (ramp[:, None, :] + 0.5).astype(np.uint8)
        _fill(img, x0 - 1, y - 1, x_right + 1, y, TEXT)
        _fill(img, x0 - 1, y + bh, x_right + 1, y + bh + 1, TEXT)
        _fill(img, x0 - 1, y, x0, y + bh, TEXT)
        _fill(img, x_right, y, x_right + 1, y + bh, TEXT)
    draw_text(img, x0 - fs // 2, y - fs // 3, hi_label, fs, anchor="right")
    draw_text(img, x0 - fs // 2, y + bh - fs, lo_label, fs, anchor="right")
    return y + bh + int(1.2 * fs)


def draw_overlays(img: np.ndarray, snap: Snapshot, view: View, colour_by: str,
                  force_network, force_colour: bool = False) -> None:
    """Time stamp and scale bar (top left), colour bar or legend and force scale (top right)."""
    cam = view.camera
    H, W = img.shape[:2]
    fs = max(9, int(round(H / 36)))
    m = fs
    draw_text(img, m, m // 2, f"t = {snap.time:.2f} s", fs)
    # scale bar
    length = _nice_length(0.18 * (cam.x1 - cam.x0))
    px = int(round(length * cam.scale))
    yb = m // 2 + int(1.7 * fs)
    _fill(img, m, yb, m + px, yb + max(2, fs // 6), TEXT)
    _fill(img, m, yb - fs // 3, m + 2, yb + fs // 3, TEXT)
    _fill(img, m + px - 2, yb - fs // 3, m + px, yb + fs // 3, TEXT)
    label = f"{length * 100:g} cm" if length < 1 else f"{length:g} m"
    draw_text(img, m + px + fs // 2, yb - fs // 2, label, fs)
    # colour bar / legend
    x_right, y = W - m, m // 2
    if force_network != "only":
        if colour_by in _TITLES:
            if colour_by == "order":
                lo, hi = "1", str(view.n_order)
            elif colour_by == "speed":
                lo, hi = "0", _fmt(view.speed_max)
            elif colour_by == "size":
                lo, hi = _fmt(2000 * view.radius_range[0]), _fmt(2000 * view.radius_range[1])
            else:
                lo, hi = _fmt(1000 * view.displacement_range[0]), _fmt(1000 * view.displacement_range[1])
            lut = "displacement" if colour_by == "displacement" else _CMAPS[colour_by]
            y = _colour_bar(img, x_right, y, _TITLES[colour_by], lut, lo, hi, fs)
        elif colour_by == "contact_mode":
            for name, rgb in CONTACT_COLOURS.items():
                draw_text(img, x_right - 2 * fs, y, name, fs, anchor="right")
                _fill(img, x_right - fs, y + fs // 4, x_right, y + fs + fs // 4, rgb)
                y += int(1.4 * fs)
            y += fs // 2
    if force_network:
        if force_colour:
            _colour_bar(img, x_right, y, "normal force (N)", _CMAPS["force"], "0",
                        _fmt(view.force_scale), fs)
        else:
            draw_text(img, x_right, y, f"{_fmt(view.force_scale)} N", fs, anchor="right")
            w = max(1.5, 0.8 * float(np.mean(snap.radius)) * cam.scale) if snap.n_discs else 2
            yl = y + int(1.6 * fs)
            _fill(img, x_right - 3 * fs, yl - w / 2, x_right, yl + max(1, w / 2), FORCE_LINE)
