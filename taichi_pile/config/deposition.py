"""The paper's experiment: the discs' sizes and masses, where and when they are released
(docs/MODEL.md section 7), and when the run ends."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .checks import MAX_DISTANCE, fail, in_range, integer, is_number, non_negative, one_of, point, positive

# deposition.source (experiments/deposition.py releases them), and the packing fraction of the
# pile that an unset source_width assumes
SOURCES = ("point", "line", "sieve")
RAIN_PACKING = 0.83


@dataclass(frozen=True)
class Diameters:
    """Disc diameters (m).

    distribution = "uniform": uniform in [min, max] (the paper: 0.015-0.05 m);
    "mono": every disc has `value`; "list": `values` in drop order (at least n_discs of them);
    "choice": each disc draws one of `values` at random.
    """

    distribution: str = "uniform"
    min: float = 0.015
    max: float = 0.05
    value: float = 0.03
    values: tuple[float, ...] = ()

    def validate(self, n_discs: int, prefix: str = "deposition.diameters") -> None:
        one_of(f"{prefix}.distribution", self.distribution, ("uniform", "mono", "list", "choice"))
        if not isinstance(self.values, tuple):
            fail(f"{prefix}.values", f"must be a list of diameters, got {self.values!r}")
        if self.distribution == "uniform":
            positive(f"{prefix}.min", self.min)
            positive(f"{prefix}.max", self.max)
            if self.min > self.max:
                fail(f"{prefix}.min", f"must not exceed max ({self.max}), got {self.min}")
        elif self.distribution == "mono":
            positive(f"{prefix}.value", self.value)
        else:
            if len(self.values) == 0:
                fail(f"{prefix}.values", f"needs at least one diameter for '{self.distribution}'")
            for k, d in enumerate(self.values):
                positive(f"{prefix}.values[{k}]", d)
            if self.distribution == "list" and len(self.values) < n_discs:
                fail(
                    f"{prefix}.values",
                    f"'list' gives diameters in drop order and needs n_discs = {n_discs} "
                    f"of them, got {len(self.values)} (use 'choice' to draw from a short list)",
                )

    @property
    def smallest(self) -> float:
        return {"uniform": self.min, "mono": self.value}.get(self.distribution, min(self.values or (0,)))

    @property
    def largest(self) -> float:
        return {"uniform": self.max, "mono": self.value}.get(self.distribution, max(self.values or (0,)))

    def sample(self, n: int, rng) -> list[float]:
        if self.distribution == "uniform":
            return list(rng.uniform(self.min, self.max, size=n))
        if self.distribution == "mono":
            return [float(self.value)] * n
        if self.distribution == "list":
            return [float(d) for d in self.values[:n]]
        return list(rng.choice(self.values, size=n))


@dataclass(frozen=True)
class Deposition:
    """The paper's experiment (docs/MODEL.md section 7).

    Discs are released one by one at drop_point (x0, h0) at rest with a uniform random
    horizontal offset in [-jitter, jitter]. release = "interval": every `interval` seconds;
    "settled": as soon as every disc is at rest (each has a contact, disc or floor, and a
    kinetic energy below `settle_energy` J; tested every `settle_check` s), but never later
    than `max_wait` s after the previous release. After the last release the run goes on until
    the pile has settled by the same test, at most `final_settle_max` seconds.
    release = "fill": all n_discs at once at t = 0, at rest, at random places, none overlapping
    another, inside the container's fill region (Container.fill_region: a hopper above its
    gate, a box, a silo, a drum), seeded by cfg.seed; the run then ends as after the last
    release, but not before the container's gate opens (container.open_at).
    Each disc has `mass` (kg), or, if `density` (kg/m^2) is set, m = density pi R^2.
    source: where along x the discs are released, at height h0 (docs/analysis.md, "Rained
    piles"): "point" (the paper's: x0 plus the jitter), "line" (x drawn uniformly over
    `source_width` centred on x0) or "sieve" (x drawn with the shape of the final pile, a
    triangle of base `source_width` with its apex over x0: Vanel et al.'s rain through a
    sieve). source_width (m) unset: the base of a triangular pile of all the discs at
    `source_angle` degrees with packing fraction RAIN_PACKING (`rain_width`). The discs and
    the release schedule are the same for every source.
    relax_tolerance: unset, the run ends when the pile has settled; set (e.g. 1e-3), it goes
    on after that until the floor and walls carry the discs' weight within this fraction
    (|sum of contact forces + M g| <= tol M |g|, tested every settle_check), at most
    final_settle_max seconds more: a static pile, not one ringing on its contact springs.
    """

    n_discs: int = 600
    drop_point: tuple[float, float] = (0.0, 3.0)
    jitter: float = 1e-4
    diameters: Diameters = field(default_factory=Diameters)
    mass: float = 0.05
    density: float | None = None
    release: str = "interval"
    interval: float = 0.1
    settle_energy: float = 1e-6
    settle_check: float = 0.01
    max_wait: float = 2.0
    final_settle_max: float = 10.0
    source: str = "point"
    source_width: float | None = None
    source_angle: float = 40.0
    relax_tolerance: float | None = None
    species: dict[str, float] | tuple[str, ...] | None = None

    def validate(self, prefix: str = "deposition") -> None:
        integer(f"{prefix}.n_discs", self.n_discs, 1)
        point(f"{prefix}.drop_point", self.drop_point)
        non_negative(f"{prefix}.jitter", self.jitter, maximum=MAX_DISTANCE)
        self.diameters.validate(self.n_discs)
        if self.density is None:
            positive(f"{prefix}.mass", self.mass)
        else:
            positive(f"{prefix}.density", self.density)
        one_of(f"{prefix}.release", self.release, ("interval", "settled", "fill"))
        positive(f"{prefix}.interval", self.interval)
        positive(f"{prefix}.settle_energy", self.settle_energy)
        positive(f"{prefix}.settle_check", self.settle_check)
        positive(f"{prefix}.max_wait", self.max_wait)
        non_negative(f"{prefix}.final_settle_max", self.final_settle_max)
        one_of(f"{prefix}.source", self.source, SOURCES)
        if self.source_width is not None:
            positive(f"{prefix}.source_width", self.source_width, maximum=2 * MAX_DISTANCE)
        in_range(f"{prefix}.source_angle", self.source_angle, 0, 90, "degrees")
        if self.relax_tolerance is not None:
            positive(f"{prefix}.relax_tolerance", self.relax_tolerance)
            if self.relax_tolerance >= 1:
                fail(f"{prefix}.relax_tolerance", f"must be a fraction below 1, got {self.relax_tolerance!r}")

    def check_species(self, names: tuple[str, ...], prefix: str = "deposition") -> None:
        """deposition.species against the [[species]] names: unset with at most one species;
        else a fraction each ({a = 0.8, b = 0.2}, summing to 1) or a list of names in drop
        order (repeated to n_discs)."""
        key, chosen = f"{prefix}.species", self.species
        if chosen is None:
            if len(names) > 1:
                fail(key, f"with {len(names)} [[species]] ({', '.join(names)}) say which disc is which: a "
                     f"fraction each, e.g. {{{names[0]} = 0.5, {names[1]} = 0.5}}, or a list of names in drop "
                     "order (repeated to n_discs)")
            return
        if not names:
            fail(key, "chooses among [[species]] tables; this configuration has none")
        if isinstance(chosen, dict):
            for name, fraction in chosen.items():
                if name not in names:
                    fail(f"{key}.{name}", f"is not a species; [[species]] names: {', '.join(names)}")
                if not is_number(fraction) or fraction < 0:
                    fail(f"{key}.{name}", f"must be a fraction >= 0, got {fraction!r}")
            total = float(sum(chosen.values()))
            if abs(total - 1.0) > 1e-9:
                fail(key, f"the fractions must add up to 1, got {total:.12g}")
        elif isinstance(chosen, tuple) and chosen:
            for k, name in enumerate(chosen):
                if name not in names:
                    fail(f"{key}[{k}]", f"{name!r} is not a species; [[species]] names: {', '.join(names)}")
        else:
            fail(key, f"must be a table of fractions or a list of species names, got {chosen!r}")

    def rain_width(self) -> float:
        """The width (m) over which "line" and "sieve" release: source_width, or the base 2 L of
        the triangular pile of all n_discs at source_angle, L^2 tan(angle) = n <pi R^2> / phi
        with phi = RAIN_PACKING and <R^2> the size distribution's mean."""
        if self.source_width is not None:
            return float(self.source_width)
        d = self.diameters
        if d.distribution == "uniform":
            mean_d2 = (d.min**2 + d.min * d.max + d.max**2) / 3.0
        elif d.distribution == "mono":
            mean_d2 = d.value**2
        else:
            used = d.values[:self.n_discs] if d.distribution == "list" else d.values
            mean_d2 = float(np.mean(np.square(used)))
        area = self.n_discs * math.pi * mean_d2 / 4.0 / RAIN_PACKING
        return 2.0 * math.sqrt(area / math.tan(math.radians(self.source_angle)))

    def release_points(self, k: int = 0) -> list[tuple[float, float]]:
        """Points along the release line, at most a spacing k apart (k = 0: its ends), for checks."""
        x0, h0 = self.drop_point
        if self.source == "point":
            return [(x0, h0)]
        half = 0.5 * self.rain_width()
        n = 2 if k <= 0 else max(2, int(math.ceil(2 * half / k)) + 1)
        return [(float(x), h0) for x in np.linspace(x0 - half, x0 + half, n)]

    def mass_of(self, radius: float) -> float:
        if self.density is None:
            return float(self.mass)
        return float(self.density) * math.pi * radius * radius


