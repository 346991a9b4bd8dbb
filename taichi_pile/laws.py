"""The contact physics in plain Python: the one home of every formula that the configuration's
checks and the Taichi kernels share (docs/MODEL.md sections 3, 4 and 6).

No Taichi and nothing else of the project is imported here. The small formulas (damping from
restitution, gamma_t, the stability rate of a contact) are branch-free arithmetic, so that the
engine turns the very same functions into Taichi funcs with `ti.func(laws.normal_damping)`;
they use `** 0.5`, which Taichi compiles to the same square root as `ti.sqrt`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

# Per-disc stability index C (docs/MODEL.md section 6): stop (and refuse at configuration) above,
# warn above.
C_REFUSE = 0.30
C_WARN = 0.15
MIN_STEPS_PER_COLLISION = 20

# The contact laws a material may choose (docs/laws.md): the kernels take the index in the tuple.
NORMAL_LAWS = ("hooke", "hertz")
TANGENTIAL_LAWS = ("stick-slip", "coulomb-spring")
ROLLING_LAWS = ("none", "constant", "elastic-plastic")
ROLLING_STIFFNESS_FACTOR = 2.25  # k_r = 2.25 k_n mu_r^2 R_eff^2 (Ai et al. 2011)


# A contact's mode in its record: below the friction cap (static) or sliding at it (dynamic).
STATIC = 0
DYNAMIC = 1


# ---- shared by the kernels and the checks -----------------------------------------------------


def reduced_mass(m_i, m_j):
    """m_eff of a disc-disc contact (a disc-floor contact uses the disc's own mass)."""
    return m_i * m_j / (m_i + m_j)


def normal_damping(zeta, m_eff, k_n):
    """gamma_n = 2 zeta sqrt(m_eff k_n) (docs/MODEL.md section 3)."""
    return 2.0 * zeta * (m_eff * k_n) ** 0.5


def paper_tangential_damping(m_small, k_t):
    """The paper's gamma_t = 2 sqrt(m k_t), m the smaller mass of the pair (docs/MODEL.md section 4)."""
    return 2.0 * (m_small * k_t) ** 0.5


def static_damping(gamma_t, gamma_n):
    """One static contact's damping in the stability index: C_i = dt sum(gamma_t + gamma_n) / m_i
    (docs/MODEL.md section 6). The engine sums it over a disc's static contacts and divides by the
    mass once per disc."""
    return gamma_t + gamma_n


def rotation_damping(gamma_t):
    """The rotational share, in the same units: gamma_t R^2 / I = 2 gamma_t / m (I = m R^2 / 2),
    so 2 gamma_t before the division by m."""
    return 2.0 * gamma_t


def static_rate(gamma_t, gamma_n, m):
    """One static contact's share of C_i / dt: (gamma_t + gamma_n) / m_i (docs/MODEL.md section 6)."""
    return static_damping(gamma_t, gamma_n) / m


def rotation_rate(gamma_t, m):
    """The rotational share of C_i / dt: gamma_t R^2 / I = 2 gamma_t / m, since I = m R^2 / 2."""
    return rotation_damping(gamma_t) / m


def effective_radius(r_i, r_j):
    """R_eff of a disc-disc contact (a disc-floor contact uses the disc's own radius)."""
    return r_i * r_j / (r_i + r_j)


def rolling_stiffness(k_n, mu_r, r_eff):
    """k_r = 2.25 k_n mu_r^2 R_eff^2 (N m/rad) of the elastic-plastic rolling spring."""
    return ROLLING_STIFFNESS_FACTOR * k_n * mu_r * mu_r * r_eff * r_eff


def rolling_inertia(inertia, m, r):
    """One disc's moment of inertia about its contact point, I + m R^2; the pair's I_r is the
    reduced value of its two discs' (the floor: the disc's own)."""
    return inertia + m * r * r


def contact_radius(r_eff, delta_n):
    """The Hertzian contact radius a = sqrt(R_eff delta_n) (LAMMPS's `a = sqrt(dR)`): every
    Hertz-Mindlin stiffness and dashpot is a power of it."""
    return (r_eff * delta_n) ** 0.5


def mindlin_scaled(k_mindlin, gamma_t0, paper, a):
    """Mindlin's tangential stiffness k_t = 8 G* a and its dashpot at contact radius a: the
    paper's rule 2 sqrt(m k_t) at that stiffness, gamma_t0 sqrt(a) (gamma_t0 = 2 sqrt(m_small 8
    G*)), or, with a fixed gamma_t, gamma_t0 itself. Returns (k_t, gamma_t)."""
    return k_mindlin * a, gamma_t0 * a ** 0.5 if paper else gamma_t0


def rolling_damping(eta_r, i_r, k_r):
    """C_r = eta_r 2 sqrt(I_r k_r) (N m s/rad) of the elastic-plastic rolling dashpot."""
    return 2.0 * eta_r * (i_r * k_r) ** 0.5


# ---- the laws of one contact (docs/laws.md) ---------------------------------------------------
# Pure functions of the contact's geometry, relative motion, history and material constants,
# with no Taichi in them: the engine compiles each with ti.func (forces.py picks the one a
# material names), and tests call them as they are. Each keeps to one `return` at its end and
# to conditional expressions and if-blocks on scalars, which Taichi compiles as it runs them in
# Python. A law calls no other function of this module: Taichi would run it at compile time
# on symbolic values, where a comparison has no truth value and `** 0.5` is not the square
# root; so a sign is written out, and the caller passes derived constants (gamma_t, k_r, C_r)
# in. Adding a law is one function here and one name in TANGENTIAL_LAWS or ROLLING_LAWS.


def hooke_normal(delta_n, v_n, k_n, gamma_n, clip):
    """The linear spring-dashpot normal force F_n = k_n delta_n - gamma_n v_n (v_n > 0:
    separating), clipped at 0 (no attraction) when `clip` (docs/MODEL.md section 3)."""
    f_n = k_n * delta_n - gamma_n * v_n
    return max(f_n, 0.0) if clip else f_n


def hertz_normal(delta_n, v_n, a, k_hertz, gamma_hertz, clip):
    """The Hertzian normal force with Tsuji's dashpot, as LAMMPS pair granular `hertz/material
    ... damping tsuji` has it (docs/laws.md section 4): F_n = k_hertz a delta_n - gamma_hertz
    sqrt(a) v_n, a = sqrt(R_eff delta_n) the contact radius (the caller's contact_radius),
    k_hertz = 4/3 E* and gamma_hertz = alpha sqrt(m_eff k_hertz), so that the dashpot is
    alpha sqrt(m_eff dF/d(delta) 2/3) ~ delta^(1/4) and the restitution does not depend on the
    impact speed. Clipped at 0 when `clip`."""
    f_n = (k_hertz * a) * delta_n - (gamma_hertz * a ** 0.5) * v_n
    return max(f_n, 0.0) if clip else f_n


def hertz_scaled(k_hertz, gamma_hertz, a):
    """The Hertzian law's spring and dashpot at contact radius a, (k_hertz a, gamma_h sqrt(a)):
    hertz_normal is hooke_normal with these, which is how the engine applies it."""
    return k_hertz * a, gamma_hertz * a ** 0.5


def stick_slip(v_t, f_n, k_t, gamma_t, mu_s, mu_d, eps, dt, is_new, mode_old, delta_old, vt_prev):
    """The paper's tangential law (docs/MODEL.md section 4): a static spring-dashpot whose total force
    is capped by mu_s F_cap, dynamic Coulomb friction mu_d F_cap, switched by the
    epsilon-criterion and by a sign reversal of v_t; F_cap = max(F_n, 0). Returns (F_t, mode,
    delta_t)."""
    f_cap = max(f_n, 0.0)
    mode = mode_old
    delta_t = delta_old
    speed = abs(v_t)
    if is_new:
        mode = STATIC if speed <= eps else DYNAMIC
        delta_t = 0.0
    elif mode == DYNAMIC:
        if speed <= eps or v_t * vt_prev < 0.0:  # slowed down, or reversed across eps
            mode = STATIC
            delta_t = 0.0
    elif speed > eps:
        mode = DYNAMIC
        delta_t = 0.0
    f_t = 0.0
    direction = 1.0 if v_t > 0.0 else (-1.0 if v_t < 0.0 else 0.0)
    if mode == STATIC:
        delta_t += v_t * dt
        f_t = -(k_t * delta_t + gamma_t * v_t)
        if abs(f_t) > mu_s * f_cap:  # the total static force against mu_s
            mode = DYNAMIC
            delta_t = 0.0
            if v_t == 0.0:
                direction = -1.0 if f_t > 0.0 else (1.0 if f_t < 0.0 else 0.0)
    if mode == DYNAMIC:
        f_t = -mu_d * f_cap * direction
    return f_t, mode, delta_t


def coulomb_spring(v_t, f_n, k_t, gamma_t, mu_s, dt, is_new, xi_old):
    """The linear history spring of LAMMPS gran/hooke/history: xi += v_t dt, F_t = -(k_t xi +
    gamma_t v_t); above mu |F_n| (as LAMMPS caps it: an unclipped contact keeps its friction in
    the attractive tail) xi is rescaled so that |k_t xi + gamma_t v_t| = mu |F_n|. Returns (F_t,
    mode, xi), mode DYNAMIC while the cap acts."""
    f_cap = abs(f_n)
    xi = 0.0 if is_new else xi_old
    xi += v_t * dt
    f_t = -(k_t * xi + gamma_t * v_t)
    cap = mu_s * f_cap
    mode = STATIC
    if abs(f_t) > cap:
        scale = cap / abs(f_t)
        xi = (scale * (k_t * xi + gamma_t * v_t) - gamma_t * v_t) / k_t
        f_t *= scale
        mode = DYNAMIC
    return f_t, mode, xi


def rolling_constant(w_rel, r_eff, f_cap, mu_r, eps):
    """The constant directional rolling torque -mu_r R_eff F_cap clamp(R_eff w_rel / eps, -1, 1)
    on disc i (w_rel = omega_i - omega_j). Returns (torque, slope), the slope c = -dM/d omega_rel
    for the stability index (non-zero in the linear window only)."""
    m_max = mu_r * r_eff * f_cap
    window = eps / r_eff  # |omega_rel| below which the torque is linear
    torque = -m_max * min(max(w_rel / window, -1.0), 1.0)
    slope = m_max / window if abs(w_rel) < window else 0.0
    return torque, slope


def rolling_elastic_plastic(w_rel, m_max, k_r, c_r, dt, is_new, spring_old):
    """The elastic-plastic rolling spring-dashpot of Ai et al. (2011): M_k -= k_r w_rel dt,
    capped at m_max = mu_r R_eff F_cap, plus the dashpot -C_r w_rel below the cap (none at it);
    k_r and C_r from rolling_stiffness and rolling_damping. Returns (torque on i, the new spring
    torque, the slope c)."""
    spring = 0.0 if is_new else spring_old
    spring -= k_r * w_rel * dt
    torque = 0.0
    slope = 0.0
    if abs(spring) > m_max:
        spring = m_max if spring > 0.0 else -m_max  # (|spring| > m_max >= 0: not 0)
        torque = spring
    else:
        slope = c_r
        torque = spring - slope * w_rel
    return torque, spring, slope


# ---- restitution -> damping ratio (docs/MODEL.md section 3) ----------------------------------------


def rebound_unclipped(zeta: float) -> float:
    """Rebound ratio of a linear damped oscillator that separates at delta_n = 0."""
    if zeta <= 0:
        return 1.0
    return math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta * zeta))


