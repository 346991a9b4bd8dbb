"""Damaged run directories: a truncated, corrupt or deleted file of a run (a frame, final.npz,
the checkpoint, manifest.json, summary.json) gives one line naming it and exit status 2 in
every command that reads it, never a traceback and never a result that looks complete.

A few fixed cases first (each failed with a zipfile.BadZipFile traceback before), then a
property test (hypothesis) over random damage to any file of a complete and of an
interrupted run, and every command that reads a run directory."""

import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import taichi_pile as tp
from conftest import config, pooled_sim
from taichi_pile.cli import main
from taichi_pile.engine import simulation as simulation_module
from taichi_pile.experiments import deposition

CFG = config(deposition={"n_discs": 3, "drop_point": [0.0, 0.15], "interval": 0.02, "final_settle_max": 0.2},
             output={"snapshot_every": 0.05, "movie": False, "checkpoint_every": 1e-6})
# the property test: how many damaged directories it tries (each with one command)
EXAMPLES = 150


@pytest.fixture(scope="module")
def runs(tmp_path_factory, _sim_pool):
    """A complete run, and one interrupted after a few checkpoints (it has checkpoint.npz)."""
    root = tmp_path_factory.mktemp("damaged")
    capacity = CFG.deposition.n_discs
    complete = tp.deposit(CFG, out=root / "complete", progress=False,
                          simulation=pooled_sim(_sim_pool, CFG, capacity))
    checkpoint = deposition._Deposition.checkpoint

    def stop_after_some(self, wall):  # a run stopped as SIGINT stops it, after its checkpoint
        checkpoint(self, wall)
        if self.writer.frame_count >= 3:
            raise KeyboardInterrupt

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(deposition._Deposition, "checkpoint", stop_after_some)
        with pytest.raises(KeyboardInterrupt):
            tp.deposit(CFG, out=root / "interrupted", progress=False,
                       simulation=pooled_sim(_sim_pool, CFG, capacity))
    interrupted = root / "interrupted"
    assert complete.complete and len(complete.snapshots) >= 4
    assert (interrupted / "checkpoint.npz").exists()
    return complete.path, interrupted


def _files(run_dir: Path) -> list[str]:
    return sorted(str(p.relative_to(run_dir)) for p in run_dir.rglob("*") if p.is_file())


class _Started(Exception):
    """Raised instead of building a Simulation: the command has read and checked its files."""


def _no_simulation(*args, **kwargs):
    raise _Started


def _command(name: str, run_dir: Path, work: Path):
    """Run one reading command on run_dir; returns 0 or 2 (2 from main's one-line errors)."""
    d = str(run_dir)
    if name == "load_run":  # the API: every part of the run that load_run checks, read
        try:
            run = tp.load_run(d)
            run.final, run.summary, list(run.snapshots)
        except tp.RunError as exc:
            print(f"taichi-pile: error: {exc}", file=__import__("sys").stderr)
            return 2
        return 0
    if name == "timeseries":  # Run.timeseries: the file checked against the manifest's digest
        try:
            tp.load_run(d).timeseries
        except tp.RunError as exc:
            print(f"taichi-pile: error: {exc}", file=__import__("sys").stderr)
            return 2
        return 0
    if name == "Simulation.load":
        try:
            tp.Simulation.load(run_dir / "checkpoint.npz")
        except tp.RunError as exc:
            print(f"taichi-pile: error: {exc}", file=__import__("sys").stderr)
            return 2
        return 0
    argv = {
        "movie": ["movie", d, "--out", str(work / "m.mp4"), "--width", "64"],
        "still": ["still", d, "--out", str(work / "s.png"), "--width", "64"],
        "still-time": ["still", d, "--out", str(work / "s.png"), "--width", "64", "--time", "0.1"],
        "analyze": ["analyze", d],
        "report": ["report", d, "--width", "64"],
        "export": ["export", d, "--format", "xyz", "--out", str(work / "e.xyz")],
        "start-from": ["run", "--out", str(work / "next"), "--quiet", "--start-from", d,
                       "--set", "deposition.n_discs=1", "output.movie=false"],
        "resume": ["run", "--resume", d, "--quiet", "--no-movie"],
    }[name]
    return main(argv)


# the files a command must read: real damage to one of them must be refused (exit 2)
MUST_READ = {
    # load_run reads the manifest, the frames, the final state and the summary; timeseries.csv
    # is read on demand by Run.timeseries (the report's plots), which checks it against the
    # digest in the manifest, and neither load_run nor movie reads it
    "load_run": lambda f: f != "timeseries.csv",
    "timeseries": lambda f: f in ("manifest.json", "timeseries.csv"),
    "movie": lambda f: f not in ("summary.json", "timeseries.csv"),
    "export": lambda f: f == "manifest.json" or f.startswith("frames/"),
    "still": lambda f: f in ("manifest.json", "final.npz"),
    "still-time": lambda f: f == "manifest.json",
    "analyze": lambda f: f in ("manifest.json", "final.npz"),
    "report": lambda f: f in ("manifest.json", "final.npz"),
    "start-from": lambda f: f in ("manifest.json", "final.npz"),
    "resume": lambda f: f == "checkpoint.npz",
    "Simulation.load": lambda f: f == "checkpoint.npz",
}
COMPLETE_COMMANDS = ["load_run", "timeseries", "movie", "still", "still-time", "analyze", "export", "start-from"]
INTERRUPTED_COMMANDS = ["resume", "Simulation.load"]


