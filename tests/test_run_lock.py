"""One writer per run directory (io/lock.py): two runs racing for one directory, an --overwrite
or a --resume of a live run, and a lock left behind by a process that died."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import taichi_pile as tp
from conftest import config
from taichi_pile.cli import main
from taichi_pile.io import lock

ROOT = Path(__file__).resolve().parent.parent
# a run of some seconds: long enough to be live while the other writers try
SETS = ["deposition.n_discs=10", "deposition.drop_point=[0,0.6]", "deposition.jitter=0.005",
        "output.movie=false"]
TINY = config(deposition={"n_discs": 2, "drop_point": [0.0, 0.2], "interval": 0.02, "final_settle_max": 0.1},
              output={"snapshot_every": 0.05, "movie": False})


def _cli(*argv, cwd):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "taichi_pile.cli", *argv], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _one_error_line(err: str) -> str:
    """The one error line of a command's stderr (its progress lines aside), and no traceback."""
    assert "Traceback" not in err, err
    lines = [line for line in err.strip().splitlines() if line.startswith("taichi-pile: error:")]
    assert len(lines) == 1, err
    return lines[0]


def test_two_runs_racing_for_one_directory_one_is_refused_naming_the_other(tmp_path, capsys):
    out = tmp_path / "X"
    a = _cli("run", "--out", str(out), "--quiet", "--set", *SETS, "seed=1", cwd=tmp_path)
    b = _cli("run", "--out", str(out), "--quiet", "--set", *SETS, "seed=2", cwd=tmp_path)
    procs = {a.pid: a, b.pid: b}
    try:
        deadline = time.monotonic() + 120
        while a.poll() is None and b.poll() is None:  # the loser ends first, refused
            assert time.monotonic() < deadline
            time.sleep(0.05)
        loser = a if a.poll() is not None else b
        winner = b if loser is a else a
        _, err = loser.communicate()
        assert loser.returncode == 2, err
        line = _one_error_line(err)
        assert str(out) in line and f"process {winner.pid}" in line, line
        assert winner.poll() is None, "the run that holds the directory is still going"
        while not (out / "manifest.json").exists():
            assert winner.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        # while it runs, neither --overwrite nor --resume may touch the directory
        capsys.readouterr()
        assert main(["run", "--out", str(out), "--overwrite", "--quiet", "--set", *SETS]) == 2
        line = _one_error_line(capsys.readouterr().err)
        assert f"process {winner.pid}" in line and "overwrite" in line
        assert (out / "manifest.json").exists()
        assert main(["run", "--resume", str(out), "--quiet", "--no-movie"]) == 2
        assert f"process {winner.pid}" in _one_error_line(capsys.readouterr().err)
        assert main(["analyze", str(out)]) == 2  # incomplete, and it would write into the run
        _, err = winner.communicate(timeout=120)
        assert winner.returncode == 0, err
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.kill()
                p.wait()
    run = tp.load_run(out)
    assert run.complete and run.config.seed == winner_seed(winner, a)
    assert not (out / lock.LOCK_FILE).exists()  # let go at the end


def winner_seed(winner, a) -> int:
    return 1 if winner is a else 2


def test_a_stale_lock_of_a_dead_process_is_taken_over(tmp_path):
    out = tmp_path / "stale"
    out.mkdir()
    dead = subprocess.Popen(["true"])
    dead.wait()
    (out / lock.LOCK_FILE).write_text(f"{dead.pid}\n")  # left by a process long gone
    run = tp.deposit(TINY, out=out, progress=False)
    assert run.complete and not (out / lock.LOCK_FILE).exists()


def test_the_lock_of_a_killed_holder_is_taken_over(tmp_path):
    """SIGKILL leaves the file behind; the kernel has dropped the lock with the process."""
    out = tmp_path / "killed"
    out.mkdir()
    holder = subprocess.Popen([sys.executable, "-c",
                               "import sys, time; from taichi_pile.io import lock; "
                               "lock.acquire(sys.argv[1]); print('held', flush=True); time.sleep(600)",
                               str(out)], env=dict(os.environ, PYTHONPATH=str(ROOT), ENABLE_TAICHI_HEADER_PRINT="false"),
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(tp.RunError, match=rf"{out}: in use by process {holder.pid}"):
            tp.deposit(TINY, out=out, progress=False)
        assert not (out / "manifest.json").exists()  # refused before anything was written
        holder.send_signal(signal.SIGKILL)
        holder.wait()
        assert lock.holder(out) == holder.pid  # the file is still there, its lock is not
        run = tp.deposit(TINY, out=out, progress=False)
        assert run.complete
    finally:
        if holder.poll() is None:
            holder.kill()
            holder.wait()


def test_the_lock_is_reentrant_and_exclusive_between_processes(tmp_path):
    lock.acquire(tmp_path)
    try:
        lock.acquire(tmp_path)  # the same process again (the CLI, then the run it starts)
        lock.release(tmp_path)
        assert lock.held(tmp_path) and lock.holder(tmp_path) == os.getpid()
        probe = subprocess.run([sys.executable, "-c", "import sys; from taichi_pile.io import lock; "
                                "lock.acquire(sys.argv[1])", str(tmp_path)],
                               env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True, text=True)
        assert probe.returncode != 0 and f"in use by process {os.getpid()}" in probe.stderr
    finally:
        lock.release(tmp_path)
    assert not lock.held(tmp_path) and not (tmp_path / lock.LOCK_FILE).exists()


def test_overwrite_of_a_finished_run_replaces_it_under_the_lock(tmp_path, capsys):
    out = tmp_path / "again"
    tp.deposit(TINY, out=out, progress=False)
    (out / "analysis.json").write_text("{}")  # a file of the old run's, removed with it
    sets = ["deposition.n_discs=2", "deposition.drop_point=[0,0.2]", "deposition.interval=0.02",
            "deposition.final_settle_max=0.1", "output.snapshot_every=0.05", "output.movie=false", "seed=7"]
    assert main(["run", "--out", str(out), "--overwrite", "--quiet", "--set", *sets]) == 0
    run = tp.load_run(out)
    assert run.complete and run.config.seed == 7 and not (out / "analysis.json").exists()
    assert not (out / lock.LOCK_FILE).exists()