def rebound_clipped(zeta: float) -> float:
    """Rebound ratio when the contact ends as soon as k delta + gamma v reaches zero.

    Exact solution of m x'' + c x' + k x = 0, x(0) = 0, x'(0) = v0 (underdamped): with
    theta = omega_d t, the force vanishes where tan(theta) = -2 zeta s / (1 - 2 zeta^2),
    s = sqrt(1 - zeta^2); the velocity there is
    x'/v0 = exp(-zeta theta / s) (cos theta - zeta / s sin theta).
    """
    if zeta <= 0:
        return 1.0
    s = math.sqrt(1.0 - zeta * zeta)
    theta = math.atan2(2.0 * zeta * s, -(1.0 - 2.0 * zeta * zeta))  # in (0, pi)
    return -math.exp(-zeta * theta / s) * (math.cos(theta) - zeta / s * math.sin(theta))


CLIPPED_MIN_RESTITUTION = rebound_clipped(1.0 - 1e-12)  # e^-2 = 0.1353 at critical damping


def damping_ratio(restitution: float, clipped: bool) -> float:
    """The damping ratio zeta for which the measured rebound ratio equals `restitution`."""
    e = float(restitution)
    if e >= 1.0:
        return 0.0
    if not clipped:
        le = math.log(e)
        return -le / math.sqrt(math.pi**2 + le * le)
    lo, hi = 0.0, 1.0 - 1e-12  # rebound_clipped falls monotonically on [0, 1)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if rebound_clipped(mid) > e:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


