"""Measures of taichi_pile.analysis against synthetic snapshots with known answers (no Taichi)."""

import json
import math

import numpy as np
import pytest

from taichi_pile import analysis as an
from taichi_pile.io.snapshot import Contacts, Snapshot
from taichi_pile.viz.figures import write_figures

R = 0.005  # disc radius of the lattices (m)


# ---- synthetic snapshots ---------------------------------------------------------------------


def make_snapshot(pos, rad, time=0.0, tol=1e-9, force=None, static=True, floor_force=None, contacts=True):
    """A Snapshot whose contacts are the touching pairs (gap <= tol) and the discs on the floor."""
    pos = np.asarray(pos, dtype=float).reshape(-1, 2)
    rad = np.asarray(rad, dtype=float) * np.ones(len(pos))
    n = len(pos)
    ii, jj = [], []
    if n > 1:
        d = np.hypot(pos[:, None, 0] - pos[None, :, 0], pos[:, None, 1] - pos[None, :, 1])
        gap = d - (rad[:, None] + rad[None, :])
        a, b = np.nonzero(np.triu(gap <= tol, 1))
        ii, jj = list(a), list(b)
    fl = np.flatnonzero(pos[:, 1] - rad <= tol)
    if not contacts:
        ii, jj, fl = [], [], []
    i = np.array(ii + list(fl), dtype=np.int32)
    j = np.array(jj + [-1] * len(fl), dtype=np.int32)
    m = len(i)
    fn = np.ones(m) if force is None else np.asarray(force(i, j, pos), dtype=float)
    if floor_force is not None:
        fn[j < 0] = floor_force(pos[i[j < 0]])
    st = np.full(m, static, dtype=bool) if np.isscalar(static) else np.asarray(static, dtype=bool)
    c = Contacts(i, j, fn, np.zeros(m), np.zeros(m), st, np.zeros(m))
    z2 = np.zeros((n, 2))
    return Snapshot(time=time, position=pos, velocity=z2.copy(), angle=np.zeros(n), omega=np.zeros(n),
                    radius=rad, mass=np.full(n, 0.05), order=np.arange(n), force=z2.copy(), contacts=c)


def hex_points(nx, ny, r=R, x0=0.0):
    """A hexagonal packing of touching discs resting on the floor: rows 2r apart horizontally,
    sqrt(3) r vertically, odd rows shifted by r."""
    pts = []
    for k in range(ny):
        for q in range(nx):
            pts.append((x0 + 2 * r * q + (k % 2) * r, r + math.sqrt(3) * r * k))
    return np.array(pts)


def hex_pile(angle_deg, height, r=R, crater=None, peaks=None):
    """A triangular hexagonal pile of the given slope: the lattice discs whose centres lie
    below y = height - |x| tan(angle) (or the highest of several such triangles with apexes at
    `peaks`); crater = radius of a hole cut at the apex."""
    t = math.tan(math.radians(angle_deg))
    half = height / t + 4 * r
    nx = int(2 * half / (2 * r)) + 3
    ny = int(height / (math.sqrt(3) * r)) + 2
    p = hex_points(nx, ny, r, x0=-half - 2 * r)
    apexes = [0.0] if peaks is None else peaks
    top = np.max([height - np.abs(p[:, 0] - a) * t for a in apexes], axis=0)
    keep = p[:, 1] <= top
    if crater is not None:
        keep &= np.hypot(p[:, 0], p[:, 1] - height) > crater
    return p[keep]


def square_points(nx, ny, r=R):
    return np.array([(2 * r * q, r + 2 * r * k) for k in range(ny) for q in range(nx)])


