"""Rearrangements between consecutive frames: found, classified into EVENT_KINDS and merged
over consecutive intervals (docs/analysis.md, "Events")."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import numpy as np

from ..io.snapshot import Snapshot
from .context import PileContext
from .pile import components, near_pairs
from .repose import total_least_squares
from .surface import depth_below_surface

# Every kind an event can have, in the order reports list them; "other" (say, a single surface
# disc rolling) is detected and summarised, but not counted in the tables.
EVENT_KINDS = ("surface_avalanche", "internal_landslide", "internal_rearrangement", "crater", "other")
COUNTED_KINDS = EVENT_KINDS[:-1]


@dataclass
class EventParams:
    """Thresholds of the event detector (docs/analysis.md). Lengths in units of the disc's own
    radius (move) or of the pile's mean diameter (d)."""

    move: float = 0.2  # a disc moved when |displacement| > move * its radius between frames
    surface_depth: float = 1.0  # a disc is at the surface when its centre is within this many d
    landslide_depth: float = 2.0  # a group reaching deeper than this many d below the surface ...
    landslide_min_size: int = 3  # ... with at least this many discs ...
    coherence: float = 0.6  # ... moving together (|mean d| / mean |d|) is a landslide
    avalanche_min_size: int = 2  # surface groups of at least this many discs moving down
    avalanche_surface_fraction: float = 0.5
    rearrangement_max_size: int = 2  # at most this many discs below the surface, descending
    crater_radius: float = 3.0  # groups within this many d of an impact are a crater ...
    crater_min_size: int = 2  # ... when they have at least this many discs ...
    crater_fraction: float = 0.5  # ... and at least this fraction of them lies within crater_radius
    # (a large group that an impact set going, most of it far from the impact, is classified as
    # a landslide or avalanche, not a crater)
    landing_frames: int = 1  # a disc is a candidate once it has been in the pile this many frames
    link_gap: float = 0.25  # moving discs closer than link_gap * (R_i + R_j) form one group
    merge: bool = True  # an event going on over consecutive frame pairs is one event


@dataclass
class Event:
    kind: str  # one of EVENT_KINDS
    t_start: float
    t_end: float
    frame: int  # index of the frame at the start of the interval
    size: int  # number of discs that moved
    depth: float  # the deepest disc's centre below the surface (m)
    mean_depth: float
    x: float  # centroid of the group (m)
    y: float
    displacement: float  # mean displacement of the group's discs (m)
    direction: float  # direction of the mean displacement (degrees, 0 = +x, -90 = down)
    discs: list[int] = field(default_factory=list)
    slip_angle: float = math.nan  # landslides: the slip line's angle (degrees)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _groups(snap: Snapshot, moving: np.ndarray, link_gap: float) -> list[np.ndarray]:
    idx = np.flatnonzero(moving)
    if len(idx) == 0:
        return []
    a, b = near_pairs(snap, gap_tol=link_gap, mask=moving)
    pos = {k: n for n, k in enumerate(idx)}
    la = np.array([pos[k] for k in a], dtype=np.int64)
    lb = np.array([pos[k] for k in b], dtype=np.int64)
    lab = components(len(idx), la, lb)
    return [idx[lab == u] for u in np.unique(lab)]


def _slip_angle(snap: Snapshot, group: np.ndarray, moving: np.ndarray, pile: np.ndarray) -> float:
    """Angle of the line between the group and the resting discs below it (TLS fit of the
    midpoints of the near pairs moving-resting)."""
    a, b = near_pairs(snap, gap_tol=0.25, mask=pile)
    g = np.zeros(snap.n_discs, dtype=bool)
    g[group] = True
    rest = pile & ~moving
    sel = (g[a] & rest[b]) | (g[b] & rest[a])
    if sel.sum() < 3:
        return math.nan
    mid = 0.5 * (snap.position[a[sel]] + snap.position[b[sel]]).astype(float)
    c, d, _, _ = total_least_squares(mid)
    return math.degrees(math.atan2(d[1], d[0]))


def detect_events(frames: Sequence[Snapshot], params: EventParams | None = None, **kw) -> list[Event]:
    """Rearrangements between consecutive frames of a series, classified.

    Disc k is the same disc in every frame (new discs are appended). Between frames a and b
    the candidates are the discs that have been in the pile (`pile_mask`) for the last
    `landing_frames` + 1 frames up to a: the disc falling from the drop point, and the disc that
    has just landed and still bounces, are not candidates. A disc moved if its displacement
    exceeds move * R. Moving discs closer than link_gap * (R_i + R_j) (in frame a) form a group.
    A group is, in this order:
      crater               >= crater_min_size discs, at least crater_fraction of them within
                           crater_radius of an impact (a disc that joined the pile between a
                           and b; only its landing point is used, it is not counted in the
                           size); a group mostly far from the impact goes on to the next classes;
      internal_landslide   >= landslide_min_size discs, reaching deeper than landslide_depth
                           below the surface, moving coherently;
      surface_avalanche    >= avalanche_min_size discs, mostly surface discs, moving down;
      internal_rearrangement <= rearrangement_max_size discs, all below the surface layer,
                           moving down while their neighbours stay;
      other                anything else that moved (e.g. a single surface disc rolling).
    Depths are measured in frame a. With params.merge, events of the same kind sharing a disc
    in consecutive intervals are one event.
    """
    P = params or EventParams(**kw)
    tracker = EventTracker(P)
    events = [e for snap in frames for e in tracker.add(snap)]
    if P.merge:
        events = merge_events(events)
    return events


