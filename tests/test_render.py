"""Pixel tests of the off-screen renderer on tiny hand-built snapshots.

Every test reuses the one compiled kernel (it takes numpy arrays, so image and disc counts do
not recompile it). The camera is built by hand: 800 px/m, so a 0.05 m disc is 40 px wide.
"""

import dataclasses
import math

import numpy as np
import pytest

import taichi_pile as tp
from taichi_pile.config import COLOUR_MODES
from taichi_pile.io.snapshot import Contacts, Snapshot
from taichi_pile.viz import colours, overlays, raster
from taichi_pile.viz.camera import Camera, RenderError, View
from taichi_pile.viz.colours import BACKGROUND, FLOOR, ROTATION_LINE

SCALE = 800.0  # px per metre of CAMERA
CAMERA = Camera(x0=-0.2, y0=-0.025, x1=0.2, y1=0.2, width=320, height=180)
RED = (200.0, 30.0, 40.0)


def make_snapshot(positions, radii, time=0.0, velocity=None, angle=None, contacts=None, order=None):
    pos = np.asarray(positions, float).reshape(-1, 2)
    n = len(pos)
    return Snapshot(
        time=time, position=pos,
        velocity=np.zeros((n, 2)) if velocity is None else np.asarray(velocity, float),
        angle=np.zeros(n) if angle is None else np.asarray(angle, float),
        omega=np.zeros(n), radius=np.asarray(radii, float), mass=np.full(n, 0.05),
        order=np.arange(n) if order is None else np.asarray(order), force=np.zeros((n, 2)),
        contacts=contacts if contacts is not None else Contacts.empty(),
    )


def make_contacts(pairs, forces, static=None):
    i = np.array([p[0] for p in pairs], np.int32)
    j = np.array([p[1] for p in pairs], np.int32)
    m = len(pairs)
    return Contacts(i, j, np.asarray(forces, float), np.zeros(m), np.full(m, 1e-4),
                    np.ones(m, bool) if static is None else np.asarray(static, bool), np.zeros(m))


def two_discs(force=1.0, static=(True, True, True)):
    """Two discs of radius 0.05 m on the floor, touching each other at x = 0."""
    c = make_contacts([(0, 1), (0, -1), (1, -1)], [force, 1.0, 1.0], static)
    return make_snapshot([(-0.05, 0.05), (0.05, 0.05)], [0.05, 0.05], contacts=c)


def view(force_scale=1.0, rotation=False, n_order=2):
    return View(CAMERA, n_order, 1.0, (0.02, 0.05), (1e-4, 0.1), force_scale, rotation)


def px(x, y):
    """(row, col) of the pixel whose centre is nearest world (x, y)."""
    c, r = CAMERA.to_pixels([(x, y)])
    return int(r[0]), int(c[0])


def draw(snap, **kw):
    kw.setdefault("view", view())
    kw.setdefault("overlays", False)
    kw.setdefault("outline", False)
    return tp.render(snap, **kw).astype(float)


def test_frame_size_and_dtype():
    snap = two_discs()
    img = tp.render(snap, width=320, height=200)
    assert img.shape == (200, 320, 3) and img.dtype == np.uint8
    img = tp.render(snap, width=640)  # default height: 16:9, even
    assert img.shape == (360, 640, 3)


def test_centre_background_and_floor_pixels():
    img = draw(two_discs(), colour_by="fixed", colour=RED)
    assert np.abs(img[px(-0.05, 0.05)] - RED).max() <= 1
    assert np.abs(img[px(0.05, 0.05)] - RED).max() <= 1
    assert np.abs(img[px(-0.15, 0.15)] - BACKGROUND).max() <= 1  # above and beside both discs
    assert np.abs(img[px(0.15, -0.015)] - FLOOR).max() <= 1  # below y = 0


def test_edge_pixels_are_antialiased():
    """Across the edge, each pixel is bg + (disc - bg) * clamp(r - d + 1/2, 0, 1)."""
    snap = make_snapshot([(-0.0496, 0.05)], [0.05])  # centre off the pixel grid (x = 120.32 px)
    img = draw(snap, colour_by="fixed", colour=RED)
    row, _ = px(-0.0496, 0.05)
    cx, cy = CAMERA.to_pixels(snap.position)
    r = 0.05 * SCALE
    fy = row + 0.5
    between = 0
    for col in range(int(cx[0] - r - 3), int(cx[0] - r + 4)):
        d = math.hypot(col + 0.5 - cx[0], fy - cy[0])
        cov = min(max(r - d + 0.5, 0.0), 1.0)
        expect = np.array(BACKGROUND) + (np.array(RED) - BACKGROUND) * cov
        assert np.abs(img[row, col] - expect).max() <= 1.5, (col, cov)
        if 0.05 < cov < 0.95:
            between += 1
            assert np.all((img[row, col] - RED) * (img[row, col] - BACKGROUND) <= 1.0)
    assert between >= 1


