"""Walls (engine/walls.py) against analytic cases: MODEL.md section 8's laws, met at the
closest point of a segment, with the wall's own velocity; m = 0.05 kg, k = 1e5 N/m.

Tolerances are MODEL.md's: restitution within 0.01, energy drift below 1e-4 relative; the
incline and the drum are its incline case on a segment instead of tilted gravity.
"""

import math

import numpy as np
import pytest

from conftest import config, pooled_sim

G = 9.81
M = 0.05
K = 1e5
DT = 1e-5
R = 0.0125
ZERO_G = (0.0, 0.0)

# cases of many steps: on the parallel kernel (one launch a step) they would take minutes
SERIAL_ONLY = {"test_a_closed_box_shaken_hard_keeps_every_disc_inside",
               "test_energy_of_an_elastic_disc_in_a_closed_box_is_conserved",
               "test_a_disc_in_a_slowly_rotating_drum_is_carried_up_and_slides_at_atan_mu_s"}


def pytest_generate_tests(metafunc):
    if "kernel_mode" in metafunc.fixturenames:
        serial_only = metafunc.function.__name__ in SERIAL_ONLY
        metafunc.parametrize("kernel_mode", ["serial"] if serial_only else ["serial", "parallel"])


@pytest.fixture
def make_sim(make_sim, kernel_mode):
    def make(cfg, capacity=8):
        return make_sim(cfg.replace(numerics={"kernel_mode": kernel_mode}), capacity)

    return make


def box(sim, x0, y0, x1, y1):
    """Four walls, counter-clockwise: a closed box."""
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    for k in range(4):
        sim.add_wall(corners[k], corners[(k + 1) % 4])


def along(s, direction):
    return s.position[0] @ np.asarray(direction)


@pytest.mark.parametrize("e", [0.3, 0.9])
def test_a_disc_bounces_off_a_vertical_wall_with_the_configured_restitution(make_sim, e):
    sim = make_sim(config(material=dict(restitution=e, mu_s=0.0, mu_d=0.0)))
    sim.gravity = ZERO_G
    sim.add_wall((1.0, 0.5), (1.0, 1.5))
    sim.add_disc((1.0 - R - 1e-4, 1.0), R, velocity=(1.0, 0.0), mass=M)
    for _ in range(100):
        sim.advance(100)
        if sim.snapshot().velocity[0, 0] < 0 and not len(sim.snapshot().contacts):
            break
    s = sim.snapshot()
    assert -s.velocity[0, 0] == pytest.approx(e, abs=0.01)
    assert s.velocity[0, 1] == pytest.approx(0.0, abs=1e-12)


def incline(sim, degrees, length=2.0, ramp=0.05):
    """A segment through (0, 1) tilted down to the right by `degrees` and a disc resting on it;
    gravity starts normal to the segment (the disc at its static overlap) and turns to the
    vertical over `ramp` s: MODEL.md's incline case (tilt ramped over 50 ms) on a segment.
    Returns the unit vector down the slope."""
    th = math.radians(degrees)
    down = np.array([math.cos(th), -math.sin(th)])
    normal = np.array([math.sin(th), math.cos(th)])
    a = np.array([0.0, 1.0]) - down * length / 2
    sim.add_wall(a, a + down * length)
    sim.gravity = -G * normal
    sim.add_disc(np.array([0.0, 1.0]) + normal * (R - M * G / K), R, mass=M)
    sim.advance(2000)  # at rest on it, the contact static
    steps = int(ramp / DT / 50)
    for k in range(1, 51):
        phi = th * (1 - k / 50)  # the angle of gravity from the vertical
        sim.gravity = (-G * math.sin(phi), -G * math.cos(phi))
        sim.advance(steps)
    return down


