"""A short deposition through tp.deposit: a complete, readable run directory and a settled
pile with no disc lost."""

import json
import os

import numpy as np
import pytest

import taichi_pile as tp
from conftest import config
from taichi_pile.io.rundir import RunWriter

N = 40


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    cfg = config(deposition={"n_discs": N, "drop_point": [0.0, 1.0], "interval": 0.1},
                 output={"snapshot_every": 0.05})
    out = tmp_path_factory.mktemp("dep") / "run"
    return cfg, tp.deposit(cfg, out=out, progress=False)


def test_the_run_directory_is_complete_and_reads_back(small_run):
    cfg, run = small_run
    manifest = json.loads((run.path / "manifest.json").read_text())
    assert manifest["complete"] and manifest["config"] == cfg.to_dict()
    assert manifest["arch"] == "cpu" and manifest["versions"]["taichi"].startswith("1.7")
    times = run.snapshots.times
    assert np.all(np.diff(times) > 0) and len(run.snapshots) == len(manifest["frames"])
    # frames every 0.05 s, a disc released every 0.1 s from t = 0 (a release waits a few ms
    # while the previous disc is still within a diameter of the drop point)
    for k in (0, 5, 21):
        assert run.snapshots[k].time == pytest.approx(0.05 * k)
        assert run.snapshots[k].n_discs == min(N, k // 2 + 1)
    again = tp.load_run(run.path)
    assert np.array_equal(again.final.position, run.final.position)
    assert again.final.position.dtype == np.float64  # the final state in full precision
    assert again.snapshots[3].position.dtype == np.float32  # display frames in single
    assert again.config == cfg
    umask = os.umask(0)
    os.umask(umask)
    for name in ("manifest.json", "final.npz", "summary.json", "frames/000000.npz"):
        assert (run.path / name).stat().st_mode & 0o777 == 0o666 & ~umask  # not private


def test_the_pile_settles_with_no_disc_lost(small_run):
    cfg, run = small_run
    s, f = run.summary, run.final
    assert s["settled"] and s["n_discs"] == f.n_discs == N
    assert np.all(np.isfinite(f.position)) and np.all(f.position[:, 1] > 0)
    assert np.abs(f.position[:, 0]).max() < 1.0
    assert f.kinetic_energy() / N < cfg.deposition.settle_energy
    # at rest the overlaps are at the static level: the whole pile's weight on one contact
    # would be N m g / k_n = 2e-4 m
    assert f.contacts.overlap.max() < N * 0.05 * 9.81 / 1e5
    assert 0 < s["max_overlap_m"] < 0.0075  # impacts from 1 m, less than the smallest radius
    assert s["disc_steps"] > 0 and s["steps"] == round(f.time / cfg.dt)


def test_a_run_is_reproducible(small_run, tmp_path):
    cfg, run = small_run
    again = tp.deposit(cfg.replace(deposition={"n_discs": 8}), out=tmp_path / "r8", progress=False)
    # the first 8 discs and their first frames do not depend on how many follow
    a = run.snapshots[10]
    b = again.snapshots[10]
    assert np.array_equal(a.position, b.position)


def test_release_when_settled(tmp_path):
    cfg = config(deposition={"n_discs": 5, "drop_point": [0.0, 0.5], "release": "settled"},
                 output={"snapshot_every": 0.05})
    run = tp.deposit(cfg, out=tmp_path / "settled", progress=False)
    frames = list(run.snapshots)
    assert frames[-1].n_discs == 5 and run.summary["settled"]
    releases = 0
    for before, after in zip(frames, frames[1:]):
        if after.n_discs > before.n_discs:  # the discs already there were quiet at the release
            releases += 1
            old = after.n_discs - 1
            ke = 0.5 * np.sum(after.mass[:old] * np.sum(after.velocity[:old] ** 2, axis=1))
            assert ke / old < cfg.deposition.settle_energy * 10
    assert releases == 4


def test_an_interrupted_run_never_looks_complete(tmp_path):
    empty = tp.Snapshot(0.0, *(np.zeros((0, 2)),) * 2, *(np.zeros(0),) * 5, force=np.zeros((0, 2)))
    writer = RunWriter(tmp_path / "cut", manifest={"config": tp.Config().to_dict()})
    for _ in range(3):
        writer.add_frame(empty)
    with pytest.raises(tp.RunError, match="incomplete"):
        tp.load_run(tmp_path / "cut")
    # the manifest is rewritten every few seconds: it lists a prefix of the frames written
    listed = tp.load_run(tmp_path / "cut", allow_incomplete=True).snapshots
    assert len(listed) in (0, 1, 2, 3) and all(f.n_discs == 0 for f in listed)
    writer.manifest_every = 0.0
    writer.add_frame(empty)
    assert len(tp.load_run(tmp_path / "cut", allow_incomplete=True).snapshots) == 4
    with pytest.raises(tp.RunError, match="already exists"):
        RunWriter(tmp_path / "cut", manifest={})
    with pytest.raises(tp.RunError, match="no such run directory"):
        tp.load_run(tmp_path / "nothing")
    (tmp_path / "cut" / "frames" / "000000.npz").write_bytes(b"garbage")
    with pytest.raises(tp.RunError, match="000000.npz: not a readable snapshot"):
        tp.load_run(tmp_path / "cut", allow_incomplete=True).snapshots[0]
