"""Walls: line segments with a material and a rigid motion, and each disc's list of the walls
near it (docs/boundaries.md).

A wall added at time t0 with end points a0, b0 moves rigidly: its reference point
c(t) = centre + velocity (t - t0), and every point p0 of it is at
c(t) + R(omega (t - t0)) (p0 - centre), R the counter-clockwise rotation. Its velocity at a
point x is velocity + omega e_z x (x - c(t)). It is present while t < remove_at.

A disc meets a wall at the closest point of the segment to its centre (end caps included),
like the floor: the wall has infinite mass, its own material, and the contact's history
record is keyed by partner = -2 - w (the floor is -1, discs 0 and up).

Wall lists are Verlet lists like the discs' neighbour lists: built with the neighbour lists
(every wall whose segment is closer than the disc's radius plus the skin), and a rebuild is
requested when a wall's end point has moved skin/2 since the last build, so that together with
the discs' own skin/2 no wall that is not listed can reach a disc before the next build.
"""


import math

import numpy as np
import taichi as ti

from ..config import MAX_WALLS
from .errors import ERR_WALL_OVERFLOW

# The most walls a world holds (config.MAX_WALLS: a drum of a few hundred segments fits, and
# the configuration refuses more), and the most walls near one disc at a time (a disc in a
# polygon's corner meets two or three).
WALL_SLOTS = 8


def partner_of(w: int) -> int:
    """The contact-history key of wall w."""
    return -2 - w


@ti.func
def closest_point(a, b, x):
    """The point of segment ab closest to x."""
    ab = b - a
    s = ti.min(ti.max((x - a).dot(ab) / ab.dot(ab), 0.0), 1.0)
    return a + s * ab


