"""Engine invariants: the neighbour search against brute force, contact history across
rebuilds, capacities that raise, Newton's third law, the run-time stability check, and the
two kernel modes agreeing."""

import dataclasses
import math
import warnings

import numpy as np
import pytest

import taichi_pile as tp
from conftest import config, listed_entries
from taichi_pile.experiments.bench import settling_block

M, G, K = 0.05, 9.81, 1e5


def brute_force_pairs(position, radius, skin):
    d = np.linalg.norm(position[:, None, :] - position[None, :, :], axis=2)
    reach = radius[:, None] + radius[None, :] + skin
    i, j = np.nonzero(np.triu(d < reach, k=1))
    return set(zip(i.tolist(), j.tolist()))


def random_discs(sim, n, rng, box=1.0, speed=0.0):
    """n polydisperse discs at random, not overlapping (rejection sampling)."""
    pos, rad = np.zeros((0, 2)), np.zeros(0)
    while len(rad) < n:
        p, r = rng.uniform(0, box, 2) + (0, 0.2), rng.uniform(0.0075, 0.025)
        if np.all(np.linalg.norm(pos - p, axis=1) > rad + r):
            pos, rad = np.vstack([pos, p]), np.append(rad, r)
            sim.add_disc(p, r, velocity=rng.normal(0, speed, 2))


def test_neighbour_search_matches_brute_force_as_discs_move(make_sim):
    rng = np.random.default_rng(7)
    cfg = config(gravity=(0.0, 0.0), material=dict(restitution=1.0, mu_s=0.0, mu_d=0.0))
    sim = make_sim(cfg, capacity=512)
    random_discs(sim, 400, rng, speed=0.1)
    skin = cfg.numerics.skin
    boxes = []
    for _ in range(3):
        sim.rebuild_neighbours()
        s = sim.snapshot()
        got = set(map(tuple, sim.neighbour_pairs().tolist()))
        assert got == brute_force_pairs(s.position, s.radius, skin)
        assert len(got) > 50  # the case is not trivially empty
        boxes.append([*sim.grid.lo[None].to_numpy(), *sim.grid.hi[None].to_numpy()])
        sim.advance(10000)  # 0.1 s at 0.1 m/s: the box grows and the discs rearrange
    assert sim.neighbour_builds > 10
    assert np.abs(np.diff(boxes, axis=0)).min(axis=1).max() > 1e-3  # the grid bounds moved


def unlisted_gaps(sim, period=0.0):
    """For the current lists: every pair of discs not listed, as (i, j, gap between surfaces);
    with a periodic x of length `period`, by the minimum image."""
    s = sim.snapshot()
    d = s.position[:, None, :] - s.position[None, :, :]
    if period:
        d[..., 0] -= period * np.round(d[..., 0] / period)
    gap = np.linalg.norm(d, axis=2) - s.radius[:, None] - s.radius[None, :]
    listed = np.zeros_like(gap, dtype=bool)
    for i, j in sim.neighbour_pairs().tolist():
        listed[i, j] = listed[j, i] = True
    i, j = np.nonzero(np.triu(~listed, k=1))
    return i, j, gap[i, j]


