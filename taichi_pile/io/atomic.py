"""Atomic files: every file is written to a temporary name in its own directory and renamed
into place, so an interrupted writer never leaves a half-written file under the real name."""

from __future__ import annotations

import errno
import glob
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from .errors import RunError


# the errors of a file system that cannot take a file: full, over a quota, a file over the size
# limit, read-only, failing. write_atomic raises them as a RunError naming the file.
WRITE_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO)


def write_failure(path: str | Path, exc: OSError) -> str:
    """The words for a file that could not be written: its path and the system's reason,
    e.g. "runs/x/analysis.json: cannot be written (no space left on device)"."""
    reason = exc.strerror or str(exc)
    return f"{path}: cannot be written ({reason[:1].lower() + reason[1:]})"


def publish(tmp: str | Path, path: str | Path) -> None:
    """Rename a finished temporary file onto `path`, with the permissions a new file gets
    (mkstemp makes its files private to the owner)."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)
    os.replace(tmp, path)


def temporary_next_to(path: Path, error: type[Exception], argument: str = "path") -> Path:
    """Create (and so prove writable) a hidden temporary file next to `path`, for a writer
    that renames it onto `path` with publish() once the file is complete. Its name holds this
    process's PID (.NAME.PID.xxxx.partEXT), so that the partial files of a writer that was
    killed are removed at the next start (remove_stale_partials) and a live one's are kept."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_partials(path)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.{os.getpid()}.",
                                   suffix=f".part{path.suffix}")
        os.close(fd)
    except OSError as exc:
        raise error(f"{argument}: cannot write {path} ({exc.strerror or exc})") from None
    return Path(tmp)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # someone else's process
    return True


def remove_stale_partials(path: Path) -> list[Path]:
    """Remove the partial files of `path` (temporary_next_to's) left by writers that are no
    longer running (killed: no handler ran); returns them. Only names with a PID are
    looked at (another file's partials, e.g. NAME.v2's, have none in that place)."""
    removed = []
    for tmp in path.parent.glob(f".{glob.escape(path.stem)}.*.part{glob.escape(path.suffix)}"):
        middle = tmp.name[len(path.stem) + 2:].split(".")
        if len(middle) != 4 or not middle[0].isdigit() or _alive(int(middle[0])):
            continue
        try:
            tmp.unlink()
            removed.append(tmp)
        except OSError:
            pass
    return removed


def write_atomic(path: Path, write, binary: bool) -> None:
    """Write `path` whole or not at all: write(fh) into a temporary file next to it, fsync,
    rename. A file system that cannot take it (WRITE_ERRNOS: a full disk...) raises a RunError
    naming `path`; the temporary file is removed on every way out."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix="." + path.name + ".", suffix=".tmp")
    except OSError as exc:
        if exc.errno in WRITE_ERRNOS:
            raise RunError(write_failure(path, exc)) from None
        raise
    try:
        with os.fdopen(fd, "wb" if binary else "w") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        publish(tmp, path)
    except OSError as exc:
        if exc.errno in WRITE_ERRNOS:
            raise RunError(write_failure(path, exc)) from None
        raise
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_text_atomic(path: Path, text: str) -> None:
    write_atomic(Path(path), lambda fh: fh.write(text), binary=False)


def write_json_atomic(path: Path, data: Any) -> None:
    write_text_atomic(path, json.dumps(data, indent=2) + "\n")


