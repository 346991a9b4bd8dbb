"""The force phase: each disc's contacts (the floor, the walls, the discs of its list) through
one contact function, with the material parameters in fields (a change needs no recompile).

The laws themselves are the pure functions of laws.py (docs/laws.md), compiled in
law_funcs.py: the normal law, the tangential law a material names (the paper's stick-slip or
the Coulomb spring of LAMMPS gran/hooke/history) and, with rotation, its rolling resistance.
Materials picks the law of a material and hands it its constants; ContactForces.contact applies
them to one contact, whatever the partner; _contact adds the contact's history record.
The floor is a material of its own (index FLOOR); disc-disc contacts use index DISC; each
distinct wall material has an index from FIRST_WALL_MATERIAL on. In a world of several species
(config/species.py) a disc-disc contact's material is its pair's, looked up in one small table
by the two discs' species (Materials.pair_of): DISC for species 0 with itself, the other pairs
from FIRST_PAIR_MATERIAL on. A wall is met like the floor
(infinite mass, the disc's own mass in the laws) at the closest point of its segment, and so is
a glued disc by its partners (engine/state.py: its contact mass is "infinite").
"""


import taichi as ti

from .. import laws
from ..config import MAX_WALL_MATERIALS, Material
from ..config.species import MAX_SPECIES
from . import law_funcs as lawf
from .contacts import STATIC
from .errors import ERR_CONTACT_OVERFLOW

DISC = 0
FLOOR = 1
FIRST_WALL_MATERIAL = 2
N_MATERIALS = FIRST_WALL_MATERIAL + MAX_WALL_MATERIALS  # the disc's, the floor's and the walls
# the pairs of species other than (0, 0), in a world of several species
FIRST_PAIR_MATERIAL = N_MATERIALS
N_PAIR_MATERIALS = MAX_SPECIES * (MAX_SPECIES + 1) // 2 - 1

# the indices of laws.NORMAL_LAWS, laws.TANGENTIAL_LAWS and laws.ROLLING_LAWS
HOOKE, HERTZ = (laws.NORMAL_LAWS.index(n) for n in ("hooke", "hertz"))
STICK_SLIP, COULOMB_SPRING = (laws.TANGENTIAL_LAWS.index(n) for n in ("stick-slip", "coulomb-spring"))
ROLL_NONE, ROLL_CONSTANT, ROLL_ELASTIC_PLASTIC = (
    laws.ROLLING_LAWS.index(n) for n in ("none", "constant", "elastic-plastic"))


