"""Off-screen rendering of one snapshot into an RGB image (no window): the public render().

It composes the renderer's parts: the View and Camera (camera.py) say where things are, the
colour mode says what colour each disc is (colours.py), the snapshot's discs and contacts are
turned into pixel-space rows for the Taichi rasteriser (raster.py), and the time stamp, scale
bar and colour bar are drawn over the result (overlays.py). See docs/rendering.md.
"""

from __future__ import annotations

import numpy as np

from ..engine.runtime import ensure_init
from ..io.snapshot import Snapshot
from .camera import Camera, RenderError, View
from .colours import (BACKGROUND, FADE, FIXED_COLOUR, FLOOR, FORCE_LINE, FORCE_LUT, ROTATION_LINE,
                      check_colour_by, disc_colours, map_to_lut)
from .overlays import draw_overlays
from .raster import Backdrop, DiscRows, SegmentRows, rasterise

OUTLINE_MIN_RADIUS = 3.0  # pixels: smaller discs get no darkened rim (it would swallow them)
OUTLINE_DARK = 0.6


def check_force_network(force_network) -> None:
    if force_network not in (False, True, "only"):
        raise RenderError(f"force_network: must be False, True or 'only'; got {force_network!r}")


def force_line_width(snap: Snapshot, camera: Camera) -> float:
    """Width (pixels) of a force line at the force scale: 0.8 of the mean disc radius, at
    least 1.5 px (2 px with no discs)."""
    return max(1.5, 0.8 * float(np.mean(snap.radius)) * camera.scale) if snap.n_discs else 2.0


def force_segments(snap: Snapshot, view: View, colour: bool = False,
                   max_width: float | None = None) -> SegmentRows:
    """The force network as line segments in pixels, weakest first (strongest on top).

    Width = max_width * min(F / view.force_scale, 1); max_width defaults to force_line_width.
    Floor contacts (j = -1) go straight down to y = 0. colour: lines coloured by F_n.
    """
    cam = view.camera
    c = snap.contacts
    if len(c) == 0 or snap.n_discs == 0:
        return SegmentRows.none()
    fn = np.maximum(np.asarray(c.normal_force, dtype=np.float64), 0.0)
    keep = fn > 0
    order = np.argsort(fn[keep], kind="stable")
    i = np.asarray(c.i)[keep][order]
    j = np.asarray(c.j)[keep][order]
    fn = fn[keep][order]
    a = snap.position[i]
    b = np.where((j >= 0)[:, None], snap.position[np.maximum(j, 0)], np.stack([a[:, 0], 0 * a[:, 0]], 1))
    ax, ay = cam.to_pixels(a)
    bx, by = cam.to_pixels(b)
    if max_width is None:
        max_width = force_line_width(snap, cam)
    half_width = 0.5 * max_width * np.minimum(fn / view.force_scale, 1.0)
    rgb = map_to_lut(fn / view.force_scale, FORCE_LUT) if colour else FORCE_LINE
    return SegmentRows.between(ax, ay, bx, by, half_width, rgb)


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
    check_force_network(force_network)
    ensure_init()  # no arch: a picture must not fix the arch of the process
    if view is None:
        view = View.for_snapshots(snapshot, width, height, show_rotation=show_rotation)
    cam = view.camera
    if out is None:
        out = np.empty((cam.height, cam.width, 3), np.uint8)
    elif out.shape != (cam.height, cam.width, 3) or out.dtype != np.uint8 or not out.flags.c_contiguous:
        raise RenderError(f"out: must be a C-contiguous uint8 array of shape {(cam.height, cam.width, 3)}")

    n = snapshot.n_discs
    if n and force_network != "only":
        discs = DiscRows.zeros(n)  # filled in place: a snapshot whose arrays disagree raises
        discs.centre[:, 0], discs.centre[:, 1] = cam.to_pixels(snapshot.position)
        discs.radius[:] = snapshot.radius * cam.scale
        discs.fill[:] = disc_colours(snapshot, colour_by, view, previous, colour)
        discs.angle[:] = snapshot.angle
        mean_radius = float(np.mean(discs.radius))
    else:
        discs, mean_radius = DiscRows.zeros(0), 0.0
    segments = force_segments(snapshot, view, colour=force_colour) if force_network else SegmentRows.none()
    backdrop = Backdrop(
        background=BACKGROUND, floor=FLOOR, floor_y=float(cam.to_pixels([(0.0, 0.0)])[1][0]),
        fade=FADE if force_network else 0.0,
        outline=1.0 if outline and mean_radius >= OUTLINE_MIN_RADIUS else 0.0, outline_dark=OUTLINE_DARK,
        rotation=view.rotation if show_rotation is None else bool(show_rotation),
        rotation_colour=ROTATION_LINE, rotation_half_width=max(0.5, 0.08 * mean_radius))
    rasterise(out, discs, segments, backdrop)
    if overlays:
        draw_overlays(out, snapshot, view, colour_by, force_network, force_colour,
                      force_line_width(snapshot, cam))
    return out
