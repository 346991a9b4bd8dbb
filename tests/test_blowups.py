"""Tunnelling and explosions do not pass as complete runs: a contact that overlaps beyond
MAX_OVERLAP_RATIO of the smaller radius, or a disc faster than any configured motion can make
it, stops the deposition with the disc, the step and the cause (experiments/deposition.py)."""

import json

import numpy as np
import pytest

import taichi_pile as tp
from conftest import config
from taichi_pile.experiments import deposition
from taichi_pile.experiments.deposition import MAX_OVERLAP_RATIO, OVERLAP_WARN, RunawayError


def _incomplete(out):
    manifest = json.loads((out / "manifest.json").read_text())
    assert not manifest["complete"] and not (out / "summary.json").exists()


def test_a_drum_turning_far_too_fast_stops_naming_the_disc_and_step(make_sim, tmp_path):
    """The issue's drum at omega = 1e4 rad/s threw its discs through its walls, 140-1700 m
    away, and the run ended complete with 'max overlap 297 %' in its summary."""
    cfg = config(deposition={"n_discs": 8, "drop_point": [0.0, 0.6], "jitter": 0.005, "interval": 0.1},
                 container={"kind": "drum", "radius": 0.3, "omega": 1e4},
                 output={"snapshot_every": 0.05, "movie": False})
    out = tmp_path / "drum"
    with pytest.raises(RunawayError, match=r"drum: the run stops at step \d+ \(t = [\d.]+ s\), incomplete: "
                                           r"a contact has overlapped by \d+ %.*disc \d+") as info:
        tp.deposit(cfg, out=out, progress=False, simulation=make_sim(cfg, capacity=8))
    assert "\n" not in str(info.value)
    _incomplete(out)


def test_a_contact_overlapping_beyond_the_limit_stops_the_run(make_sim, tmp_path):
    """Discs so soft that their weight sinks them past 0.9 of their radius into the floor."""
    cfg = config(material={"k_n": 0.5, "k_t": 0.5}, dt=1e-4,
                 deposition={"n_discs": 1, "drop_point": [0.0, 0.05], "final_settle_max": 2.0},
                 output={"snapshot_every": 0.05, "movie": False})
    out = tmp_path / "soft"
    with pytest.raises(RunawayError, match=r"soft: the run stops at step \d+ .*overlapped by \d+ % .*"
                                           r"over the 90 % allowed.*disc 0 and the floor"):
        tp.deposit(cfg, out=out, progress=False, simulation=make_sim(cfg, capacity=1))
    _incomplete(out)


def test_a_deep_overlap_below_the_limit_is_said_once_and_the_run_goes_on(make_sim, tmp_path):
    """A soft disc landing on the floor sinks past half its radius (static 0.45, the landing's
    overshoot more) but not past 0.9: one warning, and a complete run."""
    cfg = config(material={"k_n": 72.7, "k_t": 72.7}, dt=1e-4,
                 deposition={"n_discs": 1, "drop_point": [0.0, 0.016], "final_settle_max": 3.0,
                             "diameters": {"distribution": "mono", "value": 0.03}},
                 output={"snapshot_every": 0.05, "movie": False})
    with pytest.warns(RuntimeWarning, match=r"a contact overlapped by \d+ % of the smaller radius at t = .* "
                                            r"over 50 % .*raise material.k_n") as caught:
        run = tp.deposit(cfg, out=tmp_path / "deep", progress=False, simulation=make_sim(cfg, capacity=1))
    assert run.complete and OVERLAP_WARN < run.summary["max_overlap_ratio"] < MAX_OVERLAP_RATIO
    assert sum("overlapped by" in str(w.message) for w in caught) == 1


def test_the_speed_bound_is_the_fall_from_the_drop_point_and_the_walls_motion():
    cfg = config(deposition={"drop_point": [0.0, 1.0]},
                 walls=[{"a": [-1.0, 0.0], "b": [1.0, 0.0], "velocity": [0.3, 0.4]}])
    bound = deposition.speed_bound(cfg, np.array([[0.5, 1.0], [0.0, 0.0], [0.0, 2.0]]), 0.0)
    assert bound == pytest.approx([0.5, np.sqrt(2 * 9.81) + 0.5, 0.5])
    drum = config(container={"kind": "drum", "radius": 0.3, "omega": 2.0}, deposition={"drop_point": [0.0, 0.6]})
    assert deposition.wall_speed(drum) == pytest.approx(0.6)
    assert MAX_OVERLAP_RATIO == 0.9


