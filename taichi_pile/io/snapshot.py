"""Snapshot and Contacts: the state of every disc at one time, as numpy arrays, and one frame
file (.npz). Pure numpy: no Taichi here."""

from __future__ import annotations

import hashlib
import io
import zipfile
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import write_atomic
from .errors import RunError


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
    species: (N,) each disc's species, an index in its configuration's cfg.species (0 in a
    world of one species; a frame file holds it only when some disc is of another).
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
    species: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.frozen is None:
            self.frozen = np.zeros(len(self.radius), dtype=bool)
        if self.species is None:
            self.species = np.zeros(len(self.radius), dtype=np.int32)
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
            if f.name == "species" and not np.any(self.species):
                continue  # one species: the frame is the file it was before species existed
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
    def from_npz(cls, path: str | Path, digest: dict[str, Any] | None = None) -> "Snapshot":
        """A frame file back; a missing, truncated or corrupt file raises a RunError naming it.
        digest: the size and SHA-256 recorded when it was written (a manifest's entry), checked."""
        path = Path(path)
        data = read_npz(path, "snapshot frame", digest)
        try:
            snap = cls.from_arrays(data)
        except (KeyError, ValueError, TypeError) as exc:
            raise RunError(f"{path}: not a readable snapshot frame ({type(exc).__name__}: {exc})") from None
        snap._check_shapes(path)
        return snap

    def _check_shapes(self, path: Path) -> None:
        """Every per-disc array of one length N, every contact array of one length M: a file
        that decodes but does not hold one consistent state is refused, naming it."""
        n, m = self.n_discs, len(self.contacts)
        per_disc = {"radius": (n,), "position": (n, 2), "velocity": (n, 2), "force": (n, 2), "angle": (n,), "omega": (n,),
                    "mass": (n,), "order": (n,), "frozen": (n,), "species": (n,)}
        for name, shape in per_disc.items():
            if np.shape(getattr(self, name)) != shape:
                raise RunError(f"{path}: not a readable snapshot frame ({name} has shape "
                               f"{np.shape(getattr(self, name))}, expected {shape})")
        for f in fields(self.contacts):
            if np.shape(getattr(self.contacts, f.name)) != (m,):
                raise RunError(f"{path}: not a readable snapshot frame (contact_{f.name} has shape "
                               f"{np.shape(getattr(self.contacts, f.name))}, expected ({m},))")
        if len(self.wall_active) != len(self.walls):
            raise RunError(f"{path}: not a readable snapshot frame (wall_active and walls differ in length)")

    @classmethod
    def from_arrays(cls, data) -> "Snapshot":
        """The snapshot of a frame's arrays (`npz_arrays`, or an open .npz file), by name."""
        contacts = Contacts(**{f.name: data["contact_" + f.name] for f in fields(Contacts)})
        # frames written before walls existed have no frozen/walls/floor, and a frame of one
        # species none: the defaults
        kw = {f.name: data[f.name] for f in fields(cls)
              if f.name not in ("time", "step", "contacts", "floor") and f.name in data}
        floor = bool(data["floor"]) if "floor" in data else True
        return cls(time=float(data["time"]), step=int(data["step"]), contacts=contacts, floor=floor, **kw)


def read_npz(path: Path, what: str, digest: dict[str, Any] | None = None) -> dict[str, np.ndarray]:
    """Every array of an .npz file, decoded now; a missing file, or one that is truncated or
    corrupt (zip, compression, CRC or array header), raises a RunError naming it. Any failure
    while decoding means the file is bad: zipfile, zlib and numpy each raise their own kinds
    (BadZipFile, zlib.error, ValueError, EOFError, NotImplementedError, TypeError, ...).
    digest: {"bytes", "sha256"} recorded when the file was written; a file that decodes but
    differs from it (damage the zip's CRC does not cover) is refused too."""
    try:
        raw = Path(path).read_bytes()
        with np.load(io.BytesIO(raw), allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise RunError(f"{path}: {what} file is missing") from None
    except IsADirectoryError:
        raise RunError(f"{path}: is a directory, not a {what} file") from None
    except MemoryError:
        raise RunError(f"{path}: not a readable {what} file (it declares more data than fits in memory)") from None
    except Exception as exc:  # noqa: BLE001 (see the docstring)
        raise RunError(f"{path}: not a readable {what} file, truncated or corrupt "
                       f"({type(exc).__name__}: {exc})") from None
    if isinstance(digest, dict) and "sha256" in digest:
        if len(raw) != digest.get("bytes") or hashlib.sha256(raw).hexdigest() != digest["sha256"]:
            raise RunError(f"{path}: damaged {what} file ({len(raw)} bytes; its size or checksum "
                           f"differs from the one recorded when it was written)")
    return arrays


# a fixed date in every zip entry, so that one state always gives the same bytes (the run's
# manifest records each frame's checksum, and a resumed run rewrites frames identically)
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


def _savez_compressed(fh, arrays: dict[str, np.ndarray]) -> None:
    """np.savez_compressed, but without the time of writing in the file."""
    with zipfile.ZipFile(fh, mode="w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as zf:
        for name, value in arrays.items():
            info = zipfile.ZipInfo(name + ".npy", date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            with zf.open(info, "w", force_zip64=True) as entry:
                np.lib.format.write_array(entry, np.asanyarray(value), allow_pickle=False)


def write_npz(path: str | Path, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
    """Write the arrays of one frame file (Snapshot.npz_arrays) compressed and atomically:
    a temporary file, fsync, rename. The same arrays always give the same bytes. Returns the
    file's size and SHA-256 (file_digest), from the bytes written."""
    buffer = io.BytesIO()
    _savez_compressed(buffer, arrays)
    data = buffer.getvalue()
    write_atomic(Path(path), lambda fh: fh.write(data), binary=True)
    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def file_digest(path: str | Path) -> dict[str, Any]:
    """The size and SHA-256 of a file, as a run's manifest records them for each frame."""
    data = Path(path).read_bytes()
    return {"bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}
