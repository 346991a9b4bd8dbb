"""Stresses under the pile: per-disc Love-Weber stress, coarse-grained fields and the base
pressure (analysis/stress.py, coarse_grain.py, base_pressure.py), each an invariant or an
analytic number with its tolerance. The static states are small simulations run to rest."""

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import taichi_pile as tp
from taichi_pile import analysis as an
from taichi_pile.io.snapshot import Contacts, Snapshot

from conftest import pooled_sim

R = 0.01  # the discs of the static states
G = 9.81
_erf = np.vectorize(math.erf)


def _settle(pool, cfg, positions, seconds):
    sim = pooled_sim(pool, cfg, capacity=160)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        sim.add_discs(np.asarray(positions), np.full(len(positions), R))
        sim.advance(int(round(seconds / cfg.dt)))  # C reaches 0.2 (a warning) in the lattice
    return sim.snapshot()


@pytest.fixture(scope="module")
def heap(_sim_pool):
    """A triangular heap of 105 equal discs (hexagonal rows of 14, 13, ..., 1) on the open
    floor, at rest after 0.8 s (its floor load is the weight to 1e-7)."""
    pts = [((q - (14 - k - 1) / 2) * 2 * R, R + k * math.sqrt(3) * R) for k in range(14) for q in range(14 - k)]
    return _settle(_sim_pool, tp.Config(), pts, 0.8)


@pytest.fixture(scope="module")
def box(_sim_pool):
    """138 equal discs in a box 24 R wide (walls of the discs' material, mu = 0.5): 12
    hexagonal rows, the even ones of 12 discs touching both walls, at rest after 0.4 s."""
    cfg = tp.Config().replace(container={"kind": "box", "width": 24 * R, "height": 0.4})
    pts = [(-12 * R + R + 2 * R * q + (R if row % 2 else 0.0), R + row * math.sqrt(3) * R)
           for row in range(12) for q in range(12 - row % 2)]
    return _settle(_sim_pool, cfg, pts, 0.4)


def _weight(snap):
    return float(snap.mass.sum() * G)


def test_contact_geometry_gives_back_each_discs_force(heap, box):
    """The rebuilt normals (pairs, floor, walls) and forces sum, disc by disc, to the force
    the engine applied: the geometry and the sign conventions are those of the engine."""
    for snap in (heap, box):
        g = an.contact_geometry(snap)
        total = np.zeros((snap.n_discs, 2))
        np.add.at(total, g.i, g.force)
        np.add.at(total, g.j[g.disc], -g.force[g.disc])
        assert np.abs(total - snap.force).max() < 1e-9 * np.abs(snap.force).max()
    assert (box.contacts.j <= -2).sum() >= 12  # the walls are in play


def test_disc_stresses_sum_to_total_virial(box):
    """sum_i A_i sigma_i = -sum over contacts and both their ends of r (x) f, computed here
    contact by contact from the raw arrays, to round-off (1e-12 of its largest entry)."""
    c, p = box.contacts, box.position
    virial = np.zeros((2, 2))
    for i, j, fn, ft in zip(c.i, c.j, c.normal_force, c.tangential_force):
        if j >= 0:
            n = (p[i] - p[j]) / np.linalg.norm(p[i] - p[j])
        elif j == -1:
            n = np.array([0.0, 1.0])
        else:
            a, b = box.walls[-2 - j, :2], box.walls[-2 - j, 2:]
            q = a + np.clip(np.dot(p[i] - a, b - a) / np.dot(b - a, b - a), 0, 1) * (b - a)
            n = (p[i] - q) / np.linalg.norm(p[i] - q)
        f = fn * n + ft * np.array([-n[1], n[0]])
        virial += np.outer(box.radius[i] * n, f)  # -(-R_i n) (x) f on disc i
        if j >= 0:
            virial += np.outer(box.radius[j] * n, f)  # -(R_j n) (x) (-f) on disc j
    for phi in (1.0, 0.85):
        sig = an.stress(box, packing_fraction=phi)
        summed = (sig * an.disc_areas(box, phi)[:, None, None]).sum(axis=0)
        assert np.abs(summed - virial).max() < 1e-12 * np.abs(virial).max()
    assert an.pressure(an.stress(box)).min() >= 0  # compression is positive


