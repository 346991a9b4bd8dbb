"""What is drawn over a frame on the host: the time stamp, the scale bar, the colour bar or
legend of the colour mode, and the force scale.

Text comes from a small glyph atlas of DejaVu Sans Mono that matplotlib's Agg font machinery
renders once per font size, so no font library is needed per frame.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from ..io.snapshot import Snapshot
from .camera import View
from .colours import (CONTACT_COLOURS, EVENT_COLOURS, FORCE_LINE, TEXT, ColourBar, colour_bar,
                      event_colour, force_colour_bar, greyed, lut)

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


def _line(img, p0, p1, width: float, colour) -> None:
    """A straight line of squares `width` pixels wide from p0 to p1 (pixels, x right, y down)."""
    n = int(max(abs(p1[0] - p0[0]), abs(p1[1] - p0[1]))) + 1
    h = max(width / 2, 0.5)
    for f in np.linspace(0.0, 1.0, n + 1):
        x, y = p0[0] + f * (p1[0] - p0[0]), p0[1] + f * (p1[1] - p0[1])
        _fill(img, round(x - h), round(y - h), round(x + h), round(y + h), colour)


def tilted(gravity) -> bool:
    """Whether gravity (gx, gy) is anything but straight down (or none)."""
    if gravity is None:
        return False
    gx, gy = gravity
    g = math.hypot(gx, gy)
    return g > 0 and (abs(gx) > 1e-6 * g or gy > 0)


def draw_gravity(img, x_right: int, y: int, gravity, fs: int) -> int:
    """An arrow along gravity under the colour bar at the top right, labelled with its angle
    from straight down; returns the y below it."""
    gx, gy = gravity
    g = math.hypot(gx, gy)
    ux, uy = gx / g, -gy / g  # on the screen, y grows downwards
    half = 1.2 * fs
    cx, cy = x_right - 1.6 * fs, y + half + 2
    tail, head = (cx - ux * half, cy - uy * half), (cx + ux * half, cy + uy * half)
    width = max(2, fs // 6)
    _line(img, tail, head, width, TEXT)
    for turn in (2.6, -2.6):  # the head's two barbs, about 150 degrees off the shaft
        c, s = math.cos(turn), math.sin(turn)
        bx, by = ux * c - uy * s, ux * s + uy * c
        _line(img, head, (head[0] + 0.5 * fs * bx, head[1] + 0.5 * fs * by), width, TEXT)
    angle = math.degrees(math.atan2(gx, -gy))  # 0 straight down, positive towards +x
    draw_text(img, int(cx - abs(ux) * half - 0.6 * fs), int(cy - 0.6 * fs), f"g {angle:+.0f} deg", fs,
              anchor="right")
    return int(cy + half + fs // 2)


def _nice_length(limit: float) -> float:
    """The largest 1, 2 or 5 x 10^k not above limit."""
    e = math.floor(math.log10(limit))
    for m in (5, 2, 1):
        if m * 10**e <= limit:
            return m * 10**e
    return 10**e


def font_size(height: int) -> int:
    """The overlays' text size (pixels) in a frame `height` pixels tall."""
    return max(9, int(round(height / 36)))


def _bar_size(height: int, fs: int) -> tuple[int, int]:
    """A colour bar's ramp width and height (pixels)."""
    return max(6, int(0.7 * fs)), max(24, int(height * 0.22))


def colour_bar_ramp(height: int, width: int) -> tuple[int, int, int, int]:
    """The pixel box (x0, y0, x1, y1) of the colour ramp of the first colour bar, the one at
    the top right under its title (what draw_overlays draws there in a frame of this size)."""
    fs = font_size(height)
    bw, bh = _bar_size(height, fs)
    x1, y0 = width - fs, fs // 2 + int(1.4 * fs)
    return x1 - bw, y0, x1, y0 + bh


