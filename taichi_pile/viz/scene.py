"""What a movie or still shows over time: one run or several side by side (panels), each
with its View, on one time axis and at one scale; which stored frame each panel shows at a
time (a shorter run holds its last frame), and the schedule of movie frames (slow motion
holds stored frames; none are invented)."""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..io.rundir import Run
from ..io.snapshot import Snapshot
from .camera import BACKGROUND_GAP, FollowCamera, GrowCamera, MovieError, View, check_camera
from .eventtrack import EventTrack, run_events
from .render import render

PANEL_GAP = 4  # pixels between panels


def frames_of(run_or_snapshots, argument: str = "run_or_snapshots") -> tuple[Sequence[Snapshot], Run | None]:
    """The frames of a Run (read lazily) or a list of Snapshot, and the Run (or None)."""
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


def _times(frames) -> np.ndarray:
    return np.asarray(frames.times if hasattr(frames, "times") else [s.time for s in frames], float)


@dataclass
class Panel:
    """One run in the frame at pixel (left, top), shown through `view`."""

    frames: Sequence[Snapshot]
    times: np.ndarray
    final: Snapshot
    view: View
    label: str | None
    left: int = 0
    top: int = 0
    follow: FollowCamera | None = None
    grow: GrowCamera | None = None
    _cache: dict = field(default_factory=dict)

    def snapshot(self, k: int) -> Snapshot:
        """Frame k; the two last read are kept (a held frame and its predecessor)."""
        if k not in self._cache:
            for j in [j for j in self._cache if j not in (k - 1, k + 1)]:
                del self._cache[j]
            self._cache[k] = self.frames[k]
        return self._cache[k]

    def index_at(self, t: float) -> int:
        """The last stored frame at or before t (the first frame before the run starts)."""
        k = int(np.searchsorted(self.times, t + 1e-9 * max(1.0, abs(t)), side="right")) - 1
        return min(max(k, 0), len(self.times) - 1)