def _pressed_pair(force, angle):
    """Two discs of radius R touching along direction `angle`, pressed together with `force`
    (N) between two walls perpendicular to that line: each disc carries two contacts of
    normal force `force`, no overlap."""
    n = np.array([math.cos(angle), math.sin(angle)])
    t = np.array([-n[1], n[0]])
    centre = np.array([0.0, 0.5])
    pos = np.array([centre - R * n, centre + R * n])
    walls = np.array([np.r_[centre - 2 * R * n - t, centre - 2 * R * n + t],
                      np.r_[centre + 2 * R * n - t, centre + 2 * R * n + t]])
    # contacts: disc 1 on disc 0 (n from 0 to 1), disc 0 on wall 0, disc 1 on wall 1
    c = Contacts(i=np.array([1, 0, 1], np.int32), j=np.array([0, -2, -3], np.int32),
                 normal_force=np.full(3, force), tangential_force=np.zeros(3), overlap=np.zeros(3),
                 static=np.ones(3, bool), delta_t=np.zeros(3))
    z = np.zeros((2, 2))
    return Snapshot(time=0.0, position=pos, velocity=z, angle=np.zeros(2), omega=np.zeros(2),
                    radius=np.full(2, R), mass=np.full(2, 0.05), order=np.arange(2), force=z.copy(),
                    contacts=c, walls=walls, wall_active=np.ones(2, bool), floor=False), n


def test_pressed_pair_gives_the_analytic_stress():
    """Each disc of a pair pressed with F along n: sigma = 2 F R / (pi R^2) n (x) n = 2 F / (pi R) n n
    (two contacts, each R n (x) F n), to 1e-12; principal stresses 2F/(pi R) and 0."""
    force, angle = 3.0, math.radians(30.0)
    snap, n = _pressed_pair(force, angle)
    expected = 2 * force / (math.pi * R) * np.outer(n, n)
    sig = an.stress(snap)
    assert np.abs(sig - expected).max() < 1e-12 * expected.max()
    s1, s2 = an.principal_stresses(sig)
    assert s1 == pytest.approx(np.full(2, 2 * force / (math.pi * R)), rel=1e-12)
    assert np.abs(s2).max() < 1e-9 * s1.max()


def test_kernel_width_to_the_limit_gives_per_disc_values():
    """With w = R / 50 the coarse-grained contact stress integrated over each disc of the
    pressed pair is A_i sigma_i within 2 % (what leaks is the kernel's tail at the contact
    points, of order w / R), and the density over each disc its mass within 1 %."""
    snap, n = _pressed_pair(3.0, math.radians(30.0))
    w = R / 50
    lo, hi = snap.position.min(axis=0) - 1.2 * R, snap.position.max(axis=0) + 1.2 * R
    x, y = (np.arange(lo[k], hi[k], w / 2) for k in (0, 1))
    cg = an.coarse_grain(snap, width=w, grid=(x, y))
    per_disc = an.stress(snap) * an.disc_areas(snap)[:, None, None]
    X, Y = np.meshgrid(cg.x, cg.y)
    for k in range(2):
        inside = (X - snap.position[k, 0]) ** 2 + (Y - snap.position[k, 1]) ** 2 < R**2
        integral = cg.contact_stress[inside].sum(axis=0) * cg.cell_area
        assert np.abs(integral - per_disc[k]).max() < 0.02 * np.abs(per_disc[k]).max()
        assert cg.density[inside].sum() * cg.cell_area == pytest.approx(snap.mass[k], rel=0.01)


@pytest.mark.parametrize("kernel", an.KERNELS)
def test_coarse_grained_density_integrates_to_the_mass(heap, kernel):
    """On the default grid (w = d, spacing w / 2) the density integrates to the discs' total
    mass within 1e-3 (the Gaussian leaves out its tail beyond 4 w, 3.4e-4), and the contact
    stress to the virial of the centre lines, sum_c l_c (x) f_c, within 1e-3."""
    cg = an.coarse_grain(heap, width=2 * R, kernel=kernel)
    assert cg.density.sum() * cg.cell_area == pytest.approx(heap.mass.sum(), rel=1e-3)
    g = an.contact_geometry(heap)
    virial = (g.centre_line[:, :, None] * g.force[:, None, :]).sum(axis=0)
    integral = cg.contact_stress.sum(axis=(0, 1)) * cg.cell_area
    assert np.abs(integral - virial).max() < 1e-3 * np.abs(virial).max()
    # at rest the kinetic stress is nothing next to the contact stress
    assert np.abs(cg.kinetic_stress).max() < 1e-9 * np.abs(cg.contact_stress).max()


