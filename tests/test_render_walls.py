"""Walls, glued discs, runs without the floor and the drum's frame in pictures and movies, on
hand-built snapshots (the camera of test_render: 800 px/m)."""

import math
from types import SimpleNamespace

import imageio.v3 as iio
import numpy as np
import pytest

import taichi_pile as tp
from taichi_pile.cli import main
from taichi_pile.config import COLOUR_MODES
from taichi_pile.io.rundir import RunWriter
from taichi_pile.viz.camera import Camera, DrumFrame, FollowCamera, RenderError, View, drum_frame
from taichi_pile.viz.colours import BACKGROUND, FLOOR, FORCE_LINE, FROZEN_DISC, WALL
from taichi_pile.viz.movie import write_movie, write_still
from taichi_pile.viz.render import WALL_MIN_PX, WALL_WIDTH
from taichi_pile.viz.scene import Scene
from test_render import CAMERA, make_contacts, make_snapshot

R_MIN = 0.005  # smallest radius of the view: walls WALL_WIDTH * 4 px = 2.4 px wide at 800 px/m


def view(camera=CAMERA, reference=None):
    return View(camera, 2, 1.0, (R_MIN, 0.05), (1e-4, 0.1), 1.0, False, reference=reference)


def with_walls(snap, walls, active=None, floor=True, frozen=None):
    snap.walls = np.asarray(walls, float).reshape(-1, 4)
    snap.wall_active = np.ones(len(snap.walls), bool) if active is None else np.asarray(active, bool)
    snap.floor = floor
    if frozen is not None:
        snap.frozen = np.asarray(frozen, bool)
    return snap


def draw(snap, v=None, **kw):
    kw.setdefault("overlays", False)
    kw.setdefault("outline", False)
    return tp.render(snap, view=v or view(), **kw).astype(float)


def px(x, y, cam=CAMERA):
    c, r = cam.to_pixels([(x, y)])
    return int(math.floor(r[0])), int(math.floor(c[0]))


def is_colour(pixel, rgb, tol=1.5):
    return np.abs(np.asarray(pixel) - rgb).max() <= tol


ONE_DISC = [(0.15, 0.02)], [0.02]  # out of the way of every wall below


def test_horizontal_wall_lights_its_line_and_nothing_far_from_it():
    snap = with_walls(make_snapshot(*ONE_DISC), [(-0.1, 0.1, 0.1, 0.1)])
    img = draw(snap, colour_by="fixed")
    row, _ = px(0.0, 0.1)  # y = 0.1 is the boundary of rows 79 and 80
    cols = [px(x, 0.1)[1] for x in np.linspace(-0.095, 0.095, 39)]
    for r in (row - 1, row):
        assert all(is_colour(img[r, c], WALL) for c in cols)
    for r in (row - 4, row + 3):  # 3 px beyond the 1.2 px half width: background
        assert all(is_colour(img[r, c], BACKGROUND) for c in cols)
    for x in (-0.11, 0.11):  # beyond the end points
        assert is_colour(img[px(x, 0.1)], BACKGROUND)
    lit = np.abs(img - np.asarray(WALL)).max(axis=2) <= 1.5
    ys, xs = np.nonzero(lit)
    assert ys.min() == row - 1 and ys.max() == row  # fully lit: the two rows of the line only
    assert abs(xs.min() - px(-0.1, 0.1)[1]) <= 1 and abs(xs.max() - px(0.1, 0.1)[1]) <= 1


def _dark_rows(img, col):
    return int(np.sum(np.abs(img[:, col] - np.asarray(BACKGROUND)).max(axis=1) > 100))


