"""The stepper: the phases of a time step, the kernels that run them and the loop that
launches them; the one place that knows their order:

    predict (Gear; the walls moved to the same time)  ->  rebuild the neighbour and wall lists
    if a wall moved skin/2 or a disc its margin (skin/2; half its gap to every other disc and
    wall when that is more: grid.py)  ->  contact forces at the predicted state (modes and
    delta_t updated there)  ->  correct (Gear; glued discs stay), stability index

Two ways to run the same phases (numerics.kernel_mode, kernel_mode.py): "serial" runs `steps`
time steps inside one kernel launch with serial loops (small systems on the CPU: a launch costs
~100 us, a step of 600 discs a few us; half neighbour lists, each pair once), from 1,000 discs
on every phase cut into two lanes that two CPU threads run side by side, with the same numbers
as one thread (lanes.py; two threads where the CPUs allow, lane_threads), the discs renumbered
in space for them (order.py); "parallel" launches one kernel a step (two with a rebuild) whose
phases are parallel loops (large systems, GPUs); its force phase runs blocks of consecutive
discs, a thread a block, with the lists of grid.py: a pair within a block evaluated once for
both discs, a pair across two blocks by each from its owner's side, so that no thread writes
another's discs and no float atomics are needed. Both are deterministic.

The stepper owns the fields only the step uses (dt, gravity, the corrector's coefficients,
the step clock, the running maximum of the stability index); the physics is in forces.py and
laws.py, the neighbour search in grid.py, the walls in walls.py, the error messages in errors.py.
"""

import warnings

import taichi as ti

from .. import processes
from ..laws import C_REFUSE, C_WARN
from . import runtime
from .errors import ERR_NON_FINITE, ERR_STABILITY, kernel_error
from .integrator import gear_correct, gear_predict
from .kernel_mode import SPREAD
from .lanes import LANES, PAD, cut_in_two
from .walls import NO_WALLS


