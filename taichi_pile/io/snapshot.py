"""Snapshot and Contacts: the state of every disc at one time, as numpy arrays, and one frame
file (.npz). Pure numpy: no Taichi here."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import write_atomic


class RunError(ValueError):
    """A run directory or frame file is missing, incomplete or corrupt. The message names the file."""


@dataclass
class Contacts:
    """The live contacts of a snapshot, one row each.

    i, j: disc indices (j = -1 for the floor, j = -2 - w for wall w of Snapshot.walls);
    normal_force (N, >= 0 when clipped) and
    tangential_force (N, along t = (-n_y, n_x) with n from j to i); overlap delta_n (m);
    static: True for a static (sticking) contact; delta_t: the static tangential displacement (m).
    """

    i: np.ndarray
    j: np.ndarray
    normal_force: np.ndarray
    tangential_force: np.ndarray
    overlap: np.ndarray
    static: np.ndarray
    delta_t: np.ndarray

    @classmethod
    def empty(cls) -> "Contacts":
        z = np.zeros(0)
        zi = np.zeros(0, dtype=np.int32)
        return cls(zi, zi.copy(), z, z.copy(), z.copy(), np.zeros(0, dtype=bool), z.copy())

    def __len__(self) -> int:
        return len(self.i)


@dataclass
class Snapshot:
    """The state of every disc at one time, as numpy arrays (N discs, M contacts).

    position, velocity, force: (N, 2); angle, omega, radius, mass: (N,); order: (N,) drop order
    (0 first). force is the total contact force on each disc (gravity not included).
    frozen: (N,) True for a glued disc (it never moves and takes part in contacts).
    walls: (W, 4) every wall segment where it is at this time, (a_x, a_y, b_x, b_y), in the
    simulation's wall order (contact j = -2 - w is wall w); wall_active: (W,) False once a
    wall has been removed (an opened gate). floor: whether the floor y = 0 is there.
    """

    time: float
    position: np.ndarray
    velocity: np.ndarray
    angle: np.ndarray
    omega: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    order: np.ndarray
    force: np.ndarray
    contacts: Contacts = field(default_factory=Contacts.empty)
    step: int = 0
    frozen: np.ndarray | None = None
    walls: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    wall_active: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    floor: bool = True

    def __post_init__(self) -> None:
        if self.frozen is None:
            self.frozen = np.zeros(len(self.radius), dtype=bool)
        self.walls = np.asarray(self.walls, dtype=float).reshape(-1, 4)
        self.wall_active = np.asarray(self.wall_active, dtype=bool).reshape(-1)
        self.floor = bool(self.floor)

    @property
    def n_discs(self) -> int:
        return len(self.radius)

    def kinetic_energy(self) -> float:
        ke = 0.5 * np.sum(self.mass * np.sum(self.velocity**2, axis=1))
        inertia = 0.5 * self.mass * self.radius**2
        return float(ke + 0.5 * np.sum(inertia * self.omega**2))

    # ---- disk -----------------------------------------------------------------------------
    def npz_arrays(self, precision: str = "f64") -> dict[str, np.ndarray]:
        """The arrays of this snapshot's frame file, by name; precision "f32" for display frames."""
        fdt = np.float32 if precision == "f32" else np.float64
        arrays: dict[str, Any] = {"time": np.float64(self.time), "step": np.int64(self.step),
                                  "floor": np.bool_(self.floor)}
        for f in fields(self):
            if f.name in ("time", "step", "contacts", "floor"):
                continue
            a = np.asarray(getattr(self, f.name))
            arrays[f.name] = a.astype(fdt) if a.dtype.kind == "f" else a
        for f in fields(self.contacts):
            a = np.asarray(getattr(self.contacts, f.name))
            arrays["contact_" + f.name] = a.astype(fdt) if a.dtype.kind == "f" else a
        return arrays

    def to_npz(self, path: str | Path, precision: str = "f64") -> None:
        """Write one compressed frame atomically; precision "f32" for display frames."""
        write_npz(path, self.npz_arrays(precision))

    @classmethod
    def from_npz(cls, path: str | Path) -> "Snapshot":
        path = Path(path)
        try:
            with np.load(path) as data:
                return cls.from_arrays(data)
        except FileNotFoundError:
            raise RunError(f"{path}: frame file is missing") from None
        except (OSError, KeyError, ValueError, EOFError) as exc:
            raise RunError(f"{path}: not a readable snapshot frame ({exc})") from None

    @classmethod
    def from_arrays(cls, data) -> "Snapshot":
        """The snapshot of a frame's arrays (`npz_arrays`, or an open .npz file), by name."""
        contacts = Contacts(**{f.name: data["contact_" + f.name] for f in fields(Contacts)})
        # frames written before walls existed have no frozen/walls/floor: the defaults
        kw = {f.name: data[f.name] for f in fields(cls)
              if f.name not in ("time", "step", "contacts", "floor") and f.name in data}
        floor = bool(data["floor"]) if "floor" in data else True
        return cls(time=float(data["time"]), step=int(data["step"]), contacts=contacts, floor=floor, **kw)


def write_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> None:
    """Write the arrays of one frame file (Snapshot.npz_arrays) compressed and atomically:
    a temporary file, fsync, rename."""
    write_atomic(Path(path), lambda fh: np.savez_compressed(fh, **arrays), binary=True)