class EventTracker:
    """The events of a series found frame by frame: add(snap) gives the (unmerged) events of
    the interval from the previous frame to snap. What detect_events runs, and what a time
    series written as the run goes uses (it cannot wait for the whole series)."""

    def __init__(self, params: EventParams | None = None):
        self.P = params or EventParams()
        self.before: PileContext | None = None  # the previous frame, frame a of the next interval
        self.streak = np.zeros(0, dtype=np.int64)  # frames in a row each disc has been in the pile
        self.fi = -1  # the index of the last frame added

    def add(self, snap: Snapshot) -> list[Event]:
        P = self.P
        self.fi += 1
        fi = self.fi
        after = PileContext.of(snap)
        if self.before is None:
            self.before = after
            self.streak = after.pile.astype(np.int64) * (P.landing_frames + 1)  # the first frame: settled
            return []
        ctx_a, self.before = self.before, after
        a, b = ctx_a.snap, after.snap
        pile_a, pile_b = ctx_a.pile, after.pile
        na = a.n_discs
        grown = np.zeros(b.n_discs, dtype=np.int64)
        grown[:min(len(self.streak), b.n_discs)] = self.streak[:b.n_discs]
        streak_a = grown[:na].copy()
        self.streak = np.where(pile_b, grown + 1, 0)
        if na == 0 or b.n_discs < na or not pile_a.any():
            return []
        d_mean = 2.0 * float(np.mean(a.radius[pile_a]))
        disp = b.position[:na].astype(float) - a.position.astype(float)
        dist = np.hypot(disp[:, 0], disp[:, 1])
        moving = pile_a & (streak_a > P.landing_frames) & (dist > P.move * a.radius)
        # impacts: discs that were not in the pile in a (falling, or new) and are in b
        joined = np.flatnonzero(pile_b[:na] & ~pile_a)
        new = np.arange(na, b.n_discs)
        joined = np.concatenate([joined, new[pile_b[na:]]])
        impacts = b.position[joined].astype(float) if len(joined) else np.zeros((0, 2))
        if not moving.any():
            return []
        depth = depth_below_surface(a, ctx_a.surface)
        events: list[Event] = []
        at_surface = depth <= P.surface_depth * d_mean
        for g in _groups(a, moving, P.link_gap):
            cen = a.position[g].astype(float).mean(axis=0)
            md = disp[g].mean(axis=0)
            coh = float(np.hypot(*md) / dist[g].mean())
            dmax, dmean = float(depth[g].max()), float(depth[g].mean())
            surf_frac = float(at_surface[g].mean())
            kind = "other"
            near = np.zeros(len(g), dtype=bool)
            if len(impacts):
                gap = np.hypot(*(a.position[g][:, None, :] - impacts[None, :, :]).transpose(2, 0, 1))
                near = gap.min(axis=1) <= P.crater_radius * d_mean
            if len(g) >= P.crater_min_size and near.any() and near.mean() >= P.crater_fraction:
                kind = "crater"
            elif len(g) >= P.landslide_min_size and dmax > P.landslide_depth * d_mean and coh >= P.coherence:
                kind = "internal_landslide"
            elif len(g) >= P.avalanche_min_size and surf_frac >= P.avalanche_surface_fraction and md[1] < 0:
                kind = "surface_avalanche"
            elif len(g) <= P.rearrangement_max_size and not at_surface[g].any() and md[1] < 0:
                kind = "internal_rearrangement"
            ev = Event(kind, float(a.time), float(b.time), fi - 1, int(len(g)), dmax, dmean, float(cen[0]),
                       float(cen[1]), float(np.hypot(*md)), float(math.degrees(math.atan2(md[1], md[0]))),
                       [int(k) for k in g])
            if kind == "internal_landslide":
                ev.slip_angle = _slip_angle(a, g, moving, pile_a)
            events.append(ev)
        return events


def merge_events(events: list[Event]) -> list[Event]:
    """Events of one kind sharing a disc in consecutive intervals, as one event each."""
    by_frame: dict[int, list[Event]] = {}
    for e in events:
        by_frame.setdefault(e.frame, []).append(e)
    merger = EventMerger()
    for f in sorted(by_frame):
        merger.add(f, by_frame[f])
    return merger.events


class EventMerger:
    """merge_events interval by interval: add(frame, the events of that interval) in frame
    order; `events` holds the merged events so far (a host event grows in place)."""

    def __init__(self):
        self.events: list[Event] = []
        self._open: list[Event] = []  # events that ended at the previous interval
        self._last_frame: int | None = None

    def add(self, frame: int, events: list[Event]) -> list[Event]:
        """Merge the events of interval `frame`; returns those that start a new event."""
        started, still = [], []
        for e in events:
            host = None
            if self._last_frame == frame - 1:
                for o in self._open:
                    if o.kind == e.kind and set(o.discs) & set(e.discs):
                        host = o
                        break
            if host is None:
                self.events.append(e)
                started.append(e)
                still.append(e)
            else:
                merged = sorted(set(host.discs) | set(e.discs))
                host.t_end = e.t_end
                host.depth = max(host.depth, e.depth)
                host.displacement += e.displacement
                host.size = len(merged)
                host.discs = merged
                if host not in still:
                    still.append(host)
        self._open = still
        self._last_frame = frame
        return started


def event_summary(events: list[Event]) -> dict[str, Any]:
    """Per kind: the number of events, their mean and their largest size (discs)."""
    out: dict[str, Any] = {}
    for k in EVENT_KINDS:
        ev = [e for e in events if e.kind == k]
        out[k] = {"count": len(ev), "mean_size": float(np.mean([e.size for e in ev])) if ev else math.nan,
                  "max_size": int(max((e.size for e in ev), default=0))}
    return out