@ti.data_oriented
class Stepper:
    """The time step of one world, over the parts the Simulation made: its discs, grid,
    contact table, walls, forces, error record, the serial kernel's lanes and renumbering."""

    def __init__(self, kernel_mode: str, arch: str, rotation: bool, capacity: int, discs, grid, table, walls,
                 forces, errors, lanes, order):
        self.kernel_mode, self.arch, self.rotation, self.capacity = kernel_mode, arch, rotation, capacity
        self.discs, self.grid, self.table, self.walls = discs, grid, table, walls
        self.forces, self.errors, self.lanes, self.order = forces, errors, lanes, order
        self.renumbers = order is not None  # (the parallel kernel on a GPU: never)
        self.dt = ti.field(ti.f64, shape=())  # the kernels' copy of cfg.dt
        self.dt_seconds = 0.0  # and the host's
        self.gravity = ti.Vector.field(2, ti.f64, shape=())
        self.coef = ti.field(ti.f64, shape=5)  # the Gear corrector's
        self.clock = ti.field(ti.i64, shape=())  # the kernels' copy of the step count
        self.max_c = ti.field(ti.f64, shape=())
        self.max_c_disc = ti.field(ti.i32, shape=())
        self.steps = 0  # the host's step count
        self.warned_c = False  # the stability warning given
        self.lane_threads_fixed: int | None = None
        # what the stability warning (C > C_WARN) says after the numbers (Simulation sets it)
        self.stability_note = "consider a smaller dt or gamma_t"

    def set_parameters(self, dt: float, gravity, coefficients) -> None:
        self.dt[None] = self.dt_seconds = dt
        self.gravity[None] = gravity
        self.coef.from_numpy(coefficients)

    def clear(self) -> None:
        """Back to step 0 (the fields' part: Simulation._kernel_clear)."""
        self.steps = 0
        self.warned_c = False

    def set_step(self, step: int) -> None:
        """The world's clock at `step` (a pile loaded from a run's snapshot: its walls move on
        from where they were)."""
        self.steps = step
        self.clock[None] = step

    @property
    def n_discs(self) -> int:
        return self.discs.count

    @property
    def time(self) -> float:
        return self.steps * self.dt_seconds

    # ---- the phases --------------------------------------------------------------------------
    def kernel_walls(self):
        """What the stepping kernels take as the walls: the WallSet once the world has a wall,
        NO_WALLS before (the walls' code is then not compiled in)."""
        return self.walls if self.walls.count else NO_WALLS

    # The serial kernel's phases take `two` (a compile-time bool: the world is cut in two lanes,
    # lanes.cut_in_two). A smaller world's kernel then holds no second row of sums and no
    # renumbering: the same numbers as lane 0 alone, and a kernel that compiles in about two
    # thirds of the time (the paper's deposition never reaches LANES_FROM discs). The parallel
    # kernel's phases ignore it.
    @ti.func
    def phase_predict(self, n, walls: ti.template(), two: ti.template()):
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
        walls.move(ti.cast(self.clock[None] + 1, ti.f64) * self.dt[None], half_skin2, request)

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
    def phase_forces(self, n, walls: ti.template(), two: ti.template()):
        dt = self.dt[None]  # the force sums were cleared by the predictor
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
        dt = self.dt[None]
        lo, hi = self.lanes.owners(lane, n, two)
        for i in range(lo, hi):
            self.forces.evaluate(i, lo, lane, self.discs, self.grid, walls, self.table, self.errors, dt)

    @ti.func
    def phase_correct(self, n, walls: ti.template(), two: ti.template()):
        if ti.static(two):
            for lane in range(LANES):
                self._correct_lane(lane, n, True)
        else:
            self._correct_lane(0, n, False)

    @ti.func
    def _correct_lane(self, lane, n, two: ti.template()):
        """Lane `lane`'s discs corrected, each with the sum of the lanes' rows."""
        dt = self.dt[None]
        c = ti.Vector([self.coef[0], self.coef[1], self.coef[2], self.coef[3], self.coef[4]])
        g = self.gravity[None]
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
    def phase_correct_predict(self, n, predict_next):
        """The correction of this step and, if predict_next, the next step's prediction in the
        same pass over the discs (the parallel kernel: each disc's state is read and written
        once a step instead of twice, in a bed larger than the caches the larger cost)."""
        dt = self.dt[None]
        c = ti.Vector([self.coef[0], self.coef[1], self.coef[2], self.coef[3], self.coef[4]])
        g = self.gravity[None]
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
        if c_i > self.max_c[None]:
            old = ti.atomic_max(self.max_c[None], c_i)
            if c_i > old:
                self.max_c_disc[None] = self.discs.id_of[i]
        if c_i > C_REFUSE:  # every disc above the limit stops the run, not only a new maximum
            self.errors.record(ERR_STABILITY, i, c_i)
        x = self.discs.position(i)
        if not (ti.abs(x[0]) < 1e30 and ti.abs(x[1]) < 1e30):  # NaN or runaway: every step
            self.errors.record(ERR_NON_FINITE, i, x[1])

    @ti.func
    def phase_rebuild(self, n, walls: ti.template(), two: ti.template()):
        """The step's build: the first and every REORDER_EVERY-th renumber the discs in space
        first (order.py), in the serial kernel of a world cut in two (the lanes then share few
        pairs) and in the parallel kernel on the CPU (its blocks then hold neighbours: fewer
        pairs across two blocks, and a block's discs and records close in memory)."""
        if ti.static(self.renumbers and (self.grid.blocks or two)):
            requested = 0
            if ti.static(self.grid.blocks):
                requested = self.grid.rebuild_requested[None]
            else:  # (lane 0's request holds one made before the step: _predict_lane)
                requested = ti.cast(self.lanes.requested(True), ti.i32)
            if requested and self.order.due(n, self.grid):
                self.order.apply(n, self.discs, self.grid, self.table)
        self.phase_build(n, walls, two)

    @ti.func
    def phase_build(self, n, walls: ti.template(), two: ti.template()):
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
    def phase_correct_and_predict(self, n, walls: ti.template(), two: ti.template()):
        """The parallel mode's correction with the next step's prediction in the same pass,
        the walls moved to that step's time, as _kernel_step_parallel runs them in all but the
        last step of an advance."""
        self.phase_correct_predict(n, 1)
        self._move_walls(walls, self.grid.rebuild_requested)

    def step_phases(self) -> tuple:
        """The phases of a time step in the order advance() runs them, as (name, func), each
        func(n, walls, two) a ti.func: the serial kernel's step (_step) is these, and the
        profiler times them one by one. The parallel mode corrects each disc and predicts its
        next step in one pass, and launches the build only when that prediction asks for it;
        its first prediction comes before the first step, and its last step corrects only."""
        if self.kernel_mode == "serial":
            return (("predict", self.phase_predict), ("rebuild", self.phase_rebuild),
                    ("forces", self.phase_forces), ("correct", self.phase_correct))
        return (("rebuild", self.phase_rebuild), ("forces", self.phase_forces),
                ("correct+predict", self.phase_correct_and_predict))

    @ti.func
    def _step(self, n, walls: ti.template(), two: ti.template()):
        for _name, phase in ti.static(self.step_phases()):
            phase(n, walls, two)
        self.clock[None] += 1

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
                    self.phase_rebuild(n, walls, True)
                meetings += 1
                self.lanes.meet(meetings)
            self._forces_lane(lane, n, walls, True)
            meetings += 1
            self.lanes.meet(meetings)
            self._correct_lane(lane, n, True)
            if lane == 0:
                self.clock[None] += 1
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
        self.phase_predict(self.discs.n[None], walls, False)
        return self.grid.rebuild_requested[None]

    @ti.kernel
    def _kernel_step_parallel(self, record: ti.i32, predict_next: ti.i32, walls: ti.template()) -> ti.i32:
        n = self.discs.n[None]
        self.table.record[None] = record
        self.phase_forces(n, walls, False)
        self.phase_correct_predict(n, predict_next)  # (a loop under an `if` would not be parallel)
        self.clock[None] += 1
        self.table.parity[None] = 1 - self.table.parity[None]
        if predict_next:
            self._move_walls(walls, self.grid.rebuild_requested)
        return self.grid.rebuild_requested[None]

    @ti.kernel
    def _kernel_rebuild(self, walls: ti.template()):
        self.grid.rebuild_requested[None] = 1
        self.phase_rebuild(self.discs.n[None], walls, False)

    # ---- stepping ----------------------------------------------------------------------------
    def advance(self, steps: int) -> None:
        """Advance `steps` (an int >= 0) time steps, no Python work per step in serial mode;
        check() then raises the kernels' first error (Simulation.advance says which)."""
        if steps == 0 or self.n_discs == 0:
            self.steps += steps
            return
        walls = self.kernel_walls()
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
                self.steps += k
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
                self.steps += 1
                if (k + 1) % check_every == 0 and self.errors.code[None] != 0:
                    break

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
            return self.lane_threads_fixed or LANES
        return runtime.cpu_threads()

    @property
    def lane_threads(self) -> int | None:
        """The threads of the serial kernel's lanes (from lanes.LANES_FROM discs on, where two
        CPUs can run them): None (the default) steps them on two; 1 runs them in turn on one
        thread, e.g. beside another busy process, whose CPU the two spinning lanes would share
        (2 fixes two). The numbers are the same either way."""
        return self.lane_threads_fixed

    @lane_threads.setter
    def lane_threads(self, value) -> None:
        if value is not None and (isinstance(value, bool) or value not in (1, 2)):
            raise ValueError(f"lane_threads: must be None (two where the CPUs allow), 1 or 2; got {value!r}")
        self.lane_threads_fixed = value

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

    def rebuild(self) -> None:
        """Rebuild the neighbour lists now from the current positions (diagnostics, tests)."""
        if self.n_discs:
            self._kernel_rebuild(self.kernel_walls())
            self.check()

    def check(self) -> None:
        """Raise the kernels' first error as a SimulationError naming the disc (its id) and the
        remedy; else warn once when the stability index first passes C_WARN."""
        code, disc, value = self.errors.read()
        if code == 0:
            max_c = float(self.max_c[None])
            if max_c > C_WARN and not self.warned_c:
                self.warned_c = True
                warnings.warn(
                    f"disc {int(self.max_c_disc[None])} reached stability index C = {max_c:.3f} "
                    f"(> {C_WARN}, the run stops above {C_REFUSE}) at t = {self.time:.4f} s; "
                    f"{self.stability_note}",
                    RuntimeWarning,
                    stacklevel=3,
                )
            return
        self.errors.clear()
        n_static = 0
        if 0 <= disc < self.capacity:  # the kernels name a slot (order.py)
            n_static = int(self.discs.n_static[0, disc])
            disc = int(self.discs.id_of[disc])
        raise kernel_error(code, disc, value, where=f"at t = {self.time:.5f} s (step {self.steps})",
                           n_static=n_static, dt=self.dt_seconds, rotation=self.rotation,
                           max_neighbours=self.grid.max_neighbours, max_contacts=self.table.max_contacts)