def test_wall_width_scales_with_the_camera_and_is_at_least_two_pixels():
    snap = with_walls(make_snapshot(*ONE_DISC), [(-0.1, 0.1, 0.1, 0.1)], floor=False)
    wide = CAMERA  # 800 px/m: 2.4 px
    zoom = Camera(-0.05, 0.075, 0.05, 0.13125, 320, 180)  # 3200 px/m: 9.6 px
    far = Camera(-0.8, -0.1, 0.8, 0.8, 320, 180)  # 200 px/m: 0.6 px, drawn 2 px wide
    w = {name: _dark_rows(draw(snap, view(cam)), cam.width // 2) for name, cam in
         (("wide", wide), ("zoom", zoom), ("far", far))}
    assert WALL_WIDTH * R_MIN * 3200 == pytest.approx(9.6)
    assert 9 <= w["zoom"] <= 11 and 2 <= w["wide"] <= 3 and 2 <= w["far"] <= 3
    assert WALL_MIN_PX == 2.0


def test_removed_wall_is_not_drawn():
    plain = draw(make_snapshot(*ONE_DISC), colour_by="fixed")
    gone = with_walls(make_snapshot(*ONE_DISC), [(-0.1, 0.1, 0.1, 0.1), (-0.1, 0.05, 0.1, 0.05)],
                      active=[False, True])
    img = draw(gone, colour_by="fixed")
    assert is_colour(img[px(0.0, 0.1)], BACKGROUND) and is_colour(img[px(0.0, 0.05)], WALL)
    img_none = draw(with_walls(make_snapshot(*ONE_DISC), [(-0.1, 0.1, 0.1, 0.1)], active=[False]),
                    colour_by="fixed")
    assert np.array_equal(img_none, plain)  # no wall left: the picture of a run without walls


def moving_wall_frames():
    """A vertical wall at x = -0.1 at t = 0 and at x = +0.1 at t = 1."""
    return [with_walls(make_snapshot(*ONE_DISC, time=t), [(x, 0.02, x, 0.12)])
            for t, x in ((0.0, -0.1), (1.0, 0.1))]


def test_moving_wall_is_drawn_where_it_is_at_each_frame():
    a, b = moving_wall_frames()
    img_a, img_b = draw(a), draw(b)
    for y in (0.04, 0.07, 0.1):
        assert is_colour(img_a[px(-0.1, y)], WALL) and is_colour(img_a[px(0.1, y)], BACKGROUND)
        assert is_colour(img_b[px(0.1, y)], WALL) and is_colour(img_b[px(-0.1, y)], BACKGROUND)
    # the same through a movie's scene: one fixed view, the wall at the frame's place
    scene = Scene.of(moving_wall_frames(), 320, 180, camera="all")
    cam = scene.panels[0].view.camera
    for t, here, there in ((0.0, -0.1, 0.1), (1.0, 0.1, -0.1)):
        img = scene.frame(t, colour_by="order", overlays=False).astype(float)
        assert is_colour(img[px(here, 0.07, cam)], WALL) and is_colour(img[px(there, 0.07, cam)], BACKGROUND)


def test_still_and_movie_show_the_wall_of_their_frame(tmp_path):
    snaps = moving_wall_frames()
    cam = View.for_run(snaps, 320, 180, camera="all").camera
    out = write_still(snaps, tmp_path / "late.png", time=1.0, width=320, height=180, frame="run", camera="all")
    img = iio.imread(out).astype(float)
    assert is_colour(img[px(0.1, 0.07, cam)], WALL) and is_colour(img[px(-0.1, 0.07, cam)], BACKGROUND)
    movie = write_movie(snaps, tmp_path / "wall.gif", width=320, height=180, camera="all")
    first, last = iio.imread(movie, index=None)[[0, -1]].astype(float)
    assert is_colour(first[px(-0.1, 0.07, cam)], WALL, 30) and is_colour(first[px(0.1, 0.07, cam)], BACKGROUND, 30)
    assert is_colour(last[px(0.1, 0.07, cam)], WALL, 30) and is_colour(last[px(-0.1, 0.07, cam)], BACKGROUND, 30)


def test_no_floor_band_without_the_floor():
    snap = make_snapshot([(0.0, 0.05)], [0.02], contacts=make_contacts([(0, -1)], [1.0]))
    with_floor = draw(snap, force_network=True)
    below = px(-0.15, -0.01)
    assert is_colour(with_floor[below], FLOOR)
    snap.floor = False
    img = draw(snap, force_network=True)
    assert is_colour(img[below], BACKGROUND)
    assert np.all(np.abs(img[px(0, 0)[0]:] - np.asarray(BACKGROUND)).max(axis=2) <= 1.5)  # no floor row
    # the floor contact's line (down to y = 0) is not drawn either
    assert is_colour(with_floor[px(0.0, 0.015)], FORCE_LINE, 30)
    assert is_colour(img[px(0.0, 0.015)], BACKGROUND)


def test_frozen_disc_has_the_frozen_colour_in_every_mode():
    snap = make_snapshot([(-0.05, 0.05), (0.05, 0.05)], [0.03, 0.03], velocity=[(0, 0), (1, 0)])
    snap.frozen = np.array([True, False])
    for mode in COLOUR_MODES:
        img = draw(snap, colour_by=mode, previous=snap, colour=(200, 30, 40))
        assert is_colour(img[px(-0.05, 0.05)], FROZEN_DISC), mode
        assert not is_colour(img[px(0.05, 0.05)], FROZEN_DISC, 10), mode


def test_wall_contact_force_line_ends_on_the_wall():
    # a disc at x = 0.05 against a vertical wall at x = 0.08: its line runs along y = 0.05
    c = make_contacts([(0, -2)], [1.0])
    snap = with_walls(make_snapshot([(0.05, 0.05)], [0.03], contacts=c), [(0.08, 0.0, 0.08, 0.15)])
    img = draw(snap, force_network="only")
    assert is_colour(img[px(0.065, 0.05)], FORCE_LINE, 30)
    assert is_colour(img[px(0.065, 0.02)], BACKGROUND)  # not straight down to the floor


# ---- the drum's frame ----------------------------------------------------------------------

CENTRE, OMEGA = (0.0, 0.1), 0.7


def polygon(n=12, radius=0.08, turn=0.0):
    a = turn + 2 * np.pi * np.arange(n + 1) / n
    p = np.column_stack([CENTRE[0] + radius * np.cos(a), CENTRE[1] + radius * np.sin(a)])
    return np.column_stack([p[:-1], p[1:]])


def drum_snapshot(t):
    """Discs and a 12-sided drum turned together by OMEGA t about CENTRE (and spinning with it)."""
    th = OMEGA * t
    local = np.array([(0.0, 0.05), (0.03, 0.06), (-0.035, 0.07), (0.01, 0.1)])
    rel = local - CENTRE
    c, s = math.cos(th), math.sin(th)
    pos = np.column_stack([c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]]) + CENTRE
    vel = OMEGA * np.column_stack([-(pos[:, 1] - CENTRE[1]), pos[:, 0] - CENTRE[0]])
    snap = make_snapshot(pos, [0.012, 0.015, 0.01, 0.013], time=t, velocity=vel,
                         angle=np.array([0.3, 1.0, 2.0, -0.5]) + th)
    snap.omega[:] = OMEGA
    return with_walls(snap, polygon(turn=th), floor=False)


