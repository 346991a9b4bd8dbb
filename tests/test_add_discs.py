"""Simulation.add_discs: arrays in, the same state as add_disc one by one, bad arrays refused
with a message that names the argument."""

import dataclasses
import warnings

import numpy as np
import pytest

import taichi_pile as tp
from conftest import config


def packed_discs(n, seed=3):
    """n polydisperse discs on a jittered lattice, many of them touching (initial contacts)."""
    rng = np.random.default_rng(seed)
    cols = 20
    k = np.arange(n)
    r = rng.uniform(0.0075, 0.025, n)
    pos = np.c_[(k % cols) * 0.036 + rng.uniform(-2e-3, 2e-3, n), 0.03 + (k // cols) * 0.036]
    vel = rng.normal(0.0, 0.2, (n, 2))
    return pos, r, vel


@pytest.mark.parametrize("mode", ["serial", "parallel"])
def test_add_discs_equals_add_disc_one_by_one(make_sim, mode):
    n = 200
    pos, r, vel = packed_discs(n)
    cfg = config(numerics=dict(kernel_mode=mode))
    snaps = []
    for batch in (False, True):
        sim = make_sim(cfg, capacity=256)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            if batch:
                ids = sim.add_discs(pos, r, velocities=vel)
                assert list(ids) == list(range(n))
            else:
                for k in range(n):
                    assert sim.add_disc(pos[k], r[k], velocity=vel[k]) == k
            gear = sim.discs.gear.to_numpy()[:n].copy()
            sim.advance(1000)
        snaps.append((gear, sim.snapshot(), sim.neighbour_builds))
    (g1, a, builds_a), (g2, b, builds_b) = snaps
    overlapping = np.abs(g1[:, 2, :] - 0.5 * 1e-10 * np.array([0.0, -9.81])).max(axis=1) > 1e-15
    assert overlapping.sum() > 20  # discs that start in contact: r2 carries their forces
    assert np.array_equal(g1, g2)
    for name in ("position", "velocity", "force"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.array_equal(a.contacts.delta_t, b.contacts.delta_t) and builds_a == builds_b


def test_add_discs_and_restore_contacts_take_strided_and_fortran_ordered_arrays(make_sim):
    """Fortran-ordered arrays (as a snapshot read from a file holds them) and strided views (every
    other record) give the state that contiguous copies give, in add_discs and restore_contacts."""
    pos, r, vel = packed_discs(120)
    results = []
    for view in (False, True):
        layout = np.asfortranarray if view else np.ascontiguousarray  # Fortran-ordered: not C-ordered
        take = (lambda a: a[::2]) if view else (lambda a: a[::2].copy())  # every other record
        sim = make_sim(config(), capacity=128)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            sim.add_discs(layout(pos), r, velocities=layout(vel))
            sim.advance(100)  # the discs that start in contact still touch
        gear = sim.discs.gear.to_numpy()[:120].copy()
        s = sim.snapshot()
        assert len(s.contacts) > 40
        fresh = make_sim(config(), capacity=129)  # another pooled world than sim's
        fresh.add_discs(s.position, s.radius, velocities=s.velocity, masses=s.mass)
        fresh.restore_contacts(dataclasses.replace(s.contacts, **{
            f.name: take(getattr(s.contacts, f.name)) for f in dataclasses.fields(s.contacts)}))
        results.append((gear, fresh.snapshot().contacts.delta_t))
    assert np.array_equal(results[0][0], results[1][0]) and np.array_equal(results[0][1], results[1][1])
    assert len(results[0][1]) > 20


def test_add_discs_takes_masses_and_the_configured_rule(make_sim):
    sim = make_sim(config(deposition=dict(density=100.0)), capacity=8)
    sim.add_discs([(0.0, 0.5), (0.1, 0.5)], [0.01, 0.02], masses=[0.3, 0.4])
    sim.add_discs([(0.2, 0.5)], [0.02])
    s = sim.snapshot()
    assert s.mass.tolist() == pytest.approx([0.3, 0.4, 100.0 * np.pi * 0.02**2], rel=1e-15)


@pytest.mark.parametrize("kwargs, match", [
    (dict(positions=np.zeros(4), radii=np.ones(4)), r"positions: must have shape \(N, 2\)"),
    (dict(positions=np.zeros((3, 2)), radii=np.ones(2)), r"radii: must have shape \(3,\)"),
    (dict(positions=[[0, 1], [np.nan, 1]], radii=[0.01, 0.01]), r"positions\[1\]: must be finite"),
    (dict(positions=[[0, 1], [1, 1]], radii=[0.01, -0.01]), r"radii\[1\]: must be positive"),
    (dict(positions=[[0, 1]], radii=[np.inf]), r"radii\[0\]: must be finite"),
    (dict(positions=[[0, 1]], radii=[0.01], masses=[0.0]), r"masses\[0\]: must be positive"),
    (dict(positions=[[0, 1]], radii=[0.01], masses=[np.inf]), r"masses\[0\]: must be finite"),
    (dict(positions=[[0, 1]], radii=[0.01], velocities=[[0.0, np.nan]]), r"velocities\[0\]: must be finite"),
    (dict(positions=[[0, 1]], radii=[0.01], omegas=[3.0]), r"omegas\[0\]: rotation is off"),
])
def test_add_discs_refuses_bad_arrays(make_sim, kwargs, match):
    sim = make_sim(config(), capacity=8)
    with pytest.raises(ValueError, match=match):
        sim.add_discs(**kwargs)
    assert sim.n_discs == 0  # nothing half-added


def test_add_discs_beyond_the_capacity_is_refused(make_sim):
    sim = make_sim(config(), capacity=8)
    sim.add_discs(np.c_[np.arange(5) * 0.1, np.ones(5)], np.full(5, 0.01))
    with pytest.raises(tp.CapacityError, match="at most 8 discs.*has 5; 4 more"):
        sim.add_discs(np.c_[np.arange(4) * 0.1, np.full(4, 2.0)], np.full(4, 0.01))
    assert sim.n_discs == 5
