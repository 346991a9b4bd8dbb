"""The stress results of one snapshot as files: what `taichi-pile analyze` writes next to
analysis.json, and the summary numbers `analyze` reports of them.

stress.npz        each disc's Love-Weber stress (the disc's own area), its pressure and
                  principal stresses, with the positions and radii
stress_field.npz  the coarse-grained fields (Gaussian, width one mean diameter d of the pile,
                  grid d / 2): x, y, density, velocity, contact_stress, kinetic_stress
base_pressure.csv the floor's load: bins of d (one centred on the apex, the range reaching
                  3 smoothing widths beyond the contacts) and, at the same x, the profile
                  smoothed with a Gaussian of DIP_WIDTH d (the dip's measure)
"""

from __future__ import annotations

import io
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..io.atomic import write_text_atomic
from ..io.snapshot import Snapshot, write_npz
from .base_pressure import DIP_WIDTH, apex_x, base_pressure, mean_diameter, pressure_dip, smoothed_base_pressure
from .coarse_grain import coarse_grain
from .context import PileContext
from .stress import disc_areas, pressure, principal_stresses, stress

STRESS_FILES = ("stress.npz", "stress_field.npz", "base_pressure.csv")


def stress_summary(snap: Snapshot, ctx: PileContext | None = None, packing_fraction: float | None = None,
                   gravity: float = 9.81, period: float | None = None) -> dict[str, Any]:
    """The numbers `analyze` reports: the pressure of the pile's discs, mean and largest (N/m,
    each disc's area pi R^2 / packing_fraction, the pile's packing fraction when given), the
    floor's load against the weight of every disc (1 at rest), and pressure_dip."""
    ctx = PileContext.of(snap) if ctx is None else ctx
    phi = packing_fraction if packing_fraction and math.isfinite(packing_fraction) else 1.0
    p = pressure(stress(snap, packing_fraction=phi, period=period))[ctx.pile]
    dip = pressure_dip(snap, ctx=ctx)
    weight = float(np.sum(snap.mass)) * gravity
    return {"stress": {"mean_pressure": float(p.mean()) if len(p) else math.nan,
                       "max_pressure": float(p.max()) if len(p) else math.nan,
                       "area_packing_fraction": float(phi)},
            "base_pressure": {**dip, "load_over_weight": dip["load"] / weight if weight > 0 else math.nan}}


def write_stress_files(snap: Snapshot, out: str | Path, period: float | None = None) -> list[str]:
    """Write STRESS_FILES for `snap` into the directory `out` (atomically); their paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ctx = PileContext.of(snap)
    sig = stress(snap, period=period)
    s1, s2 = principal_stresses(sig)
    write_npz(out / STRESS_FILES[0], {
        "position": np.asarray(snap.position, dtype=float), "radius": np.asarray(snap.radius, dtype=float),
        "stress": sig, "pressure": pressure(sig), "sigma_1": s1, "sigma_2": s2, "area": disc_areas(snap)})
    d = mean_diameter(snap, ctx)
    paths = [str(out / STRESS_FILES[0])]
    if snap.n_discs:
        write_npz(out / STRESS_FILES[1], coarse_grain(snap, width=d, period=period).arrays())
        paths.append(str(out / STRESS_FILES[1]))
    x, p, shear = base_pressure(snap, ctx=ctx)
    if len(x):  # room for the smoothed profile's tails: 3 of its widths beyond the contacts
        extra = math.ceil(3 * DIP_WIDTH)
        edges = x[0] - 0.5 * d + d * np.arange(-extra, len(x) + extra + 1)
        x, p, shear = base_pressure(snap, bins=edges, ctx=ctx)
    _, ps, ss = smoothed_base_pressure(snap, DIP_WIDTH * d, x) if len(x) else (x, p, shear)
    buf = io.StringIO()
    apex = apex_x(snap, ctx) if len(x) else math.nan
    buf.write(f"# floor load per unit length: bins of {d:.6g} m centred on the apex x = "
              f"{apex:.6g} m; smoothed: Gaussian of {DIP_WIDTH * d:.6g} m\n")
    buf.write("x_m,pressure_N_per_m,shear_N_per_m,smoothed_pressure_N_per_m,smoothed_shear_N_per_m\n")
    for row in zip(x, p, shear, ps, ss):
        buf.write(",".join(f"{v:.9g}" for v in row) + "\n")
    write_text_atomic(out / STRESS_FILES[2], buf.getvalue())
    paths.append(str(out / STRESS_FILES[2]))
    return paths
