"""A full disk, for real: a tmpfs of a few pages mounted for the test (mounting needs root,
which .ci/run has: it installs Debian packages). Every command that writes a movie, a still,
an analysis, a report or an export onto a disk that cannot take it ends in one line naming
the file and "no space left on device", exit status 2, and leaves no partial file: no movie
cut short under its real name, no hidden temporary file, no lock file."""

import errno
import os
import re
import shutil
import subprocess
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

import taichi_pile as tp
from taichi_pile.cli import main
from taichi_pile.io.rundir import RunWriter
from taichi_pile.viz.movie import MovieError, write_still
from test_cli_edges import _run

PAGE = 4096
WIDTH = "160"  # 160 x 90 frames: fast to render and encode


@contextmanager
def small_disk(path: Path, size: int):
    """A tmpfs of `size` bytes (whole pages) mounted at `path` for the body."""
    path.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True, text=True)
    if done.returncode != 0:  # a failure, not a skip: CI runs as root and must run these
        pytest.fail(f"these tests fill a real file system: mounting a tmpfs at {path} failed "
                    f"({done.stderr.strip() or done.returncode}); run them as root, as .ci/run does")
    try:
        yield path
    finally:
        if subprocess.run(["umount", str(path)], capture_output=True).returncode != 0:
            subprocess.run(["umount", "-l", str(path)], check=True)


def fill(disk: Path, leave: int = 0) -> None:
    """Fill the disk with one file, then give back `leave` bytes of it."""
    filler = disk / "filler"
    fd = os.open(filler, os.O_WRONLY | os.O_CREAT)
    try:
        while True:
            os.write(fd, bytes(PAGE))
    except OSError as exc:
        assert exc.errno == errno.ENOSPC
    finally:
        os.close(fd)
    os.truncate(filler, max(0, filler.stat().st_size - leave))
    assert shutil.disk_usage(disk).free <= leave


def moving_run(path: Path, n_frames: int = 12) -> Path:
    """A complete run whose 40 discs are somewhere else in every frame: a movie of some size."""
    rng = np.random.default_rng(27)
    n = 40
    with RunWriter(path, {"config": tp.Config().to_dict()}) as writer:
        for k in range(n_frames):
            pos = np.column_stack([rng.uniform(-0.3, 0.3, n), rng.uniform(0.01, 0.4, n)])
            snap = tp.Snapshot(0.1 * k, pos, np.zeros((n, 2)), np.zeros(n), np.zeros(n), np.full(n, 0.01),
                               np.full(n, 1e-3), np.arange(n), np.zeros((n, 2)), step=10000 * k)
            writer.add_frame(snap)
        writer.finish(snap, {"n_discs": n})
    return path


def one_error_line(capfd) -> str:
    """The one error line on stderr, with nothing of ffmpeg's and no traceback around it."""
    err = capfd.readouterr().err
    for noise in ("Traceback", "Broken pipe", "FFMPEG", "ffmpeg version", "[out#", "Exception ignored"):
        assert noise not in err, err
    lines = [line for line in err.splitlines() if "taichi-pile: error:" in line]
    assert len(lines) == 1, err
    return lines[0][lines[0].index("taichi-pile: error:"):]


def partial_files(disk: Path) -> list[Path]:
    """Hidden files (temporary, lock) anywhere on the disk."""
    return [p for p in disk.rglob(".*") if p.is_file()]


@pytest.mark.parametrize("ext", [".mp4", ".gif"])
def test_movie_onto_a_full_disk_is_one_line_naming_it_and_leaves_nothing(tmp_path, capfd, ext):
    """Before: "Broken pipe", the ffmpeg command and its messages, and a hidden .part file."""
    run = _run(tmp_path / "r")
    with small_disk(tmp_path / "disk", 16 * PAGE) as disk:
        fill(disk)
        out = disk / f"m{ext}"
        assert main(["movie", str(run), "--out", str(out), "--width", WIDTH]) == 2
        line = one_error_line(capfd)
        assert str(out) in line and "no space left on device" in line, line
        assert sorted(p.name for p in disk.iterdir()) == ["filler"]