# ---- Hertz-Mindlin: moduli, Tsuji's damping from restitution, the elastic impact -------------------

HERTZ_CONTACT_TIME = 2.0 * 0.4 * math.gamma(0.4) * math.gamma(0.5) / math.gamma(0.9)  # t_c v / delta_max = 2.9432


def hertz_modulus(youngs: float, poisson: float) -> float:
    """E* of a contact between two bodies of one material, 1 / (2 (1 - nu^2) / E) (LAMMPS's
    mix_stiffnessE of a type with itself); k_hertz = 4/3 E*."""
    return youngs / (2.0 * (1.0 - poisson * poisson))


def mindlin_modulus(youngs: float, poisson: float) -> float:
    """G* of the same contact, 1 / (2 * 2 (2 - nu)(1 + nu) / E) (LAMMPS's mix_stiffnessG);
    Mindlin's k_t = 8 G* a."""
    return youngs / (4.0 * (2.0 - poisson) * (1.0 + poisson))


def _hertz_rebound(alpha: float, clipped: bool, steps: int = 2000) -> float:
    """Rebound ratio of the dimensionless Hertz-Tsuji impact x'' = -x^(3/2) - alpha x^(1/4) x',
    x(0) = 0, x'(0) = 1 (x = delta / X, X = (m_eff v0^2 / K)^(2/5), t in X / v0: every impact
    of the law is this one, whatever m_eff, R_eff, E* and v0). The contact ends at x = 0, or
    with `clipped` where the force first reaches 0. RK4 on (x, x'), the end found by linear
    interpolation in the last step."""
    h = 1.25 * HERTZ_CONTACT_TIME / steps

    def acc(x, v):
        x = max(x, 0.0)
        return -x ** 1.5 - alpha * x ** 0.25 * v

    def force(x, v):
        return -acc(x, v)

    x, v = 0.0, 1.0
    for _ in range(20 * steps):
        k1x, k1v = v, acc(x, v)
        k2x, k2v = v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v)
        k3x, k3v = v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v)
        k4x, k4v = v + h * k3v, acc(x + h * k3x, v + h * k3v)
        xn = x + h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
        vn = v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        g0, g1 = (force(x, v), force(xn, vn)) if clipped else (x, xn)
        if v < 0.0 and g1 <= 0.0:  # unloading, and the contact ended within this step
            w = g0 / (g0 - g1) if g0 != g1 else 1.0
            return -(v + w * (vn - v))
        if xn <= 0.0 and vn >= 0.0:  # overdamped: stopped before separating
            return 0.0
        x, v = xn, vn
    return 0.0


