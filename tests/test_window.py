"""The live window (viz/window.py) under a virtual X server (Debian's xvfb, which the test
command installs): its picture is the renderer's frame, pixel for pixel, for `taichi-pile
view RUN` (the still of that frame) and for a run shown as it steps (the last frame of the
movie drawn with camera="grow"); the controls (step, scrub, play, a click on a disc) do what
the keys say."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import taichi_pile as tp
from taichi_pile.viz import window
from taichi_pile.viz.movie import write_still

from conftest import config, small_deposition

ROOT = Path(__file__).resolve().parent.parent
# the largest difference allowed between the window's picture and the renderer's frame (8-bit
# levels): they are the same array, so none is expected; a display's colour handling may round
TOLERANCE = 2


@pytest.fixture(scope="module")
def display():
    """A virtual X server of this module's own (Xvfb must be installed: it is not skipped)."""
    xvfb = shutil.which("Xvfb")
    assert xvfb, "Xvfb is missing: apt-get install xvfb (the README's test command installs it)"
    r, w = os.pipe()
    server = subprocess.Popen([xvfb, "-displayfd", str(w), "-screen", "0", "1600x1200x24", "-nolisten", "tcp"],
                              pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    with os.fdopen(r) as f:
        number = f.readline().strip()
    assert number, "Xvfb did not start"
    yield f":{number}"
    server.terminate()
    server.wait(10)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return small_deposition(tmp_path_factory.mktemp("window") / "run", 12, 0.4)


def _png(path) -> np.ndarray:
    import imageio.v3 as iio

    return iio.imread(path)[..., :3].astype(int)


def _same_picture(shot: np.ndarray, frame: np.ndarray) -> None:
    h, w = frame.shape[:2]
    assert shot.shape == (h + window.BAND, w, 3)
    diff = np.abs(shot[:h] - frame)
    assert diff.max() <= TOLERANCE, f"{np.count_nonzero(diff.max(axis=2) > TOLERANCE)} pixels differ"
    band = shot[h:]
    assert np.any(np.all(band == window.CURSOR_COLOUR, axis=2))  # the timeline's cursor is drawn


def test_view_shows_the_still_of_the_frame(run, display, tmp_path):
    t = float(run.snapshots.times[len(run.snapshots) // 2])
    shot = tmp_path / "window.png"
    env = dict(os.environ, DISPLAY=display, PYTHONPATH=str(ROOT), ENABLE_TAICHI_HEADER_PRINT="false")
    p = subprocess.run([sys.executable, "-m", "taichi_pile.cli", "view", str(run.path), "--time", str(t),
                        "--screenshot", str(shot), "--width", "640"], env=env, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    still = write_still(run, tmp_path / "still.png", time=t, frame="run", width=640)
    _same_picture(_png(shot), _png(still))


def test_run_show_window_shows_the_last_frame(display, tmp_path, monkeypatch):
    """deposit(show=PNG): the window follows the run and, once it is complete, its image is
    the last frame as the movie drawn with camera="grow" shows it."""
    from taichi_pile.viz.scene import Scene

    monkeypatch.setenv("DISPLAY", display)
    cfg = config(deposition={"n_discs": 8, "drop_point": [0.0, 0.3], "interval": 0.04,
                             "jitter": 0.02, "diameters": {"min": 0.02, "max": 0.04}},
                 output={"snapshot_every": 0.02, "movie": False})
    shot = tmp_path / "live.png"
    run = tp.deposit(cfg, out=tmp_path / "run", progress=False, show=shot)
    scene = Scene.of(run, 960, camera="grow")
    frame = None
    for t in scene.schedule():
        frame = scene.frame(float(t), colour_by=cfg.output.colour_by)
    _same_picture(_png(shot), frame.astype(int))


def test_the_controls(run):
    files = [str(run.path / e["file"]) for e in run.manifest["frames"]]
    from taichi_pile.viz.camera import View

    player = window.Player(files, view=View.for_run(run, 640), width=640)
    assert player.index == 0 and not player.playing
    player.toggle()
    player.advance()
    assert player.playing and player.index == 1
    player.step(1)
    assert not player.playing and player.index == 2
    player.step(-10)
    assert player.index == 0
    player.seek_fraction(1.0)
    assert player.index == len(files) - 1
    player.seek_fraction(0.5)
    assert player.index == round(0.5 * (len(files) - 1))
    # a click on a disc's centre picks it and names its speed and contacts
    player.seek_fraction(1.0)
    snap = player.snapshot(player.index)
    k = int(np.argmax(snap.radius))
    px, py = player.view.camera.to_pixels(snap.position[k])
    assert player.pick(float(px[0]), float(py[0])) == k
    mine = (snap.contacts.i == k) | (snap.contacts.j == k)
    text = player.picked_text()
    assert text.startswith(f"disc {k}: speed ") and f"{int(mine.sum())} contacts" in text
    assert player.pick(1.0, 1.0) is None  # the sky: no disc
    # a running run's window follows its newest frame while playing, and stays when paused
    live = window.Player(files[:3], view=player.view, width=640, live=True)
    assert live.index == 2 and live.playing
    live.add(files[3])
    assert live.index == 3
    live.toggle()
    live.add(files[4])
    assert live.index == 3 and "frame 4/5" in live.status_text()


def test_without_a_display_the_window_is_one_line_of_error(run, tmp_path, monkeypatch, capsys):
    from taichi_pile.cli import main

    monkeypatch.delenv("DISPLAY", raising=False)
    assert main(["view", str(run.path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "DISPLAY is not set" in err[0] and "xvfb-run" in err[0]
    from taichi_pile.viz.camera import MovieError

    with pytest.raises(MovieError, match="DISPLAY"):
        tp.deposit(config(deposition={"n_discs": 2}), out=tmp_path / "shown", progress=False, show=True)
    assert not (tmp_path / "shown").exists()  # refused before anything was written
