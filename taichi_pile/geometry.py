"""Containers built from line segments: numbers in, segments and arrays out (pure Python).

A segment is ((a_x, a_y), (b_x, b_y)) in metres. The shapes here know no configuration: the
configuration (config/containers.py) turns them into walls with a material and a motion.

- box: a floor from (x - w/2, y0) to (x + w/2, y0), two side walls of height h up from its
  ends, and optionally a lid joining their tops; the segments form one chain, left top ->
  left bottom -> right bottom -> right top (-> left top with the lid).
- silo: a box whose floor has an orifice of width o centred at x; the floor is two segments,
  and a gate (the orifice's own segment) closes it until the configuration removes it.
- hopper: two side walls of height h down to a funnel, two walls inclined at theta (deg from
  horizontal) down to an outlet of width o centred at x, and a channel of two vertical walls of
  length c below the outlet, its lower end at height y0; a gate (the outlet's own segment)
  closes the outlet until the configuration removes it. The funnel is (w - o) tan(theta) / 2
  high. Inside it, above the gate, is the region random_placement fills.
- incline: one segment of length L at angle theta (deg, counter-clockwise from +x: theta > 0
  rises to the right), centred at x, its lower end at height y0; optionally a rough bed of
  touching glued discs of diameter d lying on its upper side, each touching the line.
- drum: a regular polygon of n sides whose vertices lie on the circle of radius R (inscribed):
  its sides lie at R cos(pi / n) from the centre, so the wall deviates from the circle by at
  most R (1 - cos(pi / n)) inwards (9.5e-4 R for n = 72) and never outwards.
"""

from __future__ import annotations

import math

import numpy as np

Point = tuple[float, float]
Segment = tuple[Point, Point]


def box(x: float, y0: float, width: float, height: float, lid: bool = False,
        floor: bool = True) -> list[Segment]:
    """The walls of a box (see the module's docstring); floor = False leaves out its floor
    (when the domain's floor y = 0 is the box's bottom)."""
    left, right, top = x - width / 2, x + width / 2, y0 + height
    segments = [((left, top), (left, y0))]
    if floor:
        segments.append(((left, y0), (right, y0)))
    segments.append(((right, y0), (right, top)))
    if lid:
        segments.append(((right, top), (left, top)))
    return segments


def silo(x: float, y0: float, width: float, height: float, orifice: float,
         lid: bool = False) -> tuple[list[Segment], Segment]:
    """The walls of a silo and its gate: (walls, gate). The walls run as a box's chain with the
    floor split at the orifice [x - o/2, x + o/2]; the gate spans the orifice."""
    left, right, top = x - width / 2, x + width / 2, y0 + height
    o_left, o_right = x - orifice / 2, x + orifice / 2
    segments = [((left, top), (left, y0)), ((left, y0), (o_left, y0)),
                ((o_right, y0), (right, y0)), ((right, y0), (right, top))]
    if lid:
        segments.append(((right, top), (left, top)))
    return segments, ((o_left, y0), (o_right, y0))


def hopper(x: float, y0: float, width: float, height: float, orifice: float, angle_deg: float,
           channel: float) -> tuple[list[Segment], Segment]:
    """The walls of a hopper and its gate: (walls, gate). Each side is one chain, from the top
    of its side wall down the funnel to the outlet's edge and down the channel (no channel
    segment when channel = 0); the gate spans the outlet [x - o/2, x + o/2] at the funnel's foot."""
    outlet = y0 + channel
    shoulder = outlet + hopper_funnel_height(width, orifice, angle_deg)
    top = shoulder + height
    segments = []
    for side in (-1, 1):  # the left chain, then the right one
        chain = [(x + side * width / 2, top), (x + side * width / 2, shoulder), (x + side * orifice / 2, outlet)]
        if channel > 0:
            chain.append((x + side * orifice / 2, y0))
        segments += list(zip(chain, chain[1:]))
    return segments, ((x - orifice / 2, outlet), (x + orifice / 2, outlet))