@functools.lru_cache(maxsize=64)
def hertz_damping_coefficient(restitution: float, clipped: bool) -> float:
    """Tsuji's alpha (gamma = alpha sqrt(m_eff k_hertz a)) whose measured rebound ratio is
    `restitution`: a root find on the exact dimensionless impact (_hertz_rebound), not Tsuji's
    fitted polynomial (which LAMMPS uses and which misses e by up to 0.02)."""
    e = float(restitution)
    if e >= 1.0:
        return 0.0
    lo, hi = 0.0, HERTZ_MAX_ALPHA
    for _ in range(32):
        mid = 0.5 * (lo + hi)
        if _hertz_rebound(mid, clipped) > e:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


HERTZ_MAX_ALPHA = 4.0  # the root find's bracket: e = 0.057 clipped, 0 (overdamped) unclipped
HERTZ_CLIPPED_MIN_RESTITUTION = 0.06  # the smallest clipped restitution configured (alpha < 4)


def tsuji_polynomial(restitution: float) -> float:
    """LAMMPS's alpha(e) for `damping tsuji` (pair_granular.cpp), for the cross-check: the
    restitution to give LAMMPS is the root of tsuji_polynomial(e') = our alpha."""
    e = restitution
    return (1.2728 - 4.2783 * e + 11.087 * e**2 - 22.348 * e**3 + 27.467 * e**4 - 18.022 * e**5
            + 4.8218 * e**6)


def hertz_impact(m_eff: float, r_eff: float, k_hertz: float, speed: float) -> tuple[float, float, float]:
    """The elastic Hertz impact at relative speed `speed`: (contact time, largest overlap, peak
    force). 1/2 m v^2 = 2/5 k_hertz sqrt(R) delta^(5/2) gives delta_max; t_c = 2.9432
    delta_max / v; F_max = k_hertz sqrt(R) delta_max^(3/2)."""
    delta = (1.25 * m_eff * speed * speed / (k_hertz * math.sqrt(r_eff))) ** 0.4
    return HERTZ_CONTACT_TIME * delta / speed, delta, k_hertz * math.sqrt(r_eff) * delta**1.5


