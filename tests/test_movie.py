"""Movies and stills from a tiny synthetic run directory (no simulation engine needed)."""

import dataclasses
import math

import imageio.v2 as iio2
import imageio.v3 as iio
import numpy as np
import pytest

import taichi_pile as tp
from taichi_pile.viz.movie import MovieError, write_movie, write_still
from taichi_pile.viz.camera import View
from taichi_pile.io.rundir import RunError, RunWriter

from taichi_pile.viz import colours
from test_render import make_contacts, make_snapshot

N_FRAMES = 4
WIDTH = 160  # 160 x 90 frames: fast to encode


def frames():
    """Discs appended one a frame at the drop point (0, 0.5); each earlier one has landed."""
    snaps = []
    for k in range(N_FRAMES):
        pos = [(-0.1 + 0.06 * m, 0.025) for m in range(k)] + [(0.0, 0.5)]
        n = len(pos)
        c = make_contacts([(m, -1) for m in range(k)], [0.5 * (m + 1) for m in range(k)])
        vel = np.zeros((n, 2))
        vel[-1] = (0.0, -1.0)
        snaps.append(make_snapshot(pos, [0.025] * n, time=0.1 * k, velocity=vel, contacts=c))
    return snaps


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    path = tmp_path_factory.mktemp("runs") / "tiny"
    cfg = tp.Config().replace(deposition={"n_discs": N_FRAMES, "drop_point": [0.0, 0.5]})
    writer = RunWriter(path, {"config": cfg.to_dict()})
    snaps = frames()
    for s in snaps:
        writer.add_frame(s)
    final = make_snapshot([(-0.1 + 0.06 * m, 0.025) for m in range(N_FRAMES)], [0.025] * N_FRAMES,
                          time=0.5, contacts=make_contacts([(m, -1) for m in range(N_FRAMES)], [1.0] * N_FRAMES))
    writer.finish(final, {"wall_time": 0.0})
    return tp.load_run(path)


def count_frames(path):
    if str(path).endswith(".gif"):
        return len(iio.imread(path, index=None))
    with iio2.get_reader(path, format="FFMPEG") as reader:
        return sum(1 for _ in reader)


@pytest.mark.parametrize("ext", [".mp4", ".gif"])
def test_movie_has_one_frame_per_snapshot(run, tmp_path, ext):
    out = write_movie(run, tmp_path / f"movie{ext}", fps=10, width=WIDTH, force_network=True)
    assert out == tmp_path / f"movie{ext}" and out.stat().st_size > 0
    assert count_frames(out) == N_FRAMES
    first = iio.imread(out, index=0) if ext == ".gif" else next(iter(iio2.get_reader(out, format="FFMPEG")))
    assert first.shape[:2] == (90, WIDTH)
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"movie{ext}"]  # no temporary left


def test_movie_from_a_list_of_snapshots(tmp_path):
    out = write_movie(frames(), tmp_path / "list.gif", width=WIDTH, colour_by="displacement")
    assert count_frames(out) == N_FRAMES


def test_camera_is_fixed_for_the_whole_run(run):
    view = View.for_run(run, WIDTH, camera="all")
    cam = view.camera
    # frames the drop point and the final pile
    for x, y in [(0.0, 0.5 + 0.025), *run.final.position]:
        assert cam.x0 < x < cam.x1 and cam.y0 < y < cam.y1
    assert view == View.for_run(run, WIDTH, camera="all")
    # a disc that has landed is drawn at the same pixels in every later frame
    col, row = (int(v[0]) for v in cam.to_pixels([(-0.1, 0.025)]))
    patches = [tp.render(s, view=view)[row - 2:row + 3, col - 2:col + 3] for s in run.snapshots[1:]]
    assert all(np.array_equal(patches[0], p) for p in patches[1:])
    floor_row = int(cam.to_pixels([(0.0, 0.0)])[1][0])
    rows = [tp.render(s, view=view)[floor_row + 2, 2] for s in run.snapshots]
    assert all(np.array_equal(rows[0], r) for r in rows)
    # the force scale comes from the final state (largest normal force 1.0 N), not per frame
    assert view.force_scale == 1.0
    assert view.n_order == N_FRAMES