def test_matches_brute_force_reference():
    """Tile binning loses no disc: compare with compositing every disc at every pixel."""
    rng = np.random.default_rng(3)
    n = 150
    pos = np.column_stack([rng.uniform(-0.22, 0.22, n), rng.uniform(-0.02, 0.22, n)])
    rad = rng.uniform(0.002, 0.03, n)
    snap = make_snapshot(pos, rad)
    img = draw(snap, colour_by="order", view=view(n_order=n))
    rgb = colours.disc_colours(snap, "order", view(n_order=n))
    H, W = CAMERA.height, CAMERA.width
    yy, xx = np.mgrid[0:H, 0:W] + 0.5
    ref = np.zeros((H, W, 3)) + BACKGROUND
    floor_y = CAMERA.to_pixels([(0.0, 0.0)])[1][0]
    fcov = np.clip(yy - 0.5 + 1.0 - floor_y, 0, 1)[..., None]
    ref = ref + (np.array(FLOOR) - ref) * fcov
    cx, cy = CAMERA.to_pixels(pos)
    for k in range(n):
        cov = np.clip(rad[k] * SCALE - np.hypot(xx - cx[k], yy - cy[k]) + 0.5, 0, 1)[..., None]
        ref = ref + (rgb[k] - ref) * cov
    assert np.abs(img - ref).max() <= 1.5


def test_rotation_line_follows_angle():
    base = two_discs()
    r = 0.05
    plain = draw(base, colour_by="fixed", colour=RED)
    up = make_snapshot(base.position, base.radius, angle=[math.pi / 2, 0.0], contacts=base.contacts)
    img = draw(up, colour_by="fixed", colour=RED, show_rotation=True)
    line = np.array(ROTATION_LINE)
    assert np.abs(img[px(-0.05, 0.05 + r / 2)] - line).max() <= 2  # disc 0: line points up
    assert np.abs(img[px(-0.05 + r / 2, 0.05)] - RED).max() <= 1
    assert np.abs(img[px(0.05 + r / 2, 0.05)] - line).max() <= 2  # disc 1: angle 0, to the right
    assert np.abs(plain[px(-0.05, 0.05 + r / 2)] - RED).max() <= 1  # no line without rotation


def _line_width(img, x):
    """Width (pixels) of the dark horizontal line crossing column x, above the floor."""
    _, col = px(x, 0.0)
    floor_row, _ = px(0.0, 0.0)
    column = img[: floor_row - 2, col, 0]
    return float(np.sum((BACKGROUND[0] - column) / (BACKGROUND[0] - colours.FORCE_LINE[0])))


def test_force_line_is_drawn_and_width_grows_with_force():
    widths = []
    for force in (0.25, 0.5, 1.0):
        img = draw(two_discs(force=force), force_network="only", view=view(force_scale=1.0))
        widths.append(_line_width(img, -0.025))  # between disc 0's centre and the contact
    max_width = 0.8 * 0.05 * SCALE
    assert widths[2] == pytest.approx(max_width, abs=1.0)
    assert widths[0] == pytest.approx(max_width / 4, abs=1.0)
    assert widths[0] < widths[1] < widths[2]
    # a floor contact is a vertical line from the centre down to y = 0
    img = draw(two_discs(), force_network="only")
    assert img[px(-0.05, 0.02)][0] < 100 and img[px(-0.02, 0.02)][0] > 200


def test_force_network_over_faded_discs():
    img = draw(two_discs(), force_network=True, colour_by="fixed", colour=RED)
    faded = np.array(RED) + (np.array(BACKGROUND) - RED) * colours.FADE
    assert np.abs(img[px(-0.05, 0.085)] - faded).max() <= 1.5


