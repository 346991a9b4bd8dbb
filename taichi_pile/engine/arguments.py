"""The checks of what a user hands the Simulation's methods: step counts, pairs of numbers,
and a world's size against this machine's memory. Each raises one error naming the argument."""

import math

import numpy as np

from .. import geometry, processes
from .errors import CapacityError

# The share of this machine's memory that a world's fields may take: the rest is the OS's,
# Python's, numpy's read-backs and the frame writer's
MEMORY_SHARE = 0.8


def check_machine_memory(capacity: int, bytes_per_disc: int, key: str) -> None:
    """Refuse (CapacityError naming `key`) a world whose fields would not fit this machine's
    memory, before Taichi allocates them (it would fail with its own traceback, or swap)."""
    total = processes.physical_memory()
    need = capacity * bytes_per_disc
    if total and need > MEMORY_SHARE * total:
        raise CapacityError(f"{key}: {capacity} discs need about {need / 2**30:.1f} GiB "
                            f"({bytes_per_disc} bytes a disc), more than {MEMORY_SHARE:.0%} "
                            f"of this machine's {total / 2**30:.1f} GiB; run fewer discs or lower "
                            f"numerics.max_contacts and max_neighbours")


def whole_steps(steps) -> int:
    """A step count as an int: a whole number >= 0 (an integral float is taken), else a
    ValueError naming `steps`."""
    ok = isinstance(steps, (int, np.integer)) and not isinstance(steps, bool)
    if isinstance(steps, (float, np.floating)) and math.isfinite(steps) and float(steps).is_integer():
        ok = True
    if not ok or steps < 0:
        raise ValueError(f"steps: must be a whole number of time steps >= 0, got {steps!r} "
                         f"(advance_time(seconds) takes a time)")
    return int(steps)


def steps_covering(seconds, dt: float) -> int:
    """The steps that cover `seconds` of simulated time: the time over dt, rounded up unless it
    is a whole number to round-off; a ValueError naming `seconds` for what is not a time."""
    if isinstance(seconds, bool) or not isinstance(seconds, (int, float, np.integer, np.floating)) \
            or not math.isfinite(seconds) or seconds < 0:
        raise ValueError(f"seconds: must be a finite time >= 0 (s), got {seconds!r}")
    ratio = float(seconds) / dt
    return round(ratio) if abs(ratio - round(ratio)) <= 1e-9 * max(1.0, ratio) else math.ceil(ratio)


def pair(value, key: str) -> tuple[float, float]:
    """value as a pair of finite floats; a ValueError naming `key` otherwise."""
    try:
        x, y = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{key}: must be a pair of numbers (x, y), got {value!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{key}: must be finite, got ({x}, {y})")
    return x, y


def wall_motion(omega, remove_at, now: float, key: str) -> None:
    """A wall's omega (finite) and remove_at (a time later than now, or inf)."""
    for name, v in (("omega", omega), ("remove_at", remove_at)):
        if not isinstance(v, (int, float)) or isinstance(v, bool) or math.isnan(v) or (name == "omega" and math.isinf(v)):
            raise ValueError(f"{key}.{name}: must be a finite number{' or inf' if name == 'remove_at' else ''}, got {v!r}")
    if remove_at <= now:  # a wall removed before now would never be there
        raise ValueError(f"{key}.remove_at: must be later than now (t = {now:g} s), or inf for a wall "
                         f"that stays; got {remove_at!r}")


def wall_in_period(a, b, velocity, centre, omega: float, duration: float, length: float, radius: float,
                   key: str) -> None:
    """A wall of a periodic x stays within [radius, length - radius] for `duration` s (as the
    configuration's walls must, config/rules.py): walls have no periodic image."""
    lo, hi = geometry.wall_x_reach(a, b, velocity, centre, omega, duration)
    if lo < radius or hi > length - radius:
        raise ValueError(f"{key}: reaches x from {lo:g} to {hi:g} m; with domain.periodic_x = {length:g} "
                         f"every wall must stay within [{radius:g}, {length - radius:g}] m (the largest disc "
                         f"radius inside [0, L): walls have no periodic image)")
