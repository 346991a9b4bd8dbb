"""The stress of each disc (Love-Weber) and the geometry of every contact it is built from.

A snapshot records each contact's forces but not its geometry; `contact_geometry` rebuilds it
from the positions, the radii and the contact's partner: the unit normal n from the partner to
disc i (disc-disc: along the line of centres, the nearest image across a periodic x; the floor:
straight up; a wall: from the closest point of its segment to the disc's centre), the force on
disc i, f = F_n n + F_t t with t = (-n_y, n_x) (io/snapshot.py), and the branch vectors from
each disc's centre to its contact point, taken on the disc's surface along the normal:
r_i = -R_i n, r_j = +R_j n.

Sign convention: compression is positive (as in soil mechanics), so a pile at rest has a
positive pressure p = (sigma_xx + sigma_yy) / 2. The first index is that of the branch vector,
the second that of the force: sigma_ab = -(1/A) sum_c r_a f_b. The tensor is not symmetrised:
the discs of the paper do not rotate, so nothing balances the torque of the tangential forces
on one disc, and its antisymmetric part is that torque (per area).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io.snapshot import Snapshot


@dataclass
class ContactGeometry:
    """Each contact of a snapshot with its geometry (M contacts, in the snapshot's order).

    i, j: as Contacts (j = -1 the floor, j <= -2 a wall); disc: True for disc-disc contacts
    (glued discs included); normal (M, 2): unit normal from the partner to disc i; force
    (M, 2): the force on disc i (its partner gets -force); branch_i, branch_j (M, 2): from the
    centre of disc i (and of disc j; zero for the floor and walls) to the contact point on that
    disc's surface; point (M, 2): disc i's contact point; centre_line (M, 2): x_i - x_j (the
    nearest image) for disc pairs, x_i - point for the floor and walls.
    """

    i: np.ndarray
    j: np.ndarray
    disc: np.ndarray
    normal: np.ndarray
    force: np.ndarray
    branch_i: np.ndarray
    branch_j: np.ndarray
    point: np.ndarray
    centre_line: np.ndarray


def _closest_on_segments(p: np.ndarray, seg: np.ndarray) -> np.ndarray:
    """The point of each segment (a_x, a_y, b_x, b_y) closest to each point p (row by row)."""
    a, b = seg[:, :2], seg[:, 2:]
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    s = np.einsum("ij,ij->i", p - a, ab) / np.where(length2 > 0, length2, 1.0)
    return a + np.clip(s, 0.0, 1.0)[:, None] * ab


def contact_geometry(snap: Snapshot, period: float | None = None) -> ContactGeometry:
    """The geometry and force vectors of every contact of `snap` (see ContactGeometry).

    period: the length L of a periodic x (config domain.periodic_x; a snapshot does not carry
    it); disc pairs then take the nearest image of x_i - x_j.
    """
    c = snap.contacts
    i = np.asarray(c.i, dtype=np.int64)
    j = np.asarray(c.j, dtype=np.int64)
    pos = np.asarray(snap.position, dtype=float)
    rad = np.asarray(snap.radius, dtype=float)
    m = len(i)
    disc = j >= 0
    line = np.zeros((m, 2))
    line[disc] = pos[i[disc]] - pos[j[disc]]
    if period:
        line[disc, 0] -= period * np.round(line[disc, 0] / period)
    floor = j == -1
    line[floor] = [0.0, 1.0]  # only its direction is used for the floor's normal
    wall = j <= -2
    if wall.any():
        seg = np.asarray(snap.walls, dtype=float)[-2 - j[wall]]
        line[wall] = pos[i[wall]] - _closest_on_segments(pos[i[wall]], seg)
    length = np.hypot(line[:, 0], line[:, 1])
    normal = line / np.where(length > 0, length, 1.0)[:, None]
    tangent = np.stack([-normal[:, 1], normal[:, 0]], axis=1)
    force = (np.asarray(c.normal_force, dtype=float)[:, None] * normal
             + np.asarray(c.tangential_force, dtype=float)[:, None] * tangent)
    branch_i = -rad[i][:, None] * normal if m else np.zeros((0, 2))
    branch_j = np.zeros((m, 2))
    branch_j[disc] = rad[j[disc]][:, None] * normal[disc]
    point = pos[i] + branch_i if m else np.zeros((0, 2))
    centre_line = np.where(disc[:, None], line, -branch_i)
    return ContactGeometry(i, j, disc, normal, force, branch_i, branch_j, point, centre_line)


def disc_areas(snap: Snapshot, packing_fraction: float = 1.0) -> np.ndarray:
    """The area A_i each disc's stress is divided by: pi R_i^2 / packing_fraction."""
    return np.pi * np.asarray(snap.radius, dtype=float) ** 2 / float(packing_fraction)


def disc_moments(snap: Snapshot, geometry: ContactGeometry | None = None,
                 period: float | None = None) -> np.ndarray:
    """(N, 2, 2): each disc's -sum_c r_c (x) f_c over its contacts (the stress times its area)."""
    g = contact_geometry(snap, period) if geometry is None else geometry
    out = np.zeros((snap.n_discs, 2, 2))
    np.add.at(out, g.i, -g.branch_i[:, :, None] * g.force[:, None, :])
    d = g.disc
    # the partner's branch vector with the force on it, -force
    np.add.at(out, g.j[d], g.branch_j[d][:, :, None] * g.force[d][:, None, :])
    return out


def stress(snap: Snapshot, packing_fraction: float = 1.0, period: float | None = None) -> np.ndarray:
    """(N, 2, 2) Love-Weber stress of each disc (Pa in 2D: N/m), compression positive:
    sigma_i = -(1/A_i) sum_c r_ic (x) f_c over the disc's contacts, the floor, walls and glued
    discs included, r_ic from its centre to the contact point on its surface along the normal.

    A_i = pi R_i^2 / packing_fraction. The default (1) is the disc's own area: the stress inside
    the disc, whose area-weighted sum is the total virial. With the packing fraction of the
    pile (about 0.82-0.86 for these piles), A_i is the disc's share of the area, voids included,
    and sigma_i compares with the coarse-grained (continuum) stress. A disc without contacts
    has zero stress. period: as in contact_geometry.
    """
    return disc_moments(snap, period=period) / disc_areas(snap, packing_fraction)[:, None, None]


def total_virial(snap: Snapshot, period: float | None = None) -> np.ndarray:
    """(2, 2): -sum over every contact of r (x) f, both ends of a disc pair (each end's own
    branch vector): the sum of the per-disc stresses times their areas."""
    g = contact_geometry(snap, period)
    d = g.disc[:, None, None]
    return (-(g.branch_i[:, :, None] * g.force[:, None, :])
            + np.where(d, g.branch_j[:, :, None] * g.force[:, None, :], 0.0)).sum(axis=0)


def principal_stresses(sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """sigma_1 >= sigma_2 of the symmetric part of each (..., 2, 2) stress."""
    sxx, syy = sigma[..., 0, 0], sigma[..., 1, 1]
    sxy = 0.5 * (sigma[..., 0, 1] + sigma[..., 1, 0])
    centre = 0.5 * (sxx + syy)
    radius = np.hypot(0.5 * (sxx - syy), sxy)
    return centre + radius, centre - radius


def pressure(sigma: np.ndarray) -> np.ndarray:
    """The 2D pressure (sigma_xx + sigma_yy) / 2 of each (..., 2, 2) stress."""
    return 0.5 * (sigma[..., 0, 0] + sigma[..., 1, 1])
