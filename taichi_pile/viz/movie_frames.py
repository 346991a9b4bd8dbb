"""The frames of a movie, in order, rendered by this process alone or by it and a helper.

With two processes the frame times are cut into blocks of BLOCK frames: this process renders
the even blocks, the helper the odd ones, each from its own copy of the one Scene built here
(pickled: the same panels, Views, colour and force scales, event tracks), so every frame is
the one this process would render. An odd block the helper has not begun when this process
reaches it (the helper is still starting, or gets less CPU) is rendered here instead, so two
processes are never slower than one by more than the hand-over. The helper draws straight into one of SLOTS frames of
shared memory and says which; this process hands the frames on in order and gives a slot
back once its frame is consumed, so the helper runs at most SLOTS frames ahead and memory
stays bounded. A helper that fails is reported as a MovieError with its traceback; the
helper is ended on every way out (done, error, Ctrl-C).

By default a helper is started with two CPUs or more: ffmpeg's H.264 encoding takes about as
much CPU as the rendering (some 12 ms a 1280 x 720 frame each), and a second renderer still
shortens the paper movie on two CPUs (docs/rendering.md has the figures).

The follow camera keeps state from frame to frame (its width grows with the frames shown
so far), so a movie with follow=True is rendered by one process; so is one whose renderer
runs on a GPU (a helper would draw on the CPU), and one with too few frames to share.
"""

from __future__ import annotations

import signal
import traceback
from typing import Iterator, Sequence

import numpy as np

from .. import processes
from ..io.snapshot import RunError
from .camera import MovieError
from .scene import Scene

MIN_CPUS = 2  # a renderer each, sharing the CPUs with ffmpeg
BLOCK = 8  # frames in a row rendered by one process (each block reads one frame more)
SLOTS = 2 * BLOCK  # frames the helper may render ahead
_OPEN, _HERE, _HELPER = 0, 1, 2  # who renders an odd block


def default_processes(scene: Scene, n_frames: int) -> int:
    """2 where a helper can share the rendering (MIN_CPUS or more, see the module docstring),
    else 1."""
    from ..engine import runtime

    if scene.panels[0].follow is not None or scene.panels[0].grow is not None or n_frames <= 2 * BLOCK:
        return 1
    if runtime.is_initialised() and runtime.current_arch() != "cpu":
        return 1
    return 2 if processes.usable_cpus() >= MIN_CPUS and processes.allowed() else 1


def movie_frames(scene: Scene, times: Sequence[float], kw: dict, n_processes: int = 1,
                 take_over: bool = True) -> Iterator[np.ndarray]:
    """Each movie frame (an (H, W, 3) uint8 array, valid until the next is asked for) at
    `times`, in order; kw: the render() keywords. n_processes: 1 or 2. take_over: render
    here an odd block the helper has not begun (False: the helper renders every odd block)."""
    times = [float(t) for t in times]
    if n_processes < 2 or scene.panels[0].follow is not None or scene.panels[0].grow is not None \
            or len(times) <= BLOCK:
        for t in times:
            yield scene.frame(t, **kw)
        return
    shape = (scene.height, scene.width, 3)
    ctx = processes.context()
    shared = ctx.RawArray("B", SLOTS * int(np.prod(shape)))
    free = ctx.Semaphore(SLOTS)
    owners = ctx.Array("b", (len(times) + BLOCK - 1) // BLOCK)  # _OPEN until claimed, under its lock
    conn, child = ctx.Pipe(duplex=False)
    helper = processes.start(_render_odd_blocks, (scene, times, kw, shared, free, owners, child),
                             "taichi-pile movie renderer", end_with_parent=True)  # it waits on `free`
    child.close()
    slots = np.frombuffer(shared, np.uint8).reshape((SLOTS,) + shape)
    try:
        for b in range(0, len(times), BLOCK):
            block = times[b:b + BLOCK]
            if (b // BLOCK) % 2 == 0 or (take_over and _claim(owners, b // BLOCK, _HERE)):
                for t in block:
                    yield scene.frame(t, **kw)
                continue
            for _ in block:
                slot = _receive(conn, helper)
                yield slots[slot]
                free.release()
        helper.join(30.0)
    finally:
        if helper.is_alive():
            helper.terminate()
        processes.stop(helper)
        conn.close()


def _receive(conn, helper) -> int:
    try:
        message = conn.recv()
    except (EOFError, OSError):
        helper.join(1.0)
        raise MovieError(f"the movie's second rendering process ended unexpectedly "
                         f"(exit code {helper.exitcode})") from None
    if isinstance(message, tuple):  # a frame file it could not read: the same one line as here
        raise RunError(message[1])
    if isinstance(message, str):
        raise MovieError(f"rendering a frame in the movie's second process failed:\n{message}")
    return message


def _claim(owners, block: int, who: int) -> bool:
    """Take an odd block for `who` unless the other process has it."""
    with owners.get_lock():
        if owners[block] == _OPEN:
            owners[block] = who
        return owners[block] == who


def _render_odd_blocks(scene: Scene, times: list, kw: dict, shared, free, owners, conn) -> None:
    """The helper: render the odd blocks of `times` that it claims into the shared slots,
    in order."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the group; the parent ends this
    try:
        slots = np.frombuffer(shared, np.uint8).reshape((SLOTS, scene.height, scene.width, 3))
        n = 0
        for b in range(BLOCK, len(times), 2 * BLOCK):
            if not _claim(owners, b // BLOCK, _HELPER):
                continue
            for t in times[b:b + BLOCK]:
                free.acquire()
                slot = slots[n % SLOTS]
                scene.buffer = slot  # Scene.frame draws into its buffer
                img = scene.frame(t, **kw)
                if img is not slot:
                    slot[...] = img
                conn.send(n % SLOTS)
                n += 1
    except RunError as exc:  # a damaged frame file is the user's to hear of, not a bug
        conn.send(("run-error", str(exc)))
    except BaseException:
        conn.send(traceback.format_exc())
    finally:
        conn.close()