class Scene:
    """Panels of one or more runs in a width x height frame."""

    def __init__(self, panels: list[Panel], width: int, height: int):
        self.panels, self.width, self.height = panels, width, height
        self.buffer = np.empty((height, width, 3), np.uint8)

    @classmethod
    def of(cls, source, width: int, height: int | None = None, camera="pile", follow: bool = False,
           events: bool = False, force_scale=None, show_rotation=None, progress: bool = False,
           reference_frame: str = "lab", drum=None, layout: str | None = None) -> "Scene":
        """A Run, a list of Snapshot, or a list of two or more Runs (side by side);
        reference_frame and drum as in View.for_run (each run's own drum by default).
        layout (several runs): "columns", side by side left and right (the default for two
        runs), or "rows", stacked; None: columns for two runs, else whichever of the two
        shows the runs larger."""
        from .camera import default_height

        height = default_height(width) if height is None else int(height)
        many = isinstance(source, (list, tuple)) and len(source) > 0 and all(isinstance(r, Run) for r in source)
        sources = list(source) if many else [source]
        n = len(sources)
        loaded = [frames_of(s, "runs" if many else "run_or_snapshots") for s in sources]
        for frames, run in loaded:
            if len(frames) == 0:
                raise MovieError(f"run_or_snapshots: {getattr(run, 'path', 'the list')} has no frames to show")
        if isinstance(camera, str) and check_camera(camera) == "grow":
            return cls._growing(loaded, many, width, height, follow, events, force_scale, show_rotation,
                                progress, reference_frame)
        # side by side in a row or stacked in a column, whichever shows the runs larger
        if layout not in (None, "rows", "columns"):
            raise MovieError(f"layout: must be 'rows' or 'columns'; got {layout!r}")
        if layout is None and n == 2:
            layout = "columns"
        best = None
        for cols in {"rows": {1}, "columns": {n}}.get(layout, {1, n}):
            rows = n // cols
            pw, ph = (width - (cols - 1) * PANEL_GAP) // cols, (height - (rows - 1) * PANEL_GAP) // rows
            if min(pw, ph) < 16:
                continue
            views = [View.for_run(run if run is not None else frames, pw, ph, force_scale=force_scale,
                                  show_rotation=show_rotation, camera=camera, reference_frame=reference_frame,
                                  drum=drum) for frames, run in loaded]
            scale = min(v.camera.scale for v in views)
            if best is None or scale > best[0]:
                best = (scale, cols, pw, ph, views)
        if best is None:
            raise MovieError(f"width/height: {width} x {height} is too small for {n} panels")
        scale, cols, pw, ph, views = best
        panels = []
        for m, ((frames, run), view) in enumerate(zip(loaded, views)):
            cam = view.camera
            if cam.scale > scale:  # one scale for every panel
                cam = cam.widened(0.5 * cam.width / scale, 0.5 * (cam.x0 + cam.x1))
                inset = view.inset and dataclasses.replace(view.inset, main_top=cam.y1)
                view = dataclasses.replace(view, camera=cam, inset=inset)
            final = run.final if run is not None else frames[-1]
            times = _times(frames)
            if events:
                view = dataclasses.replace(view, events=event_track(run, frames, times, progress))
            r, c = divmod(m, cols)
            label = os.path.basename(os.path.normpath(str(run.path))) if many else None
            seen = final if view.reference is None else view.reference.apply(final)
            panels.append(Panel(frames, times, final, view, label, c * (pw + PANEL_GAP), r * (ph + PANEL_GAP),
                                FollowCamera(cam, seen) if follow else None))
        return cls(panels, width, height)

    @classmethod
    def _growing(cls, loaded, many, width, height, follow, events, force_scale, show_rotation, progress,
                 reference_frame) -> "Scene":
        """camera="grow" (GrowCamera): one Run, in the lab's frame, from its configuration."""
        frames, run = loaded[0]
        if many or run is None:
            raise MovieError("camera: 'grow' draws one Run (not several side by side, nor a list of Snapshot)")
        if follow:
            raise MovieError("follow: cannot be combined with camera='grow' (it grows with the pile already)")
        if reference_frame != "lab":
            raise MovieError("reference_frame: camera='grow' draws the lab's frame only")
        cfg = run.config
        if force_scale is None:
            fn = run.final.contacts.normal_force
            force_scale = float(np.max(fn)) if len(fn) and np.max(fn) > 0 else 1.0
        start = run.manifest.get("start_from") or {}
        n_order = len(cfg.glued_discs[1]) + int(start.get("discs", 0)) + cfg.deposition.n_discs
        view = View.for_config(cfg, width, height, n_order=n_order, show_rotation=show_rotation,
                               force_scale=force_scale)
        times = _times(frames)
        if events:
            view = dataclasses.replace(view, events=event_track(run, frames, times, progress))
        panel = Panel(frames, times, run.final, view, None, grow=GrowCamera(view, cfg))
        return cls([panel], width, height)

    def schedule(self, t_from=None, t_to=None, speed=None, fps: float = 30) -> np.ndarray:
        """The simulated time of each movie frame: the stored frame times of the longest run
        in [t_from, t_to], or, with speed, one every speed / fps seconds (stored frames held)."""
        from .movie import check_number

        longest = max(self.panels, key=lambda p: p.times[-1]).times
        t0 = float(longest[0]) if t_from is None else float(t_from)
        t1 = float(longest[-1]) if t_to is None else float(t_to)
        for name, v in (("t_from", t_from), ("t_to", t_to)):
            if v is not None:
                check_number(name, v, -math.inf)
        if t1 < t0:
            raise MovieError(f"t_to: must not be before t_from; got {t_from!r} .. {t_to!r}")
        if speed is None:
            eps = 1e-9 * max(1.0, abs(t1))
            times = longest[(longest >= t0 - eps) & (longest <= t1 + eps)]
            if len(times) == 0:
                times = longest[[int(np.argmin(np.abs(longest - t0)))]]
            return times
        check_number("speed", speed, 1e-9)
        step = float(speed) / float(fps)
        return t0 + step * np.arange(int(math.floor((t1 - t0) / step + 1e-9)) + 1)

    def frame(self, t: float, **kw) -> np.ndarray:
        """The frame at simulated time t (render() keywords in kw); the buffer is reused."""
        out = self.buffer
        if len(self.panels) > 1:
            out[:] = BACKGROUND_GAP
        halves = None
        if self.panels[0].follow is not None:  # every panel at the widest panel's scale
            halves = [p.follow.step(p.snapshot(p.index_at(t)).n_discs) for p in self.panels]
        for m, p in enumerate(self.panels):
            k = p.index_at(t)
            snap = p.snapshot(k)
            previous = p.snapshot(k - 1) if k > 0 else snap
            view = p.view if p.grow is None else p.grow.view_for(snap)
            if halves is not None:
                scale = min(p.view.camera.width / (2 * h) for h in halves)
                view = dataclasses.replace(view, camera=p.follow.camera(0.5 * view.camera.width / scale))
            cam = view.camera
            if len(self.panels) == 1:
                return render(snap, view=view, previous=previous, out=out, **kw)
            img = render(snap, view=view, previous=previous, label=p.label, **kw)
            out[p.top:p.top + cam.height, p.left:p.left + cam.width] = img
        return out


def event_track(run, frames, times, progress: bool = False) -> EventTrack:
    """The EventTrack of a Run (analysis.json) or of a list of Snapshot (analysed now)."""
    if run is not None:
        return run_events(run, progress=progress)
    from ..analysis.events import detect_events

    return EventTrack.from_records([e.to_dict() for e in detect_events(list(frames))],
                                   float(times[0]), float(times[-1]))