def random_packing(n_try=3000, box=(0.0, 0.3, 0.0, 0.3), seed=1):
    """Random sequential addition of polydisperse non-overlapping discs inside a box."""
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = box
    pos, rad = [], []
    for _ in range(n_try):
        r = rng.uniform(0.004, 0.01)
        p = np.array([rng.uniform(x0 + r, x1 - r), rng.uniform(y0 + r, y1 - r)])
        if pos:
            d = np.hypot(*(np.array(pos) - p).T)
            if np.any(d < np.array(rad) + r):
                continue
        pos.append(p)
        rad.append(r)
    return np.array(pos), np.array(rad)


# ---- the pile -----------------------------------------------------------------------------------


def test_contact_components_match_union_find():
    rng = np.random.default_rng(3)
    n = 200
    a = rng.integers(0, n, 150)
    b = rng.integers(0, n, 150)
    lab = an._components(n, a, b)
    parent = list(range(n))

    def find(x):
        while parent[x] != x:
            x = parent[x]
        return x

    for u, v in zip(a, b):
        ru, rv = find(u), find(v)
        if ru != rv:
            parent[max(ru, rv)] = min(ru, rv)
    assert lab.tolist() == [find(k) for k in range(n)]


def test_discs_apart_and_pile_mask():
    p = hex_points(6, 3)
    pos = np.vstack([p, [[1.0, R], [0.02, 1.5]]])  # one disc splashed away on the floor, one falling
    snap = make_snapshot(pos, R)
    assert an.discs_apart_from_pile(snap) == 2
    mask = an.pile_mask(snap)
    assert mask.sum() == len(p) and not mask[-1] and not mask[-2]


def test_near_pairs_match_brute_force():
    pos, rad = random_packing(800, seed=5)
    snap = make_snapshot(pos, rad)
    a, b = an.near_pairs(snap, gap_tol=0.3)
    d = np.hypot(pos[:, None, 0] - pos[None, :, 0], pos[:, None, 1] - pos[None, :, 1])
    rs = rad[:, None] + rad[None, :]
    bi, bj = np.nonzero(np.triu(d - rs < 0.3 * rs, 1))
    assert sorted(zip(a.tolist(), b.tolist())) == sorted(zip(bi.tolist(), bj.tolist()))
    assert len(bi) > 100


# ---- angle of repose ----------------------------------------------------------------------------


@pytest.mark.parametrize("angle", [22.0, 30.0, 38.0])
def test_angle_of_repose_of_triangular_pile(angle):
    snap = make_snapshot(hex_pile(angle, 0.3), R)
    fit = an.fit_angle_of_repose(snap)
    assert abs(fit.left.angle - angle) < 0.5
    assert abs(fit.right.angle - angle) < 0.5
    assert 0 < fit.left.error < 0.5 and 0 < fit.right.error < 0.5
    assert fit.left.n_points > 20 and fit.right.n_points > 20
    # the fitted points exclude the toe and the top
    assert fit.left.points[:, 1].min() >= fit.toe_height - 2 * R
    assert fit.left.points[:, 1].max() <= 0.8 * fit.apex_height_left + 1e-12
    assert an.angle_of_repose(snap) == pytest.approx(fit.angles)


def test_angle_of_repose_with_crater_and_splashed_discs():
    angle = 30.0
    p = hex_pile(angle, 0.3, crater=0.08)
    # splashed discs on the floor far away, one disc still falling above the crater
    extra = np.array([[-1.2, R], [1.3, R], [1.32, R + 2 * R * math.sqrt(3) / 2 + 1e-4], [0.0, 2.5]])
    snap = make_snapshot(np.vstack([p, extra]), R)
    assert an.discs_apart_from_pile(snap) == 4
    left, right = an.angle_of_repose(snap)
    assert abs(left - angle) < 0.5 and abs(right - angle) < 0.5
    # without the crater handling (the top taken as the highest point only) the crater's walls
    # would be fitted: check they are excluded
    fit = an.fit_angle_of_repose(snap)
    assert fit.top_left < -0.05 and fit.top_right > 0.05
    assert fit.left.points[:, 0].max() < fit.top_left + 1e-9


