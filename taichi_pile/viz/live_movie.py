"""The movie of a run drawn while the run steps: a helper process renders and encodes each
frame as soon as the run has written it, so that the movie is finished a moment after the
simulation instead of being drawn from the start once it ends.

The frames reach the helper in their order: the run's frame writer (io/frame_writer.py)
calls FrameNotice after each frame file is on disk, in its own process, and the notice sends
the file's path down a pipe. The helper reads the file back (the same float32 frame a movie
drawn afterwards reads), draws it with camera="grow" (viz/camera.py GrowCamera: the framing
of the frames so far, never of later ones) and hands it to ffmpeg. The View comes from the
configuration alone (View.for_config), so the movie is the one that
write_movie(run, path, camera="grow") draws afterwards, byte for byte
(tests/test_live_movie.py).

The movie is encoded into a hidden temporary file next to its target
(io/atomic.temporary_next_to) and renamed into place only when the run is complete and ffmpeg
has finished; a run that fails or is interrupted (Ctrl-C) ends the helper and removes the
temporary file; a helper whose run process was killed ends with it (processes.start's
end_with_parent) and its partial file is removed by the next writer of that movie.
A resumed run draws its movie again from the first frame.

Drawn while running only what needs nothing of the final state: no force network, no colour
by stress or photoelastic (their scale is the final state's largest force), no events (they
are analysed at the end). deposit() draws any other movie afterwards.
"""

from __future__ import annotations

import signal
import traceback
from collections import deque
from multiprocessing.connection import wait
from pathlib import Path

import numpy as np

from .. import processes
from ..io.atomic import publish, temporary_next_to
from .camera import MovieError, default_height

# colour modes whose scale needs the final state (its largest normal force) or its analysis
NEEDS_FINAL = ("stress", "photoelastic", "event")


def can_draw_live(colour_by: str, force_network) -> bool:
    """Whether a movie with these options can be drawn while its run steps."""
    return colour_by not in NEEDS_FINAL and not force_network


class FrameNotice:
    """A frame hook (io/rundir.py frame_hook): sends each frame file's path to the helper
    once the file is written. Picklable, with the pipe's sending end, into the frame writer."""

    def __init__(self, conn):
        self.conn = conn

    def __call__(self, frame_path, arrays) -> None:
        try:
            self.conn.send(str(frame_path))
        except OSError:  # the movie's process is gone: the run goes on, finish() reports it
            pass