def test_base_pressure_of_a_static_heap_integrates_to_its_weight(heap):
    """Every floor contact falls in one bin: sum p dx is the floor's load to round-off, for a
    bin width, a bin count and bin edges; and the heap at rest puts its whole weight on the
    floor (to 1e-5). The Gaussian-smoothed profile integrates to the same load (1e-9) and
    the shear to the floor's tangential forces."""
    fl = heap.contacts.j == -1
    load = float(heap.contacts.normal_force[fl].sum())
    assert load == pytest.approx(_weight(heap), rel=1e-5)
    edges = np.linspace(-0.2, 0.2, 17)
    for bins in (None, 0.013, 7, edges):
        x, p, shear = an.base_pressure(heap, bins=bins)
        widths = np.diff(edges) if bins is edges else np.full(len(x), x[1] - x[0])
        assert (p * widths).sum() == pytest.approx(load, rel=1e-12)
        assert (shear * widths).sum() == pytest.approx(heap.contacts.tangential_force[fl].sum(), abs=1e-9 * load)
    xs = np.arange(-0.3, 0.3, R / 10)
    _, p, _ = an.smoothed_base_pressure(heap, 2 * R, xs)
    assert p.sum() * (xs[1] - xs[0]) == pytest.approx(load, rel=1e-9)
    assert an.floor_pressure(heap)["total"] == pytest.approx(load, rel=1e-12)  # the old name still works


def test_pressure_dip_of_a_modulated_load_is_the_analytic_ratio():
    """Floor forces F(x) = 1 - a cos(2 pi x / L) on a long row of discs: the profile smoothed
    with a Gaussian of width w has its modulation damped by e = exp(-2 pi^2 w^2 / L^2), so the
    dip ratio p(0) / max p = (1 - a e) / (1 + a e), within 1e-3, for each width; a flat load
    has no dip (1 within 1e-3)."""
    a, L = 0.4, 10 * R
    xs = 2 * R * np.arange(-100, 101)
    forces = 1.0 - a * np.cos(2 * np.pi * xs / L)
    c = Contacts(i=np.arange(len(xs), dtype=np.int32), j=np.full(len(xs), -1, np.int32), normal_force=forces,
                 tangential_force=np.zeros(len(xs)), overlap=np.zeros(len(xs)), static=np.ones(len(xs), bool),
                 delta_t=np.zeros(len(xs)))
    z = np.zeros((len(xs), 2))
    pos = np.stack([xs, np.full(len(xs), R)], axis=1)
    snap = Snapshot(time=0.0, position=pos, velocity=z, angle=np.zeros(len(xs)), omega=np.zeros(len(xs)),
                    radius=np.full(len(xs), R), mass=np.full(len(xs), 0.05), order=np.arange(len(xs)),
                    force=z.copy(), contacts=c)
    out = an.pressure_dip(snap, width=2 * R, widths=(1.0, 2.0), centre=0.0)
    for key, w in (("1d", 2 * R), ("2d", 4 * R)):
        e = math.exp(-2 * math.pi**2 * w**2 / L**2)
        assert out["sensitivity"][key] == pytest.approx((1 - a * e) / (1 + a * e), abs=1e-3)
    assert out["dip_ratio"] == pytest.approx(out["sensitivity"]["1d"], abs=1e-12)
    snap.contacts.normal_force = np.ones(len(xs))
    assert an.pressure_dip(snap, width=4 * R, centre=0.0)["dip_ratio"] == pytest.approx(1.0, abs=1e-3)


def test_box_vertical_stress_carries_the_weight_above(box):
    """In the box at rest, the coarse-grained sigma_yy summed across a horizontal line at
    height y carries the weight of the discs above it less what the floor and walls hold
    above it (the force balance of the slice above y, with the kernel's own smoothing of
    "above": S(z) = (1 + erf(z / sqrt(2) w)) / 2), within 2e-3 of the weight, at five
    heights; the width-averaged sigma_yy is the hydrostatic rho_b g (H - y) with the
    measured bulk density within 2 % in the bulk; and the walls hold less than 1 % of the
    weight: a perfect lattice pushes on its walls (some 8 N) but mobilises almost no
    friction, so there is no Janssen screening at this depth."""
    w = 2 * R
    cg = an.coarse_grain(box, width=w)
    g = an.contact_geometry(box)
    bound = g.j < 0
    width = 24 * R
    top = float((box.position[:, 1] + box.radius).max())
    rho_b = box.mass.sum() / (width * top)  # kg/m^2, voids included
    wall_load = g.force[g.j <= -2, 1].sum()
    assert abs(wall_load) < 0.01 * _weight(box)

    def smooth_step(z):
        return 0.5 * (1 + _erf(z / (math.sqrt(2) * w)))

    for height in (0.03, 0.06, 0.1, 0.14, 0.17):
        y = cg.y[int(np.argmin(np.abs(cg.y - height)))]
        x, p, _ = an.field_base_pressure(cg, height)  # sigma_yy on the row at y
        through = p.sum() * (x[1] - x[0])
        above = G * (box.mass * smooth_step(box.position[:, 1] - y)).sum()
        held = (g.force[bound, 1] * smooth_step(g.point[bound, 1] - y)).sum()
        assert through == pytest.approx(above - held, abs=2e-3 * _weight(box))
        if 2 * w < y < top - 2 * w:
            assert through / width == pytest.approx(rho_b * G * (top - y), rel=0.02)


