"""Frames -> movies (.mp4 H.264 or .gif through imageio-ffmpeg's own ffmpeg) and PNG stills.

Frames are rendered one at a time into one reused buffer and piped to ffmpeg as they are made,
so memory does not grow with the number of frames (the .gif palette is made per frame for the
same reason). The movie is written to a hidden temporary file next to the target and renamed
into place only when ffmpeg has finished, so an interrupted or failed movie never leaves a
file that looks complete. The View (camera, colour ranges, force scale) is computed once from
the run, so every frame has the same framing and scales. With two CPUs or more, a helper
process renders every other block of frames from the same Scene (viz/movie_frames.py); ffmpeg
gets the same frames in the same order either way.
"""

from __future__ import annotations

import collections
import dataclasses
import errno
import math
import os
import re
import signal
import subprocess
import threading
from fractions import Fraction
from pathlib import Path

import numpy as np

from ..io.atomic import WRITE_ERRNOS, publish, temporary_next_to
from ..io.rundir import Run
from ..progress import ProgressBar
from .camera import MovieError, View
from .colours import check_colour_by
from .movie_frames import default_processes, movie_frames
from .render import check_force_network, render
from .scene import Scene, event_track, frames_of

MOVIE_FORMATS = (".mp4", ".gif")
STILL_FORMATS = (".png",)
H264_PRESET = "superfast"  # x264 speed/size trade-off (see docs/rendering.md)




# --------------------------------------------------------------------------------------------
# Arguments
# --------------------------------------------------------------------------------------------


def _check_path(path, allowed: tuple[str, ...], argument: str = "path") -> Path:
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in allowed:
        raise MovieError(f"{argument}: {str(path)!r} has an unsupported extension "
                         f"{ext or '(none)'}; allowed: {', '.join(allowed)}")
    if path.is_dir():
        raise MovieError(f"{argument}: {path} is a directory; give a file name ending in {ext}")
    return path


