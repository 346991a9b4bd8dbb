"""A movie rendered by two processes (viz/movie_frames.py) is the movie of one: the same
RGB arrays before encoding, frame by frame, in order, also across the blocks where the two
processes meet (a frame's displacement colours need the frame before), side by side too."""

import imageio.v2 as iio2
import imageio.v3 as iio
import numpy as np
import pytest

import taichi_pile as tp
from taichi_pile.io.rundir import RunWriter
from taichi_pile.viz.movie import MovieError, write_movie
from taichi_pile.viz.movie_frames import BLOCK, movie_frames
from taichi_pile.viz.scene import Scene
from test_render import make_contacts, make_snapshot

N_FRAMES = 5 * BLOCK + 3  # blocks 0..5, the last one short
WIDTH = 160


def falling(k: int, shift: float = 0.0):
    """Frame k: discs landed in a row on the floor, one falling and one sliding."""
    landed = min(k // 4, 8)
    pos = [(-0.2 + 0.05 * m + shift, 0.025) for m in range(landed)]
    pos += [(0.0, 0.5 - 0.01 * (k % 4)), (-0.3 + 0.01 * k, 0.025)]
    n = len(pos)
    vel = np.zeros((n, 2))
    vel[-2], vel[-1] = (0.0, -1.0), (0.1, 0.0)
    c = make_contacts([(m, -1) for m in range(landed)] + [(n - 1, -1)], [0.5 + 0.1 * m for m in range(landed + 1)])
    return make_snapshot(pos, [0.025] * n, time=0.05 * k, velocity=vel, contacts=c)


def write_run(path, shift=0.0, n_frames=N_FRAMES) -> tp.Run:
    cfg = tp.Config().replace(deposition={"n_discs": 10, "drop_point": [0.0, 0.5]})
    with RunWriter(path, {"config": cfg.to_dict()}) as writer:
        for k in range(n_frames):
            writer.add_frame(falling(k, shift))
        writer.finish(falling(n_frames - 1, shift), {"wall_time": 0.0})
    return tp.load_run(path)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    return write_run(root / "a"), write_run(root / "b", shift=0.02, n_frames=N_FRAMES - 10)


def rendered(source, n_processes, take_over=True, **kw):
    scene = Scene.of(source, WIDTH)
    times = scene.schedule()
    kw = dict(dict(colour_by="displacement", force_network=True, force_colour=False, events=False), **kw)
    return [img.copy() for img in movie_frames(scene, times, kw, n_processes, take_over=take_over)]


@pytest.mark.parametrize("take_over", [False, True])
def test_two_processes_render_the_frames_of_one(runs, take_over):
    one = rendered(runs[0], 1)
    two = rendered(runs[0], 2, take_over=take_over)  # False: the helper renders every odd block
    assert len(one) == len(two) == N_FRAMES
    for k, (a, b) in enumerate(zip(one, two)):
        assert a.dtype == b.dtype == np.uint8 and np.array_equal(a, b), f"frame {k}"
    # the frames differ from one another: a frame out of order would show
    assert not any(np.array_equal(one[k], one[k + 1]) for k in range(N_FRAMES - 1))


def test_two_processes_side_by_side(runs):
    one = rendered(list(runs), 1, colour_by="order")
    two = rendered(list(runs), 2, take_over=False, colour_by="order")
    assert len(one) == len(two) == N_FRAMES
    assert all(np.array_equal(a, b) for a, b in zip(one, two))


@pytest.mark.parametrize("ext", [".mp4", ".gif"])
def test_the_movie_of_two_processes_is_the_movie_of_one(runs, tmp_path, ext):
    paths = [write_movie(runs[0], tmp_path / f"m{n}{ext}", width=WIDTH, colour_by="displacement", processes=n)
             for n in (1, 2)]
    if ext == ".gif":
        decoded = [iio.imread(p, index=None) for p in paths]
    else:
        decoded = []
        for p in paths:
            with iio2.get_reader(p, format="FFMPEG") as reader:
                decoded.append(np.stack([np.asarray(f) for f in reader]))
    assert decoded[0].shape[0] == N_FRAMES and np.array_equal(decoded[0], decoded[1])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in paths)  # no temporary left


@pytest.mark.parametrize("value", [0, 3, True, "2"])
def test_processes_must_be_one_or_two(runs, tmp_path, value):
    with pytest.raises(MovieError, match="processes: must be 1 or 2"):
        write_movie(runs[0], tmp_path / "m.mp4", width=WIDTH, processes=value)
    assert not list(tmp_path.iterdir())
