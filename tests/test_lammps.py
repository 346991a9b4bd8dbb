"""The Coulomb-spring law against LAMMPS gran/hooke/history, contact by contact: this really
runs /usr/bin/lmp (benchmarks/lammps_crosscheck.py writes the inputs and reads the dumps)."""

import importlib.util
from pathlib import Path

import pytest

_path = Path(__file__).resolve().parents[1] / "benchmarks" / "lammps_crosscheck.py"
_spec = importlib.util.spec_from_file_location("lammps_crosscheck", _path)
crosscheck = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(crosscheck)


@pytest.mark.parametrize("name", ["oblique", "oblique45", "oblique60", "slide"])
def test_coulomb_spring_matches_lammps(make_sim, name):
    """oblique45/60 are unclipped: with the friction capped at mu max(F_n, 0) instead of LAMMPS's
    mu |F_n| they differ from LAMMPS by 3.6e-2 and 3.9e-2; with it by 4.6e-4 and 4.9e-4."""
    case = crosscheck.CASES[name]
    ours = crosscheck.run_taichi_pile(name, make_sim(crosscheck.material(case)))
    theirs = crosscheck.run_lammps(name)
    row = crosscheck.compare(name, ours, theirs)
    assert row["relative difference"] < 1e-3
    if name == "oblique":  # the collision really happened: rebound ratio about e = 0.5
        assert (theirs[1, 2] - theirs[0, 2]) / 2.0 == pytest.approx(0.5, abs=0.01)
    elif name == "slide":  # and the slide stopped at v0^2 / (2 mu g) in both
        assert theirs[0, 0] == pytest.approx(1.0 / (2 * case["mu"] * crosscheck.G), rel=1e-3)
