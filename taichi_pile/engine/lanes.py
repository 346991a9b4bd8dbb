"""The serial kernel's lanes: each phase's work cut in two, so that two CPU threads can share
one many-steps launch and give the same numbers as one thread.

A step of a few hundred discs takes microseconds and a Taichi parallel loop some 20-30 us to
start, so the serial kernel runs many steps in one launch. Within it, in a world of LANES_FROM
discs or more, every phase is cut into LANES = 2 lanes, whoever runs them (a smaller world is
lane 0's alone):
- predict and correct: lane 0 the discs [0, n/2), lane 1 the discs [n/2, n);
- forces (half lists, disc i owning its pairs (i, j > i)): lane 0 the pairs of the discs
  [0, split), lane 1 those of [split, n), `split` giving both about the same number of list
  entries (set by `balance` after each build: a low index has more partners above it);
- each lane adds its pairs' shares, both i's and j's, to its own row of the force sums
  (state.py), and the corrector adds the rows in lane order; each lane writes its owners'
  contact records from its first owner's slot of the pool on (contacts.py).
No lane writes what the other writes or reads in the same phase, so the sums, and with them the
trajectory, are the same whether one thread runs the lanes in turn or two run them side by side.

On two threads the lanes are the two tasks of one parallel loop in one launch, and meet at a
barrier between phases (`meet`): a counter each lane increments, then watches. It spins (the
three or four meetings of a step cost about 1 us on this 2-core machine), since a sleeping
wait would cost a wake-up each time, so it needs both lanes running at once:
Simulation.advance uses two threads only on the CPU, where Taichi's pool has two threads and
this process may run on two CPUs. Should the runtime ever not run them side by side, a wait
ends after SPIN_LIMIT turns with an error (SimulationError) instead of hanging.
"""

import taichi as ti

from .errors import ERR_LANES_STALLED

LANES = 2
# The lanes run on two threads from this many discs on, and from this many the discs are
# renumbered in space for them (order.py). Below, one thread runs both in turn: two lanes'
# work is then too short for the meetings between phases (about 1 us a step), and the paper's
# deposition (600 discs, with its frame writer taking a CPU from time to time) ran slower on
# two threads than on one (docs/ARCHITECTURE.md).
LANES_FROM = 1_000
# The meeting counter is element PAD of a field of 3 PAD: a cache line of its own. A waiting
# lane increments it over and over; a line shared with the scalars every disc reads (the
# deepest overlap so far, the floor's flag...) would be taken from the working lane each time,
# which made two lanes on the settled paper pile no faster than one.
PAD = 16
# A lane waiting at a meeting gives up after this many turns of its spin (a minute or so; the
# longest legitimate wait is the other lane's share of a phase, milliseconds) and records
# ERR_LANES_STALLED: the meetings rest on Taichi's runtime running the two tasks of one loop at
# once, which it does (taichi 1.7) but does not promise. A stalled pair of lanes then fails
# loudly instead of hanging. A run-time field, so that a test can make it short.
SPIN_LIMIT = 1 << 32


def cut_in_two(n):
    """Whether a world of n discs is cut into two lanes: from LANES_FROM discs on. A smaller
    world is lane 0's alone, with one row of sums, on one thread: two lanes' rows would cost it
    10 % a step. On the host it says which serial kernel steps the world (Simulation's `two`);
    kernels call it as _cut_in_two."""
    return n >= LANES_FROM


_cut_in_two = ti.func(cut_in_two)  # the same rule in a kernel, as laws.py's formulas are


@ti.data_oriented
class Lanes:
    def __init__(self, errors):
        self.errors = errors
        self.spin_limit = ti.field(ti.i64, shape=())
        self.spin_limit[None] = SPIN_LIMIT
        self.arrived = ti.field(ti.i32, shape=3 * PAD)  # [PAD]: meetings x lanes so far in this launch
        # rebuild requests of this step: each lane's discs (one that moved its margin), the walls
        # (one that moved skin/2); read by both lanes after a meeting, cleared after the next
        self.request = ti.field(ti.i32, shape=LANES)
        self.wall_request = ti.field(ti.i32, shape=())
        self.split = ti.field(ti.i32, shape=())  # the first owner of lane 1's pairs
        self.done = ti.field(ti.i32, shape=())  # steps done by the last launch

    @ti.func
    def meet(self, meetings):
        """Wait until both lanes have arrived here `meetings` times in this launch (arrived is
        cleared when the launch starts). An atomic read each turn: a plain one could be hoisted.
        After spin_limit turns the wait ends with ERR_LANES_STALLED recorded."""
        ti.atomic_add(self.arrived[PAD], 1)
        limit = self.spin_limit[None]
        spins = ti.cast(0, ti.i64)
        while ti.atomic_add(self.arrived[PAD], 0) < LANES * meetings:
            spins += 1
            if spins >= limit:
                self.errors.record(ERR_LANES_STALLED, -1, ti.cast(meetings, ti.f64))
                break

    # `two` below: a compile-time bool, cut_in_two(n) as the caller knows it (the serial
    # kernel is compiled once for each); False: lane 0 has the whole world.
    @ti.func
    def discs(self, lane, n, two: ti.template()):
        """The discs [lo, hi) that `lane` predicts and corrects."""
        half = n // 2 if ti.static(two) else n
        return ti.select(lane == 0, 0, half), ti.select(lane == 0, half, n)

    @ti.func
    def owners(self, lane, n, two: ti.template()):
        """The discs [lo, hi) whose pairs and records `lane` evaluates."""
        split = ti.min(self.split[None], n) if ti.static(two) else n
        return ti.select(lane == 0, 0, split), ti.select(lane == 0, split, n)

    @ti.func
    def requested(self, two: ti.template()):
        """Whether a disc or a wall requested a rebuild in this step's prediction (lane 1's
        request only when it ran)."""
        lane_1 = self.request[1] if ti.static(two) else 0
        return self.request[0] + lane_1 + self.wall_request[None] > 0

    @ti.func
    def balance(self, n, counts: ti.template()):
        """split: the first disc from which the discs' weights (1 + list entries) make up the
        second half of the total. Serial loops, also at a kernel's top level."""
        total = 0
        ti.loop_config(serialize=True)
        for i in range(n):
            total += 1 + counts[i]
        split = n  # a world too small to split: lane 0's alone
        below = 0
        ti.loop_config(serialize=True)
        for i in range(n * ti.cast(_cut_in_two(n), ti.i32)):
            if 2 * below >= total:
                split = i
                break
            below += 1 + counts[i]
        self.split[None] = split
