"""Which discs make the pile: groups connected by contacts, and pairs of discs close together.

"The pile" is the largest group of discs connected by disc-disc contacts (`pile_mask`): discs
splashed away and the disc still falling from the drop point are not part of it and are left
out of every measure of the pile's structure.
"""

from __future__ import annotations

import numpy as np

from ..io.snapshot import Snapshot
from .envelope import upper_envelope


def components(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Connected components of the graph (n nodes, edges a-b): the smallest index of each."""
    labels = np.arange(n, dtype=np.int64)
    if n == 0 or len(a) == 0:
        return labels
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    while True:
        lo = np.minimum(labels[a], labels[b])
        new = labels.copy()
        np.minimum.at(new, a, lo)
        np.minimum.at(new, b, lo)
        new = new[new]  # pointer jumping: a label is the index of a node in the same group
        while True:
            nxt = new[new]
            if np.array_equal(nxt, new):
                break
            new = nxt
        if np.array_equal(new, labels):
            return labels
        labels = new


def contact_components(snap: Snapshot) -> np.ndarray:
    """Label of the connected group of each disc through disc-disc contacts.

    The label of a group is the smallest disc index in it (a disc with no disc-disc contact is
    its own group).
    """
    c = snap.contacts
    keep = c.j >= 0
    return components(snap.n_discs, c.i[keep], c.j[keep])


def pile_mask(snap: Snapshot) -> np.ndarray:
    """True for the discs of the pile: the largest group connected by disc-disc contacts, and
    the discs caged inside it (a small disc under the pile's surface touching nothing but the
    floor, or nothing at all).

    Without any disc-disc contact the pile is the discs touching the floor (by their floor
    contacts, or, with no contacts listed at all, by geometry: within 1 % of R of the floor).
    """
    n = snap.n_discs
    if n == 0:
        return np.zeros(0, dtype=bool)
    c = snap.contacts
    if len(c) == 0:
        return np.asarray(snap.position[:, 1] - snap.radius <= 0.01 * snap.radius)
    labels = contact_components(snap)
    counts = np.bincount(labels, minlength=n)
    if counts.max() <= 1:
        on_floor = np.zeros(n, dtype=bool)
        on_floor[c.i[c.j == -1].astype(np.int64)] = True
        return on_floor
    main = labels == np.argmax(counts)
    s = upper_envelope(snap, main)
    caged = ~main & (snap.position[:, 1] + snap.radius < s.at(snap.position[:, 0]))
    return main | caged


def discs_apart_from_pile(snap: Snapshot) -> int:
    """How many discs are not in the pile (see pile_mask): splashed away, or still falling."""
    return int(snap.n_discs - pile_mask(snap).sum())


def near_pairs(snap: Snapshot, gap_tol: float = 0.1, mask: np.ndarray | None = None):
    """Pairs (i, j), i < j, of discs whose gap is below gap_tol * (R_i + R_j) (geometry only)."""
    idx = np.arange(snap.n_discs) if mask is None else np.flatnonzero(mask)
    if len(idx) < 2:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    p = np.asarray(snap.position, dtype=float)[idx]
    r = np.asarray(snap.radius, dtype=float)[idx]
    cell = 2.0 * r.max() * (1.0 + gap_tol)
    keys = np.floor(p / cell).astype(np.int64)
    out_i, out_j = [], []
    order = np.lexsort((keys[:, 1], keys[:, 0]))
    ks = keys[order]
    # cells -> ranges in the sorted order
    uniq, start, cnt = np.unique(ks, axis=0, return_index=True, return_counts=True)
    where = {(int(a), int(b)): (int(s), int(c)) for (a, b), s, c in zip(uniq, start, cnt)}
    for (cx, cy), (s, c) in where.items():
        mine = order[s:s + c]
        # each pair of neighbouring cells once: this cell and four of its eight neighbours
        for dx, dy in ((0, 0), (1, -1), (1, 0), (1, 1), (0, 1)):
            other = where.get((cx + dx, cy + dy))
            if other is None:
                continue
            theirs = order[other[0]:other[0] + other[1]]
            ii, jj = np.meshgrid(mine, theirs, indexing="ij")
            ii, jj = ii.ravel(), jj.ravel()
            if dx == 0 and dy == 0:
                sel = ii < jj
                ii, jj = ii[sel], jj[sel]
            d = np.hypot(*(p[ii] - p[jj]).T)
            rs = r[ii] + r[jj]
            sel = d - rs < gap_tol * rs
            out_i.append(ii[sel])
            out_j.append(jj[sel])
    a = idx[np.concatenate(out_i)] if out_i else np.zeros(0, dtype=np.int64)
    b = idx[np.concatenate(out_j)] if out_j else np.zeros(0, dtype=np.int64)
    return np.minimum(a, b), np.maximum(a, b)