def _draw_colour_bar(img, x_right, y, bar: ColourBar, fs, grey: bool = False) -> int:
    """Vertical colour bar (high at the top) with a title; returns the y below it. grey: the
    ramp greyed as the discs are under lit events (colours.greyed), so that the bar shows the
    colours the discs really have."""
    draw_text(img, x_right, y, bar.title, fs, anchor="right")
    y += int(1.4 * fs)
    bw, bh = _bar_size(img.shape[0], fs)
    table = greyed(lut(bar.lut)) if grey else lut(bar.lut)
    ramp = table[np.linspace(255, 0, bh).astype(int)]
    H, W = img.shape[:2]
    x0 = x_right - bw
    if 0 <= x0 and y + bh <= H:
        img[y:y + bh, x0:x_right] = (ramp[:, None, :] + 0.5).astype(np.uint8)
        _fill(img, x0 - 1, y - 1, x_right + 1, y, TEXT)
        _fill(img, x0 - 1, y + bh, x_right + 1, y + bh + 1, TEXT)
        _fill(img, x0 - 1, y, x0, y + bh, TEXT)
        _fill(img, x_right, y, x_right + 1, y + bh, TEXT)
    draw_text(img, x0 - fs // 2, y - fs // 3, bar.high, fs, anchor="right")
    draw_text(img, x0 - fs // 2, y + bh - fs, bar.low, fs, anchor="right")
    return y + bh + int(1.2 * fs)


def draw_overlays(img: np.ndarray, snap: Snapshot, view: View, colour_by: str,
                  force_network, force_colour: bool = False, force_width: float = 2.0,
                  grey: bool = False) -> None:
    """Time stamp and scale bar (top left), colour bar or legend and force scale (top right).

    force_width: the width (pixels) of a force line at the view's force scale, for the legend.
    grey: the discs' colours are greyed under lit events (render(events=True) over another
    colouring): the colour bar or legend shows them greyed too, and its title says so.
    """
    cam = view.camera
    H, W = img.shape[:2]
    fs = font_size(H)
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
        bar = colour_bar(colour_by, view)
        grey = grey and colour_by != "event"  # the event mode's own colours are not greyed
        if bar is not None and grey:
            bar = bar._replace(title=f"{bar.title}, greyed")
        if bar is not None and force_network:  # the discs are faded under the force lines
            bar = bar._replace(title=f"discs: {bar.title}")
        if bar is not None:
            y = _draw_colour_bar(img, x_right, y, bar, fs, grey)
        elif colour_by in ("contact_mode", "event"):
            legend = CONTACT_COLOURS if colour_by == "contact_mode" else \
                {k.replace("_", " "): v for k, v in EVENT_COLOURS.items()}
            if grey:
                legend = {name: tuple(greyed(np.asarray([rgb]))[0]) for name, rgb in legend.items()}
            for name, rgb in legend.items():
                draw_text(img, x_right - 2 * fs, y, name, fs, anchor="right")
                _fill(img, x_right - fs, y + fs // 4, x_right, y + fs + fs // 4, rgb)
                y += int(1.4 * fs)
            y += fs // 2
    if tilted(view.gravity):
        y = draw_gravity(img, x_right, y, view.gravity, fs)
    if force_network:
        if force_colour:
            _draw_colour_bar(img, x_right, y, force_colour_bar(view), fs)
        else:
            draw_text(img, x_right, y, f"normal force {view.force_scale:.3g} N", fs, anchor="right")
            yl = y + int(1.6 * fs)
            _fill(img, x_right - 3 * fs, yl - force_width / 2, x_right, yl + max(1, force_width / 2),
                  FORCE_LINE)


def draw_label(img: np.ndarray, text: str) -> int:
    """A title at the top centre; returns the row below it."""
    H, W = img.shape[:2]
    fs = max(9, int(round(H / 36)))
    tw, th = text_size(text, fs)
    draw_text(img, (W - tw) // 2, fs // 2, text, fs)
    return fs // 2 + int(1.3 * fs)


def draw_event_overlays(img: np.ndarray, time: float, track, top: int = 0) -> None:
    """Captions of the events going on (top centre, one line each, largest first) and the
    run's event timeline along the bottom edge with a cursor at `time`."""
    H, W = img.shape[:2]
    fs = max(9, int(round(H / 36)))
    active = track.active(time)
    y = max(fs // 2, top)
    for e in active[:3]:
        text = e.caption
        tw, _ = text_size(text, fs)
        x = (W - tw) // 2
        _fill(img, x - fs, y + fs // 4, x - fs // 3, y + fs, event_colour(e.kind))
        draw_text(img, x, y, text, fs)
        y += int(1.3 * fs)
    if len(active) > 3:
        draw_text(img, W // 2, y, f"+ {len(active) - 3} more", fs)
    # timeline: the whole run from t_first to t_last, with a time axis above it
    h = max(6, fs // 2 + 2)
    y0, x0, x1 = H - h - 2, fs, W - fs
    span = max(track.t_last - track.t_first, 1e-12)
    _fill(img, x0, y0, x1, y0 + h, (225, 225, 220))

    def at(t):
        return x0 + (x1 - x0) * (t - track.t_first) / span

    for e in track.events:
        a, b = at(e.t_start), at(e.t_end)
        _fill(img, a, y0, max(b, a + 2), y0 + h, event_colour(e.kind))
    draw_time_axis(img, at, track.t_first, track.t_last, y0, x1 - x0, fs)
    c = int(round(at(min(max(time, track.t_first), track.t_last))))
    # the cursor: dark with a light rim and a mark above the strip, so it shows over any colour
    w = max(2, fs // 8)
    _fill(img, c - w - 1, y0 - fs // 2 - 1, c + w + 1, y0 + h + 2, CURSOR_RIM)
    _fill(img, c - w, y0 - fs // 2, c + w, y0 + h + 1, TEXT)
    for k in range(fs // 3):  # a small triangle pointing down at the strip
        _fill(img, c - k - w, y0 - fs // 2 - fs // 3 + k - 1, c + k + w, y0 - fs // 2 - fs // 3 + k, TEXT)


CURSOR_RIM = (255, 255, 255)


def axis_ticks(t0: float, t1: float, n_max: int = 8) -> list[float]:
    """Round times (1, 2 or 5 x 10^k s apart) in [t0, t1], at most n_max of them."""
    span = max(t1 - t0, 1e-12)
    base = 10.0 ** math.floor(math.log10(span / max(n_max - 1, 1)))
    step = next(m * base for m in (1, 2, 5, 10, 20, 50) if span / (m * base) <= n_max - 1 + 1e-9)
    first = math.ceil(t0 / step - 1e-9) * step
    return [round(first + k * step, 12) for k in range(int((t1 - first) / step + 1e-9) + 1)]


def draw_time_axis(img, at, t0: float, t1: float, y_strip: int, length: float, fs: int) -> None:
    """Ticks and their times (s) above the event timeline at y_strip; at(t) gives the pixel x."""
    lfs = max(9, int(round(0.7 * fs)))
    width_px = text_size("00.0 s", lfs)[0]
    ticks = axis_ticks(t0, t1, max(2, min(10, int(length / (2 * width_px)))))
    for t in ticks:
        x = int(round(at(t)))
        _fill(img, x, y_strip - lfs // 3, x + 1, y_strip, TEXT)
        label = f"{t:g} s"
        tw, th = text_size(label, lfs)
        draw_text(img, x - tw // 2, y_strip - lfs // 3 - th, label, lfs)