class LiveMovie:
    """A movie at `path` drawn from the frames of the run of `config` as they are written.

    n_order: the discs of the whole run (View.for_config). Use hook (a frame hook) for the
    run's writer, start(existing) once the frames already on disk are known (a resumed run's),
    finish(n_frames) when the run is complete (returns the path), abort() on every other way
    out (idempotent; finish calls it on failure)."""

    def __init__(self, config, path, fps: float = 30, colour_by: str = "order", width: int = 1280,
                 quality: float = 7.0, n_order: int | None = None):
        from .colours import check_colour_by
        from .movie import _check_path, _check_width, check_number

        check_colour_by(colour_by)
        check_number("fps", fps, 1e-3)
        if not can_draw_live(colour_by, False):
            raise MovieError(f"colour_by: {colour_by!r} needs the final state; draw the movie afterwards")
        self.path = _check_path(path, (".mp4", ".gif"))
        width = _check_width(width)
        if self.path.suffix.lower() == ".mp4":
            width -= width % 2
        spec = dict(config=config.to_dict(), width=width, height=default_height(width), fps=float(fps),
                    quality=float(min(quality, 10)), colour_by=colour_by, n_order=n_order, path=str(self.path))
        self.tmp = temporary_next_to(self.path, MovieError)
        ctx = processes.context()
        frames_in, frames_out = ctx.Pipe(duplex=False)
        self._ctl, ctl_child = ctx.Pipe(duplex=True)
        self._frames_out = frames_out
        self.hook = FrameNotice(frames_out)
        self._process = processes.start(_serve, (spec, frames_in, ctl_child, str(self.tmp)),
                                        "taichi-pile live movie", end_with_parent=True)
        frames_in.close()
        ctl_child.close()
        self._done = False

    def start(self, existing=()) -> None:
        """The frame files on disk before the run goes on (a resumed run's), drawn first."""
        self._ctl.send(("start", [str(p) for p in existing]))

    def finish(self, n_frames: int) -> Path:
        """Wait until the helper has drawn all n_frames frames, then put the movie in place."""
        try:
            self._ctl.send(("end", int(n_frames)))
            try:
                reply = self._ctl.recv()
            except (EOFError, OSError):
                self._process.join(1.0)
                raise MovieError(f"{self.path}: the movie's process ended unexpectedly "
                                 f"(exit code {self._process.exitcode})") from None
            if reply[0] == "failed":
                raise MovieError(reply[1])
            if reply[0] != "done":
                raise MovieError(f"{self.path}: drawing the movie failed:\n{reply[1]}")
            processes.stop(self._process)
            if self.tmp.stat().st_size == 0:
                raise MovieError(f"path: ffmpeg wrote nothing to {self.path}")
            publish(self.tmp, self.path)
            self._done = True
            return self.path
        finally:
            self.abort()

    def abort(self) -> None:
        """End the helper (if running) and remove the partial movie."""
        if self._process.is_alive():
            self._process.terminate()
        processes.stop(self._process)
        for conn in (self._ctl, self._frames_out):
            conn.close()
        if not self._done:
            self.tmp.unlink(missing_ok=True)


def _serve(spec: dict, frames_in, ctl, tmp: str) -> None:
    """The helper: draw the frames named on `frames_in` (after those of ctl's "start") until
    ctl's "end" count is reached, then close ffmpeg and say "done"."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the group; the run ends this
    gen = None
    try:
        from ..config import Config
        from ..io.snapshot import Snapshot
        from .camera import GrowCamera, View
        from .movie import _Encoder
        from .render import render

        cfg = Config.from_dict(spec["config"])
        width, height = spec["width"], spec["height"]
        view = View.for_config(cfg, width, height, n_order=spec["n_order"])
        grow = GrowCamera(view, cfg)
        buffer = np.empty((height, width, 3), np.uint8)
        gen = _Encoder(Path(tmp), Path(spec["path"]), width, height, spec["fps"], spec["quality"])
        previous = None
        drawn = 0

        def draw(path: str) -> None:
            nonlocal previous, drawn
            snap = Snapshot.from_npz(path)
            img = render(snap, view=grow.view_for(snap), previous=snap if previous is None else previous,
                         out=buffer, colour_by=spec["colour_by"], force_network=False,
                         force_colour=False, events=False)
            gen.send(img)
            previous = snap
            drawn += 1

        message = ctl.recv()
        for path in message[1]:
            draw(path)
        total, queue = None, deque()
        while total is None or drawn < total:
            # every path that has come in is taken off the pipe first, so that a helper behind
            # the run never fills the pipe and makes the frame writer (and so the run) wait
            while frames_in.poll():
                queue.append(frames_in.recv())
            if queue:
                draw(queue.popleft())
                continue
            ready = wait([frames_in, ctl] if total is None else [frames_in])
            if ctl in ready:
                total = int(ctl.recv()[1])
        gen.close()
        gen = None
        ctl.send(("done",))
    except (EOFError, OSError):  # the run's end of a pipe is gone: it has given up
        pass
    except MovieError as exc:  # ffmpeg could not write the movie (a full disk): its one line
        try:
            ctl.send(("failed", str(exc)))
        except OSError:
            pass
    except BaseException:
        try:
            ctl.send(("error", traceback.format_exc()))
        except OSError:
            pass
    finally:
        if gen is not None:  # on the way out of a failure: stop ffmpeg
            gen.kill()
