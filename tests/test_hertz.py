"""The Hertz-Mindlin law (material.normal = "hertz", docs/laws.md section 4) against the analytic
Hertz impact and statics, through the public API (m = 0.05 kg, R = 12.5 mm, E = 100 MPa, nu = 0.3).

Tolerances are MODEL.md's for the analytic cases: |de| <= 0.01, |dt_c| <= 2 dt, and 0.5 % on
the largest overlap, which we ask of the peak force too.
"""

import math

import pytest

import taichi_pile as tp
from taichi_pile import laws
from conftest import config
from test_physics import DT, G, M, R, ZERO_G, impact

E, NU = 1e8, 0.3
K_HERTZ = 4.0 / 3.0 * E / (2.0 * (1.0 - NU * NU))  # 4/3 E*, hand-worked: 7.326e7 Pa
K_MINDLIN = 8.0 * E / (4.0 * (2.0 - NU) * (1.0 + NU))  # 8 G*: 9.050e7 Pa


def hertz(mode="serial", **material):
    mat = dict(normal="hertz", youngs_modulus=E, poisson_ratio=NU)
    mat.update(material)
    return config(material=mat, gravity=ZERO_G, numerics=dict(kernel_mode=mode))


def test_the_moduli_are_lammps_s():
    """E* = E / (2 (1 - nu^2)) and G* = E / (4 (2 - nu)(1 + nu)), LAMMPS's mix_stiffnessE/G of a
    type with itself; the defaults stay Hookean."""
    assert 4.0 / 3.0 * laws.hertz_modulus(E, NU) == pytest.approx(7.326007326e7, rel=1e-9)
    assert 8.0 * laws.mindlin_modulus(E, NU) == pytest.approx(9.049773756e7, rel=1e-9)
    assert tp.Config().material.normal == "hooke" and tp.Config().floor_material.normal == "hooke"
    assert hertz().material.hertz_constants[:2] == pytest.approx((K_HERTZ, K_MINDLIN), rel=1e-15)


@pytest.mark.parametrize("mode", ["serial", "parallel"])
@pytest.mark.parametrize("partner,speed", [("floor", 1.0), ("floor", 4.0), ("disc", 2.0), ("disc", 6.0)])
def test_undamped_head_on_impact_has_hertz_s_contact_time_and_peak_force(make_sim, mode, partner, speed):
    """t_c = 2.9432 delta_max / v, delta_max = (5 m_eff v^2 / (4 k_hertz sqrt(R_eff)))^(2/5),
    F_max = k_hertz sqrt(R_eff) delta_max^(3/2); the rebound is elastic."""
    sim = make_sim(hertz(mode, restitution=1.0, mu_s=0.0, mu_d=0.0))
    if partner == "floor":
        m_eff, r_eff = M, R
        sim.add_disc((0.0, R + 1e-4), R, velocity=(0.0, -speed))
    else:
        m_eff, r_eff = M / 2, R / 2
        sim.add_disc((-R - 5e-5, 1.0), R, velocity=(speed / 2, 0.0))
        sim.add_disc((R + 5e-5, 1.0), R, velocity=(-speed / 2, 0.0))
    t_c, delta_max, f_max = laws.hertz_impact(m_eff, r_eff, K_HERTZ, speed)
    steps, delta, force, v = impact(sim)
    assert abs(steps * DT - t_c) <= 2 * DT
    assert delta == pytest.approx(delta_max, rel=5e-3)
    assert force == pytest.approx(f_max, rel=5e-3)
    after = v[0, 1] if partner == "floor" else v[1, 0] - v[0, 0]
    assert after == pytest.approx(speed, rel=1e-4)


@pytest.mark.parametrize("clip", [True, False])
@pytest.mark.parametrize("e", [0.3, 0.5, 0.9])
def test_measured_restitution_equals_the_requested_one_at_every_speed(make_sim, e, clip):
    """Tsuji's dashpot with alpha solved from e: the rebound ratio is e whatever the impact speed,
    on the floor and between two discs."""
    for speed in (0.5, 5.0):
        sim = make_sim(hertz(restitution=e, clip_normal=clip))
        sim.add_disc((0.0, R + 1e-4), R, velocity=(0.0, -speed))
        *_, v = impact(sim)
        assert v[0, 1] / speed == pytest.approx(e, abs=0.01)

        sim = make_sim(hertz(restitution=e, clip_normal=clip))
        sim.add_disc((-R - 1e-4, 1.0), R, velocity=(speed / 2, 0.0))
        sim.add_disc((R + 1e-4, 1.0), R, velocity=(-speed / 2, 0.0))
        *_, v = impact(sim)
        assert (v[1, 0] - v[0, 0]) / speed == pytest.approx(e, abs=0.01)


