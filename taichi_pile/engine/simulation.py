"""Simulation: owns the disc state, the grid, the walls, the contact table and the forces, and
is the only place that knows the order of the phases of a time step:

    predict (Gear; the walls moved to the same time)  ->  rebuild the neighbour and wall lists
    if a wall moved skin/2 or a disc its margin (skin/2; half its gap to every other disc and
    wall when that is more: grid.py)  ->  contact forces at the predicted state (modes and
    delta_t updated there)  ->  correct (Gear; glued discs stay), stability index

Two ways to run the same phases (numerics.kernel_mode): "serial" runs `steps` time steps inside
one kernel launch with serial loops (small systems on the CPU: a launch costs ~100 us, a step of
600 discs a few us; half neighbour lists, each pair once), from 1,000 discs on every phase cut
into two lanes that two CPU threads run side by side, with the same numbers as one thread
(lanes.py; two threads where the CPUs allow, Simulation.lane_threads), the discs renumbered in
space for them (order.py); "parallel" launches one kernel a step
(two with a rebuild) whose phases are parallel loops (large systems, GPUs); its force phase
runs blocks of consecutive discs, a thread a block, with the lists of grid.py: a pair within a
block evaluated once for both discs, a pair across two blocks by each from its owner's side, so
that no thread writes another's discs and no float atomics are needed. Both are deterministic.

The module is long (about 950 lines) for one reason: a Taichi kernel is a method of the
data-oriented object that owns the fields it touches, so the kernels that add discs, step,
and read back live with the Simulation that owns every field. The physics is in forces.py and
laws.py, the neighbour search in grid.py, the walls in walls.py, the error messages in errors.py.
"""


import math
import warnings

import numpy as np
import taichi as ti

from .. import laws, processes
from ..config import Config, warn_worst_case
from ..io.snapshot import Contacts, Snapshot
from ..laws import C_REFUSE, C_WARN
from . import runtime
from .contacts import DYNAMIC, STATIC, ContactTable
from .errors import (ERR_NON_FINITE, ERR_STABILITY, CapacityError, ErrorRecord, SimulationError, StabilityError,
                     kernel_error)
from .forces import DISC, FIRST_WALL_MATERIAL, FLOOR, N_MATERIALS, ContactForces, Materials
from .grid import NeighbourGrid
from .integrator import GEAR_COEFFICIENTS, GEAR_VALUES, gear_correct, gear_predict
from .lanes import LANES, PAD, Lanes, cut_in_two
from .order import DiscOrder
from .placement import DiscPlacement, disc_arrays
from .readback import Readback
from .state import DiscState
from .walls import NO_WALLS, WallSet, check_segment

__all__ = ["Simulation", "SimulationError", "StabilityError", "CapacityError"]