def check_number(name: str, value, minimum: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or value < minimum:
        raise MovieError(f"{name}: must be a number >= {minimum:g}; got {value!r}")


def _check_width(width) -> int:
    if isinstance(width, bool) or not isinstance(width, (int, np.integer)) or width < 16:
        raise MovieError(f"width: must be an integer >= 16 (pixels); got {width!r}")
    return int(width)


# --------------------------------------------------------------------------------------------
# Movies
# --------------------------------------------------------------------------------------------


class _Encoder:
    """ffmpeg (imageio-ffmpeg's own binary) reading raw RGB frames on its stdin and writing
    `tmp`. Its messages are kept, not shown: a failure (a full disk, a quota, ffmpeg killed)
    is raised as one MovieError naming the movie and the cause. ffmpeg runs in a process group
    of its own, so that Ctrl-C reaches only this process, which then stops it."""

    def __init__(self, tmp: Path, path: Path, width: int, height: int, fps: float, quality: float):
        import imageio_ffmpeg

        self.path = path
        cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-f", "rawvideo", "-vcodec", "rawvideo",
               "-s", f"{width}x{height}", "-pix_fmt", "rgb24",
               "-r", str(Fraction(fps).limit_denominator()), "-i", "-", "-an"]
        if tmp.suffix.lower() == ".gif":
            palette = ("split[a][b];[a]palettegen=stats_mode=single:reserve_transparent=0[p];"
                       "[b][p]paletteuse=new=1:dither=bayer:bayer_scale=3")
            cmd += ["-vcodec", "gif", "-pix_fmt", "pal8", "-filter_complex", palette, "-f", "gif"]
        else:
            crf = int((1 - quality / 10) * 51)  # quality 1..10 as imageio-ffmpeg maps it
            cmd += ["-vcodec", "libx264", "-pix_fmt", "yuv420p", "-crf", str(crf)]
            if width % 2 or height % 2:  # H.264's 4:2:0 needs even sides
                cmd += ["-vf", f"scale={width + width % 2}:{height + height % 2}"]
            cmd += ["-preset", H264_PRESET, "-movflags", "+faststart", "-f", "mp4"]
        cmd += ["-v", "error", str(tmp)]
        self._messages: collections.deque[str] = collections.deque(maxlen=40)
        try:
            self._process = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                             stderr=subprocess.PIPE, preexec_fn=os.setpgrp)
        except OSError as exc:
            raise MovieError(f"path: cannot write {path}: ffmpeg did not start ({exc.strerror or exc})") from None
        self._reader = threading.Thread(target=self._read_messages, daemon=True)
        self._reader.start()

    def _read_messages(self) -> None:
        for line in iter(self._process.stderr.readline, b""):
            self._messages.append(line.decode(errors="replace").strip())

    def send(self, img: np.ndarray) -> None:
        try:
            self._process.stdin.write(np.ascontiguousarray(img, dtype=np.uint8))
        except OSError:  # ffmpeg has ended (a broken pipe): say why
            raise self._failure() from None

    def close(self) -> None:
        """Let ffmpeg finish the file; raise a MovieError when it could not."""
        try:
            self._process.stdin.close()
        except OSError:
            pass
        self._process.wait()
        self._reader.join(5.0)
        if self._process.returncode != 0:
            raise self._failure()

    def kill(self) -> None:
        """Stop ffmpeg at once (on the way out of an error or an interruption)."""
        if self._process.poll() is None:
            self._process.kill()
        try:
            self._process.stdin.close()
        except OSError:
            pass
        self._process.wait()

    def _failure(self) -> MovieError:
        self._process.wait()
        self._reader.join(5.0)
        return MovieError(f"path: cannot write {self.path}: {self.cause()}")

    def cause(self) -> str:
        """Why ffmpeg failed, in a few words: the system's error when its messages name one
        (no space left on device, a quota, a file too large...), else its last message."""
        text = "\n".join(self._messages)
        for code in WRITE_ERRNOS + (errno.EACCES,):
            reason = os.strerror(code)
            if reason in text:
                return reason[0].lower() + reason[1:]
        rc = self._process.returncode
        if rc is not None and rc < 0:
            return f"ffmpeg was killed by signal {signal.Signals(-rc).name}"
        last = next((m for m in reversed(self._messages) if m), "")
        last = re.sub(r"^\[[^]]*\]\s*", "", last)  # "[out#0/mp4 @ 0x...] " off
        return f"ffmpeg failed ({last})" if last else f"ffmpeg ended with exit status {rc}"