def hopper_funnel_height(width: float, orifice: float, angle_deg: float) -> float:
    """The height of a funnel from an outlet of width o up to width w, its walls at angle theta
    from horizontal: (w - o) tan(theta) / 2."""
    return (width - orifice) * math.tan(math.radians(angle_deg)) / 2


def incline_direction(angle_deg: float) -> Point:
    """The unit vector along an incline of this angle, pointing up the slope for angle > 0."""
    theta = math.radians(angle_deg)
    return (math.cos(theta), math.sin(theta))


def incline(x: float, y0: float, length: float, angle_deg: float) -> Segment:
    """The incline's segment, from its left end to its right end, the lower end at height y0."""
    ux, uy = incline_direction(angle_deg)
    ax = x - length * ux / 2
    ay = y0 + max(0.0, -length * uy)
    return ((ax, ay), (ax + length * ux, ay + length * uy))


def rough_bed(segment: Segment, diameter: float) -> tuple[np.ndarray, np.ndarray]:
    """Glued discs of one diameter along a segment: positions (G, 2), radii (G,).

    As many touching discs as fit in the segment's length, centred on it, each touching the
    line from its left side (seen from a to b: the upper side of an incline drawn left to
    right), at distance d/2 from it.
    """
    (ax, ay), (bx, by) = segment
    length = math.hypot(bx - ax, by - ay)
    count = int(length / diameter + 1e-9)
    ux, uy = (bx - ax) / length, (by - ay) / length
    nx, ny = -uy, ux
    r = diameter / 2
    start = (length - count * diameter) / 2 + r
    s = start + diameter * np.arange(count)
    positions = np.stack([ax + s * ux + r * nx, ay + s * uy + r * ny], axis=1).reshape(count, 2)
    return positions, np.full(count, r)


def drum(centre: Point, radius: float, sides: int) -> list[Segment]:
    """A regular polygon of `sides` sides, vertices on the circle (counter-clockwise from angle 0)."""
    cx, cy = centre
    vertices = [(cx + radius * math.cos(2 * math.pi * k / sides),
                 cy + radius * math.sin(2 * math.pi * k / sides)) for k in range(sides)]
    return [(vertices[k], vertices[(k + 1) % sides]) for k in range(sides)]


def drum_inner_radius(radius: float, sides: int) -> float:
    """The distance from the centre to the polygon's sides, R cos(pi / n): the radius of the
    largest circle inside the drum."""
    return radius * math.cos(math.pi / sides)


def distance_to_segment(p: Point, segment: Segment) -> float:
    """The distance from a point to the closest point of a segment (end caps included)."""
    (ax, ay), (bx, by) = segment
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0 else min(1.0, max(0.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / length2))
    return math.hypot(p[0] - ax - t * dx, p[1] - ay - t * dy)


def wall_x_reach(a: Point, b: Point, velocity: Point, centre: Point, omega: float,
                 duration: float) -> tuple[float, float]:
    """The x range a moving wall segment from a to b sweeps over `duration` seconds (inf: for
    ever): a turning one the circle of its farther end about `centre`, a translating one its
    ends' x, each carried along by velocity_x * duration."""
    if omega:
        reach = max(math.dist(a, centre), math.dist(b, centre))
        lo, hi = centre[0] - reach, centre[0] + reach
    else:
        lo, hi = min(a[0], b[0]), max(a[0], b[0])
    drift = velocity[0] * duration if velocity[0] else 0.0
    return lo + min(drift, 0.0), hi + max(drift, 0.0)


# The densest random sequential placement of equal discs in the plane covers this fraction of it
# (the 2D jamming limit of random sequential adsorption); no random placement of discs goes further.
RSA_LIMIT = 0.547


