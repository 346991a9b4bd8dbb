"""One writer per run directory: an OS lock (fcntl.flock) on a hidden file in the directory,
held for as long as a process writes there (a run, a resume, an --overwrite, an analysis, a
report).

flock belongs to the open file, so the kernel drops the lock of a process that dies however it
dies (SIGKILL included): a lock file left behind by a dead process is simply taken over, its
PID overwritten. The file holds the PID of its holder, so that a refused writer can say which
process has the directory. Within one process the lock is re-entrant (the CLI takes it before
an --overwrite empties the directory, and the run it starts takes it again): two flocks of one
process on two open files of one path would refuse each other.

The holder removes the file when it lets go, while still holding the lock; a process that
locked a file which was removed meanwhile (it opened it just before) sees that the path no
longer leads to its file and starts over, so two processes never both hold the directory.
"""

from __future__ import annotations

import fcntl
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from .snapshot import RunError

LOCK_FILE = ".taichi-pile.lock"

# directory (resolved) -> [fd, depth] of the locks this process holds
_HELD: dict[str, list[int]] = {}


def holder(directory: str | Path) -> int | None:
    """The PID written in the directory's lock file (its holder, or its last one), if any."""
    try:
        return int((Path(directory) / LOCK_FILE).read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def _refused(directory: Path, what: str) -> RunError:
    pid = holder(directory)
    who = f"process {pid}" if pid is not None else "another process"
    return RunError(f"{directory}: in use by {who} (it holds {directory / LOCK_FILE}); "
                    f"cannot {what} until it ends")


def acquire(directory: str | Path, what: str = "write here") -> None:
    """Lock `directory` (which must exist) for this process; raise a RunError naming it and the
    holder's PID when another process has it. `what` says what was refused, for the message."""
    directory = Path(directory)
    key = os.path.realpath(directory)
    if key in _HELD:
        _HELD[key][1] += 1
        return
    path = directory / LOCK_FILE
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        except FileNotFoundError:
            raise RunError(f"{directory}: no such directory") from None
        except OSError as exc:
            raise RunError(f"{directory}: cannot write into the run directory "
                           f"({exc.strerror or exc}); cannot {what}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise _refused(directory, what) from None
        try:
            same = os.fstat(fd).st_ino == os.stat(path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # the holder removed the file after we opened it: lock the new one
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
    except OSError as exc:  # a full disk: not even the PID fits; the lock file goes again
        try:
            os.unlink(path)  # still locked by this process: no other holds this file
        except OSError:
            pass
        os.close(fd)
        raise RunError(f"{directory}: cannot write into the run directory "
                       f"({exc.strerror or exc}); cannot {what}") from None
    _HELD[key] = [fd, 1]


def release(directory: str | Path) -> None:
    """Let go of a lock taken with acquire (the outermost release removes the file)."""
    directory = Path(directory)
    key = os.path.realpath(directory)
    held = _HELD.get(key)
    if held is None:
        return
    held[1] -= 1
    if held[1] > 0:
        return
    del _HELD[key]
    try:
        os.unlink(directory / LOCK_FILE)  # still locked: no other process holds this file now
    except OSError:
        pass
    os.close(held[0])


def held(directory: str | Path) -> bool:
    """Whether this process holds the lock of `directory`."""
    return os.path.realpath(directory) in _HELD


@contextmanager
def locked(directory: str | Path, what: str = "write here") -> Iterator[None]:
    """Hold the lock of `directory` for the body (see acquire)."""
    acquire(directory, what)
    try:
        yield
    finally:
        release(directory)


def empty(directory: str | Path) -> None:
    """Remove everything in a run directory but its lock file, which the caller holds (an
    overwrite: the directory stays locked throughout)."""
    import shutil

    for p in Path(directory).iterdir():
        if p.name == LOCK_FILE:
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        else:
            p.unlink()