@pytest.mark.parametrize("degrees, holds", [(25.0, True), (28.0, False)])
def test_a_disc_on_a_tilted_segment_holds_below_atan_mu_s_and_slides_above(make_sim, degrees, holds):
    sim = make_sim(config(material=dict(mu_s=0.5, mu_d=0.3)))  # atan(0.5) = 26.57 deg
    down = incline(sim, degrees)
    x0 = along(sim.snapshot(), down)
    sim.advance(20000)  # 0.2 s held
    s = sim.snapshot()
    moved = along(s, down) - x0
    if holds:
        assert abs(moved) < 1e-5 and s.contacts.static[0]
    else:
        assert moved > 1e-2 and not s.contacts.static[0]
    assert s.contacts.j[0] == -2  # the record is keyed by the wall (w = 0)


def test_a_disc_sliding_down_a_segment_accelerates_at_g_sin_minus_mu_d_cos(make_sim):
    sim = make_sim(config(material=dict(mu_s=0.5, mu_d=0.3)))
    down = incline(sim, 30.0)
    sim.advance(5000)
    s1 = sim.snapshot()
    sim.advance(10000)
    s2 = sim.snapshot()
    a = (s2.velocity[0] - s1.velocity[0]) @ down / (s2.time - s1.time)
    th = math.radians(30)
    assert a == pytest.approx(G * (math.sin(th) - 0.3 * math.cos(th)), rel=1e-3)  # 2.3563 m/s^2


def test_a_corner_contact_pushes_from_the_corner_to_the_centre(make_sim):
    """A disc beyond a segment's end, 0.01 m from the end point: the force is k_n (R - 0.01)
    along the line from the corner to the centre (elastic, so no damper in the first step)."""
    sim = make_sim(config(material=dict(restitution=1.0, mu_s=0.5, mu_d=0.3)))
    sim.gravity = ZERO_G
    sim.add_wall((0.0, 1.0), (1.0, 1.0))
    centre = np.array([1.0 + 0.006, 1.0 + 0.008])  # 0.01 m from the corner (1, 1), beyond the end
    with pytest.warns(RuntimeWarning, match="overlapping"):  # 20 % of its radius, on purpose
        sim.add_disc(centre, R, mass=M)
    sim.advance(1)
    s = sim.snapshot()
    f = s.force[0]
    expected = (centre - (1.0, 1.0)) / 0.01
    assert np.linalg.norm(f) == pytest.approx(K * (R - 0.01), rel=1e-3)
    assert f / np.linalg.norm(f) == pytest.approx(expected, abs=1e-6)


def test_a_moving_wall_carries_a_resting_disc_by_friction(make_sim):
    """A floor segment sliding at 0.5 m/s under a disc at rest: friction mu_d m g accelerates
    the disc (momentum gained = impulse of mu_d m g) until it sticks and moves with the wall."""
    sim = make_sim(config(material=dict(mu_s=0.5, mu_d=0.3)))
    v_wall = 0.5
    sim.add_wall((-5.0, 1.0), (5.0, 1.0), velocity=(v_wall, 0.0))
    sim.add_disc((0.0, 1.0 + R - M * G / K), R, mass=M)
    sim.advance(10000)  # 0.1 s, while slipping
    s = sim.snapshot()
    assert M * s.velocity[0, 0] == pytest.approx(0.3 * M * G * 0.1, rel=0.01)
    sim.advance(40000)  # 0.5 s: stuck, moving with the wall
    s = sim.snapshot()
    assert s.velocity[0, 0] == pytest.approx(v_wall, abs=1e-3)
    assert s.contacts.static[0]
    assert s.walls[0, 0] == pytest.approx(-5.0 + v_wall * s.time, abs=1e-9)


