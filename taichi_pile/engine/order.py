"""The discs renumbered in space, for the serial kernel's lanes and the parallel kernel's blocks.

The lanes (lanes.py) are the two halves of the disc index range, and every pair whose discs lie
in the two halves moves cache lines between the two cores every step (the partner's predicted
state, its row of the force sums). In a deposition the index is the drop order, which space
does not follow: 6 % of the settled paper pile's pairs join the halves, and two threads were
no faster than one on it; numbered by x, 2 % do, and two threads took 1.4x less time.
The parallel kernel's blocks (grid.py) are runs of consecutive slots too: a pair across two
blocks is evaluated twice, and a block whose discs are far apart in space reads its partners
from all over memory. On the dense bed in its own order, 22 % of the pairs crossed two blocks
at 10,000 discs and 7 % at 100,000; renumbered, 2.9 % and 1.0 %, and one thread stepped the
bed 1.3-1.5x (10,000) and 1.2-1.4x (100,000) as fast. The parallel kernel renumbers on the CPU
only: these loops are serial, and a GPU's blocks are single discs.

So a disc has an id and a slot. The id is the k-th disc added (its drop order): snapshots,
contacts, errors and every argument and result of the Simulation speak of ids. The slot is
where the fields hold it: `discs.id_of[slot]`, `discs.slot_of[id]`. A disc is added at slot =
id; in a world of LANES_FROM discs or more, every REORDER_EVERY-th build of the serial kernel
(of the parallel kernel on the CPU) first sorts the slots by the grid column, then the row, of each disc in the last build's grid
(stable: within a cell, the order before), so that lane 0 holds the left half of the world and
lane 1 the right, each column after column.

What moves with a disc: its Gear state, radius, masses, inertia, whether it is glued, its id.
What need not: the force sums (cleared by the prediction just before), and what the build that
follows makes anew (lists, margins, wall lists, positions at the build). The contact records
follow their discs and their keys are renumbered. A record belongs to the disc of the smaller
slot, so where a renumbering swaps which of the two that is, it moves to the other disc: its
delta_t, previous v_t, forces and damping are the same from either side (the normal and the
relative velocity both change sign, so v_t does not), its rolling spring changes sign. The
trajectory differs from an unsorted one at round-off only (the order of sums changes).
"""

import taichi as ti

from .lanes import LANES_FROM

REORDER_EVERY = 4  # builds; a renumbering costs about a fifth of a build


