"""A pile as the start of the next run: tp.deposit(cfg, start_from=RUN_DIR) drops new discs
onto the final pile of a complete run; the old discs keep their ids and their contact history."""

import numpy as np
import pytest

import taichi_pile as tp
from conftest import config


@pytest.fixture(scope="module")
def layered(tmp_path_factory):
    root = tmp_path_factory.mktemp("layers")
    coarse = config(deposition={"n_discs": 30, "drop_point": [0.0, 0.6], "interval": 0.05, "jitter": 0.02,
                                "diameters": {"distribution": "uniform", "min": 0.03, "max": 0.05}})
    base = tp.deposit(coarse, out=root / "coarse", progress=False)
    assert base.summary["stopped_early"] is None and base.final.n_discs == 30
    fine = config(deposition={"n_discs": 6, "drop_point": [0.0, 0.5], "interval": 0.05,
                              "diameters": {"distribution": "mono", "value": 0.016}})
    top = tp.deposit(fine, out=root / "fine", progress=False, start_from=base.path)
    return base, top


def test_the_old_pile_starts_the_new_run_with_its_ids_and_history(layered):
    base, top = layered
    old, first = base.final, top.snapshots[0]
    n = old.n_discs
    assert first.time == 0.0 and np.array_equal(first.position[:n].astype(np.float32),
                                                old.position.astype(np.float32))
    assert list(first.order[:n]) == list(range(n))
    key = lambda c: {(a, b): (d, s) for a, b, d, s in zip(c.i, c.j, c.delta_t, c.static)}
    before, after = key(old.contacts), key(first.contacts)
    assert len(before) >= 8 and set(after) == set(before)
    for k, (d, s) in before.items():  # display frames are float32
        assert after[k][1] == s and after[k][0] == pytest.approx(d, rel=1e-6, abs=1e-12)
    assert top.manifest["start_from"]["discs"] == n


def test_the_new_discs_land_on_the_old_pile(layered):
    base, top = layered
    n = base.final.n_discs
    f = top.final
    assert top.summary["settled"] and f.n_discs == n + 6
    first_new = n  # its contacts name old discs: it rests on the coarse pile
    c = f.contacts
    partners = set(c.i[c.j == first_new].tolist()) | set(c.j[c.i == first_new].tolist())
    assert any(0 <= p < n for p in partners), partners


def test_a_start_from_in_another_material_is_refused_naming_the_keys(layered, tmp_path, capsys):
    """The world has one disc material: the old pile would silently take the new one."""
    from taichi_pile.cli import main

    base, _ = layered
    out = tmp_path / "slippery"
    assert main(["run", "--out", str(out), "--quiet", "--start-from", str(base.path), "--set",
                 "deposition.n_discs=1", "material.mu_s=0.02", "material.mu_d=0.01", "output.movie=false"]) == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("taichi-pile: error: start_from:") and str(base.path) in err
    assert "material.mu_s = 0.5 there, 0.02 here" in err and "material.mu_d = 0.4 there, 0.01 here" in err
    assert "k_n" not in err and not out.exists()  # refused before anything was written


def test_a_start_from_into_a_narrower_periodic_x_is_refused(tmp_path):
    """The issue's open pile started from in a narrower periodic domain blew apart, with only
    a RuntimeWarning; refused before anything is built (a run directory written by hand)."""
    from taichi_pile.io.rundir import RunWriter

    n = 5
    pos = np.column_stack([np.linspace(-0.2, 0.2, n), np.full(n, 0.01)])
    snap = tp.Snapshot(0.0, pos, np.zeros((n, 2)), np.zeros(n), np.zeros(n), np.full(n, 0.01),
                       np.full(n, 1e-3), np.arange(n), np.zeros((n, 2)))
    with RunWriter(tmp_path / "open", {"config": tp.Config().to_dict()}) as writer:
        writer.add_frame(snap)
        writer.finish(snap, {"n_discs": n})
    narrow = config(domain={"periodic_x": 0.3}, deposition={"n_discs": 1, "drop_point": [0.15, 0.3]})
    with pytest.raises(tp.RunError, match=r"^domain.periodic_x: the pile of .*open spans x from -0.21 to 0.21 m"):
        tp.deposit(narrow, out=tmp_path / "wrapped", progress=False, start_from=tmp_path / "open")
    assert not (tmp_path / "wrapped").exists()
