"""The files of a run directory written by a helper process, so that compressing and syncing
a frame (a few ms) overlaps the stepping that follows it.

A run hands each file over as it would write it (the arrays of a frame, the data of a JSON
file); the helper writes them one after the other in the order handed over, each exactly as
the run's own process would (snapshot.write_npz, atomic.write_json_atomic: a temporary
file, fsync, rename), so a file is on disk before any later one, a manifest included. At most
`max_pending` files wait for the helper; handing over one more waits until one is written,
so memory stays bounded when the disk is slow.

The first file the helper cannot write stops it: it writes nothing after that (so no manifest
can list a missing frame) and the next call in the run's process (write_*, drain) raises a
RunError naming the file. SIGINT and SIGTERM do not stop the helper (Ctrl-C in a terminal
reaches the whole process group); it ends when close() asks, or when the run's process is
gone. SyncFiles writes in the calling process, through the same methods.
"""

from __future__ import annotations

import signal
import warnings
from pathlib import Path
from typing import Any

from .. import processes
from .atomic import write_json_atomic
from .snapshot import RunError, write_npz

_WRITERS = {"npz": write_npz, "json": write_json_atomic}


class SyncFiles:
    """Writes each file at once, in the calling process; hook(path, arrays) after each .npz."""

    def __init__(self, hook=None):
        self.hook = hook
        self.digests: dict[str, dict] = {}  # each .npz written: its size and SHA-256, by path

    def write_npz(self, path: Path, arrays: dict) -> None:
        self.digests[str(path)] = write_npz(path, arrays)
        if self.hook is not None:
            self.hook(path, arrays)

    def write_json(self, path: Path, data: Any) -> None:
        write_json_atomic(path, data)

    def drain(self) -> None:
        pass

    def close(self) -> None:
        pass


class FrameWorker:
    """Writes the files handed to it in a helper process (see the module docstring).
    hook: a picklable callable, hook(path, arrays), that the helper calls after each .npz it
    writes (its failure counts as that file's)."""

    def __init__(self, max_pending: int = 8, hook=None):
        self.max_pending = max(1, int(max_pending))
        self._conn, child = processes.context().Pipe(duplex=True)
        self._process = processes.start(_serve, (child, hook), "taichi-pile frame writer")
        child.close()  # so that a helper that dies shows as the end of the pipe
        self._pending: list[str] = []  # the files handed over and not yet reported written
        self.digests: dict[str, dict] = {}  # each .npz reported written: its size and SHA-256
        self._failure: str | None = None  # the first failure, once it has been raised
        self._closed = False

    def write_npz(self, path: Path, arrays: dict) -> None:
        self._submit("npz", path, arrays)

    def write_json(self, path: Path, data: Any) -> None:
        self._submit("json", path, data)

    def drain(self) -> None:
        """Wait until every file handed over is on disk; raise the first failure."""
        while self._pending:
            self._collect_one()

    def close(self) -> None:
        """Let the helper write what it holds, then end it. A failure not raised yet is
        warned about (close runs on the way out of an error too; it must not hide that)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._conn.send(None)
            while self._pending:
                self._collect_one()
        except RunError as exc:
            warnings.warn(str(exc), RuntimeWarning, stacklevel=2)
        except OSError:
            pass  # the helper is gone already
        finally:
            processes.stop(self._process, timeout=60.0)
            self._conn.close()

    # ---- the run's side of the pipe ----------------------------------------------------------
    def _submit(self, kind: str, path: Path, data: Any) -> None:
        if self._failure is not None:
            raise RunError(self._failure)
        if self._closed:
            raise RunError(f"{path}: the frame writer is closed")
        while self._pending and self._conn.poll():  # reports that have come in, without waiting
            self._collect_one()
        while len(self._pending) >= self.max_pending:  # the helper is behind: wait for it
            self._collect_one()
        try:
            self._conn.send((kind, str(path), data))
        except OSError:
            self._gone(str(path))
        self._pending.append(str(path))

    def _collect_one(self) -> None:
        try:
            report = self._conn.recv()
        except (EOFError, OSError):
            self._gone(self._pending[0] if self._pending else "the run directory")
        status, path, detail = report
        self._pending.pop(0)
        if status == "failed":  # a RunError's words name the file already (a full disk...)
            self._failure = (f"{detail}; the run stops here" if detail.startswith(f"{path}: ") else
                             f"{path}: could not be written ({detail}); the run stops here")
            raise RunError(self._failure)
        if status == "written" and detail is not None:
            self.digests[path] = detail
        if status == "skipped" and self._failure is None:  # the failure itself was lost
            self._failure = f"{path}: not written (the frame writer stopped after a failure)"
            raise RunError(self._failure)

    def _gone(self, path: str):
        self._process.join(1.0)
        self._failure = (f"{path}: not written: the frame writer process ended unexpectedly "
                         f"(exit code {self._process.exitcode}); this file and any after it are missing")
        raise RunError(self._failure) from None


def _serve(conn, hook=None) -> None:
    """The helper: write each file received (and hand each .npz to the hook), report it,
    until None or the end of the pipe."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)
    failed = False
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        kind, path, data = job
        if failed:
            conn.send(("skipped", path, None))
            continue
        try:
            digest = _WRITERS[kind](Path(path), data)  # an .npz's size and SHA-256, else None
            if kind == "npz" and hook is not None:
                hook(Path(path), data)
        except BaseException as exc:  # the run's process decides what a failure means
            failed = True
            conn.send(("failed", path, str(exc) if isinstance(exc, RunError) else f"{type(exc).__name__}: {exc}"))
        else:
            conn.send(("written", path, digest))
