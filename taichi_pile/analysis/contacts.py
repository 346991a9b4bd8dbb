"""Contacts and forces: coordination, sticking and sliding, the normal-force distribution, the
orientation of contact normals and the fabric tensor. The load on the floor is in
base_pressure.py."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..io.snapshot import Snapshot
from .base_pressure import floor_pressure  # noqa: F401 - it lived here; its home is base_pressure
from .context import PileContext


def coordination(snap: Snapshot, core: np.ndarray | None = None, min_force: float | None = None,
                 ctx: PileContext | None = None) -> dict[str, Any]:
    """Coordination numbers of the pile's discs: disc-disc contacts per disc (floor apart).

    min_force: count only contacts with normal_force > min_force (default: every listed
    contact). Returns the mean over the pile, over `core` discs (when given), over the discs
    not touching the floor, the distribution {z: number of discs}, the mean number of floor
    contacts of the discs on the floor and the fraction of rattlers (z <= 1).
    """
    pile = (PileContext.of(snap) if ctx is None else ctx).pile
    c = snap.contacts
    keep = np.ones(len(c), dtype=bool) if min_force is None else c.normal_force > min_force
    dd = keep & (c.j >= 0)
    fl = keep & (c.j == -1)  # the floor; walls are j <= -2
    z = np.zeros(snap.n_discs, dtype=np.int64)
    np.add.at(z, c.i[dd].astype(np.int64), 1)
    np.add.at(z, c.j[dd].astype(np.int64), 1)
    zf = np.zeros(snap.n_discs, dtype=np.int64)
    np.add.at(zf, c.i[fl].astype(np.int64), 1)
    zp = z[pile]
    out: dict[str, Any] = {
        "mean": float(zp.mean()) if len(zp) else math.nan,
        "mean_off_floor": float(z[pile & (zf == 0)].mean()) if (pile & (zf == 0)).any() else math.nan,
        "distribution": {int(k): int(v) for k, v in zip(*np.unique(zp, return_counts=True))},
        "n_floor_discs": int((zf[pile] > 0).sum()),
        "floor_contacts": int(fl.sum()),
        "wall_contacts": int((keep & (c.j <= -2)).sum()),
        "rattler_fraction": float(np.mean(zp <= 1)) if len(zp) else math.nan,
        "mean_with_floor": float((zp + zf[pile]).mean()) if len(zp) else math.nan,
    }
    if core is not None:
        zc = z[core & pile]
        out["mean_core"] = float(zc.mean()) if len(zc) else math.nan
    return out


def contact_modes(snap: Snapshot) -> dict[str, float]:
    """Fractions of static (sticking) contacts: disc-disc, disc-floor and all (walls included)."""
    c = snap.contacts
    st = np.asarray(c.static, dtype=bool)
    dd, fl = c.j >= 0, c.j == -1

    def frac(m):
        return float(st[m].mean()) if m.any() else math.nan

    return {"static_fraction": frac(dd), "static_fraction_floor": frac(fl),
            "static_fraction_all": frac(np.ones(len(c), dtype=bool)),
            "sliding_fraction": 1.0 - frac(dd) if dd.any() else math.nan,
            "n_contacts": int(dd.sum()), "n_floor_contacts": int(fl.sum())}


def normal_force_distribution(snap: Snapshot, bins: int = 25, f_max: float = 5.0) -> dict[str, Any]:
    """Distribution P(f) of f = F_n / <F_n> over the disc-disc contacts with F_n > 0."""
    c = snap.contacts
    fn = np.asarray(c.normal_force, dtype=float)[(c.j >= 0)]
    fn = fn[fn > 0]
    if len(fn) == 0:
        return {"n": 0, "mean_force": math.nan, "edges": [], "density": [], "std": math.nan,
                "fraction_above_2": math.nan, "max": math.nan}
    f = fn / fn.mean()
    density, edges = np.histogram(f, bins=bins, range=(0.0, f_max), density=False)
    density = density / (len(f) * (edges[1] - edges[0]))
    return {"n": int(len(f)), "mean_force": float(fn.mean()), "edges": edges.tolist(),
            "density": density.tolist(), "std": float(f.std()), "fraction_above_2": float(np.mean(f > 2.0)),
            "max": float(f.max())}


def contact_angles(snap: Snapshot, weight: str | None = None):
    """Orientation of every disc-disc contact normal in [0, 180) degrees (and weights)."""
    c = snap.contacts
    dd = c.j >= 0
    a, b = c.i[dd].astype(np.int64), c.j[dd].astype(np.int64)
    d = snap.position[a].astype(float) - snap.position[b].astype(float)
    ang = np.degrees(np.arctan2(d[:, 1], d[:, 0])) % 180.0
    w = np.ones(len(ang)) if weight is None else np.asarray(c.normal_force, dtype=float)[dd]
    return ang, w


def orientation_distribution(snap: Snapshot, bin_width: float = 5.0, weight: str | None = None) -> dict[str, Any]:
    """Rose diagram of the contact normals: fraction of contacts per bin of `bin_width`
    degrees, bins centred on 0, bin_width, ... (contacts are undirected: [0, 180) covers all;
    the rose plot mirrors it). weight="force" weights each contact by its normal force.
    Peaks: bins that are local maxima holding more than twice the uniform share."""
    ang, w = contact_angles(snap, weight)
    nb = int(round(180.0 / bin_width))
    centres = np.arange(nb) * (180.0 / nb)
    k = np.floor((ang + 90.0 / nb) / (180.0 / nb)).astype(np.int64) % nb
    counts = np.bincount(k, weights=w, minlength=nb)
    total = counts.sum()
    frac = counts / total if total > 0 else counts
    peaks = [float(centres[i]) for i in range(nb)
             if frac[i] > 2.0 / nb and frac[i] >= frac[(i - 1) % nb] and frac[i] >= frac[(i + 1) % nb]]
    return {"bin_centres": centres.tolist(), "fraction": frac.tolist(), "n": int(len(ang)), "peaks": peaks}


def fabric_tensor(snap: Snapshot, weight: str | None = None) -> dict[str, Any]:
    """Fabric tensor F = <n n^T> over disc-disc contacts (trace 1); anisotropy
    a = 2 (l1 - l2) / (l1 + l2) of its eigenvalues (0 isotropic, 2 all along one direction)
    and the major direction (degrees in [0, 180))."""
    ang, w = contact_angles(snap, weight)
    if len(ang) == 0 or w.sum() <= 0:
        return {"tensor": [[math.nan] * 2] * 2, "anisotropy": math.nan, "direction": math.nan}
    t = np.radians(ang)
    n = np.stack([np.cos(t), np.sin(t)], axis=1)
    F = (w[:, None, None] * n[:, :, None] * n[:, None, :]).sum(axis=0) / w.sum()
    ev, vec = np.linalg.eigh(F)
    a = 2.0 * (ev[1] - ev[0]) / (ev[1] + ev[0])
    direction = math.degrees(math.atan2(vec[1, 1], vec[0, 1])) % 180.0
    return {"tensor": F.tolist(), "anisotropy": float(a), "direction": float(direction)}
