"""What bounds the world besides containers: wall segments with their motion, and the domain
(the floor, a periodic x)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .. import geometry
from .checks import MAX_DISTANCE, boolean, fail, finite, non_negative, point, time_or_inf, vector2
from .materials import FloorMaterial, Material, check_material

# The shortest wall segment (m): a shorter one has no usable direction.
MIN_SEGMENT = 1e-6


@dataclass(frozen=True)
class Wall:
    """A line segment from a to b (m) that discs touch, with its own material and a rigid motion.

    material: every unset key follows cfg.material (as the floor's). The position of a point p0
    of the wall at time t is c(t) + R(omega t) (p0 - centre), c(t) = centre + velocity t, R the
    counter-clockwise rotation: velocity (m/s) moves it, omega (rad/s, counter-clockwise)
    turns it about `centre` (a drum, a tilting box). The wall is present for t < remove_at (s)
    and gone from then on (a gate, an orifice that opens); remove_at = inf (the default): for
    good. remove_at must be > 0 (a wall removed at 0 would never be there).
    """

    a: tuple[float, float]
    b: tuple[float, float]
    material: FloorMaterial = field(default_factory=FloorMaterial)
    velocity: tuple[float, float] = (0.0, 0.0)
    centre: tuple[float, float] = (0.0, 0.0)
    omega: float = 0.0
    remove_at: float = math.inf

    def validate(self, prefix: str, material: Material, rotation: bool) -> None:
        point(f"{prefix}.a", self.a)
        point(f"{prefix}.b", self.b)
        (ax, ay), (bx, by) = self.a, self.b
        if math.hypot(bx - ax, by - ay) < MIN_SEGMENT:
            fail(f"{prefix}.b", f"must lie at least {MIN_SEGMENT:g} m from a = {tuple(self.a)} (a zero-length "
                 f"segment has no direction), got {tuple(self.b)}")
        vector2(f"{prefix}.velocity", self.velocity)
        point(f"{prefix}.centre", self.centre)
        finite(f"{prefix}.omega", self.omega)
        time_or_inf(f"{prefix}.remove_at", self.remove_at, "a wall that stays", zero_allowed=False)
        if not isinstance(self.material, FloorMaterial):
            fail(f"{prefix}.material", f"must be a table of keys, got {self.material!r}")
        check_material(f"{prefix}.material", self.material.resolve(material), rotation)

    @property
    def segment(self) -> geometry.Segment:
        return (self.a, self.b)


# A periodic x needs room for this many cells of the grid (each the largest diameter + skin).
PERIODIC_MIN_CELLS = 3


@dataclass(frozen=True)
class Domain:
    """The world's boundary. floor: the floor y = 0 (turn it off for a container that holds the
    discs by itself, e.g. a drum). periodic_x = L > 0: x is periodic with period L on [0, L),
    a disc leaving at one side coming back at the other; L must hold at least
    PERIODIC_MIN_CELLS = 3 grid cells (3 (largest diameter + numerics.skin)); 0: off."""

    floor: bool = True
    periodic_x: float = 0.0

    def validate(self, largest: float, skin: float, prefix: str = "domain") -> None:
        boolean(f"{prefix}.floor", self.floor)
        non_negative(f"{prefix}.periodic_x", self.periodic_x, maximum=2 * MAX_DISTANCE)
        smallest = PERIODIC_MIN_CELLS * (largest + skin)
        if 0 < self.periodic_x < smallest:
            fail(f"{prefix}.periodic_x", f"must be 0 (off) or at least {PERIODIC_MIN_CELLS} grid cells "
                 f"({PERIODIC_MIN_CELLS} x (largest diameter {largest:g} + skin {skin:g}) = {smallest:g} m), "
                 f"got {self.periodic_x!r}")