def test_drum_frame_holds_the_drum_still():
    frame = DrumFrame(CENTRE, OMEGA)
    v = view(reference=frame)
    v_rot = View(CAMERA, 4, 1.0, (R_MIN, 0.05), (1e-4, 0.1), 1.0, True, reference=frame)
    start, later = drum_snapshot(0.0), drum_snapshot(2.0)  # turned by 1.4 rad
    for vv in (v, v_rot):
        a, b = draw(start, vv, colour_by="speed"), draw(later, vv, colour_by="speed")
        assert np.abs(a - b).max() <= 3  # float32 rounding of the anti-aliased edges only
        assert np.mean(np.abs(a - b) > 0.5) < 0.002
    lab_a, lab_b = draw(start), draw(later)
    assert np.mean(np.abs(lab_a - lab_b).max(axis=2) > 30) > 0.01  # in the lab they differ
    # discs turning with the drum are at rest in its frame: speed 0
    assert np.abs(frame.apply(later).velocity).max() < 1e-12
    assert np.abs(frame.apply(later).omega).max() < 1e-12
    assert np.allclose(frame.apply(later).walls, start.walls)


def test_drum_frame_through_movie_view_and_config():
    snaps = [drum_snapshot(t) for t in (0.0, 1.0, 2.0)]
    v = View.for_run(snaps, 320, 180, camera="all", reference_frame="drum", drum=(CENTRE, OMEGA))
    assert v.reference == DrumFrame(CENTRE, OMEGA)
    imgs = [tp.render(s, view=v, overlays=False).astype(float) for s in snaps]
    assert max(np.abs(imgs[0] - im).max() for im in imgs[1:]) <= 3
    with pytest.raises(RenderError, match="drum"):
        View.for_run(snaps, 320, reference_frame="drum")  # a list of snapshots names no drum
    with pytest.raises(RenderError, match="reference_frame"):
        View.for_run(snaps, 320, reference_frame="spinning")
    cfg = SimpleNamespace(container=SimpleNamespace(kind="drum", centre=CENTRE, omega=OMEGA,
                                                    drum_centre=lambda drop_point: CENTRE),
                          deposition=SimpleNamespace(drop_point=(0.0, 1.0)))
    assert drum_frame("drum", cfg) == DrumFrame(CENTRE, OMEGA)
    assert drum_frame("lab", cfg) is None
    with pytest.raises(RenderError, match="container kind 'silo'"):
        drum_frame("drum", SimpleNamespace(container=SimpleNamespace(kind="silo")))


