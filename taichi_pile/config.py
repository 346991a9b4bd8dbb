"""Configuration: frozen dataclasses and their validation, nothing else.

This module imports no Taichi. Every value a user can set lives here, with the paper's run as
the default (docs/MODEL.md section 7). Validation happens when a Config is built, so a Config that
exists is a Config that can run; the one error raised names the dotted key and what is allowed.
The physics the checks use (damping from restitution, the stability index) is in laws.py;
reading and writing TOML is in io/toml.py; the shapes of containers are in geometry.py. The
module is long (about 940 lines) because every key a user can set is here, each section a
dataclass with its validation, so that the whole vocabulary of a configuration can be read in
one file.
"""

from __future__ import annotations

import dataclasses
import math
import re
import warnings
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from . import geometry, laws
from .io.toml import read_toml, write_toml
from .laws import C_REFUSE, CLIPPED_MIN_RESTITUTION


class ConfigError(ValueError):
    """A configuration value is not allowed. The message names the dotted key."""


class StabilityWarning(UserWarning):
    """The time step may become unstable for some contact arrangements (docs/MODEL.md section 6)."""


# The names a user may choose; what each means lives with the code that implements it
# (engine/integrator.py for the schemes and corrector tables, viz/colours.py for colourings).
INTEGRATORS = ("gear5",)
GEAR_CORRECTORS = ("velocity", "position")
COLOUR_MODES = ("order", "speed", "displacement", "contact_mode", "size", "fixed", "event", "stress",
                "photoelastic")
# deposition.source (experiments/deposition.py releases them), and the packing fraction of the
# pile that an unset source_width assumes
SOURCES = ("point", "line", "sieve")
RAIN_PACKING = 0.83


def _fail(key: str, message: str) -> None:
    raise ConfigError(f"{key}: {message}")


# The largest world a configuration may ask for: the engine's fields take about
# bytes_per_disc(numerics) bytes a disc (section Numerics), and a run may use at most
# MAX_MEMORY of them; with the default capacities that is about 17 million discs.
MAX_MEMORY = 32 * 2**30
# What the engine's fixed tables hold (engine/walls.py, engine/forces.py take them from here,
# so that a configuration the engine cannot hold is refused at validation, naming its key):
# the walls of one world, and the distinct wall materials besides the discs' and the floor's.
MAX_WALLS = 1024
MAX_WALL_MATERIALS = 14
# The smallest time step, and the farthest a disc may start from the origin (m): f64 keeps a
# resolution of 1e-13 m there, well below a disc's step at rest.
MIN_DT = 1e-9
MAX_DISTANCE = 1e3