def test_angle_of_repose_of_two_peaked_pile():
    angle = 30.0
    snap = make_snapshot(hex_pile(angle, 0.25, peaks=[-0.2, 0.2]), R)
    fit = an.fit_angle_of_repose(snap)
    assert abs(fit.left.angle - angle) < 0.5 and abs(fit.right.angle - angle) < 0.5
    assert fit.top_left == pytest.approx(-0.2, abs=0.03)
    assert fit.top_right == pytest.approx(0.2, abs=0.03)


def test_angle_of_repose_asymmetric_pile():
    p = hex_points(150, 40, x0=-0.75)
    top = np.where(p[:, 0] < 0, 0.3 + p[:, 0] * math.tan(math.radians(35)), 0.3 - p[:, 0] * math.tan(math.radians(25)))
    snap = make_snapshot(p[p[:, 1] <= top], R)
    left, right = an.angle_of_repose(snap)
    assert abs(left - 35) < 0.5 and abs(right - 25) < 0.5


# ---- packing ------------------------------------------------------------------------------------


def test_packing_of_hexagonal_pile():
    snap = make_snapshot(hex_pile(25.0, 0.2), R)
    # a floor layer cut at a row of centres and a pixel incommensurate with the lattice: a
    # strip cut at another phase of the rows, or pixels aligned with the lattice, are off by
    # up to 0.005 in a core of this size
    pk = an.packing(snap, pixel=R / 11.37, floor_depth=R + 2 * math.sqrt(3) * R)
    assert pk.fraction == pytest.approx(math.pi / (2 * math.sqrt(3)), abs=0.002)  # 0.9069
    # the core excludes the surface layer and the floor layer
    assert pk.core_discs.sum() > 200
    assert snap.position[pk.core_discs, 1].min() > 2 * 2 * R
    # voids: the triangular gaps between three touching discs, (sqrt(3) - pi / 2) r^2 each
    gap = (math.sqrt(3) - math.pi / 2) * R * R
    assert np.median(pk.void_areas) == pytest.approx(gap, rel=0.1)
    # two gaps per disc in a hexagonal packing
    n_gap_expected = 2 * pk.core_area / (2 * math.sqrt(3) * R * R)
    assert len(pk.void_areas) == pytest.approx(n_gap_expected, rel=0.05)


def test_packing_of_random_packing_in_a_box():
    box = (0.0, 0.3, 0.0, 0.3)
    pos, rad = random_packing(box=box)
    snap = make_snapshot(pos, rad, contacts=False)
    exact = np.sum(np.pi * rad**2) / (0.3 * 0.3)
    assert an.packing_fraction(snap, region=box, pixel=0.0004) == pytest.approx(exact, abs=0.003)
    assert exact < 0.6  # random sequential addition stays well below close packing


def test_void_map_and_sizes_of_a_missing_disc():
    p = hex_points(40, 30)
    hole = np.argmin(np.hypot(p[:, 0] - 0.2, p[:, 1] - 0.13))
    snap = make_snapshot(np.delete(p, hole, axis=0), R)
    pk = an.packing(snap, region=(0.1, 0.3, 0.06, 0.2), pixel=R / 12)
    # the hole of a missing disc: its area plus the six gaps around it
    gap = (math.sqrt(3) - math.pi / 2) * R * R
    assert pk.void_areas.max() == pytest.approx(math.pi * R * R + 6 * gap, rel=0.05)
    assert pk.void_map.shape[0] > 0 and set(np.unique(pk.void_map)) <= {0, 1}
    hist = an.void_size_distribution(snap, region=(0.1, 0.3, 0.06, 0.2), pixel=R / 12)
    assert hist["n_voids"] == len(pk.void_areas) and sum(hist["counts"]) == hist["n_voids"]