@ti.data_oriented
class Materials:
    """Run-time material parameters (fields, so that a change needs no recompilation).

    A Hertzian material (normal_law HERTZ) keeps its constants in the Hookean fields, which it
    does not use otherwise: k_n = k_hertz = 4/3 E*, k_t = 8 G*, zeta = alpha / 2 (Tsuji's). So
    `damping` gives it, unchanged, the prefactors of its dashpots, alpha sqrt(m_eff k_hertz)
    and (the paper's rule) 2 sqrt(m_small 8 G*), which the record keeps and the laws multiply
    by sqrt(a) at the contact radius a = sqrt(R_eff delta_n) of the step (docs/laws.md 4)."""

    def __init__(self, hertz: bool = False, species: bool = False):
        # compiled in: a world with a Hertzian material (uses_hertz); a Hookean world's kernels
        # hold no Hertz code, so its contacts cost what they did before the law was added
        self.hertz = hertz
        # compiled in: a world of several species, whose pairs look up their material
        self.species = species
        f64, m = ti.f64, N_MATERIALS + (N_PAIR_MATERIALS if species else 0)
        if species:
            self.pair_material = ti.field(ti.i32, shape=(MAX_SPECIES, MAX_SPECIES))
        self.k_n = ti.field(f64, shape=m)
        self.k_t = ti.field(f64, shape=m)
        self.zeta = ti.field(f64, shape=m)
        self.mu_s = ti.field(f64, shape=m)
        self.mu_d = ti.field(f64, shape=m)
        self.eps = ti.field(f64, shape=m)
        self.gamma_t = ti.field(f64, shape=m)  # < 0: "paper", 2 sqrt(m_small k_t)
        self.clip = ti.field(ti.i32, shape=m)
        self.law = ti.field(ti.i32, shape=m)  # index in laws.TANGENTIAL_LAWS
        self.rolling = ti.field(ti.i32, shape=m)  # index in laws.ROLLING_LAWS
        self.mu_r = ti.field(f64, shape=m)
        self.eta_r = ti.field(f64, shape=m)
        self.normal_law = ti.field(ti.i32, shape=m)  # index in laws.NORMAL_LAWS

    def set(self, index: int, mat: Material) -> None:
        self.normal_law[index] = laws.NORMAL_LAWS.index(mat.normal)
        if mat.normal == "hertz":
            k_hertz, k_mindlin, alpha = mat.hertz_constants
            self.k_n[index] = k_hertz
            self.k_t[index] = k_mindlin
            self.zeta[index] = 0.5 * alpha
        else:
            self.k_n[index] = mat.k_n
            self.k_t[index] = mat.k_t
            self.zeta[index] = mat.zeta
        self.mu_s[index] = mat.mu_s
        self.mu_d[index] = mat.mu_d
        self.eps[index] = mat.eps
        self.gamma_t[index] = -1.0 if mat.gamma_t == "paper" else float(mat.gamma_t)
        self.clip[index] = int(mat.clip_normal)
        self.law[index] = laws.TANGENTIAL_LAWS.index(mat.tangential)
        self.rolling[index] = laws.ROLLING_LAWS.index(mat.rolling)
        self.mu_r[index] = mat.mu_r
        self.eta_r[index] = mat.eta_r

    def set_pairs(self, materials: dict[tuple[int, int], Material]) -> None:
        """The pair table of a world of several species: materials[(a, b)], a <= b, the
        material of species a with species b; (0, 0) is DISC's (set apart by `set`)."""
        index = FIRST_PAIR_MATERIAL
        for (a, b), mat in sorted(materials.items()):
            p = DISC
            if (a, b) != (0, 0):
                p, index = index, index + 1
                self.set(p, mat)
            self.pair_material[a, b] = p
            self.pair_material[b, a] = p

    @ti.func
    def pair_of(self, species_a, species_b):
        """The material index of a disc-disc contact of these species (DISC in a world of one)."""
        p = DISC
        if ti.static(self.species):
            p = self.pair_material[species_a, species_b]
        return p

    @ti.func
    def is_pair(self, p):
        """Whether material p is a disc-disc contact's (not the floor's or a wall's)."""
        pair = p == DISC
        if ti.static(self.species):
            pair = pair or p >= FIRST_PAIR_MATERIAL
        return pair

    @ti.func
    def damping(self, p, m_i, m_j):
        """(gamma_n, gamma_t) of a contact of material p between discs of contact masses m_i
        and m_j (a pair's; the floor and the walls: m_i alone). They stay the same while the
        contact lasts, so its record keeps them."""
        m_eff = m_i
        m_small = m_i
        if self.is_pair(p):
            m_eff = lawf.reduced_mass(m_i, m_j)
            m_small = ti.min(m_i, m_j)
        return ti.Vector([lawf.normal_damping(self.zeta[p], m_eff, self.k_n[p]), self.gamma_t_of(p, m_small)])

    @ti.func
    def gamma_t_of(self, p, m_small):
        g = self.gamma_t[p]
        if g < 0.0:
            g = lawf.paper_tangential_damping(m_small, self.k_t[p])
        return g

    @ti.func
    def contact_radius(self, p, r_eff, delta_n):
        """The Hertzian contact radius a = sqrt(R_eff delta_n) of a contact of material p (0 for a
        Hookean material, whose laws do not use it)."""
        a = 0.0
        if ti.static(self.hertz):
            if self.normal_law[p] == HERTZ:
                a = lawf.contact_radius(r_eff, delta_n)
        return a

    @ti.func
    def normal(self, p, delta_n, v_n, gamma_n, a):
        """The normal force of material p's law (laws.py); a: the contact radius (contact_radius).
        Hertz's force is written as the linear law with the step's stiffness k_hertz a and dashpot
        gamma_h sqrt(a) (laws.hertz_scaled), the same arithmetic as laws.hertz_normal: so the
        Hookean branch compiles to the very instructions it always did (a separate Hertz branch
        let the compiler re-associate the Hookean one, off by 1e-13 after 20,000 steps)."""
        k_n, g_n = self.k_n[p], gamma_n
        if ti.static(self.hertz):
            if self.normal_law[p] == HERTZ:  # laws.hertz_normal, as the spring-dashpot of this step
                k_n, g_n = lawf.hertz_scaled(self.k_n[p], gamma_n, a)
        return lawf.hooke_normal(delta_n, v_n, k_n, g_n, self.clip[p])

    @ti.func
    def dampings_now(self, p, damping, a):
        """(gamma_n, gamma_t) that act at contact radius a: the record's `damping` itself for a
        Hookean material, its prefactors times sqrt(a) for a Hertzian one (the stability index
        counts these)."""
        g = damping
        if ti.static(self.hertz):
            if self.normal_law[p] == HERTZ:
                _k_t, g_t = lawf.mindlin_scaled(self.k_t[p], damping[1], self.gamma_t[p] < 0.0, a)
                g = ti.Vector([damping[0] * a ** 0.5, g_t])
        return g

    @ti.func
    def tangential(self, p, v_t, f_n, gamma_t, a, is_new, mode_old, delta_t_old, vt_prev, dt):
        """Material p's tangential law (laws.py): (F_t, mode, delta_t). A Hertzian material's
        k_t and gamma_t are Mindlin's at contact radius a (laws.mindlin_scaled)."""
        k_t, g_t = self.k_t[p], gamma_t
        if ti.static(self.hertz):
            if self.normal_law[p] == HERTZ:
                k_t, g_t = lawf.mindlin_scaled(self.k_t[p], gamma_t, self.gamma_t[p] < 0.0, a)
        f_t, mode, delta_t = 0.0, STATIC, 0.0
        if self.law[p] == COULOMB_SPRING:
            f_t, mode, delta_t = lawf.coulomb_spring(v_t, f_n, k_t, g_t, self.mu_s[p], dt, is_new, delta_t_old)
        else:
            f_t, mode, delta_t = lawf.stick_slip(v_t, f_n, k_t, g_t, self.mu_s[p], self.mu_d[p],
                                             self.eps[p], dt, is_new, mode_old, delta_t_old, vt_prev)
        return f_t, mode, delta_t

    @ti.func
    def rolling_torque(self, p, w_rel, r_eff, i_r, f_cap, spring_old, is_new, dt):
        """Material p's rolling resistance (laws.py): (torque on i, the new spring torque, the
        slope c = -dM/d omega_rel for the stability index). w_rel = omega_i - omega_j; the torque
        on j is the opposite."""
        torque, spring, slope = 0.0, 0.0, 0.0
        law = self.rolling[p]
        if law == ROLL_CONSTANT:
            torque, slope = lawf.rolling_constant(w_rel, r_eff, f_cap, self.mu_r[p], self.eps[p])
        elif law == ROLL_ELASTIC_PLASTIC:
            k_r = lawf.rolling_stiffness(self.k_n[p], self.mu_r[p], r_eff)
            torque, spring, slope = lawf.rolling_elastic_plastic(
                w_rel, self.mu_r[p] * r_eff * f_cap, k_r, lawf.rolling_damping(self.eta_r[p], i_r, k_r), dt, is_new,
                spring_old)
        return torque, spring, slope


