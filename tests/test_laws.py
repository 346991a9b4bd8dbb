"""The standard DEM laws beside the paper's (docs/laws.md) against analytic cases: the
Coulomb-limited history spring and the two rolling resistances (m = 0.05 kg, k = 1e5 N/m)."""

import math

import numpy as np
import pytest

import taichi_pile as tp
from taichi_pile import laws
from conftest import config
from test_physics import DT, G, K, M, R, resting_on_floor, tilt

MODES = ["serial", "parallel"]


def spring(mode="serial", rotation=False, **material):
    return config(material=dict(tangential="coulomb-spring", **material), rotation=rotation,
                  numerics=dict(kernel_mode=mode))


# ---- the Coulomb-limited history spring ---------------------------------------------------------


@pytest.mark.parametrize("mode", MODES)
def test_spring_slide_stops_where_coulomb_says(make_sim, mode):
    mu = 0.3
    sim = make_sim(spring(mode, mu_s=mu, mu_d=mu))
    resting_on_floor(sim, velocity=(1.0, 0.0))
    sim.advance(int(0.2 / DT))  # sliding at the cap: a = -mu g exactly
    s = sim.snapshot()
    assert s.velocity[0, 0] == pytest.approx(1.0 - mu * G * 0.2, abs=1e-9)
    assert not s.contacts.static[0]
    sim.advance(int(0.3 / DT))
    s = sim.snapshot()
    assert s.contacts.static[0] and abs(s.velocity[0, 0]) < 1e-9
    # v0^2 / (2 mu g) = 0.16989 m; the spring's elastic offset is mu m g / k_t = 1.5e-6 m
    offset = mu * M * G / K
    assert s.position[0, 0] == pytest.approx(1.0 / (2 * mu * G), abs=2 * offset)


@pytest.mark.parametrize("degrees, holds", [(26.3, True), (26.8, False)])
def test_spring_incline_holds_below_and_slides_above_atan_mu(make_sim, degrees, holds):
    sim = make_sim(spring(mu_s=0.5, mu_d=0.3))  # atan(0.5) = 26.565 deg
    resting_on_floor(sim)
    s = tilt(sim, degrees)
    if holds:
        # held by the spring alone: k_t xi = m g sin(theta) -> |x| = 2.2e-6 m
        assert abs(s.position[0, 0]) < 1.1 * M * G * math.sin(math.radians(degrees)) / K
        assert s.contacts.static[0] and abs(s.velocity[0, 0]) < 1e-9
    else:  # sliding for the 0.2 s hold at a = g (sin - mu_s cos) = 0.0451 m/s^2
        th = math.radians(degrees)
        assert not s.contacts.static[0] and s.position[0, 0] > 100 * M * G / K
        assert s.velocity[0, 0] == pytest.approx(0.2 * G * (math.sin(th) - 0.5 * math.cos(th)), rel=0.05)


def test_spring_incline_at_30_degrees_slides_with_mu_s(make_sim):
    """One mu for the cap, the static one: a = g (sin - mu_s cos), not mu_d's 2.3563 m/s^2."""
    sim = make_sim(spring(mu_s=0.5, mu_d=0.3))
    resting_on_floor(sim)
    s1 = tilt(sim, 30.0, hold=0.05)
    s2 = (sim.advance(10000), sim.snapshot())[1]
    a = (s2.velocity[0, 0] - s1.velocity[0, 0]) / (s2.time - s1.time)
    th = math.radians(30)
    assert a == pytest.approx(G * (math.sin(th) - 0.5 * math.cos(th)), rel=1e-6)  # 0.65734