def test_psi6_hexagonal_square_and_random():
    hexs = make_snapshot(hex_points(20, 15), R)
    z = an.psi6(hexs)
    ok = ~np.isnan(z)
    assert np.allclose(np.abs(z[ok]), 1.0)
    assert an.hexagonal_order(hexs)["psi6_global"] == pytest.approx(1.0)
    # from contacts as well (missing neighbours at the edges do not change it)
    assert np.allclose(np.abs(an.psi6(hexs, neighbours="contacts")[ok]), 1.0)
    sq = make_snapshot(square_points(15, 15), R)
    zs = an.psi6(sq)
    n_nb = np.bincount(np.concatenate(an.near_pairs(sq)), minlength=sq.n_discs)
    assert np.abs(zs[n_nb == 4]).max() < 1e-9  # 0, 90, 180, 270 deg: exp(6 i theta) = 1, -1, 1, -1
    assert np.abs(zs[n_nb == 3]) == pytest.approx(1 / 3)  # the edges: (1 - 1 + 1) / 3
    assert np.abs(zs[n_nb == 2]).max() < 1e-9  # the corners
    pos, rad = random_packing()
    rnd = make_snapshot(pos, rad, contacts=False)
    h = an.hexagonal_order(rnd, gap_tol=0.3, pile=np.ones(len(pos), dtype=bool))
    # few neighbours at random angles: |psi6| well below 1, and no common orientation
    assert h["psi6"] < 0.75 and h["psi6_global"] < 0.1


# ---- contacts and forces --------------------------------------------------------------------------


def test_coordination_of_hexagonal_packing():
    snap = make_snapshot(hex_pile(30.0, 0.2), R)
    pk = an.packing(snap)
    co = an.coordination(snap, core=pk.core_discs)
    assert co["mean_core"] == pytest.approx(6.0)
    assert max(co["distribution"]) == 6
    assert sum(co["distribution"].values()) == snap.n_discs
    bottom = np.sum(snap.position[:, 1] < 1.5 * R)
    assert co["floor_contacts"] == bottom and co["n_floor_discs"] == bottom
    assert co["mean"] < 6.0  # the surface discs have fewer
    sq = make_snapshot(square_points(10, 10), R)
    assert an.coordination(sq)["distribution"] == {2: 4, 3: 32, 4: 64}


def test_contact_modes_fraction():
    snap = make_snapshot(hex_points(10, 5), R)
    m = len(snap.contacts)
    static = np.arange(m) % 4 != 0
    snap.contacts.static = static
    cm = an.contact_modes(snap)
    dd = snap.contacts.j >= 0
    assert cm["static_fraction"] == pytest.approx(static[dd].mean())
    assert cm["static_fraction"] + cm["sliding_fraction"] == pytest.approx(1.0)
    assert cm["n_contacts"] + cm["n_floor_contacts"] == m


def test_rose_diagram_of_hexagonal_packing():
    snap = make_snapshot(hex_points(20, 15), R)
    od = an.orientation_distribution(snap)
    assert od["peaks"] == [0.0, 60.0, 120.0]
    frac = np.array(od["fraction"])
    c = np.array(od["bin_centres"])
    for a in (0, 60, 120):
        assert frac[c == a][0] == pytest.approx(1 / 3, abs=0.03)
    assert frac.sum() == pytest.approx(1.0)
    assert frac[~np.isin(c, [0, 60, 120])].max() == 0.0


def test_fabric_tensor():
    snap = make_snapshot(hex_points(30, 30), R)
    fb = an.fabric_tensor(snap)
    assert fb["anisotropy"] < 0.03  # three directions 60 deg apart: isotropic
    assert np.trace(np.array(fb["tensor"])) == pytest.approx(1.0)
    # without the horizontal contacts (the paper's monodisperse pile): F = diag(1/4, 3/4)
    c = snap.contacts
    d = snap.position[c.i] - snap.position[np.maximum(c.j, 0)]
    keep = (c.j < 0) | (np.abs(d[:, 1]) > 1e-9)
    for name in ("i", "j", "normal_force", "tangential_force", "overlap", "static", "delta_t"):
        setattr(c, name, getattr(c, name)[keep])
    fb = an.fabric_tensor(snap)
    assert fb["anisotropy"] == pytest.approx(1.0, abs=1e-5)
    assert fb["direction"] == pytest.approx(90.0, abs=0.1)  # the edges tilt it a little


