"""The angle of repose: a straight line fitted to each flank's surface discs (docs/analysis.md)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..io.snapshot import Snapshot
from .context import PileContext
from .envelope import Surface
from .surface import closed_profile, opened_profile, surface


@dataclass
class FlankFit:
    """A straight-line fit to one flank's surface discs (total least squares on the centres)."""

    side: str
    angle: float  # degrees, positive: the slope rising towards the top
    error: float  # one standard error of the angle (degrees)
    n_points: int
    points: np.ndarray  # (n, 2): the centres used in the fit
    centre: tuple[float, float]  # a point on the line
    direction: tuple[float, float]  # unit vector along the line
    x_range: tuple[float, float]
    residual: float  # rms perpendicular distance of the points to the line (m)


@dataclass
class ReposeFit:
    left: FlankFit
    right: FlankFit
    height: float  # pile height: the top of the envelope (m)
    toe_height: float  # points below this height are the toe (excluded)
    top_left: float  # x where the left flank ends (first peak from the left)
    top_right: float
    apex_height_left: float
    apex_height_right: float
    surface: Surface = field(repr=False)

    @property
    def angles(self) -> tuple[float, float]:
        return (self.left.angle, self.right.angle)


def total_least_squares(points: np.ndarray):
    """The line through `points` closest to them perpendicularly: (a point on it, its unit
    direction with dx >= 0, the perpendicular residuals, the standard error of the direction
    in radians)."""
    c = points.mean(axis=0)
    cov = np.cov((points - c).T, bias=True)
    w, v = np.linalg.eigh(cov)
    d = v[:, 1]
    if d[0] < 0:
        d = -d
    perp = (points - c) @ v[:, 0]
    n = len(points)
    lam_min, lam_max = max(w[0], 0.0), max(w[1], 1e-300)
    err = math.sqrt(lam_min / ((n - 2) * lam_max)) if n > 2 else math.inf
    return c, d, perp, err


def _flank(points: np.ndarray, side: str, reject: float, min_points: int, floor_sigma: float):
    nan = FlankFit(side, math.nan, math.nan, len(points), points, (math.nan,) * 2, (math.nan,) * 2,
                   (math.nan, math.nan), math.nan)
    if len(points) < max(min_points, 3):
        return nan
    keep = np.ones(len(points), dtype=bool)
    for _ in range(3):
        c, d, perp, err = total_least_squares(points[keep])
        mad = 1.4826 * np.median(np.abs(perp - np.median(perp)))
        sigma = max(mad, floor_sigma)
        res = np.abs((points - c) @ np.array([-d[1], d[0]]))
        new = res <= reject * sigma
        if new.sum() < max(min_points, 3) or np.array_equal(new, keep):
            break
        keep = new
    c, d, perp, err = total_least_squares(points[keep])
    slope = math.degrees(math.atan2(d[1], d[0]))  # in (-90, 90]
    angle = slope if side == "left" else -slope
    pts = points[keep]
    return FlankFit(side, angle, math.degrees(err), int(keep.sum()), pts, (float(c[0]), float(c[1])),
                    (float(d[0]), float(d[1])), (float(pts[:, 0].min()), float(pts[:, 0].max())),
                    float(np.sqrt(np.mean(perp**2))))


def fit_angle_of_repose(
    snap: Snapshot,
    toe_fraction: float = 0.1,
    toe_diameters: float = 1.0,
    top_fraction: float = 0.8,
    dip_diameters: float = 2.0,
    ball_diameters: float = 1.0,
    reject: float = 3.0,
    min_points: int = 4,
    dx: float | None = None,
    ctx: PileContext | None = None,
) -> ReposeFit:
    """The angle of repose of each flank, fitted to the surface discs between toe and top.

    Method (docs/analysis.md): the surface is the upper envelope of the pile (`surface`).
    Scanning from the left toe towards the right, the left flank ends at its first peak: the
    highest point reached before the envelope, smoothed by a ball of `ball_diameters` times the
    largest pile diameter rolled over it and pushed up under it (the cusps between large
    surface discs filled, a single column balancing on the top cut off), falls more than
    `dip_diameters` mean diameters below it (a crater, or the valley of a two-peaked pile), or
    the pile's highest point if it comes first. The surface discs of the flank whose centre
    lies above the toe height (max(toe_fraction * H, toe_diameters mean diameters)) and below
    top_fraction times the flank's peak height are fitted by a straight line (total least
    squares on their centres, outliers beyond `reject` robust sigmas removed). The right flank
    is the mirror image. Returns angles in degrees with one standard error each; NaN where
    fewer than `min_points` discs are left. ctx: the snapshot's PileContext, if made already.
    """
    ctx = PileContext.of(snap) if ctx is None else ctx
    s = ctx.surface if dx is None else surface(snap, dx=dx, pile=ctx.pile)
    nan_fit = FlankFit("left", math.nan, math.nan, 0, np.zeros((0, 2)), (math.nan,) * 2,
                       (math.nan,) * 2, (math.nan, math.nan), math.nan)
    if len(s.xs) == 0:
        return ReposeFit(nan_fit, FlankFit(**{**asdict(nan_fit), "side": "right"}), 0.0, 0.0,
                         math.nan, math.nan, 0.0, 0.0, s)
    pile = s.pile
    d_mean = 2.0 * float(np.mean(snap.radius[pile]))
    H = s.height
    toe = max(toe_fraction * H, toe_diameters * d_mean)
    dip = dip_diameters * d_mean
    covered = s.owner >= 0

    ball = ball_diameters * 2.0 * float(snap.radius[pile].max())
    hc = opened_profile(closed_profile(s, ball), s.xs[1] - s.xs[0] if len(s.xs) > 1 else 1.0, ball)

    def first_peak(h: np.ndarray) -> int:
        run = np.maximum.accumulate(h)
        top = h.max()
        fall = np.flatnonzero((run - h > dip) | (h >= top - 1e-12))
        if len(fall) == 0:
            return int(np.argmax(h))
        k = int(fall[0])
        if h[k] >= top - 1e-12:
            return k
        return int(np.argmax(h[:k + 1]))

    kl = first_peak(hc)
    kr = len(s.h) - 1 - first_peak(hc[::-1])
    x = snap.position[:, 0].astype(float)
    y = snap.position[:, 1].astype(float)

    def flank_points(cols: np.ndarray, peak_h: float) -> np.ndarray:
        discs = np.unique(s.owner[cols[covered[cols]]])
        discs = discs[(y[discs] >= toe) & (y[discs] <= top_fraction * peak_h)]
        return np.stack([x[discs], y[discs]], axis=1) if len(discs) else np.zeros((0, 2))

    hl, hr = float(hc[kl]), float(hc[kr])
    floor_sigma = 0.05 * d_mean
    left = _flank(flank_points(np.arange(0, kl + 1), hl), "left", reject, min_points, floor_sigma)
    right = _flank(flank_points(np.arange(kr, len(s.h)), hr), "right", reject, min_points, floor_sigma)
    return ReposeFit(left, right, H, toe, float(s.xs[kl]), float(s.xs[kr]), hl, hr, s)


def angle_of_repose(snap: Snapshot, **kw) -> tuple[float, float]:
    """(left, right) angle of repose in degrees; see `fit_angle_of_repose`."""
    return fit_angle_of_repose(snap, **kw).angles
