"""Rotating drum: the free-surface angle over time, the avalanches in it, the maximum angle of
stability, the angle of repose after an avalanche, and the flow regime (docs/analysis.md,
"Rotating drum").

Sign convention: the angle is measured from the horizontal, in degrees, positive when the
surface rises towards +x. A drum turning counter-clockwise (omega > 0) carries the material up
its right side, so its angle is positive; a clockwise drum's is negative. The avalanche
detector and the statistics work on the magnitude along the rotation (the series multiplied by
the sign of its median), so the angles they report are positive either way.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Iterable, Sequence

import numpy as np

from ..io.snapshot import Snapshot

REGIMES = ("avalanching", "continuous", "undetermined")
# A disc flows when it moves faster than this (m/s) relative to the drum's rigid rotation; the
# flow is continuous when at most QUIET_CONTINUOUS of the frames have no disc flowing (an
# intermittent flow stops between its avalanches: the bed turns with the drum as a solid).
FLOW_SPEED = 0.05
QUIET_CONTINUOUS = 0.02


@dataclass
class SurfaceAngle:
    """A straight line fitted to the tops of the surface discs of one snapshot.

    angle: degrees against the horizontal (module docstring for the sign); error: its standard
    error (degrees); slope, intercept: y = intercept + slope x (m) through the tops; points:
    (n, 2) the tops used (x of the centre, y of the centre + radius); x_range: the central
    part binned.
    """

    time: float
    angle: float
    error: float
    slope: float
    intercept: float
    n_points: int
    points: np.ndarray = field(repr=False)
    x_range: tuple[float, float] = (math.nan, math.nan)


def free_surface_angle(snap: Snapshot, mask: np.ndarray | None = None, central: float = 0.6,
                       bin_width: float | None = None, reject: float = 3.0) -> SurfaceAngle:
    """The free-surface angle of the material (see SurfaceAngle).

    The material is `mask` (default: every mobile disc; glued discs are the drum's wall). The
    central part is the middle `central` fraction of the material's x extent (the ends touch
    the wall and curve). It is cut into bins of `bin_width` (default: the mean diameter); in
    each, the disc whose top (centre y + radius) is highest is a surface disc. y = a + b x is
    fitted to their tops by least squares; points further than `reject` robust standard
    deviations (1.4826 median absolute deviation, at least a quarter diameter) from the line
    are dropped and the line refitted (discs in flight above the surface), up to five times.
    NaN with fewer than 3 points.
    """
    sel = ~np.asarray(snap.frozen, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    p = np.asarray(snap.position, dtype=float)[sel]
    r = np.asarray(snap.radius, dtype=float)[sel]
    nan = SurfaceAngle(float(snap.time), math.nan, math.nan, math.nan, math.nan, 0, np.zeros((0, 2)))
    if len(p) < 3:
        return nan
    d = 2.0 * float(r.mean())
    w = d if bin_width is None else float(bin_width)
    if not w > 0:
        raise ValueError(f"free_surface_angle: bin_width must be positive; got {bin_width}")
    if not 0 < central <= 1:
        raise ValueError(f"free_surface_angle: central must be in (0, 1]; got {central}")
    xa, xb = float(p[:, 0].min()), float(p[:, 0].max())
    xm, half = 0.5 * (xa + xb), 0.5 * central * (xb - xa)
    lo, hi = xm - half, xm + half
    nb = max(int((hi - lo) / w), 1)
    b = np.floor((p[:, 0] - lo) / ((hi - lo) / nb)).astype(np.int64)
    inside = (b >= 0) & (b < nb)
    top = p[:, 1] + r
    idx = np.flatnonzero(inside)
    if len(idx) == 0:
        return nan
    order = idx[np.lexsort((-top[idx], b[idx]))]  # by bin, highest first
    first = order[np.concatenate([[True], b[order][1:] != b[order][:-1]])]
    pts = np.stack([p[first, 0], top[first]], axis=1)
    if len(pts) < 3:
        return SurfaceAngle(float(snap.time), math.nan, math.nan, math.nan, math.nan, len(pts), pts, (lo, hi))
    keep = np.ones(len(pts), dtype=bool)
    for _ in range(5):
        A = np.stack([np.ones(keep.sum()), pts[keep, 0]], axis=1)
        (a0, b0), *_ = np.linalg.lstsq(A, pts[keep, 1], rcond=None)
        res = pts[:, 1] - (a0 + b0 * pts[:, 0])
        mad = 1.4826 * float(np.median(np.abs(res[keep] - np.median(res[keep]))))
        new = np.abs(res) <= reject * max(mad, 0.25 * d)
        if new.sum() < 3 or np.array_equal(new, keep):
            break
        keep = new
    x, y = pts[keep, 0], pts[keep, 1]
    A = np.stack([np.ones(len(x)), x], axis=1)
    (a0, b0), *_ = np.linalg.lstsq(A, y, rcond=None)
    res = y - (a0 + b0 * x)
    sxx = float(np.sum((x - x.mean()) ** 2))
    se = math.sqrt(float(res @ res) / (len(x) - 2) / sxx) if len(x) > 2 and sxx > 0 else math.inf
    return SurfaceAngle(float(snap.time), math.degrees(math.atan(b0)), math.degrees(se / (1.0 + b0 * b0)),
                        float(b0), float(a0), int(len(x)), pts[keep], (lo, hi))


@dataclass
class AngleSeries:
    """The free-surface angle of each frame: times (s), angles and errors (degrees), n_points."""

    times: np.ndarray
    angles: np.ndarray
    errors: np.ndarray
    n_points: np.ndarray


def surface_angles(frames: Iterable[Snapshot], **kw) -> AngleSeries:
    """free_surface_angle of every frame (keywords passed on); frame_start and frame_end of
    the avalanches found in it index this series."""
    fits = [free_surface_angle(s, **kw) for s in frames]
    return AngleSeries(np.array([f.time for f in fits], dtype=float), np.array([f.angle for f in fits], dtype=float),
                       np.array([f.error for f in fits], dtype=float), np.array([f.n_points for f in fits]))


@dataclass
class Avalanche:
    """One drop of the angle from a local maximum to the following local minimum.

    t_start, t_end: the times of the maximum and the minimum (s); frame_start, frame_end: their
    indices in the series; angle_before, angle_after: the angle there (degrees, magnitude along
    the rotation); drop = before - after. size: the discs that moved more than `move` radii
    between the two frames, apart from the drum's rigid rotation (-1 until measured).
    complete: False when the series ended before the angle rose again.
    """

    t_start: float
    t_end: float
    frame_start: int
    frame_end: int
    angle_before: float
    angle_after: float
    drop: float
    size: int = -1
    complete: bool = True

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _sign(angles: np.ndarray) -> float:
    ok = angles[~np.isnan(angles)]
    return -1.0 if len(ok) and float(np.median(ok)) < 0 else 1.0


def detect_avalanches(times, angles, threshold: float = 2.0, rise: float | None = None) -> list[Avalanche]:
    """The avalanches of an angle series: drops of more than `threshold` degrees from a local
    maximum to the following local minimum.

    The series is read in its magnitude along the rotation (module docstring); NaN angles (a
    frame without a fit) are skipped. Hysteresis keeps noise from splitting or ending an
    avalanche: an avalanche starts at the running maximum once the angle has fallen more than
    `threshold` below it, and ends at the running minimum once the angle has risen more than
    `rise` (default threshold / 2) above it; the running maximum then starts again.
    """
    t = np.asarray(times, dtype=float)
    a = np.asarray(angles, dtype=float)
    if len(t) != len(a):
        raise ValueError(f"detect_avalanches: {len(t)} times but {len(a)} angles")
    if not threshold > 0:
        raise ValueError(f"detect_avalanches: threshold must be positive; got {threshold}")
    rise = 0.5 * threshold if rise is None else float(rise)
    idx = np.flatnonzero(~np.isnan(a))
    a = a * _sign(a)
    out: list[Avalanche] = []

    def close(i_max: int, i_min: int, complete: bool) -> None:
        out.append(Avalanche(float(t[i_max]), float(t[i_min]), int(i_max), int(i_min), float(a[i_max]),
                             float(a[i_min]), float(a[i_max] - a[i_min]), complete=complete))

    if len(idx) == 0:
        return out
    i_max, i_min, falling = idx[0], idx[0], False
    for i in idx[1:]:
        if not falling:
            if a[i] > a[i_max]:
                i_max = i
            elif a[i] < a[i_max] - threshold:
                falling, i_min = True, i
        else:
            if a[i] < a[i_min]:
                i_min = i
            elif a[i] > a[i_min] + rise:
                close(i_max, i_min, True)
                falling, i_max = False, i
    if falling:
        close(i_max, i_min, False)
    return out


def moved_discs(a: Snapshot, b: Snapshot, centre: tuple[float, float] | None = None, omega: float = 0.0,
                move: float = 1.0) -> np.ndarray:
    """Indices of the mobile discs that moved more than `move` radii from snapshot a to b, apart
    from the rigid rotation by omega (rad/s, counter-clockwise) about `centre` over b.time - a.time
    (the drum carrying its material); with centre None, the plain displacement."""
    n = min(a.n_discs, b.n_discs)
    pa = np.asarray(a.position, dtype=float)[:n]
    pb = np.asarray(b.position, dtype=float)[:n]
    if centre is not None:
        c = np.asarray(centre, dtype=float)
        th = omega * (float(b.time) - float(a.time))
        rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
        pa = c + (pa - c) @ rot.T
    dist = np.hypot(*(pb - pa).T)
    mobile = ~np.asarray(a.frozen, dtype=bool)[:n]
    return np.flatnonzero(mobile & (dist > move * np.asarray(a.radius, dtype=float)[:n]))


@dataclass
class DrumAnalysis:
    """The angle series of a drum and what it shows (angles in degrees, magnitude along the
    rotation; sign: +1 for a series rising towards +x, -1 otherwise).

    max_stability, max_stability_std: mean and standard deviation of the angles before the
    complete avalanches (the maximum angle of stability); repose, repose_std: of the angles
    after them (the angle of repose after an avalanche); NaN without avalanches. mean_angle,
    angle_std: of the whole series (the dynamic angle of a continuous flow). spread: the 5-95
    percentile range of the angle. quiet_fraction: the fraction of frames in which no disc
    flows (flowing_discs; NaN when the frames were not given), flowing_median: the median number
    of discs flowing in a frame. regime, when the flow is known: "continuous" (the flow never
    stops: quiet_fraction <= QUIET_CONTINUOUS, whatever the angle does), "avalanching" (it
    stops between complete avalanches), "undetermined" (it stops, with no complete avalanche);
    from the angle alone: "avalanching" (a complete avalanche), "continuous" (none, and the
    spread within `band`), "undetermined" (none, the angle wanders).
    """

    series: AngleSeries
    avalanches: list[Avalanche]
    threshold: float
    band: float
    sign: float
    max_stability: float
    max_stability_std: float
    repose: float
    repose_std: float
    mean_angle: float
    angle_std: float
    spread: float
    regime: str
    quiet_fraction: float = math.nan
    flowing_median: float = math.nan

    @property
    def n_avalanches(self) -> int:
        return sum(1 for v in self.avalanches if v.complete)

    def to_dict(self) -> dict[str, Any]:
        d = {k: v for k, v in asdict(self).items() if k not in ("series", "avalanches")}
        d["avalanches"] = [v.to_dict() for v in self.avalanches]
        d["n_avalanches"] = self.n_avalanches
        d["times"] = self.series.times.tolist()
        d["angles"] = self.series.angles.tolist()
        return d


def _mean_std(v: list[float]) -> tuple[float, float]:
    if not v:
        return math.nan, math.nan
    return float(np.mean(v)), float(np.std(v, ddof=1)) if len(v) > 1 else 0.0


def flowing_discs(snap: Snapshot, centre: tuple[float, float] | None = None, omega: float = 0.0,
                  speed: float = FLOW_SPEED) -> int:
    """How many mobile discs move faster than `speed` (m/s) relative to the drum turning at
    omega about centre (a disc carried by the drum as part of a solid bed moves at 0)."""
    mobile = ~np.asarray(snap.frozen, dtype=bool)
    v = np.asarray(snap.velocity, dtype=float)[mobile]
    if centre is not None and omega:
        rel = np.asarray(snap.position, dtype=float)[mobile] - np.asarray(centre, dtype=float)
        v = v - omega * np.stack([-rel[:, 1], rel[:, 0]], axis=1)
    return int(np.sum(np.hypot(v[:, 0], v[:, 1]) > speed))


def drum_statistics(series: AngleSeries, avalanches: list[Avalanche], threshold: float = 2.0,
                    band: float | None = None, flowing: np.ndarray | None = None) -> DrumAnalysis:
    """DrumAnalysis of an angle series and its avalanches (band defaults to the threshold);
    flowing: the number of discs flowing in each frame (flowing_discs), which decides the
    regime when given."""
    band = threshold if band is None else float(band)
    a = series.angles[~np.isnan(series.angles)]
    sign = _sign(series.angles)
    mag = a * sign
    done = [v for v in avalanches if v.complete]
    ms, ms_sd = _mean_std([v.angle_before for v in done])
    rp, rp_sd = _mean_std([v.angle_after for v in done])
    if len(mag):
        mean, sd = float(mag.mean()), float(mag.std(ddof=1)) if len(mag) > 1 else 0.0
        spread = float(np.percentile(mag, 95) - np.percentile(mag, 5))
    else:
        mean = sd = spread = math.nan
    quiet, median = math.nan, math.nan
    if flowing is not None and len(flowing):
        flowing = np.asarray(flowing)
        quiet, median = float(np.mean(flowing == 0)), float(np.median(flowing))
        regime = "continuous" if quiet <= QUIET_CONTINUOUS else "avalanching" if done else "undetermined"
    elif done:
        regime = "avalanching"
    elif len(mag) and spread <= band:
        regime = "continuous"
    else:
        regime = "undetermined"
    return DrumAnalysis(series, avalanches, float(threshold), band, sign, ms, ms_sd, rp, rp_sd, mean, sd, spread,
                        regime, quiet, median)


def analyze_drum(frames: Sequence[Snapshot], centre: tuple[float, float] | None = None, omega: float = 0.0,
                 threshold: float = 2.0, rise: float | None = None, band: float | None = None,
                 t_min: float = 0.0, move: float = 1.0, **surface_kw) -> DrumAnalysis:
    """The drum analysis of a snapshot series: the free-surface angle of every frame from t_min
    on (the start-up before it is left out), the avalanches (detect_avalanches), the size of
    each (moved_discs between its first and last frame, apart from the rotation by omega about
    centre), the discs flowing in each frame (flowing_discs), and the statistics
    (drum_statistics). surface_kw go to free_surface_angle."""
    keep = [k for k in range(len(frames)) if float(_time(frames, k)) >= t_min]
    flowing = np.zeros(len(keep), dtype=np.int64)

    def angles_counting_flow():  # one frame in memory at a time
        for n, k in enumerate(keep):
            snap = frames[k]
            flowing[n] = flowing_discs(snap, centre, omega)
            yield snap

    series = surface_angles(angles_counting_flow(), **surface_kw)
    avalanches = detect_avalanches(series.times, series.angles, threshold, rise)
    for v in avalanches:
        v.size = int(len(moved_discs(frames[keep[v.frame_start]], frames[keep[v.frame_end]], centre, omega, move)))
    return drum_statistics(series, avalanches, threshold, band, flowing)


def _time(frames: Sequence[Snapshot], k: int) -> float:
    """The time of frame k, from the series' index when it has one (a run's frames are read lazily)."""
    times = getattr(frames, "times", None)
    return float(times[k]) if times is not None else float(frames[k].time)
