"""Coarse-grained continuum fields of a snapshot on a grid (Goldhirsch 2010; Weinhart et al.,
Granular Matter 14, 289, 2012): density, velocity, and the contact and kinetic stress.

With a kernel phi of width w (integral 1 over the plane):
  density   rho(r)   = sum_i m_i phi(r - x_i)                                  (kg/m^2)
  momentum  rho V(r) = sum_i m_i v_i phi(r - x_i)
  kinetic   s_k(r)   = sum_i m_i (v_i - V(r)) (x) (v_i - V(r)) phi(r - x_i)
  contact   s_c(r)   = sum_c l_c (x) f_c int_0^1 phi(r - x_i + s l_c) ds
where, for a disc pair, f_c is the force on disc i and l_c = x_i - x_j (the nearest image
across a periodic x), so the contact's stress lies spread along the line of centres; for the
floor or a wall, l_c runs from the contact point on disc i's surface to its centre (the
boundary is the other body, and the stress spread over disc i's side only). Compression is
positive and the index order is that of analysis/stress.py: the first the branch vector's,
the second the force's. The total stress is s_c + s_k.

Two facts make these fields checkable: the contact stress integrates over the plane to
sum_c l_c (x) f_c, the virial of the centre lines, for every width; and as w -> 0 the contact
stress integrated over disc i tends to A_i sigma_i of analysis.stress (up to the overlaps,
which make l_c shorter than R_i + R_j).

Kernels: "gaussian" phi = exp(-r^2 / 2 w^2) / (2 pi w^2), evaluated out to 4 w (the mass
beyond, exp(-8) = 3e-4 of it, is left out); "lucy" phi = 5 / (pi c^2) (1 + 3 r/c) (1 - r/c)^3
for r < c, with the cut-off c = 2 w. The line integral is a midpoint rule with steps of at
most w / 4. Plain numpy on the host: a 600-disc pile at w = d on a grid of w / 2 takes a
fraction of a second.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..io.snapshot import Snapshot
from .stress import contact_geometry

KERNELS = ("gaussian", "lucy")


class CoarseGrainError(ValueError):
    """A coarse-graining argument is not allowed; the message names it."""


@dataclass
class CoarseGrained:
    """Fields on the grid points (y[k], x[l]): arrays indexed [k, l, ...].

    density (ny, nx) kg/m^2; velocity (ny, nx, 2) m/s (0 where the density is below 1e-9 of
    its maximum); contact_stress, kinetic_stress (ny, nx, 2, 2) N/m; width (m) and kernel.
    """

    x: np.ndarray
    y: np.ndarray
    density: np.ndarray
    velocity: np.ndarray
    contact_stress: np.ndarray
    kinetic_stress: np.ndarray
    width: float
    kernel: str

    @property
    def stress(self) -> np.ndarray:
        return self.contact_stress + self.kinetic_stress

    @property
    def cell_area(self) -> float:
        return float((self.x[1] - self.x[0]) * (self.y[1] - self.y[0]))

    def arrays(self) -> dict[str, np.ndarray]:
        """The fields by name, for an .npz file."""
        return {"x": self.x, "y": self.y, "density": self.density, "velocity": self.velocity,
                "contact_stress": self.contact_stress, "kinetic_stress": self.kinetic_stress,
                "width": np.float64(self.width), "kernel": np.str_(self.kernel)}


def kernel_reach(width: float, kernel: str) -> float:
    """How far from its centre the kernel is evaluated (m)."""
    return 4.0 * width if kernel == "gaussian" else 2.0 * width


def kernel_value(r2: np.ndarray, width: float, kernel: str) -> np.ndarray:
    """phi at squared distances r2 (1/m^2); zero beyond kernel_reach."""
    if kernel == "gaussian":
        out = np.exp(-0.5 * r2 / width**2) / (2.0 * np.pi * width**2)
        return np.where(r2 <= (4.0 * width) ** 2, out, 0.0)
    c = 2.0 * width
    q = np.minimum(np.sqrt(r2) / c, 1.0)
    return 5.0 / (np.pi * c * c) * (1.0 + 3.0 * q) * (1.0 - q) ** 3


def _axis(values, name: str) -> np.ndarray:
    a = np.asarray(values, dtype=float).reshape(-1)
    if len(a) < 2 or not np.all(np.isfinite(a)):
        raise CoarseGrainError(f"grid: the {name} axis must have at least 2 finite points")
    step = np.diff(a)
    if not np.all(step > 0) or np.ptp(step) > 1e-9 * step[0] + 1e-12:
        raise CoarseGrainError(f"grid: the {name} axis must be evenly spaced and increasing")
    return a


def default_grid(snap: Snapshot, width: float, spacing: float | None = None, kernel: str = "gaussian"):
    """Grid axes covering the discs and the kernel's reach around them, spacing w / 2 by
    default. They reach below the floor too, so that the fields hold every disc's whole kernel."""
    h = 0.5 * width if spacing is None else float(spacing)
    pos, r = np.asarray(snap.position, dtype=float), np.asarray(snap.radius, dtype=float)
    reach = kernel_reach(width, kernel)
    lo = (pos - r[:, None]).min(axis=0) - reach
    hi = (pos + r[:, None]).max(axis=0) + reach
    nx, ny = (int(np.ceil((hi - lo)[k] / h)) + 1 for k in (0, 1))
    return lo[0] + h * np.arange(nx), lo[1] + h * np.arange(ny)


