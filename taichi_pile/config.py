"""Configuration: frozen dataclasses and their validation, nothing else.

This module imports no Taichi. Every value a user can set lives here, with the paper's run as
the default (MODEL.md section 7). Validation happens when a Config is built, so a Config that
exists is a Config that can run; the one error raised names the dotted key and what is allowed.
The physics the checks use (damping from restitution, the stability index) is in laws.py;
reading and writing TOML is in io/toml.py. The module is long (about 580 lines) because every
key a user can set is here, each section a dataclass with its validation, so that the whole
vocabulary of a configuration can be read in one file.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from . import laws
from .io.toml import read_toml, write_toml
from .laws import C_REFUSE, CLIPPED_MIN_RESTITUTION, MIN_STEPS_PER_COLLISION


class ConfigError(ValueError):
    """A configuration value is not allowed. The message names the dotted key."""


class StabilityWarning(UserWarning):
    """The time step may become unstable for some contact arrangements (MODEL.md section 6)."""


# The names a user may choose; what each means lives with the code that implements it
# (engine/integrator.py for the schemes and corrector tables, viz/colours.py for colourings).
INTEGRATORS = ("gear5",)
GEAR_CORRECTORS = ("velocity", "position")
COLOUR_MODES = ("order", "speed", "displacement", "contact_mode", "size", "fixed", "event")


def _fail(key: str, message: str) -> None:
    raise ConfigError(f"{key}: {message}")


# The largest world a configuration may ask for: the engine's fields take about
# bytes_per_disc(numerics) bytes a disc (section Numerics), and a run may use at most
# MAX_MEMORY of them; with the default capacities that is about 17 million discs.
MAX_MEMORY = 32 * 2**30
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


def _one_of(key: str, value: Any, allowed: tuple) -> None:
    if value not in allowed:
        _fail(key, f"must be one of {', '.join(map(repr, allowed))}; got {value!r}")


# --------------------------------------------------------------------------------------------
# Materials
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Material:
    """Contact law parameters (MODEL.md sections 3 and 4).

    k_n, k_t: normal and tangential stiffness (N/m). restitution: the rebound ratio a user
    measures in a binary impact, in (0, 1]; the damping gamma_n is derived from it per pair.
    mu_s, mu_d: static and dynamic friction coefficients (mu_d <= mu_s). eps: stick velocity of
    the epsilon-criterion (m/s). gamma_t: tangential damping (N s/m), or "paper" for
    2 sqrt(m k_t) with m the smaller mass of the pair. clip_normal: no attractive normal force.
    tangential: "stick-slip" (the paper's law, MODEL.md section 4) or "coulomb-spring" (the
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
    """The paper's experiment (MODEL.md section 7).

    Discs are released one by one at drop_point (x0, h0) at rest with a uniform random
    horizontal offset in [-jitter, jitter]. release = "interval": every `interval` seconds;
    "settled": as soon as every disc is at rest (each has a contact, disc or floor, and a
    kinetic energy below `settle_energy` J; tested every `settle_check` s), but never later
    than `max_wait` s after the previous release. After the last release the run goes on until
    the pile has settled by the same test, at most `final_settle_max` seconds.
    Each disc has `mass` (kg), or, if `density` (kg/m^2) is set, m = density pi R^2.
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
        if self.drop_point[1] <= self.diameters.largest / 2:
            _fail(f"{prefix}.drop_point", f"h0 = {self.drop_point[1]} must be above the largest radius")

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
    rebuilt when a disc has moved skin/2. max_neighbours / max_contacts: per-disc capacity of
    the neighbour list and of the contact-history table (a full one raises, never drops).
    kernel_mode: "serial" runs many steps in one kernel launch (deterministic, best for small
    systems on the CPU); "parallel" launches one parallel kernel per phase per step; "auto"
    picks serial up to `parallel_above` discs on the CPU and parallel otherwise (and always
    parallel on a GPU). On a 2-core CPU the two break even at about 100,000 discs
    (`taichi-pile bench`), hence the default; many-core machines may want it lower.
    """

    skin: float = 0.004
    max_neighbours: int = 48
    max_contacts: int = 16
    kernel_mode: str = "auto"
    parallel_above: int = 100_000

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
        the grid's cells (8 per disc, 8 bytes each) and the disc state (about 400 bytes)."""
        return 2 * self.max_contacts * 53 + 4 * self.max_neighbours + 64 + 400


@dataclass(frozen=True)
class Domain:
    floor: bool = True                 # the floor y = 0
    periodic_x: float = 0.0            # L > 0: x is periodic with period L on [0, L); 0: off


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
    domain: Domain = field(default_factory=Domain)

    def __post_init__(self) -> None:
        object.__setattr__(self, "gravity", _vector2("gravity", self.gravity))
        for name, section in (("material", Material), ("floor", FloorMaterial), ("deposition", Deposition),
                              ("output", Output), ("numerics", Numerics)):
            if not isinstance(getattr(self, name), section):
                _fail(name, f"must be a table of keys, got {getattr(self, name)!r}")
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
        self.output.validate()
        self.numerics.validate()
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

    def _check_memory(self) -> None:
        per_disc = self.numerics.bytes_per_disc()
        need = self.deposition.n_discs * per_disc
        if need > MAX_MEMORY:
            _fail("deposition.n_discs",
                  f"{self.deposition.n_discs} discs would need about {need / 2**30:.0f} GiB "
                  f"({per_disc} bytes a disc with these numerics.max_contacts and max_neighbours); "
                  f"at most {MAX_MEMORY // per_disc} discs fit the {MAX_MEMORY // 2**30} GiB allowed")

    # ---- derived values ----------------------------------------------------------------
    @property
    def floor_material(self) -> Material:
        return self.floor.resolve(self.material)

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
        """A new Config from dotted keys, e.g. {"material.mu_s": 0.8} (the CLI's --set)."""
        data = self.to_dict()
        for key, value in dotted.items():
            node, parts = data, key.split(".")
            for depth, part in enumerate(parts[:-1]):
                if not isinstance(node.get(part), dict):
                    _fail(".".join(parts[: depth + 1]), "unknown section")
                node = node[part]
            if parts[-1] not in node:
                _fail(key, f"unknown key; allowed here: {', '.join(node)}")
            node[parts[-1]] = value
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
        return write_toml(self.to_dict(), path)


# --------------------------------------------------------------------------------------------
# Stability of the time step (MODEL.md section 6)
# --------------------------------------------------------------------------------------------


def check_time_step(cfg: Config) -> laws.TimeStepReport:
    """Refuse a dt that is unstable or unresolved for one contact (at validation)."""
    rep = laws.time_step_report(cfg)
    if rep.steps_per_collision < MIN_STEPS_PER_COLLISION or rep.c_single > C_REFUSE:
        why = (
            f"only {rep.steps_per_collision:.1f} steps per collision (at least {MIN_STEPS_PER_COLLISION})"
            if rep.steps_per_collision < MIN_STEPS_PER_COLLISION
            else f"one static contact has stability index C = {rep.c_single:.3f} (at most {C_REFUSE})"
        )
        _fail(
            "dt",
            f"dt = {cfg.dt:g} s is refused: {why}; the shortest collision time is "
            f"{rep.collision_time:.4e} s and the largest dt allowed is {rep.dt_max:.3e} s",
        )
    return rep


def warn_worst_case(cfg: Config) -> laws.TimeStepReport:
    """Warn (not refuse) when the worst case of the size distribution could pass C = 0.30:
    the largest disc surrounded by the smallest, all contacts static. Called when a
    Simulation is created, so that it speaks of the configuration actually run."""
    rep = laws.time_step_report(cfg)
    if rep.c_worst > C_REFUSE:
        warnings.warn(
            f"dt = {cfg.dt:g} s: the largest disc surrounded by {rep.worst_contacts} of the "
            f"smallest, all contacts static, would have stability index C = {rep.c_worst:.2f} "
            f"(> {C_REFUSE}); the run stops if a disc really gets there. Lower dt, gamma_t, "
            f"or turn rotation off to be safe.",
            StabilityWarning,
            stacklevel=3,
        )
    return rep


# --------------------------------------------------------------------------------------------
# dict <-> dataclass
# --------------------------------------------------------------------------------------------


def _to_dict(obj: Any) -> dict[str, Any]:
    out = {}
    for f in fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            out[f.name] = _to_dict(v)
        elif isinstance(v, tuple):
            out[f.name] = list(v)
        else:
            out[f.name] = v
    return out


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
    kwargs = {}
    for key, value in data.items():
        default = known[key].default_factory() if known[key].default_factory is not dataclasses.MISSING else known[key].default
        if dataclasses.is_dataclass(default):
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