def test_tsuji_s_polynomial_would_miss_the_restitution():
    """Why alpha is solved, not taken from the polynomial LAMMPS uses: at e = 0.5 the
    polynomial's alpha rebounds at 0.65 (clipped)."""
    assert laws._hertz_rebound(laws.tsuji_polynomial(0.5), True) == pytest.approx(0.646, abs=2e-3)
    assert laws._hertz_rebound(laws.hertz_damping_coefficient(0.5, True), True) == pytest.approx(0.5, abs=1e-4)


@pytest.mark.parametrize("tangential", ["coulomb-spring", "stick-slip"])
def test_a_disc_at_rest_on_a_tilted_floor_has_hertz_s_overlap_and_mindlin_s_shear(make_sim, tangential):
    """Statics: under gravity tilted by 0.1 rad the disc sinks to delta = (F_n / (k_hertz
    sqrt(R)))^(2/3) and its spring stretches by xi = F_t / (8 G* a), a = sqrt(R delta) (no
    rotation: xi is the disc's own horizontal displacement)."""
    tilt = 0.1
    g = (G * math.sin(tilt), -G * math.cos(tilt))
    cfg = config(material=dict(normal="hertz", youngs_modulus=E, poisson_ratio=NU, tangential=tangential),
                 gravity=g, numerics=dict(kernel_mode="serial"))
    f_n, f_t = M * G * math.cos(tilt), M * G * math.sin(tilt)
    delta = (f_n / (K_HERTZ * math.sqrt(R))) ** (2.0 / 3.0)
    xi = f_t / (K_MINDLIN * math.sqrt(R * delta))
    sim = make_sim(cfg)
    sim.add_disc((0.0, R - delta), R)
    sim.advance(30000)
    s = sim.snapshot()
    assert R - s.position[0, 1] == pytest.approx(delta, rel=1e-4)
    assert s.position[0, 0] == pytest.approx(xi, rel=1e-3)  # 1.24e-6 m; k_t = 1e5 would give 0.49e-6
    assert abs(s.velocity[0, 0]) < 1e-9 and bool(s.contacts.static[0])


def test_the_run_time_stability_index_counts_the_dashpots_at_the_actual_overlap(make_sim):
    """A Hertzian record keeps its dashpots' prefactors (alpha sqrt(m_eff k_hertz), 2 sqrt(m 8
    G*)); the stability index counts them times sqrt(a): a disc resting on the floor at dt = 1e-5
    has C = dt (gamma_n + gamma_t) / m from the dashpots at its static overlap."""
    cfg = config(material=dict(normal="hertz", youngs_modulus=E, poisson_ratio=NU),
                 numerics=dict(kernel_mode="serial"))
    delta = (M * G / (K_HERTZ * math.sqrt(R))) ** (2.0 / 3.0)
    a = math.sqrt(R * delta)
    alpha = laws.hertz_damping_coefficient(0.5, True)
    expected = DT * (alpha * math.sqrt(M * K_HERTZ * a) + 2.0 * math.sqrt(M * K_MINDLIN * a)) / M
    sim = make_sim(cfg)
    sim.add_disc((0.0, R - delta), R)
    sim.advance(20000)
    assert sim.max_stability_index == pytest.approx(expected, rel=1e-3)


# ---- time step and configuration --------------------------------------------------------------


def test_the_time_step_report_takes_hertz_s_collision_time_at_the_drop_speed():
    """The paper's sizes with E = 100 MPa: the shortest collision is the largest discs' (t_c falls
    as R^(-1/5)) at the speed of a fall from h0 = 3 m; a stiffer material is refused, naming dt."""
    cfg = config(material=dict(normal="hertz", youngs_modulus=E, poisson_ratio=NU))
    rep = laws.time_step_report(cfg)
    v = math.sqrt(2 * G * 3.0)
    assert laws.impact_speed(cfg) == pytest.approx(v, rel=1e-12)
    r_big = cfg.deposition.diameters.largest / 2
    t_disc = laws.hertz_impact(M / 2, r_big / 2, K_HERTZ, v)[0]
    t_floor = laws.hertz_impact(M, r_big, K_HERTZ, v)[0]
    assert rep.collision_time == pytest.approx(min(t_disc, t_floor), rel=1e-12)
    with pytest.raises(tp.ConfigError, match=r"^dt: dt = 1e-05 s is refused: only .* steps per collision"):
        config(material=dict(normal="hertz", youngs_modulus=1e13, poisson_ratio=NU))
    # the Hookean report is the one it always was
    hooke = laws.time_step_report(config())
    assert hooke.collision_time == math.pi * math.sqrt(M / 2 / 1e5)