def _is_number(value: Any) -> bool:
    """A finite real number (int or float; not a bool, NaN or infinity)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _is_bool(key: str, value: Any) -> None:
    if not isinstance(value, bool):
        _fail(key, f"must be true or false, got {value!r}")


def _integer(key: str, value: Any, minimum: int) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        _fail(key, f"must be an integer >= {minimum}, got {value!r}")


def _positive(key: str, value: Any) -> None:
    if not _is_number(value) or not value > 0:
        _fail(key, f"must be a finite positive number, got {value!r}")


def _non_negative(key: str, value: Any) -> None:
    if not _is_number(value) or not value >= 0:
        _fail(key, f"must be a finite number >= 0, got {value!r}")


def _vector2(key: str, value: Any) -> tuple[float, float]:
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(_is_number(v) for v in value)):
        _fail(key, f"must be a pair of finite numbers (x, y), got {value!r}")
    return (float(value[0]), float(value[1]))


def _point(key: str, value: Any) -> tuple[float, float]:
    """A position: a pair of finite numbers within MAX_DISTANCE of the origin."""
    p = _vector2(key, value)
    if max(map(abs, p)) > MAX_DISTANCE:
        _fail(key, f"each coordinate must lie within {MAX_DISTANCE:g} m of the origin, got {p}")
    return p


def _finite(key: str, value: Any) -> float:
    if not _is_number(value):
        _fail(key, f"must be a finite number, got {value!r}")
    return float(value)


def _one_of(key: str, value: Any, allowed: tuple) -> None:
    if value not in allowed:
        _fail(key, f"must be one of {', '.join(map(repr, allowed))}; got {value!r}")


# --------------------------------------------------------------------------------------------
# Materials
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Material:
    """Contact law parameters (docs/MODEL.md sections 3 and 4).

    k_n, k_t: normal and tangential stiffness (N/m). restitution: the rebound ratio a user
    measures in a binary impact, in (0, 1]; the damping gamma_n is derived from it per pair.
    mu_s, mu_d: static and dynamic friction coefficients (mu_d <= mu_s). eps: stick velocity of
    the epsilon-criterion (m/s). gamma_t: tangential damping (N s/m), or "paper" for
    2 sqrt(m k_t) with m the smaller mass of the pair. clip_normal: no attractive normal force.
    tangential: "stick-slip" (the paper's law, docs/MODEL.md section 4) or "coulomb-spring" (the
    linear history spring capped at mu_s F_n, LAMMPS gran/hooke/history; mu_d and eps unused).
    rolling: rolling resistance with rotation = true, "none", "constant" (a constant
    directional torque mu_r R_eff F_n) or "elastic-plastic" (Ai et al. 2011, a spring-dashpot
    capped at mu_r R_eff F_n, with damping ratio eta_r). The laws are in docs/laws.md.
    """

    k_n: float = 1e5
    k_t: float = 1e5
    restitution: float = 0.5
    mu_s: float = 0.5
    mu_d: float = 0.4
    eps: float = 1e-2
    gamma_t: float | str = "paper"
    clip_normal: bool = True
    tangential: str = "stick-slip"
    rolling: str = "none"
    mu_r: float = 0.0
    eta_r: float = 0.3

    def validate(self, prefix: str = "material") -> None:
        _positive(f"{prefix}.k_n", self.k_n)
        _positive(f"{prefix}.k_t", self.k_t)
        e = self.restitution
        if not _is_number(e) or not 0 < e <= 1:
            _fail(f"{prefix}.restitution", f"must lie in (0, 1], got {e!r}")
        _non_negative(f"{prefix}.mu_s", self.mu_s)
        _non_negative(f"{prefix}.mu_d", self.mu_d)
        if self.mu_d > self.mu_s:
            _fail(f"{prefix}.mu_d", f"must not exceed mu_s ({self.mu_s}), got {self.mu_d}")
        _positive(f"{prefix}.eps", self.eps)
        if not (isinstance(self.gamma_t, str) and self.gamma_t == "paper"):
            if not _is_number(self.gamma_t) or self.gamma_t < 0:
                _fail(f"{prefix}.gamma_t", f"must be \"paper\" or a finite number >= 0, got {self.gamma_t!r}")
        _is_bool(f"{prefix}.clip_normal", self.clip_normal)
        if self.clip_normal and e < CLIPPED_MIN_RESTITUTION:
            _fail(
                f"{prefix}.restitution",
                f"with clip_normal = true the smallest reachable restitution is "
                f"{CLIPPED_MIN_RESTITUTION:.4f} (critical damping); got {e}",
            )
        _one_of(f"{prefix}.tangential", self.tangential, laws.TANGENTIAL_LAWS)
        _one_of(f"{prefix}.rolling", self.rolling, laws.ROLLING_LAWS)
        _non_negative(f"{prefix}.mu_r", self.mu_r)
        e_r = self.eta_r
        if not isinstance(e_r, (int, float)) or isinstance(e_r, bool) or not 0 <= e_r <= 1:
            _fail(f"{prefix}.eta_r", f"must lie in [0, 1], got {e_r!r}")

    @property
    def zeta(self) -> float:
        """Normal damping ratio whose measured rebound ratio is `restitution`."""
        return laws.damping_ratio(self.restitution, self.clip_normal)


def _resolve(self, material: Material) -> Material:
    """The floor's material: every field set here, the rest from `material`."""
    overrides = {f.name: getattr(self, f.name) for f in fields(self)}
    return dataclasses.replace(material, **{k: v for k, v in overrides.items() if v is not None})


# The medium's own material: the fields of Material, each unset (None) unless given, so that
# it follows cfg.material. Made from Material's fields, so a new material parameter is one edit.
FloorMaterial = dataclasses.make_dataclass(
    "FloorMaterial",
    [(f.name, f"{f.type} | None", field(default=None)) for f in fields(Material)],
    frozen=True,
    namespace={"resolve": _resolve, "__doc__": "The medium's own material: any field left unset "
               "(None) follows cfg.material.", "__module__": __name__},
)


def _check_material(key: str, material: Material, rotation: bool) -> None:
    """A resolved material: its values, and rolling resistance only with rotation."""
    material.validate(key)
    if material.rolling != "none" and not rotation:
        _fail(f"{key}.rolling", f"'{material.rolling}' acts on the discs' rotation: set rotation = true")


