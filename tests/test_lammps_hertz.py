"""The Hertz-Mindlin law against LAMMPS (gran/hertz/history, pair granular hertz/material with
Tsuji's damping and Mindlin's tangential, fix wall/gran granular), contact by contact: this
really runs /usr/bin/lmp (benchmarks/lammps_hertz_crosscheck.py writes the inputs and reads the
dumps)."""

import importlib.util
from pathlib import Path

import pytest

_path = Path(__file__).resolve().parents[1] / "benchmarks" / "lammps_hertz_crosscheck.py"
_spec = importlib.util.spec_from_file_location("lammps_hertz_crosscheck", _path)
crosscheck = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(crosscheck)


@pytest.mark.parametrize("name", list(crosscheck.CASES))
def test_hertz_mindlin_matches_lammps(make_sim, name):
    """Velocities and R omega after each impact to 1e-3 of the impact speed (as tests/test_lammps.py
    asks of the Hookean law; measured 1e-11 to 4.6e-4)."""
    case = crosscheck.CASES[name]
    ours = crosscheck.run_taichi_pile(name, make_sim(crosscheck.material(case)))
    theirs = crosscheck.run_lammps(name)
    row = crosscheck.compare(name, ours, theirs)
    assert row["relative difference"] < 1e-3
    v = case["speed"]
    if case["angle"] == 0 and case["kind"] == "pair":  # LAMMPS, given our alpha, rebounds at e
        assert (theirs[1, 0] - theirs[0, 0]) / v == pytest.approx(case["restitution"], abs=2e-3)
    elif case["angle"] == 0 and case["kind"] == "floor":
        assert theirs[0, 1] / v == pytest.approx(case["restitution"], abs=2e-3)
    elif case["rotation"] and case["angle"] > 0:  # the impact really spun the discs
        assert abs(theirs[0, 2]) > 0.02 * v