def test_a_closed_box_shaken_hard_keeps_every_disc_inside(make_sim):
    """40 discs in a closed box, gravity of 5 g turned to a new direction every 20 ms for 1 s:
    no disc centre ever passes a wall (the deepest overlap stays far below a radius)."""
    sim = make_sim(config(material=dict(mu_s=0.5, mu_d=0.4)), capacity=40)
    x0, y0, x1, y1 = 0.0, 1.0, 0.4, 1.3
    box(sim, x0, y0, x1, y1)
    rng = np.random.default_rng(3)
    xs, ys = np.meshgrid(np.linspace(0.04, 0.36, 8), np.linspace(1.04, 1.2, 5))
    sim.add_discs(np.c_[xs.ravel(), ys.ravel()], rng.uniform(0.012, 0.018, 40))
    for k in range(50):
        th = rng.uniform(0, 2 * math.pi)
        sim.gravity = (5 * G * math.cos(th), 5 * G * math.sin(th))
        sim.advance(2000)
        p = sim.snapshot().position
        assert (p[:, 0] > x0).all() and (p[:, 0] < x1).all(), f"a disc left through a side at step {sim.step_count}"
        assert (p[:, 1] > y0).all() and (p[:, 1] < y1).all(), f"a disc left through the floor or lid at step {sim.step_count}"
    assert sim.max_overlap_ratio < 0.3


def test_energy_of_an_elastic_disc_in_a_closed_box_is_conserved(make_sim):
    sim = make_sim(config(material=dict(restitution=1.0, mu_s=0.0, mu_d=0.0)))
    box(sim, 0.0, 1.0, 0.5, 1.5)
    sim.add_disc((0.25, 1.25), R, velocity=(1.3, 0.7), mass=M)

    def energy():
        s = sim.snapshot()
        return s.kinetic_energy() + M * G * s.position[0, 1]

    e0 = energy()
    bounces = 0
    vx = 1.3
    for _ in range(200):  # 2 s: 5 side-wall bounces and more on the bottom and the lid
        sim.advance(1000)
        v = sim.snapshot().velocity[0, 0]
        bounces += np.sign(v) != np.sign(vx)
        vx = v
    assert bounces >= 4
    assert abs(energy() - e0) / e0 < 1e-4


def drum(sim, radius, centre, omega, sides=360):
    """A polygon of `sides` segments, its vertices on the circle, turning at omega about centre."""
    phi = np.linspace(0, 2 * math.pi, sides + 1)
    pts = np.c_[centre[0] + radius * np.cos(phi), centre[1] + radius * np.sin(phi)]
    for k in range(sides):
        sim.add_wall(pts[k], pts[k + 1], centre=centre, omega=omega)


def test_a_disc_in_a_slowly_rotating_drum_is_carried_up_and_slides_at_atan_mu_s(make_sim):
    """Without rotation, static friction carries the disc up the turning drum wall until the
    slope under it reaches atan(mu_s) = 26.57 deg; it then slides back, and again (stick-slip).
    The polygon's facets tilt the local slope by at most 180 / sides = 0.5 deg."""
    sim = make_sim(config(material=dict(mu_s=0.5, mu_d=0.3)))
    centre, radius = (0.0, 1.0), 0.5
    drum(sim, radius, centre, omega=0.3)
    sim.add_disc((0.0, centre[1] - radius + R - M * G / K), R, mass=M)
    angles = []
    for _ in range(300):  # 3 s
        sim.advance(1000)
        x, y = sim.snapshot().position[0]
        angles.append(math.degrees(math.atan2(x - centre[0], centre[1] - y)))
    angles = np.array(angles)
    peak = int(np.argmax(angles[:150]))
    assert angles[peak] == pytest.approx(math.degrees(math.atan(0.5)), abs=1.0)
    assert angles[peak:peak + 30].min() < angles[peak] - 2.0  # it slid back down
    assert angles.max() < 28.0  # and never climbs past the friction angle


def test_walls_in_both_kernel_modes_agree(_sim_pool):
    """24 discs dropped into a box whose lid slides and whose side turns: serial against
    parallel after 20,000 steps, to 1e-9 m (the engine's agreement of the two kernels)."""
    final = {}
    for mode in ("serial", "parallel"):
        sim = pooled_sim(_sim_pool, config(numerics={"kernel_mode": mode}), 24)
        box(sim, 0.0, 0.0, 0.3, 0.5)
        sim.add_wall((0.0, 0.3), (0.3, 0.3), velocity=(0.2, -0.5))
        sim.add_wall((0.15, 0.05), (0.25, 0.05), centre=(0.2, 0.05), omega=3.0, remove_at=0.15)
        xs, ys = np.meshgrid(np.linspace(0.03, 0.27, 6), np.linspace(0.1, 0.25, 4))
        sim.add_discs(np.c_[xs.ravel(), ys.ravel()], np.linspace(0.01, 0.02, 24),
                      velocities=np.tile([0.3, -0.2], (24, 1)))
        sim.advance(20000)
        final[mode] = sim.snapshot()
    c = final["serial"].contacts
    assert (c.j <= -2).sum() >= 2 and (c.j >= 0).sum() >= 2  # walls and discs in play
    assert np.abs(final["serial"].position - final["parallel"].position).max() < 1e-9
    assert not final["serial"].wall_active[5] and final["serial"].wall_active[4]


