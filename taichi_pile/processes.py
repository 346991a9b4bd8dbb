"""Helper processes (the frame writer of a run, the second renderer of a movie): how many CPUs
this process may use, and starting a helper with the 'spawn' method.

Never 'fork': the parent runs Taichi's thread pool, and a forked child would hold a copy of
it stopped half-way. Not threads either: a Taichi kernel call holds the GIL for its whole
length, so a thread would not run while the engine steps. Generic: knows no project type.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import threading
import time
from contextlib import contextmanager

# Taichi prints its banner on import; a helper that imports it must not print it again.
_QUIET_TAICHI = {"ENABLE_TAICHI_HEADER_PRINT": "false"}


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity where the OS says, else os.cpu_count())."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def physical_memory() -> int | None:
    """This machine's memory in bytes, or None where the OS does not say."""
    try:
        return int(os.sysconf("SC_PHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return None


def allowed() -> bool:
    """Whether this process may start a helper: not in a daemonic process (a Dask or
    multiprocessing worker, which may not have children, and runs one to a CPU anyway)."""
    return not multiprocessing.current_process().daemon


def context():
    """The multiprocessing context of every helper (pipes, shared arrays, semaphores)."""
    return multiprocessing.get_context("spawn")


def start(target, args: tuple, name: str, end_with_parent: bool = False):
    """Start `target(*args)` in a new daemon process (it ends with this one at the latest).
    target must be a function of a taichi_pile module; the helper does not import the
    caller's main script (see _main_hidden)."""
    if end_with_parent:  # for a helper that may wait on something other than its pipe
        target, args = _guarded, (target, os.getpid(), *args)
    process = context().Process(target=target, args=args, name=name, daemon=True)
    saved = {k: os.environ.get(k) for k in _QUIET_TAICHI}
    os.environ.update(_QUIET_TAICHI)  # the child copies the environment when it starts
    try:
        with _main_hidden():
            process.start()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return process


# how often a helper looks whether its parent is still there (s)
PARENT_POLL = 0.5


def _guarded(target, parent: int, *args) -> None:
    """A helper's body: `target(*args)`, ended at once when the parent process is gone. A
    daemon helper is ended by its parent on the way out, but a parent killed by SIGKILL runs
    no code: the helper (a movie's second renderer waiting for a free slot, some 200 MB)
    would wait for ever. A thread here polls the parent's PID (the helper's parent changes
    when it dies) and exits the process."""
    def watch():
        while os.getppid() == parent:
            time.sleep(PARENT_POLL)
        os._exit(1)

    threading.Thread(target=watch, name="parent watch", daemon=True).start()
    target(*args)


@contextmanager
def _main_hidden():
    """A spawned child normally runs the parent's main script again (as __mp_main__) before
    its target: a script without `if __name__ == "__main__"` would then start its run over,
    and a script read from stdin cannot be found at all. A helper needs nothing from it, so
    while it starts __main__ shows neither __spec__ nor __file__, from which multiprocessing
    would learn what to run."""
    main = sys.modules["__main__"]
    saved = {k: main.__dict__[k] for k in ("__spec__", "__file__") if k in main.__dict__}
    main.__dict__.pop("__file__", None)
    main.__dict__["__spec__"] = None
    try:
        yield
    finally:
        main.__dict__.pop("__spec__", None)
        main.__dict__.update(saved)


def stop(process, timeout: float = 5.0) -> None:
    """Wait up to `timeout` s for a helper to end, then terminate it (and reap it)."""
    process.join(timeout)
    if process.is_alive():
        process.terminate()
        process.join(timeout)
    if process.is_alive():
        process.kill()
        process.join()
