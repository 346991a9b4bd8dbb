"""Configuration: frozen dataclasses and their validation, nothing else.

This package imports no Taichi. Every value a user can set lives here, with the paper's run as
the default (docs/MODEL.md section 7). Validation happens when a Config is built, so a Config
that exists is a Config that can run; the one error raised names the dotted key and what is
allowed. One module a section, a key's check written once:

- checks.py: the errors, the limits (MAX_WALLS, MIN_DT, ...) and the checks of one value;
- materials.py: Material, and FloorMaterial for the floor's, walls' and containers' own;
- species.py: Species and Pair ([[species]], [[pairs]]) and the mixing rules of a pair;
- boundaries.py: Wall and Domain; containers.py: Container (box, silo, incline, drum);
- deposition.py: Diameters and Deposition; numerics.py: Output and Numerics;
- rules.py: the rules that join sections, the time step's stability among them;
- configuration.py: Config itself; dicts.py: dicts, dotted keys and TOML's types.

The physics the checks use (damping from restitution, the stability index) is in laws.py;
reading and writing TOML is in io/toml.py; the shapes of containers are in geometry.py.
"""

from .boundaries import MIN_SEGMENT, PERIODIC_MIN_CELLS, Domain, Wall
from .checks import (MAX_DISTANCE, MAX_MEMORY, MAX_WALL_MATERIALS, MAX_WALLS, MIN_DT, ConfigError,
                     StabilityWarning)
from .configuration import ARCHES, Config
from .containers import CONTAINER_KINDS, DRUM_SIDES, Container
from .deposition import RAIN_PACKING, SOURCES, Deposition, Diameters
from .materials import FloorMaterial, Material
from .numerics import COLOUR_MODES, GEAR_CORRECTORS, INTEGRATORS, KERNEL_MODES, Numerics, Output
from .species import MAX_SPECIES, Pair, Species
from .rules import as_safe_as_the_paper, check_time_step, warn_worst_case

__all__ = [
    "ARCHES", "COLOUR_MODES", "CONTAINER_KINDS", "DRUM_SIDES", "GEAR_CORRECTORS", "INTEGRATORS",
    "KERNEL_MODES", "MAX_DISTANCE", "MAX_MEMORY", "MAX_WALLS", "MAX_WALL_MATERIALS", "MIN_DT",
    "MIN_SEGMENT", "PERIODIC_MIN_CELLS", "RAIN_PACKING", "SOURCES", "MAX_SPECIES", "Pair", "Species",
    "Config", "ConfigError", "Container", "Deposition", "Diameters", "Domain", "FloorMaterial",
    "Material", "Numerics", "Output", "StabilityWarning", "Wall", "as_safe_as_the_paper", "check_time_step", "warn_worst_case",
]
