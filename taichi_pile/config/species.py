"""Disc species and the materials of their pairs: `[[species]]` tables, `[[pairs]]` tables
that give two species' contact their own keys, and the mixing rules for the pairs that have
none (docs/laws.md, "Species").

A world without `[[species]]` has one species, the discs of cfg.material and of
cfg.deposition's sizes and masses: its numbers are the same, bit for bit, as before species
existed. With species, species 0 is the first table; a disc's species is a small integer (its
index in cfg.species), and the pair (a, b) has the material `pair_material(a, b)`.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field

from .checks import fail, positive
from .deposition import Diameters
from .materials import FloorMaterial, Material

# the most species a world may have: the kernels' pair table is MAX_SPECIES x MAX_SPECIES
MAX_SPECIES = 8
# a species' name: what deposition.species, [[pairs]] and the exports' type names use
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_-]{0,31}")
# colours of species that name none (a colour-blind-safe set: Okabe and Ito's), by index
PALETTE = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9", "#D55E00", "#F0E442", "#999999")
HEX_COLOUR = re.compile(r"#[0-9A-Fa-f]{6}")

# mixed by the kind of quantity (mixed_material): stiffnesses as springs in series (the harmonic
# mean, 2 k_a k_b / (k_a + k_b), which is k for two equal species); the dimensionless and the
# friction-like keys as the geometric mean (LAMMPS's pair granular and MercuryDPM's
# default); the choices of law must agree unless a [[pairs]] table names them
HARMONIC = ("k_n", "k_t")
GEOMETRIC = ("restitution", "mu_s", "mu_d", "eps", "mu_r", "eta_r")
CHOICES = ("tangential", "rolling", "normal", "clip_normal")


@dataclass(frozen=True)
class Species:
    """One kind of disc.

    name: what deposition.species and [[pairs]] call it (letters, digits, _ and -).
    material: its contact keys as [material] has them; any key not set follows cfg.material
    (its contacts with its own species use them; the floor and the walls meet every species
    with their own material, as LAMMPS's fix wall/gran does). diameters: its sizes (unset:
    deposition.diameters). mass (kg) or density (kg/m^2, m = density pi R^2): unset, the
    deposition's rule. colour: "#rrggbb" for --colour-by species (unset: a palette colour).
    """

    name: str = ""
    material: FloorMaterial = field(default_factory=FloorMaterial)
    diameters: Diameters | None = field(default=None, metadata={"section": Diameters})
    mass: float | None = None
    density: float | None = None
    colour: str | None = None

    def validate(self, prefix: str, n_discs: int) -> None:
        if not isinstance(self.name, str) or not NAME.fullmatch(self.name):
            fail(f"{prefix}.name", "must be a name of letters, digits, _ and - (at most 32, not starting with a "
                 f"digit), got {self.name!r}")
        if not isinstance(self.material, FloorMaterial):
            fail(f"{prefix}.material", f"must be a table of keys, got {self.material!r}")
        if self.diameters is not None:
            if not isinstance(self.diameters, Diameters):
                fail(f"{prefix}.diameters", f"must be a table of keys, got {self.diameters!r}")
            self.diameters.validate(n_discs, f"{prefix}.diameters")
        if self.mass is not None and self.density is not None:
            fail(f"{prefix}.density", "give mass or density, not both")
        if self.mass is not None:
            positive(f"{prefix}.mass", self.mass)
        if self.density is not None:
            positive(f"{prefix}.density", self.density)
        if self.colour is not None and not (isinstance(self.colour, str) and HEX_COLOUR.fullmatch(self.colour)):
            fail(f"{prefix}.colour", f"must be a colour \"#rrggbb\", got {self.colour!r}")


@dataclass(frozen=True)
class Pair:
    """The contact of two species (or of a species with itself) with keys of its own:
    species = ["a", "b"]; the keys of `material` set, the others mixed from the two species'
    materials by the mixing rules (mixed_material)."""

    species: tuple[str, ...] = ()
    material: FloorMaterial = field(default_factory=FloorMaterial)

    def validate(self, prefix: str, names: tuple[str, ...]) -> None:
        if len(self.species) != 2:
            fail(f"{prefix}.species", f"must name two species, e.g. [\"{names[0]}\", \"{names[-1]}\"], "
                 f"got {list(self.species)!r}")
        for name in self.species:
            if name not in names:
                fail(f"{prefix}.species", f"{name!r} is not a species; [[species]] names: {', '.join(names)}")
        if not isinstance(self.material, FloorMaterial):
            fail(f"{prefix}.material", f"must be a table of keys, got {self.material!r}")


def mixed_material(a: Material, b: Material, key: str, given: FloorMaterial | None = None) -> Material:
    """The material of the contact of a disc of material a with one of material b when no
    [[pairs]] table gives it: stiffnesses in series (HARMONIC), restitution and friction as
    geometric means (GEOMETRIC), gamma_t "paper" if both are (else the geometric mean of two
    numbers), a Hertzian pair's Young's modulus such that E* = 1 / ((1 - nu_a^2) / E_a +
    (1 - nu_b^2) / E_b) with the mean Poisson's ratio (exact for equal ratios: then G* is
    the series rule's too). Equal materials give themselves. The choices of law (CHOICES)
    must agree unless `given` (the pair's [[pairs]] keys, which the caller sets on the result)
    names them: a ConfigError naming `key` says which."""
    if a == b:
        return a
    named = set() if given is None else {f.name for f in dataclasses.fields(given) if getattr(given, f.name) is not None}
    for name in CHOICES:
        if name not in named and getattr(a, name) != getattr(b, name):
            fail(f"{key}.material.{name}", f"the two species differ ({getattr(a, name)!r} and {getattr(b, name)!r}) "
                 f"and a choice of law has no mixing rule: give it in a [[pairs]] table")
    values = {}
    for name in HARMONIC:
        x, y = getattr(a, name), getattr(b, name)
        values[name] = 2.0 * x * y / (x + y)
    for name in GEOMETRIC:
        values[name] = math.sqrt(getattr(a, name) * getattr(b, name))
    if "gamma_t" not in named:
        if (a.gamma_t == "paper") != (b.gamma_t == "paper"):
            fail(f"{key}.material.gamma_t", f"the two species differ ({a.gamma_t!r} and {b.gamma_t!r}): give "
                 "the pair's gamma_t in a [[pairs]] table")
        if a.gamma_t != "paper":
            values["gamma_t"] = math.sqrt(float(a.gamma_t) * float(b.gamma_t))
    if a.normal == "hertz" and b.normal == "hertz":
        nu = 0.5 * (a.poisson_ratio + b.poisson_ratio)
        e_star = 1.0 / ((1 - a.poisson_ratio**2) / a.youngs_modulus + (1 - b.poisson_ratio**2) / b.youngs_modulus)
        values["poisson_ratio"] = nu
        values["youngs_modulus"] = 2.0 * (1 - nu * nu) * e_star  # laws.hertz_modulus(E, nu) = E*
    return dataclasses.replace(a, **values)


def check_pair_table(pairs: tuple[Pair, ...]) -> None:
    """No pair of species is given twice."""
    seen = {}
    for k, pair in enumerate(pairs):
        key = frozenset(pair.species)
        if key in seen:
            fail(f"pairs[{k}].species", f"{list(pair.species)} is given twice (also pairs[{seen[key]}])")
        seen[key] = k


def species_colours(species: tuple[Species, ...]) -> tuple[str, ...]:
    """Each species' colour, "#rrggbb": its own, or the palette's by index."""
    return tuple(s.colour or PALETTE[k % len(PALETTE)] for k, s in enumerate(species))


__all__ = ["MAX_SPECIES", "PALETTE", "Pair", "Species", "check_pair_table", "mixed_material", "species_colours"]