@ti.data_oriented
class WallSet:
    compiled_in = True  # the stepping kernels handed this set compile the walls' code in

    def __init__(self, disc_capacity: int, errors):
        f64, i32 = ti.f64, ti.i32
        v2 = lambda: ti.Vector.field(2, f64, shape=MAX_WALLS)  # noqa: E731
        # the motion, as given
        self.a0, self.b0, self.velocity, self.centre = v2(), v2(), v2(), v2()
        self.omega = ti.field(f64, shape=MAX_WALLS)
        self.t0 = ti.field(f64, shape=MAX_WALLS)
        self.remove_at = ti.field(f64, shape=MAX_WALLS)
        self.material = ti.field(i32, shape=MAX_WALLS)  # index into the Materials table
        # where each wall is at the time of the last force evaluation, and at the last build
        self.a, self.b, self.c = v2(), v2(), v2()
        self.active = ti.field(i32, shape=MAX_WALLS)
        self.a_build, self.b_build = v2(), v2()
        self.n = ti.field(i32, shape=())  # the kernels' copy of count
        self.count = 0
        self.errors = errors
        self.near = ti.field(i32)  # near[i, k]: the k-th wall in disc i's list
        ti.root.dense(ti.ij, (int(disc_capacity), WALL_SLOTS)).place(self.near)
        self.n_near = ti.field(i32, shape=int(disc_capacity))

    # ---- host side ---------------------------------------------------------------------------
    def add(self, a, b, material: int, velocity, centre, omega: float, remove_at: float, t0: float) -> int:
        if self.count >= MAX_WALLS:
            raise ValueError(f"walls: a world holds at most {MAX_WALLS} wall segments")
        w = self.count
        self.a0[w], self.b0[w] = a, b
        self.velocity[w], self.centre[w] = velocity, centre
        self.omega[w], self.t0[w], self.remove_at[w] = omega, t0, remove_at
        self.material[w] = material
        self.count = w + 1
        self.n[None] = self.count
        self._kernel_place(w, t0)
        return w

    def clear(self) -> None:
        self.count = 0
        self.n[None] = 0

    def segments(self) -> np.ndarray:
        """(W, 4): each wall's end points now, (a_x, a_y, b_x, b_y)."""
        w = self.count
        if w == 0:  # no read-back (a launch each) for a world without walls
            return np.zeros((0, 4))
        return np.concatenate([self.a.to_numpy()[:w], self.b.to_numpy()[:w]], axis=1)

    def present(self) -> np.ndarray:
        if self.count == 0:
            return np.zeros(0, dtype=bool)
        return self.active.to_numpy()[: self.count].astype(bool)

    @ti.kernel
    def _kernel_place(self, w: ti.i32, t: ti.f64):
        self._place(w, t)
        self.a_build[w], self.b_build[w] = self.a[w], self.b[w]

    # ---- kernels -----------------------------------------------------------------------------
    @ti.func
    def _place(self, w, t):
        """Put wall w where it is at time t."""
        s = t - self.t0[w]
        c = self.centre[w] + self.velocity[w] * s
        if self.omega[w] == 0.0:  # exactly where it was given, plus the translation
            shift = self.velocity[w] * s
            self.a[w] = self.a0[w] + shift
            self.b[w] = self.b0[w] + shift
        else:
            cs, sn = ti.cos(self.omega[w] * s), ti.sin(self.omega[w] * s)
            rot = ti.Matrix([[cs, -sn], [sn, cs]])
            self.a[w] = c + rot @ (self.a0[w] - self.centre[w])
            self.b[w] = c + rot @ (self.b0[w] - self.centre[w])
        self.c[w] = c
        self.active[w] = 1 if t < self.remove_at[w] else 0

    @ti.func
    def move(self, t, half_skin2, rebuild_requested: ti.template()):
        """Every wall to time t; request a rebuild if one moved skin/2 since the last build."""
        ti.loop_config(serialize=True)  # a few walls: not worth a parallel loop's start-up
        for w in range(self.n[None]):
            self._place(w, t)
            da, db = self.a[w] - self.a_build[w], self.b[w] - self.b_build[w]
            if ti.max(da.dot(da), db.dot(db)) > half_skin2:
                rebuild_requested[None] = 1

    @ti.func
    def velocity_at(self, w, x):
        r = x - self.c[w]
        return self.velocity[w] + self.omega[w] * ti.Vector([-r[1], r[0]])

    @ti.func
    def build(self, n, requested, discs: ti.template(), skin, margin2: ti.template()):
        """The wall lists of discs 0..n-1 (when a rebuild is requested and there are walls),
        after the neighbour grid's build: each disc's margin (`margin2`, the square of the
        distance it may move before the next build) is cut to half its gap to the nearest wall
        not listed, and never below skin/2 (a wall itself moves up to skin/2 between builds)."""
        nw = self.n[None]
        m = n * requested * ti.cast(nw > 0, ti.i32)
        for w in range(nw * requested):
            self.a_build[w], self.b_build[w] = self.a[w], self.b[w]
        for i in range(m):
            x = discs.position(i)
            reach = discs.radius[i] + skin
            count = 0
            gap = 1e300
            for w in range(nw):
                if self.active[w]:
                    d = x - closest_point(self.a[w], self.b[w], x)
                    d2 = d.dot(d)
                    if d2 < reach * reach:
                        if count < WALL_SLOTS:
                            self.near[i, count] = w
                            count += 1
                        else:
                            self.errors.record(ERR_WALL_OVERFLOW, i, count + 1.0)
                    else:
                        gap = ti.min(gap, ti.sqrt(d2) - discs.radius[i])
            self.n_near[i] = count
            margin = 0.5 * ti.max(skin, gap * (1.0 - 1e-9))  # less a rounding allowance
            margin2[i] = ti.min(margin2[i], margin * margin)

    @ti.func
    def contact(self, w, x, r):
        """(overlap, unit normal from the wall to the disc centre, the closest point) of a
        disc of radius r at x with wall w; overlap <= 0 when apart or the wall is gone."""
        p = closest_point(self.a[w], self.b[w], x)
        d = x - p
        dist2 = d.dot(d)
        overlap = -1.0
        n = ti.Vector([0.0, 1.0])
        if self.active[w] and dist2 < r * r:
            dist = ti.sqrt(dist2)
            if dist > 0.0:
                n = d / dist
            else:  # the centre on the segment: the segment's left normal
                ab = self.b[w] - self.a[w]
                n = ti.Vector([-ab[1], ab[0]]) / ab.norm()
            overlap = r - dist
        return overlap, n, p


@ti.data_oriented
class NoWalls:
    """What the stepping kernels get in place of a world's WallSet while it has no wall: the
    walls' code is then not compiled at all (a few seconds of every first run without walls).
    Adding a wall switches them to the WallSet, compiled then, once."""

    compiled_in = False

    @ti.func
    def move(self, t, half_skin2, rebuild_requested: ti.template()):
        pass

    @ti.func
    def build(self, n, requested, discs: ti.template(), skin, margin2: ti.template()):
        pass


NO_WALLS = NoWalls()


def check_segment(a, b, key: str = "wall") -> tuple[tuple[float, float], tuple[float, float]]:
    """a, b as float pairs; a ValueError naming `key` for a non-finite or zero-length segment."""
    try:
        a = (float(a[0]), float(a[1]))
        b = (float(b[0]), float(b[1]))
    except (TypeError, ValueError, IndexError):
        raise ValueError(f"{key}: end points must be pairs of numbers (x, y), got {a!r}, {b!r}") from None
    if not all(math.isfinite(v) for v in a + b):
        raise ValueError(f"{key}: end points must be finite, got {a}, {b}")
    if a == b:
        raise ValueError(f"{key}: a segment needs two distinct end points, got a = b = {a}")
    return a, b
