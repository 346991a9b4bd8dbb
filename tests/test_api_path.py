"""The README's path from Python and the command line: a run's pile back in a Simulation
(tp.Simulation.from_run), tp.render(run), dir(tp), the drum's default centre, and the
package's warnings and output (one line each, no Taichi banner, --quiet quiet)."""

import os
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import taichi_pile as tp
from conftest import config, small_deposition

ROOT = Path(__file__).resolve().parent.parent
N = 12


@pytest.fixture(scope="module")
def pile(tmp_path_factory):
    return small_deposition(tmp_path_factory.mktemp("api") / "pile", N, 0.3)


def test_from_run_loads_the_final_pile_with_its_contacts(pile):
    final = pile.final
    sim = tp.Simulation.from_run(pile)
    assert sim.n_discs == N and sim.time == final.time and sim.step_count == final.step
    snap = sim.snapshot()
    assert np.array_equal(snap.position, final.position) and np.array_equal(snap.radius, final.radius)
    key = lambda c: sorted(zip(c.i.tolist(), c.j.tolist(), c.static.tolist()))  # noqa: E731
    assert key(snap.contacts) == key(final.contacts) and len(final.contacts) >= N
    # the settled pile stays where it is: its static springs go on loaded
    sim.advance(2000)
    moved = np.hypot(*(sim.snapshot().position - final.position).T).max()
    assert moved < 1e-4 and sim.time == pytest.approx(final.time + 2000 * pile.config.dt)
    # a frame by its time (the nearest), from the run directory's path
    k = len(pile.snapshots) // 2
    early = tp.Simulation.from_run(str(pile.path), time=pile.snapshots.times[k] + 0.01)
    assert early.n_discs == pile.snapshots[k].n_discs and early.time == pytest.approx(pile.snapshots[k].time)


def test_render_of_a_run_draws_its_final_pile(pile):
    image = tp.render(pile, width=320)
    assert image.shape == (180, 320, 3) and np.array_equal(image, tp.render(pile.final, width=320))
    moved = tp.render(pile, width=320, colour_by="displacement")  # since the frame before the final
    frames = pile.snapshots
    assert frames[-1].time == pile.final.time
    assert np.array_equal(moved, tp.render(pile.final, width=320, colour_by="displacement",
                                           previous=frames[-2]))


def test_dir_lists_the_whole_api():
    names = dir(tp)
    for name in ("Simulation", "deposit", "init", "load_run", "render", "write_movie", "export", "analysis"):
        assert name in names and name in tp.__all__


def test_the_drum_frame_fills_in_the_drums_default_centre():
    from taichi_pile.viz.camera import drum_frame

    cfg = tp.Config().replace(container={"kind": "drum", "radius": 0.3, "omega": 0.5},
                              deposition={"drop_point": [0.1, 0.5]})
    frame = drum_frame("drum", cfg)
    assert frame.centre == (0.1, 0.5) and frame.omega == 0.5


@pytest.mark.parametrize("changes, remedies", [
    ({}, None),  # the paper's own parameters: known safe, silent
    ({"material": {"mu_s": 0.8, "mu_d": 0.6}}, None),  # friction does not change C
    ({"dt": 1.2e-5}, ["lower dt", "gamma_t"]),
    ({"rotation": True}, ["lower dt", "gamma_t", "turn rotation off"]),
])
def test_the_worst_case_warning_names_only_remedies_that_apply(changes, remedies):
    from taichi_pile.config import warn_worst_case

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        rep = warn_worst_case(tp.Config().replace(**changes))
    assert rep.c_worst > 0.3  # every case has a worst case above the limit
    if remedies is None:
        assert not caught
        return
    (w,) = caught
    text = str(w.message)
    assert all(r in text for r in remedies)
    assert ("rotation" in text) == ("turn rotation off" in remedies)


def _python(*args, timeout=300):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("ENABLE_TAICHI_HEADER_PRINT", None)
    return subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=timeout)


def test_a_warning_from_the_api_is_one_line_without_a_file():
    code = ("import taichi_pile as tp\nfrom taichi_pile.config import warn_worst_case\n"
            "warn_worst_case(tp.Config().replace(rotation=True))\n")
    p = _python("-c", code)
    assert p.returncode == 0 and p.stdout == ""
    lines = p.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("taichi-pile: warning: dt = 1e-05 s: the largest disc")
    assert ".py" not in p.stderr and "[Taichi]" not in p.stderr