def test_analyze_writes_the_stress_files_and_reports_the_dip(heap, tmp_path):
    """write_stress_files: stress.npz holds analysis.stress, stress_field.npz integrates to
    the mass (1e-3), base_pressure.csv's binned and smoothed profiles both integrate to the
    floor's load (1e-9 and 1e-3: the smoothed one is sampled at the bins); analyze reports
    the load over the weight (1 to 1e-5 at rest) and the dip in its schema."""
    files = an.write_stress_files(heap, tmp_path)
    assert [Path(f).name for f in files] == list(an.STRESS_FILES)
    with np.load(tmp_path / "stress.npz") as z:
        assert np.array_equal(z["stress"], an.stress(heap))
    with np.load(tmp_path / "stress_field.npz") as z:
        area = (z["x"][1] - z["x"][0]) * (z["y"][1] - z["y"][0])
        assert z["density"].sum() * area == pytest.approx(heap.mass.sum(), rel=1e-3)
    table = np.loadtxt(tmp_path / "base_pressure.csv", delimiter=",", skiprows=2)
    dx = table[1, 0] - table[0, 0]
    load = heap.contacts.normal_force[heap.contacts.j == -1].sum()
    assert table[:, 1].sum() * dx == pytest.approx(load, rel=1e-9)
    assert table[:, 3].sum() * dx == pytest.approx(load, rel=1e-3)
    res = an.analyze(heap)
    assert res["base_pressure"]["load_over_weight"] == pytest.approx(1.0, abs=1e-5)
    cols = an.result_columns({"final": res})
    assert cols["dip_ratio"] == res["base_pressure"]["dip_ratio"] and 0 < cols["dip_ratio"] <= 1
    assert set(res["base_pressure"]["sensitivity"]) == {"1d", "2d", "3d", "5d"}
    assert cols["mean_pressure"] > 0


def test_a_pair_across_a_periodic_seam_is_the_pair_unwrapped():
    """With period L a pair pressed along 30 deg across x = 0 (disc 0 moved by +L) has the
    stress of the same pair unwrapped, to 1e-12; without the period its normal would be the
    wrapped centre line's, nearly horizontal. Its density field counts both images (1e-3)."""
    L = 1.0
    snap, _ = _pressed_pair(3.0, math.radians(30.0))
    only_pair = Contacts(*(np.asarray(a)[:1] for a in (snap.contacts.i, snap.contacts.j, snap.contacts.normal_force,
                                                      snap.contacts.tangential_force, snap.contacts.overlap,
                                                      snap.contacts.static, snap.contacts.delta_t)))
    snap.contacts, snap.walls, snap.wall_active = only_pair, np.zeros((0, 4)), np.zeros(0, bool)
    wrapped = Snapshot(**{**snap.__dict__, "position": snap.position + [[L, 0.0], [0.0, 0.0]]})
    assert np.abs(an.stress(wrapped, period=L) - an.stress(snap)).max() < 1e-12 * np.abs(an.stress(snap)).max()
    assert not np.allclose(an.stress(wrapped), an.stress(snap))
    w = R
    cg = an.coarse_grain(wrapped, width=w, grid=(np.arange(0.0, L, w / 2), np.arange(0.4, 0.6, w / 2)), period=L)
    assert cg.density.sum() * cg.cell_area == pytest.approx(snap.mass.sum(), rel=1e-3)  # both images counted


