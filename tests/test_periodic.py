"""Periodic x (domain.periodic_x = L): a pair across x = L is the same pair as inside, a disc
that crosses x = L keeps its contact records, the neighbour lists are those of a brute-force
minimum-image search, the two kernel modes agree, and positions stay in [0, L)."""

import math

import numpy as np
import pytest

from conftest import config, listed_entries
from taichi_pile.experiments.bench import settling_block

MODES = ["serial", "parallel"]


def periodic(length, mode, **changes):
    return config(domain=dict(periodic_x=length), numerics=dict(kernel_mode=mode), **changes)


def minimum_image_pairs(position, radius, skin, length):
    d = position[:, None, :] - position[None, :, :]
    d[..., 0] -= length * np.round(d[..., 0] / length)
    reach = radius[:, None] + radius[None, :] + skin
    i, j = np.nonzero(np.triu(np.linalg.norm(d, axis=2) < reach, k=1))
    return set(zip(i.tolist(), j.tolist()))


def record(contacts, i, j):
    """(delta_t, static, normal force) of the record of pair (i, j), or None."""
    k = np.flatnonzero((contacts.i == i) & (contacts.j == j))
    return None if len(k) == 0 else (contacts.delta_t[k[0]], contacts.static[k[0]], contacts.normal_force[k[0]])


@pytest.mark.parametrize("mode", MODES)
def test_a_pair_across_x_equals_L_has_exactly_the_force_of_the_same_pair_inside(make_sim, mode):
    """Two approaching pairs, one straddling x = L = 1 and the same one 0.5 m to the left. Every
    coordinate, velocity dt and time step is dyadic, so the predicted positions are exact until
    the first contact: the minimum-image pair vector then equals the inside one bit for bit,
    and so must every force."""
    length, r, dt = 1.0, 2.0**-7, 2.0**-17
    sim = make_sim(periodic(length, mode, gravity=(0.0, 0.0), dt=dt))
    a = np.array([1.0 - 2.0**-7, 0.5])
    b = a + (2 * r + 2.0**-9, 2.0**-8)  # 2.4 mm apart, inside the skin, b beyond x = L
    inside = np.array([-0.5, 0.0])
    sim.add_discs([a, b, a + inside, b + inside], [r] * 4,
                  velocities=[(0.25, 0.125), (-0.25, 0.0)] * 2)
    assert sim.snapshot().position[1, 0] == b[0] - length  # added beyond L: its image
    steps = 0
    while sim.contact_count() == 0 and steps < 2000:
        sim.advance(1)
        steps += 1
    assert sim.contact_count() == 2 and steps > 100  # both pairs touch at the same step
    s = sim.snapshot()
    assert np.linalg.norm(s.force[0]) > 0.05  # a real contact force (N)
    assert np.array_equal(s.force[0], s.force[2]) and np.array_equal(s.force[1], s.force[3])
    assert np.array_equal(s.force[0], -s.force[1])
    c = s.contacts
    for name in ("normal_force", "tangential_force", "overlap", "delta_t"):
        values = getattr(c, name)
        assert values[c.i == 0][0] == values[c.i == 2][0], name
    sim.advance(100)  # through the collision: the rounding of the two pairs' positions differs
    s = sim.snapshot()
    assert np.abs(s.force[0] - s.force[2]).max() < 1e-9 * np.abs(s.force[0]).max()


