"""Movies and stills from a tiny synthetic run directory (no simulation engine needed)."""

import imageio.v2 as iio2
import imageio.v3 as iio
import numpy as np
import pytest

import taichi_pile as tp
from taichi_pile.viz.movie import MovieError, write_movie, write_still
from taichi_pile.viz.camera import View
from taichi_pile.io.rundir import RunError, RunWriter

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
