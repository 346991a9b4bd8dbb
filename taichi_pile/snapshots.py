"""Snapshots and snapshot series on disk. Pure numpy: no Taichi here.

A run directory holds

    manifest.json   format, version, config, versions, arch, and one entry per frame
                    (file, time, n_discs, n_contacts), rewritten every few seconds;
                    "complete" is true only after the final state and summary.json exist
    frames/NNNNNN.npz   one compressed frame a snapshot (display precision: float32)
    final.npz       the final state in full precision (float64)
    summary.json    wall time, steps, disc-steps per second, max overlap, discs apart

Every file is written to a temporary name in the same directory and renamed into place, so an
interrupted run never leaves an unreadable frame and never looks complete.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

RUN_FORMAT = "taichi-pile-run"
RUN_FORMAT_VERSION = 1


class RunError(ValueError):
    """A run directory is missing, incomplete or corrupt. The message names the file."""


@dataclass
class Contacts:
    """The live contacts of a snapshot, one row each.

    i, j: disc indices (j = -1 for the floor); normal_force (N, >= 0 when clipped) and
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

    @property
    def n_discs(self) -> int:
        return len(self.radius)

    def kinetic_energy(self) -> float:
        ke = 0.5 * np.sum(self.mass * np.sum(self.velocity**2, axis=1))
        inertia = 0.5 * self.mass * self.radius**2
        return float(ke + 0.5 * np.sum(inertia * self.omega**2))

    # ---- disk -----------------------------------------------------------------------------
    def to_npz(self, path: str | Path, precision: str = "f64") -> None:
        """Write one compressed frame atomically; precision "f32" for display frames."""
        fdt = np.float32 if precision == "f32" else np.float64
        arrays: dict[str, Any] = {"time": np.float64(self.time), "step": np.int64(self.step)}
        for f in fields(self):
            if f.name in ("time", "step", "contacts"):
                continue
            a = np.asarray(getattr(self, f.name))
            arrays[f.name] = a.astype(fdt) if a.dtype.kind == "f" else a
        for f in fields(self.contacts):
            a = np.asarray(getattr(self.contacts, f.name))
            arrays["contact_" + f.name] = a.astype(fdt) if a.dtype.kind == "f" else a
        _atomic(Path(path), lambda fh: np.savez_compressed(fh, **arrays), binary=True)

    @classmethod
    def from_npz(cls, path: str | Path) -> "Snapshot":
        path = Path(path)
        try:
            with np.load(path) as data:
                contacts = Contacts(**{f.name: data["contact_" + f.name] for f in fields(Contacts)})
                kw = {f.name: data[f.name] for f in fields(cls) if f.name not in ("time", "step", "contacts")}
                return cls(time=float(data["time"]), step=int(data["step"]), contacts=contacts, **kw)
        except FileNotFoundError:
            raise RunError(f"{path}: frame file is missing") from None
        except (OSError, KeyError, ValueError, EOFError) as exc:
            raise RunError(f"{path}: not a readable snapshot frame ({exc})") from None


# ---- atomic files -------------------------------------------------------------------------


def publish(tmp: str | Path, path: str | Path) -> None:
    """Rename a finished temporary file onto `path`, with the permissions a new file gets
    (mkstemp makes its files private to the owner)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    os.replace(tmp, path)


def temporary_next_to(path: Path, error: type[Exception], argument: str = "path") -> Path:
    """Create (and so prove writable) a hidden temporary file next to `path`, for a writer
    that renames it onto `path` with publish() once the file is complete."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=f".part{path.suffix}")
        os.close(fd)
    except OSError as exc:
        raise error(f"{argument}: cannot write {path} ({exc.strerror or exc})") from None
    return Path(tmp)


def _atomic(path: Path, write, binary: bool) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="." + path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb" if binary else "w") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        publish(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    _atomic(Path(path), lambda fh: fh.write(text), binary=False)


def write_json_atomic(path: Path, data: Any) -> None:
    write_text_atomic(path, json.dumps(data, indent=2) + "\n")


# ---- run directories -----------------------------------------------------------------------