@pytest.mark.parametrize("mode", MODES)
def test_spring_cap_holds_at_every_step_of_a_random_packing(make_sim, mode):
    mu = 0.4
    sim = make_sim(spring(mode, rotation=True, mu_s=mu, mu_d=mu), capacity=40)
    rng = np.random.default_rng(3)
    k = np.arange(36)
    pos = np.stack([(k % 6) * 0.05 + rng.uniform(-0.01, 0.01, 36), 0.03 + (k // 6) * 0.05], axis=1)
    sim.add_discs(pos, rng.uniform(0.01, 0.02, 36), velocities=rng.normal(0, 0.5, (36, 2)))
    worst, at_cap, below = 0.0, 0, 0
    for _ in range(1500):
        sim.advance(2)
        c = sim.snapshot().contacts
        if len(c):
            cap = mu * np.maximum(c.normal_force, 0.0)
            worst = max(worst, float(np.max(np.abs(c.tangential_force) - cap * (1 + 1e-12))))
            at_cap += int(np.sum(~c.static))
            below += int(np.sum(c.static))
    assert worst <= 1e-15
    assert at_cap > 100 and below > 100  # both branches of the law were exercised


# ---- rolling resistance -------------------------------------------------------------------------


def rolling(law, mode="serial", mu_r=0.1, **material):
    return config(rotation=True, material=dict(rolling=law, mu_r=mu_r, **material),
                  numerics=dict(kernel_mode=mode))


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("law", ["constant", "elastic-plastic"])
def test_rolling_disc_decelerates_at_two_thirds_mu_r_g_and_stops(make_sim, law, mode):
    """Rolling without slip (I = m R^2 / 2): m a = F_x, I alpha = R F_x + M_r, a = -R alpha,
    M_r = mu_r R m g, so a = -M_r / (m R + I / R) = -(2/3) mu_r g; it stops after
    v0^2 / (2 a) = 3 v0^2 / (4 mu_r g). The elastic-plastic spring is at its cap while rolling."""
    mu_r, v0 = 0.1, 0.5
    sim = make_sim(rolling(law, mode, mu_r))
    resting_on_floor(sim, velocity=(v0, 0.0), omega=-v0 / R)
    sim.advance(10000)
    s1 = sim.snapshot()
    sim.advance(40000)
    s2 = sim.snapshot()
    a = (s2.velocity[0, 0] - s1.velocity[0, 0]) / (s2.time - s1.time)
    assert a == pytest.approx(-2 / 3 * mu_r * G, rel=1e-4)
    assert s2.velocity[0, 0] == pytest.approx(-R * s2.omega[0], rel=1e-6)  # no slip
    sim.advance(int(0.5 / DT))
    s = sim.snapshot()
    assert abs(s.omega[0]) < 1e-3 and abs(s.velocity[0, 0]) < 1e-5
    # from s1 on (the elastic-plastic contact starts below its cap, where its dashpot takes
    # 0.4 % of v0 in the first 50 us): constant, the regularisation window |omega| < eps / R
    # adds about eps (1.5 eps / (mu_r g)) = 1.5e-4 m; elastic-plastic, the spring's R M_r / k_r
    v1 = s1.velocity[0, 0]
    assert s.position[0, 0] == pytest.approx(s1.position[0, 0] + 3 * v1**2 / (4 * mu_r * G), abs=2e-4)
    if law == "constant":
        assert s.position[0, 0] == pytest.approx(3 * v0**2 / (4 * mu_r * G), abs=2e-4)  # 0.19113 m


@pytest.mark.parametrize("mode", MODES)
def test_elastic_plastic_rolling_spring_oscillates_and_comes_to_rest(make_sim, mode):
    """A small spin (below the cap) rocks the disc on its rolling spring: omega_r =
    sqrt(k_r / I_r) with I_r = I + m R^2 = 1.5 m R^2, damped at eta_r: period
    2 pi / (omega_r sqrt(1 - eta_r^2)) = 38.0 ms for mu_r = 0.1."""
    mu_r, eta_r, w0 = 0.1, 0.3, 0.1
    sim = make_sim(rolling("elastic-plastic", mode, mu_r, eta_r=eta_r))
    resting_on_floor(sim, velocity=(-w0 * R, 0.0), omega=w0)
    k_r = laws.rolling_stiffness(K, mu_r, R)
    i_r = laws.rolling_inertia(0.5 * M * R * R, M, R)
    period = 2 * math.pi / (math.sqrt(k_r / i_r) * math.sqrt(1 - eta_r**2))
    assert period == pytest.approx(0.0380, abs=1e-4)
    crossings, w_prev = [], w0
    for step in range(1, 12001):
        sim.advance(1)
        w = float(sim.snapshot().omega[0])
        if w * w_prev < 0:
            crossings.append(step * DT)
        w_prev = w
    assert len(crossings) >= 6  # it oscillates
    half = np.diff(crossings[:6])
    # the tangential spring (k_t) in series softens the mode slightly: within 2 %
    assert 2 * half.mean() == pytest.approx(period, rel=0.02)
    sim.advance(30000)
    s = sim.snapshot()
    assert abs(s.omega[0]) < 1e-9 and abs(s.velocity[0, 0]) < 1e-11  # at rest


# ---- configuration ------------------------------------------------------------------------------


def test_new_material_keys_are_validated():
    with pytest.raises(tp.ConfigError, match="material.tangential"):
        config(material=dict(tangential="hertz"))
    with pytest.raises(tp.ConfigError, match="floor.rolling"):
        config(floor=dict(rolling="constant", mu_r=0.1))  # rolling needs rotation
    with pytest.raises(tp.ConfigError, match="material.eta_r"):
        config(rotation=True, material=dict(rolling="elastic-plastic", eta_r=1.5))
    cfg = config(rotation=True, floor=dict(tangential="coulomb-spring", rolling="constant", mu_r=0.2))
    assert cfg.floor_material.tangential == "coulomb-spring" and cfg.material.tangential == "stick-slip"


def test_stability_index_includes_the_rolling_terms():
    """The elastic-plastic bound is exact for a floor contact: C_r / I = 2 eta_r mu_r sqrt(13.5 k_n / m)."""
    base = config(rotation=True)
    roll = config(rotation=True, material=dict(rolling="elastic-plastic", mu_r=0.1, eta_r=0.3))
    c0 = laws.contact_stability_index(base.floor_material, M, None, True, DT)
    c1 = laws.contact_stability_index(roll.floor_material, M, None, True, DT)
    k_r = laws.rolling_stiffness(K, 0.1, R)
    i_r = laws.rolling_inertia(0.5 * M * R * R, M, R)
    exact = laws.rolling_damping(0.3, i_r, k_r) / (0.5 * M * R * R)
    assert (c1 - c0) / DT == pytest.approx(exact, rel=1e-12)


# ---- the laws as pure functions (laws.py: the very functions the kernels compile) --------------


def test_coulomb_spring_caps_by_the_magnitude_of_an_attractive_normal_force():
    # an unclipped contact pulling with F_n = -2 N keeps mu |F_n| = 0.6 N of friction (LAMMPS)
    f_t, mode, xi = laws.coulomb_spring(v_t=1.0, f_n=-2.0, k_t=K, gamma_t=0.0, mu_s=0.3, dt=DT,
                                        is_new=False, xi_old=1e-3)
    assert mode == laws.DYNAMIC and f_t == pytest.approx(-0.6, rel=1e-12)
    assert K * xi == pytest.approx(0.6, rel=1e-12)  # the spring stays loaded at the cap
    # below the cap the spring force is -k_t xi - gamma_t v_t
    f_t, mode, xi = laws.coulomb_spring(v_t=0.1, f_n=10.0, k_t=K, gamma_t=2.0, mu_s=0.3, dt=DT,
                                        is_new=True, xi_old=5.0)
    assert mode == laws.STATIC and xi == pytest.approx(0.1 * DT) and f_t == pytest.approx(-(K * 0.1 * DT + 0.2))


def test_stick_slip_has_no_friction_while_the_normal_force_pulls():
    # the paper's law caps with max(F_n, 0): a pulling contact slides freely
    f_t, mode, _ = laws.stick_slip(v_t=1.0, f_n=-2.0, k_t=K, gamma_t=1.0, mu_s=0.3, mu_d=0.2, eps=1e-4,
                                   dt=DT, is_new=False, mode_old=laws.DYNAMIC, delta_old=0.0, vt_prev=1.0)
    assert mode == laws.DYNAMIC and f_t == 0.0


@pytest.mark.parametrize("v_t, mode_old, vt_prev, mode", [
    (5e-5, laws.DYNAMIC, 1.0, laws.STATIC),  # slowed below eps
    (-1.0, laws.DYNAMIC, 1.0, laws.STATIC),  # reversed across eps in one step
    (1.0, laws.DYNAMIC, 1.0, laws.DYNAMIC),  # keeps sliding
    (1.0, laws.STATIC, 0.0, laws.DYNAMIC),  # faster than eps
])
def test_stick_slip_switches_by_the_epsilon_criterion_and_sign_reversal(v_t, mode_old, vt_prev, mode):
    f_n, mu_d = 10.0, 0.2  # a fresh static spring k_t v_t dt of up to 1 N stays below mu_s F_n = 3 N
    f_t, got, delta_t = laws.stick_slip(v_t=v_t, f_n=f_n, k_t=K, gamma_t=0.0, mu_s=0.3, mu_d=mu_d, eps=1e-4,
                                        dt=DT, is_new=False, mode_old=mode_old, delta_old=0.0, vt_prev=vt_prev)
    assert got == mode
    if mode == laws.DYNAMIC:
        assert f_t == pytest.approx(-mu_d * f_n * math.copysign(1.0, v_t)) and delta_t == 0.0
    else:  # a fresh static spring: delta_t = v_t dt, F_t = -k_t delta_t
        assert delta_t == pytest.approx(v_t * DT) and f_t == pytest.approx(-K * v_t * DT)


def test_elastic_plastic_rolling_spring_is_capped_at_mu_r_r_f():
    m_max, k_r, c_r = 1e-3, 10.0, 0.5
    torque, spring, slope = laws.rolling_elastic_plastic(w_rel=1e3, m_max=m_max, k_r=k_r, c_r=c_r, dt=DT,
                                                         is_new=False, spring_old=0.0)
    assert spring == -m_max and torque == -m_max and slope == 0.0  # at the cap: no dashpot
    torque, spring, slope = laws.rolling_elastic_plastic(w_rel=1.0, m_max=m_max, k_r=k_r, c_r=c_r, dt=DT,
                                                         is_new=True, spring_old=0.7)
    assert spring == pytest.approx(-k_r * DT) and torque == pytest.approx(-k_r * DT - c_r) and slope == c_r
