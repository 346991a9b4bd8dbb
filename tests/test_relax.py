"""deposition.relax_tolerance: after the pile has settled the run goes on until the floor
carries the discs' weight within the tolerance (experiments/deposition.py)."""

import json

import pytest

import taichi_pile as tp


def test_relaxed_pile_puts_its_weight_on_the_floor(tmp_path, make_sim):
    """Ten discs dropped from 0.3 m: with relax_tolerance = 1e-4 the final floor load is the
    weight within 1e-4 (summary.json says so and how long it took); a run without it ends
    no later and has no relax entry."""
    base = {"n_discs": 10, "drop_point": [0.0, 0.3], "interval": 0.05, "final_settle_max": 2.0,
            "diameters": {"distribution": "uniform", "min": 0.02, "max": 0.03}}
    cfg = tp.Config().replace(seed=2, deposition={**base, "relax_tolerance": 1e-4}, output={"snapshot_every": 0.5})
    run = tp.deposit(cfg, out=tmp_path / "relaxed", progress=False, simulation=make_sim(cfg, capacity=10))
    summary = json.loads((tmp_path / "relaxed" / "summary.json").read_text())
    relax = summary["relax"]
    assert summary["settled"] and relax["relaxed"] and relax["load_error"] <= 1e-4
    assert relax["seconds_after_settling"] >= 0
    final = run.final
    floor = final.contacts.normal_force[final.contacts.j == -1].sum()
    assert floor == pytest.approx(final.mass.sum() * 9.81, rel=1e-4)
    plain_cfg = cfg.replace(deposition={"relax_tolerance": None})
    plain = tp.deposit(plain_cfg, out=tmp_path / "plain", progress=False, simulation=make_sim(plain_cfg, capacity=10))
    assert "relax" not in json.loads((tmp_path / "plain" / "summary.json").read_text())
    assert plain.final.time <= final.time


def test_relax_tolerance_is_a_fraction():
    with pytest.raises(tp.ConfigError, match=r"^deposition.relax_tolerance: must be a fraction below 1"):
        tp.Config().replace(deposition={"relax_tolerance": 1.5})