# --------------------------------------------------------------------------------------------
# Walls and the domain
# --------------------------------------------------------------------------------------------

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
        a, b = _point(f"{prefix}.a", self.a), _point(f"{prefix}.b", self.b)
        length = math.hypot(b[0] - a[0], b[1] - a[1])
        if length < MIN_SEGMENT:
            _fail(f"{prefix}.b", f"must lie at least {MIN_SEGMENT:g} m from a = {a} (a zero-length "
                  f"segment has no direction), got {b}")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "velocity", _vector2(f"{prefix}.velocity", self.velocity))
        object.__setattr__(self, "centre", _point(f"{prefix}.centre", self.centre))
        object.__setattr__(self, "omega", _finite(f"{prefix}.omega", self.omega))
        t = self.remove_at
        if (not isinstance(t, (int, float)) or isinstance(t, bool) or math.isnan(t) or not t > 0):
            _fail(f"{prefix}.remove_at", f"must be a time > 0 (s), or inf for a wall that stays, got {t!r}")
        object.__setattr__(self, "remove_at", float(t))
        if not isinstance(self.material, FloorMaterial):
            _fail(f"{prefix}.material", f"must be a table of keys, got {self.material!r}")
        _check_material(f"{prefix}.material", self.material.resolve(material), rotation)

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
        _is_bool(f"{prefix}.floor", self.floor)
        _non_negative(f"{prefix}.periodic_x", self.periodic_x)
        smallest = PERIODIC_MIN_CELLS * (largest + skin)
        if 0 < self.periodic_x < smallest:
            _fail(f"{prefix}.periodic_x", f"must be 0 (off) or at least {PERIODIC_MIN_CELLS} grid cells "
                  f"({PERIODIC_MIN_CELLS} x (largest diameter {largest:g} + skin {skin:g}) = {smallest:g} m), "
                  f"got {self.periodic_x!r}")
        if self.periodic_x > 2 * MAX_DISTANCE:
            _fail(f"{prefix}.periodic_x", f"must be at most {2 * MAX_DISTANCE:g} m, got {self.periodic_x!r}")


