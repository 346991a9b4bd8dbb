"""Dynamic-grid neighbour search (Verlet list over a counting-sorted uniform grid).

The grid knows no physics: it reads positions and radii and writes, for each disc i, the
discs j > i whose surfaces are closer than `skin` (a half list: each pair once). With `blocks`
(the parallel kernel) the discs are cut into blocks of consecutive indices, which the force
phase runs one block a thread: within a block each pair is listed once (j > i), a pair whose
discs lie in two blocks is listed on both sides, so that each block's thread writes only to
its own discs. Blocks of one disc (a GPU) make full lists: every such j != i.

A build: (1) the bounding box of the live discs and the largest radius; cells are
2 R_max + skin wide, so every candidate pair lies in neighbouring cells; (2) counting sort:
count discs per cell, exclusive prefix sum, scatter disc ids in cell order; (3) each disc scans
the 3 x 3 cells around its own. The box follows the live discs, so a disc 3 m up costs no
memory. When the box needs more cells than the capacity, cells are hashed into the capacity
(bucket = linear index mod capacity): buckets then hold discs of several cells, and each
candidate's own cell is compared, so the result is the same, only slower. A disc whose list is
full sets the overflow error; the host raises (never a silent drop).

Periodic x (compiled in with `periodic`, so that an open x pays nothing for it; L is the
run-time field `period`): the grid spans [0, L) in x with
nx = floor(L / cell) cells, each at least one cell size wide, and the cell indices wrap mod nx,
so that the 3 x 3 scan meets the discs on the other side of x = L; in y the box follows the
live discs as without it. Every pair vector is taken by the minimum image (`separation`), and
`wrap` brings a disc that left [0, L) back to the other side. With fewer than 3 cells a pair
could be met twice by the scan and a disc could touch two images of one partner: refused
(`check_period`, when discs are added).

The rebuild trigger: each build gives every disc a margin, the distance it may move before the
lists must be rebuilt (`margin2`, squared). A disc with a partner closer than the skin gets
skin/2, as in LAMMPS. A disc farther than the skin from every other disc gets half of G, a
lower bound of its gap to each of them: the exact gap to the discs in the 3 x 3 cells, and for
every disc beyond them the distance to the nearest edge of those cells less its own radius and
R_max. For a pair not listed, G_i, G_j and the skin are each at most its gap, so the two
margins together (max(skin, G_i) / 2 + max(skin, G_j) / 2) never exceed it: no pair can touch
before some disc has moved its margin. The walls cut the margin to half the gap to the nearest
unlisted wall (walls.py). A disc falling through empty space thus moves about a disc diameter
between builds instead of skin/2: the paper's run rebuilds 3.4 times less often. When such
isolated discs are few (EXACT_GAP_PAIRS), the build then searches all discs for each one's
nearest and gives it half that exact gap, if larger: a disc falling far above the pile (or
far behind the one released before it) then moves many diameters between builds.

Every loop reads its trip count from the `rebuild_requested` flag, so the same funcs run inside the
serial many-steps kernel and as guarded top-level parallel loops of the per-step kernel.
"""


import math

import taichi as ti

from .errors import ERR_NEIGHBOUR_OVERFLOW, ERR_NON_FINITE


