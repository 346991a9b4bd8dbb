"""The paper's deposition into a box against the free-surface pile: numbers and a still.

    taichi-pile run examples/paper_polydisperse.toml --out runs/paper_polydisperse --no-movie
    taichi-pile run examples/box_deposition.toml --out runs/box_deposition --no-movie
    python examples/box_vs_free.py runs/paper_polydisperse runs/box_deposition \\
        --json runs/box_vs_free.json --still docs/box_pile.png

Measures the final state of each run (taichi_pile.analysis), the same way for both where the
measure applies to both:

- the heap's surface angle: the pile's surface is split at its highest surface disc and a
  straight line is fitted to the tops of the surface discs of each side (free_surface_angle,
  the drum's measure, on the discs of that side: the middle 60 % of the side's x extent, so
  the part against a wall or at the toe and the rounded top are left out); for the free pile
  also the project's angle of repose (fit_angle_of_repose, toe to 80 % of the height);
- the packing fraction of the core (analysis.packing: 2 mean diameters from the surface and
  the floor) and, for the box, of the core less 2 mean diameters at each wall (the layer
  against a flat wall is looser);
- the coordination (disc-disc contacts per pile disc, all and in the core), the share of
  sticking contacts and where the contacts are: disc-disc, floor, walls;
- who carries the weight: the vertical force of the floor and of the walls on the discs (the
  walls carry by friction), against the discs' weight.

The still draws both final piles side by side at the same scale, coloured by drop order.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

import taichi_pile as tp
from taichi_pile import analysis as an
from taichi_pile.analysis.drum import free_surface_angle
from readme_stills import shrink_png  # examples/ is on the path of its scripts

G = 9.81


def wall_forces(snap: tp.Snapshot) -> dict:
    """The force of the floor and of every wall on the discs, from the contact records: F =
    F_n n + F_t t, n the unit vector from the contact point to the disc's centre (the floor:
    +y; a wall: from its closest point), t = (-n_y, n_x) (io/snapshot.py)."""
    c = snap.contacts
    i = c.i.astype(np.int64)
    j = c.j.astype(np.int64)
    p = snap.position[i].astype(float)
    n = np.zeros_like(p)
    n[j == -1] = (0.0, 1.0)
    walls = snap.walls
    for k in np.flatnonzero(j <= -2):
        a, b = walls[-2 - j[k], :2].astype(float), walls[-2 - j[k], 2:].astype(float)
        ab = b - a
        s = min(max(float(np.dot(p[k] - a, ab) / np.dot(ab, ab)), 0.0), 1.0)
        v = p[k] - (a + s * ab)
        n[k] = v / np.linalg.norm(v)
    t = np.stack([-n[:, 1], n[:, 0]], axis=1)
    f = c.normal_force[:, None] * n + c.tangential_force[:, None] * t
    out = {"weight_N": float(np.sum(snap.mass) * G),
           "floor_vertical_N": float(f[j == -1, 1].sum()),
           "walls_vertical_N": float(f[j <= -2, 1].sum())}
    for w in np.unique(j[j <= -2]):
        seg = walls[-2 - w]
        out[f"wall{-2 - w}"] = {"segment": seg.tolist(), "contacts": int((j == w).sum()),
                               "normal_N": float(c.normal_force[j == w].sum()),
                               "vertical_N": float(f[j == w, 1].sum())}
    return out


def heap_angles(snap: tp.Snapshot, pile: np.ndarray) -> dict:
    """The surface angle of each side of the heap (see the module docstring), in degrees, the
    left one positive when the surface rises towards the top."""
    s = an.surface(snap, pile=pile)
    top = s.owner[np.argmax(s.h)]
    x_top = float(snap.position[top, 0])
    x = snap.position[:, 0]
    left = free_surface_angle(snap, mask=pile & (x <= x_top))
    right = free_surface_angle(snap, mask=pile & (x >= x_top))
    return {"x_top": x_top, "left": left.angle, "left_err": left.error, "left_n": left.n_points,
            "left_range": list(left.x_range), "right": -right.angle, "right_err": right.error,
            "right_n": right.n_points, "right_range": list(right.x_range),
            "mean": 0.5 * (left.angle - right.angle)}


def measure(run: tp.Run) -> dict:
    snap = run.final
    res = an.analyze(snap)  # the project's numbers; its floor figures count wall contacts too
    ctx = an.PileContext.of(snap)
    pile = ctx.pile
    c = snap.contacts
    j = c.j
    d_mean = 2.0 * float(np.mean(snap.radius[pile]))
    out = {
        "n_discs": int(snap.n_discs), "n_pile": int(pile.sum()),
        "height_m": res["height"], "width_m": res["width"],
        "repose_left": res["angle_left"], "repose_left_err": res["angle_left_err"],
        "repose_right": res["angle_right"], "repose_right_err": res["angle_right_err"],
        "heap": heap_angles(snap, pile),
        "packing_core": res["packing_fraction"], "n_core_discs": res["n_core_discs"],
        "coordination_pile": res["coordination"]["mean"], "coordination_core": res["coordination"].get("mean_core"),
        "rattlers": res["coordination"]["rattler_fraction"],
        "static_disc_disc": res["static_fraction"],
        "contacts": int(len(c)), "contacts_disc_disc": int((j >= 0).sum()),
        "contacts_floor": int((j == -1).sum()), "contacts_walls": int((j <= -2).sum()),
        "psi6_core": res.get("psi6_core"),
        "kinetic_energy_J": res["kinetic_energy"],
        "loads": wall_forces(snap),
        "mean_diameter_m": d_mean,
        "time_s": float(snap.time),
    }
    walls = snap.walls[np.asarray(snap.wall_active, dtype=bool)] if len(snap.walls) else np.zeros((0, 4))
    side = walls[np.isclose(walls[:, 0], walls[:, 2])] if len(walls) else walls
    if len(side) >= 2:  # a box: its core less the layers against the side walls
        x0, x1 = float(side[:, 0].min()) + 2 * d_mean, float(side[:, 0].max()) - 2 * d_mean
        s = ctx.surface
        inside = (s.xs > x0) & (s.xs < x1)
        y1 = float(an.eroded_profile(s, 2 * d_mean)[inside].min())  # below the surface everywhere
        pk = an.packing(snap, region=(x0, x1, 2 * d_mean, y1))
        out["packing_core_off_walls"] = pk.fraction
        out["core_off_walls_region"] = [x0, x1, 2 * d_mean, y1]
        out["surface_at_walls_m"] = [float(s.h[np.argmin(np.abs(s.xs - side[:, 0].min() - 0.5 * d_mean))]),
                                     float(s.h[np.argmin(np.abs(s.xs - side[:, 0].max() + 0.5 * d_mean))])]
        out["surface_min_inside_m"] = float(s.h[inside].min())
    return out


def still(free: tp.Run, box: tp.Run, path: Path, width: int = 900) -> None:
    """Both final piles at one scale: the view frames the free pile and the box (discs and
    walls) together, and each half of the picture is drawn with it."""
    from taichi_pile.viz.camera import View
    from taichi_pile.viz.movie import write_png
    from taichi_pile.viz.render import render

    view = View.for_snapshots(free.final, width, int(width * 0.62), extra=[box.final], wall_frames=[box.final])
    imgs = [render(r.final, view=view, colour_by="order", label=name)
            for r, name in ((free, "free pile"), (box, "box, 0.8 m wide"))]
    gap = np.full((imgs[0].shape[0], 6, 3), 255, dtype=np.uint8)
    write_png(np.concatenate([imgs[0], gap, imgs[1]], axis=1), path)
    shrink_png(path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("free", help="the free pile's run directory")
    ap.add_argument("box", help="the box run's directory")
    ap.add_argument("--json", default=None, help="write the numbers here")
    ap.add_argument("--still", default=None, help="write the side-by-side still here (.png)")
    args = ap.parse_args(argv)
    free, box = tp.load_run(args.free), tp.load_run(args.box)
    res = {"free": measure(free), "box": measure(box)}
    for name, r in res.items():
        r["summary"] = {k: (box if name == "box" else free).summary.get(k) for k in
                        ("wall_time_s", "simulated_time", "steps", "settled", "max_overlap_m", "max_overlap_ratio")}
    print(json.dumps(res, indent=1, default=float))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(res, indent=1, default=float))
    if args.still:
        still(free, box, Path(args.still))


if __name__ == "__main__":
    main()