# --------------------------------------------------------------------------------------------
# Deposition, output, numerics
# --------------------------------------------------------------------------------------------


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
        _one_of(f"{prefix}.distribution", self.distribution, ("uniform", "mono", "list", "choice"))
        if not isinstance(self.values, tuple):
            _fail(f"{prefix}.values", f"must be a list of diameters, got {self.values!r}")
        if self.distribution == "uniform":
            _positive(f"{prefix}.min", self.min)
            _positive(f"{prefix}.max", self.max)
            if self.min > self.max:
                _fail(f"{prefix}.min", f"must not exceed max ({self.max}), got {self.min}")
        elif self.distribution == "mono":
            _positive(f"{prefix}.value", self.value)
        else:
            if len(self.values) == 0:
                _fail(f"{prefix}.values", f"needs at least one diameter for '{self.distribution}'")
            for k, d in enumerate(self.values):
                _positive(f"{prefix}.values[{k}]", d)
            if self.distribution == "list" and len(self.values) < n_discs:
                _fail(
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

    def validate(self, prefix: str = "deposition") -> None:
        _integer(f"{prefix}.n_discs", self.n_discs, 1)
        object.__setattr__(self, "drop_point", _vector2(f"{prefix}.drop_point", self.drop_point))
        if max(map(abs, self.drop_point)) > MAX_DISTANCE:
            _fail(f"{prefix}.drop_point", f"each coordinate must lie within {MAX_DISTANCE:g} m of the "
                  f"origin, got {self.drop_point}")
        _non_negative(f"{prefix}.jitter", self.jitter)
        if self.jitter > MAX_DISTANCE:
            _fail(f"{prefix}.jitter", f"must be at most {MAX_DISTANCE:g} m, got {self.jitter!r}")
        self.diameters.validate(self.n_discs)
        if self.density is None:
            _positive(f"{prefix}.mass", self.mass)
        else:
            _positive(f"{prefix}.density", self.density)
        _one_of(f"{prefix}.release", self.release, ("interval", "settled"))
        _positive(f"{prefix}.interval", self.interval)
        _positive(f"{prefix}.settle_energy", self.settle_energy)
        _positive(f"{prefix}.settle_check", self.settle_check)
        _positive(f"{prefix}.max_wait", self.max_wait)
        _non_negative(f"{prefix}.final_settle_max", self.final_settle_max)
        _one_of(f"{prefix}.source", self.source, SOURCES)
        if self.source_width is not None:
            _positive(f"{prefix}.source_width", self.source_width)
            if self.source_width > 2 * MAX_DISTANCE:
                _fail(f"{prefix}.source_width", f"must be at most {2 * MAX_DISTANCE:g} m, got {self.source_width!r}")
        if not _is_number(self.source_angle) or not 0 < self.source_angle < 90:
            _fail(f"{prefix}.source_angle", f"must lie in (0, 90) degrees, got {self.source_angle!r}")
        if self.relax_tolerance is not None:
            _positive(f"{prefix}.relax_tolerance", self.relax_tolerance)
            if self.relax_tolerance >= 1:
                _fail(f"{prefix}.relax_tolerance", f"must be a fraction below 1, got {self.relax_tolerance!r}")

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


@dataclass(frozen=True)
class Output:
    """What a deposition run writes: snapshots every `snapshot_every` s of simulated time,
    a checkpoint (the exact state, to resume from) every `checkpoint_every` s of wall time,
    and (from the CLI) a movie in `movie_dir` at `fps`, coloured by `colour_by`."""

    snapshot_every: float = 0.05
    checkpoint_every: float = 60.0
    movie: bool = True
    movie_dir: str = "movies"
    fps: int = 30
    colour_by: str = "order"
    force_network: bool = False

    def validate(self, prefix: str = "output") -> None:
        _positive(f"{prefix}.snapshot_every", self.snapshot_every)
        _positive(f"{prefix}.checkpoint_every", self.checkpoint_every)
        if not math.isfinite(self.checkpoint_every):
            _fail(f"{prefix}.checkpoint_every", f"must be a finite number of seconds, got {self.checkpoint_every!r}")
        _is_bool(f"{prefix}.movie", self.movie)
        _is_bool(f"{prefix}.force_network", self.force_network)
        if not isinstance(self.movie_dir, str) or not self.movie_dir.strip():
            _fail(f"{prefix}.movie_dir", f"must be a directory name (a non-empty string), got {self.movie_dir!r}")
        _integer(f"{prefix}.fps", self.fps, 1)
        _one_of(f"{prefix}.colour_by", self.colour_by, COLOUR_MODES)


@dataclass(frozen=True)
class Numerics:
    """Capacities and kernel strategy.

    skin: Verlet skin (m) added to the contact distance for the neighbour list; the list is
    rebuilt when a disc has moved skin/2 (a disc far from all others: half its gap to the
    nearest, engine/grid.py). max_neighbours / max_contacts: per-disc capacity of
    the neighbour list and of the contact-history table (a full one raises, never drops).
    kernel_mode: "serial" runs many steps in one kernel launch (deterministic; from 1,000
    discs on, its two lanes run on two CPU threads where there are two, with the same numbers
    as on one); "parallel" launches a kernel of parallel loops a step (all of the CPU's
    threads, or a GPU); "auto" picks serial up to `parallel_above` discs on the CPU and
    parallel otherwise (and always parallel on a GPU). On a 2-core CPU serial is the faster
    on the dense bed up to 1,000,000 discs (`taichi-pile bench`), hence the default; a
    machine with more cores may want it lower.
    """

    skin: float = 0.004
    max_neighbours: int = 48
    max_contacts: int = 16
    kernel_mode: str = "auto"
    parallel_above: int = 1_000_000

    def validate(self, prefix: str = "numerics") -> None:
        _positive(f"{prefix}.skin", self.skin)
        for name in ("max_neighbours", "max_contacts", "parallel_above"):
            _integer(f"{prefix}.{name}", getattr(self, name), 1)
        for name in ("max_neighbours", "max_contacts"):
            if getattr(self, name) > 1024:
                _fail(f"{prefix}.{name}", f"must be at most 1024 (a disc touches at most 6 "
                      f"equal discs), got {getattr(self, name)}")
        _one_of(f"{prefix}.kernel_mode", self.kernel_mode, ("auto", "serial", "parallel"))

    def bytes_per_disc(self) -> int:
        """The engine's memory per disc of capacity (an upper estimate): the contact table
        (2 buffers x max_contacts slots of 53 bytes), the neighbour list (4 bytes an entry),
        the grid's cells (8 per disc, 8 bytes each), the disc state (about 450 bytes) and the
        scratch of its renumbering (engine/order.py, about 140 bytes)."""
        return 2 * self.max_contacts * 53 + 4 * self.max_neighbours + 64 + 590


# --------------------------------------------------------------------------------------------
# Containers
# --------------------------------------------------------------------------------------------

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
        _one_of(f"{prefix}.kind", self.kind, CONTAINER_KINDS)
        if self.x is not None:
            object.__setattr__(self, "x", _finite(f"{prefix}.x", self.x))
            if abs(self.x) > MAX_DISTANCE:
                _fail(f"{prefix}.x", f"must lie within {MAX_DISTANCE:g} m of the origin, got {self.x!r}")
        object.__setattr__(self, "bottom", _finite(f"{prefix}.bottom", self.bottom))
        if abs(self.bottom) > MAX_DISTANCE:
            _fail(f"{prefix}.bottom", f"must lie within {MAX_DISTANCE:g} m of the origin, got {self.bottom!r}")
        for name in ("width", "height", "orifice", "length", "rough_diameter", "radius"):
            _positive(f"{prefix}.{name}", getattr(self, name))
            if getattr(self, name) > 2 * MAX_DISTANCE:
                _fail(f"{prefix}.{name}", f"must be at most {2 * MAX_DISTANCE:g} m, got {getattr(self, name)!r}")
        _is_bool(f"{prefix}.lid", self.lid)
        _is_bool(f"{prefix}.rough", self.rough)
        t = self.open_at
        if not isinstance(t, (int, float)) or isinstance(t, bool) or math.isnan(t) or t < 0:
            _fail(f"{prefix}.open_at", f"must be a time >= 0 (s), or inf for a gate that stays, got {t!r}")
        a = self.angle
        if not _is_number(a) or not -90 < a < 90:
            _fail(f"{prefix}.angle", f"must lie in (-90, 90) degrees, got {a!r}")
        if self.centre is not None:
            object.__setattr__(self, "centre", _point(f"{prefix}.centre", self.centre))
        _integer(f"{prefix}.segments", self.segments, DRUM_SIDES[0])
        if self.segments > DRUM_SIDES[1]:
            _fail(f"{prefix}.segments", f"must be at most {DRUM_SIDES[1]}, got {self.segments!r}")
        object.__setattr__(self, "omega", _finite(f"{prefix}.omega", self.omega))
        if not isinstance(self.material, FloorMaterial):
            _fail(f"{prefix}.material", f"must be a table of keys, got {self.material!r}")
        _check_material(f"{prefix}.material", self.material.resolve(material), rotation)
        self._check_shape(deposition, domain, prefix)

    def _check_shape(self, dep: Deposition, domain: Domain, prefix: str) -> None:
        r, (x0, y0) = dep.diameters.largest / 2, dep.drop_point
        if self.kind in ("box", "silo", "incline") and domain.floor and self.bottom < 0:
            _fail(f"{prefix}.bottom", f"must be >= 0 with the floor y = 0 on (domain.floor), got {self.bottom}")
        if self.kind in ("box", "silo") and self.width <= 2 * r:
            _fail(f"{prefix}.width", f"must exceed the largest disc diameter {2 * r:g} m, got {self.width}")
        if self.kind == "silo":
            if self.orifice >= self.width:
                _fail(f"{prefix}.orifice", f"must be narrower than the box (container.width = "
                      f"{self.width:g} m), got {self.orifice:g}")
            if domain.floor and self.bottom <= 0:
                _fail(f"{prefix}.bottom", "a silo's floor must lie above the floor y = 0 (its orifice "
                      f"opens onto it), or turn domain.floor off; got {self.bottom}")
        if self.kind in ("box", "silo") and self.lid:
            x = self.centre_x(dep.drop_point)
            inside = (abs(x0 - x) + r + dep.jitter < self.width / 2
                      and self.bottom + r < y0 < self.bottom + self.height - r)
            if not inside:
                _fail("deposition.drop_point", f"{dep.drop_point} must lie inside the {self.kind} with a lid "
                      f"(x in {x:g} +- {self.width / 2:g}, y in [{self.bottom:g}, {self.bottom + self.height:g}], "
                      f"less the largest radius {r:g} and the jitter)")
        if self.kind == "drum":
            inner = geometry.drum_inner_radius(self.radius, self.segments)
            if inner <= r:
                _fail(f"{prefix}.radius", f"the drum's inner radius radius cos(pi / segments) = {inner:g} m "
                      f"must exceed the largest disc radius {r:g} m, got radius {self.radius}")
            cx, cy = self.drum_centre(dep.drop_point)
            if domain.floor and cy - self.radius < 0:
                _fail(f"{prefix}.radius", f"the drum (centre y = {cy:g} m, radius {self.radius:g} m) reaches "
                      "below the floor y = 0: raise container.centre or turn domain.floor off")
            if math.hypot(x0 - cx, y0 - cy) + r + dep.jitter >= inner:
                _fail("deposition.drop_point", f"{dep.drop_point}: the discs must be released inside the drum "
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


# --------------------------------------------------------------------------------------------
# The whole configuration
# --------------------------------------------------------------------------------------------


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
        object.__setattr__(self, "gravity", _vector2("gravity", self.gravity))
        for name, section in (("material", Material), ("floor", FloorMaterial), ("deposition", Deposition),
                              ("output", Output), ("numerics", Numerics), ("domain", Domain),
                              ("container", Container)):
            if not isinstance(getattr(self, name), section):
                _fail(name, f"must be a table of keys, got {getattr(self, name)!r}")
        if not isinstance(self.walls, (list, tuple)):
            _fail("walls", f"must be a list of walls ([[walls]] tables), got {self.walls!r}")
        object.__setattr__(self, "walls", tuple(self.walls))
        for k, wall in enumerate(self.walls):
            if not isinstance(wall, Wall):
                _fail(f"walls[{k}]", f"must be a table of keys, got {wall!r}")
        self.material.validate("material")
        self.floor_material.validate("floor")
        _positive("dt", self.dt)
        if self.dt < MIN_DT:
            _fail("dt", f"must be at least {MIN_DT:g} s (a 600-disc run would take 1e10 steps), got {self.dt!r}")
        _is_bool("rotation", self.rotation)
        for key, mat in (("material", self.material), ("floor", self.floor_material)):
            if mat.rolling != "none" and not self.rotation:
                _fail(f"{key}.rolling", f"'{mat.rolling}' acts on the discs' rotation: set rotation = true")
        _one_of("integrator", self.integrator, INTEGRATORS)
        _one_of("gear_corrector", self.gear_corrector, GEAR_CORRECTORS)
        _integer("seed", self.seed, 0)
        _one_of("arch", self.arch, ("cpu", "cuda", "gpu", "vulkan", "metal"))
        self.deposition.validate()
        dep = self.deposition
        if self.domain.floor and dep.drop_point[1] <= dep.diameters.largest / 2:
            _fail("deposition.drop_point", f"h0 = {dep.drop_point[1]} must be above the largest radius "
                  f"(a disc released there would start in the floor)")
        self.output.validate()
        self.numerics.validate()
        for k, wall in enumerate(self.walls):
            wall.validate(f"walls[{k}]", self.material, self.rotation)
        self.domain.validate(self.deposition.diameters.largest, self.numerics.skin)
        self.container.validate(self.material, self.rotation, self.deposition, self.domain)
        self._check_walls_in_period()
        self._check_release_clear()
        self._check_periods()
        self._check_memory()
        check_time_step(self)

    def _check_periods(self) -> None:
        """Every period of the run is at least one time step."""
        dep = self.deposition
        for key, value in (("output.snapshot_every", self.output.snapshot_every),
                           ("deposition.interval", dep.interval),
                           ("deposition.settle_check", dep.settle_check),
                           ("deposition.max_wait", dep.max_wait)):
            if value < self.dt:
                _fail(key, f"must be at least one time step (dt = {self.dt:g} s), got {value!r}")

    def _check_walls_in_period(self) -> None:
        """With a periodic x of length L, every wall stays within [r, L - r] (r the largest
        disc radius) wherever its motion takes it: walls have no periodic image, so a disc
        across x = 0 or x = L from a wall nearer the edge than r would pass through it."""
        length = self.domain.periodic_x
        if not length:
            return
        r = self.deposition.diameters.largest / 2
        n_own = len(self.walls)
        for w, wall in enumerate(self.all_walls):
            key = f"walls[{w}]" if w < n_own else "container"
            if wall.omega:  # it turns about its centre: it sweeps the circle of its farther end
                reach = max(math.dist(wall.a, wall.centre), math.dist(wall.b, wall.centre))
                lo, hi = wall.centre[0] - reach, wall.centre[0] + reach
            else:
                lo, hi = min(wall.a[0], wall.b[0]), max(wall.a[0], wall.b[0])
            drift = wall.velocity[0] * wall.remove_at if wall.velocity[0] else 0.0  # inf: for ever
            lo, hi = lo + min(drift, 0.0), hi + max(drift, 0.0)
            if lo < r or hi > length - r:
                what = f"walls[{w}]" if w < n_own else f"the {self.container.kind}'s wall {w - n_own}"
                _fail(key, f"{what} reaches x from {lo:g} to {hi:g} m; with domain.periodic_x = "
                      f"{length:g} every wall must stay within [{r:g}, {length - r:g}] m (the largest "
                      f"disc radius inside [0, L): walls have no periodic image)")

    def _check_release_clear(self) -> None:
        """A disc of the largest radius released at the drop point (with the jitter) touches no
        wall and no glued disc at t = 0."""
        dep = self.deposition
        reach = dep.diameters.largest / 2 + dep.jitter
        n_own = len(self.walls)
        for w, wall in enumerate(self.all_walls):
            for point in dep.release_points(reach):  # the drop point, or along a line or sieve
                if geometry.distance_to_segment(point, wall.segment) <= reach:
                    which = f"walls[{w}]" if w < n_own else f"the {self.container.kind}'s wall {w - n_own}"
                    key = "deposition.drop_point" if dep.source == "point" else "deposition.source_width"
                    _fail(key, f"{point}: a disc of the largest radius released there would touch "
                          f"{which} ({wall.a} to {wall.b})")
        positions, radii = self.glued_discs
        if len(radii):
            gap = np.hypot(*(positions - np.asarray(dep.drop_point)).T) - radii
            if gap.min() <= reach:
                _fail("deposition.drop_point", f"{dep.drop_point}: a disc of the largest radius released "
                      f"there would touch the glued disc at {tuple(positions[int(gap.argmin())])}")

    def _check_memory(self) -> None:
        """The world's capacity (the discs to drop and a rough bed's glued discs) against
        MAX_MEMORY, and its walls and wall materials against the engine's tables."""
        per_disc = self.numerics.bytes_per_disc()
        glued = self.container.glued_count(self.deposition.drop_point)
        need = (self.deposition.n_discs + glued) * per_disc
        if need > MAX_MEMORY:
            what = f"{self.deposition.n_discs} discs" + (f" and {glued} glued discs of the rough bed" if glued else "")
            _fail("container.rough_diameter" if glued > self.deposition.n_discs else "deposition.n_discs",
                  f"{what} would need about {need / 2**30:.0f} GiB ({per_disc} bytes a disc with these "
                  f"numerics.max_contacts and max_neighbours); at most {MAX_MEMORY // per_disc} discs fit "
                  f"the {MAX_MEMORY // 2**30} GiB allowed")
        walls = self.all_walls
        if len(walls) > MAX_WALLS:
            key = "walls" if len(self.walls) > MAX_WALLS or self.container.kind == "none" else f"container ({self.container.kind})"
            _fail(key, f"{len(self.walls)} walls and {len(walls) - len(self.walls)} container segments: a world "
                       f"holds at most {MAX_WALLS} walls")
        materials = list(dict.fromkeys(w.material.resolve(self.material) for w in walls))
        if len(materials) > MAX_WALL_MATERIALS:
            k = next((k for k, w in enumerate(self.walls)
                      if materials.index(w.material.resolve(self.material)) >= MAX_WALL_MATERIALS), None)
            _fail("container.material" if k is None else f"walls[{k}].material", f"{len(materials)} distinct wall materials: a world holds at most "
                                          f"{MAX_WALL_MATERIALS} (walls of one material share it)")

    # ---- derived values ----------------------------------------------------------------
    @property
    def floor_material(self) -> Material:
        return self.floor.resolve(self.material)

    @property
    def all_walls(self) -> tuple[Wall, ...]:
        """cfg.walls, then the container's segments (with the container's material), in that order."""
        return self.walls + self.container.wall_list(self.deposition.drop_point, self.domain.floor)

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
                _fail(key, f"unknown key; allowed: {', '.join(data)}")
            if isinstance(data[key], dict) and isinstance(value, dict):
                _merge(data[key], value, key)
            elif dataclasses.is_dataclass(value):
                data[key] = _to_dict(value)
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
        for key, value in dotted.items():
            node, parts = data, key.split(".")
            for depth, part in enumerate(parts):
                path = ".".join(parts[: depth + 1])
                name, index = _indexed(part)
                last = depth == len(parts) - 1
                if not isinstance(node, dict) or name not in node:
                    allowed = f"; allowed here: {', '.join(node)}" if isinstance(node, dict) else ""
                    _fail(path if index is None else path.rsplit("[", 1)[0],
                          ("unknown key" if last and index is None else "unknown section") + allowed)
                if index is None:
                    if last:
                        node[name] = value
                    elif isinstance(node[name], list):
                        _fail(path, f"is a list: name an item by its index, e.g. {path}[0].{parts[depth + 1]}")
                    else:
                        node = node[name]
                    continue
                items = node[name]
                if not isinstance(items, list):
                    _fail(path, f"{name} is not a list")
                if index >= len(items):
                    _fail(path, f"no such item: {name} has {len(items)}")
                if last:
                    items[index] = value
                else:
                    node = items[index]
        return Config.from_dict(data)

    # ---- dict / TOML ---------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return _to_dict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Config":
        return _from_dict(cls, data, "")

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
        return write_toml(_without_none(self.to_dict()), path)


# --------------------------------------------------------------------------------------------
# Stability of the time step (docs/MODEL.md section 6)
# --------------------------------------------------------------------------------------------


def check_time_step(cfg: Config) -> laws.TimeStepReport:
    """Refuse a dt that is unstable or unresolved for one contact (at validation)."""
    rep = laws.time_step_report(cfg)
    why = laws.time_step_problem(rep)
    if why and cfg.rotation:
        # a rolling resistance alone can make a contact unstable: name its key, not dt
        for prefix, mat in (("material", cfg.material), ("floor", cfg.floor_material)):
            r_small = cfg.deposition.diameters.smallest / 2
            c_rolling = cfg.dt * laws.rolling_rate(mat, cfg.deposition.mass_of(r_small))
            if c_rolling > C_REFUSE:
                _fail(f"{prefix}.mu_r", f"{mat.mu_r!r} is refused: the {mat.rolling} rolling resistance alone gives "
                      f"the smallest disc stability index C = {c_rolling:.3g} at dt = {cfg.dt:g} s (at most "
                      f"{C_REFUSE}; docs/laws.md section 3): lower mu_r" +
                      (" or eta_r" if mat.rolling == "elastic-plastic" else " or raise eps"))
    if why:
        _fail(
            "dt",
            f"dt = {cfg.dt:g} s is refused: {why}; the shortest collision time is "
            f"{rep.collision_time:.4e} s and the largest dt allowed is {rep.dt_max:.3e} s",
        )
    return rep


def warn_worst_case(cfg: Config) -> laws.TimeStepReport:
    """Warn (not refuse) when the worst case of the size distribution could pass C = 0.30:
    the largest disc surrounded by the smallest, all contacts static. Called when a
    Simulation is created, so that it speaks of the configuration actually run.

    Silent where the worst case is no worse than the paper's own (dt, sizes and masses,
    materials: C = 0.43 from 13 of the smallest static around the largest): the paper's run
    is known to stay far below it (C = 0.17 at most; a run stops with an error above 0.30
    anyway), so every run at its parameters, whatever its friction, is. The remedies named
    are only those that apply to cfg."""
    rep = laws.time_step_report(cfg)
    if rep.c_worst > C_REFUSE and rep.c_worst > _paper_worst_case() * (1 + 1e-9):
        remedies = [f"lower dt (to {cfg.dt * C_REFUSE / rep.c_worst:.2g} s for C <= {C_REFUSE})",
                    "lower material.gamma_t"]
        if cfg.rotation:
            remedies.append("turn rotation off")
        warnings.warn(
            f"dt = {cfg.dt:g} s: the largest disc surrounded by {rep.worst_contacts} of the "
            f"smallest, all contacts static, would have stability index C = {rep.c_worst:.2f} "
            f"(> {C_REFUSE}); the run stops if a disc really gets there. To be safe: "
            f"{', '.join(remedies[:-1])} or {remedies[-1]}.",
            StabilityWarning,
            stacklevel=3,
        )
    return rep


def _paper_worst_case() -> float:
    """The worst-case stability index of the paper's configuration (Config())."""
    return laws.time_step_report(Config()).c_worst


# --------------------------------------------------------------------------------------------
# dict <-> dataclass
# --------------------------------------------------------------------------------------------


def _indexed(part: str) -> tuple[str, int | None]:
    """'walls[2]' -> ('walls', 2); 'mu_s' -> ('mu_s', None)."""
    match = re.fullmatch(r"(\w+)\[(\d+)\]", part)
    return (match[1], int(match[2])) if match else (part, None)


def _to_dict(obj: Any) -> dict[str, Any]:
    out = {}
    for f in fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            out[f.name] = _to_dict(v)
        elif isinstance(v, tuple):
            out[f.name] = [_to_dict(x) if dataclasses.is_dataclass(x) else x for x in v]
        else:
            out[f.name] = v
    return out


def _without_none(data: Any) -> Any:
    """TOML has no null: unset values are left out, also inside lists of tables ([[walls]])."""
    if isinstance(data, dict):
        return {k: _without_none(v) for k, v in data.items() if v is not None}
    if isinstance(data, list):
        return [_without_none(v) for v in data]
    return data


def _merge(target: dict, updates: dict, prefix: str) -> None:
    for key, value in updates.items():
        if key not in target:
            _fail(f"{prefix}.{key}", f"unknown key; allowed: {', '.join(target)}")
        if isinstance(target[key], dict) and isinstance(value, dict):
            _merge(target[key], value, f"{prefix}.{key}")
        else:
            target[key] = value


def _from_dict(cls, data: Any, prefix: str):
    if dataclasses.is_dataclass(data):
        data = _to_dict(data)
    if not isinstance(data, dict):
        _fail(prefix.rstrip(".") or "config", f"must be a table of keys, got {data!r}")
    known = {f.name: f for f in fields(cls)}
    for key in data:
        if key not in known:
            _fail(f"{prefix}{key}", f"unknown key; allowed: {', '.join(known)}")
    for key, f in known.items():
        if key not in data and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            _fail(f"{prefix}{key}", "missing: this key has no default and must be given")
    kwargs = {}
    for key, value in data.items():
        default = known[key].default_factory() if known[key].default_factory is not dataclasses.MISSING else known[key].default
        items = known[key].metadata.get("items")
        if items is not None:
            if not isinstance(value, (list, tuple)):
                _fail(f"{prefix}{key}", f"must be a list of tables ([[{key}]] in TOML), got {value!r}")
            kwargs[key] = tuple(_from_dict(items, v, f"{prefix}{key}[{k}].") for k, v in enumerate(value))
        elif dataclasses.is_dataclass(default):
            kwargs[key] = _from_dict(type(default), value, f"{prefix}{key}.")
        elif isinstance(default, tuple):
            if not isinstance(value, (list, tuple)):
                _fail(f"{prefix}{key}", f"must be a list, got {value!r}")
            kwargs[key] = tuple(value)
        elif isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
            kwargs[key] = float(value)
        else:
            kwargs[key] = value
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        if prefix and not str(exc).startswith(prefix):
            raise ConfigError(f"{prefix}{exc}") from None
        raise