def test_a_quiet_pile_passes_both_checks(make_sim, tmp_path):
    cfg = config(deposition={"n_discs": 6, "drop_point": [0.0, 0.3], "interval": 0.05},
                 output={"snapshot_every": 0.05, "movie": False})
    run = tp.deposit(cfg, out=tmp_path / "quiet", progress=False, simulation=make_sim(cfg, capacity=6))
    assert run.complete and run.summary["max_overlap_ratio"] < MAX_OVERLAP_RATIO


def test_a_disc_faster_than_any_configured_motion_stops_the_run(tmp_path):
    """The check on each frame, on a state with one disc thrown at 50 m/s from a quiet pile."""
    from types import SimpleNamespace

    cfg = config(deposition={"drop_point": [0.0, 0.5]})
    z = np.zeros(3)
    snap = tp.Snapshot(1.0, np.array([[0.0, 0.01], [0.02, 0.01], [0.3, 0.2]]),
                       np.array([[0.0, 0.0], [0.1, 0.0], [50.0, 0.0]]), z, z, np.full(3, 0.01), np.ones(3),
                       np.arange(3), np.zeros((3, 2)), step=100000)
    holder = SimpleNamespace(cfg=cfg, writer=SimpleNamespace(path=tmp_path / "run"))
    with pytest.raises(RunawayError, match=r"run: the run stops at step 100000 .*disc 2 moves at 50 m/s"):
        deposition._Deposition._check_runaway(holder, snap)
    snap.velocity[2] = (2.0, -2.0)  # a fall of 0.3 m gives 2.4 m/s: allowed
    deposition._Deposition._check_runaway(holder, snap)


@pytest.mark.parametrize("container, inside, outside, words", [
    ({"kind": "drum", "radius": 0.3, "omega": 1e4}, (0.0, 0.31), (0.0, 0.25),
     r"outside the drum \(centre \(0, 0.6\), radius 0.3 m\)"),
    ({"kind": "box", "width": 0.4, "height": 1.0, "lid": True}, (0.195, 0.5), (0.22, 0.5),
     r"outside the box with a lid \(x in 0 \+- 0.2 m, y in \[0, 1\] m\)"),
])
def test_a_disc_outside_a_closed_container_stops_the_run(tmp_path, container, inside, outside, words):
    """A drum at omega = 1e4 rad/s: its walls' speed (3000 m/s) lifts the speed bound past what
    its thrown discs reach, and a wall moving 3 cm a step can pass a disc without a contact.
    A disc wholly outside a closed container has gone through its wall, however slow it is."""
    from types import SimpleNamespace

    cfg = config(deposition={"drop_point": [0.0, 0.6]}, domain={"floor": container["kind"] != "drum"},
                 container=container)
    z = np.zeros(3)
    position = np.array([[0.0, 0.6], inside, outside])
    snap = tp.Snapshot(1.0, position, np.array([[0.0, 0.0], [0.0, 0.0], [0.0, -1.0]]), z, z, np.full(3, 0.01),
                       np.ones(3), np.arange(3), np.zeros((3, 2)), step=100000)
    holder = SimpleNamespace(cfg=cfg, writer=SimpleNamespace(path=tmp_path / "run"), released=3)
    with pytest.raises(RunawayError, match=r"run: the run stops at step 100000 .*incomplete: disc 2 is at "
                                           rf"\({outside[0]}, {outside[1]}\), {words}.*tunnelled") as info:
        deposition._Deposition._check_runaway(holder, snap)
    assert "\n" not in str(info.value)
    holder.released = 1  # discs 0 and 1 an old pile's (--start-from): they may lie anywhere
    snap.position[[1, 2]] = snap.position[[2, 1]]
    deposition._Deposition._check_runaway(holder, snap)
    snap.position[1] = inside  # touching the wall from inside, overlapping it: not outside
    holder.released = 3
    deposition._Deposition._check_runaway(holder, snap)