class RunWriter:
    """Writes a run directory frame by frame.

    The manifest lists the frames written; it is rewritten at most every `manifest_every`
    seconds of wall time (its size grows with the run, so rewriting it after every one of a
    thousand frames would cost more than the frames) and always at the end. An interrupted run
    so lists all but its last few frames, each of them complete and readable.
    """

    def __init__(self, path: str | Path, manifest: dict[str, Any], manifest_every: float = 2.0):
        self.path = Path(path)
        if (self.path / "manifest.json").exists():
            raise RunError(f"{self.path}: a run already exists here; choose another --out or remove it")
        (self.path / "frames").mkdir(parents=True, exist_ok=True)
        self.manifest = dict(manifest, format=RUN_FORMAT, version=RUN_FORMAT_VERSION, complete=False, frames=[])
        self.manifest_every = manifest_every
        self._write_manifest()

    def _write_manifest(self) -> None:
        write_json_atomic(self.path / "manifest.json", self.manifest)
        self._manifest_written = time.monotonic()

    def add_frame(self, snap: Snapshot) -> None:
        name = f"frames/{len(self.manifest['frames']):06d}.npz"
        snap.to_npz(self.path / name, precision="f32")
        self.manifest["frames"].append(
            {"file": name, "time": snap.time, "n_discs": snap.n_discs, "n_contacts": len(snap.contacts)}
        )
        if time.monotonic() - self._manifest_written >= self.manifest_every:
            self._write_manifest()

    def finish(self, final: Snapshot, summary: dict[str, Any]) -> None:
        final.to_npz(self.path / "final.npz", precision="f64")
        write_json_atomic(self.path / "summary.json", summary)
        self.manifest["complete"] = True
        self.manifest["final"] = "final.npz"
        self._write_manifest()


class SnapshotSeries(Sequence):
    """A lazy sequence of the frames of a run: each frame is read when it is indexed."""

    def __init__(self, root: Path, entries: list[dict[str, Any]]):
        self._root = root
        self._entries = entries

    def __len__(self) -> int:
        return len(self._entries)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        return Snapshot.from_npz(self._root / self._entries[k]["file"])

    def __iter__(self) -> Iterator[Snapshot]:
        for k in range(len(self)):
            yield self[k]

    @property
    def times(self) -> np.ndarray:
        return np.array([e["time"] for e in self._entries], dtype=float)


class Run:
    """A run on disk: run.snapshots (lazy), run.final, run.summary, run.config, run.path."""

    def __init__(self, path: str | Path, allow_incomplete: bool = False):
        self.path = Path(path)
        mpath = self.path / "manifest.json"
        if not self.path.is_dir():
            raise RunError(f"{self.path}: no such run directory")
        try:
            self.manifest = json.loads(mpath.read_text())
        except FileNotFoundError:
            raise RunError(f"{mpath}: missing; {self.path} is not a run directory") from None
        except (OSError, json.JSONDecodeError) as exc:
            raise RunError(f"{mpath}: corrupt manifest ({exc})") from None
        if self.manifest.get("format") != RUN_FORMAT:
            raise RunError(f"{mpath}: not a taichi-pile run manifest")
        if not self.manifest.get("complete") and not allow_incomplete:
            raise RunError(f"{self.path}: the run is incomplete (interrupted or still running)")
        self.snapshots = SnapshotSeries(self.path, self.manifest.get("frames", []))

    @property
    def complete(self) -> bool:
        return bool(self.manifest.get("complete"))

    @property
    def config(self):
        from .config import Config

        return Config.from_dict(self.manifest["config"])

    @property
    def final(self) -> Snapshot:
        if self.complete:
            return Snapshot.from_npz(self.path / self.manifest.get("final", "final.npz"))
        if len(self.snapshots) == 0:
            raise RunError(f"{self.path}: the run has no frames yet")
        return self.snapshots[-1]

    @property
    def summary(self) -> dict[str, Any]:
        spath = self.path / "summary.json"
        try:
            return json.loads(spath.read_text())
        except FileNotFoundError:
            raise RunError(f"{spath}: missing (the run is incomplete)") from None
        except (OSError, json.JSONDecodeError) as exc:
            raise RunError(f"{spath}: corrupt ({exc})") from None

    def __repr__(self) -> str:
        return f"Run({str(self.path)!r}, frames={len(self.snapshots)}, complete={self.complete})"


def load_run(path: str | Path, allow_incomplete: bool = False) -> Run:
    """The run stored in `path` (see the module docstring for the layout)."""
    return Run(path, allow_incomplete=allow_incomplete)