@ti.data_oriented
class DiscOrder:
    def __init__(self, capacity: int, rotation: bool):
        self.rotation = rotation
        f64, i32 = ti.f64, ti.i32
        self.every = ti.field(i32, shape=())  # renumber every this many builds (0: never)
        self.every[None] = REORDER_EVERY
        self.dest = ti.field(i32, shape=capacity)  # the new slot of each old slot
        # one scratch field per shape of what moves
        self.matrix = ti.Matrix.field(5, 2, f64, shape=capacity)
        self.column = ti.Matrix.field(5, 1, f64, shape=capacity)
        self.real = ti.field(f64, shape=capacity)
        self.integer = ti.field(i32, shape=capacity)

    @ti.func
    def due(self, n, grid: ti.template()):
        """Whether the build about to run renumbers: the first (a world added in any order is
        numbered in space before its first step) and every `every`-th after it, in a world of
        LANES_FROM discs or more (a smaller one runs on one thread), on a grid that is not
        hashed (its cells then have an order in space)."""
        every = ti.cast(self.every[None], ti.i64)
        return n >= LANES_FROM and every > 0 and grid.builds[None] % ti.max(every, 1) == 0 \
            and grid.n_cells[None] > 1 and grid.hashed[None] == 0

    @ti.func
    def apply(self, n, discs: ti.template(), grid: ti.template(), table: ti.template()):
        """Renumber slots 0..n-1 by column, then row, of the last build's grid (serial loops)."""
        self._sort(n, discs, grid)
        self._move_records(n, table)
        self._move(n, discs.gear, self.matrix)
        self._move(n, discs.gear_phi, self.column)
        for f in ti.static((discs.radius, discs.mass, discs.inertia, discs.contact_mass)):
            self._move(n, f, self.real)
        for f in ti.static((discs.frozen, discs.id_of)):
            self._move(n, f, self.integer)
        if ti.static(discs.has_species):
            self._move(n, discs.species, self.integer)
        ti.loop_config(serialize=True)
        for s in range(n):
            discs.slot_of[discs.id_of[s]] = s

    @ti.func
    def _sort(self, n, discs: ti.template(), grid: ti.template()):
        """dest: a counting sort of the slots by column-major cell, in grid.bucket, rank and
        the cell counts, which the build that follows overwrites."""
        nx = grid.nx[None]
        ny = grid.n_cells[None] // nx
        cells = nx * ny
        cell = grid.cell_size[None]
        ti.loop_config(serialize=True)
        for c in range(cells + 1):
            grid.cell_start[c] = 0
        ti.loop_config(serialize=True)
        for s in range(n):
            rel = (discs.position(s) - grid.lo[None]) / cell
            cx, cy = 0, 0  # a disc outside the last grid joins its nearest cell, a NaN cell 0
            if rel[0] > 0.0:
                cx = ti.cast(ti.min(rel[0], nx - 1.0), ti.i32)
            if rel[1] > 0.0:
                cy = ti.cast(ti.min(rel[1], ny - 1.0), ti.i32)
            if ti.static(grid.periodic):
                cx = grid.periodic_column(discs.position(s)[0])
            key = cx * ny + cy
            grid.bucket[s] = key
            grid.cell_start[key + 1] += 1
        ti.loop_config(serialize=True)
        for c in range(cells):
            grid.cell_start[c + 1] += grid.cell_start[c]
        ti.loop_config(serialize=True)
        for s in range(n):
            key = grid.bucket[s]
            self.dest[s] = grid.cell_start[key]
            grid.cell_start[key] += 1

    @ti.func
    def _move(self, n, f: ti.template(), scratch: ti.template()):
        ti.loop_config(serialize=True)
        for s in range(n):
            scratch[self.dest[s]] = f[s]
        ti.loop_config(serialize=True)
        for s in range(n):
            f[s] = scratch[s]

    @ti.func
    def _move_records(self, n, table: ti.template()):
        """The current records, renumbered and each with the disc of the smaller new slot,
        packed into the other buffer, which becomes the current one."""
        p = table.parity[None]
        b = 1 - p
        ti.loop_config(serialize=True)
        for s in range(n):
            table.count[b, s] = 0
        ti.loop_config(serialize=True)
        for a in range(n):
            for q in range(table.count[p, a]):
                j = table.partner[p, table.slot(p, a, q)]
                owner = self.dest[a]
                if j >= 0:
                    owner = ti.min(owner, self.dest[j])
                table.count[b, owner] += 1
        run = 0
        ti.loop_config(serialize=True)
        for s in range(n):
            table.start[b, s] = run
            run += table.count[b, s]
            table.count[b, s] = 0
        ti.loop_config(serialize=True)
        for a in range(n):
            for q in range(table.count[p, a]):
                k = table.slot(p, a, q)
                j = table.partner[p, k]
                owner, partner = self.dest[a], j
                swapped = False
                if j >= 0:
                    partner = self.dest[j]
                    if partner < owner:
                        owner, partner = partner, owner
                        swapped = True
                m = table.start[b, owner] + table.count[b, owner]
                table.copy(p, k, b, m)
                table.partner[b, m] = partner
                if ti.static(self.rotation):
                    if swapped:
                        table.rolling[b, m] = -table.rolling[b, m]
                table.count[b, owner] += 1
        table.parity[None] = b