def test_kinetic_stress_and_velocity_of_moving_discs():
    """Discs without contacts, all moving with one velocity u: the velocity field is u and the
    kinetic stress zero (1e-12 of m u^2); two discs on the same spot moving at +u and -u: V = 0
    and the kinetic stress integrates to sum m u (x) u = 2 m u u (1e-3)."""
    u = np.array([0.3, -0.4])
    pos = np.array([(0.0, 0.5), (0.05, 0.5), (0.1, 0.52)])
    n = len(pos)
    snap = Snapshot(time=0.0, position=pos, velocity=np.tile(u, (n, 1)), angle=np.zeros(n), omega=np.zeros(n),
                    radius=np.full(n, R), mass=np.full(n, 0.05), order=np.arange(n), force=np.zeros((n, 2)))
    cg = an.coarse_grain(snap, width=R)
    heavy = cg.density > 1e-3 * cg.density.max()
    assert np.abs(cg.velocity[heavy] - u).max() < 1e-9
    assert np.abs(cg.kinetic_stress).max() < 1e-12 * cg.density.max() * (u @ u)
    both = Snapshot(time=0.0, position=np.array([(0.0, 0.5), (0.0, 0.5)]), velocity=np.array([u, -u]),
                    angle=np.zeros(2), omega=np.zeros(2), radius=np.full(2, R), mass=np.full(2, 0.05),
                    order=np.arange(2), force=np.zeros((2, 2)))
    cg = an.coarse_grain(both, width=R)
    assert np.abs(cg.velocity).max() < 1e-12
    integral = cg.kinetic_stress.sum(axis=(0, 1)) * cg.cell_area
    assert np.abs(integral - 2 * 0.05 * np.outer(u, u)).max() < 1e-3 * 0.05 * u @ u


def test_without_the_floor_the_base_is_the_containers_bottom():
    """No floor, a horizontal bottom wall at y = 0.2 (and a side wall): base_pressure reads the
    bottom's contacts only, sum p dx = their normal forces (1e-12), shear their tangential ones."""
    pos = np.array([(0.0, 0.2 + R), (2 * R, 0.2 + R), (4 * R, 0.2 + R)])
    walls = np.array([(-0.1, 0.2, 0.1, 0.2), (5 * R, 0.2, 5 * R, 0.4)])
    c = Contacts(i=np.array([0, 1, 2, 2], np.int32), j=np.array([-2, -2, -2, -3], np.int32),
                 normal_force=np.array([1.0, 2.0, 3.0, 7.0]), tangential_force=np.array([0.1, -0.2, 0.3, 5.0]),
                 overlap=np.zeros(4), static=np.ones(4, bool), delta_t=np.zeros(4))
    z = np.zeros((3, 2))
    snap = Snapshot(time=0.0, position=pos, velocity=z, angle=np.zeros(3), omega=np.zeros(3), radius=np.full(3, R),
                    mass=np.full(3, 0.05), order=np.arange(3), force=z.copy(), contacts=c, walls=walls,
                    wall_active=np.ones(2, bool), floor=False)
    x, p, shear = an.base_pressure(snap, bins=5)
    dx = x[1] - x[0]
    assert p.sum() * dx == pytest.approx(6.0, rel=1e-12) and shear.sum() * dx == pytest.approx(0.2, rel=1e-12)


def test_field_and_binned_base_pressure_agree_in_sign_and_size():
    """One disc on the floor with F_n = 2 N and F_t = 0.5 N: through the line y = R / 2 (the
    floor contact's branch vector crosses it) the field's p and shear (w = R / 20) integrate to
    the floor's 2 N and the binned shear's 0.5 N, within 1e-3: the same signs."""
    c = Contacts(i=np.array([0], np.int32), j=np.array([-1], np.int32), normal_force=np.array([2.0]),
                 tangential_force=np.array([0.5]), overlap=np.zeros(1), static=np.ones(1, bool), delta_t=np.zeros(1))
    z = np.zeros((1, 2))
    snap = Snapshot(time=0.0, position=np.array([[0.0, R]]), velocity=z, angle=np.zeros(1), omega=np.zeros(1),
                    radius=np.full(1, R), mass=np.full(1, 0.05), order=np.arange(1), force=z.copy(), contacts=c)
    w = R / 20
    cg = an.coarse_grain(snap, width=w, grid=(np.arange(-2 * R, 2 * R, w / 2), np.arange(-R, 3 * R, w / 2)))
    fx, fp, fs = an.field_base_pressure(cg, R / 2)
    dx = fx[1] - fx[0]
    assert fp.sum() * dx == pytest.approx(2.0, rel=1e-3)
    assert fs.sum() * dx == pytest.approx(0.5, rel=1e-3)
    binned = an.base_pressure(snap, bins=np.array([-R, R]))
    assert binned[2][0] * 2 * R == pytest.approx(0.5, rel=1e-12)
