"""Measurements on snapshots (numpy only): the pile's structure, contacts, forces and events."""

from __future__ import annotations

import numpy as np

from .snapshots import Snapshot


def contact_components(snap: Snapshot) -> np.ndarray:
    """Label of the connected group of each disc through disc-disc contacts (union-find)."""
    parent = np.arange(snap.n_discs)

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    c = snap.contacts
    for a, b in zip(c.i[c.j >= 0], c.j[c.j >= 0]):
        ra, rb = find(int(a)), find(int(b))
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    return np.array([find(k) for k in range(snap.n_discs)], dtype=np.int64)


def discs_apart_from_pile(snap: Snapshot) -> int:
    """How many discs are not in the pile: the largest group of discs connected by contacts."""
    if snap.n_discs == 0:
        return 0
    labels = contact_components(snap)
    return int(snap.n_discs - np.bincount(labels).max())