def test_still_picks_the_nearest_frame(run, tmp_path):
    out = write_still(run, tmp_path / "still.png", time=0.12, width=WIDTH, frame="run")
    img = iio.imread(out)
    view = View.for_run(run, WIDTH)
    assert np.array_equal(img, tp.render(run.snapshots[1], view=view))
    assert not np.array_equal(img, tp.render(run.snapshots[2], view=view))
    final = iio.imread(write_still(run, tmp_path / "final.png", width=WIDTH, frame="run"))
    assert np.array_equal(final, tp.render(run.final, view=view))


def test_still_frames_the_pile_by_default(run, tmp_path):
    """The default still frames the final pile alone: the camera holds every disc of the
    final state but not the drop point, and keeps the movie's colour scales."""
    pile = View.for_pile(run, WIDTH)
    movie = View.for_run(run, WIDTH)
    f = run.final
    cam = pile.camera
    assert cam.x0 <= (f.position[:, 0] - f.radius).min() and cam.x1 >= (f.position[:, 0] + f.radius).max()
    assert cam.y1 >= (f.position[:, 1] + f.radius).max()
    assert cam.y1 - cam.y0 < movie.camera.y1 - movie.camera.y0  # tighter than the movie's
    assert (pile.n_order, pile.radius_range) == (movie.n_order, movie.radius_range)
    img = iio.imread(write_still(run, tmp_path / "pile.png", width=WIDTH))
    assert np.array_equal(img, tp.render(run.final, view=pile, previous=run.snapshots[-1]))


def test_progress_bar_on_stderr(run, tmp_path, capsys):
    write_movie(run, tmp_path / "p.gif", width=WIDTH, progress=True)
    err = capsys.readouterr().err
    assert f"{N_FRAMES}/{N_FRAMES} frames" in err


@pytest.mark.parametrize("kwargs, match", [
    ({"path": "movie.avi"}, r"extension \.avi; allowed: \.mp4, \.gif"),
    ({"path": "movie"}, r"extension \(none\)"),
    ({"colour_by": "rainbow"}, r"colour_by: must be one of 'order'"),
    ({"fps": 0}, r"fps"),
    ({"width": 8}, r"width"),
])
def test_bad_movie_arguments_leave_nothing(run, tmp_path, kwargs, match):
    kw = {"path": "movie.mp4", "width": WIDTH, **kwargs}
    kw["path"] = tmp_path / kw["path"]
    with pytest.raises(ValueError, match=match):
        write_movie(run, **kw)
    assert list(tmp_path.iterdir()) == []