def species_plan(cfg) -> np.ndarray:
    """The species (indices in cfg.species) of the discs in drop order (seeded, a stream of its
    own): all 0 with one species; deposition.species' list repeated to n_discs; or each disc
    drawn with the fractions of deposition.species."""
    dep, names = cfg.deposition, cfg.species_names
    if dep.species is None:
        return np.zeros(dep.n_discs, dtype=np.int32)
    if isinstance(dep.species, dict):
        fractions = np.array([float(dep.species.get(name, 0.0)) for name in names])
        rng = np.random.default_rng([cfg.seed, 4])  # (3: the fill's placement)
        return rng.choice(len(names), size=dep.n_discs, p=fractions / fractions.sum()).astype(np.int32)
    return np.resize(np.array([names.index(name) for name in dep.species], dtype=np.int32), dep.n_discs)


def release_plan(cfg) -> tuple[np.ndarray, np.ndarray]:
    """The diameters and horizontal offsets (from x0) of the discs in drop order (seeded).

    deposition.source = "point": offsets uniform in [-jitter, jitter]; "line": uniform over
    the rain's width (Deposition.rain_width) centred on x0; "sieve": the triangular density of
    a pile of that base, apex at x0. The rain has a stream of its own, so the diameters (and
    a point source's offsets) are the same whatever the source. With species (species_plan),
    disc k has the k-th draw of its species' distribution, each species a stream of its own
    (species 0 the one stream of a world without species).
    """
    dep = cfg.deposition
    # one stream each, so that disc k does not depend on how many discs follow it
    sizes, jitter = (np.random.default_rng([cfg.seed, k]) for k in (0, 1))
    diameters = np.asarray(dep.diameters.sample(dep.n_discs, sizes), dtype=float)
    if cfg.n_species > 1 or cfg.species_diameters(0) is not dep.diameters:
        species = species_plan(cfg)
        for s in range(cfg.n_species):
            rng = np.random.default_rng([cfg.seed, 0] if s == 0 else [cfg.seed, 0, s])
            draw = np.asarray(cfg.species_diameters(s).sample(dep.n_discs, rng), dtype=float)
            diameters[species == s] = draw[species == s]
    offsets = jitter.uniform(-dep.jitter, dep.jitter, size=dep.n_discs)
    if dep.source != "point":
        rain, half = np.random.default_rng([cfg.seed, 2]), 0.5 * dep.rain_width()
        if dep.source == "line":
            offsets = rain.uniform(-half, half, size=dep.n_discs)
        else:
            offsets = rain.triangular(-half, 0.0, half, size=dep.n_discs)
    return diameters, offsets