def write_movie(run_or_snapshots, path, fps=30, colour_by="order", force_network=False, width=1280,
                progress=False, *, height=None, force_scale=None, show_rotation=None,
                force_colour=False, quality=7.0, camera="pile", follow=False, events=False,
                t_from=None, t_to=None, speed=None, reference_frame="lab", drum=None,
                processes=None, layout=None) -> Path:
    """Render the snapshots of a run into a movie at `path` (.mp4 H.264 or .gif); returns it.

    run_or_snapshots: a taichi_pile.snapshots.Run (frames read lazily, one at a time; the
    camera and scales come from run.final and run.config), a list of Snapshot (the camera
    frames every disc of every snapshot), or a list of two or more Runs: side by side, on one
    time axis and at one scale, each labelled with its directory's name; a shorter run holds
    its last frame. One frame per stored snapshot (of the longest run), at `fps` frames a second.
    colour_by: one of config.COLOUR_MODES; force_network: False, True (over faded discs) or
    "only". width (even for .mp4; an odd width is rounded down), height (default 16:9).
    force_scale: the force (N) drawn at full line width (default: the final state's largest
    normal force). quality: 1..10 for H.264 (10 best). progress: a progress bar on stderr.
    camera: "pile" (default: the final pile fills the frame's width, an inset shows the drop
    column), "all" (pile and drop point) or a box (x0, y0, x1, y1) in metres. follow: the
    frame starts small and grows with the pile, a pixel or two a frame (with "pile").
    events: light up the analysed events (analysis.json; analysed and written when missing)
    with captions and a timeline. t_from, t_to: the stretch of simulated time (s) shown.
    speed: simulated seconds per second of movie (e.g. 0.1 for slow motion); each stored
    frame is then held as long as it lasts: frames between snapshots are not invented.
    Walls are drawn where they are at each frame (a removed wall is gone). reference_frame:
    "lab" (default) or "drum": every frame turned by -omega t about the drum's centre, so the
    drum stands still; drum = ((cx, cy), omega) (default: the run configuration's container
    of kind "drum"; needed for a list of Snapshot).
    layout: several runs "columns" (left and right; the default for two) or "rows" (stacked).
    processes: 1 or 2 rendering processes (default: 2 with two CPUs or more; always 1 with
    follow=True or when the renderer runs on a GPU); the movie is the same either way.
    Raises MovieError (a ValueError) naming the argument or file; no partial movie is left.
    """
    check_colour_by(colour_by)
    check_force_network(force_network)
    check_number("fps", fps, 1e-3)
    check_number("quality", quality, 1)
    width = _check_width(width)
    path = _check_path(path, MOVIE_FORMATS)
    if path.suffix.lower() == ".mp4":
        width -= width % 2
        if height is not None:
            height = int(height) - int(height) % 2
    scene = Scene.of(run_or_snapshots, width, height, camera=camera, follow=follow,
                     events=events or colour_by == "event", force_scale=force_scale,
                     show_rotation=show_rotation, progress=progress, reference_frame=reference_frame,
                     drum=drum, layout=layout)
    times = scene.schedule(t_from, t_to, speed, fps)
    if processes is None:
        processes = default_processes(scene, len(times))
    elif processes not in (1, 2) or isinstance(processes, bool):
        raise MovieError(f"processes: must be 1 or 2 (or None: 2 with two CPUs or more); got {processes!r}")
    tmp = temporary_next_to(path, MovieError)
    gen = None
    try:
        gen = _Encoder(tmp, path, scene.width, scene.height, float(fps), float(min(quality, 10)))
        bar = ProgressBar(len(times), f"movie {path.name}", enabled=progress, unit="frames")
        kw = dict(colour_by=colour_by, force_network=force_network, force_colour=force_colour, events=events)
        frames = movie_frames(scene, times, kw, processes)
        try:
            for k, img in enumerate(frames):
                gen.send(img)
                bar.update(k + 1)
        finally:
            frames.close()  # ends a helper process on every way out
        bar.close()
        gen.close()
        gen = None
        if tmp.stat().st_size == 0:
            raise MovieError(f"path: ffmpeg wrote nothing to {path}")
        publish(tmp, path)
    except OSError as exc:
        raise MovieError(_cannot_write(path, exc)) from None
    finally:
        if gen is not None:
            gen.kill()
        if tmp.exists():
            tmp.unlink()
    return path


# --------------------------------------------------------------------------------------------
# Stills
# --------------------------------------------------------------------------------------------