def block_size(n, smallest, count):
    """Discs a block of the parallel lists holds, for n discs: n / count, at least `smallest`."""
    return max(smallest, (n + count - 1) // count)


# A build finds the exact gap to the nearest other disc for the discs with no partner within
# the skin when that costs at most EXACT_GAP_PAIRS distances (isolated discs x discs): in a
# deposition a few discs fall through empty space, and a margin of half their real gap instead
# of half a cell's lets them fall several times farther between builds
EXACT_GAP_PAIRS = 32_768

# Half lists (no blocks) are built in regions of consecutive discs all the same: about REGIONS
# of them, of at least REGION_MIN discs, each region's lists packed one after the other
REGION_MIN = 1024
REGIONS = 32


_block_size = ti.func(block_size)


@ti.func
def _finite(x):
    """False for NaN and for a disc that ran away (|x| >= 1e30 m)."""
    return ti.abs(x[0]) < 1e30 and ti.abs(x[1]) < 1e30


@ti.data_oriented
class NeighbourGrid:
    def __init__(self, capacity: int, max_neighbours: int, skin: float, errors, blocks=None,
                 periodic: bool = False, spread: int = 1):
        self.capacity = int(capacity)
        # None: half lists; (smallest block, most blocks): the parallel kernel's blocks, whose
        # size block_size(n) follows from n alone, so that the lists, and with them every
        # force sum, are the same on any number of threads. The lists are built a block at a
        # time (half lists: a region of REGION_MIN.. discs), each block's packed in turn.
        self.blocks = blocks is not None
        self.block_min, self.block_count = blocks if self.blocks else (REGION_MIN, REGIONS)
        self.spread = int(spread)  # iterations a block takes in the build's parallel loop (simulation.SPREAD)
        # compiled in: an open x pays nothing for the periodic code (its L is the run-time `period`)
        self.periodic = periodic
        self.max_neighbours = int(max_neighbours)
        self.cell_capacity = max(4096, 8 * self.capacity)
        self.skin = ti.field(ti.f64, shape=())
        self.skin[None] = float(skin)
        self.period = ti.field(ti.f64, shape=())  # L of the periodic x, 0: x is open
        self.errors = errors
        i32, f64 = ti.i32, ti.f64
        self.cell_xy = ti.Vector.field(2, i32, shape=self.capacity)
        self.bucket = ti.field(i32, shape=self.capacity)
        self.rank = ti.field(i32, shape=self.capacity)
        self.sorted_ids = ti.field(i32, shape=self.capacity)
        self.cell_count = ti.field(i32, shape=self.cell_capacity)
        self.cell_start = ti.field(i32, shape=self.cell_capacity + 1)
        # disc i's list: neighbours[list_start[i] .. list_start[i] + n_neighbours[i] - 1]; the
        # lists of a block follow each other from the block's first disc's first * max_neighbours
        # on (packed: a disc has a few neighbours, and room for max_neighbours each would spread
        # them over several times the memory, a cost of every step in a large bed)
        self.neighbours = ti.field(i32, shape=self.capacity * self.max_neighbours)
        self.list_start = ti.field(i32, shape=self.capacity)
        self.n_neighbours = ti.field(i32, shape=self.capacity)
        # the square of the distance disc i may move before the lists must be rebuilt (the
        # rebuild trigger of the module's docstring)
        self.margin2 = ti.field(f64, shape=self.capacity)
        self.isolated = ti.field(i32, shape=self.capacity)  # the discs with no partner within the skin
        self.n_isolated = ti.field(i32, shape=())
        # grid geometry of the last build
        self.lo = ti.Vector.field(2, f64, shape=())
        self.hi = ti.Vector.field(2, f64, shape=())
        self.r_max = ti.field(f64, shape=())
        self.cell_size = ti.field(f64, shape=())
        self.nx = ti.field(i32, shape=())
        self.n_cells = ti.field(i32, shape=())
        self.hashed = ti.field(i32, shape=())
        self.rebuild_requested = ti.field(i32, shape=())  # 1: build at the next build() call
        self.builds = ti.field(ti.i64, shape=())

    @ti.func
    def _bucket_of(self, cx, cy):
        lin = ti.cast(cx, ti.i64) + ti.cast(cy, ti.i64) * ti.cast(self.nx[None], ti.i64)
        return ti.cast(lin % ti.cast(self.n_cells[None], ti.i64), ti.i32)

    @ti.func
    def build(self, n, discs: ti.template()):
        """Rebuild the neighbour lists of discs 0..n-1 if a rebuild is requested, then clear the request."""
        m = n * self.rebuild_requested[None]
        # (1) bounding box and largest radius
        if self.rebuild_requested[None]:
            self.lo[None] = ti.Vector([1e300, 1e300])
            self.hi[None] = ti.Vector([-1e300, -1e300])
            self.r_max[None] = 0.0
        for i in range(m):
            x = discs.position(i)
            if _finite(x):
                ti.atomic_min(self.lo[None][0], x[0])
                ti.atomic_min(self.lo[None][1], x[1])
                ti.atomic_max(self.hi[None][0], x[0])
                ti.atomic_max(self.hi[None][1], x[1])
            else:  # the corrector records it; here it only must not break the grid
                self.errors.record(ERR_NON_FINITE, i, x[1])
            ti.atomic_max(self.r_max[None], discs.radius[i])
        if self.rebuild_requested[None]:
            cell = 2.0 * self.r_max[None] + self.skin[None]
            self.cell_size[None] = cell
            ext = self.hi[None] - self.lo[None]
            nx = ti.min(ext[0] / cell, 1e9) + 1.0
            if ti.static(self.periodic):  # x spans [0, L): cells of L / nx >= cell
                nx = ti.max(ti.floor(self.period[None] / cell), 1.0)
                self.lo[None][0] = 0.0
                self.hi[None][0] = self.period[None]
            ny = ti.min(ext[1] / cell, 1e9) + 1.0
            self.nx[None] = ti.cast(nx, ti.i32)
            if nx * ny > self.cell_capacity:
                self.n_cells[None] = self.cell_capacity
                self.hashed[None] = 1
            else:
                self.n_cells[None] = ti.cast(nx, ti.i32) * ti.cast(ny, ti.i32)
                self.hashed[None] = 0
            if n == 0:
                self.n_cells[None] = 1
        # (2) counting sort
        for c in range(self.n_cells[None] * self.rebuild_requested[None]):
            self.cell_count[c] = 0
        for i in range(m):
            rel = (discs.position(i) - self.lo[None]) / self.cell_size[None]
            cxy = ti.Vector([0, 0])  # a NaN or runaway disc: any cell in range, it meets no one
            if _finite(discs.position(i)):
                cxy = ti.Vector([ti.cast(ti.floor(rel[0]), ti.i32), ti.cast(ti.floor(rel[1]), ti.i32)])
                if ti.static(self.periodic):
                    cxy[0] = self.periodic_column(discs.position(i)[0])
            self.cell_xy[i] = cxy
            b = self._bucket_of(cxy[0], cxy[1])
            self.bucket[i] = b
            self.rank[i] = ti.atomic_add(self.cell_count[b], 1)
        ti.loop_config(serialize=True)
        for c in range(self.n_cells[None] * self.rebuild_requested[None]):
            if c == 0:
                self.cell_start[0] = 0
            self.cell_start[c + 1] = self.cell_start[c] + self.cell_count[c]
        for i in range(m):
            self.sorted_ids[self.cell_start[self.bucket[i]] + self.rank[i]] = i
        if ti.static(self.blocks):
            # parallel ranks come in thread order: sort each bucket by disc index, so that the
            # lists, and with them the order of every force sum, are the same on every run
            for c in range(self.n_cells[None] * self.rebuild_requested[None]):
                self._sort_bucket(self.cell_start[c], self.cell_start[c + 1])
        # (3) neighbour lists, a block at a time (one thread a block), each packed after the last
        if self.rebuild_requested[None]:
            self.n_isolated[None] = 0
        size = self.block_size(n)
        for k in range((m + size - 1) // size * self.spread):
            if k % self.spread == 0:
                first = k // self.spread * size
                for i in range(first, ti.min(first + size, m)):
                    start = first * self.max_neighbours
                    if i > first:
                        start = self.list_start[i - 1] + self.n_neighbours[i - 1]
                    self.list_start[i] = start
                    self._list_of(i, n, discs)
                    discs.x_build[i] = discs.position(i)
        # (4) the isolated discs' exact gaps, when they are few
        isolated = self.n_isolated[None] * self.rebuild_requested[None]
        if isolated > EXACT_GAP_PAIRS // ti.max(n, 1):
            isolated = 0
        for k in range(isolated):
            self._exact_margin(self.isolated[k], n, discs)
        if self.rebuild_requested[None]:
            self.builds[None] += 1
            self.rebuild_requested[None] = 0

    @ti.func
    def _sort_bucket(self, start, end):
        """Insertion sort of sorted_ids[start:end] (a bucket holds a few discs)."""
        for s in range(start + 1, end):
            v = self.sorted_ids[s]
            t = s - 1
            while t >= start and self.sorted_ids[t] > v:
                self.sorted_ids[t + 1] = self.sorted_ids[t]
                t -= 1
            self.sorted_ids[t + 1] = v

    @ti.func
    def _list_of(self, i, n, discs: ti.template()):
        xi = discs.position(i)
        first = 0  # the first disc of i's block (parallel lists)
        if ti.static(self.blocks):
            first = self.block_of(i, n) * self.block_size(n)
        ri = discs.radius[i]
        cxy = self.cell_xy[i]
        hashed = self.hashed[None]
        nx = self.nx[None]
        ny = self.n_cells[None] // ti.max(nx, 1)
        # two of the 3 x 3 cells share a bucket only in a hashed grid (or a periodic x of fewer
        # than 3 columns, which check_period refuses): there a bucket met before is skipped
        may_repeat = hashed == 1
        if ti.static(self.periodic):
            may_repeat = may_repeat or nx < 3
        count = 0
        skin = self.skin[None]
        crowded = 0  # 1: i has a partner closer than the skin (in its list or in the partner's)
        gap = self._outside_gap(xi, ri)  # else: a lower bound of i's gap to every other disc
        for k in range(9):  # not unrolled: nine copies of the scan took seconds to compile
            b = self._scan_bucket(cxy, k, nx, ny, hashed)
            if may_repeat and b >= 0:
                for q in range(k):
                    if self._scan_bucket(cxy, q, nx, ny, hashed) == b:
                        b = -1
            if b >= 0:
                for s in range(self.cell_start[b], self.cell_start[b + 1]):
                    j = self.sorted_ids[s]
                    dcx = ti.abs(self.cell_xy[j][0] - cxy[0])
                    near_x = dcx <= 1
                    if ti.static(self.periodic):
                        near_x = near_x or dcx >= nx - 1  # columns 0 and nx-1 touch
                    listed = j > i  # or j of an earlier block (parallel lists)
                    if ti.static(self.blocks):
                        listed = j > i or j < first
                    if j != i and near_x and ti.abs(self.cell_xy[j][1] - cxy[1]) <= 1:
                        d = self.separation(xi, discs.position(j))
                        rj = discs.radius[j]
                        reach = ri + rj + skin
                        d2 = d.dot(d)
                        if d2 < reach * reach:  # a pair of the lists (i's, or j's)
                            crowded = 1
                            if listed:
                                if count < self.max_neighbours:
                                    self.neighbours[self.list_start[i] + count] = j
                                    count += 1
                                else:
                                    self.errors.record(ERR_NEIGHBOUR_OVERFLOW, i, count + 1.0)
                        elif not crowded:
                            gap = ti.min(gap, ti.sqrt(d2) - ri - rj)
        self.n_neighbours[i] = count
        margin = 0.5 * skin
        if not crowded and _finite(xi):
            margin = 0.5 * ti.max(skin, gap - 1e-6 * self.cell_size[None])  # less a rounding allowance
            self.isolated[ti.atomic_add(self.n_isolated[None], 1)] = i
        self.margin2[i] = margin * margin

    @ti.func
    def _exact_margin(self, i, n, discs: ti.template()):
        """Half the gap of isolated disc i to the nearest other disc (a brute-force search), if
        that is more than the margin its cells gave: it is a lower bound of its gap to each."""
        xi, ri = discs.position(i), discs.radius[i]
        gap = 1e300
        for j in range(n):
            if j != i and _finite(discs.position(j)):
                d = self.separation(xi, discs.position(j))
                gap = ti.min(gap, ti.sqrt(d.dot(d)) - ri - discs.radius[j])
        margin = 0.5 * (gap - 1e-6 * self.cell_size[None])  # less a rounding allowance
        if margin > 0.0 and margin * margin > self.margin2[i]:
            self.margin2[i] = margin * margin

    @ti.func
    def _scan_bucket(self, cxy, k, nx, ny, hashed):
        """The bucket of the k-th (0..8) of the 3 x 3 cells around cell cxy, -1 outside the grid."""
        cx = cxy[0] + (k % 3) - 1
        cy = cxy[1] + (k // 3) - 1
        if ti.static(self.periodic):  # columns wrap; with nx < 3 two of the three are one
            cx = (cx + nx) % nx
        b = -1
        if hashed == 1 or (cx >= 0 and cy >= 0 and cx < nx and cy < ny):
            b = self._bucket_of(cx, cy)
        return b

    @ti.func
    def _outside_gap(self, x, r):
        """A lower bound of the gap between a disc of radius r at x and every disc outside the
        3 x 3 cells around x's cell: their centres lie beyond the nearest edge of those cells."""
        cell = self.cell_size[None]
        rel = (x - self.lo[None]) / cell
        width_x = cell
        if ti.static(self.periodic):  # the columns are L / nx wide
            width_x = self.period[None] / self.nx[None]
            rel[0] = self.wrapped_x(x[0]) / width_x
        frac = rel - ti.floor(rel)
        edge_x = (1.0 + ti.min(frac[0], 1.0 - frac[0])) * width_x
        edge_y = (1.0 + ti.min(frac[1], 1.0 - frac[1])) * cell
        return ti.min(edge_x, edge_y) - r - self.r_max[None]

    @ti.func
    def periodic_column(self, x):
        """The column of a disc at x, in [0, nx): the column of its image in [0, L)."""
        nx = self.nx[None]
        c = ti.cast(ti.floor(self.wrapped_x(x) / (self.period[None] / nx)), ti.i32)
        return ti.min(ti.max(c, 0), nx - 1)  # x / (L / nx) may round up to nx just below L

    @ti.func
    def separation(self, x_a, x_b):
        """x_a - x_b, with the minimum image in x when x is periodic."""
        d = x_a - x_b
        if ti.static(self.periodic):
            d[0] -= self.period[None] * ti.round(d[0] / self.period[None])
        return d

    @ti.func
    def wrapped_x(self, x):
        """The image of x in [0, L) (x itself when x is open, or for a NaN or runaway disc)."""
        y = x
        if ti.static(self.periodic):
            y = self._image(x)
        return y

    @ti.func
    def _image(self, x):
        L = self.period[None]
        y = x
        if (x < 0.0 or x >= L) and ti.abs(x) < 1e30:
            y = x - L * ti.floor(x / L)  # exact for L <= x < 2 L, the disc that just left
            if y >= L or y < 0.0:  # x a hair below 0, or below a multiple of L: rounding
                y = 0.0
        return y

    @ti.func
    def wrap(self, i, discs: ti.template()):
        """Bring disc i back into [0, L) in x, moving x_build with it so that the rebuild
        trigger (the distance moved since the last build) does not see the jump."""
        if ti.static(self.periodic):
            x = discs.gear[i][0, 0]
            if x < 0.0 or x >= self.period[None]:
                y = self._image(x)
                discs.gear[i][0, 0] = y
                discs.x_build[i][0] += y - x

    def check_period(self, r_max: float) -> None:
        """Refuse a periodic x too short for discs of radius up to r_max: it needs at least
        3 cells of 2 r_max + skin, else a pair would be met twice and a disc could touch two
        images of one partner (or itself)."""
        L, cell = float(self.period[None]), 2.0 * r_max + float(self.skin[None])
        if L > 0.0 and math.floor(L / cell) < 3:  # the build's nx, in the same f64 operations
            raise ValueError(
                f"domain.periodic_x = {L:g} m is too short for a disc of radius {r_max:g} m: the "
                f"periodic x needs at least 3 neighbour cells of 2 R_max + skin = {cell:g} m, so "
                f"periodic_x >= {3.0 * cell:g} m (or smaller discs)")

    @ti.func
    def block_size(self, n):
        return _block_size(n, self.block_min, self.block_count)

    def block_size_for(self, n: int) -> int:
        """Discs a block of the parallel lists holds when there are n discs (tests, diagnostics)."""
        return block_size(n, self.block_min, self.block_count)

    @ti.func
    def block_of(self, i, n):
        return i // self.block_size(n)

    @ti.func
    def count(self, i):
        """How many discs are in i's list (j > i; with blocks also j of other blocks)."""
        return self.n_neighbours[i]

    @ti.func
    def neighbour(self, i, q):
        return self.neighbours[self.list_start[i] + q]

    def lists(self, n: int) -> list:
        """Each of discs 0..n-1's list as a numpy array, in list order (tests, diagnostics)."""
        nb = self.neighbours.to_numpy()
        start = self.list_start.to_numpy()[:n]
        cnt = self.n_neighbours.to_numpy()[:n]
        return [nb[start[i]:start[i] + cnt[i]] for i in range(n)]

    def pairs(self, n: int):
        """The (i, j) pairs, i < j, of the current lists, as a numpy array (tests, diagnostics)."""
        import numpy as np

        rows = [(i, int(j)) for i, row in enumerate(self.lists(n)) for j in row if j > i]
        return np.array(rows, dtype=np.int64).reshape(-1, 2)