@ti.data_oriented
class Simulation:
    """A world of discs on the floor y = 0 (unless domain.floor = false) and between the
    configured walls, with the configured materials.

    capacity: the most discs this world can hold (default cfg.deposition.n_discs plus the
    glued discs of the container's rough bed, which the world starts with, indices 0..G-1).
    """

    def __init__(self, cfg: Config | None = None, capacity: int | None = None):
        cfg = cfg if cfg is not None else Config()
        self.arch = runtime.ensure_init(cfg.arch)
        warn_worst_case(cfg)
        glued = _glued(cfg)
        self.capacity = int(capacity if capacity is not None else cfg.deposition.n_discs + len(glued[1]))
        if self.capacity < 1:
            raise ValueError(f"capacity: must be >= 1, got {capacity}")
        _check_machine_memory(self.capacity, cfg, "capacity" if capacity is not None else "deposition.n_discs")
        if GEAR_VALUES[cfg.integrator] != 5:  # the state below holds the 5 values of gear5
            raise ValueError(f"integrator: {cfg.integrator!r} is not implemented by this engine")
        num = cfg.numerics
        self._structure = structure(cfg, self.capacity, self.arch)
        mode = self.kernel_mode = self._structure["kernel_mode"]
        self.rotation = cfg.rotation
        self._steps = 0
        self._warned_c = False
        self._profiler = None
        self._disc_sizes = None  # ((radius, mass) of the lightest moving disc, of the heaviest)
        self._has_glued = False

        self.errors = ErrorRecord()
        self.discs = DiscState(self.capacity)
        parallel = mode == "parallel"
        self.grid = NeighbourGrid(self.capacity, num.max_neighbours, num.skin, self.errors,
                                  _blocks(self.arch, self.capacity) if parallel else None,
                                  periodic=self._structure["periodic"],
                                  spread=SPREAD if self.arch == "cpu" else 1)
        self.table = ContactTable(self.capacity, num.max_contacts, cfg.rotation)
        self.walls = WallSet(self.capacity, self.errors)
        self._wall_materials: list = []  # the distinct wall materials, from FIRST_WALL_MATERIAL on
        self._clock = ti.field(ti.i64, shape=())  # the kernels' copy of the step count
        self.materials = Materials()
        self.forces = ContactForces(self.materials, cfg.rotation, blocks=parallel)
        # the serial kernel's lanes (lanes.py), the renumbering for them (order.py); the
        # parallel kernel's sums use row 0 alone
        self.lanes = Lanes(self.errors)
        self.order = None if parallel else DiscOrder(self.capacity, cfg.rotation)
        self._dt = ti.field(ti.f64, shape=())
        self._gravity = ti.Vector.field(2, ti.f64, shape=())
        self._coef = ti.field(ti.f64, shape=5)
        self._max_c = ti.field(ti.f64, shape=())
        self._max_c_disc = ti.field(ti.i32, shape=())
        self._touching = ti.field(ti.i32, shape=self.capacity)  # scratch of all_at_rest
        self.placement = DiscPlacement(self.capacity, self.discs, self.grid, self.walls, self.table, self.forces,
                                       self, cfg.rotation)
        self.readback = Readback(self.discs, self.table)
        self._lane_threads_fixed: int | None = None
        self._set_parameters(cfg)
        self._add_configured_boundaries(cfg)

    def _set_parameters(self, cfg: Config) -> None:
        self.cfg = cfg
        self._dt[None] = cfg.dt  # the kernels' copy of cfg.dt
        self._gravity[None] = cfg.gravity
        self._coef.from_numpy(np.array(GEAR_COEFFICIENTS[cfg.gear_corrector]))
        self.materials.set(DISC, cfg.material)
        self.materials.set(FLOOR, cfg.floor_material)
        self.grid.skin[None] = cfg.numerics.skin
        self.forces.floor[None] = int(cfg.domain.floor)
        self.grid.period[None] = cfg.domain.periodic_x

    def _add_configured_boundaries(self, cfg: Config) -> None:
        """The walls of cfg (cfg.walls, then the container's) and the rough bed's glued discs."""
        for k, wall in enumerate(cfg.all_walls):
            self.add_wall(wall.a, wall.b, material=wall.material.resolve(cfg.material), velocity=wall.velocity,
                          centre=wall.centre, omega=wall.omega, remove_at=wall.remove_at, key=f"walls[{k}]")
        positions, radii = _glued(cfg)
        if len(radii):
            self.add_discs(positions, radii, frozen=np.ones(len(radii), dtype=bool))

    def reset(self, cfg: Config | None = None) -> "Simulation":
        """Empty the world and take the run-time values of cfg (materials, dt, gravity, skin,
        corrector, walls, the period of a periodic x) without recompiling. cfg must keep the
        structure the kernels were compiled for: capacity, rotation, kernel mode, max_contacts,
        max_neighbours, whether x is periodic."""
        cfg = cfg if cfg is not None else self.cfg
        want = structure(cfg, self.capacity, self.arch)
        if want != self._structure:
            raise ValueError(f"reset: {want} differs from this simulation's {self._structure}; create a new Simulation")
        self._set_parameters(cfg)
        self._steps = 0
        self._warned_c = False
        self._disc_sizes = None
        self._has_glued = False
        self._kernel_clear()
        self.discs.count = 0
        self.walls.clear()
        self._wall_materials = []
        self._add_configured_boundaries(cfg)
        return self

    @ti.kernel
    def _kernel_clear(self):
        self.discs.n[None] = 0
        self.table.parity[None] = 0
        for b, i in self.table.count:
            self.table.count[b, i] = 0
        self.errors.code[None] = 0
        self.errors.claims[None] = 0
        self.forces.max_overlap[None] = 0.0
        self.forces.max_overlap_ratio[None] = 0.0
        self._max_c[None] = 0.0
        self.grid.rebuild_requested[None] = 0
        self.grid.builds[None] = 0
        self._clock[None] = 0

    # ---- run-time parameters ---------------------------------------------------------------
    @property
    def gravity(self) -> tuple[float, float]:
        g = self._gravity[None]
        return (float(g[0]), float(g[1]))

    @gravity.setter
    def gravity(self, value) -> None:
        self._gravity[None] = _pair(value, "gravity")

    @property
    def dt(self) -> float:
        return self.cfg.dt

    @property
    def n_discs(self) -> int:
        return self.discs.count

    @property
    def step_count(self) -> int:
        return self._steps

    @property
    def time(self) -> float:
        return self._steps * self.dt

    @property
    def max_overlap(self) -> float:
        """The largest overlap (m) any contact has had so far."""
        return float(self.forces.max_overlap[None])

    @property
    def max_overlap_ratio(self) -> float:
        """The largest overlap so far relative to the smaller radius of its contact."""
        return float(self.forces.max_overlap_ratio[None])

    @property
    def max_stability_index(self) -> float:
        """The largest per-disc stability index C seen so far (MODEL.md section 6)."""
        return float(self._max_c[None])

    @property
    def neighbour_builds(self) -> int:
        return int(self.grid.builds[None])

    # ---- walls -------------------------------------------------------------------------------
    def add_wall(self, a, b, material=None, velocity=(0.0, 0.0), centre=(0.0, 0.0), omega: float = 0.0,
                 remove_at: float = math.inf, key: str = "wall") -> int:
        """Add a wall segment from a to b (m) and return its index w (its contacts' partner key
        is -2 - w). material: a tp.Material (default the discs' material); the wall moves
        rigidly from now on, translating at `velocity` (m/s) and turning at `omega` (rad/s,
        counter-clockwise) about `centre` (which moves with it); it is gone from t = remove_at
        (s) on. engine/walls.py states the motion exactly."""
        a, b = check_segment(a, b, key)
        velocity = _pair(velocity, f"{key}.velocity")
        centre = _pair(centre, f"{key}.centre")
        for name, v in (("omega", omega), ("remove_at", remove_at)):
            if not isinstance(v, (int, float)) or isinstance(v, bool) or math.isnan(v) or (name == "omega" and math.isinf(v)):
                raise ValueError(f"{key}.{name}: must be a finite number{' or inf' if name == 'remove_at' else ''}, got {v!r}")
        if remove_at <= self.time:  # a wall removed before now would never be there
            raise ValueError(f"{key}.remove_at: must be later than now (t = {self.time:g} s), or inf for a wall "
                             f"that stays; got {remove_at!r}")
        w = self.walls.add(a, b, self._material_index(material, key), velocity, centre, float(omega),
                           float(remove_at), self.time)
        self.grid.rebuild_requested[None] = 1  # the discs' wall lists must include it
        return w

    def _material_index(self, material, key: str) -> int:
        mat = self.cfg.material if material is None else material
        if not hasattr(mat, "k_n") or not hasattr(mat, "validate"):
            raise ValueError(f"{key}.material: must be a tp.Material, got {material!r}")
        mat.validate(f"{key}.material")
        if mat not in self._wall_materials:
            if FIRST_WALL_MATERIAL + len(self._wall_materials) >= N_MATERIALS:
                raise ValueError(f"{key}.material: at most {N_MATERIALS - FIRST_WALL_MATERIAL} distinct "
                                 f"wall materials in one world")
            self._check_time_step(f"{key}.material", extra_fixed=(mat,))
            self._wall_materials.append(mat)
            self.materials.set(FIRST_WALL_MATERIAL + len(self._wall_materials) - 1, mat)
        return FIRST_WALL_MATERIAL + self._wall_materials.index(mat)

    @property
    def n_walls(self) -> int:
        return self.walls.count

    def wall_segments(self) -> np.ndarray:
        """(W, 4): every wall's end points now, (a_x, a_y, b_x, b_y), in the order added."""
        return self.walls.segments()

    def wall_active(self) -> np.ndarray:
        """(W,): True for the walls still there (not yet removed)."""
        return self.walls.present()

    # ---- adding discs ----------------------------------------------------------------------
    def add_disc(self, position, radius: float, velocity=(0.0, 0.0), omega: float = 0.0,
                 mass: float | None = None, angle: float = 0.0) -> int:
        """Add a disc and return its index (its stable id and drop order).

        mass defaults to the configured rule (cfg.deposition.mass, or density * pi R^2).
        r2 is initialised from the disc's force at its initial state (gravity and the forces
        of the contacts it starts in, as new contacts), so that the motion is exact from the
        first step (MODEL.md section 5).
        """
        ids = self.add_discs([position], [radius], velocities=[velocity], omegas=[omega],
                             masses=None if mass is None else [mass], angles=[angle])
        return int(ids[0])

    def add_discs(self, positions, radii, velocities=None, masses=None, omegas=None, angles=None,
                  frozen=None) -> np.ndarray:
        """Add N discs from arrays in one pass and return their indices (stable ids, in order).

        positions (N, 2) m, radii (N,) m; velocities (N, 2) m/s (default at rest), masses (N,)
        kg (default the configured rule), omegas (N,) rad/s and angles (N,) rad (default 0);
        frozen (N,) bool: glued discs, which never move (at rest, they must be given no
        velocity) and meet others as if of infinite mass (default none).
        The same state, bit for bit, as N calls of add_disc (engine/placement.py), in O(N).
        """
        arrays = disc_arrays(positions, radii, velocities, masses, omegas, angles,
                             self.cfg.deposition.mass_of, self.rotation, frozen)
        start, count = self.n_discs, len(arrays["radii"])
        if start + count > self.capacity:
            raise CapacityError(
                f"the simulation holds at most {self.capacity} discs (capacity) and has {start}; "
                f"{count} more do not fit: create it with Simulation(cfg, capacity=...) or a "
                f"larger deposition.n_discs"
            )
        if count:
            self._note_disc_sizes(arrays, "masses" if masses is not None else "radii")
            self.placement.add(start, arrays)
            self._check()
        return np.arange(start, start + count)

    def _note_disc_sizes(self, arrays: dict, key: str) -> None:
        """Take the new discs' smallest and largest mass into the world's and refuse them (a
        ValueError naming `key`) if dt is then unstable or unresolved for one of their contacts,
        as the configuration's check refuses its own sizes (laws.time_step_problem)."""
        moving = arrays["frozen"] == 0
        self._has_glued = self._has_glued or not moving.all()
        if not moving.any():
            return
        r, m = arrays["radii"][moving], arrays["masses"][moving]
        small, big = (float(r[m.argmin()]), float(m.min())), (float(r[m.argmax()]), float(m.max()))
        before = self._disc_sizes
        if before is not None:
            small, big = min(before[0], small, key=lambda d: d[1]), max(before[1], big, key=lambda d: d[1])
        self._disc_sizes = (small, big)
        try:
            self._check_time_step(key)
        except ValueError:
            self._disc_sizes = before
            raise

    def _check_time_step(self, key: str, extra_fixed: tuple = ()) -> None:
        """Refuse (ValueError naming `key`) a world whose discs, floor and walls make dt unstable
        or unresolved for one contact (laws.time_step_problem)."""
        if self._disc_sizes is None:
            return
        cfg = self.cfg
        glued = (cfg.material,) if self._has_glued else ()  # a glued disc: the discs' material, infinite mass
        fixed = (cfg.floor_material, *glued, *self._wall_materials, *extra_fixed)
        rep = laws.discs_time_step_report(cfg.material, fixed, cfg.dt, cfg.rotation, *self._disc_sizes)
        why = laws.time_step_problem(rep)
        if why:
            raise ValueError(f"{key}: with discs of {self._disc_sizes[0][1]:.3g} to {self._disc_sizes[1][1]:.3g} kg, "
                             f"dt = {cfg.dt:g} s is refused: {why}; the shortest collision time is "
                             f"{rep.collision_time:.4e} s and the largest dt allowed is {rep.dt_max:.3e} s")

    def restore_contacts(self, contacts) -> None:
        """Give the discs the contact records of a snapshot (tp.Contacts: owner i, partner j,
        static, delta_t, forces), e.g. a pile's final state loaded with add_discs, so that its
        static springs go on loaded. What a snapshot does not store starts at 0: the
        previous-step v_t (it only feeds the sign-reversal test of a dynamic contact at the
        first step) and the elastic-plastic rolling spring."""
        i = np.asarray(contacts.i, dtype=np.int32)
        if len(i) == 0:
            return
        n = self.n_discs
        if i.min() < 0 or i.max() >= n:
            raise ValueError(f"contacts: owners must be discs of this world (0..{n - 1})")
        # ids to slots (order.py); a record belongs to the disc of the smaller slot, and reads
        # the same from either side (but for the rolling spring, which a snapshot does not hold)
        j = np.asarray(contacts.j, dtype=np.int32)
        slot_of = self.discs.slot_of.to_numpy()[:n]
        slot_i = slot_of[i]
        slot_j = np.where((j >= 0) & (j < n), slot_of[np.clip(j, 0, n - 1)], j)
        swap = (slot_j >= 0) & (slot_j < slot_i)
        i = np.ascontiguousarray(np.where(swap, slot_j, slot_i), dtype=np.int32)  # the kernel takes C order
        j = np.ascontiguousarray(np.where(swap, slot_i, slot_j), dtype=np.int32)
        added = np.bincount(i, minlength=n).astype(np.int32)
        live = self.table.count.to_numpy()[int(self.table.parity[None]), :n]
        if (added + live).max() > self.table.max_contacts:
            k = int((added + live).argmax())
            raise CapacityError(f"contacts: disc {int(self.discs.id_of[k])} would have {int(added[k] + live[k])} records ({int(added[k])} "
                                f"given, {int(live[k])} live), more than numerics.max_contacts = {self.table.max_contacts}")
        f64 = np.float64
        self._kernel_restore_contacts(
            added, i, j,
            np.where(np.asarray(contacts.static), STATIC, DYNAMIC).astype(np.int32),
            np.ascontiguousarray(contacts.delta_t, dtype=f64), np.ascontiguousarray(contacts.normal_force, dtype=f64),
            np.ascontiguousarray(contacts.tangential_force, dtype=f64), np.ascontiguousarray(contacts.overlap, dtype=f64))

    @ti.kernel
    def _kernel_restore_contacts(self, added: ti.types.ndarray(), owner: ti.types.ndarray(), partner: ti.types.ndarray(),
                                 mode: ti.types.ndarray(), delta_t: ti.types.ndarray(),
                                 f_n: ti.types.ndarray(), f_t: ti.types.ndarray(), overlap: ti.types.ndarray()):
        # the records go to the other buffer, packed as a force evaluation packs them: each
        # disc's live records, then room for the snapshot's, written in its order; that buffer
        # then becomes the current one
        t = self.table
        p = t.parity[None]
        b = 1 - p
        t.record[None] = 1  # the snapshot's forces, as a recorded step left them
        n = self.discs.n[None]
        ti.loop_config(serialize=True)
        for i in range(n):
            t.begin(b, i, 0)
            for q in range(t.count[p, i]):
                t.copy(p, t.slot(p, i, q), b, t.slot(b, i, q))
            t.count[b, i] = t.count[p, i] + added[i]  # the room the next disc's records start after
        for i in range(n):
            t.count[b, i] -= added[i]
        ti.loop_config(serialize=True)  # slots in the snapshot's order
        for k in range(owner.shape[0]):
            i = owner[k]
            q = t.count[b, i]
            t.write(b, i, q, partner[k], mode[k], delta_t[k], 0.0, ti.Vector([-1.0, 0.0]), True, 0.0,
                    f_n[k], f_t[k], overlap[k])
            t.count[b, i] = q + 1
        t.parity[None] = b

    # ---- the phases --------------------------------------------------------------------------
    def _kernel_walls(self):
        """What the stepping kernels take as the walls: the WallSet once the world has a wall,
        NO_WALLS before (the walls' code is then not compiled in)."""
        return self.walls if self.walls.count else NO_WALLS

    # The serial kernel's phases take `two` (a compile-time bool: the world is cut in two lanes,
    # lanes.cut_in_two). A smaller world's kernel then holds no second row of sums and no
    # renumbering: the same numbers as lane 0 alone, and a kernel that compiles in about two
    # thirds of the time (the paper's deposition never reaches LANES_FROM discs). The parallel
    # kernel's phases ignore it.
    @ti.func
    def _phase_predict(self, n, walls: ti.template(), two: ti.template()):
        if ti.static(self.grid.blocks):
            self._move_walls(walls, self.grid.rebuild_requested)
            for i in range(n):
                if self._predict_disc(i):
                    self.grid.rebuild_requested[None] = 1
        elif ti.static(two):
            for lane in range(LANES):
                self._predict_lane(lane, n, walls, True)
        else:
            self._predict_lane(0, n, walls, False)

    @ti.func
    def _predict_lane(self, lane, n, walls: ti.template(), two: ti.template()):
        """Lane `lane`'s discs predicted (lane 0 also moves the walls); its rebuild request.
        Lane 0's includes one made before the launch (add_discs, a checkpoint): lane 0 alone
        builds, and so alone clears it."""
        moved = 0
        if lane == 0:
            moved = self.grid.rebuild_requested[None]
            self.lanes.wall_request[None] = 0
            self._move_walls(walls, self.lanes.wall_request)
        lo, hi = self.lanes.discs(lane, n, two)
        for i in range(lo, hi):
            if self._predict_disc(i):
                moved = 1
            if ti.static(two):  # lane 1's row of the sums
                self._clear_row(1, i)
        self.lanes.request[lane] = moved

    @ti.func
    def _move_walls(self, walls: ti.template(), request: ti.template()):
        """The walls to the time of the predicted state (a moving one may set `request`)."""
        half_skin2 = 0.25 * self.grid.skin[None] ** 2
        walls.move(ti.cast(self._clock[None] + 1, ti.f64) * self._dt[None], half_skin2, request)

    @ti.func
    def _clear_row(self, row, i):
        self.discs.force[row, i] = ti.Vector([0.0, 0.0])
        self.discs.torque[row, i] = 0.0
        self.discs.stability_rate[row, i] = 0.0
        self.discs.n_static[row, i] = 0

    @ti.func
    def _predict_disc(self, i):
        """Disc i predicted; whether it moved its margin since the last build (a rebuild)."""
        # this step's force sums start here, saving the force phase a pass over the discs
        self._clear_row(0, i)
        g = gear_predict(self.discs.gear[i])
        self.discs.gear[i] = g
        self.grid.wrap(i, self.discs)  # periodic x: back into [0, L)
        if ti.static(self.rotation):
            self.discs.gear_phi[i] = gear_predict(self.discs.gear_phi[i])
        moved = self.discs.position(i) - self.discs.x_build[i]
        return moved.dot(moved) > self.grid.margin2[i]  # skin/2, or more for a disc far from all others

    @ti.func
    def _phase_forces(self, n, walls: ti.template(), two: ti.template()):
        dt = self._dt[None]  # the force sums were cleared by the predictor
        if ti.static(self.grid.blocks):  # a block of discs, in index order, by one thread
            size = self.grid.block_size(n)
            spread = SPREAD if ti.static(self.arch == "cpu") else 1
            for k in range((n + size - 1) // size * spread):
                if k % spread == 0:
                    b = k // spread
                    for i in range(b * size, ti.min(b * size + size, n)):
                        self.forces.evaluate(i, b * size, 0, self.discs, self.grid, walls, self.table,
                                             self.errors, dt)
        elif ti.static(two):
            for lane in range(LANES):
                self._forces_lane(lane, n, walls, True)
        else:
            self._forces_lane(0, n, walls, False)

    @ti.func
    def _forces_lane(self, lane, n, walls: ti.template(), two: ti.template()):
        """The pairs and records of lane `lane`'s owners, into its row of the sums."""
        dt = self._dt[None]
        lo, hi = self.lanes.owners(lane, n, two)
        for i in range(lo, hi):
            self.forces.evaluate(i, lo, lane, self.discs, self.grid, walls, self.table, self.errors, dt)

    @ti.func
    def _phase_correct(self, n, walls: ti.template(), two: ti.template()):
        if ti.static(two):
            for lane in range(LANES):
                self._correct_lane(lane, n, True)
        else:
            self._correct_lane(0, n, False)

    @ti.func
    def _correct_lane(self, lane, n, two: ti.template()):
        """Lane `lane`'s discs corrected, each with the sum of the lanes' rows."""
        dt = self._dt[None]
        c = ti.Vector([self._coef[0], self._coef[1], self._coef[2], self._coef[3], self._coef[4]])
        g = self._gravity[None]
        lo, hi = self.lanes.discs(lane, n, two)
        for i in range(lo, hi):
            if ti.static(two):
                self._add_rows(i)
            if self.discs.frozen[i]:  # glued: stays where it is, at rest
                continue
            self._correct_disc(i, dt, c, g)

    @ti.func
    def _add_rows(self, i):
        """Disc i's force sums of all lanes, added in lane order into row 0."""
        d = self.discs
        f, tau, rate, n_static = d.force[0, i], d.torque[0, i], d.stability_rate[0, i], d.n_static[0, i]
        for row in ti.static(range(1, LANES)):
            f += d.force[row, i]
            tau += d.torque[row, i]
            rate += d.stability_rate[row, i]
            n_static += d.n_static[row, i]
        d.force[0, i] = f
        d.torque[0, i] = tau
        d.stability_rate[0, i] = rate
        d.n_static[0, i] = n_static

    @ti.func
    def _phase_correct_predict(self, n, predict_next):
        """The correction of this step and, if predict_next, the next step's prediction in the
        same pass over the discs (the parallel kernel: each disc's state is read and written
        once a step instead of twice, in a bed larger than the caches the larger cost)."""
        dt = self._dt[None]
        c = ti.Vector([self._coef[0], self._coef[1], self._coef[2], self._coef[3], self._coef[4]])
        g = self._gravity[None]
        for i in range(n):
            if not self.discs.frozen[i]:
                self._correct_disc(i, dt, c, g)
            if predict_next:
                if self._predict_disc(i):
                    self.grid.rebuild_requested[None] = 1

    @ti.func
    def _correct_disc(self, i, dt, c, g):
        half_dt2 = 0.5 * dt * dt
        m = self.discs.mass[i]
        acc = g + self.discs.force[0, i] / m
        self.discs.gear[i] = gear_correct(self.discs.gear[i], half_dt2 * acc, c)
        self.grid.wrap(i, self.discs)  # the corrector too may carry x past L: states stay in [0, L)
        if ti.static(self.rotation):
            alpha = ti.Vector([self.discs.torque[0, i] / self.discs.inertia[i]])
            self.discs.gear_phi[i] = gear_correct(self.discs.gear_phi[i], half_dt2 * alpha, c)
        c_i = dt * self.discs.stability_rate[0, i] / m  # (the force phase sums the static damping)
        if c_i > self._max_c[None]:
            old = ti.atomic_max(self._max_c[None], c_i)
            if c_i > old:
                self._max_c_disc[None] = self.discs.id_of[i]
        if c_i > C_REFUSE:  # every disc above the limit stops the run, not only a new maximum
            self.errors.record(ERR_STABILITY, i, c_i)
        x = self.discs.position(i)
        if not (ti.abs(x[0]) < 1e30 and ti.abs(x[1]) < 1e30):  # NaN or runaway: every step
            self.errors.record(ERR_NON_FINITE, i, x[1])

    @ti.func
    def _phase_rebuild(self, n, walls: ti.template(), two: ti.template()):
        """The step's build: in the serial kernel of a world cut in two, every REORDER_EVERY-th
        renumbers the discs in space first (order.py: the lanes then share few pairs)."""
        if ti.static(not self.grid.blocks and two):
            # (lane 0's request holds one made before the step: _predict_lane)
            if self.lanes.requested(True) and self.order.due(n, self.grid):
                self.order.apply(n, self.discs, self.grid, self.table)
        self._phase_build(n, walls, two)

    @ti.func
    def _phase_build(self, n, walls: ti.template(), two: ti.template()):
        """The neighbour and wall lists, when a rebuild is requested (grid.build clears it)."""
        if ti.static(not self.grid.blocks):
            if self.lanes.requested(two):
                self.grid.rebuild_requested[None] = 1
        requested = self.grid.rebuild_requested[None]
        self.grid.build(n, self.discs)
        walls.build(n, requested, self.discs, self.grid.skin[None], self.grid.margin2)
        if ti.static(not self.grid.blocks):
            if requested:  # the lanes' share of the new lists
                self.lanes.balance(n, self.grid.n_neighbours)

    @ti.func
    def _phase_correct_and_predict(self, n, walls: ti.template(), two: ti.template()):
        """The parallel mode's correction with the next step's prediction in the same pass,
        the walls moved to that step's time, as _kernel_step_parallel runs them in all but the
        last step of an advance."""
        self._phase_correct_predict(n, 1)
        self._move_walls(walls, self.grid.rebuild_requested)

    def step_phases(self) -> tuple:
        """The phases of a time step in the order advance() runs them, as (name, func), each
        func(n, walls, two) a ti.func: the serial kernel's step (_step) is these, and the
        profiler times them one by one. The parallel mode corrects each disc and predicts its
        next step in one pass, and launches the build only when that prediction asks for it;
        its first prediction comes before the first step, and its last step corrects only."""
        if self.kernel_mode == "serial":
            return (("predict", self._phase_predict), ("rebuild", self._phase_rebuild),
                    ("forces", self._phase_forces), ("correct", self._phase_correct))
        return (("rebuild", self._phase_rebuild), ("forces", self._phase_forces),
                ("correct+predict", self._phase_correct_and_predict))

    @ti.func
    def _step(self, n, walls: ti.template(), two: ti.template()):
        for _name, phase in ti.static(self.step_phases()):
            phase(n, walls, two)
        self._clock[None] += 1

    @ti.kernel
    def _kernel_steps_serial(self, steps: ti.i32, walls: ti.template(), two: ti.template()) -> ti.i32:
        """`steps` steps on one thread; two: the world has lanes.LANES_FROM discs or more
        (advance tells; the lanes in turn)."""
        n = self.discs.n[None]
        done = 0
        while done < steps:
            self.table.record[None] = ti.cast(done + 1 == steps, ti.i32)  # the last step's forces, for snapshots
            self._step(n, walls, two)
            self.table.parity[None] = 1 - self.table.parity[None]
            done += 1
            if self.errors.code[None] != 0:
                break
        return done

    @ti.kernel
    def _kernel_steps_lanes(self, steps: ti.i32, walls: ti.template()) -> ti.i32:
        """_kernel_steps_serial on two threads: each runs one lane (lanes.py) of every phase
        of every step, and the two meet between phases; the same numbers."""
        self.lanes.arrived[PAD] = 0
        for k in range(LANES * SPREAD):  # the runtime gives each thread SPREAD iterations
            if k % SPREAD == 0:
                self._run_lane(k // SPREAD, steps, walls)
        return self.lanes.done[None]

    @ti.func
    def _run_lane(self, lane, steps, walls: ti.template()):
        """`steps` steps of one lane: _step's phases, a meeting after each, and one after the
        build when one was requested. Both lanes read the requests and the error code between
        the same two meetings, before either can write them again, so both take the same branch
        and stop at the same step."""
        n = self.discs.n[None]
        meetings = 0
        done = 0
        while done < steps:
            if lane == 0:
                self.table.record[None] = ti.cast(done + 1 == steps, ti.i32)
            self._predict_lane(lane, n, walls, True)
            meetings += 1
            self.lanes.meet(meetings)
            if self.lanes.requested(True):
                if lane == 0:
                    self._phase_rebuild(n, walls, True)
                meetings += 1
                self.lanes.meet(meetings)
            self._forces_lane(lane, n, walls, True)
            meetings += 1
            self.lanes.meet(meetings)
            self._correct_lane(lane, n, True)
            if lane == 0:
                self._clock[None] += 1
                self.table.parity[None] = 1 - self.table.parity[None]
            meetings += 1
            self.lanes.meet(meetings)
            done += 1
            if self.errors.code[None] != 0:
                break
        if lane == 0:
            self.lanes.done[None] = done

    # the parallel mode's step: one kernel (forces, correction, the next prediction), and the
    # rebuild kernel only when the prediction requested one (advance): a parallel loop costs
    # some 20-30 us to start on the CPU even with nothing to do, and the grid's build is a
    # dozen of them. Both return the rebuild request, which saves a read of the flag a step.
    @ti.kernel
    def _kernel_predict_parallel(self, walls: ti.template()) -> ti.i32:
        self._phase_predict(self.discs.n[None], walls, False)
        return self.grid.rebuild_requested[None]

    @ti.kernel
    def _kernel_step_parallel(self, record: ti.i32, predict_next: ti.i32, walls: ti.template()) -> ti.i32:
        n = self.discs.n[None]
        self.table.record[None] = record
        self._phase_forces(n, walls, False)
        self._phase_correct_predict(n, predict_next)  # (a loop under an `if` would not be parallel)
        self._clock[None] += 1
        self.table.parity[None] = 1 - self.table.parity[None]
        if predict_next:
            self._move_walls(walls, self.grid.rebuild_requested)
        return self.grid.rebuild_requested[None]

    @ti.kernel
    def _kernel_rebuild(self, walls: ti.template()):
        self.grid.rebuild_requested[None] = 1
        self._phase_build(self.discs.n[None], walls, False)

    # ---- stepping ----------------------------------------------------------------------------
    def advance(self, steps: int) -> None:
        """Advance `steps` time steps (no Python work per step in serial mode).

        Raises StabilityError, CapacityError or SimulationError naming the disc and the remedy;
        the state is then the one of the step that failed (in parallel mode: up to 256 steps
        later, since the error is read back every 256 steps).
        """
        steps = _whole_steps(steps)
        if steps == 0 or self.n_discs == 0:
            self._steps += steps
            return
        walls = self._kernel_walls()
        if self.kernel_mode == "serial":
            two = cut_in_two(self.n_discs)
            threads = self.stepping_threads  # the lanes' threads: by the world and the CPUs, never timed
            done = 0
            while done < steps:  # chunks keep the i32 step count and each launch bounded
                chunk = min(steps - done, 1 << 20)
                if threads == LANES:
                    k = int(self._kernel_steps_lanes(chunk, walls))
                else:
                    k = int(self._kernel_steps_serial(chunk, walls, two))
                done += k
                self._steps += k
                if k < chunk:  # stopped by an error in its last step, whose forces were not recorded
                    self._kernel_forget_forces()
                    break
        else:
            check_every = 256
            rebuild = None  # the next step's rebuild request, None: not predicted yet
            for k in range(steps):
                if rebuild is None:
                    rebuild = self._kernel_predict_parallel(walls)
                if rebuild:  # the phases of _step, in its order
                    self._kernel_rebuild(walls)
                # the forces are recorded at the last step and before every error check (an
                # error stops the run there); after those the state is left corrected, not
                # predicted, as every caller and checkpoint expects between advances
                stop = k + 1 == steps or (k + 1) % check_every == 0
                rebuild = self._kernel_step_parallel(int(stop), int(not stop), walls)
                if stop:
                    rebuild = None
                self._steps += 1
                if (k + 1) % check_every == 0 and self.errors.code[None] != 0:
                    break
        self._check()

    def advance_time(self, seconds: float) -> int:
        """Advance the steps that cover `seconds` of simulated time (a whole number of dt: the
        time over dt, rounded up unless it is a whole number to round-off) and return them."""
        if isinstance(seconds, bool) or not isinstance(seconds, (int, float, np.integer, np.floating)) \
                or not math.isfinite(seconds) or seconds < 0:
            raise ValueError(f"seconds: must be a finite time >= 0 (s), got {seconds!r}")
        ratio = float(seconds) / self.dt
        steps = round(ratio) if abs(ratio - round(ratio)) <= 1e-9 * max(1.0, ratio) else math.ceil(ratio)
        self.advance(steps)
        return steps

    @property
    def stepping_threads(self) -> int:
        """The CPU threads advance() steps on now: the serial kernel's lanes (from
        lanes.LANES_FROM discs on) on two where Taichi's pool has two threads and this process
        may run on two CPUs, unless lane_threads says otherwise, else one; the parallel
        kernel's all of Taichi's pool (0 on a GPU). Chosen by the world and the machine alone,
        never by timing it: the numbers are the same either way."""
        if self.arch != "cpu":
            return 0
        if self.kernel_mode == "serial":
            if not self._lanes_can_pair():
                return 1
            return self._lane_threads_fixed or LANES
        return runtime.cpu_threads()

    @property
    def lane_threads(self) -> int | None:
        """The threads of the serial kernel's lanes (from lanes.LANES_FROM discs on, where two
        CPUs can run them): None (the default) steps them on two; 1 runs them in turn on one
        thread, e.g. beside another busy process, whose CPU the two spinning lanes would share
        (2 fixes two). The numbers are the same either way."""
        return self._lane_threads_fixed

    @lane_threads.setter
    def lane_threads(self, value) -> None:
        if value is not None and (isinstance(value, bool) or value not in (1, 2)):
            raise ValueError(f"lane_threads: must be None (two where the CPUs allow), 1 or 2; got {value!r}")
        self._lane_threads_fixed = value

    def _lanes_can_pair(self) -> bool:
        """Whether the serial kernel's lanes may run on two threads (lanes.py): on the CPU, with
        two threads in Taichi's pool and two CPUs for this process, from LANES_FROM discs on."""
        return (self.arch == "cpu" and cut_in_two(self.n_discs) and runtime.cpu_threads() >= LANES
                and processes.usable_cpus() >= LANES)

    @ti.kernel
    def _kernel_forget_forces(self):
        """NaN for the current records' forces and overlaps: those of a step not recorded."""
        p = self.table.parity[None]
        for i in range(self.discs.n[None]):
            for q in range(self.table.count[p, i]):
                k = self.table.slot(p, i, q)
                self.table.normal_force[p, k] = ti.math.nan
                self.table.tangential_force[p, k] = ti.math.nan
                self.table.overlap[p, k] = ti.math.nan

    def profile(self, steps: int) -> dict:
        """Advance 1 + `steps` steps phase by phase, timing each (engine/profile.py): the same
        physics as advance(), slower; returns seconds per phase and the rebuilds."""
        from .profile import PhaseProfiler

        if self._profiler is None:
            self._profiler = PhaseProfiler(self)
        return self._profiler.run(steps)

    def rebuild_neighbours(self) -> None:
        """Rebuild the neighbour lists now from the current positions (diagnostics, tests)."""
        if self.n_discs:
            self._kernel_rebuild(self._kernel_walls())
            self._check()

    def neighbour_pairs(self) -> np.ndarray:
        """The (i, j) pairs of disc ids, i < j, of the current neighbour lists."""
        ids = self.discs.id_of.to_numpy()[:self.n_discs]
        pairs = ids[self.grid.pairs(self.n_discs)].reshape(-1, 2)  # the lists hold slots (order.py)
        return np.sort(pairs, axis=1)

    def _check(self) -> None:
        code, disc, value = self.errors.read()
        if code == 0:
            max_c = self.max_stability_index
            if max_c > C_WARN and not self._warned_c:
                self._warned_c = True
                warnings.warn(
                    f"disc {int(self._max_c_disc[None])} reached stability index C = {max_c:.3f} "
                    f"(> {C_WARN}, the run stops above {C_REFUSE}) at t = {self.time:.4f} s; "
                    f"consider a smaller dt or gamma_t",
                    RuntimeWarning,
                    stacklevel=3,
                )
            return
        self.errors.clear()
        n_static = 0
        if 0 <= disc < self.capacity:  # the kernels name a slot (order.py)
            n_static = int(self.discs.n_static[0, disc])
            disc = int(self.discs.id_of[disc])
        raise kernel_error(code, disc, value, where=f"at t = {self.time:.5f} s (step {self._steps})",
                           n_static=n_static, dt=self.dt, rotation=self.rotation,
                           max_neighbours=self.grid.max_neighbours, max_contacts=self.table.max_contacts)

    # ---- reading back ------------------------------------------------------------------------
    def snapshot(self) -> Snapshot:
        """The current state as numpy arrays (tp.Snapshot), contacts included."""
        n = self.n_discs
        d, c = self.readback.read(n, self.dt)
        return Snapshot(
            time=self.time,
            step=self._steps,
            order=np.arange(n, dtype=np.int32),
            contacts=Contacts(**c),
            walls=self.wall_segments(),
            wall_active=self.wall_active(),
            floor=bool(self.forces.floor[None]),
            **d,
        )

    def contact_count(self) -> int:
        """How many contacts (disc-disc and disc-floor) are live now; cheap."""
        return int(self._kernel_contact_count()) if self.n_discs else 0

    @ti.kernel
    def _kernel_contact_count(self) -> ti.i32:
        total = 0
        p = self.table.parity[None]
        for i in range(self.discs.n[None]):
            total += self.table.count[p, i]
        return total

    def overlapping_disc(self, position, radius: float) -> int:
        """The newest disc (the highest index) that a disc of `radius` at `position` would
        overlap, or -1 if there is none."""
        if self.n_discs == 0:
            return -1
        return int(self._kernel_overlapping_disc(float(position[0]), float(position[1]), float(radius)))

    @ti.kernel
    def _kernel_overlapping_disc(self, x: ti.f64, y: ti.f64, r: ti.f64) -> ti.i32:
        hit = -1
        ti.loop_config(serialize=ti.static(self.kernel_mode == "serial"))
        for j in range(self.discs.n[None]):
            d = self.grid.separation(ti.Vector([x, y]), self.discs.position(j))
            reach = r + self.discs.radius[j]
            if d.dot(d) < reach * reach:
                ti.atomic_max(hit, self.discs.id_of[j])
        return hit

    def kinetic_energy(self) -> float:
        """Total kinetic energy (J), translational plus rotational."""
        if self.n_discs == 0:
            return 0.0
        return float(self._kernel_kinetic_energy())

    @ti.kernel
    def _kernel_kinetic_energy(self) -> ti.f64:
        dt = self._dt[None]
        e = 0.0
        for i in range(self.discs.n[None]):
            v = self.discs.velocity(i, dt)
            e += 0.5 * self.discs.mass[i] * v.dot(v)
            if ti.static(self.rotation):
                w = self.discs.omega(i, dt)
                e += 0.5 * self.discs.inertia[i] * w * w
        return e

    # ---- at rest? (the deposition's settle test) ----------------------------------------------
    def all_at_rest(self, energy_limit: float) -> bool:
        """True if every disc is at rest (MODEL.md section 7): each has at least one contact
        (the floor or a disc, from the records of the last force evaluation) and a kinetic
        energy below energy_limit (J). A record is kept by the disc with the smaller index,
        so every record marks both of its discs as touching: O(N + contacts)."""
        return self.n_discs > 0 and bool(self._kernel_all_at_rest(float(energy_limit)))

    @ti.kernel
    def _kernel_all_at_rest(self, energy_limit: ti.f64) -> ti.i32:
        dt = self._dt[None]
        p = self.table.parity[None]
        n = self.discs.n[None]
        for i in range(n):
            self._touching[i] = 0
        for k in range(n):
            for q in range(self.table.count[p, k]):
                self._touching[k] = 1
                j = self.table.partner[p, self.table.slot(p, k, q)]
                if j >= 0:
                    self._touching[j] = 1
        moving = 0
        for i in range(n):
            v = self.discs.velocity(i, dt)
            e = 0.5 * self.discs.mass[i] * v.dot(v)
            if ti.static(self.rotation):
                w = self.discs.omega(i, dt)
                e += 0.5 * self.discs.inertia[i] * w * w
            if (e >= energy_limit or self._touching[i] == 0) and self.discs.frozen[i] == 0:
                moving += 1
        return 1 if moving == 0 else 0

    # ---- checkpoints (engine/checkpoint.py) --------------------------------------------------
    def save(self, path):
        """Write the exact state (every field in its own dtype, the step count, the
        configuration) to one .npz file, atomically, and return its path; Simulation.load
        continues it bit for bit."""
        from . import checkpoint

        return checkpoint.save(self, path)

    @classmethod
    def load(cls, path) -> "Simulation":
        """A new Simulation in the state that save() wrote to `path`; a foreign, older or
        corrupt file raises CheckpointError (a RunError) naming it."""
        from . import checkpoint

        return checkpoint.load(cls, path)

    @classmethod
    def from_run(cls, run, time: float | None = None, capacity: int | None = None) -> "Simulation":
        """A new Simulation holding a run's final pile (or its frame nearest to `time` s), its
        contact records kept, at the snapshot's time; run: a Run or a run directory.
        capacity: room for more discs (default: the pile's). See engine/from_run.py."""
        from .from_run import simulation_from_run

        return simulation_from_run(cls, run, time=time, capacity=capacity)



# The parallel kernel's blocks of discs (grid.py) on the CPU: about BLOCKS of them, for
# threads that finish at nearly the same time, but at least BLOCK_MIN discs each, so that few
# pairs cross two blocks (those are evaluated twice). On a GPU each disc is a block of its own
# (full lists: one thread a disc).
BLOCKS = 32
BLOCK_MIN = 1024
# Taichi's CPU runtime (1.7) gives a thread its loop's iterations 512 at a time, whatever
# loop_config says: a loop of 64 iterations runs on one thread. So the block loop spreads each
# block over SPREAD iterations, the first of which runs it, and threads take blocks one by one.
SPREAD = 512


def _blocks(arch: str, capacity: int) -> tuple[int, int]:
    """(smallest block, most blocks) of the parallel lists (NeighbourGrid's `blocks`)."""
    return (BLOCK_MIN, BLOCKS) if arch == "cpu" else (1, max(1, capacity))


def _glued(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """The positions (G, 2) and radii (G,) of the configured glued discs."""
    positions, radii = cfg.glued_discs
    return np.asarray(positions, dtype=float).reshape(-1, 2), np.asarray(radii, dtype=float).reshape(-1)


# The share of this machine's memory that a world's fields may take: the rest is the OS's,
# Python's, numpy's read-backs and the frame writer's
MEMORY_SHARE = 0.8


def _check_machine_memory(capacity: int, cfg: Config, key: str) -> None:
    """Refuse (CapacityError naming `key`) a world whose fields would not fit this machine's
    memory, before Taichi allocates them (it would fail with its own traceback, or swap)."""
    total = processes.physical_memory()
    need = capacity * cfg.numerics.bytes_per_disc()
    if total and need > MEMORY_SHARE * total:
        raise CapacityError(f"{key}: {capacity} discs need about {need / 2**30:.1f} GiB "
                            f"({cfg.numerics.bytes_per_disc()} bytes a disc), more than {MEMORY_SHARE:.0%} "
                            f"of this machine's {total / 2**30:.1f} GiB; run fewer discs or lower "
                            f"numerics.max_contacts and max_neighbours")


def _whole_steps(steps) -> int:
    """A step count as an int: a whole number >= 0 (an integral float is taken), else a
    ValueError naming `steps`."""
    ok = isinstance(steps, (int, np.integer)) and not isinstance(steps, bool)
    if isinstance(steps, (float, np.floating)) and math.isfinite(steps) and float(steps).is_integer():
        ok = True
    if not ok or steps < 0:
        raise ValueError(f"steps: must be a whole number of time steps >= 0, got {steps!r} "
                         f"(advance_time(seconds) takes a time)")
    return int(steps)


def _pair(value, key: str) -> tuple[float, float]:
    """value as a pair of finite floats; a ValueError naming `key` otherwise."""
    try:
        x, y = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{key}: must be a pair of numbers (x, y), got {value!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{key}: must be finite, got ({x}, {y})")
    return x, y


def kernel_mode_for(cfg: Config, capacity: int, arch: str) -> str:
    """numerics.kernel_mode with "auto" resolved: serial on the CPU up to parallel_above discs."""
    num = cfg.numerics
    if num.kernel_mode != "auto":
        return num.kernel_mode
    return "serial" if (arch == "cpu" and capacity <= num.parallel_above) else "parallel"


def structure(cfg: Config, capacity: int, arch: str | None = None) -> dict:
    """What the compiled kernels depend on: two Simulations with equal structure can share a
    reset() instead of a recompilation (the tests' pool of worlds is keyed by it)."""
    arch = arch or runtime.current_arch() or "cpu"
    return {"capacity": capacity, "rotation": cfg.rotation, "kernel_mode": kernel_mode_for(cfg, capacity, arch),
            "max_contacts": cfg.numerics.max_contacts, "max_neighbours": cfg.numerics.max_neighbours,
            "periodic": cfg.domain.periodic_x > 0}
