"""Run directories on disk: the writer of a run and its reader. Pure numpy: no Taichi here.

A run directory holds

    manifest.json   format, version, config, versions, arch, and one entry per frame
                    (file, time, n_discs, n_contacts, and once written its bytes and sha256),
                    rewritten every few seconds; "complete" is true only after the final
                    state and summary.json exist; "checksum" seals its own content
    frames/NNNNNN.npz   one compressed frame a snapshot (display precision: float32)
    final.npz       the final state in full precision (float64)
    summary.json    wall time, steps, disc-steps per second, max overlap, discs apart
    timeseries.csv  one row a frame (analysis/timeseries.py), appended as the frames are written;
                    the manifest's "timeseries_digest" holds the size and sha256 of the file as it
                    was at the last checkpoint and, once complete, at the end (a file appended to
                    as the run goes has no digest before all its rows are in: a checkpoint's
                    covers the rows of the frames it lists, which a resumed run keeps)

Every file is written to a temporary name in the same directory and renamed into place, so an
interrupted run never leaves an unreadable frame and never looks complete. With
background=True a helper process writes the frames and the manifest (io/frame_writer.py), in
the order they are handed over: a manifest never lists a frame that is not on disk.

The reader checks what it reads (a frame's size and SHA-256, the manifest's and summary's
checksums, timeseries.csv's digest when Run.timeseries reads it) and raises a RunError
naming a damaged file. Writers hold the directory's lock
(io/lock.py).
frame_hook: called as hook(frame_path, arrays) after each frame is written, in the process
that writes it (the time series' recorder: this layer only hands it the arrays).
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path
from typing import Any, Iterator, Sequence

import numpy as np

from .atomic import write_json_atomic
from .frame_writer import FrameWorker, SyncFiles
from .snapshot import RunError, Snapshot, file_digest, write_npz

RUN_FORMAT = "taichi-pile-run"
RUN_FORMAT_VERSION = 1
TIMESERIES = "timeseries.csv"  # its rows: analysis/timeseries.py


class RunWriter:
    """Writes a run directory frame by frame.

    The manifest lists the frames written; it is rewritten at most every `manifest_every`
    seconds of wall time (its size grows with the run, so rewriting it after every one of a
    thousand frames would cost more than the frames) and always at the end. An interrupted run
    so lists all but its last few frames, each of them complete and readable.

    background: frames and manifest are written by a helper process (io/frame_writer.py), so
    that compressing them overlaps the simulation; drain() waits until they are on disk (a
    checkpoint does before it records the manifest), finish() and close() end the helper.
    Use the writer as a context manager (or call close()) so the helper ends on every path.
    """

    def __init__(self, path: str | Path, manifest: dict[str, Any], manifest_every: float = 2.0,
                 background: bool = False, frame_hook=None):
        self.path = Path(path)
        if (self.path / "manifest.json").exists():
            raise RunError(f"{self.path}: a run already exists here; write to another directory or replace it "
                           f"(tp.deposit(..., overwrite=True); taichi-pile run --overwrite)")
        (self.path / "frames").mkdir(parents=True, exist_ok=True)
        self.manifest = dict(manifest, format=RUN_FORMAT, version=RUN_FORMAT_VERSION, complete=False, frames=[])
        self.manifest_every = manifest_every
        self.files = FrameWorker(hook=frame_hook) if background else SyncFiles(hook=frame_hook)
        self._write_manifest()

    @classmethod
    def reopen(cls, path: str | Path, manifest: dict[str, Any], manifest_every: float = 2.0,
               background: bool = False, frame_hook=None) -> "RunWriter":
        """A writer that goes on with an interrupted run in `path` from `manifest` (the one a
        checkpoint holds: frames written after it are written again, under the same names)."""
        writer = cls.__new__(cls)
        writer.path = Path(path)
        writer.manifest = dict(manifest)
        check_timeseries(writer.path / TIMESERIES, manifest.get("timeseries_digest"), whole=False,
                         remedy="; delete it and resume again: the rows of the frames the checkpoint "
                                "lists are made again from those frames")
        writer.manifest_every = manifest_every
        writer.files = FrameWorker(hook=frame_hook) if background else SyncFiles(hook=frame_hook)
        writer._write_manifest()
        return writer

    def __enter__(self) -> "RunWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _write_manifest(self) -> None:
        self._record_digests()
        self.files.write_json(self.path / "manifest.json", sealed(self.manifest))
        self._manifest_written = time.monotonic()

    def drain(self) -> None:
        """Wait until every frame handed over is on disk (raises a failure to write one);
        the manifest then holds the size and checksum of each, and of timeseries.csv, whose
        rows the frame hook has then appended for every one of those frames."""
        self.files.drain()
        self._record_digests()
        path = self.path / TIMESERIES
        if path.is_file():
            self.manifest["timeseries_digest"] = file_digest(path)

    def _record_digests(self) -> None:
        """Each frame's size and SHA-256 into its manifest entry, once its writer has reported
        it (a checkpoint's manifest, taken after drain(), has them all: --resume checks them)."""
        for entry in self.manifest["frames"]:
            if "sha256" not in entry:
                digest = self.files.digests.pop(str(self.path / entry["file"]), None)
                if digest is None:
                    continue
                entry.update(digest)

    def close(self) -> None:
        """End the helper process, if any, after it has written what it holds."""
        self.files.close()

    @property
    def frame_count(self) -> int:
        return len(self.manifest["frames"])

    @property
    def last_frame_time(self) -> float | None:
        """The simulated time of the newest frame written, or None before the first."""
        frames = self.manifest["frames"]
        return frames[-1]["time"] if frames else None

    def add_frame(self, snap: Snapshot) -> None:
        name = f"frames/{len(self.manifest['frames']):06d}.npz"
        self.files.write_npz(self.path / name, snap.npz_arrays(precision="f32"))
        self.manifest["frames"].append(
            {"file": name, "time": snap.time, "n_discs": snap.n_discs, "n_contacts": len(snap.contacts)}
        )
        if time.monotonic() - self._manifest_written >= self.manifest_every:
            self._write_manifest()

    def finish(self, final: Snapshot, summary: dict[str, Any]) -> None:
        self.drain()  # every frame on disk before the run can look complete
        self.manifest["final_digest"] = write_npz(self.path / "final.npz", final.npz_arrays(precision="f64"))
        write_json_atomic(self.path / "summary.json", sealed(summary))
        self.manifest["complete"] = True
        self.manifest["final"] = "final.npz"
        write_json_atomic(self.path / "manifest.json", sealed(self.manifest))
        self.close()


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
        entry = self._entries[k]
        return Snapshot.from_npz(self._root / entry["file"], digest=entry)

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
        except (OSError, ValueError) as exc:  # JSONDecodeError and UnicodeDecodeError
            raise RunError(f"{mpath}: corrupt manifest ({exc})") from None
        if not isinstance(self.manifest, dict) or self.manifest.get("format") != RUN_FORMAT:
            raise RunError(f"{mpath}: not a taichi-pile run manifest")
        self.manifest = unsealed(self.manifest, mpath)
        _check_manifest(self.manifest, mpath)
        if not self.manifest.get("complete") and not allow_incomplete:
            raise RunError(f"{self.path}: the run is incomplete (interrupted or still running)")
        self.snapshots = SnapshotSeries(self.path, self.manifest.get("frames", []))

    @property
    def complete(self) -> bool:
        return bool(self.manifest.get("complete"))

    @property
    def config(self):
        from ..config import Config, ConfigError

        try:
            return Config.from_dict(self.manifest["config"])
        except ConfigError as exc:
            raise RunError(f"{self.path / 'manifest.json'}: its configuration is not valid ({exc})") from None

    @property
    def final(self) -> Snapshot:
        if self.complete:
            return Snapshot.from_npz(self.path / self.manifest.get("final", "final.npz"),
                                     digest=self.manifest.get("final_digest"))
        if len(self.snapshots) == 0:
            raise RunError(f"{self.path}: the run has no frames yet")
        return self.snapshots[-1]

    @property
    def summary(self) -> dict[str, Any]:
        spath = self.path / "summary.json"
        try:
            summary = json.loads(spath.read_text())
        except FileNotFoundError:
            raise RunError(f"{spath}: missing (the run is incomplete)") from None
        except (OSError, ValueError) as exc:  # JSONDecodeError and UnicodeDecodeError
            raise RunError(f"{spath}: corrupt ({exc})") from None
        if not isinstance(summary, dict):
            raise RunError(f"{spath}: corrupt (not a JSON table)")
        return unsealed(summary, spath)

    @property
    def timeseries(self) -> np.ndarray:
        """timeseries.csv as a numpy structured array, a row a frame: run.timeseries["time"],
        run.timeseries["kinetic_energy"], ... (the columns: analysis/timeseries.py). Counts are
        integers, the rest float64 (NaN where a measure has no value, e.g. no pile yet).
        Read on demand, not by load_run, and checked against the digest the manifest recorded
        (a damaged file raises a RunError naming it)."""
        path = self.path / TIMESERIES
        check_timeseries(path, self.manifest.get("timeseries_digest"), whole=self.complete)
        return read_csv_table(path)

    def __repr__(self) -> str:
        return f"Run({str(self.path)!r}, frames={len(self.snapshots)}, complete={self.complete})"


def check_timeseries(path: Path, digest: dict[str, Any] | None, whole: bool, remedy: str = "") -> None:
    """Raise a RunError naming `path` (a run's timeseries.csv) if it is not what `digest` (the
    manifest's timeseries_digest: size and SHA-256) says. whole: the file must be exactly that
    (a complete run); else the digest covers its first `bytes` bytes, the rows up to the last
    checkpoint, and a run that went on since has appended more. Without a digest (a run made
    before runs recorded one, or a file written by `analyze`) or a file there is nothing to
    check (read_csv_table names a missing file)."""
    if digest is None:
        return
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        return
    except OSError as exc:
        raise RunError(f"{path}: cannot be read ({exc})") from None
    size = int(digest["bytes"])
    if len(data) < size or (whole and len(data) != size):
        why = f"{len(data)} bytes, {size} when the run recorded it"
    elif hashlib.sha256(data[:size]).hexdigest() != digest["sha256"]:
        why = "its content does not match the sha256 that manifest.json recorded"
    else:
        return
    raise RunError(f"{path}: damaged ({why}){remedy}")


def _canonical_digest(data: dict) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def sealed(data: dict[str, Any]) -> dict[str, Any]:
    """`data` with a "checksum": the SHA-256 of its canonical JSON. A JSON file damaged so that
    it still parses (a digit changed in a time, a frame's name) is then refused, not believed."""
    return dict(data, checksum=_canonical_digest(data))


def unsealed(data: dict[str, Any], path: Path) -> dict[str, Any]:
    """`data` read back without its checksum, after checking it (files written before there
    was one have none)."""
    if "checksum" not in data:
        return data
    data = dict(data)
    checksum = data.pop("checksum")
    if checksum != _canonical_digest(data):
        raise RunError(f"{path}: corrupt (its content does not match its checksum)")
    return data


def _check_manifest(manifest: dict, mpath: Path) -> None:
    """The manifest's parts that the readers use, each of its type: a damaged manifest that is
    still JSON is refused here, naming it, not later with a KeyError."""
    def bad(what: str) -> RunError:
        return RunError(f"{mpath}: corrupt manifest ({what})")

    frames = manifest.get("frames", [])
    if not isinstance(frames, list):
        raise bad("frames is not a list")
    for k, e in enumerate(frames):
        if not (isinstance(e, dict) and isinstance(e.get("file"), str)
                and isinstance(e.get("time"), (int, float)) and not isinstance(e.get("time"), bool)):
            raise bad(f"frames[{k}] is not a frame entry with a file and a time")
    if not isinstance(manifest.get("config"), dict):
        raise bad("config is not a table")
    if not isinstance(manifest.get("final", "final.npz"), str):
        raise bad("final is not a file name")
    digest = manifest.get("timeseries_digest", {"bytes": 0, "sha256": ""})
    if not (isinstance(digest, dict) and isinstance(digest.get("bytes"), int) and not isinstance(digest["bytes"], bool)
            and digest["bytes"] >= 0 and isinstance(digest.get("sha256"), str)):
        raise bad("timeseries_digest is not a size and a sha256")


def load_run(path: str | Path, allow_incomplete: bool = False) -> Run:
    """The run stored in `path` (see the module docstring for the layout)."""
    return Run(path, allow_incomplete=allow_incomplete)


def read_csv_table(path: Path) -> np.ndarray:
    """A numeric CSV with a header line as a structured array: a column of integers only as
    int64, any other as float64. A last line without its newline (a writer stopped in the
    middle of it) is left out."""
    try:
        lines = Path(path).read_text().splitlines(keepends=True)
    except FileNotFoundError:
        raise RunError(f"{path}: missing (`taichi-pile analyze {Path(path).parent}` writes it)") from None
    if lines and not lines[-1].endswith("\n"):
        lines.pop()
    if not lines:
        raise RunError(f"{path}: empty (no header line)")
    names = lines[0].strip().split(",")
    try:
        cells = [line.strip().split(",") for line in lines[1:] if line.strip()]
        if any(len(c) != len(names) for c in cells):
            raise ValueError("a row with the wrong number of columns")
        columns = list(zip(*cells)) if cells else [() for _ in names]
        arrays = []
        for col in columns:
            try:
                arrays.append(np.array([int(v) for v in col], dtype=np.int64))
            except ValueError:
                arrays.append(np.array([float(v) for v in col], dtype=np.float64))
    except ValueError as exc:
        raise RunError(f"{path}: not a readable table ({exc})") from None
    table = np.zeros(len(cells), dtype=[(n, a.dtype) for n, a in zip(names, arrays)])
    for n, a in zip(names, arrays):
        table[n] = a
    return table
