"""Containers built from line segments: numbers in, segments and arrays out (pure Python).

A segment is ((a_x, a_y), (b_x, b_y)) in metres. The shapes here know no configuration: the
configuration (config/containers.py) turns them into walls with a material and a motion.

- box: a floor from (x - w/2, y0) to (x + w/2, y0), two side walls of height h up from its
  ends, and optionally a lid joining their tops; the segments form one chain, left top ->
  left bottom -> right bottom -> right top (-> left top with the lid).
- silo: a box whose floor has an orifice of width o centred at x; the floor is two segments,
  and a gate (the orifice's own segment) closes it until the configuration removes it.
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
