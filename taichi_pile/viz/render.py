"""Off-screen rendering of one snapshot into an RGB image (no window): the public render().

It composes the renderer's parts: the View and Camera (camera.py) say where things are, the
colour mode says what colour each disc is (colours.py), the snapshot's discs and contacts are
turned into pixel-space rows for the Taichi rasteriser (raster.py), and the time stamp, scale
bar and colour bar are drawn over the result (overlays.py). See docs/rendering.md.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..engine.runtime import ensure_init
from ..io.snapshot import Snapshot
from .camera import Camera, Inset, RenderError, View, contact_ends, drawn_contacts
from .colours import (greyed, BACKGROUND, DRUM_MARK, FADE, FIXED_COLOUR, FLOOR, FORCE_LINE, FORCE_LUT, INSET_BACKGROUND,
                      INSET_FRAME, ROTATION_LINE, WALL, check_colour_by, disc_colours, map_to_lut)
from .overlays import draw_event_overlays, draw_label, draw_overlays, draw_text
from .raster import Backdrop, DiscRows, SegmentRows, rasterise

OUTLINE_MIN_RADIUS = 3.0  # pixels: smaller discs get no darkened rim (it would swallow them)
OUTLINE_DARK = 0.6
WALL_WIDTH = 0.6  # a wall's line width, in smallest disc radii (View.radius_range)
WALL_MIN_PX = 2.0  # ... and at least this many pixels
NO_FLOOR = 1e9  # Backdrop.floor_y of a frame without the floor: below every pixel row
DRUM_MARK_LENGTH = 0.12  # the tick on a turning drum's rim, in drum radii ...
DRUM_MARK_MIN_PX = 8.0  # ... and at least this many pixels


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
    Floor contacts (j = -1) go straight down to y = 0 (none without the floor), wall contacts
    (j = -2 - w) to the closest point of wall w. colour: lines coloured by F_n.
    """
    cam = view.camera
    c = snap.contacts
    if len(c) == 0 or snap.n_discs == 0:
        return SegmentRows.none()
    fn = np.maximum(np.asarray(c.normal_force, dtype=np.float64), 0.0)
    j = np.asarray(c.j)
    keep = (fn > 0) & drawn_contacts(snap, j)
    order = np.argsort(fn[keep], kind="stable")
    i = np.asarray(c.i)[keep][order]
    j = j[keep][order]
    fn = fn[keep][order]
    a = snap.position[i]
    b = contact_ends(snap, i, j)
    ax, ay = cam.to_pixels(a)
    bx, by = cam.to_pixels(b)
    if max_width is None:
        max_width = force_line_width(snap, cam)
    half_width = 0.5 * max_width * np.minimum(fn / view.force_scale, 1.0)
    rgb = map_to_lut(fn / view.force_scale, FORCE_LUT) if colour else FORCE_LINE
    return SegmentRows.between(ax, ay, bx, by, half_width, rgb)


def wall_segments(snap: Snapshot, view: View, camera: Camera | None = None) -> SegmentRows:
    """The walls present in the snapshot (wall_active), where they are at its time, as lines of
    WALL colour in the pixels of `camera` (default: the view's), WALL_WIDTH smallest disc
    radii wide, at least WALL_MIN_PX."""
    if not len(snap.walls) or not snap.wall_active.any():
        return SegmentRows.none()
    cam = view.camera if camera is None else camera
    w = snap.walls[snap.wall_active]
    ax, ay = cam.to_pixels(w[:, :2])
    bx, by = cam.to_pixels(w[:, 2:])
    width = max(WALL_MIN_PX, WALL_WIDTH * view.radius_range[0] * cam.scale)
    return SegmentRows.between(ax, ay, bx, by, np.full(len(w), 0.5 * width), WALL)