# ---- a material's damping of one pair -----------------------------------------------------------


def tangential_damping(material, m_small: float) -> float:
    """gamma_t of a pair whose smaller mass is m_small: the paper's rule or the fixed value."""
    if material.gamma_t == "paper":
        return paper_tangential_damping(m_small, material.k_t)
    return float(material.gamma_t)


def contact_stability_index(material, m_i: float, m_j: float | None, rotation: bool, dt: float,
                            r_i: float = 0.0, r_j: float | None = None, speed: float = 0.0) -> float:
    """C of disc i from one static contact with j (m_j None: the floor), docs/MODEL.md section 6.
    A Hertzian contact's dashpots grow as delta^(1/4): they are taken at the largest overlap of
    an elastic impact at `speed` between discs of radii r_i and r_j (docs/laws.md section 4.4)."""
    m_small = m_i if m_j is None else min(m_i, m_j)
    m_eff = m_i if m_j is None else reduced_mass(m_i, m_j)
    if material.normal == "hertz":
        g_n, g_t = hertz_dampings(material, m_eff, m_small, r_i if r_j is None else effective_radius(r_i, r_j), speed)
    else:
        g_t = tangential_damping(material, m_small)
        g_n = normal_damping(damping_ratio(material.restitution, material.clip_normal), m_eff, material.k_n)
    rate = static_rate(g_t, g_n, m_i)
    if rotation:
        rate += rotation_rate(g_t, m_i) + rolling_rate(material, m_i)
    return dt * rate


def hertz_dampings(material, m_eff: float, m_small: float, r_eff: float, speed: float) -> tuple[float, float]:
    """(gamma_n, gamma_t) of a Hertz-Mindlin contact at the largest overlap of an elastic impact
    at `speed` (the stiffest and most damped the contact gets)."""
    k_hertz = 4.0 / 3.0 * hertz_modulus(material.youngs_modulus, material.poisson_ratio)
    _, delta, _ = hertz_impact(m_eff, r_eff, k_hertz, speed)
    a = contact_radius(r_eff, delta)
    alpha = hertz_damping_coefficient(material.restitution, material.clip_normal)
    g_n = alpha * math.sqrt(m_eff * k_hertz * a)
    k_t = 8.0 * mindlin_modulus(material.youngs_modulus, material.poisson_ratio) * a
    g_t = paper_tangential_damping(m_small, k_t) if material.gamma_t == "paper" else float(material.gamma_t)
    return g_n, g_t


def collision_time(material, m_eff: float, r_eff: float, speed: float) -> float:
    """The elastic collision time of a contact: pi sqrt(m_eff / k_n) (Hooke), or Hertz's
    2.9432 delta_max / v at the impact speed `speed` (shorter the faster the impact)."""
    if material.normal == "hertz":
        k_hertz = 4.0 / 3.0 * hertz_modulus(material.youngs_modulus, material.poisson_ratio)
        return hertz_impact(m_eff, r_eff, k_hertz, speed)[0]
    return math.pi * math.sqrt(m_eff / material.k_n)


def impact_speed(cfg) -> float:
    """The fastest impact a configuration expects, for the Hertzian time-step report: a free
    fall from the drop height, sqrt(2 |g| h0), and at least 1 m/s."""
    g = math.hypot(*cfg.gravity)
    return max(math.sqrt(2.0 * g * max(cfg.deposition.drop_point[1], 0.0)), 1.0)


def rolling_rate(material, m_i: float, f_n_per_weight: float = 1.0, g: float = 9.81) -> float:
    """The rolling resistance's share of C_i / dt, c / I_i with c the torque's slope against
    omega_rel, at its largest: R_eff = R_i (the floor), F_n = f_n_per_weight m_i g.

    elastic-plastic: C_r / I_i with I_r <= 3 I_i and k_r <= 4.5 k_n mu_r^2 I_i / m_i, so
    C_r / I_i <= 2 eta_r mu_r sqrt(13.5 k_n / m_i), independent of the size;
    constant: its regularised window |omega_rel| < eps / R_eff has the slope
    mu_r F_n R_eff^2 / eps, so c / I_i = 2 mu_r F_n / (eps m_i).
    """
    if material.rolling == "elastic-plastic":
        return 2.0 * material.eta_r * material.mu_r * math.sqrt(13.5 * material.k_n / m_i)
    if material.rolling == "constant":
        return 2.0 * material.mu_r * f_n_per_weight * g / material.eps
    return 0.0


