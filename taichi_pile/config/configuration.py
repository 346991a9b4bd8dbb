"""The whole configuration: its sections, validated together when it is built, so that a Config
that exists is one that can run; the values derived from several sections; updates; TOML."""

from __future__ import annotations

import dataclasses
import math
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
from .species import MAX_SPECIES, Pair, Species, check_pair_table, mixed_material, species_colours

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
    species: tuple[Species, ...] = field(default=(), metadata={"items": Species})
    pairs: tuple[Pair, ...] = field(default=(), metadata={"items": Pair})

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
        self._check_species()
        dep = self.deposition
        if self.domain.floor and dep.drop_point[1] <= self.largest_diameter / 2:
            fail("deposition.drop_point", f"h0 = {dep.drop_point[1]} must be above the largest radius "
                 f"(a disc released there would start in the floor)")
        self.output.validate()
        self.numerics.validate()
        for k, wall in enumerate(self.walls):
            wall.validate(f"walls[{k}]", self.material, self.rotation)
        self.domain.validate(self.largest_diameter, self.numerics.skin)
        self.container.validate(self.material, self.rotation, dep, self.domain)
        rules.check_all(self)

    def _check_species(self) -> None:
        """[[species]], [[pairs]] and deposition.species (config/species.py)."""
        for key in ("species", "pairs"):
            if not isinstance(getattr(self, key), (list, tuple)):
                fail(key, f"must be a list of tables ([[{key}]] in TOML), got {getattr(self, key)!r}")
        if len(self.species) > MAX_SPECIES:
            fail("species", f"at most {MAX_SPECIES} species in one world, got {len(self.species)}")
        names = tuple(s.name for s in self.species)
        for k, sp in enumerate(self.species):
            if not isinstance(sp, Species):
                fail(f"species[{k}]", f"must be a table of keys, got {sp!r}")
            sp.validate(f"species[{k}]", self.deposition.n_discs)
            if sp.name in names[:k]:
                fail(f"species[{k}].name", f"{sp.name!r} is given twice")
            check_material(f"species[{k}].material", sp.material.resolve(self.material), self.rotation)
        if self.pairs and not self.species:
            fail("pairs", "pair tables join two [[species]]; this configuration has none")
        for k, pair in enumerate(self.pairs):
            if not isinstance(pair, Pair):
                fail(f"pairs[{k}]", f"must be a table of keys, got {pair!r}")
            pair.validate(f"pairs[{k}]", names)
        check_pair_table(self.pairs)
        self.deposition.check_species(names)
        for a in range(self.n_species):  # every pair's material exists and is valid
            for b in range(a, self.n_species):
                check_material(self._pair_key(a, b), self.pair_material(a, b), self.rotation)

    # ---- derived values ----------------------------------------------------------------
    @property
    def n_species(self) -> int:
        """How many species the discs have: 1 without [[species]] (cfg.material's discs)."""
        return max(len(self.species), 1)

    @property
    def species_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.species) or ("default",)

    @property
    def species_colours(self) -> tuple[str, ...]:
        """Each species' colour, \"#rrggbb\" (--colour-by species)."""
        return species_colours(self.species or (Species("default"),))

    def species_material(self, s: int) -> Material:
        """The material of species s with itself: its keys, the rest cfg.material's."""
        return self.species[s].material.resolve(self.material) if self.species else self.material

    def pair_material(self, a: int, b: int) -> Material:
        """The material of a contact of species a with species b: its [[pairs]] table's keys,
        the rest mixed from the two species' materials (config/species.py)."""
        k, pair = self._pair_table(a, b)
        given = None if pair is None else pair.material
        mixed = mixed_material(self.species_material(a), self.species_material(b), self._pair_key(a, b), given)
        return mixed if given is None else given.resolve(mixed)

    def _pair_table(self, a: int, b: int) -> tuple[int | None, Pair | None]:
        """(index, table) of the [[pairs]] table of species a and b, or (None, None)."""
        names = self.species_names
        for k, pair in enumerate(self.pairs):
            if sorted(pair.species) == sorted((names[a], names[b])):
                return k, pair
        return None, None

    def _pair_key(self, a: int, b: int) -> str:
        """The key an error about the pair (a, b) names."""
        k, _ = self._pair_table(a, b)
        if k is not None:
            return f"pairs[{k}]"
        names = self.species_names
        return f"species[{a}]" if a == b else f"species {names[a]} and {names[b]}"

    @property
    def pair_materials(self) -> tuple[Material, ...]:
        """The distinct materials of disc-disc contacts (one without [[species]])."""
        return tuple(dict.fromkeys(self.pair_material(a, b) for a in range(self.n_species)
                                   for b in range(a, self.n_species)))

    def species_diameters(self, s: int):
        """Species s's size distribution (config/deposition.py's Diameters)."""
        own = self.species[s].diameters if self.species else None
        return own if own is not None else self.deposition.diameters

    def disc_mass(self, radius: float, s: int = 0) -> float:
        """The mass (kg) of a disc of `radius` (m) and species s by its rule: the species'
        mass or density, else the deposition's."""
        sp = self.species[s] if self.species else None
        if sp is not None and sp.mass is not None:
            return float(sp.mass)
        if sp is not None and sp.density is not None:
            return float(sp.density) * math.pi * radius * radius
        return self.deposition.mass_of(radius)

    @property
    def disc_size_range(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """((radius, mass) of the lightest disc the configuration makes, of the heaviest),
        over every species' sizes and masses (the time-step check's extremes)."""
        found = []
        for s in range(self.n_species):
            d = self.species_diameters(s)
            found += [(r, self.disc_mass(r, s)) for r in (d.smallest / 2, d.largest / 2)]
        if self.n_species == 1:
            return found[0], found[1]
        return min(found, key=lambda x: (x[1], x[0])), max(found, key=lambda x: (x[1], x[0]))

    @property
    def largest_diameter(self) -> float:
        return max(self.species_diameters(s).largest for s in range(self.n_species))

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
