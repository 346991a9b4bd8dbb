"""The errors a configuration raises, the limits it checks against, and the checks of one value
that every section uses. Each check raises ConfigError naming the dotted key and what is
allowed; none changes a value (dicts.py turns TOML's numbers and lists into the fields' types)."""

from __future__ import annotations

import math
from typing import Any


class ConfigError(ValueError):
    """A configuration value is not allowed. The message names the dotted key."""


class StabilityWarning(UserWarning):
    """The time step may become unstable for some contact arrangements (docs/MODEL.md section 6)."""


def fail(key: str, message: str) -> None:
    raise ConfigError(f"{key}: {message}")


# The largest world a configuration may ask for: the engine's fields take about
# bytes_per_disc(numerics) bytes a disc (numerics.py), and a run may use at most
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


def is_number(value: Any) -> bool:
    """A finite real number (int or float; not a bool, NaN or infinity)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def boolean(key: str, value: Any) -> None:
    if not isinstance(value, bool):
        fail(key, f"must be true or false, got {value!r}")


def integer(key: str, value: Any, minimum: int, maximum: int | None = None) -> None:
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        fail(key, f"must be an integer >= {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        fail(key, f"must be at most {maximum}, got {value!r}")


def positive(key: str, value: Any, maximum: float | None = None) -> None:
    if not is_number(value) or not value > 0:
        fail(key, f"must be a finite positive number, got {value!r}")
    if maximum is not None and value > maximum:
        fail(key, f"must be at most {maximum:g} m, got {value!r}")


def non_negative(key: str, value: Any, maximum: float | None = None) -> None:
    if not is_number(value) or not value >= 0:
        fail(key, f"must be a finite number >= 0, got {value!r}")
    if maximum is not None and value > maximum:
        fail(key, f"must be at most {maximum:g} m, got {value!r}")


def in_range(key: str, value: Any, low: float, high: float, unit: str = "",
             low_open: bool = True, high_open: bool = True) -> None:
    """A finite number in the interval from low to high, each end open or closed."""
    above = is_number(value) and (value > low if low_open else value >= low)
    below = is_number(value) and (value < high if high_open else value <= high)
    if not (above and below):
        interval = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
        fail(key, f"must lie in {interval}{' ' + unit if unit else ''}, got {value!r}")


def vector2(key: str, value: Any) -> None:
    if (not isinstance(value, (list, tuple)) or len(value) != 2
            or not all(is_number(v) for v in value)):
        fail(key, f"must be a pair of finite numbers (x, y), got {value!r}")


def point(key: str, value: Any) -> None:
    """A position: a pair of finite numbers within MAX_DISTANCE of the origin."""
    vector2(key, value)
    if max(map(abs, value)) > MAX_DISTANCE:
        fail(key, f"each coordinate must lie within {MAX_DISTANCE:g} m of the origin, got {tuple(value)}")


def coordinate(key: str, value: Any) -> None:
    """One coordinate: a finite number within MAX_DISTANCE of the origin."""
    if not is_number(value):
        fail(key, f"must be a finite number, got {value!r}")
    if abs(value) > MAX_DISTANCE:
        fail(key, f"must lie within {MAX_DISTANCE:g} m of the origin, got {value!r}")


def finite(key: str, value: Any) -> None:
    if not is_number(value):
        fail(key, f"must be a finite number, got {value!r}")


def time_or_inf(key: str, value: Any, what: str, zero_allowed: bool) -> None:
    """A time in seconds (> 0, or >= 0 with zero_allowed), or inf for for ever."""
    ok = (isinstance(value, (int, float)) and not isinstance(value, bool) and not math.isnan(value)
          and (value >= 0 if zero_allowed else value > 0))
    if not ok:
        fail(key, f"must be a time {'>=' if zero_allowed else '>'} 0 (s), or inf for {what}, got {value!r}")


def one_of(key: str, value: Any, allowed: tuple) -> None:
    if value not in allowed:
        fail(key, f"must be one of {', '.join(map(repr, allowed))}; got {value!r}")
