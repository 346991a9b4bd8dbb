"""Frames -> movies (.mp4 H.264 or .gif through imageio-ffmpeg's own ffmpeg) and PNG stills.

Frames are rendered one at a time into one reused buffer and piped to ffmpeg as they are made,
so memory does not grow with the number of frames (the .gif palette is made per frame for the
same reason). The movie is written to a hidden temporary file next to the target and renamed
into place only when ffmpeg has finished, so an interrupted or failed movie never leaves a
file that looks complete. The View (camera, colour ranges, force scale) is computed once from
the run, so every frame has the same framing and scales.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Sequence

import numpy as np

from ..io.atomic import publish, temporary_next_to
from ..io.rundir import Run
from ..io.snapshot import Snapshot
from ..progress import ProgressBar
from .camera import RenderError, View
from .colours import check_colour_by
from .render import check_force_network, render

MOVIE_FORMATS = (".mp4", ".gif")
STILL_FORMATS = (".png",)
H264_PRESET = "superfast"  # x264 speed/size trade-off (see docs/rendering.md)


class MovieError(RenderError):
    """A movie or still cannot be written: bad argument, path or extension (a ValueError)."""


# --------------------------------------------------------------------------------------------
# Arguments
# --------------------------------------------------------------------------------------------


def _frames_of(run_or_snapshots, argument: str = "run_or_snapshots") -> tuple[Sequence[Snapshot], Run | None]:
    if isinstance(run_or_snapshots, Run):
        return run_or_snapshots.snapshots, run_or_snapshots
    if isinstance(run_or_snapshots, Snapshot):
        return [run_or_snapshots], None
    if isinstance(run_or_snapshots, (str, os.PathLike)):
        raise MovieError(f"{argument}: pass a Run (taichi_pile.load_run({str(run_or_snapshots)!r})) "
                         f"or a list of Snapshot, not a path")
    try:
        snaps = list(run_or_snapshots)
    except TypeError:
        raise MovieError(f"{argument}: must be a taichi_pile Run or a list of Snapshot; "
                         f"got {type(run_or_snapshots).__name__}") from None
    bad = [type(s).__name__ for s in snaps if not isinstance(s, Snapshot)]
    if bad:
        raise MovieError(f"{argument}: every item must be a Snapshot; got {bad[0]}")
    return snaps, None


def _check_path(path, allowed: tuple[str, ...], argument: str = "path") -> Path:
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in allowed:
        raise MovieError(f"{argument}: {str(path)!r} has an unsupported extension "
                         f"{ext or '(none)'}; allowed: {', '.join(allowed)}")
    if path.is_dir():
        raise MovieError(f"{argument}: {path} is a directory; give a file name ending in {ext}")
    return path


def _check_number(name: str, value, minimum: float) -> None:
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


def _writer(tmp: Path, width: int, height: int, fps: float, quality: float):
    import imageio_ffmpeg

    if tmp.suffix.lower() == ".gif":
        palette = ("split[a][b];[a]palettegen=stats_mode=single:reserve_transparent=0[p];"
                   "[b][p]paletteuse=new=1:dither=bayer:bayer_scale=3")
        gen = imageio_ffmpeg.write_frames(
            str(tmp), (width, height), fps=fps, codec="gif", pix_fmt_out="pal8", quality=None,
            macro_block_size=1, output_params=["-filter_complex", palette, "-f", "gif"])
    else:
        gen = imageio_ffmpeg.write_frames(
            str(tmp), (width, height), fps=fps, codec="libx264", quality=quality, macro_block_size=2,
            output_params=["-preset", H264_PRESET, "-movflags", "+faststart", "-f", "mp4"])
    gen.send(None)  # start ffmpeg
    return gen


def write_movie(run_or_snapshots, path, fps=30, colour_by="order", force_network=False, width=1280,
                progress=False, *, height=None, force_scale=None, show_rotation=None,
                force_colour=False, quality=7.0) -> Path:
    """Render every snapshot of a run into a movie at `path` (.mp4 H.264 or .gif); returns it.

    run_or_snapshots: a taichi_pile.snapshots.Run (frames read lazily, one at a time; the
    camera and scales come from run.final and run.config) or a list of Snapshot (the camera
    frames every disc of every snapshot). One frame per snapshot, at `fps` frames a second.
    colour_by: one of config.COLOUR_MODES; force_network: False, True (over faded discs) or
    "only". width (even for .mp4; an odd width is rounded down), height (default 16:9).
    force_scale: the force (N) drawn at full line width (default: the final state's largest
    normal force). quality: 1..10 for H.264 (10 best). progress: a progress bar on stderr.
    Raises MovieError (a ValueError) naming the argument or file; no partial movie is left.
    """
    check_colour_by(colour_by)
    check_force_network(force_network)
    _check_number("fps", fps, 1e-3)
    _check_number("quality", quality, 1)
    width = _check_width(width)
    path = _check_path(path, MOVIE_FORMATS)
    frames, run = _frames_of(run_or_snapshots)
    if len(frames) == 0:
        raise MovieError(f"run_or_snapshots: {getattr(run, 'path', 'the list')} has no frames to show")
    if path.suffix.lower() == ".mp4":
        width -= width % 2
        if height is not None:
            height = int(height) - int(height) % 2
    view = View.for_run(run if run is not None else frames, width, height, force_scale=force_scale,
                        show_rotation=show_rotation)
    cam = view.camera
    tmp = temporary_next_to(path, MovieError)
    gen = None
    try:
        gen = _writer(tmp, cam.width, cam.height, float(fps), float(min(quality, 10)))
        buf = np.empty((cam.height, cam.width, 3), np.uint8)
        bar = ProgressBar(len(frames), f"movie {path.name}", enabled=progress, unit="frames")
        previous = None
        for k, snap in enumerate(frames):
            render(snap, view=view, colour_by=colour_by, force_network=force_network,
                   previous=previous if previous is not None else snap, force_colour=force_colour, out=buf)
            gen.send(buf)
            previous = snap
            bar.update(k + 1)
        bar.close()
        gen.close()
        gen = None
        if tmp.stat().st_size == 0:
            raise MovieError(f"path: ffmpeg wrote nothing to {path}")
        publish(tmp, path)
    except OSError as exc:
        raise MovieError(f"path: writing {path} failed ({exc})") from None
    finally:
        if gen is not None:
            try:
                gen.close()
            except Exception:
                pass
        if tmp.exists():
            tmp.unlink()
    return path


# --------------------------------------------------------------------------------------------
# Stills
# --------------------------------------------------------------------------------------------


def write_still(run, path, time=None, width=1280, colour_by="order", force_network=False, *,
                height=None, force_scale=None, show_rotation=None, force_colour=False,
                frame="pile") -> Path:
    """Write one frame of a run as a PNG at `path`; returns it.

    run: a Run, a list of Snapshot or one Snapshot. time: the simulated time (s) whose nearest
    frame is drawn; None draws the final state. frame = "pile": the camera frames the final
    pile of a Run (height follows from the pile's aspect); "run": the camera of the run's
    movie (drop point included), so that the still matches its movie frame. Colour and force
    scales are always the movie's.
    """
    if frame not in ("pile", "run"):
        raise MovieError(f"frame: must be 'pile' or 'run', got {frame!r}")
    check_colour_by(colour_by)
    check_force_network(force_network)
    width = _check_width(width)
    path = _check_path(path, STILL_FORMATS)
    if time is not None:
        _check_number("time", time, -math.inf)
    frames, run_obj = _frames_of(run, "run")
    if run_obj is None and len(frames) == 0:
        raise MovieError("run: no snapshots to draw")
    if time is None:
        snap = run_obj.final if run_obj is not None else frames[-1]
        previous = frames[-1] if run_obj is not None and len(frames) else (frames[-2] if len(frames) > 1 else snap)
    else:
        if len(frames) == 0:
            raise MovieError(f"run: {run_obj.path} has no frames; draw the final state with time=None")
        times = frames.times if hasattr(frames, "times") else np.array([s.time for s in frames])
        k = int(np.argmin(np.abs(times - float(time))))
        snap = frames[k]
        previous = frames[k - 1] if k > 0 else snap
    if frame == "pile" and run_obj is not None and height is None:
        view = View.for_pile(run_obj, width, force_scale=force_scale, show_rotation=show_rotation)
    else:
        view = View.for_run(run_obj if run_obj is not None else frames, width, height,
                            force_scale=force_scale, show_rotation=show_rotation)
    img = render(snap, view=view, colour_by=colour_by, force_network=force_network, previous=previous,
                 force_colour=force_colour)
    write_png(img, path)
    return path


def write_png(img: np.ndarray, path) -> Path:
    """Write an (H, W, 3) uint8 image as PNG atomically (temporary file, then rename)."""
    import imageio.v3 as iio

    path = _check_path(path, STILL_FORMATS)
    tmp = temporary_next_to(path, MovieError)
    try:
        iio.imwrite(tmp, np.asarray(img), extension=".png")
        publish(tmp, path)
    except OSError as exc:
        raise MovieError(f"path: writing {path} failed ({exc})") from None
    finally:
        if tmp.exists():
            tmp.unlink()
    return path
