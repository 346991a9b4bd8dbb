"""timeseries.csv: a row a frame, written while the run goes (by the frame writer), read back
as a structured array by Run.timeseries, and the same file when `analyze` writes it afterwards."""

import math

import numpy as np
import pytest

import taichi_pile as tp
from conftest import small_deposition
from taichi_pile.analysis.timeseries import NAMES, read_lines, write_timeseries

N = 20


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return small_deposition(tmp_path_factory.mktemp("ts") / "run", N, 0.4)


def test_a_row_a_frame_with_the_design_columns(run):
    ts = run.timeseries
    assert ts.dtype.names == NAMES == (
        "time", "n_discs", "kinetic_energy", "potential_energy", "height", "width", "angle_left",
        "angle_right", "packing", "coordination", "contacts", "static_fraction", "max_overlap_ratio", "events")
    assert len(ts) == len(run.snapshots) > 10
    assert np.array_equal(ts["time"], run.snapshots.times) and np.all(np.diff(ts["time"]) > 0)
    for name in ("n_discs", "contacts", "events"):
        assert ts[name].dtype == np.int64
    assert np.all(np.diff(ts["events"]) >= 0) and np.all(np.diff(ts["n_discs"]) >= 0)
    assert ts["n_discs"][-1] == N


def test_the_numbers_are_the_snapshots(run):
    ts = run.timeseries
    for k in (1, len(ts) // 2, len(ts) - 1):
        snap = run.snapshots[k]
        assert ts["kinetic_energy"][k] == snap.kinetic_energy()
        y = snap.position[:, 1].astype(float)
        assert ts["potential_energy"][k] == pytest.approx(float(np.sum(snap.mass.astype(float) * 9.81 * y)), rel=1e-12)
        assert ts["contacts"][k] == len(snap.contacts) and ts["n_discs"][k] == snap.n_discs
    # the settled pile: no motion left, a pile as wide as its discs, flanks that slope
    last = ts[-1]
    assert last["kinetic_energy"] < N * run.config.deposition.settle_energy
    assert 0.04 < last["width"] < N * 0.04 and 0.02 < last["height"] < last["width"]
    assert 0.0 < last["coordination"] < 6.0 and 0.0 <= last["static_fraction"] <= 1.0
    # the largest overlap of any frame is at most the run's largest (at any step)
    assert 0 < ts["max_overlap_ratio"].max() <= run.summary["max_overlap_ratio"]
    # in the first frame one disc falls: nothing to measure of a pile
    assert ts["contacts"][0] == 0 and math.isnan(ts["coordination"][0])


def test_events_so_far_agree_with_the_analysis(run):
    from taichi_pile.analysis import COUNTED_KINDS, analyze_run

    result = analyze_run(run)
    counted = sum(result["events"]["summary"][k]["count"] for k in COUNTED_KINDS)
    assert run.timeseries["events"][-1] == counted


def test_analyze_writes_the_same_file_for_a_run_without_one(run, tmp_path):
    import shutil

    written = (run.path / "timeseries.csv").read_text()
    old = tmp_path / "old"
    shutil.copytree(run.path, old)
    (old / "timeseries.csv").unlink()
    with pytest.raises(tp.RunError, match=r"timeseries\.csv: missing .*taichi-pile analyze"):
        tp.load_run(old).timeseries
    write_timeseries(tp.load_run(old))
    assert (old / "timeseries.csv").read_text() == written


def test_a_row_cut_by_a_stop_is_left_out(run, tmp_path):
    text = (run.path / "timeseries.csv").read_text()
    path = tmp_path / "timeseries.csv"
    path.write_text(text + "9.9,1,0.5")  # a writer stopped in the middle of a line
    assert len(read_lines(path)) == len(run.snapshots)
    from taichi_pile.io.rundir import read_csv_table

    assert len(read_csv_table(path)) == len(run.snapshots)


def _changed_digit(data: bytes) -> bytes:
    """data with one digit of its last row changed: the table still reads, with a wrong number."""
    at = data.rstrip(b"\n").rfind(b"\n") + 1
    while not data[at:at + 1].isdigit():
        at += 1
    digit = data[at:at + 1]
    return data[:at] + (b"7" if digit != b"7" else b"3") + data[at + 1:]


def test_the_manifest_holds_the_digest_and_damage_to_one_byte_is_refused_naming_the_file(run, tmp_path):
    import hashlib
    import shutil

    from taichi_pile.io.rundir import read_csv_table

    data = (run.path / "timeseries.csv").read_bytes()
    assert run.manifest["timeseries_digest"] == {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
    assert len(run.timeseries) == len(run.snapshots)  # undamaged: read
    damaged = tmp_path / "damaged"
    shutil.copytree(run.path, damaged)
    path = damaged / "timeseries.csv"
    for name, text in (("a digit", _changed_digit(data)), ("a row more", data + data[data.rstrip(b"\n").rfind(b"\n") + 1:]),
                       ("a row less", data[:data.rstrip(b"\n").rfind(b"\n") + 1])):
        path.write_bytes(text)
        assert len(read_csv_table(path)) >= len(run.snapshots) - 1, name  # still a readable table
        loaded = tp.load_run(damaged)  # load_run does not read it: only Run.timeseries does
        with pytest.raises(tp.RunError) as info:
            loaded.timeseries
        message = str(info.value)
        assert message.startswith(f"{path}: damaged") and "\n" not in message, name
    path.write_bytes(data)  # put back: read again
    assert np.array_equal(tp.load_run(damaged).timeseries["time"], run.snapshots.times)
    # a file remade by `analyze` from the frames (deleted, say) is the one the run wrote
    path.unlink()
    write_timeseries(tp.load_run(damaged))
    assert path.read_bytes() == data
    assert np.array_equal(tp.load_run(damaged).timeseries["time"], run.snapshots.times)