@pytest.mark.parametrize("mode", MODES)
def test_a_disc_that_crosses_x_equals_L_keeps_its_contact_record(make_sim, mode):
    """A disc hits a resting partner slightly off-centre (a static contact whose tangential
    spring delta_t loads during the collision) and its centre crosses x = L while they touch.
    The record's history must be the one of the same collision away from the boundary: the
    same steps in contact, the same delta_t, not a new contact at the crossing."""
    length, r, gap, dy = 0.5, 0.02, 5.13e-4, 4e-4  # gap: 102.6 steps, no onset on a step boundary

    def collision(x_a):
        sim = make_sim(periodic(length, mode, gravity=(0.0, 0.0)))
        x_b = x_a + math.sqrt((2 * r) ** 2 - dy**2) + gap
        sim.add_discs([(x_a, 0.5), (x_b, 0.5 + dy)], [r, r], velocities=[(0.5, 0.0), (0.0, 0.0)])
        xs, history = [], []
        for _ in range(400):
            sim.advance(1)
            s = sim.snapshot()
            xs.append(s.position[0, 0])
            history.append(record(s.contacts, 0, 1))
            assert 0.0 <= s.position[:, 0].min() and s.position[:, 0].max() < length
        return np.array(xs), history

    x_cross, crossing = collision(length - 7e-4)  # touches at about L - 0.2 mm
    x_ref, reference = collision(0.25 - 7e-4)
    touching = [h is not None for h in crossing]
    assert touching == [h is not None for h in reference]
    steps = np.flatnonzero(touching)
    assert len(steps) > 50 and np.all(np.diff(steps) == 1)  # one contact, never interrupted
    wrapped = np.flatnonzero(np.diff(x_cross) < -length / 2) + 1  # the step the centre came back at 0
    assert len(wrapped) == 1 and steps[0] < wrapped[0] <= steps[-1]
    assert crossing[wrapped[0]][1] and crossing[wrapped[0] - 1][1]  # static across the wrap
    dt_cross = np.array([crossing[k][0] for k in steps])
    dt_ref = np.array([reference[k][0] for k in steps])
    assert np.abs(dt_cross).max() > 1e-7  # the spring is loaded (m)
    assert np.abs(dt_cross - dt_ref).max() < 1e-9 * np.abs(dt_ref).max()
    jump = np.abs(np.diff(dt_cross))
    assert jump[wrapped[0] - steps[0] - 1] < 2 * np.median(jump)  # no step in delta_t at the wrap
    moved = (x_cross - x_ref) % length  # the same motion, 0.25 m to the right
    assert np.abs(np.minimum(moved, length - moved) - 0.25).max() < 1e-12


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("hashed", [False, True])
def test_neighbour_lists_equal_a_brute_force_minimum_image_search(make_sim, mode, hashed):
    length, skin = 1.0, 0.004  # the default numerics.skin
    rng = np.random.default_rng(17)
    pos, rad = np.zeros((0, 2)), np.zeros(0)
    while len(rad) < 300:  # random, not overlapping across x = L either; a third near x = 0 = L
        p, q = rng.uniform((0.0, 0.2), (length, 1.2)), rng.uniform(0.0075, 0.025)
        if len(rad) % 3 == 0:
            p[0] = rng.uniform(-0.1, 0.1) % length
        d = pos - p
        d[:, 0] -= length * np.round(d[:, 0] / length)
        if np.all(np.linalg.norm(d, axis=1) > rad + q):
            pos, rad = np.vstack([pos, p]), np.append(rad, q)
    if hashed:  # a disc 5 km up: the box needs more cells than the capacity, cells are hashed
        pos, rad = np.vstack([pos, (0.5, 5e3)]), np.append(rad, 0.02)
    cfg = periodic(length, mode, gravity=(0.0, 0.0),
                   material=dict(restitution=1.0, mu_s=0.0, mu_d=0.0))
    sim = make_sim(cfg, capacity=512)
    sim.add_discs(pos, rad, velocities=rng.normal(0, 0.1, (len(rad), 2)))
    for _ in range(2):
        sim.rebuild_neighbours()
        assert sim.grid.hashed[None] == int(hashed)
        s = sim.snapshot()
        got = set(map(tuple, sim.neighbour_pairs().tolist()))
        assert got == minimum_image_pairs(s.position, s.radius, skin, length)
        across = [p for p in got if abs(s.position[p[0], 0] - s.position[p[1], 0]) > length / 2]
        assert len(got) > 50 and len(across) >= 5  # pairs across x = L are found
        # each pair once, or in the parallel lists a pair across two blocks in both discs' lists
        assert sim.grid.n_neighbours.to_numpy()[: len(rad)].sum() == listed_entries(sim, sorted(got))
        assert 0.0 <= s.position[:, 0].min() and s.position[:, 0].max() < length
        sim.advance(5000)  # 0.05 s at 0.1 m/s: discs cross x = L


def test_serial_and_parallel_agree_on_a_periodic_run_and_positions_stay_in_0_L(make_sim):
    """A loose lattice drops onto the floor sliding at 1 m/s in a periodic x of one lattice
    width: discs cross x = L, and both kernel modes give the same run."""
    n = 100
    x, y, r = settling_block(n)
    length = 20 * 0.052  # the lattice's width: the bed is periodic
    runs = []
    for mode in MODES:
        sim = make_sim(periodic(length, mode), capacity=128)
        sim.add_discs(np.c_[x, y], r, velocities=np.tile((1.0, 0.0), (n, 1)))
        crossed = 0
        before = sim.snapshot().position
        assert 0.0 <= before[:, 0].min() and before[:, 0].max() < length  # x < 0 added: wrapped
        for _ in range(30):  # 0.3 s: the bed has landed and stopped sliding
            sim.advance(1000)
            now = sim.snapshot().position
            assert 0.0 <= now[:, 0].min() and now[:, 0].max() < length
            crossed += int((before[:, 0] - now[:, 0] > length / 2).sum())
            before = now
        assert crossed >= 3
        runs.append(sim.snapshot())
    a, b = runs
    dx = (a.position[:, 0] - b.position[:, 0]) % length
    # the two modes sum a disc's forces in different orders: rounding, grown by 30,000 steps
    # of collisions, stays below 10 nm (it is about 1e-10 m)
    assert np.minimum(dx, length - dx).max() < 1e-8
    assert np.abs(a.position[:, 1] - b.position[:, 1]).max() < 1e-8
    assert len(a.contacts) == len(b.contacts) > n / 2


def test_a_period_shorter_than_three_cells_is_refused_and_overlap_tests_wrap(make_sim):
    sim = make_sim(periodic(0.2, "serial"))
    with pytest.raises(ValueError, match=r"domain.periodic_x = 0.2 m is too short.*periodic_x >= 0.252"):
        sim.add_disc((0.1, 0.5), 0.04)  # 3 (2 R + skin) = 0.252 m
    sim.add_disc((0.19, 0.5), 0.02)
    assert sim.overlapping_disc((0.01, 0.5), 0.015) == 0  # 0.02 m apart across x = L
    assert sim.overlapping_disc((0.1, 0.5), 0.015) == -1