def test_the_command_line_prints_no_taichi_banner_and_quiet_is_quiet(tmp_path):
    p = _python("-m", "taichi_pile.cli", "--help")
    assert p.returncode == 0 and "[Taichi]" not in p.stdout + p.stderr and "usage: taichi-pile" in p.stdout
    cfg = config(deposition={"n_discs": 4, "drop_point": [0.0, 0.2], "interval": 0.05},
                 output={"snapshot_every": 0.05, "fps": 10, "movie_dir": str(tmp_path / "movies")})
    cfg.to_toml(tmp_path / "q.toml")
    p = _python("-m", "taichi_pile.cli", "run", str(tmp_path / "q.toml"), "--out", str(tmp_path / "q"), "--quiet")
    out = p.stdout + p.stderr
    assert p.returncode == 0, out
    assert "[Taichi]" not in out and "Starting on arch" not in out and "warning" not in out
    assert all(line.strip() for line in out.splitlines())  # no blank lines
    assert (tmp_path / "movies/q.mp4").exists() and "movie:" in p.stdout


def test_deposit_overwrite_replaces_only_a_run(pile, tmp_path):
    import shutil

    out = tmp_path / "again"
    shutil.copytree(pile.path, out)
    cfg = pile.config.replace(deposition={"n_discs": 3})
    with pytest.raises(tp.RunError, match=r"again: a run already exists here.*overwrite=True"):
        tp.deposit(cfg, out=out, progress=False)
    assert tp.load_run(out).final.n_discs == N  # untouched
    run = tp.deposit(cfg, out=out, progress=False, overwrite=True)
    assert run.final.n_discs == 3 and len(run.timeseries) == len(run.snapshots)
    assert not (out / "frames" / f"{len(run.snapshots):06d}.npz").exists()  # no frame of the old run left
    other = tmp_path / "notes"
    other.mkdir()
    (other / "keep.txt").write_text("mine")
    with pytest.raises(tp.RunError, match=r"notes: overwrite only replaces a run directory"):
        tp.deposit(cfg, out=other, progress=False, overwrite=True)
    assert (other / "keep.txt").read_text() == "mine"


def test_no_eta_from_the_compiling_first_percent_and_the_sweep_has_one():
    import io

    from taichi_pile.experiments.sweep import _eta
    from taichi_pile.progress import ProgressBar

    stream = io.StringIO()
    bar = ProgressBar(100.0, label="deposition", stream=stream, interval=0.0)
    bar.update(0.5)  # the first half percent: the kernels compiling, no ETA to trust
    bar.update(50.0)
    first, second = stream.getvalue().split("\r")[1:]
    assert first.endswith("ETA --:--") and not second.endswith("ETA --:--")
    # a sweep: 2 of 5 runs made in (about) no time so far, 1 cached: an ETA for the 2 left
    import time

    rows = {0: {"status": "ran"}, 1: {"status": "cached"}, 2: {"status": "ran"}}
    text = _eta(time.perf_counter() - 10.0, rows, [None] * 5)
    assert text.startswith("elapsed 00:1") and text.endswith("ETA 00:10")
    assert _eta(time.perf_counter(), {0: {"status": "cached"}}, [None] * 2).endswith("ETA --:--")


@pytest.mark.parametrize("changes, note", [
    ({}, "the paper's parameters reach C = 0.27 safely"),  # the README's run: nothing to act on
    ({"dt": 1.2e-5}, "consider a smaller dt or gamma_t"),  # worse than the paper's: the remedies
])
def test_the_run_time_stability_warning_says_when_the_configuration_is_the_papers_safe_kind(
        make_sim, changes, note):
    """Above C = 0.15 a run warns (docs/MODEL.md section 6); for a configuration no worse than
    the paper's, whose runs reach 0.27 and never stop, it says so instead of naming remedies."""
    sim = make_sim(config(**changes), capacity=4)
    sim.add_disc((0.0, 0.5), 0.01)
    sim.stepper.max_c[None] = 0.2  # as a disc's index after a stretch of stepping
    with pytest.warns(RuntimeWarning, match=r"reached stability index C = 0\.200 \(> 0\.15") as caught:
        sim.advance(1)
    assert note in str(caught[0].message)
