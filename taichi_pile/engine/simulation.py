"""Simulation: a world of discs, walls and a floor, and what a user does with it: add discs and
walls, advance, read back, save and load.

It makes the world's parts and hands them to each other: the disc state (state.py), the
neighbour grid (grid.py), the contact table (contacts.py), the walls (walls.py), the materials
and contact forces (forces.py, the laws in laws.py), the serial kernel's lanes and renumbering
(lanes.py, order.py). The time step, its phases and the kernels that run them are the
Stepper's (stepper.py); which kernel runs is kernel_mode.py's; adding discs is placement.py's,
with its time-step check in dt_check.py; the queries between steps are queries.py's, a
snapshot's contacts given back restore.py's, the checkpoints checkpoint.py's.
"""

import math

import numpy as np
import taichi as ti

from ..config import Config, as_safe_as_the_paper, warn_worst_case
from ..io.snapshot import Contacts, Snapshot
from . import arguments, runtime
from .contacts import ContactTable
from .dt_check import TimeStepCheck
from .errors import CapacityError, ErrorRecord, SimulationError, StabilityError
from .forces import DISC, FIRST_WALL_MATERIAL, FLOOR, N_MATERIALS, ContactForces, Materials
from .grid import NeighbourGrid
from .integrator import GEAR_COEFFICIENTS, GEAR_VALUES
from .kernel_mode import SPREAD, blocks_for, structure
from .lanes import Lanes
from .order import DiscOrder
from .placement import DiscPlacement, disc_arrays
from .queries import Queries
from .readback import Readback
from .restore import ContactRestore
from .state import DiscState
from .stepper import Stepper
from .walls import WallSet, check_segment

__all__ = ["Simulation", "SimulationError", "StabilityError", "CapacityError"]

