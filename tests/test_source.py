"""deposition.source: the point source of the paper, unchanged, and the rained piles' line
and sieve (config/deposition.py release_plan, config Deposition)."""

import math

import numpy as np
import pytest

import taichi_pile as tp
from taichi_pile.experiments.deposition import release_plan


def test_point_source_releases_where_it_always_did():
    """The diameters and offsets of seed 0 and 7, as recorded before the sources existed
    (bit for bit), and the same with source = "point" written out."""
    recorded = {0: ([0.0372936590562509, 0.02444253498173546, 0.016434073337766815],
                    [7.794775825562687e-05, 1.142761004124526e-05, 6.018161737839443e-05], 0.0003166449420687802),
                7: ([0.03687834133116334, 0.04640248303393515, 0.04214899915858178],
                    [5.4028190200694826e-05, -7.761455113646315e-05, -6.21804533405745e-05], 0.0005230538711743921)}
    for seed, (d3, o3, total) in recorded.items():
        for cfg in (tp.Config().replace(seed=seed), tp.Config().replace(seed=seed, deposition={"source": "point"})):
            d, o = release_plan(cfg)
            assert d[:3].tolist() == d3 and o[:3].tolist() == o3 and float(o.sum()) == total


@pytest.mark.parametrize("source, std", [("line", 1 / math.sqrt(12)), ("sieve", 1 / math.sqrt(24))])
def test_rain_has_the_width_and_shape_of_its_source(source, std):
    """20,000 discs: every offset within the width W, mean 0 within 0.02 W, standard deviation
    W / sqrt(12) (uniform) or W / sqrt(24) (triangle) within 3 %; the sieve's histogram is the
    triangle 4 / W^2 (W/2 - |x|) within 5 % of its peak 2 / W in every tenth; same diameters as the point."""
    cfg = tp.Config().replace(deposition={"n_discs": 20000, "source": source, "source_width": 0.8})
    d, o = release_plan(cfg)
    width = 0.8
    assert np.abs(o).max() <= width / 2
    assert abs(o.mean()) < 0.02 * width
    assert o.std() == pytest.approx(std * width, rel=0.03)
    assert np.array_equal(d, release_plan(cfg.replace(deposition={"source": "point"}))[0])
    if source == "sieve":
        hist, edges = np.histogram(o, bins=10, range=(-width / 2, width / 2), density=True)
        mid = 0.5 * (edges[1:] + edges[:-1])
        assert np.abs(hist - 4 / width**2 * (width / 2 - np.abs(mid))).max() < 0.05 * 2 / width


def test_unset_width_is_the_base_of_the_expected_pile():
    """source_width unset: 2 L with L^2 tan(angle) = n pi <D^2> / 4 / 0.83; the paper's 600
    discs of 0.015-0.05 m at 40 deg: <D^2> = (a^2 + ab + b^2) / 3, so 2 L = 1.77 m
    (docs/results.md measures 1.84 m for the paper's pile)."""
    dep = tp.Config().replace(deposition={"source": "sieve"}).deposition
    a, b = 0.015, 0.05
    area = 600 * math.pi * (a * a + a * b + b * b) / 3 / 4 / 0.83
    assert dep.rain_width() == pytest.approx(2 * math.sqrt(area / math.tan(math.radians(40))), rel=1e-12)
    assert dep.rain_width() == pytest.approx(1.77, abs=0.01)


@pytest.mark.parametrize("changes, key", [
    ({"source": "shower"}, "deposition.source"),
    ({"source": "line", "source_width": -1.0}, "deposition.source_width"),
    ({"source": "sieve", "source_angle": 90.0}, "deposition.source_angle"),
])
def test_bad_source_is_one_line_naming_the_key(changes, key):
    with pytest.raises(tp.ConfigError) as err:
        tp.Config().replace(deposition=changes)
    assert str(err.value).startswith(key + ":") and "\n" not in str(err.value)


def test_a_line_that_reaches_a_wall_is_refused():
    """A line 0.5 m wide at 0.8 m inside a box 0.5 m wide (walls 1 m high) would release discs
    into its walls; 0.4 m leaves 0.05 m, more than the largest radius 0.025 m."""
    with pytest.raises(tp.ConfigError, match=r"^deposition.source_width: .*would touch the box's wall"):
        tp.Config().replace(container={"kind": "box", "width": 0.5},
                            deposition={"source": "line", "source_width": 0.5, "drop_point": [0.0, 0.8]})
    tp.Config().replace(container={"kind": "box", "width": 0.5},
                        deposition={"source": "line", "source_width": 0.4, "drop_point": [0.0, 0.8]})


def test_a_rained_deposition_releases_at_the_planned_points(tmp_path, make_sim):
    """A tiny line-source run: each disc is in the frame of its release at (x0 + offset, h0)
    exactly (the frames are written at the releases, before the disc has moved)."""
    cfg = tp.Config().replace(seed=4, deposition={"n_discs": 4, "source": "line", "source_width": 0.4,
                                                  "drop_point": [0.0, 0.3], "final_settle_max": 0.05},
                              output={"snapshot_every": 0.1})
    run = tp.deposit(cfg, out=tmp_path / "run", progress=False, simulation=make_sim(cfg, capacity=4))
    _, offsets = release_plan(cfg)
    for k in range(4):
        frame = run.snapshots[k]
        assert frame.n_discs == k + 1
        assert frame.position[k].tolist() == pytest.approx([offsets[k], 0.3], abs=1e-6)  # float32 frames