def test_colour_modes():
    snap = two_discs(static=(False, True, True))  # disc 0 and 1 share a sliding contact
    lum = lambda c: float(np.dot(c, (0.3, 0.59, 0.11)))  # noqa: E731
    img = draw(snap, colour_by="order")
    assert lum(img[px(-0.05, 0.05)]) < lum(img[px(0.05, 0.05)])  # dark first
    lonely = make_snapshot([(-0.05, 0.05), (0.05, 0.05)], [0.05, 0.05],
                           contacts=make_contacts([(0, -1)], [1.0], [True]))
    img = draw(lonely, colour_by="contact_mode")
    assert np.abs(img[px(-0.05, 0.05)] - colours.CONTACT_COLOURS["static"]).max() <= 1
    assert np.abs(img[px(0.05, 0.05)] - colours.CONTACT_COLOURS["no contact"]).max() <= 1
    img = draw(snap, colour_by="contact_mode")
    assert np.abs(img[px(0.05, 0.05)] - colours.CONTACT_COLOURS["sliding"]).max() <= 1
    fast = make_snapshot(snap.position, [0.02, 0.05], velocity=[(0, 0), (0, -1.0)], contacts=snap.contacts)
    for mode in ("speed", "size"):
        img = draw(fast, colour_by=mode)
        assert np.abs(img[px(-0.05, 0.05)] - img[px(0.05, 0.05)]).max() > 50, mode


def test_every_colour_mode_has_a_colouring():
    """Every mode a configuration may ask for (config.COLOUR_MODES) colours each disc and
    draws (viz.colours also refuses to import when its modes and that list differ)."""
    snap = two_discs(static=(False, True, True))
    for mode in COLOUR_MODES:
        rgb = colours.disc_colours(snap, mode, view(), previous=snap)
        assert rgb.shape == (2, 3) and np.all((0 <= rgb) & (rgb <= 255)), mode
        assert draw(snap, colour_by=mode, previous=snap, overlays=True).shape == (180, 320, 3)


def test_renderer_holds_no_taichi_fields():
    """The renderer initialises Taichi provisionally (a picture must not fix the arch), which
    is safe only while its kernels take ndarrays alone."""
    import pathlib

    for path in pathlib.Path(raster.__file__).parent.glob("*.py"):
        assert "ti.field" not in path.read_text(), path.name


def test_displacement_lights_up_moved_discs():
    prev = two_discs()
    now = make_snapshot([(-0.05, 0.05), (0.05, 0.06)], [0.05, 0.05], contacts=prev.contacts)
    img = draw(now, colour_by="displacement", previous=prev)
    assert np.abs(img[px(-0.05, 0.05)] - colours.lut("displacement")[0]).max() <= 1  # did not move
    d = colours.displacement(now, prev)
    assert d[0] == 0 and d[1] == pytest.approx(0.01)
    # log scale over (1e-4, 0.1) m: 0.01 m sits at 2/3 of the colour table
    assert np.abs(img[px(0.05, 0.06)] - colours.lut("displacement")[170]).max() <= 1
    grown = make_snapshot(np.vstack([now.position, [(0.0, 0.15)]]), [0.05, 0.05, 0.01])
    assert colours.displacement(grown, prev)[2] == 0.0  # a new disc has not moved yet
    with pytest.raises(RenderError, match="previous"):
        draw(now, colour_by="displacement")


def test_bad_arguments():
    with pytest.raises(ValueError, match="colour_by.*'order'"):
        tp.render(two_discs(), colour_by="rainbow")
    with pytest.raises(ValueError, match="force_network"):
        tp.render(two_discs(), force_network="yes")
    with pytest.raises(ValueError, match="width"):
        tp.render(two_discs(), width=4)


def test_overlays_draw_text_and_scale_bar():
    snap = two_discs()
    snap.time = 12.5
    with_text = draw(snap, overlays=True)
    without = draw(snap, overlays=False)
    corner = (slice(0, 40), slice(0, 120))  # time stamp and scale bar, top left
    assert np.sum(np.abs(with_text[corner] - without[corner]).max(axis=2) > 100) > 50
    atlas, cw, ch = overlays.glyph_atlas(12)
    assert atlas[ord(" ") - 32].max() == 0 and atlas[ord("8") - 32].max() > 0.9
    assert overlays._nice_length(0.37) == 0.2 and overlays._nice_length(7.0) == 5


