"""Containers built from wall segments: a box, a silo, a hopper, an incline (smooth or rough)
and a drum. The shapes themselves are in geometry.py; here are their keys, their checks and the walls
and glued discs they make."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import geometry
from .boundaries import Domain, Wall
from .checks import (MAX_DISTANCE, MAX_WALLS, boolean, coordinate, fail, finite, in_range, integer,
                     non_negative, one_of, point, positive, time_or_inf)
from .deposition import Deposition
from .materials import FloorMaterial, Material, check_material

CONTAINER_KINDS = ("none", "box", "silo", "hopper", "incline", "drum")
# The keys whose default depends on the kind (unset, None, they take these): the hopper's suit
# discs of 7-9 mm (Zuriguel et al.'s photoelastic pile: 6.9 and 8.9 mm discs discharged from a
# hopper onto a flat base), the others' the 3 cm discs of the paper.
KIND_DEFAULTS = {"bottom": 0.0, "width": 1.0, "orifice": 0.1, "angle": 30.0, "open_at": math.inf}
HOPPER_DEFAULTS = {"bottom": 0.4, "width": 0.5, "orifice": 0.05, "angle": 60.0, "open_at": 0.5}
# The hopper's funnel walls, in degrees from horizontal, at least and at most: flatter is a
# silo's floor, steeper a channel as wide as the top.
HOPPER_ANGLES = (10.0, 85.0)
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
    "hopper": from the top down, two vertical side walls of `height` (1.0 m) a `width` (0.5 m)
    apart, centred at x; two funnel walls inclined at `angle` (60 deg from horizontal, in
    [10, 85]) down to an outlet of width `orifice` (0.05 m: narrower than width, wider than the
    largest disc); below it a channel of two vertical walls `channel` (0.03 m; 0: none) long,
    whose lower end is at height `bottom` (0.4 m; with the floor on it must lie above y = 0, and
    the discs leaving the channel form a free pile on the floor below: the flat base). A gate
    wall spans the outlet until `open_at` (0.5 s; inf: closed for good; 0: no gate). The
    funnel is (width - orifice) tan(angle) / 2 high (0.39 m by default), the top of the side
    walls at bottom + channel + that + height. No lid.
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
    (the drop point, the largest radius and the jitter within the inner radius, unless
    deposition.release = "fill"), and with the floor on the drum must not reach below y = 0.

    The keys bottom, width, orifice, angle and open_at left unset (None) take the hopper's
    defaults for a hopper (HOPPER_DEFAULTS, in brackets above) and the ones in brackets for the
    other kinds otherwise (KIND_DEFAULTS); `value(key)` gives the value in force. A run with a
    gate that opens (silo, hopper) does not end before it has opened.
    The fill region (`fill_region`, where deposition.release = "fill" places the discs): the
    inside of a box or silo (above its floor, below its walls' top), of a hopper (above its
    gate, below its side walls' top) and of a drum (its polygon).
    """

    kind: str = "none"
    x: float | None = None
    bottom: float | None = None
    width: float | None = None
    height: float = 1.0
    lid: bool = False
    orifice: float | None = None
    open_at: float | None = None
    angle: float | None = None
    channel: float = 0.03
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
        coordinate(f"{prefix}.bottom", self.value("bottom"))
        for name in ("width", "height", "orifice", "length", "rough_diameter", "radius"):
            positive(f"{prefix}.{name}", self.value(name), maximum=2 * MAX_DISTANCE)
        non_negative(f"{prefix}.channel", self.channel, maximum=2 * MAX_DISTANCE)
        boolean(f"{prefix}.lid", self.lid)
        boolean(f"{prefix}.rough", self.rough)
        time_or_inf(f"{prefix}.open_at", self.value("open_at"), "a gate that stays", zero_allowed=True)
        in_range(f"{prefix}.angle", self.value("angle"), -90, 90, "degrees")
        if self.centre is not None:
            point(f"{prefix}.centre", self.centre)
        integer(f"{prefix}.segments", self.segments, DRUM_SIDES[0], DRUM_SIDES[1])
        finite(f"{prefix}.omega", self.omega)
        if not isinstance(self.material, FloorMaterial):
            fail(f"{prefix}.material", f"must be a table of keys, got {self.material!r}")
        check_material(f"{prefix}.material", self.material.resolve(material), rotation)
        self._check_shape(deposition, domain, prefix)

    def value(self, key: str):
        """The value of a key, its kind's default (KIND_DEFAULTS, HOPPER_DEFAULTS) when unset."""
        value = getattr(self, key)
        if value is not None:
            return value
        return (HOPPER_DEFAULTS if self.kind == "hopper" else KIND_DEFAULTS).get(key)

    def _check_shape(self, dep: Deposition, domain: Domain, prefix: str) -> None:
        r, (x0, y0) = dep.diameters.largest / 2, dep.drop_point
        bottom, width = self.value("bottom"), self.value("width")
        if self.kind in ("box", "silo", "incline") and domain.floor and bottom < 0:
            fail(f"{prefix}.bottom", f"must be >= 0 with the floor y = 0 on (domain.floor), got {bottom}")
        if self.kind in ("box", "silo", "hopper") and width <= 2 * r:
            fail(f"{prefix}.width", f"must exceed the largest disc diameter {2 * r:g} m, got {width}")
        if self.kind == "silo":
            if self.value("orifice") >= width:
                fail(f"{prefix}.orifice", f"must be narrower than the box (container.width = "
                      f"{width:g} m), got {self.value('orifice'):g}")
            if domain.floor and bottom <= 0:
                fail(f"{prefix}.bottom", "a silo's floor must lie above the floor y = 0 (its orifice "
                      f"opens onto it), or turn domain.floor off; got {bottom}")
        if self.kind == "hopper":
            self._check_hopper(r, domain, prefix)
        if dep.release == "fill" and self.fill_region(dep.drop_point) is None:
            fail("deposition.release", "'fill' places the discs inside a container: container.kind must be "
                  f"'box', 'silo', 'hopper' or 'drum', got {self.kind!r}")
        if self.kind in ("box", "silo") and self.lid:
            x = self.centre_x(dep.drop_point)
            inside = (abs(x0 - x) + r + dep.jitter < width / 2
                      and bottom + r < y0 < bottom + self.height - r)
            if not inside:
                fail("deposition.drop_point", f"{dep.drop_point} must lie inside the {self.kind} with a lid "
                      f"(x in {x:g} +- {width / 2:g}, y in [{bottom:g}, {bottom + self.height:g}], "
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
            if dep.release != "fill" and math.hypot(x0 - cx, y0 - cy) + r + dep.jitter >= inner:
                fail("deposition.drop_point", f"{dep.drop_point}: the discs must be released inside the drum "
                      f"(centre {(cx, cy)}, inner radius {inner:g} m, less the largest radius {r:g} and the jitter)")

    def _check_hopper(self, r: float, domain: Domain, prefix: str) -> None:
        width, orifice, angle = self.value("width"), self.value("orifice"), self.value("angle")
        if orifice >= width:
            fail(f"{prefix}.orifice", f"the hopper's outlet must be narrower than its top (container.width = "
                  f"{width:g} m), got {orifice:g}")
        if orifice <= 2 * r:
            fail(f"{prefix}.orifice", f"the hopper's outlet must be wider than the largest disc diameter "
                  f"{2 * r:g} m, got {orifice:g}")
        low, high = HOPPER_ANGLES
        if not low <= angle <= high:
            fail(f"{prefix}.angle", f"the hopper's funnel walls must lie in [{low:g}, {high:g}] degrees from "
                  f"horizontal, got {angle!r}")
        if domain.floor and self.value("bottom") <= 0:
            fail(f"{prefix}.bottom", "the hopper's lower end must lie above the floor y = 0 (the discs "
                  f"pile on the floor below it), or turn domain.floor off; got {self.value('bottom')}")
        if self.lid:
            fail(f"{prefix}.lid", "a hopper has no lid: set it false")

    # ---- the shapes ----------------------------------------------------------------------
    def centre_x(self, drop_point: tuple[float, float]) -> float:
        return float(drop_point[0]) if self.x is None else self.x

    def drum_centre(self, drop_point: tuple[float, float]) -> tuple[float, float]:
        return tuple(map(float, drop_point)) if self.centre is None else self.centre

    def incline_segment(self, drop_point: tuple[float, float]) -> geometry.Segment:
        return geometry.incline(self.centre_x(drop_point), self.value("bottom"), self.length, self.value("angle"))

    def hopper_shape(self, drop_point: tuple[float, float]) -> tuple[list[geometry.Segment], geometry.Segment]:
        """The hopper's walls and its gate (geometry.hopper)."""
        return geometry.hopper(self.centre_x(drop_point), self.value("bottom"), self.value("width"), self.height,
                               self.value("orifice"), self.value("angle"), self.channel)

    def top(self) -> float:
        """The height of the top of a box's, silo's or hopper's side walls."""
        top = self.value("bottom") + self.height
        if self.kind == "hopper":
            top += self.channel + geometry.hopper_funnel_height(self.value("width"), self.value("orifice"),
                                                                self.value("angle"))
        return top

    def fill_region(self, drop_point: tuple[float, float]) -> np.ndarray | None:
        """Where deposition.release = "fill" places the discs: a convex polygon (V, 2),
        counter-clockwise; None for a kind without one (none, incline). A box or silo: its inside
        from its floor (the gate) up to its walls' top; a hopper: its funnel and side walls from
        the gate up to their top; a drum: its polygon."""
        x, width = self.centre_x(drop_point), self.value("width")
        if self.kind in ("box", "silo"):
            bottom, top = self.value("bottom"), self.top()
            return np.array([(x - width / 2, bottom), (x + width / 2, bottom),
                             (x + width / 2, top), (x - width / 2, top)])
        if self.kind == "hopper":
            walls, (gate_a, gate_b) = self.hopper_shape(drop_point)
            (top_left, shoulder_left), (top_right, shoulder_right) = walls[0], walls[len(walls) // 2]
            return np.array([gate_a, gate_b, shoulder_right, top_right, top_left, shoulder_left])
        if self.kind == "drum":
            return np.array([a for a, _ in geometry.drum(self.drum_centre(drop_point), self.radius, self.segments)])
        return None

    def wall_list(self, drop_point: tuple[float, float], floor: bool) -> tuple[Wall, ...]:
        """The container's walls, of its material, for a run whose drop point and floor these are."""
        x, bottom = self.centre_x(drop_point), self.value("bottom")
        open_at = float(self.value("open_at"))
        walls = []
        if self.kind == "box":
            walls = [Wall(a, b, self.material) for a, b in geometry.box(
                x, bottom, self.value("width"), self.height, self.lid, floor=not (floor and bottom == 0))]
        elif self.kind in ("silo", "hopper"):
            if self.kind == "silo":
                segments, (a, b) = geometry.silo(x, bottom, self.value("width"), self.height,
                                                 self.value("orifice"), self.lid)
            else:
                segments, (a, b) = self.hopper_shape(drop_point)
            walls = [Wall(p, q, self.material) for p, q in segments]
            if open_at > 0:
                walls.append(Wall(a, b, self.material, remove_at=open_at))
        elif self.kind == "incline":
            a, b = self.incline_segment(drop_point)
            walls = [Wall(a, b, self.material)]
        elif self.kind == "drum":
            c = self.drum_centre(drop_point)
            walls = [Wall(a, b, self.material, centre=c, omega=self.omega)
                     for a, b in geometry.drum(c, self.radius, self.segments)]
        return tuple(walls)

    def gate_opens_at(self) -> float | None:
        """When the gate of a silo or hopper opens (s), None when it has none (open_at = 0 or
        another kind); inf when it stays closed."""
        if self.kind in ("silo", "hopper") and self.value("open_at") > 0:
            return float(self.value("open_at"))
        return None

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

