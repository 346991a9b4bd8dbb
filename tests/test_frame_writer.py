"""Frames written by the helper process (RunWriter(background=True), io/frame_writer.py):
the very arrays the run's own process writes, in order; a file the helper cannot write is a
RunError naming it in the run's process, and no manifest lists it; the helper always ends."""

import json
import os
import signal
import time

import numpy as np
import pytest

import taichi_pile as tp
from taichi_pile.io.rundir import RunWriter
from taichi_pile.io.snapshot import Contacts


def random_snapshot(k: int, n: int = 30, m: int = 45) -> tp.Snapshot:
    """Frame k: float64 values that float32 rounds (so the display precision shows)."""
    rng = np.random.default_rng(k)
    contacts = Contacts(rng.integers(0, n, m).astype(np.int32), rng.integers(-3, n, m).astype(np.int32),
                        rng.random(m), rng.normal(size=m), rng.random(m) * 1e-4, rng.random(m) < 0.5,
                        rng.normal(size=m) * 1e-6)
    return tp.Snapshot(time=0.05 * k, position=rng.random((n, 2)), velocity=rng.normal(size=(n, 2)),
                       angle=rng.normal(size=n), omega=rng.normal(size=n), radius=0.01 + 0.01 * rng.random(n),
                       mass=rng.random(n), order=np.arange(n, dtype=np.int32), force=rng.normal(size=(n, 2)),
                       contacts=contacts, step=5000 * k, frozen=rng.random(n) < 0.1,
                       walls=rng.random((2, 4)), wall_active=np.array([True, False]), floor=bool(k % 2))


def write_run(path, snaps, background: bool) -> tp.Run:
    with RunWriter(path, {"config": {"seed": 1}}, manifest_every=0.0, background=background) as writer:
        for s in snaps:
            writer.add_frame(s)
        writer.finish(snaps[-1], {"wall_time_s": 0.0})
    return tp.load_run(path)


def assert_same_files(a, b) -> None:
    """Every array of two .npz files: the same names, dtypes, shapes and bits."""
    with np.load(a) as x, np.load(b) as y:
        assert sorted(x.files) == sorted(y.files)
        for name in x.files:
            assert x[name].dtype == y[name].dtype and x[name].shape == y[name].shape, name
            assert x[name].tobytes() == y[name].tobytes(), name


def test_the_helper_writes_the_frames_the_run_would_write(tmp_path):
    snaps = [random_snapshot(k) for k in range(25)]
    sync = write_run(tmp_path / "sync", snaps, background=False)
    helped = write_run(tmp_path / "helped", snaps, background=True)
    assert helped.manifest["frames"] == sync.manifest["frames"] and len(sync.manifest["frames"]) == 25
    assert helped.complete and helped.manifest == sync.manifest
    names = sorted(p.name for p in (sync.path / "frames").iterdir())
    assert sorted(p.name for p in (helped.path / "frames").iterdir()) == names  # no temporary left
    assert names == [f"{k:06d}.npz" for k in range(25)]
    for name in names:
        assert_same_files(sync.path / "frames" / name, helped.path / "frames" / name)
    assert_same_files(sync.path / "final.npz", helped.path / "final.npz")
    with np.load(helped.path / "frames" / "000003.npz") as data:  # display precision, flags kept
        assert data["position"].dtype == np.float32 and data["contact_i"].dtype == np.int32
        assert data["step"] == 15000 and data["floor"]


def test_drain_waits_until_every_frame_is_on_disk(tmp_path):
    writer = RunWriter(tmp_path / "run", {"config": {}}, manifest_every=3600.0, background=True)
    try:
        for k in range(12):  # more than the helper may hold: handing over waits for it
            writer.add_frame(random_snapshot(k, n=400, m=900))
        writer.drain()
        on_disk = sorted((tmp_path / "run" / "frames").glob("*.npz"))
        assert len(on_disk) == 12 and not list((tmp_path / "run" / "frames").glob(".*"))
        assert tp.Snapshot.from_npz(on_disk[-1]).n_discs == 400
    finally:
        writer.close()
    assert not writer.files._process.is_alive()


def test_a_frame_the_helper_cannot_write_is_an_error_naming_it(tmp_path):
    writer = RunWriter(tmp_path / "run", {"config": {}}, manifest_every=0.0, background=True)
    writer.add_frame(random_snapshot(0))
    writer.drain()
    frames = tmp_path / "run" / "frames"
    for f in frames.iterdir():
        f.unlink()
    frames.rmdir()
    frames.write_text("not a directory")  # (root may write into a read-only directory)
    with pytest.raises(tp.RunError, match=r"frames/000001\.npz: could not be written \(FileExistsError"):
        for k in range(1, 10):  # raised at the next hand-over at the latest, or at drain
            writer.add_frame(random_snapshot(k))
        writer.drain()
    with pytest.raises(tp.RunError, match=r"000001\.npz: could not be written"):  # and again: no frame is lost quietly
        writer.add_frame(random_snapshot(11))
    writer.close()
    assert not writer.files._process.is_alive()
    # nothing after the failure was written: the manifest on disk lists only frame 0
    assert [e["file"] for e in json.loads((tmp_path / "run" / "manifest.json").read_text())["frames"]] \
        == ["frames/000000.npz"]


def test_a_helper_that_dies_is_an_error_naming_the_file(tmp_path):
    writer = RunWriter(tmp_path / "run", {"config": {}}, manifest_every=3600.0, background=True)
    writer.drain()
    os.kill(writer.files._process.pid, signal.SIGKILL)
    writer.files._process.join(10)
    with pytest.raises(tp.RunError, match=r"frames/0000\d\d\.npz: not written: the frame writer process "
                                          r"ended unexpectedly \(exit code -9\)"):
        for k in range(20):
            writer.add_frame(random_snapshot(k))
            time.sleep(0.01)
        writer.drain()
    writer.close()


def test_the_helper_ignores_ctrl_c_and_ends_with_close(tmp_path):
    """Ctrl-C reaches the whole process group: the helper must finish the frames it holds
    (the run checkpoints, then stops, and closes it)."""
    writer = RunWriter(tmp_path / "run", {"config": {}}, manifest_every=3600.0, background=True)
    writer.drain()  # the helper is up and has its handlers
    os.kill(writer.files._process.pid, signal.SIGINT)
    for k in range(5):
        writer.add_frame(random_snapshot(k))
    writer.close()
    assert writer.files._process.exitcode == 0
    assert len(list((tmp_path / "run" / "frames").glob("*.npz"))) == 5
    with pytest.raises(tp.RunError, match="closed"):
        writer.add_frame(random_snapshot(5))