# ---- framing -------------------------------------------------------------------------------


def silo(n_discs=1, t=0.0, gate=True):
    """A few discs over a silo 0.6 m wide and 1 m tall, far larger than them; a gate far off
    that has been removed."""
    walls = [(-0.3, 1.0, -0.3, 0.2), (-0.3, 0.2, -0.03, 0.1), (0.3, 1.0, 0.3, 0.2), (0.3, 0.2, 0.03, 0.1),
             (-0.03, 0.1, 0.03, 0.1), (5.0, 5.0, 6.0, 5.0)]
    snap = make_snapshot([(0.01 * k, 0.3) for k in range(n_discs)], [0.004] * n_discs, time=t)
    return with_walls(snap, walls, active=[True, True, True, True, gate, False])


def inside(cam, walls):
    pts = walls.reshape(-1, 2)
    return bool(np.all((pts[:, 0] >= cam.x0) & (pts[:, 0] <= cam.x1) & (pts[:, 1] >= cam.y0) & (pts[:, 1] <= cam.y1)))


def test_camera_holds_every_active_wall(tmp_path):
    snaps = [silo(1, 0.0), silo(3, 1.0, gate=False)]
    active = snaps[0].walls[snaps[0].wall_active]
    for camera in ("pile", "all"):
        cam = View.for_run(snaps, 320, 180, camera=camera).camera
        assert inside(cam, active), camera
        assert cam.x1 < 2.0 and cam.y1 < 2.0  # the removed wall at x = 5 does not stretch the frame
    # a run directory: the gate open at the end is still framed (the first frame has it)
    path = tmp_path / "silo"
    writer = RunWriter(path, {"config": tp.Config().replace(
        deposition={"n_discs": 3, "drop_point": [0.0, 0.9]}).to_dict()})
    for s in snaps:
        writer.add_frame(s)
    writer.finish(snaps[-1], {"wall_time": 0.0})
    run = tp.load_run(path)
    for camera in ("pile", "all"):
        assert inside(View.for_run(run, 320, 180, camera=camera).camera, active), camera
    assert inside(View.for_pile(run, 320).camera, snaps[-1].walls[snaps[-1].wall_active])
    img = iio.imread(write_still(run, tmp_path / "silo.png", width=320)).astype(float)
    assert np.sum(np.abs(img - np.asarray(WALL)).max(axis=2) <= 2) > 200  # the silo is drawn
    follow = FollowCamera(View.for_run(run, 320, 180).camera, run.final)
    assert inside(follow.camera(follow.step(1)), active)  # from the first frame on
    # the drum's frame frames the drum, not the lab's floor or drop point
    drum = [drum_snapshot(t) for t in (0.0, 1.0)]
    for camera in ("pile", "all"):
        cam = View.for_run(drum, 320, 180, camera=camera, reference_frame="drum", drum=(CENTRE, OMEGA)).camera
        assert inside(cam, drum[0].walls) and cam.y0 > 0.0, camera


