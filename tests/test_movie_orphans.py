"""A `taichi-pile movie` killed with SIGKILL takes its second rendering process with it (the
helper polls its parent), and the hidden partial movie it leaves is removed at the next start."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import taichi_pile as tp
from taichi_pile.io.atomic import remove_stale_partials, temporary_next_to
from taichi_pile.io.rundir import RunWriter

ROOT = Path(__file__).resolve().parent.parent


def _synthetic_run(path: Path, n_frames: int = 400) -> Path:
    """A run directory of discs falling in a row, written without the engine (fast)."""
    n = 5
    with RunWriter(path, {"config": tp.Config().to_dict()}) as writer:
        for k in range(n_frames):
            t = 0.01 * k
            pos = np.column_stack([np.linspace(-0.1, 0.1, n), np.full(n, max(0.01, 0.5 - 0.3 * t * t))])
            snap = tp.Snapshot(t, pos, np.zeros((n, 2)), np.zeros(n), np.zeros(n), np.full(n, 0.01),
                               np.full(n, 1e-3), np.arange(n), np.zeros((n, 2)), step=1000 * k)
            writer.add_frame(snap)
        writer.finish(snap, {"n_discs": n})
    return path


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(d.name))
    return out


def _cmdline(pid: int) -> str:
    try:
        return (Path("/proc") / str(pid) / "cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _state(pid: int) -> str:
    """The process's state letter from /proc (S: sleeping, Z: ended, not reaped); "" if gone.
    (/proc/PID/stat is on every Linux kernel and sandbox; /proc/PID/wchan is not.)"""
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return ""


def _alive(pid: int) -> bool:
    return _state(pid) not in ("", "Z")


def test_a_killed_movie_takes_its_helper_along_and_its_partial_file_goes_next_time(tmp_path):
    run = _synthetic_run(tmp_path / "fall", n_frames=1200)  # long enough that neither renderer ends
    movie = tmp_path / "movies" / "fall.mp4"
    env = dict(os.environ, PYTHONPATH=str(ROOT), ENABLE_TAICHI_HEADER_PRINT="false")
    parent = subprocess.Popen([sys.executable, "-m", "taichi_pile.cli", "movie", str(run), "--out", str(movie),
                               "--width", "320"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    helper = None
    try:
        deadline = time.monotonic() + 120
        while helper is None:
            assert parent.poll() is None and time.monotonic() < deadline, "no second renderer started"
            helpers = [c for c in _children(parent.pid) if "multiprocessing" in _cmdline(c)
                       and "resource_tracker" not in _cmdline(c)]
            helper = helpers[0] if helpers else None
            time.sleep(0.05)
        while not list(movie.parent.glob(".fall.*.part.mp4")):
            assert time.monotonic() < deadline
            time.sleep(0.05)
        time.sleep(4.0)  # the helper has started (it reads its start from a pipe) and renders
        assert parent.poll() is None, "the movie ended before it could be killed"
        # the parent stopped, the helper fills its free slots and waits for one (as when the
        # parent is slow): killed then, nothing the helper waits on ever comes
        parent.send_signal(signal.SIGSTOP)
        time.sleep(3.0)
        assert _state(helper) == "S", "the second renderer is not waiting for a slot"
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        _wait_for_end(helper, 10, "the second renderer outlived its parent")
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        if helper is not None and _alive(helper):
            os.kill(helper, signal.SIGKILL)
    left = list(movie.parent.glob(".fall.*.part.mp4"))
    assert left and not movie.exists()  # what the killed movie leaves behind
    assert tp.write_movie(tp.load_run(run), movie, width=64, processes=1) == movie
    assert not list(movie.parent.glob(".fall.*.part.mp4")) and movie.exists()


def test_a_live_writers_partial_file_is_kept(tmp_path):
    target = tmp_path / "m.mp4"
    mine = temporary_next_to(target, OSError)  # this process is alive
    dead = subprocess.Popen(["true"])
    dead.wait()
    stale = tmp_path / f".m.{dead.pid}.abcd1234.part.mp4"
    stale.write_bytes(b"half a movie")
    other = tmp_path / ".m.v2.abcd1234.part.mp4"  # not a partial of m.mp4's
    other.write_bytes(b"")
    assert remove_stale_partials(target) == [stale]
    assert mine.exists() and other.exists() and str(os.getpid()) in mine.name


def test_a_helper_ends_when_its_parent_is_killed():
    """processes.start(..., end_with_parent=True): a helper that sleeps (waits) for ever."""
    script = ("import time; from taichi_pile import processes; "
              "p = processes.start(time.sleep, (600,), 'sleeper', end_with_parent=True); "
              "print(p.pid, flush=True); time.sleep(600)")
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True,
                              env=dict(os.environ, PYTHONPATH=str(ROOT), ENABLE_TAICHI_HEADER_PRINT="false"))
    helper = int(parent.stdout.readline())
    try:
        assert _alive(helper)
        parent.kill()
        parent.wait()
        _wait_for_end(helper, 5, "the helper outlived its parent")
    finally:
        if _alive(helper):
            os.kill(helper, signal.SIGKILL)


def _wait_for_end(pid: int, seconds: float, failure: str) -> None:
    """Wait up to `seconds` for process pid to end; fail with `failure` if it does not."""
    deadline = time.monotonic() + seconds
    while _alive(pid):
        assert time.monotonic() < deadline, failure
        time.sleep(0.1)