def test_unwritable_path(run, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    with pytest.raises(MovieError, match="cannot write .*a_file"):
        write_movie(run, blocker / "movie.mp4", width=WIDTH)
    with pytest.raises(MovieError, match="still.jpg.*allowed: .png"):
        write_still(run, tmp_path / "still.jpg")


def test_failure_mid_movie_leaves_no_file(tmp_path):
    snaps = frames()
    broken = snaps[2]
    broken.radius = broken.radius[:1]  # inconsistent arrays: frame 2 fails after 0 and 1 are encoded
    with pytest.raises(ValueError, match="broadcast"):
        write_movie(snaps, tmp_path / "m.mp4", width=WIDTH)
    assert list(tmp_path.iterdir()) == []


def test_bad_runs(tmp_path):
    with pytest.raises(RunError, match="no such run directory"):
        tp.load_run(tmp_path / "missing")
    writer = RunWriter(tmp_path / "half", {"config": tp.Config().to_dict()})
    writer.add_frame(frames()[0])
    with pytest.raises(RunError, match="incomplete"):
        tp.load_run(tmp_path / "half")
    with pytest.raises(MovieError, match="not a path"):
        write_movie(str(tmp_path / "half"), tmp_path / "m.mp4")
    with pytest.raises(MovieError, match="no frames"):
        write_movie([], tmp_path / "m.mp4")
    assert not (tmp_path / "m.mp4").exists()
    assert issubclass(MovieError, ValueError)


# ---- cameras, events, runs side by side ----------------------------------------------------

from taichi_pile.viz.colours import EVENT_COLOURS, FIXED_COLOUR  # noqa: E402
from taichi_pile.viz.eventtrack import EventTrack  # noqa: E402
from taichi_pile.viz.scene import Scene  # noqa: E402

R = 0.01


def heap(n_base=24, n_rows=7):
    """Discs of radius R stacked in a heap on the floor (n_rows rows, a gentle slope as in a
    real pile), the centre column first."""
    pos = []
    for row in range(min(n_rows, n_base)):
        for i in range(n_base - row):
            pos.append(((i - (n_base - row - 1) / 2) * 2 * R, R + row * math.sqrt(3) * R))
    pos = np.array(pos)
    return pos[np.argsort(np.abs(pos[:, 0]) + 0.3 * pos[:, 1], kind="stable")]


def growing(pos, markers=(), n_frames=None, drop=(0.0, 1.0)):
    """One frame per disc: discs 0..k at their heap positions and disc k+1 falling at `drop`.
    Disc order is the last order except for `markers` (order 0), so order colouring shows them."""
    n = len(pos)
    order = np.full(n, n - 1)
    order[list(markers)] = 0
    snaps = []
    for k in range(n_frames or n):
        p = np.vstack([pos[:k], [drop]])
        c = make_contacts([(m, -1) for m in range(k)], [1.0] * k)
        snaps.append(make_snapshot(p, [R] * (k + 1), time=0.1 * k, contacts=c, order=order[:k + 1]))
    return snaps


def write_heap_run(path, pos, n_frames=None, drop=(0.0, 1.0)):
    cfg = tp.Config().replace(deposition={"n_discs": len(pos), "drop_point": list(drop),
                                          "diameters": {"distribution": "mono", "value": 2 * R}})
    writer = RunWriter(path, {"config": cfg.to_dict()})
    snaps = growing(pos, n_frames=n_frames, drop=drop)
    for s in snaps:
        writer.add_frame(s)
    final = make_snapshot(pos[:len(snaps)], [R] * len(snaps), time=snaps[-1].time + 0.1,
                          contacts=make_contacts([(m, -1) for m in range(len(snaps))], [1.0] * len(snaps)))
    writer.finish(final, {"wall_time": 0.0})
    return tp.load_run(path)


def disc_columns(img, rgb, tol=40):
    """Columns holding pixels within tol of the colour rgb."""
    near = np.abs(img.astype(float) - np.asarray(rgb, float)).max(axis=2) < tol
    return np.flatnonzero(near.any(axis=0)), near


def test_pile_camera_fills_the_frame_width(tmp_path):
    run = write_heap_run(tmp_path / "heap", heap())
    out = write_movie(run, tmp_path / "pile.mp4", width=320, colour_by="fixed")
    with iio2.get_reader(out, format="FFMPEG") as reader:
        last = [f for f in reader][-1]
    cols, near = disc_columns(last[last.shape[0] // 2:], FIXED_COLOUR)  # the pile: the lower half
    assert (cols.max() - cols.min() + 1) / last.shape[1] >= 0.8
    # the old framing (drop point 1 m up in view) leaves the same pile far smaller
    old = tp.render(run.final, view=View.for_run(run, 320, camera="all"), colour_by="fixed")
    cols_all, _ = disc_columns(old, FIXED_COLOUR)
    assert (cols_all.max() - cols_all.min() + 1) / old.shape[1] < 0.6
    # the inset shows the drop column: the falling disc of the first frame is drawn there
    view = View.for_run(run, 320)
    assert view.inset is not None
    first = tp.render(run.snapshots[0], view=view, colour_by="fixed")
    ins = view.inset
    box = first[ins.top:ins.top + ins.camera.height, ins.left:ins.left + ins.camera.width]
    assert disc_columns(box, FIXED_COLOUR)[0].size > 0
    assert disc_columns(first[ins.top + ins.camera.height + 2:], FIXED_COLOUR)[0].size == 0


def test_follow_grows_smoothly(tmp_path):
    pos = heap()
    left = int(np.argmin(np.where(np.arange(len(pos)) < 60, pos[:, 0] + 10 * pos[:, 1], np.inf)))
    snaps = growing(pos, markers=[left])
    scene = Scene.of(snaps, 320, camera="pile", follow=True)
    purple = colours.lut(colours.ORDER_LUT)[0]
    xs = []
    for t in scene.schedule()[left + 1:]:
        img = scene.frame(t, colour_by="order", overlays=False)
        _, near = disc_columns(img, purple, tol=12)
        ys, cs = np.nonzero(near)
        xs.append(cs.mean())
    steps = np.abs(np.diff(xs))
    assert steps.max() <= 3.0  # never more than a few pixels a frame
    assert xs[-1] - xs[0] > 10  # but the frame did grow: the marker (left) moved towards the centre


def test_event_highlight_lights_exactly_the_event_discs_in_exactly_its_frames():
    pos = heap(10, 4)
    n = len(pos)
    c = make_contacts([(m, -1) for m in range(n)], [1.0] * n)
    moved = np.arange(n - 3, n)  # drawn last, so nothing covers them
    series = []
    for k in range(10):
        p = pos.copy()
        shift = {6: 0.0, 7: 0.5, 8: 1.0}.get(k, 0.0 if k < 6 else 1.0)
        p[moved, 0] -= shift * R
        series.append(make_snapshot(p, [R] * n, time=0.1 * k, contacts=c))
    track = EventTrack.from_records(
        [{"kind": "surface_avalanche", "t_start": 0.6, "t_end": 0.8, "discs": moved.tolist()}], 0.0, 0.9)
    base = View.for_run(series, 320)
    lit = dataclasses.replace(base, events=track)
    colour = np.asarray(EVENT_COLOURS["surface_avalanche"])
    for k, s in enumerate(series):
        plain = tp.render(s, view=base, overlays=False, outline=False)
        shown = tp.render(s, view=lit, events=True, overlays=False, outline=False)
        # every disc's own colour is greyed, so that the lit ones show whatever the colours round them
        cam = base.camera
        x, y = cam.to_pixels(s.position)
        for i in range(n) if k < 6 else []:  # before the moved discs cover others
            own, now = plain[int(y[i]), int(x[i])].astype(int), shown[int(y[i]), int(x[i])].astype(int)
            assert np.ptp(now) <= 0.5 * np.ptp(own) + 2  # far less saturated than its own colour
        plain = tp.render(s, view=dataclasses.replace(lit, events=EventTrack.from_records([], 0.0, 0.9)),
                          events=True, overlays=False, outline=False)  # greyed, no event going on
        changed = np.abs(plain.astype(int) - shown).max(axis=2) > 0
        if k in (6, 7, 8):
            cam = base.camera
            x, y = cam.to_pixels(s.position)
            inside = np.zeros_like(changed)
            rows, cols = np.mgrid[:cam.height, :cam.width]
            for i in moved:
                inside |= np.hypot(cols + 0.5 - x[i], rows + 0.5 - y[i]) <= R * cam.scale + 1
            assert changed.any() and not (changed & ~inside).any()
            for i in moved:
                assert np.array_equal(shown[int(y[i]), int(x[i])], colour.round().astype(np.uint8))
        else:
            assert not changed.any()
    # the caption and the timeline are drawn over the frame
    with_text = tp.render(series[7], view=lit, events=True)
    assert not np.array_equal(with_text, tp.render(series[7], view=lit, events=True, overlays=False))


def test_the_event_timeline_has_a_time_axis_and_a_cursor_where_the_movie_is():
    from taichi_pile.viz.overlays import axis_ticks, draw_event_overlays

    assert axis_ticks(0.0, 60.92) == [0, 10, 20, 30, 40, 50, 60]
    track = EventTrack.from_records(
        [{"kind": "surface_avalanche", "t_start": 20.0, "t_end": 22.0, "discs": [0]}], 0.0, 60.0)
    H, W = 720, 1280
    fs = H // 36
    blank = np.full((H, W, 3), 250, np.uint8)
    xs = []
    for t in (15.0, 45.0):
        img = blank.copy()
        draw_event_overlays(img, t, track)
        dark = img.astype(int).max(axis=2) < 60
        strip_top = H - max(6, fs // 2 + 2) - 2
        # the cursor: the dark columns reaching from above the strip into it
        cols = np.flatnonzero(dark[strip_top - fs // 4] & dark[strip_top + 2])
        xs.append(cols.mean())
        # the axis: labels above the strip (0 s ... 60 s), read as dark text in 7 places
        band = dark[strip_top - 2 * fs:strip_top - fs // 3].any(axis=0)
        runs = np.count_nonzero(np.diff(band.astype(int)) == 1)
        assert runs >= 7
    x0, x1 = fs, W - fs
    assert xs[0] == pytest.approx(x0 + (x1 - x0) * 15 / 60, abs=2)
    assert xs[1] == pytest.approx(x0 + (x1 - x0) * 45 / 60, abs=2)


def test_side_by_side_holds_the_shorter_run(tmp_path):
    pos = heap(8)
    long_run = write_heap_run(tmp_path / "long", pos)
    short_run = write_heap_run(tmp_path / "short", pos, n_frames=10)
    scene = Scene.of([long_run, short_run], 320, 360)
    times = scene.schedule()
    assert len(times) == len(pos)  # the longer run's frames
    top, bottom = scene.panels
    assert (top.left, bottom.top) == (0, top.view.camera.height + 4) or bottom.left > 0
    assert top.view.camera.scale == pytest.approx(bottom.view.camera.scale)
    frames = [scene.frame(t, colour_by="fixed").copy() for t in times]
    sl = (slice(bottom.top, bottom.top + bottom.view.camera.height),
          slice(bottom.left, bottom.left + bottom.view.camera.width))
    short = [f[sl] for f in frames]
    assert all(np.array_equal(short[9], s) for s in short[10:])  # held at its last frame
    assert not np.array_equal(short[8], short[9])
    assert not np.array_equal(frames[10][:top.view.camera.height], frames[-1][:top.view.camera.height])
    out = write_movie([long_run, short_run], tmp_path / "both.gif", width=160)
    assert count_frames(out) == len(pos)
    still = iio.imread(write_still([long_run, short_run], tmp_path / "both.png", time=0.5, width=160))
    assert still.shape == (90, 160, 3)


def test_two_runs_are_left_and_right_unless_rows_are_asked(tmp_path):
    pos = heap(8)
    a, b = write_heap_run(tmp_path / "a", pos, n_frames=4), write_heap_run(tmp_path / "b", pos, n_frames=4)
    left, right = Scene.of([a, b], 1280, 720).panels  # the default for two runs: columns
    assert left.top == right.top == 0 and right.left == left.view.camera.width + 4
    assert left.view.camera.scale == pytest.approx(right.view.camera.scale)
    top, bottom = Scene.of([a, b], 1280, 720, layout="rows").panels
    assert top.left == bottom.left == 0 and bottom.top == top.view.camera.height + 4
    with pytest.raises(MovieError, match="layout"):
        Scene.of([a, b], 1280, 720, layout="diagonal")
    # the name of the movie says a layout that is not the default
    from taichi_pile.cli import build_parser, movie_name

    args = build_parser().parse_args(["movie", str(a.path), str(b.path), "--layout", "rows"])
    assert movie_name(args, a.config) == "a_vs_b_rows.mp4"


def test_slow_motion_holds_stored_frames(run, tmp_path):
    out = write_movie(run, tmp_path / "slow.gif", width=WIDTH, fps=10, t_from=0.1, t_to=0.3, speed=0.1)
    assert count_frames(out) == 21  # 0.2 s at 0.1x and 10 frames a second
    scene = Scene.of(run, WIDTH)
    assert [scene.panels[0].index_at(t) for t in scene.schedule(0.1, 0.3, 0.1, 10)[::5]] == [1, 1, 2, 2, 3]


def test_under_lit_events_the_colour_bar_shows_the_greyed_colours_the_discs_have():
    """events=True over drop-order colours greys every disc; the bar beside them must show
    those greyed colours (its ramp read pixel by pixel), not the full ones, and a disc of the
    lowest order has the colour of the bar's bottom."""
    from taichi_pile.viz.overlays import colour_bar_ramp

    pos = heap(10, 4)
    n = len(pos)
    snap = make_snapshot(pos, [R] * n, time=0.5, order=np.arange(n))
    track = EventTrack.from_records(
        [{"kind": "surface_avalanche", "t_start": 0.4, "t_end": 0.6, "discs": [n - 1]}], 0.0, 1.0)
    base = View.for_run([snap], 640, 360)
    lit = dataclasses.replace(base, events=track)
    x0, y0, x1, y1 = colour_bar_ramp(360, 640)
    column = slice(x0 + 1, x1 - 1)  # inside the bar's frame
    table = colours.lut(colours.ORDER_LUT)
    full = table[np.linspace(255, 0, y1 - y0).astype(int)]
    grey = colours.greyed(table)[np.linspace(255, 0, y1 - y0).astype(int)]
    assert np.abs(full - grey).max() > 60  # the two ramps are far apart: the test can tell them
    shown = tp.render(snap, view=lit, events=True, outline=False).astype(float)
    plain = tp.render(snap, view=base, outline=False).astype(float)
    for img, ramp in ((shown, grey), (plain, full)):
        bar = img[y0:y1, column]
        assert np.abs(bar - ramp[:, None, :]).max() <= 1.0
    cam = base.camera
    x, y = cam.to_pixels(snap.position[:1])
    assert np.abs(shown[int(y[0]), int(x[0])] - shown[y1 - 1, x0 + 2]).max() <= 1.0  # disc 0 = the bar's bottom
    # the event's own colour is not greyed, and colour_by="event" keeps its legend's full colours
    xe, ye = cam.to_pixels(snap.position[n - 1:])
    assert np.abs(shown[int(ye[0]), int(xe[0])] - EVENT_COLOURS["surface_avalanche"]).max() <= 1.0
    event_mode = tp.render(snap, view=lit, colour_by="event", outline=False)
    assert np.abs(event_mode.astype(float) - EVENT_COLOURS["crater"]).max(axis=2).min() <= 1.0


def test_the_movie_timeline_and_the_report_figures_draw_each_event_kind_in_one_colour():
    """One event of every kind: the colour of its mark on the movie's timeline strip (pixels)
    is the colour of its kind in the report's event timeline and size figures."""
    from taichi_pile.analysis import COUNTED_KINDS, EVENT_KINDS
    from taichi_pile.viz.figures import new_axes, plot_event_sizes, plot_event_timeline
    from taichi_pile.viz.overlays import draw_event_overlays

    records = [{"kind": k, "t_start": 10.0 * m + 2, "t_end": 10.0 * m + 6, "discs": [0, 1], "size": 2}
               for m, k in enumerate(EVENT_KINDS)]
    track = EventTrack.from_records(records, 0.0, 60.0)
    H, W = 720, 1280
    img = np.full((H, W, 3), 250, np.uint8)
    draw_event_overlays(img, 59.0, track)  # the cursor far from every event
    fs = H // 36
    h = max(6, fs // 2 + 2)
    row, x0, x1 = H - h - 2 + h // 2, fs, W - fs
    movie = {}
    for e in records:
        x = int(round(x0 + (x1 - x0) * 0.5 * (e["t_start"] + e["t_end"]) / 60.0))
        movie[e["kind"]] = tuple(int(v) for v in img[row, x])
    ax = new_axes()
    plot_event_timeline(records, ax)
    timeline = {c.get_label().split(" (")[0]: c.get_facecolor()[0][:3] for c in ax.collections}
    ax = new_axes()
    plot_event_sizes(records, ax)
    sizes = {ln.get_label().split(" (")[0].replace(" ", "_"): to_rgb(ln.get_color()) for ln in ax.get_lines()}
    assert set(timeline) == set(sizes) == set(EVENT_KINDS)
    for kind in COUNTED_KINDS:
        for figure in (timeline, sizes):
            assert tuple(int(round(255 * v)) for v in figure[kind]) == movie[kind], kind
    assert len({movie[k] for k in COUNTED_KINDS}) == len(COUNTED_KINDS)  # one colour a kind
    # "other" is not lit in a movie: the strip shows its own background there; the figures
    # draw it in a colour of its own
    assert movie["other"] == (225, 225, 220)
    assert tuple(int(round(255 * v)) for v in timeline["other"]) not in set(movie.values())


def to_rgb(colour):
    from matplotlib.colors import to_rgb as rgb

    return rgb(colour)