def _same_content(original: Path, damaged: Path) -> bool:
    """Whether a damaged file still holds what the original held (damage in bytes that carry
    no data: a zip header's date, JSON whitespace)."""
    if not damaged.exists():
        return False
    if original.suffix == ".json":
        try:
            return json.loads(damaged.read_text()) == json.loads(original.read_text())
        except ValueError:
            return False
    try:
        with np.load(damaged) as a, np.load(original) as b:
            return set(a.files) == set(b.files) and all(np.array_equal(a[k], b[k]) for k in b.files)
    except Exception:
        return False


def _damage(path: Path, kind: str, where: float, data: bytes) -> None:
    raw = path.read_bytes()
    at = int(where * len(raw))
    if kind == "delete":
        path.unlink()
    elif kind == "truncate":
        path.write_bytes(raw[:min(at, len(raw) - 1)])
    elif kind == "flip":  # bits flipped at a few places from `at`
        b = bytearray(raw)
        for k, x in enumerate(data):
            b[(at + 37 * k) % len(b)] ^= x or 1
        path.write_bytes(bytes(b))
    else:  # "overwrite": a run of bytes replaced
        path.write_bytes(raw[:at] + data + raw[at + len(data):])


def _check(capsys, name: str, rel: str, outcome, must_fail: bool) -> None:
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    if outcome == 2:
        lines = [line for line in err.splitlines() if line.startswith("taichi-pile: error:")]
        assert len(lines) == 1, err
        assert rel in lines[0], f"{name} on damaged {rel}: {lines[0]}"
    else:
        assert outcome in (0, "started"), outcome
        assert not must_fail, f"{name} worked with {rel} damaged: a result that looks complete"


def _run_damaged(capsys, pristine: Path, rel: str, kind: str, where: float, data: bytes, name: str):
    work = Path(tempfile.mkdtemp(dir=pristine.parent))
    try:
        run_dir = work / pristine.name
        shutil.copytree(pristine, run_dir)
        _damage(run_dir / rel, kind, where, data)
        harmless = _same_content(pristine / rel, run_dir / rel)
        capsys.readouterr()
        with pytest.MonkeyPatch.context() as mp:
            # the commands that go on to simulate stop once a Simulation would be built
            mp.setattr(simulation_module.Simulation, "__init__", _no_simulation)
            try:
                outcome = _command(name, run_dir, work)
            except _Started:
                outcome = "started"
        _check(capsys, name, rel, outcome, MUST_READ[name](rel) and not harmless)
        return outcome
    finally:
        shutil.rmtree(work)


# ---- fixed cases ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name, rel", [
    ("load_run", "final.npz"), ("load_run", "frames/000002.npz"), ("movie", "final.npz"),
    ("movie", "frames/000002.npz"), ("export", "frames/000001.npz"), ("start-from", "final.npz"),
    ("report", "final.npz"), ("report", "manifest.json"),
])
def test_a_truncated_frame_or_final_state_is_one_line_naming_it(runs, capsys, rel, name):
    assert _run_damaged(capsys, runs[0], rel, "truncate", 0.5, b"", name) == 2


@pytest.mark.parametrize("name", ["resume", "Simulation.load"])
def test_a_truncated_checkpoint_is_one_line_naming_it(runs, capsys, name):
    assert _run_damaged(capsys, runs[1], "checkpoint.npz", "truncate", 0.7, b"", name) == 2


def test_analyze_and_still_refuse_a_corrupt_final_state(runs, capsys):
    for name in ("analyze", "still"):
        assert _run_damaged(capsys, runs[0], "final.npz", "overwrite", 0.4, b"\x00" * 40, name) == 2


def test_a_frame_that_decodes_but_differs_from_its_checksum_is_refused(runs, tmp_path):
    """Damage the zip's CRC does not see (the entry's date) is caught by the manifest's SHA-256."""
    run_dir = tmp_path / "run"
    shutil.copytree(runs[0], run_dir)
    path = run_dir / "frames" / "000001.npz"
    raw = bytearray(path.read_bytes())
    raw[10] ^= 0x01  # the first local header's modification time
    path.write_bytes(bytes(raw))
    with np.load(path) as data:  # numpy still reads it
        assert "position" in data.files
    with pytest.raises(tp.RunError, match=r"000001\.npz: damaged snapshot frame.*checksum"):
        tp.load_run(run_dir).snapshots[1]


def test_a_manifest_edited_into_other_valid_json_is_refused(runs, tmp_path):
    run_dir = tmp_path / "run"
    shutil.copytree(runs[0], run_dir)
    path = run_dir / "manifest.json"
    manifest = json.loads(path.read_text())
    manifest["frames"][1]["time"] += 1.0
    path.write_text(json.dumps(manifest))
    with pytest.raises(tp.RunError, match=r"manifest\.json: corrupt \(its content does not match its checksum"):
        tp.load_run(run_dir)


