"""The command line on a tiny run: a complete run directory, a movie, analysis, still, and
one clear line with exit status 2 for bad input."""

import json

import imageio.v3 as iio
import pytest

import taichi_pile as tp
from taichi_pile.cli import main

TINY = """
[deposition]
n_discs = 6
drop_point = [0.0, 0.6]
interval = 0.1

[output]
snapshot_every = 0.05
fps = 10
"""


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    work = tmp_path_factory.mktemp("cli")
    (work / "tiny.toml").write_text(TINY)
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(work)
        code = main(["run", "tiny.toml", "--out", "runs/tiny", "--quiet",
                     "--set", "material.mu_s=0.6", "seed=3"])
    return work, code


def test_run_writes_a_complete_run_and_a_movie(tiny_run):
    work, code = tiny_run
    assert code == 0
    run = tp.load_run(work / "runs/tiny")
    assert run.complete and run.final.n_discs == 6
    assert run.config.material.mu_s == 0.6 and run.config.seed == 3
    summary = json.loads((work / "runs/tiny/summary.json").read_text())
    assert summary["n_discs"] == 6 and summary["steps"] > 0
    frames = iio.imread(work / "movies/tiny.mp4")
    assert len(frames) == len(run.snapshots)


def test_analyze_and_still(tiny_run, capsys):
    work, _ = tiny_run
    assert main(["analyze", str(work / "runs/tiny")]) == 0
    final = json.loads((work / "runs/tiny/analysis.json").read_text())["final"]
    assert final["n_discs"] == 6 and final["n_pile"] + final["n_apart"] == 6
    assert final["time"] == pytest.approx(tp.load_run(work / "runs/tiny").final.time)
    assert all((work / "runs/tiny" / name).stat().st_size > 0
               for name in ("stress.npz", "stress_field.npz", "base_pressure.csv"))
    assert main(["still", str(work / "runs/tiny"), "--out", str(work / "s.png"), "--width", "320"]) == 0
    assert iio.imread(work / "s.png").shape[1] == 320


@pytest.mark.parametrize("argv, words", [
    (["run", "--set", "material.mu_d=0.9", "--out", "x"], "material.mu_d"),
    (["run", "--set", "material.nonsense=1", "--out", "x"], "material.nonsense"),
    (["run", "missing.toml"], "missing.toml"),
    (["run", "--set", "dt=1e-3", "--out", "x"], "largest dt allowed"),
    (["movie", "no/such/run"], "no/such/run"),
    (["movie", "RUN", "--out", "film.avi"], "film.avi"),
])
def test_bad_input_is_one_clear_line_and_exit_2(tiny_run, capsys, argv, words, tmp_path, monkeypatch):
    work, _ = tiny_run
    monkeypatch.chdir(tmp_path)
    argv = [str(work / "runs/tiny") if a == "RUN" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("taichi-pile: error:") and words in err[0]
    assert not (tmp_path / "x").exists() and not list(tmp_path.glob("film*"))


def test_run_refuses_to_overwrite_a_run(tiny_run, capsys, monkeypatch):
    work, _ = tiny_run
    monkeypatch.chdir(work)
    assert main(["run", "tiny.toml", "--out", "runs/tiny", "--quiet"]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert tp.load_run(work / "runs/tiny").complete  # untouched


def test_movies_are_named_from_their_options_and_never_overwritten(tiny_run, capsys, monkeypatch):
    work, _ = tiny_run
    monkeypatch.chdir(work)
    first = (work / "movies/tiny.mp4").read_bytes()
    argv = ["movie", "runs/tiny", "--colour-by", "displacement", "--width", "160"]
    assert main(argv) == 0
    assert capsys.readouterr().out.strip() == "movies/tiny_displacement.mp4"
    assert (work / "movies/tiny.mp4").read_bytes() == first  # the run's own movie untouched
    made = (work / "movies/tiny_displacement.mp4").stat().st_mtime_ns
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "tiny_displacement.mp4: exists" in err[0] and "--overwrite" in err[0]
    assert (work / "movies/tiny_displacement.mp4").stat().st_mtime_ns == made
    assert main(argv + ["--overwrite"]) == 0
    assert main(["movie", "runs/tiny", "--events", "--force-network", "--width", "160"]) == 0
    assert capsys.readouterr().out.strip().endswith("movies/tiny_forces_events.mp4")


def test_every_option_of_movie_says_what_it_does():
    from taichi_pile.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    movie = sub.choices["movie"]
    silent = [a.option_strings or a.dest for a in movie._actions if not a.help]
    assert not silent and len(movie._actions) > 12


def test_a_run_never_replaces_an_older_movie(tiny_run, capsys, monkeypatch):
    work, _ = tiny_run
    monkeypatch.chdir(work)
    first = (work / "movies/tiny.mp4").read_bytes()
    assert main(["run", "tiny.toml", "--out", "other/tiny", "--quiet"]) == 0  # the same run name
    out, err = capsys.readouterr()
    assert "movie:         movies/tiny-2.mp4" in out
    assert "writing" not in err and "deposition [" not in err  # --quiet: no start line, no bar
    assert (work / "movies/tiny.mp4").read_bytes() == first and (work / "movies/tiny-2.mp4").stat().st_size > 0