@ti.data_oriented
class ContactForces:
    """The force phase: every disc evaluates its floor contact and the pairs it owns."""

    def __init__(self, materials: Materials, rotation: bool, blocks: bool = False):
        self.materials = materials
        self.rotation = rotation
        # the parallel lists of grid.py (blocks of discs, one thread a block): a pair within
        # i's block is evaluated once and its reaction stored straight into j, as with half
        # lists; a pair across two blocks is evaluated by both discs from its owner's side (the
        # smaller index), so both get bit-identical numbers, each keeps its own share and the
        # owner alone writes the record. No disc of another block is written: no atomics.
        self.blocks = blocks
        self.max_overlap = ti.field(ti.f64, shape=())
        self.max_overlap_ratio = ti.field(ti.f64, shape=())  # overlap / smaller radius
        self.floor = ti.field(ti.i32, shape=())  # 1: the floor y = 0 is there (domain.floor)

    @ti.func
    def contact(self, p, n, delta_n, v_rel, damping, spin, roll, is_new, mode_old, delta_old, vt_prev, spring_old, dt):
        """The laws of one contact of disc i with a partner at the predicted state (docs/laws.md),
        the same for every partner: a disc, a glued disc, the floor or a wall.

        p: material (a pair's, FLOOR or a wall's); n: unit normal from the partner to i; delta_n:
        the overlap; v_rel: v_i - v_partner; damping: the pair's (gamma_n, gamma_t)
        (Materials.damping); spin: R_i w_i + R_j w_j and roll: (omega_i - omega_j, R_eff, I_r),
        used with rotation, except R_eff, which the Hertzian law always needs; the history
        (is_new, mode, delta_t, previous v_t, rolling spring).
        Returns the force on i, F_t, the new mode and delta_t, v_t, F_n, and the rolling torque
        on i, its new spring and its slope (for the stability index)."""
        mats = self.materials
        t = ti.Vector([-n[1], n[0]])
        v_n = v_rel.dot(n)
        v_t = v_rel.dot(t)
        if ti.static(self.rotation):
            v_t -= spin
        a = mats.contact_radius(p, roll[1], delta_n)  # roll[1]: R_eff, whatever the rotation
        f_n = mats.normal(p, delta_n, v_n, damping[0], a)
        f_t, mode, delta_t = mats.tangential(p, v_t, f_n, damping[1], a, is_new, mode_old, delta_old, vt_prev, dt)
        torque_r, spring, slope_r = 0.0, 0.0, 0.0
        if ti.static(self.rotation):
            torque_r, spring, slope_r = mats.rolling_torque(p, roll[0], roll[1], roll[2], ti.max(f_n, 0.0),
                                                            spring_old, is_new, dt)
        return f_n * n + f_t * t, f_t, mode, delta_t, v_t, f_n, torque_r, spring, slope_r

    @ti.func
    def _contact(self, p, i, j, n, delta_n, v_rel, m_i, m_j, spin, roll, old, new, slot,
                 table: ti.template(), dt, owns):
        """One contact of i with j (j = -1: floor, -2 - w: wall w) with its history record: read
        from buffer `old`, and written (to i's slot `slot` of buffer `new`) only if `owns`.
        Returns the force on i, F_t, whether the contact is static (1 or 0), its gamma_t and
        gamma_n (the static contacts' share of the stability index), the rolling torque on i and
        its slope."""
        q = table.find(old, i, j)
        is_new = q < 0
        mode_old = STATIC
        delta_old = 0.0
        vt_prev = 0.0
        spring_old = 0.0
        # only an elastic-plastic contact has a rolling spring: the others leave its column
        # alone, a cache line less to read and to write per contact in a large bed
        has_spring = False
        if ti.static(self.rotation):
            has_spring = self.materials.rolling[p] == ROLL_ELASTIC_PLASTIC
        damping = ti.Vector([-1.0, 0.0])
        if not is_new:
            mode_old = ti.cast(table.mode[old, q], ti.i32)
            history = table.history[old, q]
            delta_old, vt_prev = history[0], history[1]
            if ti.static(table.keeps_damping):
                damping = ti.Vector([history[2], history[3]])
            if has_spring:
                spring_old = table.rolling[old, q]
        if damping[0] < 0.0:  # not kept, a new contact, or one restored from a snapshot
            damping = self.materials.damping(p, m_i, m_j)
        f, f_t, mode, delta_t, v_t, f_n, torque_r, spring, slope_r = self.contact(
            p, n, delta_n, v_rel, damping, spin, roll, is_new, mode_old, delta_old, vt_prev, spring_old, dt)
        if owns and slot < table.max_contacts:
            table.write(new, i, slot, j, mode, delta_t, v_t, damping, has_spring, spring, f_n, f_t, delta_n)
        acting = self.materials.dampings_now(p, damping, self.materials.contact_radius(p, roll[1], delta_n))
        return f, f_t, ti.cast(mode == STATIC, ti.i32), acting[1], acting[0], torque_r, slope_r

    @ti.func
    def _boundary_contact(self, p, i, key, n, delta, v_rel, discs: ti.template(), table: ti.template(), old, new,
                          slot, dt, f_i, tau_i, rate_i):
        """Disc i's contact with the floor or a wall (key -1 or -2 - w): a partner of infinite
        mass, met with i's own mass and radius. f_i, tau_i, rate_i: i's force, torque and C / dt
        so far; returned with this contact's shares added (in the order a pair adds its own),
        and 1 if the contact is static."""
        r_i = discs.radius[i]
        m_i = discs.contact_mass[i]
        w_i = 0.0
        roll = ti.Vector([0.0, r_i, 0.0])  # R_eff = r_i: the Hertzian law's
        if ti.static(self.rotation):
            w_i = discs.omega(i, dt)
            roll = ti.Vector([w_i, r_i, lawf.rolling_inertia(discs.inertia[i], m_i, r_i)])
        f, f_t, static, gamma_t, gamma_n, torque_r, slope_r = self._contact(
            p, i, key, n, delta, v_rel, m_i, m_i, r_i * w_i, roll, old, new, slot, table, dt, True)
        f_sum = f_i + f
        tau_sum = tau_i + -r_i * f_t
        rate_sum = rate_i + static * self._static_damping(gamma_t, gamma_n)
        if ti.static(self.rotation):
            tau_sum += torque_r
            rate_sum += slope_r * m_i / discs.inertia[i]
        return f_sum, tau_sum, rate_sum, static

    @ti.func
    def evaluate(self, i, first, row, discs: ti.template(), grid: ti.template(), walls: ti.template(),
                 table: ti.template(), errors: ti.template(), dt):
        """Forces of disc i's contacts at the predicted state (the floor, the walls, the
        discs, in that order); writes i's new records. first: the first disc of i's block
        (parallel lists) or lane (lanes.py), whose records start the part of the pool that
        i's are packed into; row: the row of the force sums that i's pairs add to (its lane's;
        0 with blocks). walls: the WallSet, or NO_WALLS (walls.py) in a world without any.
        Every sum is a plain load and store: this thread alone writes these rows (an augmented
        assignment would be an atomic one inside a parallel loop)."""
        old = table.parity[None]
        new = 1 - old
        table.begin(new, i, first)
        x_i = discs.position(i)
        v_i = discs.velocity(i, dt)
        r_i = discs.radius[i]
        m_i = discs.contact_mass[i]
        f_i = ti.Vector([0.0, 0.0])
        tau_i = 0.0
        rate_i = 0.0  # C_i / dt of i's static contacts
        n_static_i = 0
        slot = 0
        deepest = 0.0  # the largest overlap of i's contacts, and per smaller radius
        deepest_ratio = 0.0
        # the floor y = 0, then the walls near i (engine/walls.py), each a partner of infinite
        # mass; wall w's key is -2 - w
        delta_f = r_i - x_i[1]
        if delta_f > 0.0 and self.floor[None]:
            f_i, tau_i, rate_i, static = self._boundary_contact(
                FLOOR, i, -1, ti.Vector([0.0, 1.0]), delta_f, v_i, discs, table, old, new, slot, dt, f_i, tau_i, rate_i)
            n_static_i += static
            slot += 1
            deepest = delta_f
            deepest_ratio = delta_f / r_i
        if ti.static(walls.compiled_in):
            for k in range(walls.n_near[i]):
                w = walls.near[i, k]
                delta_w, n_w, p_w = walls.contact(w, x_i, r_i)
                if delta_w > 0.0:
                    f_i, tau_i, rate_i, static = self._boundary_contact(
                        walls.material[w], i, -2 - w, n_w, delta_w, v_i - walls.velocity_at(w, p_w), discs, table,
                        old, new, slot, dt, f_i, tau_i, rate_i)
                    n_static_i += static
                    slot += 1
                    deepest = ti.max(deepest, delta_w)
                    deepest_ratio = ti.max(deepest_ratio, delta_w / r_i)
        # the pairs of the neighbour list: (i, j > i), and with blocks every j of another block
        end = 0  # i's block is [first, end)
        if ti.static(self.blocks):
            end = first + grid.block_size(discs.n[None])
        for q in range(grid.count(i)):
            j = grid.neighbour(i, q)
            a, b = i, j  # the pair as its owner a sees it
            local = True  # i evaluates the pair for both discs
            if ti.static(self.blocks):
                a, b = ti.min(i, j), ti.max(i, j)
                local = j >= first and j < end
                if local and j < i:  # listed on both sides (lists an older engine saved): j's turn
                    continue
            d = grid.separation(discs.position(a), discs.position(b))
            r_a, r_b = discs.radius[a], discs.radius[b]
            reach = r_a + r_b
            dist2 = d.dot(d)
            if dist2 < reach * reach:
                dist = ti.sqrt(dist2)
                n = d / dist
                p = DISC
                if ti.static(discs.has_species):
                    p = self.materials.pair_of(discs.species[a], discs.species[b])
                m_a, m_b = discs.contact_mass[a], discs.contact_mass[b]
                w_a, w_b = 0.0, 0.0
                roll = ti.Vector([0.0, 0.0, 0.0])
                if ti.static(self.materials.hertz):  # R_eff: the Hertzian law's too
                    roll[1] = lawf.effective_radius(r_a, r_b)
                if ti.static(self.rotation):
                    w_a, w_b = discs.omega(a, dt), discs.omega(b, dt)
                    if self.materials.rolling[p] != ROLL_NONE:  # else unused: spare the divisions
                        roll = ti.Vector([w_a - w_b, lawf.effective_radius(r_a, r_b), lawf.reduced_mass(
                            lawf.rolling_inertia(discs.inertia[a], m_a, r_a), lawf.rolling_inertia(discs.inertia[b], m_b, r_b))])
                owns = a == i
                f, f_t, static, gamma_t, gamma_n, torque_r, slope_r = self._contact(
                    p, a, b, n, reach - dist, discs.velocity(a, dt) - discs.velocity(b, dt), m_a, m_b,
                    r_a * w_a + r_b * w_b, roll, old, new, slot, table, dt, owns)
                if owns:
                    f_i += f
                    slot += 1
                else:
                    f_i -= f  # Newton's third law, exactly: the owner's force, reversed
                tau_i += -r_i * f_t  # -R F_t on both discs of a pair
                rate_i += static * self._static_damping(gamma_t, gamma_n)
                if ti.static(self.rotation):  # the rolling torque: +M on the owner, -M on the other
                    tau_i += ti.select(owns, torque_r, -torque_r)
                    rate_i += slope_r * m_i / discs.inertia[i]
                n_static_i += static
                if local:  # j's share (half lists: always; blocks: j of i's block)
                    discs.force[row, j] = discs.force[row, j] - f
                    rate_j = static * self._static_damping(gamma_t, gamma_n)
                    if ti.static(self.rotation):
                        discs.torque[row, j] = discs.torque[row, j] + (-r_b * f_t - torque_r)
                        rate_j += slope_r * m_b / discs.inertia[j]
                    discs.stability_rate[row, j] = discs.stability_rate[row, j] + rate_j
                    discs.n_static[row, j] = discs.n_static[row, j] + static
                deepest = ti.max(deepest, reach - dist)
                deepest_ratio = ti.max(deepest_ratio, (reach - dist) / ti.min(r_a, r_b))
        if slot > table.max_contacts:
            errors.record(ERR_CONTACT_OVERFLOW, i, ti.cast(slot, ti.f64))
            slot = table.max_contacts
        table.count[new, i] = slot
        if deepest > self.max_overlap[None]:
            ti.atomic_max(self.max_overlap[None], deepest)
        if deepest_ratio > self.max_overlap_ratio[None]:
            ti.atomic_max(self.max_overlap_ratio[None], deepest_ratio)
        discs.force[row, i] = discs.force[row, i] + f_i
        if ti.static(self.rotation):
            discs.torque[row, i] = discs.torque[row, i] + tau_i
        discs.stability_rate[row, i] = discs.stability_rate[row, i] + rate_i
        discs.n_static[row, i] = discs.n_static[row, i] + n_static_i

    @ti.func
    def _static_damping(self, gamma_t, gamma_n):
        """One static contact's share of a disc's C m / dt (laws.py): the corrector divides the
        sum by the disc's mass once, not each contact's share (the anchor's way: a division
        per disc, not one per contact and side, and not one that feeds the motion)."""
        rate = lawf.static_damping(gamma_t, gamma_n)
        if ti.static(self.rotation):
            rate += lawf.rotation_damping(gamma_t)
        return rate