def test_the_movie_helper_process_reports_a_damaged_frame_in_one_line(runs, tmp_path):
    """The second rendering process reads the odd blocks of frames itself."""
    from taichi_pile.viz.movie_frames import BLOCK, movie_frames
    from taichi_pile.viz.scene import Scene

    run_dir = tmp_path / "run"
    shutil.copytree(runs[0], run_dir)
    run = tp.load_run(run_dir)
    scene = Scene.of(run, 64)
    t = run.snapshots.times
    (run_dir / "frames" / "000003.npz").write_bytes(b"PK\x03\x04 cut short")
    # the first block of frames shows frame 0 (this process), the second frame 3 (the helper's)
    times = [t[0]] * BLOCK + [t[3]] * BLOCK
    frames = movie_frames(scene, times, {}, 2, take_over=False)
    with pytest.raises(tp.RunError, match=r"frames/000003\.npz: not a readable snapshot frame") as info:
        for _ in frames:
            pass
    assert "\n" not in str(info.value)


def test_the_checkpoint_records_the_time_series_of_its_frames_and_resume_checks_it(runs, tmp_path, capsys):
    """The checkpoint's manifest holds the digest of timeseries.csv as it was then (the header
    and a row for each frame it lists; rows of later frames may follow). A resume refuses that
    part damaged, naming the file; with the file deleted it makes those rows again from the
    frames and ends with the time series of the run never interrupted, byte for byte."""
    import hashlib

    from taichi_pile.engine.checkpoint import read_extra
    from test_timeseries import _changed_digit

    manifest = json.loads(str(read_extra(runs[1] / "checkpoint.npz")["deposition"]))["manifest"]
    digest = manifest["timeseries_digest"]
    data = (runs[1] / "timeseries.csv").read_bytes()
    head = data[:digest["bytes"]]
    assert hashlib.sha256(head).hexdigest() == digest["sha256"]
    assert head.count(b"\n") == 1 + len(manifest["frames"]) and head.endswith(b"\n")
    run_dir = tmp_path / "interrupted"
    shutil.copytree(runs[1], run_dir)
    path = run_dir / "timeseries.csv"
    path.write_bytes(_changed_digit(head) + data[len(head):])  # a number of a listed frame's row
    capsys.readouterr()
    assert main(["run", "--resume", str(run_dir), "--quiet", "--no-movie"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and f"{path}: damaged" in err, err
    path.unlink()
    assert main(["run", "--resume", str(run_dir), "--quiet", "--no-movie"]) == 0
    assert path.read_bytes() == (runs[0] / "timeseries.csv").read_bytes()
    resumed = tp.load_run(run_dir)
    assert resumed.manifest["timeseries_digest"] == tp.load_run(runs[0]).manifest["timeseries_digest"]
    assert len(resumed.timeseries) == len(resumed.snapshots)


def test_resume_refuses_a_listed_frame_deleted_or_changed(runs, capsys):
    """The checkpoint's manifest records each frame's size and SHA-256."""
    from taichi_pile.engine.checkpoint import read_extra

    listed = json.loads(str(read_extra(runs[1] / "checkpoint.npz")["deposition"]))["manifest"]["frames"]
    assert len(listed) >= 3 and all("sha256" in e and e["bytes"] > 0 for e in listed)
    rel = listed[1]["file"]
    for kind in ("delete", "overwrite"):
        assert _run_damaged(capsys, runs[1], rel, kind, 0.5, b"\xff\xfe", "resume") == 2


# ---- the property test ---------------------------------------------------------------------------


@st.composite
def damaged_directories(draw, runs):
    interrupted = draw(st.booleans())
    pristine = runs[1] if interrupted else runs[0]
    rel = draw(st.sampled_from(_files(pristine)))
    kind = draw(st.sampled_from(["delete", "truncate", "flip", "overwrite"]))
    where = draw(st.floats(0.0, 1.0))
    data = draw(st.binary(min_size=1, max_size=16))
    name = draw(st.sampled_from(INTERRUPTED_COMMANDS if interrupted else COMPLETE_COMMANDS))
    return pristine, rel, kind, where, data, name


def test_every_reading_command_refuses_damage_in_one_line_or_works(runs, capsys):
    """EXAMPLES damaged directories: a file of a complete or interrupted run deleted,
    truncated, bit-flipped or overwritten in part, then one command that reads run
    directories; each exits 2 with one line naming the damaged file, or works, and works only
    when it need not read that file (or the damage left its content as it was)."""
    outcomes = []

    @settings(max_examples=EXAMPLES, deadline=None, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(damaged_directories(runs))
    def check(case):
        pristine, rel, kind, where, data, name = case
        outcomes.append(_run_damaged(capsys, pristine, rel, kind, where, data, name))

    check()
    assert len(outcomes) >= EXAMPLES and 2 in outcomes  # damage was met and refused
