"""Small CLI cases of the issue 'Nothing mixed, nothing lost': each is one line naming the key
or file and exit status 2 (or, for Ctrl-C, the right words), on run directories written
without the engine (fast)."""

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import taichi_pile as tp
from taichi_pile.cli import main
from taichi_pile.engine import checkpoint
from taichi_pile.io.rundir import RunWriter

ROOT = Path(__file__).resolve().parent.parent


def _run(path: Path, n_frames: int = 6, positions=None) -> Path:
    """A complete run directory of five discs on the floor (or at `positions` at the end)."""
    n = 5
    with RunWriter(path, {"config": tp.Config().to_dict()}) as writer:
        for k in range(n_frames):
            pos = np.column_stack([np.linspace(-0.04, 0.04, n), np.full(n, 0.01)])
            if positions is not None and k == n_frames - 1:
                pos = np.asarray(positions, float)
            snap = tp.Snapshot(0.1 * k, pos, np.zeros((n, 2)), np.zeros(n), np.zeros(n), np.full(n, 0.01),
                               np.full(n, 1e-3), np.arange(n), np.zeros((n, 2)), step=10000 * k)
            writer.add_frame(snap)
        writer.finish(snap, {"n_discs": n})
    return path


def _error_line(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.startswith("taichi-pile: error:")]
    assert len(lines) == 1, err
    return lines[0]


def test_movie_fps_0_is_refused(tmp_path, capsys):
    run = _run(tmp_path / "r")
    assert main(["movie", str(run), "--fps", "0", "--out", str(tmp_path / "m.mp4")]) == 2
    assert "fps: must be a number >= 0.001; got 0" in _error_line(capsys)
    assert not list(tmp_path.glob("*m*.mp4"))


def test_still_at_a_time_past_the_run_is_refused_naming_its_last_time(tmp_path, capsys):
    run = _run(tmp_path / "r")
    assert main(["still", str(run), "--time", "1e9", "--out", str(tmp_path / "s.png")]) == 2
    line = _error_line(capsys)
    assert "time: 1e+09 s" in line and "last time 0.5 s" in line
    assert main(["still", str(run), "--time", "0.52", "--out", str(tmp_path / "s.png"), "--width", "64"]) == 0


@pytest.mark.parametrize("frames, words", [("100:200", "no frame of"), ("abc", "must be 'all', 'final' or 'T0:T1'")])
def test_export_frames_out_of_range_or_malformed_is_one_line(tmp_path, capsys, frames, words):
    run = _run(tmp_path / "r")
    assert main(["export", str(run), "--format", "xyz", "--frames", frames, "--out", str(tmp_path / "e.xyz")]) == 2
    line = _error_line(capsys)
    assert line.startswith("taichi-pile: error: frames:") and words in line
    assert not (tmp_path / "e.xyz").exists()


def test_analyze_and_report_on_a_run_directory_that_cannot_be_written(tmp_path, capsys):
    run = _run(tmp_path / "r")
    # root ignores permissions: make the directory immutable where chattr works, else read-only
    immutable = os.geteuid() == 0 and subprocess.run(["chattr", "+i", str(run)], capture_output=True).returncode == 0
    if not immutable:
        run.chmod(0o555)
    try:
        for command in ("analyze", "report"):
            assert main([command, str(run)]) == 2
            line = _error_line(capsys)
            assert f"{run}: cannot write into the run directory" in line, line
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(run)], check=True)
        run.chmod(0o755)
    assert not (run / "analysis.json").exists()


def test_analyze_refuses_an_exploded_run_with_its_reason(tmp_path, capsys):
    """The discs fell through the floor to y = -23 m: 'math domain error' before."""
    below = np.column_stack([np.linspace(-3, 3, 5), np.full(5, -23.0)])
    run = _run(tmp_path / "r", positions=below)
    assert main(["analyze", str(run)]) == 2
    assert "below the floor y = 0" in _error_line(capsys)
    run = _run(tmp_path / "nan", positions=[[0, 0.01], [np.nan, 0.01], [0.02, 0.01], [0.04, 0.01], [0.06, 0.01]])
    assert main(["analyze", str(run)]) == 2
    assert "disc 1 is at (nan, 0.01)" in _error_line(capsys)


def test_a_toml_file_that_is_not_utf8_is_one_line_naming_it(tmp_path, capsys):
    bad = tmp_path / "latin1.toml"
    bad.write_bytes("[material]\nmu_s = 0.5 # \xe9t\xe9\n".encode("latin-1"))
    assert main(["run", str(bad), "--out", str(tmp_path / "x")]) == 2
    line = _error_line(capsys)
    assert f"{bad}: not UTF-8 text" in line and not (tmp_path / "x").exists()


def test_ctrl_c_during_the_movie_of_a_finished_run_does_not_call_it_incomplete(tmp_path, capsys, monkeypatch):
    run = _run(tmp_path / "r")

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(tp, "write_movie", interrupted)
    assert main(["movie", str(run), "--out", str(tmp_path / "m.mp4")]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "incomplete" not in err and "--resume" not in err
    assert tp.load_run(run).complete


def test_docs_give_the_checkpoint_format_version_of_the_code():
    text = (ROOT / "docs" / "export.md").read_text()
    assert re.findall(r"`taichi-pile-checkpoint`, `version` = (\d+)", text) == [str(checkpoint.VERSION)]


def test_export_into_a_run_directory_in_use_is_refused(tmp_path, capsys):
    from taichi_pile.io import lock

    run = _run(tmp_path / "r")
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time; from taichi_pile.io import lock; "
                               "lock.acquire(sys.argv[1]); print('held', flush=True); time.sleep(600)", str(run)],
                              env=dict(os.environ, PYTHONPATH=str(ROOT), ENABLE_TAICHI_HEADER_PRINT="false"),
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        assert main(["export", str(run), "--format", "xyz"]) == 2  # into RUN_DIR/export
        assert f"in use by process {holder.pid}" in _error_line(capsys)
        assert main(["export", str(run), "--format", "xyz", "--out", str(tmp_path / "e.xyz")]) == 0  # elsewhere
    finally:
        holder.kill()
        holder.wait()
    assert not (run / "export").exists() and not lock.held(run)