def splat(points: np.ndarray, weights: np.ndarray, x: np.ndarray, y: np.ndarray, width: float,
          kernel: str, period: float | None = None) -> np.ndarray:
    """sum_p weights[p] phi(r - points[p]) at the grid points: (ny, nx, k) for (P, k) weights.

    Each point adds to the cells within kernel_reach of it only. With a period, points near
    x = 0 or x = period are also added at their images x -/+ period.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    weights = np.asarray(weights, dtype=float).reshape(len(points), -1)
    reach = kernel_reach(width, kernel)
    if period:
        images = [points]
        wimg = [weights]
        for shift, near in ((period, points[:, 0] < reach), (-period, points[:, 0] > period - reach)):
            images.append(points[near] + [shift, 0.0])
            wimg.append(weights[near])
        points, weights = np.concatenate(images), np.concatenate(wimg)
    nx, ny, k = len(x), len(y), weights.shape[1]
    out = np.zeros((ny * nx, k))
    hx, hy = x[1] - x[0], y[1] - y[0]
    ox = np.arange(-int(np.ceil(reach / hx)) - 1, int(np.ceil(reach / hx)) + 2)
    oy = np.arange(-int(np.ceil(reach / hy)) - 1, int(np.ceil(reach / hy)) + 2)
    dx, dy = (a.ravel() for a in np.meshgrid(ox, oy))
    chunk = max(1, 2_000_000 // len(dx))  # bounded memory whatever the number of points
    for s in range(0, len(points), chunk):
        p, w = points[s:s + chunk], weights[s:s + chunk]
        ix = np.rint((p[:, 0] - x[0]) / hx).astype(np.int64)[:, None] + dx[None, :]
        iy = np.rint((p[:, 1] - y[0]) / hy).astype(np.int64)[:, None] + dy[None, :]
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        r2 = (x[np.clip(ix, 0, nx - 1)] - p[:, :1]) ** 2 + (y[np.clip(iy, 0, ny - 1)] - p[:, 1:]) ** 2
        phi = np.where(inside, kernel_value(r2, width, kernel), 0.0)
        cell = np.where(inside, iy * nx + ix, 0).ravel()
        for q in range(k):
            out[:, q] += np.bincount(cell, weights=(phi * w[:, q:q + 1]).ravel(), minlength=ny * nx)
    return out.reshape(ny, nx, k)


def coarse_grain(snap: Snapshot, width: float, grid=None, kernel: str = "gaussian",
                 spacing: float | None = None, period: float | None = None) -> CoarseGrained:
    """The coarse-grained fields of `snap` at kernel width `width` (m); see the module docstring.

    grid: (x, y) evenly spaced axes (m), or None for default_grid (the discs and the kernel's
    reach around them, `spacing` apart: w / 2 by default). period: the length of a periodic x.
    """
    if not (isinstance(width, (int, float)) and np.isfinite(width) and width > 0):
        raise CoarseGrainError(f"width: must be a positive length (m), got {width!r}")
    if kernel not in KERNELS:
        raise CoarseGrainError(f"kernel: must be one of {', '.join(map(repr, KERNELS))}; got {kernel!r}")
    if grid is None:
        x, y = default_grid(snap, width, spacing, kernel)
    else:
        try:
            gx, gy = grid
        except (TypeError, ValueError):
            raise CoarseGrainError("grid: must be a pair of axes (x, y)") from None
        x, y = _axis(gx, "x"), _axis(gy, "y")
    pos = np.asarray(snap.position, dtype=float)
    m = np.asarray(snap.mass, dtype=float)
    v = np.asarray(snap.velocity, dtype=float)
    per_disc = np.concatenate([m[:, None], m[:, None] * v,
                               (m[:, None, None] * v[:, :, None] * v[:, None, :]).reshape(-1, 4)], axis=1)
    f = splat(pos, per_disc, x, y, width, kernel, period)
    rho = f[..., 0]
    ok = rho > 1e-9 * max(rho.max(), 0.0) if rho.size else rho > 0
    vel = np.where(ok[..., None], f[..., 1:3] / np.where(ok, rho, 1.0)[..., None], 0.0)
    # sum m v'v' = sum m v v - rho V V, since sum m v phi = rho V
    kinetic = f[..., 3:].reshape(*rho.shape, 2, 2) - rho[..., None, None] * vel[..., :, None] * vel[..., None, :]
    contact = _contact_stress(snap, x, y, width, kernel, period)
    return CoarseGrained(x, y, rho, vel, contact, kinetic, float(width), kernel)


def _contact_stress(snap, x, y, width, kernel, period) -> np.ndarray:
    """sum_c l_c (x) f_c int_0^1 phi(r - x_i + s l_c) ds, by the midpoint rule along each l_c."""
    g = contact_geometry(snap, period)
    if len(g.i) == 0:
        return np.zeros((len(y), len(x), 2, 2))
    lc = g.centre_line
    moment = (lc[:, :, None] * g.force[:, None, :]).reshape(-1, 4)
    steps = np.maximum(1, np.ceil(np.hypot(lc[:, 0], lc[:, 1]) / (0.25 * width))).astype(np.int64)
    owner = np.repeat(np.arange(len(lc)), steps)
    first = np.cumsum(steps) - steps
    s = (np.arange(owner.size) - first[owner] + 0.5) / steps[owner]
    points = np.asarray(snap.position, dtype=float)[g.i[owner]] - s[:, None] * lc[owner]
    sigma = splat(points, moment[owner] / steps[owner, None], x, y, width, kernel, period)
    return sigma.reshape(len(y), len(x), 2, 2)