def test_movie_that_fills_the_disk_at_its_end_is_refused_not_published(tmp_path, capfd):
    """ffmpeg takes every frame and then cannot write the end of the file. Before: exit 0 and
    a movie cut short under the real name (ffmpeg's exit status was not looked at)."""
    run = tp.load_run(moving_run(tmp_path / "r"))
    whole = tp.write_movie(run, tmp_path / "whole.mp4", width=int(WIDTH), processes=1)
    pages = -(-whole.stat().st_size // PAGE)
    assert pages >= 4, pages
    with small_disk(tmp_path / "disk", (pages - 1) * PAGE) as disk:  # one page short
        out = disk / "m.mp4"
        with pytest.raises(MovieError, match=rf"^path: cannot write {out}: no space left on device$"):
            tp.write_movie(run, out, width=int(WIDTH), processes=1)
        assert list(disk.iterdir()) == []
        assert main(["movie", str(run.path), "--out", str(out), "--width", WIDTH]) == 2
        line = one_error_line(capfd)
        assert str(out) in line and "no space left on device" in line, line
        assert list(disk.iterdir()) == []


def test_still_onto_a_full_disk_is_one_line_naming_it(tmp_path, capfd):
    """Before: the error line, then imageio's "Exception ignored" traceback."""
    run = _run(tmp_path / "r")
    with small_disk(tmp_path / "disk", 4 * PAGE) as disk:
        fill(disk)
        out = disk / "s.png"
        with pytest.raises(MovieError, match=rf"^path: cannot write {out}: no space left on device$"):
            write_still(tp.load_run(run), out, width=int(WIDTH))
        assert main(["still", str(run), "--out", str(out), "--width", WIDTH]) == 2
        line = one_error_line(capfd)
        assert str(out) in line and "no space left on device" in line, line
        assert sorted(p.name for p in disk.iterdir()) == ["filler"]


@pytest.mark.parametrize("leave", [0, 3 * PAGE], ids=["full", "three_pages_free"])
@pytest.mark.parametrize("command", [["analyze"], ["report", "--width", WIDTH], ["export", "--format", "vtk"]],
                         ids=["analyze", "report", "export"])
def test_writing_into_a_run_directory_on_a_full_disk_is_one_line(tmp_path, capfd, command, leave):
    """The run directory itself on the full disk: the lock file (its PID) does not fit, or a
    file of the analysis, the report or the export does not. Before: OSError tracebacks, a
    lock file left behind, and 'analysis.json: cannot read it' for a file that was never read."""
    with small_disk(tmp_path / "disk", 64 * PAGE) as disk:
        run = _run(disk / "r")
        before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
        fill(disk, leave)
        assert main([command[0], str(run), *command[1:]]) == 2
        line = one_error_line(capfd)
        assert f"{run}" in line and "(no space left on device)" in line.lower(), line
        assert partial_files(disk) == []
        for p, data in before.items():  # the run as it was
            assert p.read_bytes() == data
        assert tp.load_run(run).complete


@pytest.mark.parametrize("fmt, name", [("xyz", "e.xyz"), ("vtk", "e.pvd"), ("lammps-dump", "e.dump"),
                                       ("lammps-data", "e.data")])
def test_export_onto_a_full_disk_is_one_line_naming_the_file(tmp_path, capfd, fmt, name):
    run = _run(tmp_path / "r")
    with small_disk(tmp_path / "disk", 4 * PAGE) as disk:
        fill(disk)
        out = disk / name
        assert main(["export", str(run), "--format", fmt, "--out", str(out)]) == 2
        line = one_error_line(capfd)
        assert f"{disk}/e" in line and "cannot be written (no space left on device)" in line, line
        assert sorted(p.name for p in disk.iterdir()) == ["filler"]


def test_a_run_onto_a_full_disk_stops_in_one_line_naming_the_frame(tmp_path, capfd):
    """The frame writer's failure names the file once (it said "could not be written
    (RunError: ... cannot be written ...)" before), the run is left incomplete, no partial file."""
    with small_disk(tmp_path / "disk", 12 * PAGE) as disk:
        out = disk / "r"
        assert main(["run", "--out", str(out), "--quiet", "--set", "deposition.n_discs=20",
                     "deposition.drop_point=[0,0.3]", "deposition.interval=0.02", "output.movie=false",
                     "output.snapshot_every=0.01"]) == 2
        line = one_error_line(capfd)
        assert re.match(rf"taichi-pile: error: {out}/\S+: c.* \(no space left on device\)\)?; the run stops here$",
                        line), line
        assert "Error" not in line, line  # the reason in words, not an exception's name
        assert partial_files(disk) == []
        assert not (out / "summary.json").exists()
        with pytest.raises(tp.RunError, match="incomplete"):
            tp.load_run(out)
