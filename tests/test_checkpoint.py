"""Simulation.save / Simulation.load: the exact state on disk. A world saved mid-collision,
loaded into a fresh Simulation and stepped on is bit-identical to the one never saved; a
foreign or older file is refused in one message naming it."""

import json
from dataclasses import fields

import numpy as np
import pytest

import taichi_pile as tp
from conftest import config
from taichi_pile.engine.checkpoint import CheckpointError, state_arrays

N_DISCS = 20


def _block(sim) -> None:
    """4 rows of 5 discs in a loose hexagonal block just above the floor, jostled and spinning:
    under gravity they settle into contacts both static and sliding, with neighbour rebuilds."""
    rng = np.random.default_rng(7)
    r = 0.01 * (1 + 0.02 * rng.random(N_DISCS))
    x = np.tile(np.arange(5) * 0.0206, 4) + np.repeat([0.0, 0.0103, 0.0, 0.0103], 5)
    y = np.repeat(0.0103 + np.arange(4) * 0.01784, 5)
    v, w = rng.normal(0, 0.01, (N_DISCS, 2)), rng.normal(0, 0.5, N_DISCS)
    for k in range(N_DISCS):
        sim.add_disc((x[k], y[k]), r[k], velocity=v[k], omega=w[k])


def _assert_same(a: tp.Snapshot, b: tp.Snapshot) -> None:
    assert a.time == b.time and a.step == b.step
    for f in fields(a):
        if f.name not in ("time", "step", "contacts"):
            assert np.array_equal(getattr(a, f.name), getattr(b, f.name)), f.name
    for f in fields(a.contacts):
        assert np.array_equal(getattr(a.contacts, f.name), getattr(b.contacts, f.name)), f.name


CFG = config(rotation=True, dt=4e-6, material={"mu_s": 0.3, "mu_d": 0.2}, deposition={"n_discs": N_DISCS})


def test_the_one_launch_field_reader_gives_every_field_as_to_numpy_does(make_sim):
    """engine/field_pack.py reads all fields (scalars, vectors, n x 1 and 5 x 2 matrices, 0-d
    ones) in one kernel; its arrays equal each field's own to_numpy(), and written back they
    give the fields those values."""
    from taichi_pile.engine.checkpoint import _fields

    sim = make_sim(CFG, capacity=N_DISCS)
    _block(sim)
    sim.advance(2000)
    fields_ = _fields(sim)
    read = state_arrays(sim)
    assert set(read) == set(fields_) and len(read) > 80
    for name, f in fields_.items():
        assert read[name].dtype == f.to_numpy().dtype and np.array_equal(read[name], f.to_numpy(), equal_nan=True), name
    changed = {k: (v + 1 if v.dtype.kind == "f" else v) for k, v in read.items()}
    sim._field_pack.write(changed)
    for name, f in fields_.items():
        assert np.array_equal(f.to_numpy(), changed[name], equal_nan=True), name
    sim._field_pack.write(read)  # as it was


def test_a_loaded_simulation_continues_bit_for_bit(make_sim, tmp_path):
    sim = make_sim(CFG, capacity=N_DISCS)
    _block(sim)
    sim.advance(12500)
    sim.gravity = (0.5, -9.81)  # a run-time parameter, not in the configuration: saved too
    path = sim.save(tmp_path / "state.npz")
    at_save = sim.snapshot()
    builds, contacts_at_save = sim.neighbour_builds, at_save.contacts
    assert len(contacts_at_save) > N_DISCS and contacts_at_save.static.any() and not contacts_at_save.static.all()

    loaded = tp.Simulation.load(path)
    assert loaded.step_count == 12500 and loaded.time == sim.time and loaded.n_discs == N_DISCS
    assert loaded.gravity == (0.5, -9.81) and loaded.cfg == CFG
    _assert_same(loaded.snapshot(), at_save)
    for name, a in state_arrays(sim).items():  # both contact buffers, grid, error record, maxima
        assert np.array_equal(a, state_arrays(loaded)[name]), name

    for chunk in (2000, 3000):
        sim.advance(chunk)
        loaded.advance(chunk)
        _assert_same(loaded.snapshot(), sim.snapshot())
    # the continuation did what needs the saved history: rebuilt the lists, changed contacts
    assert sim.neighbour_builds > builds and loaded.neighbour_builds == sim.neighbour_builds
    assert loaded.max_overlap == sim.max_overlap and loaded.max_stability_index == sim.max_stability_index
    assert not np.array_equal(sim.snapshot().position, at_save.position)


