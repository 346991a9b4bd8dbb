"""Numbers for the paper's qualitative claims that `taichi-pile analyze` does not print.

    python examples/paper_claims.py runs/paper_monodisperse runs/paper_polydisperse

For each run directory (its final state; events from its analysis.json when present):
- surface roughness: rms distance of the fitted flank surface discs to the fitted line, in
  mean diameters (the paper: the polydisperse surface is smoother);
- voids: closed voids larger than half a mean disc area (a hexagonal packing's gaps are 0.05),
  their number and their share of the core's void area, and the largest;
- force directions: the share of the total disc-disc normal force carried by contacts whose
  normal lies within 15 deg of 60 or 120 deg ("60 degrees downwards"), and within 15 deg of the
  horizontal; the same shares by contact count (a uniform distribution gives 1/3 and 1/6);
- floor stress dip ratio with floor bins of 1, 3 and 5 mean diameters (the default, 1 d,
  is dominated by single floor discs);
- events: count, mean size and total discs moved per kind.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

import taichi_pile as tp
from taichi_pile import analysis as an


def claims(run_dir: str) -> dict:
    run = tp.load_run(run_dir)
    s = run.final
    pile = an.pile_mask(s)
    d = 2.0 * float(np.mean(s.radius[pile]))
    out: dict = {"run": run_dir, "d_mean": d}
    fit = an.fit_angle_of_repose(s)
    out["roughness_d"] = {f.side: f.residual / d for f in (fit.left, fit.right)}

    pk = an.packing(s)
    areas = np.asarray(pk.void_areas, dtype=float) if len(pk.void_areas) else np.zeros(0)
    disc_area = np.pi * float(np.mean(s.radius[pile] ** 2))
    rel = areas / disc_area
    big = rel > 0.5
    out["voids"] = {"n_closed": int(len(rel)), "n_over_half_disc": int(big.sum()),
                    "share_of_void_area_over_half_disc": float(areas[big].sum() / areas.sum()) if areas.sum() else 0.0,
                    "largest_disc_areas": float(rel.max()) if len(rel) else 0.0}

    c = s.contacts
    dd = (c.j >= 0) & (np.asarray(c.normal_force) > 0)
    i, j = c.i[dd].astype(int), c.j[dd].astype(int)
    both = pile[i] & pile[j]
    i, j = i[both], j[both]
    fn = np.asarray(c.normal_force, dtype=float)[dd][both]
    v = s.position[j] - s.position[i]
    ang = np.degrees(np.arctan2(v[:, 1], v[:, 0])) % 180.0
    diag = (np.abs(ang - 60) < 15) | (np.abs(ang - 120) < 15)
    horiz = (ang < 15) | (ang > 165)
    out["force_share"] = {"diagonal_60_120": float(fn[diag].sum() / fn.sum()),
                          "horizontal": float(fn[horiz].sum() / fn.sum())}
    out["contact_share"] = {"diagonal_60_120": float(diag.mean()), "horizontal": float(horiz.mean())}
    out["floor_dip_ratio"] = {f"{k}d": an.floor_pressure(s, bin_width=k * d)["dip_ratio"] for k in (1, 3, 5)}

    ap = Path(run_dir) / "analysis.json"
    if ap.exists():
        ev = (json.loads(ap.read_text()).get("events") or {}).get("summary", {})
        out["events"] = {k: {"count": v["count"], "mean_size": v["mean_size"],
                             "discs_moved": round(v["count"] * (v["mean_size"] or 0))} for k, v in ev.items()}
    return out


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    res = [claims(r) for r in argv]
    for r in res:
        print(json.dumps(r, indent=1, default=float))


if __name__ == "__main__":
    main()
