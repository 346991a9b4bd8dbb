"""The pile's surface: the upper envelope of `pile_mask`, its morphological smoothing, and the
depth of every disc below it."""

from __future__ import annotations

import math

import numpy as np

from ..io.snapshot import Snapshot
from .envelope import Surface, upper_envelope
from .pile import pile_mask


def surface(snap: Snapshot, dx: float | None = None, pile: np.ndarray | None = None) -> Surface:
    """The pile's surface: the top-most disc over every column of width dx.

    dx defaults to a quarter of the smallest pile radius; pile defaults to `pile_mask`. A disc
    is a surface disc if it is the top-most one over at least one column, i.e. it is seen from
    straight above.
    """
    return upper_envelope(snap, pile_mask(snap) if pile is None else pile, dx)


def _semicircle_filter(h: np.ndarray, dx: float, radius: float, op: str) -> np.ndarray:
    """min_u (h(x+u) - c(u)) ('erode') or max_u (h(x+u) + c(u)) ('dilate'), c(u) =
    sqrt(radius^2 - u^2), |u| <= radius; outside the samples h is 0 (the floor)."""
    k = int(radius / dx)
    hp = np.concatenate([np.zeros(k), h, np.zeros(k)])
    out = np.full(len(h), np.inf if op == "erode" else -np.inf)
    for u in range(-k, k + 1):
        cap = math.sqrt(max(radius * radius - (u * dx) ** 2, 0.0))
        seg = hp[k + u:k + u + len(h)]
        out = np.minimum(out, seg - cap) if op == "erode" else np.maximum(out, seg + cap)
    return out


def eroded_profile(s: Surface, depth: float) -> np.ndarray:
    """g(x): the highest y at which a disc of radius `depth` centred at (x, y) lies below the
    envelope everywhere (the envelope eroded by a semicircle)."""
    if len(s.xs) < 2:
        return s.h - depth
    return _semicircle_filter(s.h, s.xs[1] - s.xs[0], depth, "erode")


def opened_profile(h: np.ndarray, dx: float, radius: float) -> np.ndarray:
    """h as a ball of `radius` pushed up from below sees it (morphological opening): peaks
    narrower than the ball (a single column of discs balancing on the top) are cut off."""
    if len(h) < 2 or radius <= 0:
        return h.copy()
    k = int(radius / dx) + 1
    hp = np.concatenate([np.zeros(2 * k), h, np.zeros(2 * k)])
    centre = _semicircle_filter(hp, dx, radius, "erode")  # highest centre of the ball below h
    opened = _semicircle_filter(centre, dx, radius, "dilate")  # the ball's upper edge
    return np.clip(opened[2 * k:2 * k + len(h)], 0.0, h)


def closed_profile(s: Surface, radius: float) -> np.ndarray:
    """The envelope as a ball of `radius` rolling over it sees it (morphological closing):
    the cusps and valleys narrower than the ball are filled."""
    if len(s.xs) < 2 or radius <= 0:
        return s.h.copy()
    dx = s.xs[1] - s.xs[0]
    k = int(radius / dx) + 1
    hp = np.concatenate([np.zeros(2 * k), s.h, np.zeros(2 * k)])
    centre = _semicircle_filter(hp, dx, radius, "dilate")  # lowest centre height of the ball
    closed = _semicircle_filter(centre, dx, radius, "erode")  # the ball's lower edge
    return np.maximum(closed[2 * k:2 * k + len(s.h)], s.h)


def depth_below_surface(snap: Snapshot, s: Surface | None = None) -> np.ndarray:
    """Distance of every disc centre to the surface envelope (m); surface discs have about
    their radius. Points above the envelope get a negative depth."""
    s = surface(snap) if s is None else s
    p = snap.position.astype(float)
    if len(s.xs) == 0:
        return np.full(snap.n_discs, np.nan)
    pts = np.stack([s.xs, s.h], axis=1)
    out = np.empty(snap.n_discs)
    for a in range(0, snap.n_discs, 256):  # in blocks: the distance matrix of all discs is large
        q = p[a:a + 256]
        d2 = ((q[:, None, :] - pts[None, :, :]) ** 2).sum(axis=2)
        out[a:a + 256] = np.sqrt(d2.min(axis=1))
    above = p[:, 1] > s.at(p[:, 0])
    out[above] *= -1.0
    return out