def test_normal_force_distribution_of_exponential_forces():
    rng = np.random.default_rng(0)
    pos, rad = hex_points(120, 60), R
    snap = make_snapshot(pos, rad, force=lambda i, j, p: rng.exponential(7.0, len(i)))
    nf = an.normal_force_distribution(snap)
    assert nf["n"] > 20000
    assert nf["fraction_above_2"] == pytest.approx(math.exp(-2), abs=0.01)
    e = np.array(nf["edges"])
    d = np.array(nf["density"])
    xc = 0.5 * (e[1:] + e[:-1])
    # the histogram is a density of f = F / <F>: exp(-f) (bin-averaged)
    expected = (np.exp(-e[:-1]) - np.exp(-e[1:])) / np.diff(e)
    assert np.abs(d[xc < 2] - expected[xc < 2]).max() < 0.05
    f = snap.contacts.normal_force[snap.contacts.j >= 0] / nf["mean_force"]
    assert np.sum(d * np.diff(e)) == pytest.approx(np.mean(f <= 5.0))


def test_floor_pressure_profile_with_dip():
    p = hex_points(101, 1, x0=-0.5)
    # floor load: a dip of 0.6 at the centre, peaks at +-0.2 m
    load = lambda q: 2.0 - 0.8 * np.exp(-(q[:, 0] / 0.08) ** 2) - (np.abs(q[:, 0]) / 0.5) ** 2
    snap = make_snapshot(p, R, floor_force=load)
    fp = an.floor_pressure(snap, centre=0.0)
    fl = snap.contacts.j < 0
    assert fp["total"] == pytest.approx(snap.contacts.normal_force[fl].sum())
    assert np.sum(fp["pressure"]) * 2 * R == pytest.approx(fp["total"])
    xs = np.linspace(-0.5, 0.5, 10001)[:, None]
    assert fp["dip_ratio"] == pytest.approx(load(xs)[5000] / load(xs).max(), rel=0.02)  # 0.64
    assert fp["max"] == pytest.approx(load(xs).max() / (2 * R), rel=0.02)
    assert 0.1 < abs(fp["x_max"]) < 0.2
    flat = an.floor_pressure(make_snapshot(p, R, floor_force=lambda q: np.full(len(q), 3.0)), centre=0.0)
    assert flat["dip_ratio"] == pytest.approx(1.0)


# ---- events -------------------------------------------------------------------------------------


def _series(frames_pos, rad, dt=0.05):
    return [make_snapshot(p, rad, time=k * dt) for k, p in enumerate(frames_pos)]


def test_no_events_in_static_series():
    p = hex_pile(30.0, 0.15)
    frames = _series([p, p + 1e-5, p, p], R)
    assert an.detect_events(frames) == []


def test_surface_avalanche_detected():
    p = hex_pile(30.0, 0.15)
    snap = make_snapshot(p, R)
    s = an.surface(snap)
    t = math.radians(30)
    # a group of surface discs on the right flank, half way up, slides down the slope by 1.5 R
    sd = s.discs[(snap.position[s.discs, 0] > 0.08) & (snap.position[s.discs, 0] < 0.15)]
    q = p.copy()
    q[sd] += 1.5 * R * np.array([math.cos(t), -math.sin(t)])
    # a disc falling from the drop point: present in every frame, moving fast, never an event
    frames = [None] * 4
    frames[0] = make_snapshot(np.vstack([p, [[0.0, 2.9]]]), R, 0.0)
    frames[1] = make_snapshot(np.vstack([p, [[0.0, 2.8]]]), R, 0.05)
    frames[2] = make_snapshot(np.vstack([q, [[0.0, 2.6]]]), R, 0.10)
    frames[3] = make_snapshot(np.vstack([q, [[0.0, 2.3]]]), R, 0.15)
    ev = an.detect_events(frames)
    assert len(ev) == 1
    e = ev[0]
    assert e.kind == "surface_avalanche"
    assert e.size == len(sd) and set(e.discs) == set(sd.tolist())
    assert (e.t_start, e.t_end) == (0.05, 0.10)
    assert 0.08 < e.x < 0.16 and e.depth < 2 * R + 1e-3
    assert e.direction == pytest.approx(-30.0, abs=1e-6)
    assert len(p) not in e.discs  # the falling disc


