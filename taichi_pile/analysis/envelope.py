"""The upper envelope of a set of discs, sampled in columns: the geometry under "the surface".

It knows nothing of which discs make the pile, so that `pile_mask` can use it to find the
discs caged under the largest connected group.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..io.snapshot import Snapshot


@dataclass
class Surface:
    """The upper envelope of the pile sampled every dx: h[k] is the highest disc top at xs[k]
    (0 where no pile disc covers xs[k]) and owner[k] the disc it belongs to (-1 if none)."""

    xs: np.ndarray
    h: np.ndarray
    owner: np.ndarray
    pile: np.ndarray  # bool (N,): the pile's discs
    discs: np.ndarray  # indices of the surface discs (owners of at least one sample)

    @property
    def height(self) -> float:
        return float(self.h.max()) if len(self.h) else 0.0

    def at(self, x) -> np.ndarray:
        """The envelope height at x (linear interpolation; 0 outside the pile)."""
        return np.interp(x, self.xs, self.h, left=0.0, right=0.0)


def upper_envelope(snap: Snapshot, pile: np.ndarray, dx: float | None = None) -> Surface:
    """The top-most disc of `pile` (a bool mask) over every column of width dx.

    dx defaults to a quarter of the smallest radius in `pile`. A disc is a surface disc if it
    is the top-most one over at least one column, i.e. it is seen from straight above.
    """
    pile = np.asarray(pile, dtype=bool)
    idx = np.flatnonzero(pile)
    if len(idx) == 0:
        z = np.zeros(0)
        return Surface(z, z.copy(), np.zeros(0, dtype=np.int64), pile, np.zeros(0, dtype=np.int64))
    x = snap.position[idx, 0].astype(float)
    y = snap.position[idx, 1].astype(float)
    r = snap.radius[idx].astype(float)
    dx = float(dx) if dx else 0.25 * float(r.min())
    x0 = float((x - r).min())
    n = int(math.ceil(((x + r).max() - x0) / dx)) + 1
    xs = x0 + dx * np.arange(n)
    # every (disc, column) pair the disc covers, then the highest disc top per column
    i0 = np.clip(np.ceil((x - r - x0) / dx - 1e-9).astype(np.int64), 0, n - 1)
    i1 = np.clip(np.floor((x + r - x0) / dx + 1e-9).astype(np.int64), 0, n - 1)
    cnt = np.maximum(i1 - i0 + 1, 0)
    disc = np.repeat(np.arange(len(idx)), cnt)
    offs = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    col = i0[disc] + offs
    top = y[disc] + np.sqrt(np.maximum(r[disc] ** 2 - (xs[col] - x[disc]) ** 2, 0.0))
    order = np.lexsort((-top, col))
    col_s, first = np.unique(col[order], return_index=True)
    h = np.zeros(n)
    owner = np.full(n, -1, dtype=np.int64)
    h[col_s] = top[order][first]
    owner[col_s] = idx[disc[order][first]]
    return Surface(xs, h, owner, pile, np.unique(owner[owner >= 0]))