def write_still(run, path, time=None, width=1280, colour_by="order", force_network=False, *,
                height=None, force_scale=None, show_rotation=None, force_colour=False,
                frame="pile", camera="pile", events=False, reference_frame="lab", drum=None,
                layout=None) -> Path:
    """Write one frame of a run as a PNG at `path`; returns it.

    run: a Run, a list of Snapshot or one Snapshot. time: the simulated time (s) whose nearest
    frame is drawn; None draws the final state. frame = "pile": the camera frames the final
    pile of a Run (height follows from the pile's aspect); "run": the camera of the run's
    movie (`camera` as in write_movie), so that the still matches its movie frame. Colour and
    force scales are always the movie's. run may also be a list of two or more Runs: their
    frames at `time` (default: the end of the longest) side by side, as write_movie shows them.
    events: light up the events going on (see write_movie). reference_frame, drum: the lab's
    or the drum's frame (see write_movie). layout: several runs in "columns" or "rows" (see
    write_movie).
    """
    if isinstance(run, (list, tuple)) and len(run) > 1 and all(isinstance(r, Run) for r in run):
        check_colour_by(colour_by)
        path = _check_path(path, STILL_FORMATS)
        scene = Scene.of(run, _check_width(width), height, camera=camera,
                         events=events or colour_by == "event", force_scale=force_scale,
                         show_rotation=show_rotation, reference_frame=reference_frame, drum=drum,
                         layout=layout)
        if time is not None:
            check_number("time", time, -math.inf)
            _check_time_in(time, np.concatenate([r.snapshots.times for r in run]), "the runs")
        t = scene.schedule()[-1] if time is None else float(time)
        return write_png(scene.frame(t, colour_by=colour_by, force_network=force_network,
                                     force_colour=force_colour, events=events), path)
    if frame not in ("pile", "run"):
        raise MovieError(f"frame: must be 'pile' or 'run', got {frame!r}")
    check_colour_by(colour_by)
    check_force_network(force_network)
    width = _check_width(width)
    path = _check_path(path, STILL_FORMATS)
    if time is not None:
        check_number("time", time, -math.inf)
    frames, run_obj = frames_of(run, "run")
    if run_obj is None and len(frames) == 0:
        raise MovieError("run: no snapshots to draw")
    if time is None:
        snap = run_obj.final if run_obj is not None else frames[-1]
        previous = frames[-1] if run_obj is not None and len(frames) else (frames[-2] if len(frames) > 1 else snap)
    else:
        if len(frames) == 0:
            raise MovieError(f"run: {run_obj.path} has no frames; draw the final state with time=None")
        times = frames.times if hasattr(frames, "times") else np.array([s.time for s in frames])
        _check_time_in(time, times, run_obj.path if run_obj is not None else "the snapshots")
        k = int(np.argmin(np.abs(times - float(time))))
        snap = frames[k]
        previous = frames[k - 1] if k > 0 else snap
    if frame == "pile" and run_obj is not None and height is None:
        view = View.for_pile(run_obj, width, force_scale=force_scale, show_rotation=show_rotation,
                             reference_frame=reference_frame, drum=drum)
    else:
        view = View.for_run(run_obj if run_obj is not None else frames, width, height,
                            force_scale=force_scale, show_rotation=show_rotation, camera=camera,
                            reference_frame=reference_frame, drum=drum)
    if events or colour_by == "event":
        times = frames.times if hasattr(frames, "times") else np.array([s.time for s in frames])
        view = dataclasses.replace(view, events=event_track(run_obj, frames, times))
    img = render(snap, view=view, colour_by=colour_by, force_network=force_network, previous=previous,
                 force_colour=force_colour, events=events)
    write_png(img, path)
    return path


def _check_time_in(time: float, times: np.ndarray, what) -> None:
    """A still's time lies within the stored frames (half a frame's spacing beyond either end
    still draws the nearest one): a time past the end would draw the last frame without a word."""
    if len(times) == 0:
        return
    lo, hi = float(np.min(times)), float(np.max(times))
    slack = 0.5 * float(np.max(np.diff(np.sort(times)))) if len(times) > 1 else 0.0
    if not lo - slack <= float(time) <= hi + slack:
        raise MovieError(f"time: {time:g} s is outside the frames of {what}, which run from {lo:g} s to "
                         f"its last time {hi:g} s")


def write_png(img: np.ndarray, path) -> Path:
    """Write an (H, W, 3) uint8 image as PNG atomically (encoded in memory, written to a
    temporary file, then renamed); a file that cannot be written raises a MovieError naming it."""
    import imageio.v3 as iio

    path = _check_path(path, STILL_FORMATS)
    data = iio.imwrite("<bytes>", np.asarray(img), extension=".png")
    tmp = temporary_next_to(path, MovieError)
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        publish(tmp, path)
    except OSError as exc:
        raise MovieError(_cannot_write(path, exc)) from None
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _cannot_write(path: Path, exc: OSError) -> str:
    reason = exc.strerror or str(exc)
    return f"path: cannot write {path}: {reason[:1].lower() + reason[1:]}"