def test_the_checkpoint_is_float64_and_names_its_format(make_sim, tmp_path):
    sim = make_sim(CFG, capacity=N_DISCS)
    _block(sim)
    with np.load(sim.save(tmp_path / "s.npz")) as data:
        assert str(data["format"]) == "taichi-pile-checkpoint" and int(data["version"]) == 4
        assert data["discs.gear"].dtype == np.float64 and data["discs.gear"].shape == (N_DISCS, 5, 2)
        assert data["discs.gear_phi"].shape[:2] == (N_DISCS, 5)
        assert data["table.history"].dtype == np.float64 and data["table.partner"].shape[0] == 2
        assert int(data["capacity"]) == N_DISCS


def test_a_foreign_or_older_file_is_refused_naming_it(make_sim, tmp_path):
    foreign = tmp_path / "foreign.npz"
    np.savez(foreign, x=np.zeros(3))
    with pytest.raises(CheckpointError, match=r"foreign\.npz: not a taichi-pile checkpoint"):
        tp.Simulation.load(foreign)
    sim = make_sim(CFG, capacity=N_DISCS)
    _block(sim)
    with np.load(sim.save(tmp_path / "s.npz")) as data:
        arrays = dict(data)
    np.savez(tmp_path / "old.npz", **dict(arrays, version=np.int64(0)))
    with pytest.raises(CheckpointError, match=r"old\.npz: checkpoint format version 0"):
        tp.Simulation.load(tmp_path / "old.npz")
    del arrays["table.history"]
    np.savez(tmp_path / "other.npz", **arrays)
    with pytest.raises(CheckpointError, match=r"other\.npz: written by another version.*table\.history"):
        tp.Simulation.load(tmp_path / "other.npz")
    with pytest.raises(tp.RunError, match="missing.npz: no such checkpoint"):
        tp.Simulation.load(tmp_path / "missing.npz")


# ---- a deposition killed and resumed ------------------------------------------------------------

RUN_CFG = config(dt=1.2e-5, numerics={"kernel_mode": "serial"},
                 deposition={"n_discs": 100, "drop_point": [0.0, 0.3], "jitter": 0.02, "interval": 0.025,
                             "final_settle_max": 0.3, "diameters": {"min": 0.01, "max": 0.02}},
                 output={"snapshot_every": 0.1, "checkpoint_every": 0.2, "movie": False})

CHILD = """
import sys
import taichi_pile as tp
tp.init(arch="cpu", precision="f64", offline_cache_dir=sys.argv[3])
tp.deposit(tp.Config.from_toml(sys.argv[1]), out=sys.argv[2], progress=False)
"""


def _frames_equal(a: tp.Run, b: tp.Run) -> None:
    assert a.manifest["frames"] == b.manifest["frames"]
    for fa, fb in zip(a.snapshots, b.snapshots):
        _assert_same(fa, fb)