def test_cli_refuses_the_drum_frame_for_a_run_without_a_drum(tmp_path, capsys):
    path = tmp_path / "plain"
    writer = RunWriter(path, {"config": tp.Config().replace(deposition={"n_discs": 1}).to_dict()})
    snap = make_snapshot(*ONE_DISC)
    writer.add_frame(snap)
    writer.finish(snap, {"wall_time": 0.0})
    code = main(["still", str(path), "--out", str(tmp_path / "x.png"), "--width", "64",
                 "--reference-frame", "drum"])
    err = capsys.readouterr().err
    assert code == 2 and "reference_frame: 'drum' needs a drum" in err and "plain" in err
    assert not (tmp_path / "x.png").exists()


def test_figures_draw_the_walls_and_no_floor_without_it():
    from matplotlib.collections import LineCollection, PolyCollection

    from taichi_pile.viz.figures import plot_force_network, plot_pile

    snap = silo(3)
    snap.frozen = np.array([True, False, False])
    snap.floor = False
    ax = plot_pile(snap, colorbar=False)
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    active = snap.walls[snap.wall_active].reshape(-1, 2)
    assert x0 < active[:, 0].min() and x1 > active[:, 0].max() and y0 < active[:, 1].min() and y1 > active[:, 1].max()
    assert x1 < 1.0  # the removed wall is not framed
    lines = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(lines) == 1 and np.allclose(np.array(lines[0].get_segments()).reshape(-1, 4),
                                           snap.walls[snap.wall_active])
    assert y0 > 0.0 and not [p for p in ax.patches] and not ax.lines  # no floor band or floor line
    grey = ax.collections[-1]  # the glued disc, drawn grey over its colour
    assert len(grey.get_offsets()) == 1 and np.allclose(grey.get_facecolor()[0][:3], 0.38)
    # a wall contact's force line ends on the wall, at the closest point
    c = make_contacts([(1, -2 - 1)], [1.0])
    snap.contacts = c
    ax = plot_force_network(snap)
    seg = [c for c in ax.collections if isinstance(c, LineCollection)][-1].get_segments()[0]
    a, b = snap.walls[1, :2], snap.walls[1, 2:]
    u = (b - a) / np.linalg.norm(b - a)
    closest = a + np.dot(snap.position[1] - a, u) * u
    assert np.allclose(seg[0], snap.position[1]) and np.allclose(seg[1], closest)
    assert not any(isinstance(c, PolyCollection) for c in ax.collections)


# ---- the mark on a turning drum --------------------------------------------------------------


def _mark_centroid(img, cam):
    """The world point (m) at the middle of the DRUM_MARK pixels of a frame, and their count."""
    from taichi_pile.viz.colours import DRUM_MARK

    rows, cols = np.nonzero(np.abs(img.astype(float) - np.asarray(DRUM_MARK)).max(axis=2) <= 30)
    if len(rows) == 0:
        return None, 0
    x = cam.x0 + (cols.mean() + 0.5) / cam.scale
    y = cam.y1 - (rows.mean() + 0.5) / cam.scale
    return np.array([x, y]), len(rows)