def test_the_backdrop_is_the_same_in_tiles_with_and_without_discs():
    """The kernel draws the backdrop of the tiles that discs touch, fill_backdrop that of the
    others: the same colour in every pixel of a row, the row the floor's edge crosses too."""
    cam = Camera(x0=-0.2, y0=-0.025, x1=0.2, y1=0.20037, width=320, height=180)
    floor_y = float(cam.to_pixels([(0.0, 0.0)])[1][0])
    edge = int(floor_y)
    assert 0.2 < floor_y - edge < 0.8  # a row half sky, half floor
    snap = make_snapshot([(-0.15, 0.004)], [0.004])  # a small disc on the floor, at the left
    img = tp.render(snap, view=dataclasses.replace(view(), camera=cam), overlays=False,
                    outline=False, colour_by="fixed", colour=RED)
    (cx,), (cy,) = cam.to_pixels(snap.position)
    r = 0.004 * SCALE
    tile = raster.TILE
    rows = range(int(cy - r - 1) // tile * tile, (int(cy + r + 1) // tile + 1) * tile)
    cols = range(int(cx - r - 1) // tile * tile, (int(cx + r + 1) // tile + 1) * tile)
    assert edge in rows
    checked = 0
    for row in rows:
        for col in cols:
            if math.hypot(col + 0.5 - cx, row + 0.5 - cy) > r + 1:  # not covered by the disc
                assert np.array_equal(img[row, col], img[row, -1]), (row, col)  # far right: no disc
                checked += 1
    assert checked > 100
    assert not np.array_equal(img[edge, -1], img[edge - 1, -1])
    assert not np.array_equal(img[edge, -1], img[edge + 1, -1])


def test_tile_binning_matches_brute_force():
    rng = np.random.default_rng(0)
    x0, y0 = rng.uniform(-20, 100, 50), rng.uniform(-20, 60, 50)
    x1, y1 = x0 + rng.uniform(0, 30, 50), y0 + rng.uniform(0, 30, 50)
    W, H = 96, 48
    start, items = raster.bin_tiles(x0, y0, x1, y1, W, H)
    ntx = -(-W // raster.TILE)
    for t in range(len(start) - 1):
        tx, ty = t % ntx, t // ntx
        got = list(items[start[t]:start[t + 1]])
        want = [k for k in range(50)
                if x1[k] >= tx * raster.TILE and x0[k] < (tx + 1) * raster.TILE and x1[k] >= 0 and x0[k] < W
                and y1[k] >= ty * raster.TILE and y0[k] < (ty + 1) * raster.TILE and y1[k] >= 0 and y0[k] < H]
        assert got == want, t


def test_camera_framing_keeps_floor_and_box_in_view():
    cam = Camera.framing((-1.0, 0.0), (1.0, 3.0), 1280, 720)
    assert cam.width == 1280 and cam.height == 720
    assert cam.x0 < -1.0 and cam.x1 > 1.0 and cam.y0 < 0.0 and cam.y1 > 3.0
    assert (cam.x1 - cam.x0) / (cam.y1 - cam.y0) == pytest.approx(1280 / 720)


def test_a_tilted_gravity_gets_an_arrow_at_the_top_right():
    """An arrow along gravity (and its angle) under the colour bar when gravity is not straight
    down; nothing when it is."""
    import dataclasses
    import math

    from taichi_pile.viz.camera import View

    snap = make_snapshot([(0.0, 0.01), (0.03, 0.01)], [0.01, 0.01])
    view = View.for_snapshots(snap, 320)
    down = tp.render(snap, view=dataclasses.replace(view, gravity=(0.0, -9.81)))
    assert np.array_equal(down, tp.render(snap, view=view))  # straight down: no arrow
    g, a = 9.81, math.radians(20)
    tilted = tp.render(snap, view=dataclasses.replace(view, gravity=(g * math.sin(a), -g * math.cos(a))))
    rows, cols = np.nonzero(np.abs(tilted.astype(int) - down).max(axis=2) > 0)
    assert len(rows) > 20
    assert cols.min() > tilted.shape[1] // 2 and rows.max() < tilted.shape[0] // 2  # the top right
    # the shaft leans the way gravity does: its lowest dark pixels lie right of its highest
    dark = (tilted.astype(int).max(axis=2) < 80) & (np.abs(tilted.astype(int) - down).max(axis=2) > 0)
    ys, xs = np.nonzero(dark[:, tilted.shape[1] - 28:])  # the arrow, right of its label
    assert xs[ys >= ys.max() - 2].mean() > xs[ys <= ys.min() + 2].mean()
