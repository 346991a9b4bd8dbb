"""Containers built from wall segments: a box, a silo, an incline (smooth or rough) and a
drum. The shapes themselves are in geometry.py; here are their keys, their checks and the walls
and glued discs they make."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import geometry
from .boundaries import Domain, Wall
from .checks import (MAX_DISTANCE, MAX_WALLS, boolean, coordinate, fail, finite, in_range, integer, one_of,
                     point, positive, time_or_inf)
from .deposition import Deposition
from .materials import FloorMaterial, Material, check_material

CONTAINER_KINDS = ("none", "box", "silo", "incline", "drum")
# The drum polygon's number of sides, at least and at most.
DRUM_SIDES = (6, MAX_WALLS)


@dataclass(frozen=True)
class Container:
    """A container built from wall segments (taichi_pile/geometry.py), all of `material`
    (every unset key follows cfg.material), added after cfg.walls.

    kind = "none" (the default): nothing.
    "box": a floor of `width` (1.0 m) at height `bottom` (0.0: on the floor y = 0; then the
    floor is the box's bottom and no floor segment is added, unless domain.floor is off),
    centred at `x` (unset: the drop point's x), two side walls of `height` (1.0 m) up from
    its ends and, with `lid` = true (false), a lid joining their tops; a box with a lid must
    hold the drop point.
    "silo": a box whose floor has an orifice of width `orifice` (0.1 m, narrower than the box)
    centred at x, closed by a gate wall until `open_at` (inf: closed for good; 0: open from the
    start, no gate); with the floor on, its `bottom` must lie above the floor y = 0.
    "incline": one segment of `length` (2.0 m) at `angle` (30 deg, counter-clockwise from +x:
    > 0 rises to the right; in (-90, 90)), centred at x, its lower end at height `bottom`; with
    `rough` = true (false), a bed of touching glued discs of diameter `rough_diameter` (0.03 m)
    on its upper side, each touching the line (cfg.glued_discs).
    "drum": a regular polygon of `segments` (72) sides with its vertices on the circle of
    `radius` (0.5 m) about `centre` (unset: the drop point), turning at `omega` (0.0 rad/s,
    counter-clockwise); every side has centre = the drum's centre and that omega. The sides
    lie at radius cos(pi / segments) from the centre (the wall is never outside the circle
    and at most radius (1 - cos(pi / segments)) inside it: 9.5e-4 radius for 72 sides); that
    inner radius must exceed the largest disc radius, the discs are released inside the drum
    (the drop point, the largest radius and the jitter within the inner radius), and with the
    floor on the drum must not reach below y = 0.
    """

    kind: str = "none"
    x: float | None = None
    bottom: float = 0.0
    width: float = 1.0
    height: float = 1.0
    lid: bool = False
    orifice: float = 0.1
    open_at: float = math.inf
    angle: float = 30.0
    length: float = 2.0
    rough: bool = False
    rough_diameter: float = 0.03
    radius: float = 0.5
    centre: tuple[float, float] | None = None
    segments: int = 72
    omega: float = 0.0
    material: FloorMaterial = field(default_factory=FloorMaterial)

    def validate(self, material: Material, rotation: bool, deposition: Deposition, domain: Domain,
                 prefix: str = "container") -> None:
        one_of(f"{prefix}.kind", self.kind, CONTAINER_KINDS)
        if self.x is not None:
            coordinate(f"{prefix}.x", self.x)
        coordinate(f"{prefix}.bottom", self.bottom)
        for name in ("width", "height", "orifice", "length", "rough_diameter", "radius"):
            positive(f"{prefix}.{name}", getattr(self, name), maximum=2 * MAX_DISTANCE)
        boolean(f"{prefix}.lid", self.lid)
        boolean(f"{prefix}.rough", self.rough)
        time_or_inf(f"{prefix}.open_at", self.open_at, "a gate that stays", zero_allowed=True)
        in_range(f"{prefix}.angle", self.angle, -90, 90, "degrees")
        if self.centre is not None:
            point(f"{prefix}.centre", self.centre)
        integer(f"{prefix}.segments", self.segments, DRUM_SIDES[0], DRUM_SIDES[1])
        finite(f"{prefix}.omega", self.omega)
        if not isinstance(self.material, FloorMaterial):
            fail(f"{prefix}.material", f"must be a table of keys, got {self.material!r}")
        check_material(f"{prefix}.material", self.material.resolve(material), rotation)
        self._check_shape(deposition, domain, prefix)

    def _check_shape(self, dep: Deposition, domain: Domain, prefix: str) -> None:
        r, (x0, y0) = dep.diameters.largest / 2, dep.drop_point
        if self.kind in ("box", "silo", "incline") and domain.floor and self.bottom < 0:
            fail(f"{prefix}.bottom", f"must be >= 0 with the floor y = 0 on (domain.floor), got {self.bottom}")
        if self.kind in ("box", "silo") and self.width <= 2 * r:
            fail(f"{prefix}.width", f"must exceed the largest disc diameter {2 * r:g} m, got {self.width}")
        if self.kind == "silo":
            if self.orifice >= self.width:
                fail(f"{prefix}.orifice", f"must be narrower than the box (container.width = "
                      f"{self.width:g} m), got {self.orifice:g}")
            if domain.floor and self.bottom <= 0:
                fail(f"{prefix}.bottom", "a silo's floor must lie above the floor y = 0 (its orifice "
                      f"opens onto it), or turn domain.floor off; got {self.bottom}")
        if self.kind in ("box", "silo") and self.lid:
            x = self.centre_x(dep.drop_point)
            inside = (abs(x0 - x) + r + dep.jitter < self.width / 2
                      and self.bottom + r < y0 < self.bottom + self.height - r)
            if not inside:
                fail("deposition.drop_point", f"{dep.drop_point} must lie inside the {self.kind} with a lid "
                      f"(x in {x:g} +- {self.width / 2:g}, y in [{self.bottom:g}, {self.bottom + self.height:g}], "
                      f"less the largest radius {r:g} and the jitter)")
        if self.kind == "drum":
            inner = geometry.drum_inner_radius(self.radius, self.segments)
            if inner <= r:
                fail(f"{prefix}.radius", f"the drum's inner radius radius cos(pi / segments) = {inner:g} m "
                      f"must exceed the largest disc radius {r:g} m, got radius {self.radius}")
            cx, cy = self.drum_centre(dep.drop_point)
            if domain.floor and cy - self.radius < 0:
                fail(f"{prefix}.radius", f"the drum (centre y = {cy:g} m, radius {self.radius:g} m) reaches "
                      "below the floor y = 0: raise container.centre or turn domain.floor off")
            if math.hypot(x0 - cx, y0 - cy) + r + dep.jitter >= inner:
                fail("deposition.drop_point", f"{dep.drop_point}: the discs must be released inside the drum "
                      f"(centre {(cx, cy)}, inner radius {inner:g} m, less the largest radius {r:g} and the jitter)")

    # ---- the shapes ----------------------------------------------------------------------
    def centre_x(self, drop_point: tuple[float, float]) -> float:
        return float(drop_point[0]) if self.x is None else self.x

    def drum_centre(self, drop_point: tuple[float, float]) -> tuple[float, float]:
        return tuple(map(float, drop_point)) if self.centre is None else self.centre

    def incline_segment(self, drop_point: tuple[float, float]) -> geometry.Segment:
        return geometry.incline(self.centre_x(drop_point), self.bottom, self.length, self.angle)

    def wall_list(self, drop_point: tuple[float, float], floor: bool) -> tuple[Wall, ...]:
        """The container's walls, of its material, for a run whose drop point and floor these are."""
        x = self.centre_x(drop_point)
        walls = []
        if self.kind == "box":
            walls = [Wall(a, b, self.material) for a, b in geometry.box(
                x, self.bottom, self.width, self.height, self.lid, floor=not (floor and self.bottom == 0))]
        elif self.kind == "silo":
            segments, (a, b) = geometry.silo(x, self.bottom, self.width, self.height, self.orifice, self.lid)
            walls = [Wall(p, q, self.material) for p, q in segments]
            if self.open_at > 0:
                walls.append(Wall(a, b, self.material, remove_at=float(self.open_at)))
        elif self.kind == "incline":
            a, b = self.incline_segment(drop_point)
            walls = [Wall(a, b, self.material)]
        elif self.kind == "drum":
            c = self.drum_centre(drop_point)
            walls = [Wall(a, b, self.material, centre=c, omega=self.omega)
                     for a, b in geometry.drum(c, self.radius, self.segments)]
        return tuple(walls)

    def glued_count(self, drop_point: tuple[float, float]) -> int:
        """How many glued discs `glued` makes, without making them."""
        if self.kind == "incline" and self.rough:
            (ax, ay), (bx, by) = self.incline_segment(drop_point)
            return int(math.hypot(bx - ax, by - ay) / self.rough_diameter + 1e-9)
        return 0

    def glued(self, drop_point: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
        """The rough bed's discs: positions (G, 2), radii (G,); G = 0 unless a rough incline."""
        if self.kind == "incline" and self.rough:
            return geometry.rough_bed(self.incline_segment(drop_point), self.rough_diameter)
        return np.zeros((0, 2)), np.zeros(0)

