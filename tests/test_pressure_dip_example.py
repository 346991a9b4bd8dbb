"""examples/pressure_dip.py: the dip of the seeds' mean profile."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "pressure_dip.py"


def load_example():
    spec = importlib.util.spec_from_file_location("pressure_dip", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_mean_profile_dip():
    pd = load_example()
    u = pd.U
    hump = np.exp(-u ** 2 / 0.5)  # one peak over the apex: no dip
    out = pd.mean_profile_dip(hump)
    assert out["mean_profile_dip"] == pytest.approx(0.0, abs=1e-12)
    assert out["mean_profile_peak_at"] == pytest.approx(0.0)
    # two humps at u = +-0.3 with 0.8 of their height between them
    two = np.exp(-(u - 0.3) ** 2 / 0.02) + np.exp(-(u + 0.3) ** 2 / 0.02)
    two = two / two.max()
    centre = two[np.argmin(np.abs(u))]
    out = pd.mean_profile_dip(two)
    assert out["mean_profile_dip"] == pytest.approx(1.0 - centre, rel=1e-9) and out["mean_profile_dip"] > 0.5
    assert abs(out["mean_profile_peak_at"]) == pytest.approx(0.3, abs=0.02)
    # a peak beyond half the half-width is not the one the dip is measured against
    far = np.exp(-u ** 2 / 0.5) + 2.0 * np.exp(-(u - 1.0) ** 2 / 0.001)
    assert pd.mean_profile_dip(far)["mean_profile_dip"] == pytest.approx(0.0, abs=1e-12)