# The stability warning's last words for a configuration no worse than the paper's (docs/MODEL.md
# section 6 asks for the warning above C = 0.15; the paper's runs reach 0.27 and stop never)
PAPER_SAFE = "the paper's parameters reach C = 0.27 safely, and this configuration's worst case is no worse"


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
        arguments.check_machine_memory(self.capacity, cfg.numerics.bytes_per_disc(),
                                       "capacity" if capacity is not None else "deposition.n_discs")
        if GEAR_VALUES[cfg.integrator] != 5:  # the state below holds the 5 values of gear5
            raise ValueError(f"integrator: {cfg.integrator!r} is not implemented by this engine")
        num = cfg.numerics
        self.kernel_structure = structure(cfg, self.capacity, self.arch)
        mode = self.kernel_mode = self.kernel_structure["kernel_mode"]
        parallel = mode == "parallel"
        self.rotation = cfg.rotation
        self._profiler = None

        self.errors = ErrorRecord()
        self.discs = DiscState(self.capacity, species=self.kernel_structure["species"])
        self.grid = NeighbourGrid(self.capacity, num.max_neighbours, num.skin, self.errors,
                                  blocks_for(self.arch, self.capacity) if parallel else None,
                                  periodic=self.kernel_structure["periodic"],
                                  spread=SPREAD if self.arch == "cpu" else 1)
        self.table = ContactTable(self.capacity, num.max_contacts, cfg.rotation)
        self.walls = WallSet(self.capacity, self.errors)
        self.materials = Materials(hertz=self.kernel_structure["hertz"], species=self.kernel_structure["species"])
        self.forces = ContactForces(self.materials, cfg.rotation, blocks=parallel)
        # the serial kernel's lanes (lanes.py; the parallel kernel's sums use row 0 alone), the
        # renumbering in space for them and for the parallel kernel's blocks on the CPU
        # (order.py: its loops are serial, a GPU's blocks are single discs)
        self.lanes = Lanes(self.errors)
        self.order = DiscOrder(self.capacity, cfg.rotation) if self.arch == "cpu" or not parallel else None
        self.stepper = Stepper(mode, self.arch, cfg.rotation, self.capacity, self.discs, self.grid, self.table,
                               self.walls, self.forces, self.errors, self.lanes, self.order)
        self.placement = DiscPlacement(self.capacity, self.discs, self.grid, self.walls, self.table, self.forces,
                                       self.stepper, cfg.rotation)
        self.queries = Queries(self.capacity, self.discs, self.table, self.grid, self.stepper, mode, cfg.rotation)
        self.readback = Readback(self.discs, self.table)
        self.restorer = ContactRestore(self.discs, self.table)
        self._set_parameters(cfg)
        self._add_configured_boundaries(cfg)

    def _set_parameters(self, cfg: Config) -> None:
        self.cfg = cfg
        self.sizes = TimeStepCheck(cfg)
        self.stepper.set_parameters(cfg.dt, cfg.gravity, np.array(GEAR_COEFFICIENTS[cfg.gear_corrector]))
        self.stepper.stability_note = (PAPER_SAFE if as_safe_as_the_paper(cfg) else "consider a smaller dt or gamma_t")
        self.materials.set(DISC, cfg.pair_material(0, 0))
        if self.materials.species:
            self.materials.set_pairs({(a, b): cfg.pair_material(a, b) for a in range(cfg.n_species)
                                      for b in range(a, cfg.n_species)})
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
        if want != self.kernel_structure:
            raise ValueError(f"reset: {want} differs from this simulation's {self.kernel_structure}; "
                             "create a new Simulation")
        self._set_parameters(cfg)
        self.stepper.clear()
        self._kernel_clear()
        self.discs.count = 0
        self.walls.clear()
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
        self.stepper.max_c[None] = 0.0
        self.grid.rebuild_requested[None] = 0
        self.grid.builds[None] = 0
        self.stepper.clock[None] = 0

    # ---- run-time parameters and counters ------------------------------------------------
    @property
    def gravity(self) -> tuple[float, float]:
        g = self.stepper.gravity[None]
        return (float(g[0]), float(g[1]))

    @gravity.setter
    def gravity(self, value) -> None:
        self.stepper.gravity[None] = arguments.pair(value, "gravity")

    @property
    def dt(self) -> float:
        return self.cfg.dt

    @property
    def n_discs(self) -> int:
        return self.discs.count

    @property
    def step_count(self) -> int:
        return self.stepper.steps

    @property
    def time(self) -> float:
        return self.stepper.time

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
        """The largest per-disc stability index C seen so far (docs/MODEL.md section 6)."""
        return float(self.stepper.max_c[None])

    @property
    def neighbour_builds(self) -> int:
        return int(self.grid.builds[None])

    # ---- walls -------------------------------------------------------------------------------
    def add_wall(self, a, b, material=None, velocity=(0.0, 0.0), centre=(0.0, 0.0), omega: float = 0.0,
                 remove_at: float = math.inf, key: str = "wall") -> int:
        """Add a wall segment from a to b (m) and return its index w (its contacts' partner key
        is -2 - w). material: a taichi_pile.config.Material (default the discs' material); the wall moves
        rigidly from now on, translating at `velocity` (m/s) and turning at `omega` (rad/s,
        counter-clockwise) about `centre` (which moves with it); it is gone from t = remove_at
        (s) on. engine/walls.py states the motion exactly."""
        a, b = check_segment(a, b, key)
        velocity = arguments.pair(velocity, f"{key}.velocity")
        centre = arguments.pair(centre, f"{key}.centre")
        arguments.wall_motion(omega, remove_at, self.time, key)
        if self.cfg.domain.periodic_x:
            arguments.wall_in_period(a, b, velocity, centre, float(omega), remove_at - self.time,
                                     self.cfg.domain.periodic_x, self.cfg.largest_diameter / 2, key)
        w = self.walls.add(a, b, self._material_index(material, key), velocity, centre, float(omega),
                           float(remove_at), self.time)
        self.grid.rebuild_requested[None] = 1  # the discs' wall lists must include it
        return w

    def _material_index(self, material, key: str) -> int:
        mat = self.cfg.material if material is None else material
        if not hasattr(mat, "k_n") or not hasattr(mat, "validate"):
            raise ValueError(f"{key}.material: must be a taichi_pile.config.Material, got {material!r}")
        mat.validate(f"{key}.material")
        if mat.normal == "hertz" and not self.materials.hertz:
            raise ValueError(f"{key}.material: a Hertzian wall in a world compiled for Hookean contacts "
                             f"only; give the configuration the wall (walls, container) or another "
                             f"Hertzian material, so that its kernels hold the Hertzian law")
        known = self.sizes.wall_materials
        if mat not in known:
            if FIRST_WALL_MATERIAL + len(known) >= N_MATERIALS:
                raise ValueError(f"{key}.material: at most {N_MATERIALS - FIRST_WALL_MATERIAL} distinct "
                                 f"wall materials in one world")
            self.sizes.check(f"{key}.material", extra_fixed=(mat,))
            known.append(mat)
            self.materials.set(FIRST_WALL_MATERIAL + len(known) - 1, mat)
        return FIRST_WALL_MATERIAL + known.index(mat)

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
                 mass: float | None = None, angle: float = 0.0, species: int = 0) -> int:
        """Add a disc and return its index (its stable id and drop order).

        mass defaults to the configured rule (cfg.deposition.mass, or density * pi R^2, or its
        species' own); species: an index in cfg.species (0: the first, or the only one).
        r2 is initialised from the disc's force at its initial state (gravity and the forces
        of the contacts it starts in, as new contacts), so that the motion is exact from the
        first step (docs/MODEL.md section 5).
        """
        ids = self.add_discs([position], [radius], velocities=[velocity], omegas=[omega],
                             masses=None if mass is None else [mass], angles=[angle],
                             species=np.array([species]))
        return int(ids[0])

    def add_discs(self, positions, radii, velocities=None, masses=None, omegas=None, angles=None,
                  frozen=None, species=None) -> np.ndarray:
        """Add N discs from arrays in one pass and return their indices (stable ids, in order).

        positions (N, 2) m, radii (N,) m; velocities (N, 2) m/s (default at rest), masses (N,)
        kg (default the configured rule), omegas (N,) rad/s and angles (N,) rad (default 0);
        frozen (N,) bool: glued discs, which never move (at rest, they must be given no
        velocity) and meet others as if of infinite mass (default none); species (N,) each
        disc's species, an index in cfg.species (default 0; docs/laws.md, "Species"), whose
        mass rule the default masses follow.
        The same state, bit for bit, as N calls of add_disc (engine/placement.py), in O(N).
        """
        arrays = disc_arrays(positions, radii, velocities, masses, omegas, angles,
                             self.cfg.disc_mass, self.rotation, frozen, species, self.cfg.n_species)
        start, count = self.n_discs, len(arrays["radii"])
        if start + count > self.capacity:
            raise CapacityError(
                f"the simulation holds at most {self.capacity} discs (capacity) and has {start}; "
                f"{count} more do not fit: create it with Simulation(cfg, capacity=...) or a "
                f"larger deposition.n_discs"
            )
        if count:
            self.sizes.note_discs(arrays, "masses" if masses is not None else "radii")
            self.placement.add(start, arrays)
            self.stepper.check()
        return np.arange(start, start + count)

    def restore_contacts(self, contacts) -> None:
        """Give the discs the contact records of a snapshot (tp.Contacts: owner i, partner j,
        static, delta_t, forces), e.g. a pile's final state loaded with add_discs, so that its
        static springs go on loaded. What a snapshot does not store starts at 0: the
        previous-step v_t (it only feeds the sign-reversal test of a dynamic contact at the
        first step) and the elastic-plastic rolling spring."""
        self.restorer.restore(contacts)

    # ---- stepping ----------------------------------------------------------------------------
    def advance(self, steps: int) -> None:
        """Advance `steps` time steps (no Python work per step in serial mode).

        Raises StabilityError, CapacityError or SimulationError naming the disc and the remedy;
        the state is then the one of the step that failed (in parallel mode: up to 256 steps
        later, since the error is read back every 256 steps).
        """
        self.stepper.advance(arguments.whole_steps(steps))
        self.stepper.check()

    def advance_time(self, seconds: float) -> int:
        """Advance the steps that cover `seconds` of simulated time (a whole number of dt: the
        time over dt, rounded up unless it is a whole number to round-off) and return them."""
        steps = arguments.steps_covering(seconds, self.dt)
        self.advance(steps)
        return steps

    @property
    def stepping_threads(self) -> int:
        """The CPU threads advance() steps on now (Stepper.stepping_threads)."""
        return self.stepper.stepping_threads

    @property
    def lane_threads(self) -> int | None:
        """The threads of the serial kernel's lanes (from lanes.LANES_FROM discs on, where two
        CPUs can run them): None (the default) steps them on two; 1 runs them in turn on one
        thread, e.g. beside another busy process, whose CPU the two spinning lanes would share
        (2 fixes two). The numbers are the same either way."""
        return self.stepper.lane_threads

    @lane_threads.setter
    def lane_threads(self, value) -> None:
        self.stepper.lane_threads = value

    def profile(self, steps: int) -> dict:
        """Advance 1 + `steps` steps phase by phase, timing each (engine/profile.py): the same
        physics as advance(), slower; returns seconds per phase and the rebuilds."""
        from .profile import PhaseProfiler

        if self._profiler is None:
            self._profiler = PhaseProfiler(self.stepper)
        return self._profiler.run(steps)

    def rebuild_neighbours(self) -> None:
        """Rebuild the neighbour lists now from the current positions (diagnostics, tests)."""
        self.stepper.rebuild()

    def neighbour_pairs(self) -> np.ndarray:
        """The (i, j) pairs of disc ids, i < j, of the current neighbour lists."""
        ids = self.discs.id_of.to_numpy()[:self.n_discs]
        pairs = ids[self.grid.pairs(self.n_discs)].reshape(-1, 2)  # the lists hold slots (order.py)
        return np.sort(pairs, axis=1)

    # ---- reading back ------------------------------------------------------------------------
    def snapshot(self) -> Snapshot:
        """The current state as numpy arrays (tp.Snapshot), contacts included."""
        n = self.n_discs
        d, c = self.readback.read(n, self.dt)
        return Snapshot(time=self.time, step=self.step_count, order=np.arange(n, dtype=np.int32),
                        contacts=Contacts(**c), walls=self.wall_segments(), wall_active=self.wall_active(),
                        floor=bool(self.forces.floor[None]), **d)

    def contact_count(self) -> int:
        """How many contacts (disc-disc, disc-floor, disc-wall) are live now; cheap."""
        return self.queries.contact_count()

    def overlapping_disc(self, position, radius: float) -> int:
        """The newest disc (the highest index) that a disc of `radius` at `position` would
        overlap, or -1 if there is none."""
        return self.queries.overlapping_disc(position, radius)

    def kinetic_energy(self) -> float:
        """Total kinetic energy (J), translational plus rotational."""
        return self.queries.kinetic_energy()

    def all_at_rest(self, energy_limit: float) -> bool:
        """True if every disc has a contact and a kinetic energy below energy_limit (J)."""
        return self.queries.all_at_rest(energy_limit)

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


def _glued(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """The positions (G, 2) and radii (G,) of the configured glued discs."""
    positions, radii = cfg.glued_discs
    return np.asarray(positions, dtype=float).reshape(-1, 2), np.asarray(radii, dtype=float).reshape(-1)
