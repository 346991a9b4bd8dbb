"""Nothing silent: every bad value is one ConfigError naming its dotted key, before anything is
written; the CLI prints one line for the project's own errors and lets a bug show its
traceback. The bounds are in docs/validation.md."""

import math

import pytest

import taichi_pile as tp
import taichi_pile.cli as cli
from taichi_pile.cli import main

NAN, INF = math.nan, math.inf


@pytest.mark.parametrize("key, value", [
    ("gravity", [NAN, -9.81]),
    ("gravity", [0.0, -INF]),
    ("gravity", ["0", "-9.81"]),
    ("deposition.drop_point", [NAN, 3.0]),
    ("deposition.drop_point", [0.0, INF]),
    ("deposition.drop_point", [0.0, 1e6]),
    ("deposition.jitter", INF),
    ("deposition.mass", INF),
    ("deposition.density", INF),
    ("material.mu_s", INF),
    ("material.mu_d", INF),
    ("material.eps", INF),
    ("material.k_n", NAN),
    ("material.gamma_t", INF),
    ("material.gamma_t", "papers"),
    ("floor.mu_s", INF),
    ("floor.restitution", NAN),
    ("deposition.settle_energy", INF),
    ("deposition.interval", INF),
    ("deposition.final_settle_max", INF),
    ("deposition.max_wait", 1e-6),
    ("output.snapshot_every", INF),
    ("output.snapshot_every", 1e-6),
    ("seed", -1),
    ("seed", 1.5),
    ("dt", 1e-12),
    ("deposition.n_discs", 10**9),
    ("numerics.max_contacts", 10**6),
    ("numerics.max_neighbours", 10**6),
    ("output.movie", "False"),
    ("output.force_network", "true"),
    ("output.movie_dir", 3),
    ("output.movie_dir", ""),
    ("rotation", 1),
    ("deposition.diameters.values", "0.03"),
])
def test_a_bad_value_is_refused_naming_its_key(key, value):
    with pytest.raises(tp.ConfigError) as err:
        tp.Config().with_values({key: value})
    assert str(err.value).startswith(key + ":")


def test_an_infinite_mono_diameter_is_a_diameter_error_not_a_drop_point_error():
    with pytest.raises(tp.ConfigError, match=r"^deposition\.diameters\.value: must be a finite positive"):
        tp.Config().replace(deposition={"diameters": {"distribution": "mono", "value": INF}})


def test_the_disc_bound_names_the_memory_it_would_take():
    with pytest.raises(tp.ConfigError) as err:
        tp.Config().replace(deposition={"n_discs": 10**9})
    msg = str(err.value)
    per_disc = tp.Config().numerics.bytes_per_disc()
    assert f"{per_disc} bytes a disc" in msg and "32 GiB" in msg
    assert f"at most {32 * 2**30 // per_disc} discs" in msg
    tp.Config().replace(deposition={"n_discs": 32 * 2**30 // per_disc})  # the bound itself is allowed


@pytest.mark.parametrize("pair, key", [
    ("material.mu_s=nan", "material.mu_s"),
    ("material.mu_s=inf", "material.mu_s"),
    ("gravity=[0.0, -inf]", "gravity"),
    ("output.movie=False", "output.movie"),
    ("output.snapshot_every=inf", "output.snapshot_every"),
    ("deposition.drop_point=[0.0, nan]", "deposition.drop_point"),
    ("seed=-3", "seed"),
    ("deposition.n_discs=1000000000", "deposition.n_discs"),
    ("nonsense", "--set 'nonsense'"),
])
def test_cli_refuses_bad_sets_before_writing(pair, key, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--out", "x", "--quiet", "--no-movie", "--set", pair]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"taichi-pile: error: {key}"), err
    assert list(tmp_path.iterdir()) == []  # no run directory, no movie


def test_cli_reports_the_projects_errors_and_lets_a_bug_through(monkeypatch, capsys):
    def stopped(args):
        raise tp.StabilityError("disc 3 at t = 1 s: stability index C = 0.4 > 0.3")

    def bug(args):
        raise ValueError("a bug, not bad input")

    monkeypatch.setattr(cli, "cmd_bench", stopped)
    assert main(["bench", "--quick"]) == 2
    assert capsys.readouterr().err.strip() == "taichi-pile: error: disc 3 at t = 1 s: stability index C = 0.4 > 0.3"
    monkeypatch.setattr(cli, "cmd_bench", bug)
    with pytest.raises(ValueError, match="a bug"):
        main(["bench", "--quick"])
    monkeypatch.setattr(cli, "cmd_bench", lambda args: (_ for _ in ()).throw(OSError("disk on fire")))
    with pytest.raises(OSError):
        main(["bench", "--quick"])


def test_deposit_refuses_a_foreign_simulation_with_a_run_error(make_sim, tmp_path):
    cfg = tp.Config().replace(deposition={"n_discs": 4})
    sim = make_sim(cfg.replace(seed=1), capacity=4)
    with pytest.raises(tp.RunError, match="^simulation: must be empty"):
        tp.deposit(cfg, out=tmp_path / "r", progress=False, simulation=sim)
    assert not (tmp_path / "r").exists()