def drum_mark_segment(snap: Snapshot, view: View, camera: Camera | None = None) -> SegmentRows:
    """The view's mark on a turning drum (camera.DrumMark) where the drum has turned it by the
    snapshot's time: a DRUM_MARK tick across the rim along the radius, DRUM_MARK_LENGTH of the
    radius long (at least DRUM_MARK_MIN_PX) and twice a wall's width, centred on the rim's
    material point, in the pixels of `camera` (default: the view's); none without a mark.
    The snapshot is the one drawn (in a DrumFrame already: the mark then stands still too)."""
    mark = view.drum_mark
    point = None if mark is None else mark.point(snap)
    if point is None:
        return SegmentRows.none()
    cam = view.camera if camera is None else camera
    centre = np.asarray(mark.centre, np.float64)
    if view.reference is not None:  # the centre as seen in the frame the snapshot is drawn in
        centre = view.reference.points(centre, snap.time)
    radial = point - centre
    radius = float(np.hypot(*radial))
    if radius <= 0:
        return SegmentRows.none()
    half = 0.5 * max(DRUM_MARK_LENGTH * radius, DRUM_MARK_MIN_PX / cam.scale) * radial / radius
    (ax, bx), (ay, by) = cam.to_pixels(np.array([point - half, point + half]))
    width = 2 * max(WALL_MIN_PX, WALL_WIDTH * view.radius_range[0] * cam.scale)
    return SegmentRows.between(np.array([ax]), np.array([ay]), np.array([bx]), np.array([by]),
                               np.array([0.5 * width]), DRUM_MARK)


def floor_row(snap: Snapshot, cam: Camera) -> float:
    """Backdrop.floor_y: the pixel row of y = 0, or NO_FLOOR for a frame without the floor."""
    return float(cam.to_pixels([(0.0, 0.0)])[1][0]) if snap.floor else NO_FLOOR


def render(snapshot: Snapshot, width: int = 1280, height: int | None = None, colour_by: str = "order",
           force_network: bool | str = False, previous: Snapshot | None = None, view: View | None = None,
           show_rotation: bool | None = None, colour=FIXED_COLOUR, force_colour: bool = False,
           overlays: bool = True, outline: bool = True, out: np.ndarray | None = None,
           events: bool = False, label: str | None = None) -> np.ndarray:
    """Draw one snapshot off-screen; returns a (height, width, 3) uint8 RGB image.

    colour_by: one of config.COLOUR_MODES ("displacement" needs `previous`). force_network:
    False, True (force lines over faded discs) or "only" (lines without discs). view: the fixed
    camera/colour/force scales of a movie (View.for_run); without it the camera frames this
    snapshot alone (width x height, height default 16:9). show_rotation: a radius line on each
    disc (default: when any angle or omega is non-zero, or the view says so). overlays: time
    stamp, scale bar, colour bar or legend. out: an image array to draw into (reused by movies).
    events: light up the discs of the events going on (the view's EventTrack), with a caption
    and the run's event timeline along the bottom (always on with colour_by="event").
    label: a title at the top centre (the run's name, side by side).
    The view's inset (View.for_run(camera="pile")) shows the drop column at a smaller scale.
    Walls (snapshot.walls, those with wall_active) are drawn where they are at the snapshot's
    time, over the discs and under the force lines, a turning drum with a mark on its rim
    (the view's DrumMark) that turns with it; glued (frozen) discs are FROZEN_DISC grey;
    the floor band only when snapshot.floor. A view with a reference (a DrumFrame) draws the
    snapshot (and previous) as seen in it.
    snapshot may also be a Run (tp.load_run, tp.deposit): its final pile is drawn, and
    colour_by="displacement" shows how far each disc moved since the frame before the final
    state (the report's still of a whole run's slides: viz/report.py, write_landed_still).
    """
    run = None
    if not isinstance(snapshot, Snapshot) and hasattr(snapshot, "final"):  # a Run
        run, snapshot = snapshot, snapshot.final
        frames = run.snapshots
        if colour_by == "displacement" and previous is None and len(frames):
            # the last frame is the final state itself in a complete run: the one before it
            last = frames[-1]
            previous = frames[-2] if last.time == snapshot.time and len(frames) > 1 else last
    check_colour_by(colour_by)
    check_force_network(force_network)
    ensure_init()  # no arch: a picture must not fix the arch of the process
    if view is None:
        view = View.for_snapshots(snapshot, width, height, show_rotation=show_rotation)
        if run is not None:  # a run knows its species' colours (colour_by="species")
            view = dataclasses.replace(view, species_colours=run.config.species_colours)
    if view.reference is not None:
        snapshot = view.reference.apply(snapshot)
        previous = None if previous is None else view.reference.apply(previous)
    cam = view.camera
    if out is None:
        out = np.empty((cam.height, cam.width, 3), np.uint8)
    elif out.shape != (cam.height, cam.width, 3) or out.dtype != np.uint8 or not out.flags.c_contiguous:
        raise RenderError(f"out: must be a C-contiguous uint8 array of shape {(cam.height, cam.width, 3)}")

    n = snapshot.n_discs
    fills = None
    lit = view.events is not None and (events or colour_by == "event")
    if n:
        fills = disc_colours(snapshot, colour_by, view, previous, colour)
        if lit:
            # over another colouring the discs are greyed, so that every lit event shows
            fills = view.events.highlight(snapshot, fills if colour_by == "event" else greyed(fills))
    if n and force_network != "only":
        discs = disc_rows(snapshot, cam, fills)
        mean_radius = float(np.mean(discs.radius))
    else:
        discs, mean_radius = DiscRows.zeros(0), 0.0
    segments = force_segments(snapshot, view, colour=force_colour) if force_network else SegmentRows.none()
    if len(snapshot.walls):  # nothing more to do for a run without walls
        segments = wall_segments(snapshot, view).then(drum_mark_segment(snapshot, view)).then(segments)
    backdrop = Backdrop(
        background=BACKGROUND, floor=FLOOR, floor_y=floor_row(snapshot, cam),
        fade=FADE if force_network else 0.0,
        outline=1.0 if outline and mean_radius >= OUTLINE_MIN_RADIUS else 0.0, outline_dark=OUTLINE_DARK,
        rotation=view.rotation if show_rotation is None else bool(show_rotation),
        rotation_colour=ROTATION_LINE, rotation_half_width=max(0.5, 0.08 * mean_radius))
    rasterise(out, discs, segments, backdrop)
    if view.inset is not None:
        draw_inset(out, snapshot, fills, view.inset, view)
    if overlays:
        draw_overlays(out, snapshot, view, colour_by, force_network, force_colour,
                      force_line_width(snapshot, cam), grey=lit)
    top = draw_label(out, label) if overlays and label else 0
    if lit and overlays:
        draw_event_overlays(out, snapshot.time, view.events, top)
    return out


