"""The movie drawn while the run steps (viz/live_movie.py, deposit(movie=...)): the same file,
byte for byte, as write_movie(run, camera="grow") draws from the finished run; a failed or
interrupted run leaves neither a movie nor a partial file nor a helper process; a resumed run's
movie is the complete run's."""

import multiprocessing
import signal

import pytest

import taichi_pile as tp
from taichi_pile.experiments import deposition
from taichi_pile.viz import live_movie
from taichi_pile.viz.movie import write_movie

from conftest import config


def _cfg(n_discs=12):
    return config(deposition={"n_discs": n_discs, "drop_point": [0.0, 0.4], "interval": 0.04,
                              "jitter": 0.02, "diameters": {"min": 0.02, "max": 0.04}},
                  output={"snapshot_every": 0.02})


@pytest.fixture
def live_used(monkeypatch):
    """The helper process is used whatever this machine's CPUs (one CPU draws it afterwards)."""
    monkeypatch.setattr(deposition, "background_frames", lambda: True)
    started = []
    real = live_movie.LiveMovie.__init__

    def spy(self, *a, **kw):
        started.append(self)
        real(self, *a, **kw)

    monkeypatch.setattr(live_movie.LiveMovie, "__init__", spy)
    return started


def _left_in(folder):
    return sorted(p.name for p in folder.iterdir())


def test_live_movie_is_the_one_drawn_afterwards(tmp_path, live_used):
    movie = tmp_path / "movies" / "live.mp4"
    run = tp.deposit(_cfg(), out=tmp_path / "run", progress=False, movie=movie)
    assert len(live_used) == 1  # drawn by the helper as the frames were written
    assert run.movie == movie and movie.stat().st_size > 0
    assert run.movie_after_s >= 0
    assert _left_in(movie.parent) == ["live.mp4"]  # no partial file beside it
    after = write_movie(run, tmp_path / "after.mp4", camera="grow", fps=run.config.output.fps)
    assert movie.read_bytes() == after.read_bytes()
    assert not multiprocessing.active_children()


def test_grow_camera_widens_with_the_pile():
    """camera="grow" frames the frames so far: a row of discs on the floor that grows frame by
    frame is framed wider each frame (never tighter), its ends inside the frame; a disc in
    flight high above does not stretch it."""
    import numpy as np

    from taichi_pile.viz.camera import GrowCamera, View

    cfg = _cfg()
    view = View.for_config(cfg, 320)
    grow = GrowCamera(view, cfg)
    r, scales = 0.015, []
    for k in range(1, 40, 4):
        x = np.arange(-k, k + 1) * 2 * r
        pos = np.column_stack([np.append(x, 0.0), np.append(np.full(len(x), r), 3.0)])
        n = len(pos)
        snap = tp.Snapshot(0.1 * k, pos, np.zeros((n, 2)), np.zeros(n), np.zeros(n), np.full(n, r),
                           np.full(n, 1e-3), np.arange(n), np.zeros((n, 2)), step=k)
        cam = grow.view_for(snap).camera
        assert cam.x0 < x[0] - r and cam.x1 > x[-1] + r
        assert cam.y1 < 2.0  # the disc in flight is left out (it enters from the top edge)
        scales.append(cam.scale)
    assert all(b < a for a, b in zip(scales[3:], scales[4:]))  # wider as the row outgrows the least box
    assert all(b <= a for a, b in zip(scales, scales[1:]))  # and never tighter again


def test_interrupted_run_leaves_no_movie(tmp_path, live_used, monkeypatch):
    real = deposition._Deposition._progress

    def interrupt(self, wall):
        real(self, wall)
        if self.sim.time > 0.2:
            raise KeyboardInterrupt

    monkeypatch.setattr(deposition._Deposition, "_progress", interrupt)
    movies = tmp_path / "movies"
    with pytest.raises(KeyboardInterrupt):
        tp.deposit(_cfg(), out=tmp_path / "run", progress=False, movie=movies / "cut.mp4")
    assert live_used
    assert _left_in(movies) == []
    assert not multiprocessing.active_children()


def test_resumed_run_draws_the_whole_movie(tmp_path, live_used, monkeypatch):
    """A run stopped by SIGINT (checkpoint, then KeyboardInterrupt) and resumed with a movie:
    the movie holds every frame from the first, as drawn afterwards from the complete run."""
    real = deposition._Deposition._progress

    def signal_once(self, wall):
        real(self, wall)
        if self.sim.time > 0.2 and not getattr(deposition, "_signalled", False):
            deposition._signalled = True
            self.interrupted = signal.SIGINT

    monkeypatch.setattr(deposition._Deposition, "_progress", signal_once)
    monkeypatch.setattr(deposition, "_signalled", False, raising=False)
    out, movie = tmp_path / "run", tmp_path / "movies" / "resumed.mp4"
    with pytest.raises(KeyboardInterrupt):
        tp.deposit(_cfg(), out=out, progress=False, movie=movie)
    assert not movie.exists() and _left_in(movie.parent) == []
    run = tp.deposit(None, out=out, progress=False, resume=True, movie=movie)
    assert len(live_used) == 2
    after = write_movie(run, tmp_path / "after.mp4", camera="grow", fps=run.config.output.fps)
    assert movie.read_bytes() == after.read_bytes()
    assert not multiprocessing.active_children()