@pytest.mark.parametrize("mode", ["serial", "parallel"])
@pytest.mark.parametrize("period", [0.0, 2.7])
def test_rebuild_margins_keep_every_unlisted_pair_apart_until_the_next_build(make_sim, mode, period):
    """A disc far from all others may move more than skin/2 before a rebuild: half its gap to
    the nearest of them (grid.py). The trigger is safe if, for every pair not in the lists, the
    two margins together never exceed the gap; and for every wall not listed, the disc's margin
    and the wall's skin/2. Open and periodic x."""
    rng = np.random.default_rng(5)
    cfg = config(gravity=(0.0, 0.0), domain=dict(periodic_x=period), numerics=dict(kernel_mode=mode))
    sim = make_sim(cfg, capacity=512)
    random_discs(sim, 200, rng, box=0.5)  # a crowd, and a sparse cloud above it
    for _ in range(60):
        p, r = rng.uniform((-1.0, 0.8), (1.5, 3.0)), rng.uniform(0.0075, 0.025)
        if sim.overlapping_disc(p, r) < 0:
            sim.add_disc(p, r)
    if not period:
        sim.add_wall((-1.2, 0.0), (-1.2, 3.5))
        sim.add_wall((1.0, 0.1), (1.3, 0.4))
    skin = sim.cfg.numerics.skin
    sim.rebuild_neighbours()
    margin = np.sqrt(sim.grid.margin2.to_numpy()[: sim.n_discs])
    assert margin.min() == pytest.approx(skin / 2) and np.count_nonzero(margin > 2 * skin) > 20
    i, j, gap = unlisted_gaps(sim, period)
    assert len(gap) > 1000 and np.all(gap >= margin[i] + margin[j])
    pos, rad = sim.snapshot().position, sim.snapshot().radius
    # the few discs with no partner within the skin get half the exact gap to their nearest
    d = pos[:, None, :] - pos[None, :, :]
    if period:
        d[..., 0] -= period * np.round(d[..., 0] / period)
    gaps = np.linalg.norm(d, axis=2) - rad[:, None] - rad[None, :]
    np.fill_diagonal(gaps, np.inf)
    nearest = gaps.min(axis=1)
    lonely = nearest > skin
    assert np.count_nonzero(lonely) > 20
    assert np.all(margin[lonely] <= 0.5 * nearest[lonely])
    if period:  # no walls to cut the margins
        assert margin[lonely] == pytest.approx(0.5 * nearest[lonely], abs=1e-7)
    # the 3 x 3 cells alone bound a gap by less than 1.5 cells: more than a cell is the search's
    cell = 2 * rad.max() + skin
    assert np.count_nonzero(margin[lonely] > 0.5 * cell) > 10
    near = sim.walls.near.to_numpy()
    n_near = sim.walls.n_near.to_numpy()
    for w, seg in enumerate(sim.wall_segments()):
        a, b = seg[:2], seg[2:]
        t = np.clip(((pos - a) @ (b - a)) / ((b - a) @ (b - a)), 0.0, 1.0)
        wall_gap = np.linalg.norm(pos - (a + t[:, None] * (b - a)), axis=1) - rad
        unlisted = np.array([w not in near[k, : n_near[k]] for k in range(sim.n_discs)])
        assert np.all(wall_gap[unlisted] >= margin[unlisted] + skin / 2)