def polygon_area(vertices: np.ndarray) -> float:
    """The area of a simple polygon (the shoelace formula)."""
    x, y = np.asarray(vertices, float).T
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def random_placement(vertices: np.ndarray, radii: np.ndarray, rng: np.random.Generator,
                     tries: int = 2000, chunk: int = 256) -> tuple[np.ndarray, int]:
    """Discs of these radii at random places inside a convex polygon (vertices counter-clockwise),
    no two overlapping and each wholly inside: random sequential placement, the largest discs
    first. In each round the next `chunk` discs still without a place (in that order) draw one
    uniform candidate each; a candidate is taken when it lies inside, clear of the discs placed
    and of the candidates taken before it in the round. A disc that has drawn `tries` candidates
    in vain ends the placement. Returns (positions (N, 2), placed): the discs without a place
    are NaN (all have one when placed = N). A cell grid of side twice the largest radius keeps
    each test to the 3 x 3 cells about a candidate, so N discs take O(N) work."""
    vertices = np.asarray(vertices, float)
    radii = np.asarray(radii, float)
    n = len(radii)
    positions = np.full((n, 2), np.nan)
    if n == 0:
        return positions, 0
    edge = np.roll(vertices, -1, axis=0) - vertices
    inward = np.stack([-edge[:, 1], edge[:, 0]], axis=1) / np.hypot(*edge.T)[:, None]
    offset = np.einsum("ij,ij->i", inward, vertices)  # inside by r: inward . p - offset >= r
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    cell = 2 * radii.max()
    shape = tuple(np.ceil((hi - lo) / cell).astype(int) + 3)  # a ring of empty cells around it
    # the most centres one cell can hold, pairwise at least the smallest diameter apart: the
    # densest packing (0.9069) of discs of that diameter in the cell grown by it
    d_min = 2 * radii.min()
    slots = int(math.ceil(1.16 * (cell / d_min + 1) ** 2)) + 1
    members = np.full(shape + (slots,), -1, dtype=np.int64)
    counts = np.zeros(shape, dtype=np.int64)
    around = np.array([(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)])
    pending = np.argsort(-radii, kind="stable")  # the discs without a place, largest first
    drawn = np.zeros(n, dtype=np.int64)
    while len(pending):
        k = pending[:chunk]
        r = radii[k]
        drawn[k] += 1
        p = rng.uniform(lo, hi, size=(len(k), 2))
        ok = np.all(p @ inward.T - offset >= r[:, None], axis=1)
        c = ((p - lo) / cell).astype(int) + 1
        c = np.clip(c, 0, np.array(shape) - 1)  # (a candidate outside is refused by ok already)
        near = members[c[:, None, 0] + around[:, 0], c[:, None, 1] + around[:, 1]].reshape(len(k), -1)
        other = np.maximum(near, 0)
        gap = np.hypot(*(p[:, None, :] - positions[other]).transpose(2, 0, 1))
        ok &= np.all((near < 0) | (gap > r[:, None] + radii[other]), axis=1)
        # among the round's candidates, each gives way to a clear one before it that it overlaps
        apart = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1)) > r[:, None] + r[None, :]
        earlier = np.tri(len(k), k=-1, dtype=bool) & ok[None, :]
        ok &= ~np.any(earlier & ~apart, axis=1)
        taken = k[ok]
        positions[taken] = p[ok]
        cells = c[ok]
        flat = np.ravel_multi_index((cells[:, 0], cells[:, 1]), shape)
        by_cell = np.argsort(flat, kind="stable")
        first = np.searchsorted(flat[by_cell], flat[by_cell])
        rank = np.empty(len(flat), dtype=np.int64)
        rank[by_cell] = np.arange(len(flat)) - first
        members[cells[:, 0], cells[:, 1], counts[cells[:, 0], cells[:, 1]] + rank] = taken
        np.add.at(counts, (cells[:, 0], cells[:, 1]), 1)
        pending = np.concatenate([k[~ok], pending[chunk:]])
        if len(pending) and drawn[pending[:chunk]].max() >= tries:
            break
    return positions, n - len(pending)