def test_a_zero_length_wall_is_refused_naming_the_key(make_sim):
    sim = make_sim(config())
    with pytest.raises(ValueError, match="wall: a segment needs two distinct end points"):
        sim.add_wall((1.0, 1.0), (1.0, 1.0))
    with pytest.raises(ValueError, match="wall.omega"):
        sim.add_wall((0.0, 1.0), (1.0, 1.0), omega=float("nan"))


@pytest.mark.parametrize("e", [0.3, 0.9])
def test_a_disc_bounces_off_a_glued_disc_as_off_a_wall(make_sim, e):
    """A glued disc meets others as if of infinite mass: a head-on impact rebounds with the
    configured restitution of a disc-wall impact (with m_eff = m / 2 it would be another)."""
    sim = make_sim(config(material=dict(restitution=e, mu_s=0.0, mu_d=0.0)))
    sim.gravity = ZERO_G
    sim.add_discs([(1.0, 1.0)], [R], frozen=np.array([True]))
    sim.add_disc((1.0, 1.0 + 2 * R + 1e-4), R, velocity=(0.0, -1.0), mass=M)
    for _ in range(100):
        sim.advance(100)
        s = sim.snapshot()
        if s.velocity[1, 1] > 0 and not len(s.contacts):
            break
    assert s.velocity[1, 1] == pytest.approx(e, abs=0.01)
    assert (s.position[0] == (1.0, 1.0)).all() and (s.velocity[0] == 0).all()
    assert s.frozen.tolist() == [True, False]


def test_a_frozen_disc_cannot_be_given_a_velocity(make_sim):
    sim = make_sim(config())
    with pytest.raises(ValueError, match=r"velocities\[0\]: disc 0 is frozen"):
        sim.add_discs([(0.0, 1.0)], [R], velocities=[(1.0, 0.0)], frozen=np.array([True]))


def test_without_the_floor_a_disc_falls_through_y_0(make_sim):
    sim = make_sim(config(domain={"floor": False}))
    sim.add_disc((0.0, 0.1), R, mass=M)
    sim.advance(20000)  # 0.2 s: y = 0.1 - g t^2 / 2 = -0.0962
    s = sim.snapshot()
    assert s.position[0, 1] == pytest.approx(0.1 - 0.5 * G * 0.2**2, abs=1e-6)
    assert not s.floor and not len(s.contacts)


def test_a_checkpoint_with_moving_walls_continues_bit_for_bit(make_sim, tmp_path, kernel_mode):
    from taichi_pile.engine.simulation import Simulation

    def world():
        sim = make_sim(config(), capacity=12)
        box(sim, 0.0, 0.0, 0.3, 0.4)
        sim.add_wall((0.05, 0.2), (0.25, 0.2), centre=(0.15, 0.2), omega=2.0, remove_at=0.05)
        sim.add_discs(np.c_[np.linspace(0.03, 0.27, 12), np.full(12, 0.1)], np.full(12, 0.01))
        return sim

    sim = world()
    sim.advance(3000)
    path = sim.save(tmp_path / "walls.npz")
    sim.advance(4000)
    expected = sim.snapshot()
    resumed = Simulation.load(path)
    resumed.advance(4000)
    got = resumed.snapshot()
    assert (got.position == expected.position).all()
    assert (got.walls == expected.walls).all() and (got.wall_active == expected.wall_active).all()
    assert not got.wall_active[4]