# ---- the time step against the size distribution (docs/MODEL.md section 6) -------------------------


@dataclass(frozen=True)
class TimeStepReport:
    collision_time: float  # shortest elastic collision time (s), disc-disc or disc-floor
    steps_per_collision: float
    c_single: float  # the largest stability index of one static contact
    c_worst: float  # the largest disc surrounded by the smallest, all contacts static
    worst_contacts: int
    dt_max: float  # the largest dt passing both single-contact checks


def time_step_report(cfg) -> TimeStepReport:
    """Collision time and stability indices of a configuration's materials and sizes.

    Every single-contact combination of the smallest and the largest disc is checked, with
    each other and with the floor and every wall (cfg.fixed_materials: a wall, or a glued disc,
    is a partner of infinite mass like the floor); the worst case is the largest disc
    surrounded by as many of the smallest as fit around it, all static. A Hertzian material
    is taken at the impact speed of impact_speed(cfg). With several species, the lightest
    and heaviest disc of any species, with every pair's material (cfg.pair_materials): the
    worst of each figure.
    """
    small, big = cfg.disc_size_range
    fixed = (cfg.floor_material, *cfg.fixed_materials)
    return worst_report([discs_time_step_report(mat, fixed, cfg.dt, cfg.rotation, small, big, impact_speed(cfg))
                         for mat in cfg.pair_materials])


def worst_report(reports) -> TimeStepReport:
    """The worst of several reports, figure by figure (one report: itself)."""
    if len(reports) == 1:
        return reports[0]
    worst = max(reports, key=lambda r: r.c_worst)
    return TimeStepReport(collision_time=min(r.collision_time for r in reports),
                          steps_per_collision=min(r.steps_per_collision for r in reports),
                          c_single=max(r.c_single for r in reports), c_worst=worst.c_worst,
                          worst_contacts=worst.worst_contacts, dt_max=min(r.dt_max for r in reports))


def discs_time_step_report(mat, fixed, dt: float, rotation: bool, small, big, speed: float = 1.0) -> TimeStepReport:
    """time_step_report for discs of material `mat` from small = (radius, mass) to big, the
    partners of infinite mass having the materials `fixed`, Hertzian contacts at impact speed
    `speed` (the Hookean report does not depend on it)."""
    (r_small, m_small), (r_big, m_big) = small, big
    sizes = (small, big)
    t_disc = math.pi * math.sqrt(m_small / 2 / mat.k_n)  # the lightest pair's
    if mat.normal == "hertz":
        t_disc = min(collision_time(mat, reduced_mass(a[1], b[1]), effective_radius(a[0], b[0]), speed)
                     for a in sizes for b in sizes)
    t_floor = min(collision_time(f, m, r, speed) for f in fixed for r, m in sizes)
    t_c = min(t_disc, t_floor)
    c_single = max(
        contact_stability_index(mat, m_small, m_small, rotation, dt, r_small, r_small, speed),
        contact_stability_index(mat, m_big, m_small, rotation, dt, r_big, r_small, speed),
        contact_stability_index(mat, m_small, m_big, rotation, dt, r_small, r_big, speed),
        *(contact_stability_index(f, m, None, rotation, dt, r, None, speed) for f in fixed for r, m in sizes),
    )
    n_around = max(1, int(math.pi / math.asin(r_small / (r_big + r_small)) + 1e-9))
    c_worst = n_around * contact_stability_index(mat, m_big, m_small, rotation, dt, r_big, r_small, speed)
    dt_max = min(t_c / MIN_STEPS_PER_COLLISION, dt * C_REFUSE / c_single if c_single > 0 else math.inf)
    return TimeStepReport(t_c, t_c / dt, c_single, c_worst, n_around, dt_max)


def time_step_problem(rep: TimeStepReport) -> str | None:
    """Why a time step is refused (too few steps per collision, or one static contact above
    C_REFUSE), or None when it is not."""
    if rep.steps_per_collision < MIN_STEPS_PER_COLLISION:
        return f"only {rep.steps_per_collision:.1f} steps per collision (at least {MIN_STEPS_PER_COLLISION})"
    if rep.c_single > C_REFUSE:
        return f"one static contact has stability index C = {rep.c_single:.3f} (at most {C_REFUSE})"
    return None
