"""Sweeps: the sweep file, and two tiny points through a Dask LocalCluster, resumed."""

import csv
import json
from pathlib import Path

import pytest

from taichi_pile.experiments import sweep as sw

TINY = """
[sweep]
name = "tiny"
seeds = [0]
out = "{out}"

[sweep.grid]
"material.mu_s" = [0.5, 0.8]

[base]
deposition = {{ n_discs = 10, interval = 0.05, drop_point = [0.0, 0.5], final_settle_max = 0.5 }}
output = {{ snapshot_every = 0.05, movie = false }}
"""


def test_load_sweep_points_and_errors(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("""
[sweep]
seeds = 3
[sweep.grid]
"material.restitution" = [0.5, 0.9]
[sweep.zip]
"material.mu_s" = [0.2, 0.4, 0.8]
"material.mu_d" = [0.1, 0.3, 0.6]
[base]
deposition = { n_discs = 20 }
""")
    s = sw.load_sweep(f)
    assert len(s.points) == 6 and s.seeds == [0, 1, 2]
    assert s.keys == ["material.restitution", "material.mu_s", "material.mu_d"]
    assert {"material.restitution": 0.9, "material.mu_s": 0.4, "material.mu_d": 0.3} in s.points
    assert s.base.deposition.n_discs == 20 and s.plot_x == "material.restitution"
    assert s.out == Path("runs") / "s"
    assert sw.point_slug(s.points[0], 1) == "material.restitution=0.5_material.mu_s=0.2_material.mu_d=0.1_seed=1"
    bad = tmp_path / "bad.toml"
    bad.write_text('[sweep.zip]\n"material.mu_s" = [0.2, 0.4]\n"material.mu_d" = [0.1]\n')
    with pytest.raises(sw.SweepError, match="same length"):
        sw.load_sweep(bad)
    bad.write_text('[sweep.grid]\n"material.mu_q" = [0.2]\n')
    with pytest.raises(sw.SweepError, match="material.mu_q"):
        sw.load_sweep(bad)
    bad.write_text('[sweep.grid]\n"material.mu_s" = [0.2]\n')  # mu_d = 0.4 > mu_s: refused up front
    with pytest.raises(sw.SweepError, match="mu_d"):
        sw.load_sweep(bad)


def test_aggregate_mean_and_std():
    rows = [{"x": 0.5, "angle_mean": a} for a in (20.0, 22.0, 24.0)] + [{"x": 0.8, "angle_mean": 30.0}]
    agg = sw.aggregate(rows, "x", [])
    assert agg[()] == [(0.5, 22.0, 2.0, 3), (0.8, 30.0, 0.0, 1)]


def test_sweep_two_points_local_cluster_resumed(tmp_path, monkeypatch, taichi_runtime):
    out = tmp_path / "out"
    f = tmp_path / "tiny.toml"
    f.write_text(TINY.format(out=out))
    s = sw.load_sweep(f)
    a, b = s.points
    dir_a = out / "runs" / sw.point_slug(a, 0)
    dir_b = out / "runs" / sw.point_slug(b, 0)
    # point A complete before the sweep starts (as if an earlier sweep was interrupted after it)
    row_a = sw.run_point(s.base.to_dict(), a, 0, str(dir_a))
    assert row_a["status"] == "ran" and (dir_a / "analysis.json").exists()
    mtime_a = (dir_a / "final.npz").stat().st_mtime_ns
    # point B interrupted: a run directory whose manifest is not complete
    (dir_b / "frames").mkdir(parents=True)
    (dir_b / "manifest.json").write_text(json.dumps({"format": "taichi-pile-run", "complete": False, "frames": []}))
    result = sw.run_sweep(f, workers=2, progress=False)
    assert Path(result) == out.resolve()
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert len(rows) == 2
    by_mu = {float(r["material.mu_s"]): r for r in rows}
    assert by_mu[0.5]["status"] == "cached" and by_mu[0.8]["status"] == "ran"
    assert (dir_a / "final.npz").stat().st_mtime_ns == mtime_a  # not run again
    assert json.loads((dir_b / "manifest.json").read_text())["complete"] is True
    for r in rows:
        assert int(r["seed"]) == 0 and int(float(r["n_discs"])) == 10
        assert int(float(r["n_pile"])) + int(float(r["n_apart"])) == 10
        assert 0.0 < float(r["coordination"]) < 6.0
    # the cached row is the analysis of the run made before the sweep
    assert float(by_mu[0.5]["height"]) == pytest.approx(row_a["height"], rel=1e-12)
    assert int(float(by_mu[0.5]["n_pile"])) == row_a["n_pile"]
    assert (out / "angle_vs_material.mu_s.png").stat().st_size > 1000
    # a second start, on an existing cluster given by its address, finds both complete
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster:
        sw.run_sweep(f, scheduler=cluster.scheduler_address, progress=False)
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [r["status"] for r in rows] == ["cached", "cached"]


def test_result_columns_are_the_analysis_schema():
    # the header of results.csv: a file format, kept as it is
    assert sw.RESULT_COLUMNS == [
        "seed", "run", "status", "n_discs", "n_pile", "n_apart", "height", "angle_left", "angle_left_err",
        "angle_right", "angle_right_err", "angle_mean", "packing_fraction", "psi6", "psi6_core",
        "coordination", "coordination_core", "floor_contacts", "rattler_fraction", "static_fraction",
        "fabric_anisotropy", "fabric_direction", "force_std", "floor_dip_ratio",
        "n_avalanches", "n_landslides", "n_rearrangements", "n_craters",
        "dip_ratio", "dip_ratio_1d", "dip_ratio_3d", "dip_ratio_5d", "load_over_weight", "mean_pressure", "wall_time",
    ]
