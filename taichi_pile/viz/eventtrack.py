"""The events of a run as a movie shows them: which discs to light up at a time, in which
colour, and the captions. The events are analysis.events' (read from analysis.json, or
found by analysis.analyze_run and written there when it is missing), so the movie and the
numbers agree."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..analysis.events import COUNTED_KINDS
from .camera import RenderError
from .colours import EVENT_COLOURS

if set(EVENT_COLOURS) != set(COUNTED_KINDS):  # every kind the tables count has a colour
    raise ImportError(f"viz.colours lights up {sorted(EVENT_COLOURS)} but analysis.events counts "
                      f"{sorted(COUNTED_KINDS)}")


@dataclass(frozen=True)
class TrackedEvent:
    kind: str
    t_start: float
    t_end: float
    discs: np.ndarray  # disc ids (indices, the same in every frame)

    @property
    def caption(self) -> str:
        return f"{self.kind.replace('_', ' ')}, {len(self.discs)} disc{'s' if len(self.discs) != 1 else ''}"


@dataclass(frozen=True)
class EventTrack:
    """The counted events of one run ("other" is not lit up) and the run's time span."""

    events: tuple[TrackedEvent, ...]
    t_first: float
    t_last: float

    @classmethod
    def from_records(cls, records: Sequence[dict[str, Any]], t_first: float, t_last: float) -> "EventTrack":
        """From analysis.json's events.list (or Event.to_dict() records)."""
        out = []
        for r in records:
            if r["kind"] in EVENT_COLOURS:
                out.append(TrackedEvent(r["kind"], float(r["t_start"]), float(r["t_end"]),
                                        np.asarray(r["discs"], dtype=np.int64)))
        return cls(tuple(out), float(t_first), float(t_last))

    def active(self, time: float) -> list[TrackedEvent]:
        """The events going on at `time` (t_start <= time <= t_end), largest first."""
        eps = 1e-9 * max(1.0, abs(time))
        on = [e for e in self.events if e.t_start - eps <= time <= e.t_end + eps]
        return sorted(on, key=lambda e: -len(e.discs))

    def highlight(self, snap, fills: np.ndarray) -> np.ndarray:
        """fills with the discs of the events going on at snap.time in their kind's colour."""
        on = self.active(snap.time)
        if not on:
            return fills
        fills = np.array(fills, dtype=np.float32, copy=True)
        for e in reversed(on):  # the largest on top
            ids = e.discs[e.discs < snap.n_discs]
            fills[ids] = EVENT_COLOURS[e.kind]
        return fills


def run_events(run, progress: bool = False) -> EventTrack:
    """The EventTrack of a Run: from its analysis.json, or analysed now (analysis.json is
    written into the run directory) when the file is missing or holds no events."""
    from ..analysis.report import write_analysis

    path = Path(run.path) / "analysis.json"
    results = None
    if path.exists():
        try:
            results = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise RenderError(f"events: cannot read {path} ({exc}); delete it to analyse again") from None
    if results is None or "events" not in results:
        results = write_analysis(run, progress=progress)["results"]
    times = run.snapshots.times
    t_first = float(times[0]) if len(times) else 0.0
    t_last = float(times[-1]) if len(times) else float(run.final.time)
    return EventTrack.from_records(results["events"]["list"], t_first, t_last)