def disc_rows(snap: Snapshot, cam: Camera, fills) -> DiscRows:
    """The discs of a snapshot in the pixels of `cam`, filled with `fills` ((N, 3) RGB)."""
    discs = DiscRows.zeros(snap.n_discs)  # filled in place: a snapshot whose arrays disagree raises
    discs.centre[:, 0], discs.centre[:, 1] = cam.to_pixels(snap.position)
    discs.radius[:] = snap.radius * cam.scale
    discs.fill[:] = fills
    discs.angle[:] = snap.angle
    return discs


def draw_inset(out: np.ndarray, snap: Snapshot, fills, inset: Inset, view: View | None = None) -> None:
    """The inset camera's picture of the discs and walls (no outlines, no force lines) framed
    in out, with a tick at each side at the top edge of the main camera."""
    cam = inset.camera
    img = np.empty((cam.height, cam.width, 3), np.uint8)
    discs = disc_rows(snap, cam, fills) if snap.n_discs else DiscRows.zeros(0)
    discs.radius[:] = np.maximum(discs.radius, 0.75)  # a disc stays visible at the small scale
    backdrop = Backdrop(background=INSET_BACKGROUND, floor=FLOOR, floor_y=floor_row(snap, cam),
                        fade=0.0, outline=0.0, outline_dark=OUTLINE_DARK, rotation=False,
                        rotation_colour=ROTATION_LINE, rotation_half_width=0.5)
    walls = wall_segments(snap, view, cam).then(drum_mark_segment(snap, view, cam)) if view is not None \
        else SegmentRows.none()
    rasterise(img, discs, walls, backdrop)
    row = int(cam.to_pixels([(0.0, inset.main_top)])[1][0])
    if 0 <= row < cam.height:  # where the main picture's top edge is
        img[row, ::3] = INSET_FRAME
    H, W = out.shape[:2]
    x0, y0 = inset.left, inset.top
    x1, y1 = min(x0 + cam.width, W), min(y0 + cam.height, H)
    if x1 <= x0 or y1 <= y0:
        return
    out[y0:y1, x0:x1] = img[:y1 - y0, :x1 - x0]
    out[max(y0 - 1, 0), max(x0 - 1, 0):x1 + 1] = INSET_FRAME
    out[min(y1, H - 1), max(x0 - 1, 0):x1 + 1] = INSET_FRAME
    out[max(y0 - 1, 0):y1 + 1, max(x0 - 1, 0)] = INSET_FRAME
    out[max(y0 - 1, 0):y1 + 1, min(x1, W - 1)] = INSET_FRAME
    # what it is, and what its dotted line marks (at least 14 px in a 1280 x 720 frame)
    fs = max(9, int(round(0.7 * inset.left)))
    draw_text(out, x0, y1 + fs // 3, "drop column", fs)
    if 0 <= row < cam.height:
        draw_text(out, x0, y1 + fs // 3 + int(1.2 * fs), "... top of view", fs)