def _timeseries_equal(a: tp.Run, b: tp.Run) -> None:
    """The resumed run's time series: cut back to its checkpoint and continued, no row twice,
    the events column going on from the frames before (byte for byte the run never stopped)."""
    assert len(a.timeseries) == len(a.snapshots) and np.all(np.diff(a.timeseries["time"]) > 0)
    assert (a.path / "timeseries.csv").read_text() == (b.path / "timeseries.csv").read_text()


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The run never interrupted."""
    run = tp.deposit(RUN_CFG, out=tmp_path_factory.mktemp("ref") / "reference", progress=False)
    assert not (run.path / "checkpoint.npz").exists()  # removed once complete
    return run


def test_a_killed_deposition_resumes_to_the_same_pile(tmp_path, reference):
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    from taichi_pile.cli import main

    RUN_CFG.to_toml(tmp_path / "run.toml")
    cache = os.environ.get("TAICHI_PILE_CACHE") or str(tmp_path / "cache")
    out = tmp_path / "killed"
    root = Path(__file__).resolve().parent.parent
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(tmp_path / "run.toml"), str(out), cache],
                             cwd=root, env=dict(os.environ, PYTHONPATH=str(root)))
    try:
        deadline = time.monotonic() + 120
        while not (out / "checkpoint.npz").exists():
            assert child.poll() is None and time.monotonic() < deadline, "the run wrote no checkpoint"
            time.sleep(0.02)
        delay = float(np.random.default_rng().uniform(0.0, 1.5))
        time.sleep(delay)
        assert child.poll() is None, f"the run ended within {delay:.2f} s of its first checkpoint"
        child.send_signal(signal.SIGKILL)
    finally:
        child.kill()
        child.wait()
    assert not tp.load_run(out, allow_incomplete=True).complete
    with np.load(out / "checkpoint.npz") as data:  # the kill came mid-run
        resumed_from = json.loads(str(data["python_state"]))["steps"]
    assert 0 < resumed_from < reference.summary["steps"]

    assert main(["run", "--resume", str(out), "--quiet", "--no-movie"]) == 0
    resumed = tp.load_run(out)
    assert not (out / "checkpoint.npz").exists()
    _assert_same(resumed.final, reference.final)
    _frames_equal(resumed, reference)
    _timeseries_equal(resumed, reference)
    for key in ("config", "arch", "precision", "kernel_mode", "complete", "final", "timeseries_digest"):
        assert resumed.manifest[key] == reference.manifest[key], key
    for key in ("n_discs", "simulated_time", "steps", "disc_steps", "settled", "max_overlap_m",
                "max_stability_index", "neighbour_builds", "frames", "stopped_early"):
        assert resumed.summary[key] == reference.summary[key], (key, delay)


def test_ctrl_c_leaves_whole_frames_only_and_the_run_resumes(tmp_path, reference):
    """SIGINT to the whole process group, as Ctrl-C in a terminal sends it: the run and its
    frame writer process stop, every frame file on disk is whole, the checkpoint lists only
    frames on disk, and the resumed run is the one never interrupted."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    from taichi_pile.cli import main
    from taichi_pile.experiments.deposition import background_frames

    assert background_frames()  # the frames go through the helper process on this machine
    RUN_CFG.to_toml(tmp_path / "run.toml")
    cache = os.environ.get("TAICHI_PILE_CACHE") or str(tmp_path / "cache")
    out = tmp_path / "stopped"
    root = Path(__file__).resolve().parent.parent
    child = subprocess.Popen([sys.executable, "-m", "taichi_pile.cli", "run", str(tmp_path / "run.toml"),
                              "--out", str(out), "--quiet", "--no-movie"], cwd=root, start_new_session=True,
                             env=dict(os.environ, PYTHONPATH=str(root), TAICHI_PILE_CACHE=cache),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while not (out / "checkpoint.npz").exists():
            assert child.poll() is None and time.monotonic() < deadline, "the run wrote no checkpoint"
            time.sleep(0.02)
        time.sleep(float(np.random.default_rng().uniform(0.0, 1.0)))
        assert child.poll() is None, "the run ended before it could be interrupted"
        os.killpg(child.pid, signal.SIGINT)
        _, err = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 130, err.decode()
    assert b"interrupted" in err and b"Traceback" not in err, err.decode()
    deadline = time.monotonic() + 10
    while True:  # the frame writer has ended too: nothing is left in the process group
        try:
            os.killpg(child.pid, 0)
        except ProcessLookupError:
            break
        assert time.monotonic() < deadline, "a process of the run outlived it"
        time.sleep(0.05)
    frames = out / "frames"
    assert not [p.name for p in frames.iterdir() if p.name.startswith(".")]  # no temporary file
    on_disk = sorted(frames.glob("*.npz"))
    for path in on_disk:
        tp.Snapshot.from_npz(path)  # whole and readable
    from taichi_pile.engine.checkpoint import read_extra

    listed = json.loads(str(read_extra(out / "checkpoint.npz")["deposition"]))["manifest"]["frames"]
    assert 0 < len(listed) <= len(on_disk)
    assert {e["file"] for e in listed} <= {f"frames/{p.name}" for p in on_disk}

    assert main(["run", "--resume", str(out), "--quiet", "--no-movie"]) == 0
    resumed = tp.load_run(out)
    _assert_same(resumed.final, reference.final)
    _frames_equal(resumed, reference)
    _timeseries_equal(resumed, reference)
    assert resumed.summary["frames"] == reference.summary["frames"]


def test_resume_refuses_a_complete_run_and_a_run_without_checkpoint(tmp_path):
    from taichi_pile.io.rundir import RunWriter

    RunWriter(tmp_path / "young", manifest={"config": RUN_CFG.to_dict()})
    with pytest.raises(tp.RunError, match="checkpoint.npz: missing"):
        tp.deposit(None, out=tmp_path / "young", resume=True)
    with pytest.raises(tp.RunError, match="no such run directory"):
        tp.deposit(None, out=tmp_path / "nothing", resume=True)


@pytest.mark.parametrize("value", [0, -1.0, float("inf"), float("nan"), "60"])
def test_checkpoint_every_must_be_a_positive_finite_number(value):
    with pytest.raises(tp.ConfigError, match="output.checkpoint_every"):
        config(output={"checkpoint_every": value})
    assert config(output={"checkpoint_every": 0.5}).output.checkpoint_every == 0.5