def test_internal_landslide_and_rearrangement_detected():
    p = hex_pile(30.0, 0.2)
    snap = make_snapshot(p, R)
    depth = an.depth_below_surface(snap)
    # the block above a slip line from the left flank (x = -0.1) down to the floor near the
    # right toe, descending at 20 deg, slides by 0.5 R along the line
    t = math.radians(20)
    y_surf = 0.2 - 0.1 * math.tan(math.radians(30))
    above = p[:, 1] > y_surf - (p[:, 0] + 0.1) * math.tan(t)
    q = p.copy()
    q[above] += 0.5 * R * np.array([math.cos(t), -math.sin(t)])
    # a small disc deep inside the left part descends by 0.4 R
    deep = np.flatnonzero((p[:, 0] < -0.1) & (depth > 6 * R) & (p[:, 1] > 0.04))[0]
    q2 = q.copy()
    q2[deep, 1] -= 0.4 * R
    frames = _series([p, q, q2], R)
    ev = an.detect_events(frames)
    kinds = sorted(e.kind for e in ev)
    assert kinds == ["internal_landslide", "internal_rearrangement"]
    ls = next(e for e in ev if e.kind == "internal_landslide")
    assert ls.size == int(above.sum()) and ls.depth > 4 * R
    assert ls.slip_angle == pytest.approx(-20.0, abs=3.0)
    ir = next(e for e in ev if e.kind == "internal_rearrangement")
    assert ir.discs == [int(deep)] and ir.size == 1 and ir.t_start == pytest.approx(0.05)
    assert ir.direction == pytest.approx(-90.0)


def test_crater_at_impact():
    p = hex_pile(30.0, 0.15)
    top = np.flatnonzero(np.hypot(p[:, 0], p[:, 1] - 0.15) < 0.03)
    q = p.copy()
    q[top] += np.where(p[top, :1] > 0, 1, -1) * np.array([1.0 * R, 0.0]) - np.array([0, 0.5 * R])
    lander_before = [[0.0, 0.6]]
    lander_after = [[0.0, 0.15 - 0.5 * R]]
    frames = [make_snapshot(np.vstack([p, lander_before]), R, 0.0),
              make_snapshot(np.vstack([q, lander_after]), R, 0.05)]
    ev = an.detect_events(frames)
    assert [e.kind for e in ev] == ["crater"] * len(ev) and len(ev) >= 1
    assert sum(e.size for e in ev) == len(top)


def test_landslide_set_going_by_an_impact_is_not_a_crater():
    # the block above a slip line slides while a disc lands on its top: most of the moving
    # group is far from the impact, so it is a landslide (a crater is local to the impact)
    p = hex_pile(30.0, 0.2)
    t = math.radians(20)
    y_surf = 0.2 - 0.1 * math.tan(math.radians(30))
    above = p[:, 1] > y_surf - (p[:, 0] + 0.1) * math.tan(t)
    q = p.copy()
    q[above] += 0.5 * R * np.array([math.cos(t), -math.sin(t)])
    top = p[:, 1].max()
    frames = [make_snapshot(np.vstack([p, [[0.0, 0.6]]]), R, 0.0),
              make_snapshot(np.vstack([p, [[0.0, 0.5]]]), R, 0.05),
              make_snapshot(np.vstack([q, [[0.0, top + 2 * R - 0.5 * R]]]), R, 0.10)]
    ev = an.detect_events(frames)
    assert [e.kind for e in ev] == ["internal_landslide"]
    assert ev[0].size == int(above.sum())
    # with every group near an impact called a crater (the old rule), it was one
    ev = an.detect_events(frames, crater_fraction=0.0)
    assert [e.kind for e in ev] == ["crater"]