@pytest.mark.parametrize("changes,key", [
    (dict(material=dict(normal="hertz", poisson_ratio=NU)), "material.youngs_modulus"),
    (dict(material=dict(normal="hertz", youngs_modulus=E)), "material.poisson_ratio"),
    (dict(material=dict(normal="hertz", youngs_modulus=E, poisson_ratio=0.5)), "material.poisson_ratio"),
    (dict(material=dict(normal="hertz", youngs_modulus=-1.0, poisson_ratio=NU)), "material.youngs_modulus"),
    (dict(material=dict(normal="hertzian")), "material.normal"),
    (dict(floor=dict(normal="hertz", youngs_modulus=E)), "floor.poisson_ratio"),
    (dict(floor=dict(normal="hertz", youngs_modulus=E, poisson_ratio=-0.1)), "floor.poisson_ratio"),
    (dict(rotation=True, material=dict(normal="hertz", youngs_modulus=E, poisson_ratio=NU,
                                       rolling="elastic-plastic", mu_r=0.1)), "material.rolling"),
    (dict(material=dict(normal="hertz", youngs_modulus=E, poisson_ratio=NU, restitution=0.05)),
     "material.restitution"),
])
def test_configuration_errors_name_the_key(changes, key):
    with pytest.raises(tp.ConfigError, match="^" + key.replace(".", r"\.")) as err:
        config(**changes)
    assert "\n" not in str(err.value)


def test_hertz_keys_round_trip_and_the_floor_follows_the_discs(tmp_path):
    cfg = config(material=dict(normal="hertz", youngs_modulus=E, poisson_ratio=NU),
                 floor=dict(youngs_modulus=2 * E))
    assert cfg.floor_material.normal == "hertz" and cfg.floor_material.poisson_ratio == NU
    assert cfg.floor_material.youngs_modulus == 2 * E
    again = tp.Config.from_toml(cfg.to_toml(tmp_path / "hertz.toml") and tmp_path / "hertz.toml")
    assert again == cfg
    # a Hookean material ignores E and nu, and a Hertzian floor under Hookean discs is allowed
    assert config(floor=dict(normal="hertz", youngs_modulus=E, poisson_ratio=NU)).material.normal == "hooke"


def test_a_hertzian_world_saved_mid_contact_continues_bit_for_bit(make_sim, tmp_path):
    """The material's law and constants come back with the configuration, and the records'
    dashpot prefactors are recomputed alike (docs/laws.md 4.2)."""
    cfg = hertz(restitution=0.5, tangential="coulomb-spring").replace(rotation=True)
    sim = make_sim(cfg)
    sim.add_disc((-2 * R * math.cos(0.5) - 1e-5, 1.0 + 2 * R * math.sin(0.5)), R, velocity=(2.0, 0.0))
    sim.add_disc((0.0, 1.0), R)
    sim.advance(80)  # in contact
    assert len(sim.snapshot().contacts) == 1
    sim.save(tmp_path / "mid.npz")
    sim.advance(300)
    again = tp.Simulation.load(tmp_path / "mid.npz")
    again.advance(300)
    a, b = sim.snapshot(), again.snapshot()
    assert (a.velocity == b.velocity).all() and (a.omega == b.omega).all()
    assert abs(a.omega[0]) > 1.0  # the contact's friction spun the discs


def test_a_hookean_world_compiles_no_hertz_code_and_refuses_a_hertzian_wall_from_a_script(make_sim):
    """The Hertzian law is compiled in only where a material of the configuration has it (the
    kernels' structure), so a Hookean world's contacts cost what they did; a script's Hertzian
    wall in such a world is refused, naming the key, rather than met with the Hookean law."""
    from taichi_pile.config import Material
    from taichi_pile.engine.kernel_mode import uses_hertz

    assert not uses_hertz(config()) and uses_hertz(hertz())
    assert uses_hertz(config(floor=dict(normal="hertz", youngs_modulus=E, poisson_ratio=NU)))
    sim = make_sim(config())
    assert sim.kernel_structure["hertz"] is False
    wall = Material(normal="hertz", youngs_modulus=E, poisson_ratio=NU)
    with pytest.raises(ValueError, match=r"^wall\.material: a Hertzian wall in a world compiled for Hookean"):
        sim.add_wall((-1.0, 0.0), (-1.0, 1.0), material=wall)
    sim = make_sim(hertz())
    assert sim.kernel_structure["hertz"] is True
    sim.add_wall((-1.0, 0.0), (-1.0, 1.0), material=wall)  # accepted: the kernels hold the law
