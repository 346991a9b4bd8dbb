"""The sparse contact-history table (MODEL.md section 4).

One record per live contact, owned by the disc with the smaller index (the floor's contacts
by their disc) and keyed by the partner's stable index (-1 for the floor). A disc has at most
`max_contacts` records, so memory is O(N) and independent of the neighbour structure: rebuilding
the grid never touches a record. The table is double-buffered: at each force evaluation a disc
reads its records from buffer `parity` and writes the contacts that are still closed into
buffer 1 - parity; a contact that opened is simply not written again, which deletes it.
A disc that would need more slots sets the overflow error (never a silent drop).

The records are packed: disc i's `count[b, i]` records are the slots start[b, i] ..
start[b, i] + count[b, i] - 1 of buffer b's pool, and the force phase places them right after
those of disc i - 1 (`begin`). A dense bed has two or three records a disc, so packed they take
a few cache lines a step where slots reserved for `max_contacts` records each would take one
or more lines a disc and field: at 10,000 discs and more, that traffic was the step's largest
cost. The pool of each buffer holds capacity x max_contacts records; a kernel that evaluates
discs in blocks (the parallel kernel) packs each block from its own first disc's
`first * max_contacts` on, so no two threads write the same slots.

What the history needs (partner, mode, delta_t, the previous v_t, in a world of up to
KEEP_DAMPING_UP_TO discs the pair's damping constants, and for a material with the
elastic-plastic rolling law the rolling spring) is written at every evaluation; what only a
snapshot reads (F_n, F_t, the overlap) only when `record` is set, which the stepping kernels
do for the last step of every advance.
"""


import taichi as ti

from ..laws import DYNAMIC, STATIC  # a record's mode (re-exported: the engine reads them here)

__all__ = ["ContactTable", "DYNAMIC", "STATIC", "KEEP_DAMPING_UP_TO"]

# A world of up to this many discs keeps each contact's damping constants in its record, which
# spares a square root or two and a division per contact and step: 10-20 % on the settled paper
# pile (600 discs), as fast at 10,000, but 15-25 % slower at 100,000, where the wider records
# cost more memory traffic than the arithmetic they save (docs/ARCHITECTURE.md).
KEEP_DAMPING_UP_TO = 10_000


@ti.data_oriented
class ContactTable:
    def __init__(self, capacity: int, max_contacts: int, rotation: bool = True):
        self.capacity = int(capacity)
        self.max_contacts = int(max_contacts)
        self.keeps_damping = self.capacity <= KEEP_DAMPING_UP_TO
        self.rotation = rotation  # without it the rolling spring stays 0 and is never written
        shape = (2, self.capacity * self.max_contacts)  # each buffer's pool of records
        self.partner = ti.field(ti.i32)
        self.mode = ti.field(ti.i8)
        # (delta_t, the previous step's v_t) side by side: read and written together every
        # step; with keeps_damping also the pair's (gamma_n, gamma_t), computed when the
        # contact starts (gamma_n < 0: not known, as in a record restored from a snapshot)
        self.history = ti.Vector.field(4 if self.keeps_damping else 2, ti.f64)
        self.rolling = ti.field(ti.f64)  # the elastic-plastic rolling spring's torque (N m)
        # what the force evaluation found, kept for snapshots
        self.normal_force = ti.field(ti.f64)
        self.tangential_force = ti.field(ti.f64)
        self.overlap = ti.field(ti.f64)
        for f in self._columns():
            ti.root.dense(ti.ij, shape).place(f)
        self.count = ti.field(ti.i32, shape=(2, self.capacity))
        self.start = ti.field(ti.i32, shape=(2, self.capacity))  # disc i's first slot in the pool
        self.parity = ti.field(ti.i32, shape=())  # the buffer holding the current records
        self.record = ti.field(ti.i32, shape=())  # 1: write the forces and overlap too

    def _columns(self) -> tuple:
        """The fields of a record, each shaped (2 buffers, pool)."""
        return (self.partner, self.mode, self.history, self.rolling, self.normal_force,
                self.tangential_force, self.overlap)

    @ti.func
    def slot(self, buf, i, q):
        """The pool slot of disc i's q-th record in buffer buf."""
        return self.start[buf, i] + q

    @ti.func
    def find(self, buf, i, j):
        """The pool slot of i's record with partner j in buffer buf, or -1."""
        first = self.start[buf, i]
        slot = -1
        for q in range(self.count[buf, i]):
            if self.partner[buf, first + q] == j:
                slot = first + q
                break
        return slot

    @ti.func
    def begin(self, buf, i, first):
        """Place disc i's records of buffer buf right after disc i - 1's, or for i = first (the
        first disc of a block) at the start of the block's part of the pool. Discs first..i-1
        must have been given their records in buf already."""
        start = first * self.max_contacts
        if i > first:
            start = self.start[buf, i - 1] + self.count[buf, i - 1]
        self.start[buf, i] = start

    @ti.func
    def copy(self, src, s, dst, k):
        """Copy the record in slot s of buffer src, every column, to slot k of buffer dst."""
        for f in ti.static(self._columns()):
            f[dst, k] = f[src, s]

    @ti.func
    def write(self, buf, i, q, j, mode, delta_t, vt, damping, has_spring, rolling, fn, ft, overlap):
        """Disc i's q-th record in buffer buf (begin placed i there). has_spring: the contact's
        material has the elastic-plastic rolling spring, whose torque `rolling` is kept; no other
        contact reads or writes that column."""
        k = self.slot(buf, i, q)
        self.partner[buf, k] = j
        self.mode[buf, k] = ti.cast(mode, ti.i8)
        if ti.static(self.keeps_damping):
            self.history[buf, k] = ti.Vector([delta_t, vt, damping[0], damping[1]])
        else:
            self.history[buf, k] = ti.Vector([delta_t, vt])
        if ti.static(self.rotation):
            if has_spring:
                self.rolling[buf, k] = rolling
        if self.record[None]:
            self.normal_force[buf, k] = fn
            self.tangential_force[buf, k] = ft
            self.overlap[buf, k] = overlap