def test_events_merge_over_consecutive_frames():
    p = hex_pile(30.0, 0.15)
    snap = make_snapshot(p, R)
    s = an.surface(snap)
    sd = s.discs[(snap.position[s.discs, 0] > 0.05) & (snap.position[s.discs, 0] < 0.12)]
    step = 0.6 * R * np.array([math.cos(math.radians(30)), -math.sin(math.radians(30))])
    fr = [p.copy()]
    for k in range(3):
        q = fr[-1].copy()
        q[sd] += step
        fr.append(q)
    fr.append(fr[-1].copy())
    ev = an.detect_events(_series(fr, R))
    assert len(ev) == 1 and ev[0].kind == "surface_avalanche"
    assert ev[0].t_start == pytest.approx(0.0) and ev[0].t_end == pytest.approx(0.15)
    assert len(an.detect_events(_series(fr, R), merge=False)) == 3


# ---- together ------------------------------------------------------------------------------------


class _FakeRun:
    def __init__(self, frames, path):
        self.snapshots = frames
        self.final = frames[-1]
        self.path = path

    @property
    def config(self):
        raise RuntimeError("no config")


def test_analyze_run_json_table_and_figures(tmp_path):
    p = hex_pile(30.0, 0.12)
    frames = _series([p, p], R)
    run = _FakeRun(frames, tmp_path)
    res = an.analyze_run(run)
    text = json.dumps(res, allow_nan=False)  # strictly JSON: NaN written as null
    assert json.loads(text)["final"]["n_pile"] == len(p)
    assert abs(res["final"]["angle_left"] - 30) < 1.0
    assert res["events"]["summary"]["surface_avalanche"]["count"] == 0
    table = an.format_table(res)
    assert "angle of repose left" in table and "packing fraction" in table
    assert len(an.format_table([res, res]).splitlines()[0].split()) >= 3
    out = an.write_analysis(run)
    stress_files = ["stress.npz", "stress_field.npz", "base_pressure.csv"]
    assert out["files"] == [str(tmp_path / n) for n in ["analysis.json", *stress_files]]
    assert json.loads((tmp_path / "analysis.json").read_text()) == out["results"]
    figures = write_figures(run.final, out["results"], tmp_path)
    names = sorted(pth.name for pth in figures)
    assert names == ["analysis_angle.png", "analysis_event_sizes.png", "analysis_events.png", "analysis_forces.png",
                     "analysis_rose.png"]
    assert all((tmp_path / n).stat().st_size > 1000 for n in names)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["analysis.json", *stress_files, *names])  # no temporary left


def test_schema_paths_and_a_shared_context():
    snap = make_snapshot(hex_pile(30.0, 0.12), R)
    res = {"final": an.analyze(snap), "events": {"summary": an.event_summary([])}}
    for f in an.SCHEMA:  # every reported number is where the schema says
        node = res
        for step in f.path:
            assert step in node, f.key
            node = node[step]
    assert an.result_columns(res)["coordination"] == res["final"]["coordination"]["mean"]
    ctx = an.PileContext.of(snap)
    assert an.coordination(snap, ctx=ctx) == an.coordination(snap)
    assert an.floor_pressure(snap, ctx=ctx) == an.floor_pressure(snap)
    assert an.fit_angle_of_repose(snap, ctx=ctx).angles == an.fit_angle_of_repose(snap).angles
