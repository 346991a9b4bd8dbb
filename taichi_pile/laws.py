"""The contact physics in plain Python: the one home of every formula that the configuration's
checks and the Taichi kernels share (docs/MODEL.md sections 3, 4 and 6).

No Taichi and nothing else of the project is imported here. The small formulas (damping from
restitution, gamma_t, the stability rate of a contact) are branch-free arithmetic, so that the
engine turns the very same functions into Taichi funcs with `ti.func(laws.normal_damping)`;
they use `** 0.5`, which Taichi compiles to the same square root as `ti.sqrt`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

# Per-disc stability index C (docs/MODEL.md section 6): stop (and refuse at configuration) above,
# warn above.
C_REFUSE = 0.30
C_WARN = 0.15
MIN_STEPS_PER_COLLISION = 20

# The contact laws a material may choose (docs/laws.md): the kernels take the index in the tuple.
TANGENTIAL_LAWS = ("stick-slip", "coulomb-spring")
ROLLING_LAWS = ("none", "constant", "elastic-plastic")
ROLLING_STIFFNESS_FACTOR = 2.25  # k_r = 2.25 k_n mu_r^2 R_eff^2 (Ai et al. 2011)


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


def static_rate(gamma_t, gamma_n, m):
    """One static contact's share of C_i / dt: (gamma_t + gamma_n) / m_i (docs/MODEL.md section 6)."""
    return (gamma_t + gamma_n) / m


def rotation_rate(gamma_t, m):
    """The rotational share of C_i / dt: gamma_t R^2 / I = 2 gamma_t / m, since I = m R^2 / 2."""
    return 2.0 * gamma_t / m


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


def rolling_damping(eta_r, i_r, k_r):
    """C_r = eta_r 2 sqrt(I_r k_r) (N m s/rad) of the elastic-plastic rolling dashpot."""
    return 2.0 * eta_r * (i_r * k_r) ** 0.5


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


# ---- a material's damping of one pair -----------------------------------------------------------


def tangential_damping(material, m_small: float) -> float:
    """gamma_t of a pair whose smaller mass is m_small: the paper's rule or the fixed value."""
    if material.gamma_t == "paper":
        return paper_tangential_damping(m_small, material.k_t)
    return float(material.gamma_t)


def contact_stability_index(material, m_i: float, m_j: float | None, rotation: bool, dt: float) -> float:
    """C of disc i from one static contact with j (m_j None: the floor), docs/MODEL.md section 6."""
    m_small = m_i if m_j is None else min(m_i, m_j)
    m_eff = m_i if m_j is None else reduced_mass(m_i, m_j)
    g_t = tangential_damping(material, m_small)
    g_n = normal_damping(damping_ratio(material.restitution, material.clip_normal), m_eff, material.k_n)
    rate = static_rate(g_t, g_n, m_i)
    if rotation:
        rate += rotation_rate(g_t, m_i) + rolling_rate(material, m_i)
    return dt * rate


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
    surrounded by as many of the smallest as fit around it, all static.
    """
    dep, dt, rot = cfg.deposition, cfg.dt, cfg.rotation
    r_small, r_big = dep.diameters.smallest / 2, dep.diameters.largest / 2
    m_small, m_big = dep.mass_of(r_small), dep.mass_of(r_big)
    mat, fixed = cfg.material, (cfg.floor_material, *cfg.fixed_materials)
    t_disc = math.pi * math.sqrt(m_small / 2 / mat.k_n)
    t_floor = min(math.pi * math.sqrt(m_small / f.k_n) for f in fixed)
    t_c = min(t_disc, t_floor)
    c_single = max(
        contact_stability_index(mat, m_small, m_small, rot, dt),
        contact_stability_index(mat, m_big, m_small, rot, dt),
        contact_stability_index(mat, m_small, m_big, rot, dt),
        *(contact_stability_index(f, m, None, rot, dt) for f in fixed for m in (m_small, m_big)),
    )
    n_around = max(1, int(math.pi / math.asin(r_small / (r_big + r_small)) + 1e-9))
    c_worst = n_around * contact_stability_index(mat, m_big, m_small, rot, dt)
    dt_max = min(t_c / MIN_STEPS_PER_COLLISION, dt * C_REFUSE / c_single if c_single > 0 else math.inf)
    return TimeStepReport(t_c, t_c / dt, c_single, c_worst, n_around, dt_max)
