"""A short deposition through tp.deposit: a complete, readable run directory and a settled
pile with no disc lost."""

import json
import math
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


def at_rest(snap, settle_energy):
    """MODEL.md section 7 on a snapshot: (every disc has a contact, every disc's kinetic
    energy is below settle_energy)."""
    c = snap.contacts
    touching = np.zeros(snap.n_discs, bool)
    touching[c.i] = True
    touching[c.j[c.j >= 0]] = True
    ke = 0.5 * snap.mass * np.sum(snap.velocity**2, axis=1)
    return bool(touching.all()), bool((ke < settle_energy).all())


@pytest.mark.parametrize("n", [60, pytest.param(300, marks=pytest.mark.slow)])
def test_release_when_settled_waits_until_every_disc_is_at_rest(make_sim, tmp_path, n):
    """n small discs from a drop point 0.2 m high, release = "settled": at every release the
    discs already there all touch something and each has less than settle_energy. The mean
    over the discs (the old test) released the next disc while the previous one was still in
    the air. settle_energy is 1e-5 J here (v < 2 cm/s for 0.05 kg) to keep the test short;
    a disc in flight fails the contact test whatever its energy. 300 discs take ~50 s."""
    h0 = 0.2
    cfg = config(deposition={"n_discs": n, "drop_point": [0.0, h0], "jitter": 0.05,
                             "release": "settled", "settle_energy": 1e-5, "max_wait": 5.0,
                             "diameters": {"min": 0.006, "max": 0.01}},
                 output={"snapshot_every": 1.0})
    sim = make_sim(cfg, capacity=n)
    seen = []
    add_disc = sim.add_disc

    def add_and_record(*args, **kwargs):
        if sim.n_discs:
            seen.append((sim.time, *at_rest(sim.snapshot(), cfg.deposition.settle_energy)))
        return add_disc(*args, **kwargs)

    sim.add_disc = add_and_record
    try:
        run = tp.deposit(cfg, out=tmp_path / "settled", progress=False, simulation=sim)
    finally:
        del sim.add_disc
    assert run.summary["n_discs"] == n and run.summary["stopped_early"] is None
    assert len(seen) == n - 1
    times = np.array([t for t, *_ in seen])
    assert np.diff(times).max() < cfg.deposition.max_wait  # no release by the time limit
    in_flight = [t for t, touching, _ in seen if not touching]
    moving = [t for t, _, slow in seen if not slow]
    assert not in_flight, f"{len(in_flight)} releases with a disc in flight, first at t = {in_flight[0]}"
    assert not moving, f"{len(moving)} releases with a moving disc, first at t = {moving[0]}"
    # a disc needs at least its fall from h0 to the top of the final pile before the next goes
    top = (run.final.position[:, 1] + run.final.radius).max()
    assert top < h0 - 0.05
    assert np.diff(times).min() > math.sqrt(2 * (h0 - top) / 9.81)
    assert run.summary["settled"] and all(at_rest(run.final, cfg.deposition.settle_energy))


def test_a_run_does_not_end_with_its_last_disc_in_the_air(tmp_path):
    """Interval release, so long that the pile is quiet before the last release: the run ends
    only when the last disc has landed and come to rest (MODEL.md section 7)."""
    cfg = config(deposition={"n_discs": 4, "drop_point": [0.0, 0.5], "interval": 1.0},
                 output={"snapshot_every": 0.05})
    run = tp.deposit(cfg, out=tmp_path / "long", progress=False)
    last_release = 3 * cfg.deposition.interval
    fall = math.sqrt(2 * (0.5 - 0.05) / 9.81)  # to the top of a 4-disc pile at most 0.05 m high
    assert run.summary["settled"]
    assert run.final.time > last_release + fall
    assert at_rest(run.final, cfg.deposition.settle_energy) == (True, True)


def test_an_interrupted_run_never_looks_complete(tmp_path):
    empty = tp.Snapshot(0.0, *(np.zeros((0, 2)),) * 2, *(np.zeros(0),) * 5, force=np.zeros((0, 2)))
    writer = RunWriter(tmp_path / "cut", manifest={"config": tp.Config().to_dict()}, manifest_every=3600.0)
    for _ in range(3):
        writer.add_frame(empty)
    with pytest.raises(tp.RunError, match="incomplete"):
        tp.load_run(tmp_path / "cut")
    # the manifest is rewritten at most every manifest_every seconds: it lists a prefix of the
    # frames written, here none of the three on disk yet
    assert len(list((tmp_path / "cut" / "frames").glob("*.npz"))) == 3
    listed = tp.load_run(tmp_path / "cut", allow_incomplete=True).snapshots
    assert len(listed) == 0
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


def test_a_blocked_drop_point_is_an_error_naming_it(tmp_path, capsys):
    """A drop point just above the floor: the pile reaches it after a few discs. The run
    directory is written (its pile can be looked at), but the run is an error, not a pile
    that "settled": DropPointBlocked from the API, exit 2 and one line from the CLI."""
    from taichi_pile.cli import main
    from taichi_pile.experiments.deposition import DropPointBlocked

    cfg = config(deposition={"n_discs": 12, "drop_point": [0.0, 0.07], "interval": 0.05, "max_wait": 0.2,
                             "final_settle_max": 0.2, "diameters": {"distribution": "mono", "value": 0.03}},
                 output={"movie": False})
    with pytest.raises(DropPointBlocked, match=r"^deposition\.drop_point: disc \d+ could not be released"):
        tp.deposit(cfg, out=tmp_path / "api", progress=False)
    run = tp.load_run(tmp_path / "api")
    assert 0 < run.summary["discs_released"] == run.final.n_discs < 12
    cfg.to_toml(tmp_path / "low.toml")
    capsys.readouterr()
    assert main(["run", str(tmp_path / "low.toml"), "--out", str(tmp_path / "cli"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("taichi-pile: error: deposition.drop_point: disc ") and "of 12 discs" in err[-1]
    assert not any("settled" in line for line in err)
