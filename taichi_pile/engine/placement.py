"""Adding discs to a world: arrays in, one pass, O(N) in all.

A new disc's Gear state starts with r2 = dt^2/2 (g + F/m), F the force of the contacts it
starts in, evaluated as new contacts (delta_t = 0), so that the motion is exact from the first
step (MODEL.md section 5). Those contacts are found through the neighbour grid, not by a scan
of every disc: one build over all discs, then each pair (a, b), a < b, b new, in increasing a.
That is the order in which adding the discs one at a time meets them (the floor first, then
the partners by increasing index), so `add_disc` N times and `add_discs` once give the same
state bit for bit. The build serves only the initial forces: the first step rebuilds the lists
as it would after one `add_disc`, so the runs stay identical too.
"""


import warnings

import numpy as np
import taichi as ti

from . import law_funcs as lawf
from .forces import DISC, FLOOR
from .state import INFINITE_MASS

# a disc added overlapping a partner (or the floor) by more than this fraction of the smaller
# radius starts with a large repulsive force: say so
DEEP_OVERLAP = 0.05


def disc_arrays(positions, radii, velocities, masses, omegas, angles, mass_of, rotation: bool,
                frozen=None, species=None, n_species: int = 1) -> dict:
    """The new discs' arrays as float64 (frozen and species as int32), checked; a bad one
    raises ValueError naming it.

    positions (N, 2), radii (N,), velocities (N, 2) or None (at rest), masses (N,) or None
    (mass_of(radius, species), the configured rule), omegas and angles (N,) or None (0),
    frozen (N,) bool or None (none glued), species (N,) indices below n_species or None (0).
    """
    # contiguous copies where needed (the kernels take C-ordered arrays; a slice of a
    # snapshot's arrays, or a transposed array, is not)
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 2:
        raise ValueError(f"positions: must have shape (N, 2), got {pos.shape}")
    n = len(pos)

    def column(name, value, shape, default):
        if value is None:
            return np.full(shape, default, dtype=np.float64)
        a = np.ascontiguousarray(value, dtype=np.float64)
        if a.shape != shape:
            raise ValueError(f"{name}: must have shape {shape} like positions, got {a.shape}")
        return a

    def checked(name, a, positive=False):
        bad = np.flatnonzero(~np.isfinite(a).reshape(n, -1).all(axis=1))
        if len(bad):
            raise ValueError(f"{name}[{bad[0]}]: must be finite, got {a[bad[0]]}")
        bad = np.flatnonzero(a <= 0) if positive else []
        if len(bad):
            raise ValueError(f"{name}[{bad[0]}]: must be positive, got {a[bad[0]]}")
        return a

    checked("positions", pos)
    kinds = np.zeros(n, dtype=np.int32)
    if species is not None:
        given = np.asarray(species)
        if given.shape != (n,) or not np.issubdtype(given.dtype, np.integer):
            raise ValueError(f"species: must be an array of N = {n} integers like positions, got "
                             f"{given.dtype} of shape {given.shape}")
        bad = np.flatnonzero((given < 0) | (given >= n_species))
        if len(bad):
            raise ValueError(f"species[{bad[0]}]: must be a species index in [0, {n_species}) (cfg.species), "
                             f"got {given[bad[0]]}")
        kinds = given.astype(np.int32)
    r = checked("radii", column("radii", radii, (n,), np.nan), positive=True)
    arrays = {
        "positions": pos,
        "radii": r,
        "velocities": checked("velocities", column("velocities", velocities, (n, 2), 0.0)),
        "masses": checked("masses", column("masses", masses, (n,), np.nan) if masses is not None
                          else np.array([mass_of(float(x), int(s)) for x, s in zip(r, kinds)], dtype=np.float64),
                          positive=True),
        "omegas": checked("omegas", column("omegas", omegas, (n,), 0.0)),
        "angles": checked("angles", column("angles", angles, (n,), 0.0)),
    }
    glued = np.zeros(n, dtype=bool) if frozen is None else np.asarray(frozen)
    if glued.shape != (n,) or glued.dtype != bool:
        raise ValueError(f"frozen: must be an array of N = {n} booleans like positions, got "
                         f"{glued.dtype} of shape {glued.shape}")
    moving = np.flatnonzero(glued & ((arrays["velocities"] != 0).any(axis=1) | (arrays["omegas"] != 0)))
    if len(moving):
        k = int(moving[0])
        raise ValueError(f"velocities[{k}]: disc {k} is frozen (glued) and cannot move; give it no "
                         f"velocity or spin")
    arrays["frozen"] = glued.astype(np.int32)
    arrays["species"] = kinds
    if not rotation and np.any(arrays["omegas"] != 0):
        k = int(np.flatnonzero(arrays["omegas"])[0])
        raise ValueError(f"omegas[{k}]: rotation is off (config rotation = false), so a disc "
                         f"cannot spin; got {arrays['omegas'][k]}")
    return arrays


