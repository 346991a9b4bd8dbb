"""The whole configuration: its sections, validated together when it is built, so that a Config
that exists is one that can run; the values derived from several sections; updates; TOML."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..io.toml import read_toml, write_toml
from . import dicts, rules
from .boundaries import Domain, Wall
from .checks import MIN_DT, ConfigError, boolean, fail, integer, one_of, positive, vector2
from .containers import Container
from .deposition import Deposition
from .materials import FloorMaterial, Material, check_material
from .numerics import GEAR_CORRECTORS, INTEGRATORS, Numerics, Output

ARCHES = ("cpu", "cuda", "gpu", "vulkan", "metal")
SECTIONS = {"material": Material, "floor": FloorMaterial, "deposition": Deposition, "output": Output,
            "numerics": Numerics, "domain": Domain, "container": Container}


@dataclass(frozen=True)
class Config:
    """A complete, validated configuration; the defaults are the paper's polydisperse run."""

    material: Material = field(default_factory=Material)
    floor: FloorMaterial = field(default_factory=FloorMaterial)
    gravity: tuple[float, float] = (0.0, -9.81)
    dt: float = 1e-5
    rotation: bool = False
    integrator: str = "gear5"
    gear_corrector: str = "velocity"
    seed: int = 0
    arch: str = "cpu"
    deposition: Deposition = field(default_factory=Deposition)
    output: Output = field(default_factory=Output)
    numerics: Numerics = field(default_factory=Numerics)
    walls: tuple[Wall, ...] = field(default=(), metadata={"items": Wall})
    domain: Domain = field(default_factory=Domain)
    container: Container = field(default_factory=Container)

    def __post_init__(self) -> None:
        """Each section by itself, then the rules that join them (rules.py)."""
        vector2("gravity", self.gravity)
        for name, section in SECTIONS.items():
            if not isinstance(getattr(self, name), section):
                fail(name, f"must be a table of keys, got {getattr(self, name)!r}")
        if not isinstance(self.walls, (list, tuple)):
            fail("walls", f"must be a list of walls ([[walls]] tables), got {self.walls!r}")
        for k, wall in enumerate(self.walls):
            if not isinstance(wall, Wall):
                fail(f"walls[{k}]", f"must be a table of keys, got {wall!r}")
        boolean("rotation", self.rotation)
        check_material("material", self.material, self.rotation)
        check_material("floor", self.floor_material, self.rotation)
        positive("dt", self.dt)
        if self.dt < MIN_DT:
            fail("dt", f"must be at least {MIN_DT:g} s (a 600-disc run would take 1e10 steps), got {self.dt!r}")
        one_of("integrator", self.integrator, INTEGRATORS)
        one_of("gear_corrector", self.gear_corrector, GEAR_CORRECTORS)
        integer("seed", self.seed, 0)
        one_of("arch", self.arch, ARCHES)
        self.deposition.validate()
        dep = self.deposition
        if self.domain.floor and dep.drop_point[1] <= dep.diameters.largest / 2:
            fail("deposition.drop_point", f"h0 = {dep.drop_point[1]} must be above the largest radius "
                 f"(a disc released there would start in the floor)")
        self.output.validate()
        self.numerics.validate()
        for k, wall in enumerate(self.walls):
            wall.validate(f"walls[{k}]", self.material, self.rotation)
        self.domain.validate(dep.diameters.largest, self.numerics.skin)
        self.container.validate(self.material, self.rotation, dep, self.domain)
        rules.check_all(self)

    # ---- derived values ----------------------------------------------------------------
    @property
    def floor_material(self) -> Material:
        return self.floor.resolve(self.material)

    @property
    def all_walls(self) -> tuple[Wall, ...]:
        """cfg.walls, then the container's segments (with the container's material), in that order."""
        return tuple(self.walls) + self.container.wall_list(self.deposition.drop_point, self.domain.floor)

    @property
    def glued_discs(self) -> tuple[np.ndarray, np.ndarray]:
        """The frozen discs of a rough bed: positions (G, 2) and radii (G,) in m; G may be 0."""
        return self.container.glued(self.deposition.drop_point)

    @property
    def fixed_materials(self) -> tuple[Material, ...]:
        """The distinct resolved materials of contacts with a partner of infinite mass other
        than the floor: every wall's, and cfg.material when there are glued discs. The
        time-step check (laws.time_step_report) treats each like the floor."""
        found = [w.material.resolve(self.material) for w in self.all_walls]
        if len(self.glued_discs[1]):
            found.append(self.material)
        return tuple(dict.fromkeys(found))

    # ---- updates -------------------------------------------------------------------------
    def replace(self, **changes: Any) -> "Config":
        """A new Config with some values changed; sections take a dict of partial updates,
        e.g. cfg.replace(material={"mu_s": 0.8}, rotation=True). Validated."""
        data = self.to_dict()
        for key, value in changes.items():
            if key not in data:
                fail(key, f"unknown key; allowed: {', '.join(data)}")
            if isinstance(data[key], dict) and isinstance(value, dict):
                dicts.merge(data[key], value, key)
            elif dataclasses.is_dataclass(value):
                data[key] = dicts.to_dict(value)
            else:
                data[key] = value
        return Config.from_dict(data)

    def with_values(self, dotted: dict[str, Any]) -> "Config":
        """A new Config from dotted keys, e.g. {"material.mu_s": 0.8} (the CLI's --set).

        An item of a list is named by its index in brackets: {"walls[0].omega": 1.0},
        {"walls[1].material.mu_s": 0.2}; the item must exist (walls are added as [[walls]]
        tables, or by setting "walls" to a whole list).
        """
        data = self.to_dict()
        dicts.set_dotted(data, dotted)
        return Config.from_dict(data)

    # ---- dict / TOML ---------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return dicts.to_dict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Config":
        return dicts.from_dict(cls, data, "")

    @classmethod
    def from_toml(cls, path: str | Path) -> "Config":
        path = Path(path)
        data = read_toml(path, "configuration file", ConfigError)
        try:
            return cls.from_dict(data)
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc}") from None

    def to_toml(self, path: str | Path | None = None) -> str:
        """The configuration as TOML text, also written (atomically) to `path` if given."""
        return write_toml(dicts.without_none(self.to_dict()), path)