@pytest.mark.parametrize("mode", ["serial", "parallel"])
def test_discs_thrown_onto_a_heap_meet_every_partner_in_the_lists(make_sim, mode):
    """Discs thrown at 5 m/s onto a heap, with margins larger than skin/2 while they
    fly: after every step, every touching pair is in the lists (a missed contact would let
    two discs pass into each other)."""
    rng = np.random.default_rng(9)
    sim = make_sim(config(numerics=dict(kernel_mode=mode)), capacity=256)
    random_discs(sim, 80, rng, box=0.3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        sim.advance(50000)  # the heap falls onto the floor
    top = sim.snapshot().position[:, 1].max()
    for k in range(14):
        sim.add_disc((0.015 + 0.02 * k, top + 0.02 + 0.005 * k), 0.005 + 0.0003 * k, velocity=(0.0, -5.0))
    builds, landed = sim.neighbour_builds, 0
    n = sim.n_discs
    radius = sim.discs.radius.to_numpy()[:n]
    reach = radius[:, None] + radius[None, :]
    for _ in range(3000):
        sim.advance(1)
        x = sim.discs.gear.to_numpy()[:n, 0, :]
        touch = np.triu(np.linalg.norm(x[:, None] - x[None, :], axis=2) < reach, k=1)
        listed = np.zeros_like(touch)
        pairs = sim.neighbour_pairs()
        listed[pairs[:, 0], pairs[:, 1]] = True
        missed = np.argwhere(touch & ~listed)
        assert len(missed) == 0, f"touching but not listed after step {sim.step_count}: {missed.tolist()}"
        landed = max(landed, np.count_nonzero(touch[:, 80:].any(axis=0) | touch[80:].any(axis=1)))
    assert landed >= 8  # the thrown discs did land (0.02-0.09 m above the heap at 5 m/s: 3,000 steps)
    assert 3000 / (sim.neighbour_builds - builds) > 3  # and margins above skin/2 were in play


def test_neighbour_search_with_hashed_cells_matches_brute_force(make_sim):
    """A disc far away makes the box need more cells than the capacity: cells are hashed."""
    rng = np.random.default_rng(3)
    sim = make_sim(config(gravity=(0.0, 0.0)), capacity=512)
    random_discs(sim, 300, rng)
    sim.add_disc((2.0e4, 5.0e3), 0.02)
    sim.rebuild_neighbours()
    assert sim.grid.hashed[None] == 1
    s = sim.snapshot()
    got = set(map(tuple, sim.neighbour_pairs().tolist()))
    assert got == brute_force_pairs(s.position, s.radius, sim.cfg.numerics.skin)


@pytest.mark.parametrize("mode", ["serial", "parallel"])
def test_cells_hashed_into_one_bucket_list_each_pair_once(make_sim, mode):
    """A box exactly as many cells wide as there are buckets: in a hashed grid the three rows
    of a column then fall into one bucket, which the 3 x 3 scan must visit once, else every
    pair would be listed three times."""
    sim = make_sim(config(gravity=(0.0, 0.0), numerics=dict(kernel_mode=mode)), capacity=512)
    r, skin = 0.01, sim.cfg.numerics.skin
    cell = 2 * r + skin
    for k in range(10):  # a column of touching discs across ten cell rows
        sim.add_disc((0.0, 0.2 + 2 * r * k), r)
    sim.add_disc((4095.5 * cell, 0.2), r)  # x spans 4096 cells: nx = the 4096 buckets
    sim.rebuild_neighbours()
    assert sim.grid.hashed[None] == 1 and sim.grid.nx[None] == sim.grid.n_cells[None] == 4096
    s = sim.snapshot()
    got = sorted(map(tuple, sim.neighbour_pairs().tolist()))
    assert got == sorted(brute_force_pairs(s.position, s.radius, skin))  # each pair once
    assert len(got) == 9


def test_damping_kept_in_the_records_is_the_pairs_and_changes_no_trajectory(make_sim):
    """A small world keeps each contact's (gamma_n, gamma_t) in its record (contacts.py): they
    are the pair's values of MODEL.md sections 3-4, and a world too large to keep them
    computes them every step to the same trajectory."""
    from taichi_pile import laws
    from taichi_pile.engine.contacts import KEEP_DAMPING_UP_TO

    runs = []
    for capacity in (512, KEEP_DAMPING_UP_TO + 1):
        sim = make_sim(config(), capacity=capacity)
        random_discs(sim, 60, np.random.default_rng(5), box=0.25)
        sim.advance(round(1.0 / sim.dt))  # 1 s: a heap on the floor, with floor and disc contacts
        runs.append(sim.snapshot().position)
        if sim.table.keeps_damping:
            p = sim.table.parity[None]
            count = sim.table.count.to_numpy()[p, :sim.n_discs]
            start = sim.table.start.to_numpy()[p, :sim.n_discs]
            partner = sim.table.partner.to_numpy()[p]
            history = sim.table.history.to_numpy()[p]
            mass = sim.discs.mass.to_numpy()
            assert sim.cfg.material.gamma_t == sim.cfg.floor_material.gamma_t == "paper"
            checked = 0
            for i in range(sim.n_discs):
                for q in range(count[i]):
                    j = partner[start[i] + q]
                    mat, m_eff, m_small = sim.cfg.floor_material, mass[i], mass[i]
                    if j >= 0:
                        mat, m_eff, m_small = sim.cfg.material, laws.reduced_mass(mass[i], mass[j]), min(mass[i], mass[j])
                    want = (laws.normal_damping(mat.zeta, m_eff, mat.k_n), laws.paper_tangential_damping(m_small, mat.k_t))
                    assert history[start[i] + q, 2:] == pytest.approx(want, rel=1e-14), (i, j)
                    checked += 1
            assert checked > 60  # every disc touches something: the floor or a partner
    assert sim.table.keeps_damping is False
    assert np.abs(runs[0] - runs[1]).max() < 1e-12


def three_disc_stack(sim, r=0.02, gap=0.002):
    """Two discs on the floor, one resting on both."""
    sim.add_disc((-(r + gap / 2), r - M * G / K), r)
    sim.add_disc((r + gap / 2, r - M * G / K), r)
    sim.add_disc((0.0, r + math.sqrt((2 * r) ** 2 - (r + gap / 2) ** 2)), r)


def test_contact_history_survives_neighbour_rebuilds(make_sim):
    th = math.radians(5.0)
    sim = make_sim(config(gravity=(G * math.sin(th), -G * math.cos(th))))
    three_disc_stack(sim)
    sim.advance(30000)  # settle: static contacts with a tangential spring loaded by the tilt
    before = sim.snapshot().contacts
    record = lambda c: {(a, b): (d, s) for a, b, d, s in zip(c.i, c.j, c.delta_t, c.static)}
    r0 = record(before)
    assert {(0, 2), (1, 2)} <= set(r0) and all(s for _, s in r0.values())
    assert min(abs(r0[(0, 2)][0]), abs(r0[(1, 2)][0])) > 1e-8  # delta_t is loaded
    # a disc flying away at the left edge of the grid's box shifts every cell boundary by a
    # whole cell over the rebuilds, so the order of disc 0's list changes (the records are
    # keyed by partner, not by list position: they must not care)
    sim.add_disc((-1.0, 2.0), 0.01, velocity=(-15.0, 0.0))
    builds = sim.neighbour_builds
    orders = set()
    for _ in range(300):
        sim.rebuild_neighbours()
        orders.add(tuple(sim.grid.lists(1)[0]))
        sim.advance(1)
    assert sim.neighbour_builds >= builds + 300
    assert {frozenset(o) for o in orders} == {frozenset({1, 2})} and len(orders) == 2  # (1, 2) and (2, 1)
    r1 = record(sim.snapshot().contacts)
    assert set(r1) == set(r0)
    for key, (d0, _) in r0.items():
        assert r1[key][1], f"contact {key} lost its static mode"
        assert r1[key][0] == pytest.approx(d0, rel=1e-3), f"contact {key} lost its delta_t"


def test_a_full_contact_table_raises_and_names_the_setting(make_sim):
    sim = make_sim(config(numerics=dict(max_contacts=2)))
    r = 0.02
    sim.add_disc((0.0, r), r)
    for degrees in (50, 130):  # two discs pressed onto disc 0: it owns 3 contacts with the floor
        a = math.radians(degrees)
        sim.add_disc((2 * r * math.cos(a), r + (2 * r - 1e-4) * math.sin(a)), r)
    with pytest.raises(tp.CapacityError, match="numerics.max_contacts") as err:
        sim.advance(1)
    assert "disc 0" in str(err.value)


def test_a_full_neighbour_list_raises_and_names_the_setting(make_sim):
    """Adding discs builds the lists for their initial contacts: the third neighbour of disc 0
    (parallel lists) or the disc that brings it there (half lists) is refused when it is added."""
    sim = make_sim(config(numerics=dict(max_neighbours=2)))
    sim.add_disc((0.0, 0.5), 0.02)
    with pytest.raises(tp.CapacityError, match="neighbour list is full.*numerics.max_neighbours"):
        for k in range(3):  # three discs within the skin of disc 0
            a = 2 * math.pi * k / 3
            sim.add_disc((0.0411 * math.cos(a), 0.5 + 0.0411 * math.sin(a)), 0.02)
    assert sim.n_discs == 4  # the disc is in; the run cannot go on with its list full


def settled_block(sim, n, steps=60000):
    for x, y, r in zip(*settling_block(n)):
        sim.add_disc((x, y), r)
    sim.advance(steps)
    return sim.snapshot()


@pytest.mark.parametrize("mode", ["serial", "parallel"])
def test_records_and_lists_are_packed_disc_after_disc(make_sim, mode):
    """The contact records and the neighbour lists are packed (contacts.py, grid.py): each
    disc's follow the previous disc's, from the first disc of each block (the serial kernel's
    records: of each of its two lanes) at first * capacity-per-disc, and every record and entry
    is the one the snapshot and the brute force give."""
    sim = make_sim(config(numerics=dict(kernel_mode=mode)), capacity=256)
    s = settled_block(sim, 200, steps=20000)
    n, t, g = sim.n_discs, sim.table, sim.grid
    p = t.parity[None]
    count, start = t.count.to_numpy()[p, :n], t.start.to_numpy()[p, :n]
    assert count.sum() == len(s.contacts.i) > 50
    # discs packed one after the other: the serial kernel's records by lane, else by block
    split = int(sim.lanes.split[None])
    assert mode == "parallel" or split == n  # 200 discs: lane 0's alone (engine/lanes.py)
    lists = g.block_size_for(n)
    records = (lambda i: 0 if i < split else split) if mode == "serial" else (lambda i: i // lists * lists)
    assert n // lists >= 8  # several blocks (half lists: regions) of lists
    for first_of, st, cnt, room in (
            (records, start, count, t.max_contacts),
            (lambda i: i // lists * lists, g.list_start.to_numpy()[:n], g.n_neighbours.to_numpy()[:n], g.max_neighbours)):
        for i in range(n):
            block_first = first_of(i)
            want = block_first * room if i == block_first else st[i - 1] + cnt[i - 1]
            assert st[i] == want, (i, mode)
    partner = t.partner.to_numpy()[p]
    ids = sim.discs.id_of.to_numpy()[:n]  # the records hold slots (engine/order.py)
    named = lambda a, b: (int(ids[a]), int(b)) if b < 0 else tuple(sorted((int(ids[a]), int(ids[b]))))
    got = {named(i, partner[start[i] + q]) for i in range(n) for q in range(count[i])}
    assert got == set(zip(s.contacts.i.tolist(), s.contacts.j.tolist()))
    sim.rebuild_neighbours()
    pairs = set(map(tuple, sim.neighbour_pairs().tolist()))
    assert pairs == brute_force_pairs(sim.snapshot().position, s.radius, sim.cfg.numerics.skin)


def test_restored_records_join_the_live_ones(make_sim):
    """restore_contacts packs the records it is given after each disc's live ones; more than
    numerics.max_contacts for a disc is refused before anything is written."""
    sim = make_sim(config(), capacity=256)
    s = settled_block(sim, 200, steps=20000)
    c = s.contacts
    record = lambda c: sorted(zip(c.i.tolist(), c.j.tolist(), c.static.tolist(), c.delta_t.tolist()))
    fresh = make_sim(config(), capacity=256)
    fresh.add_discs(s.position, s.radius, velocities=s.velocity, masses=s.mass)
    half = np.arange(len(c.i)) % 2 == 0
    part = lambda keep: dataclasses.replace(c, **{f.name: getattr(c, f.name)[keep] for f in dataclasses.fields(c)})
    fresh.restore_contacts(part(half))
    fresh.restore_contacts(part(~half))
    assert record(fresh.snapshot().contacts) == record(c)
    k = c.i[0]
    mine = part(c.i == k)  # disc k's records, given again until they no longer fit
    while np.count_nonzero(fresh.snapshot().contacts.i == k) + len(mine.i) <= sim.cfg.numerics.max_contacts:
        fresh.restore_contacts(mine)
    before = record(fresh.snapshot().contacts)
    with pytest.raises(tp.CapacityError, match=f"disc {k} .*numerics.max_contacts"):
        fresh.restore_contacts(mine)
    assert record(fresh.snapshot().contacts) == before


def test_newtons_third_law_on_a_random_packed_pile(make_sim):
    sim = make_sim(config(), capacity=256)
    s = settled_block(sim, 200)
    c = s.contacts
    assert (c.j >= 0).sum() > 150  # a real packing
    floor = c.j < 0
    # on the floor n = (0, 1) and t = (-1, 0): the force on the disc is (-F_t, F_n)
    floor_total = np.array([-c.tangential_force[floor].sum(), c.normal_force[floor].sum()])
    total = s.force.sum(axis=0)  # all contact forces: the disc-disc ones cancel pairwise
    scale = np.abs(s.force).sum()
    assert np.abs(total - floor_total).max() <= 1e-12 * scale


def test_the_run_stops_when_a_disc_becomes_unstable(make_sim):
    """gamma_t = 260 with rotation: one static contact has C = 0.16 (accepted, warned),
    two have 0.33 > 0.30: the run stops and names the disc and the remedy."""
    cfg = config(rotation=True, material=dict(gamma_t=260.0))
    sim = make_sim(cfg)
    r = 0.02
    sim.add_disc((0.0, r - 2 * M * G / K), r)
    sim.add_disc((0.0, 3 * r - 2 * M * G / K - M * G / K), r)
    with pytest.raises(tp.StabilityError, match=r"disc 0 .*C = 0\.3\d.*smaller dt"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            sim.advance(100)


def test_one_contact_above_the_warning_level_warns(make_sim):
    sim = make_sim(config(rotation=True, material=dict(gamma_t=260.0)))
    sim.add_disc((0.0, 0.02 - M * G / K), 0.02)
    with pytest.warns(RuntimeWarning, match="stability index C = 0.1[5-9]"):
        sim.advance(100)


def test_parallel_kernel_lists_match_brute_force(make_sim):
    rng = np.random.default_rng(11)
    pos, rad = np.zeros((0, 2)), np.zeros(0)
    while len(rad) < 300:  # at random in a strip, not overlapping
        p, r = rng.uniform((0.0, 0.2), (3.0, 0.5)), rng.uniform(0.0075, 0.025)
        if np.all(np.linalg.norm(pos - p, axis=1) > rad + r):
            pos, rad = np.vstack([pos, p]), np.append(rad, r)
    order = np.argsort(pos[:, 0])  # along the strip: most neighbours in the same block
    sim = make_sim(config(gravity=(0.0, 0.0), numerics=dict(kernel_mode="parallel")), capacity=512)
    sim.add_discs(pos[order], rad[order])
    sim.rebuild_neighbours()
    s = sim.snapshot()
    got = set(map(tuple, sim.neighbour_pairs().tolist()))
    assert got == brute_force_pairs(s.position, s.radius, sim.cfg.numerics.skin) and len(got) > 20
    # a pair within a block stands in its first disc's list, one across two blocks in both
    size = sim.grid.block_size_for(300)
    across = sum(i // size != j // size for i, j in got)
    assert 300 // size >= 8 and 0 < across < len(got)  # both kinds of pairs are there
    assert sim.grid.n_neighbours.to_numpy()[:300].sum() == listed_entries(sim, sorted(got))


@pytest.mark.parametrize("mode", ["serial", "parallel"])
def test_reruns_are_bit_identical_on_a_dense_bed(make_sim, mode):
    """10,000 discs of the dense bed, on all threads: two runs agree to the last bit. Per-disc
    sums need no float atomics, and the lists are sorted by disc index within each grid
    bucket, so the order of every sum is the same whatever order the threads took."""
    from taichi_pile.experiments.bench import dense_bed

    bed = dense_bed(10_000)
    order = np.random.default_rng(0).permutation(10_000)  # every grid cell mixes both threads' discs
    bed = {k: v[order] for k, v in bed.items()}
    runs = []
    for _ in range(3):
        sim = make_sim(config(numerics=dict(kernel_mode=mode)), capacity=10_000)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            sim.add_discs(**bed)
            sim.advance(300)
        runs.append(sim.snapshot())
    assert sim.neighbour_builds >= 1 and len(runs[0].contacts) > 15_000
    for other in runs[1:]:
        for name in ("position", "velocity", "force"):
            assert np.array_equal(getattr(runs[0], name), getattr(other, name)), name
        assert np.array_equal(runs[0].contacts.delta_t, other.contacts.delta_t)


def test_the_serial_kernels_lanes_give_the_same_state_on_one_thread_and_on_two(make_sim):
    """The serial kernel cuts every phase into two lanes (engine/lanes.py), which one thread runs
    in turn or two threads side by side: a falling, settling block of 1,000 discs between a
    fixed and a moving wall comes out the same to the last bit either way, rebuilds and all;
    lane_threads None steps on two threads on this 2-CPU machine."""
    runs = []
    for threads in (1, 2, None):
        sim = make_sim(config(), capacity=1024)
        sim.lane_threads = threads
        sim.add_wall((-0.06, 0.0), (-0.06, 1.0))
        sim.add_wall((3.3, 0.0), (3.3, 1.0), velocity=(-0.3, 0.0))  # pushes the block from 0.17 s on
        runs.append((settled_block(sim, 1000, steps=30000), sim.neighbour_builds, int(sim.lanes.split[None])))
        assert sim.stepping_threads == (threads or 2)  # this machine has the two CPUs for the lanes
    (one, builds_one, split_one) = runs[0]
    assert len(one.contacts) > 200 and np.count_nonzero(one.contacts.j <= -2) > 0  # the walls are met
    for other, builds, split in runs[1:]:
        assert builds_one == builds > 10 and split_one == split and 300 < split_one < 700
        for name in ("position", "velocity", "omega", "force"):
            assert np.array_equal(getattr(one, name), getattr(other, name)), name
        for name in ("i", "j", "normal_force", "tangential_force", "delta_t", "static"):
            assert np.array_equal(getattr(one.contacts, name), getattr(other.contacts, name)), name


@pytest.mark.parametrize("rolling, mode", [("none", "serial"), ("elastic-plastic", "serial"),
                                           ("elastic-plastic", "parallel")])
def test_discs_renumbered_in_space_keep_their_ids_and_their_motion(make_sim, rolling, mode):
    """Both kernels renumber the discs by grid cell every few builds (engine/order.py: the
    serial kernel for its lanes, the parallel one for its blocks). A block of 1,000 discs
    added in an order unrelated to space, renumbered at every build, falls and settles as one
    never renumbered does (to round-off: the order of the sums), and its snapshot still lists
    disc k as the k-th added, with contacts named by id, i < j."""
    from taichi_pile.experiments.bench import settling_block

    x, y, r = settling_block(1000)  # lanes.LANES_FROM discs: the least that is renumbered
    order = np.random.default_rng(3).permutation(1000)
    cfg = config(rotation=rolling != "none", material=dict(rolling=rolling, mu_r=0.1),
                 numerics=dict(kernel_mode=mode))
    runs = []
    for every in (0, 1):  # never; at every build
        sim = make_sim(cfg, capacity=1024)
        sim.order.every[None] = every
        sim.add_discs(np.c_[x, y][order], r[order])
        sim.advance(20000)
        runs.append(sim.snapshot())
        ids = sim.discs.id_of.to_numpy()[:1000]
        assert np.array_equal(sim.discs.slot_of.to_numpy()[:1000][ids], np.arange(1000))
        sim.order.every[None] = 4
    plain, renumbered = runs
    assert not np.array_equal(ids, np.arange(1000))  # the last world was renumbered
    assert np.array_equal(renumbered.radius, r[order])  # disc k is the k-th added
    assert np.abs(plain.position - renumbered.position).max() < 1e-9
    assert np.abs(plain.omega - renumbered.omega).max() < 1e-6
    c = renumbered.contacts
    assert len(c) > 50 and np.all((c.j < 0) | (c.i < c.j))
    pairs = {(i, j) for i, j in zip(c.i.tolist(), c.j.tolist()) if j >= 0}
    assert pairs == brute_force_pairs(renumbered.position, renumbered.radius, 0.0)
    key = lambda c: np.lexsort((c.j, c.i))
    for name in ("i", "j", "static"):
        assert np.array_equal(getattr(plain.contacts, name)[key(plain.contacts)], getattr(c, name)[key(c)]), name
    assert np.abs(plain.contacts.delta_t[key(plain.contacts)] - c.delta_t[key(c)]).max() < 1e-9


def test_serial_and_parallel_kernels_agree(make_sim):
    n = 100
    snaps = []
    builds = []
    for mode in ("serial", "parallel"):
        sim = make_sim(config(numerics=dict(kernel_mode=mode)), capacity=128)
        assert sim.kernel_mode == mode
        snaps.append(settled_block(sim, n, steps=20000))
        builds.append(sim.neighbour_builds)
    a, b = snaps
    assert np.abs(a.position - b.position).max() < 1e-9
    # the parallel mode launches the build only when its predictor asks: the same rebuilds
    assert builds[0] == builds[1] > 1
    assert len(a.contacts) == len(b.contacts) > n / 2


@pytest.mark.parametrize("mode", ["serial", "parallel"])
def test_the_phase_profile_steps_as_advance_does(make_sim, mode):
    """Simulation.profile runs the phases advance() runs (Simulation.step_phases), one kernel
    each: the same state bit for bit."""
    from taichi_pile.experiments.bench import dense_bed

    bed = dense_bed(10_000)
    keep = bed["positions"][:, 0] < 0.7  # a strip of the dense bed: contacts from the start
    bed = {k: v[keep] for k, v in bed.items()}
    snaps = []
    for profiled in (False, True):
        sim = make_sim(config(numerics=dict(kernel_mode=mode)), capacity=1024)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            sim.add_discs(**bed)
            sim.advance(100)
            if profiled:
                p = sim.profile(99)
                assert p["steps"] == 99 and list(p["seconds"]) == [name for name, _ in sim.stepper.step_phases()]
                assert list(p["seconds"]) == ({"serial": ["predict", "rebuild", "forces", "correct"],
                                               "parallel": ["rebuild", "forces", "correct+predict"]}[mode])
            else:
                sim.advance(100)
        snaps.append(sim.snapshot())
    a, b = snaps
    assert a.step == b.step == 200 and len(a.contacts) > 1000
    assert np.array_equal(a.position, b.position) and np.array_equal(a.contacts.delta_t, b.contacts.delta_t)


def test_the_stability_stop_fires_again_after_a_caught_error(make_sim):
    """The stop is for every disc above C = 0.30 at every step, not for a new running maximum:
    a caller that catches the error and steps on is stopped again."""
    cfg = config(rotation=True, material=dict(gamma_t=260.0))
    sim = make_sim(cfg)
    r = 0.02
    sim.add_disc((0.0, r - 2 * M * G / K), r)
    sim.add_disc((0.0, 3 * r - 2 * M * G / K - M * G / K), r)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for _ in range(2):
            with pytest.raises(tp.StabilityError, match=r"disc 0 .*C = 0\.3\d"):
                sim.advance(100)


@pytest.mark.parametrize("mode", ["serial", "parallel"])
def test_a_disc_that_becomes_nan_stops_the_run_at_that_step(make_sim, mode):
    """Finiteness is checked by the corrector at every step (not only at a rebuild, which a NaN
    disc never triggers): the run stops naming the disc, at that step (serial) or at the next
    read-back of the error record, every 256 steps (parallel)."""
    sim = make_sim(config(numerics=dict(kernel_mode=mode)))
    sim.add_disc((0.0, 0.5), 0.02)
    sim.add_disc((0.3, 0.5), 0.02)
    sim.advance(10)
    gear = sim.discs.gear.to_numpy()
    gear[1, 2, 1] = np.nan  # its acceleration: the next prediction makes the position NaN
    sim.discs.gear.from_numpy(gear)
    with pytest.raises(tp.SimulationError, match=r"disc 1 at t = .*: its position is no longer finite") as err:
        sim.advance(1000)
    step = int(str(err.value).split("(step ")[1].split(")")[0])
    assert step == 11 if mode == "serial" else 11 <= step <= 10 + 256


def test_gravity_must_be_finite(make_sim):
    sim = make_sim(config())
    for bad in ((0.0, float("nan")), (float("inf"), -9.81)):
        with pytest.raises(ValueError, match="gravity: must be finite"):
            sim.gravity = bad
    with pytest.raises(ValueError, match="gravity: must be a pair"):
        sim.gravity = 9.81
    assert sim.gravity == (0.0, -9.81)


def test_f32_is_refused_with_the_reason():
    from taichi_pile.engine import runtime

    with pytest.raises(ValueError, match="precision: must be 'f64'"):
        runtime.init(precision="f32")