@ti.data_oriented
class DiscPlacement:
    """Stores new discs and sets their initial r2; owns only its scratch fields."""

    def __init__(self, capacity: int, discs, grid, walls, table, forces, params, rotation: bool):
        self.discs, self.grid, self.walls, self.table, self.forces = discs, grid, walls, table, forces
        self.params = params  # the Stepper: its dt and gravity fields
        self.rotation = rotation
        self.force = ti.Vector.field(2, ti.f64, shape=capacity)  # initial contact force
        self.torque = ti.field(ti.f64, shape=capacity)
        self.deepest = ti.field(ti.f64, shape=())  # deepest overlap per smaller radius
        self.deepest_disc = ti.field(ti.i32, shape=())

    def add(self, start: int, a: dict) -> None:
        self.grid.check_period(max(float(a["radii"].max()), float(self.grid.r_max[None]) if start else 0.0))
        self._kernel_store(start, a["positions"], a["velocities"], a["radii"], a["masses"],
                           a["angles"], a["omegas"], a["frozen"], a["species"])
        self.discs.count = start + len(a["radii"])  # with d.n, set by _kernel_store
        self._kernel_initial_forces(start, a["velocities"], a["omegas"], self.params.kernel_walls())
        ratio = float(self.deepest[None])
        if ratio > DEEP_OVERLAP:
            disc = int(self.discs.id_of[self.deepest_disc[None]])  # the kernels name a slot (order.py)
            warnings.warn(
                f"disc {disc} is added overlapping another disc or the "
                f"floor by {100 * ratio:.0f}% of the smaller radius: the contact starts with a "
                f"large repulsive force", RuntimeWarning, stacklevel=3)

    @ti.kernel
    def _kernel_store(self, start: ti.i32, pos: ti.types.ndarray(), vel: ti.types.ndarray(),
                      radius: ti.types.ndarray(), mass: ti.types.ndarray(), phi: ti.types.ndarray(),
                      omega: ti.types.ndarray(), frozen: ti.types.ndarray(), species: ti.types.ndarray()):
        dt = self.params.dt[None]
        d = self.discs
        count = pos.shape[0]
        for k in range(count):
            i = start + k
            d.radius[i] = radius[k]
            d.id_of[i] = i  # a disc is added at the slot of its id (order.py)
            d.slot_of[i] = i
            d.mass[i] = mass[k]
            d.frozen[i] = frozen[k]
            if ti.static(d.has_species):
                d.species[i] = species[k]
            d.contact_mass[i] = INFINITE_MASS if frozen[k] else mass[k]
            d.inertia[i] = 0.5 * mass[k] * radius[k] * radius[k]
            g = ti.Matrix.zero(ti.f64, 5, 2)
            g[0, 0], g[0, 1] = self.grid.wrapped_x(pos[k, 0]), pos[k, 1]  # periodic x: its image in [0, L)
            g[1, 0], g[1, 1] = vel[k, 0] * dt, vel[k, 1] * dt
            d.gear[i] = g
            p = ti.Matrix.zero(ti.f64, 5, 1)
            p[0, 0] = phi[k]
            p[1, 0] = omega[k] * dt
            d.gear_phi[i] = p
            self.table.count[self.table.parity[None], i] = 0
        d.n[None] = start + count

    @ti.kernel
    def _kernel_initial_forces(self, start: ti.i32, vel: ti.types.ndarray(), omega: ti.types.ndarray(),
                               walls: ti.template()):
        dt = self.params.dt[None]
        d = self.discs
        n = d.n[None]
        self.grid.rebuild_requested[None] = 1
        self.params.phase_build(n, walls, True)  # (the build is requested: `two` does not matter)
        self.deepest[None] = 0.0
        for i in range(start, n):  # the floor first, then the walls, as in a force evaluation
            k = i - start
            r, m = d.radius[i], d.contact_mass[i]
            f = ti.Vector([0.0, 0.0])
            tau = 0.0
            x = d.position(i)
            v = ti.Vector([vel[k, 0], vel[k, 1]])
            roll = ti.Vector([omega[k], r, lawf.rolling_inertia(d.inertia[i], m, r)])  # a partner of infinite mass
            if r - x[1] > 0.0 and self.forces.floor[None]:
                fc, tc = self._new_contact_force(FLOOR, r - x[1], ti.Vector([0.0, 1.0]), v, m, m, r, r * omega[k], roll,
                                                 dt)
                f += fc
                tau += tc
                self._note_overlap(i, (r - x[1]) / r)
            if ti.static(walls.compiled_in):
                for q in range(walls.n_near[i]):
                    w = walls.near[i, q]
                    delta_w, n_w, p_w = walls.contact(w, x, r)
                    if delta_w > 0.0:
                        fc, tc = self._new_contact_force(walls.material[w], delta_w, n_w, v - walls.velocity_at(w, p_w),
                                                         m, m, r, r * omega[k], roll, dt)
                        f += fc
                        tau += tc
                        self._note_overlap(i, delta_w / r)
            self.force[i] = f
            self.torque[i] = tau
        ti.loop_config(serialize=True)  # each new disc sums its partners by increasing index
        for a in range(n):
            for q in range(self.grid.count(a)):
                b = self.grid.neighbour(a, q)
                if b > a and b >= start:
                    dab = self.grid.separation(d.position(b), d.position(a))
                    reach = d.radius[b] + d.radius[a]
                    if dab.dot(dab) < reach * reach:
                        k = b - start
                        dist = ti.sqrt(dab.dot(dab))
                        v_b = ti.Vector([vel[k, 0], vel[k, 1]])
                        m_a, m_b, r_a, r_b = d.contact_mass[a], d.contact_mass[b], d.radius[a], d.radius[b]
                        w_a = d.omega(a, dt) if ti.static(self.rotation) else 0.0
                        roll = ti.Vector([omega[k] - w_a, lawf.effective_radius(r_b, r_a), lawf.reduced_mass(
                            lawf.rolling_inertia(d.inertia[b], m_b, r_b), lawf.rolling_inertia(d.inertia[a], m_a, r_a))])
                        p = DISC
                        if ti.static(d.has_species):
                            p = self.forces.materials.pair_of(d.species[b], d.species[a])
                        fc, tc = self._new_contact_force(p, reach - dist, dab / dist, v_b - d.velocity(a, dt),
                                                         m_b, m_a, r_b, r_b * omega[k] + w_a * r_a, roll, dt)
                        self.force[b] += fc
                        self.torque[b] += tc
                        self._note_overlap(b, (reach - dist) / ti.min(d.radius[a], d.radius[b]))
        g = self.params.gravity[None]
        for i in range(start, n):
            if d.frozen[i]:
                continue
            acc = g + self.force[i] / d.mass[i]
            d.gear[i][2, 0] = 0.5 * dt * dt * acc[0]
            d.gear[i][2, 1] = 0.5 * dt * dt * acc[1]
            if ti.static(self.rotation):
                d.gear_phi[i][2, 0] = 0.5 * dt * dt * self.torque[i] / d.inertia[i]
        # this build served the initial forces only: the first step rebuilds, as after add_disc
        self.grid.rebuild_requested[None] = 1
        self.grid.builds[None] -= 1

    @ti.func
    def _note_overlap(self, i, ratio):
        if ratio > self.deepest[None]:
            self.deepest[None] = ratio
            self.deepest_disc[None] = i

    @ti.func
    def _new_contact_force(self, p, delta_n, n, v_rel, m_i, m_j, r_i, spin, roll, dt):
        """Force and torque on a disc of radius r_i from a contact that starts now (the contact
        function of a force evaluation, forces.py, with no history)."""
        f, f_t, _mode, _delta_t, _v_t, _f_n, torque_r, _spring, _slope = self.forces.contact(
            p, n, delta_n, v_rel, self.forces.materials.damping(p, m_i, m_j), spin, roll, True, 0, 0.0, 0.0, 0.0, dt)
        tau = -r_i * f_t
        if ti.static(self.rotation):
            tau += torque_r
        return f, tau