@pytest.fixture(scope="module")
def turning_drum(tmp_path_factory, _sim_pool):
    """A drum of 0.25 m turning clockwise at 2 rad/s with two discs in it, run by the engine."""
    from conftest import config, pooled_sim

    cfg = config(container={"kind": "drum", "radius": 0.25, "omega": -2.0, "centre": [0.0, 0.3], "segments": 36},
                 deposition={"n_discs": 2, "drop_point": [0.0, 0.3], "interval": 0.05, "jitter": 0.0,
                             "final_settle_max": 0.4, "diameters": {"distribution": "mono", "value": 0.03}},
                 output={"snapshot_every": 0.05, "movie": False})
    return tp.deposit(cfg, out=tmp_path_factory.mktemp("drum") / "drum", progress=False,
                      simulation=pooled_sim(_sim_pool, cfg, 2))


def test_a_turning_drum_carries_a_mark_that_turns_with_it(turning_drum, tmp_path):
    """The mark is fixed to the rim: between two frames it turns by omega (t_b - t_a) about the
    drum's centre (clockwise here, omega < 0), in the movie's frames and the stills; in the
    drum's own frame it stands still."""
    run = turning_drum
    cfg = run.config
    centre, omega = np.asarray(cfg.container.centre), cfg.container.omega
    scene = Scene.of(run, 640, 360, camera="all")
    cam = scene.panels[0].view.camera
    times = run.snapshots.times
    a, b = 1, len(times) - 1
    turn = omega * (times[b] - times[a])
    assert abs(turn) > 0.5  # a large turn, so that a mark left behind would show
    (pa, na), (pb, nb) = (_mark_centroid(scene.frame(times[k], colour_by="fixed", overlays=False), cam)
                          for k in (a, b))
    assert na > 20 and nb > 20
    c, s = math.cos(turn), math.sin(turn)
    rel = pa - centre
    expected = centre + np.array([c * rel[0] - s * rel[1], s * rel[0] + c * rel[1]])
    assert np.hypot(*(pb - expected)) * cam.scale <= 1.5  # within a pixel or two
    assert np.hypot(*(pa - centre)) == pytest.approx(cfg.container.radius, rel=0.02)  # on the rim
    # where the engine put the drum's first vertex (its wall k = len(cfg.walls)): the mark's point
    first = run.snapshots[b].walls[len(cfg.walls), :2]
    assert np.hypot(*(pb - first)) * cam.scale <= 1.5
    # a still shows it too
    still = iio.imread(write_still(run, tmp_path / "drum.png", width=320))
    assert _mark_centroid(still, View.for_pile(run, 320).camera)[1] > 5
    # in the drum's frame the drum stands still, and its mark with it
    held = Scene.of(run, 640, 360, camera="all", reference_frame="drum")
    hcam = held.panels[0].view.camera
    qa, qb = (_mark_centroid(held.frame(times[k], colour_by="fixed", overlays=False), hcam)[0] for k in (a, b))
    assert np.hypot(*(qa - qb)) * hcam.scale <= 1.5


def test_a_container_that_does_not_turn_has_no_mark(turning_drum, tmp_path):
    """The same frames under a drum of omega = 0 and a box: not one DRUM_MARK pixel."""
    from taichi_pile.viz.camera import DrumMark

    run = turning_drum
    still_drum = run.config.replace(container={"omega": 0.0})
    box = run.config.replace(container={"kind": "box", "width": 0.6, "height": 0.3, "x": 0.0})
    assert DrumMark.of(run.config) == DrumMark((0.0, 0.3), 0)
    for name, cfg in (("still drum", still_drum), ("box", box)):
        assert DrumMark.of(cfg) is None, name
        path = tmp_path / name.replace(" ", "_")
        writer = RunWriter(path, {"config": cfg.to_dict()})
        for snap in run.snapshots:
            writer.add_frame(snap)
        writer.finish(run.final, {"wall_time": 0.0})
        other = tp.load_run(path)
        scene = Scene.of(other, 640, 360, camera="all")
        img = scene.frame(other.snapshots.times[-1], colour_by="fixed", overlays=False)
        assert _mark_centroid(img, scene.panels[0].view.camera)[1] == 0, name
        assert np.sum(np.abs(img.astype(float) - np.asarray(WALL)).max(axis=2) <= 2) > 200  # the walls are drawn
