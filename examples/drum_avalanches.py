"""A rotating drum at a slow and a fast rate: intermittent avalanches at the slow one, a
continuous flow at the fast one.

    python examples/drum_avalanches.py                      # both rates, figures, still, movie
    python examples/drum_avalanches.py --rates slow --no-movie

Each rate: a drum of radius 0.25 m (72 sides, no floor) is filled with 220 discs of
diameters uniform in 0.015-0.025 m (0.05 kg each, the paper's mass rule) placed on a
triangular lattice in its lower part, which settle for 2 s in the still drum; then the drum
turns at omega (counter-clockwise). mu_s = 0.5, mu_d = 0.4, no rotation of the discs (the
paper's model); the drum's wall has mu_s = 1.0, mu_d = 0.9 so that the bed is carried up
rather than sliding along the wall as a block.

The regime is analysis.drum's: continuous when the flow never stops (some disc moves faster
than 0.05 m/s relative to the drum in all but 2 % of the frames), avalanching when it stops
between avalanches (the bed turns with the drum as a solid); the free-surface angle gives the
avalanches, the maximum angle of stability and the angle of repose.

The configured drum turns from t = 0, so filling through the configuration would fill a
turning drum. Instead the still drum is added first, and at T_SETTLE the same polygon is added
again turning (a wall's motion starts when it is added, engine/walls.py), the still one
removed half a step later (its remove_at): the two coincide at the
hand-over, and only the wall contacts' tangential history starts afresh. The run directory
written (runs/drum_<rate>) holds the turning phase with the time counted from the start of the
rotation, under a configuration whose drum turns from t = 0: so `taichi-pile movie
runs/drum_slow --reference-frame drum` and `taichi-pile still` read it as an ordinary drum run.

Writes runs/drum_<rate>/ (frames, final.npz, drum.json: the analysis), docs/drum_angle_<rate>.png,
docs/drum.png (the slow drum during an avalanche) and movies/drum_slow.mp4.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import shutil
import time
from pathlib import Path

import numpy as np

import taichi_pile as tp
from taichi_pile import geometry
from taichi_pile.analysis.drum import FLOW_SPEED, analyze_drum
from taichi_pile.experiments.deposition import _manifest
from taichi_pile.io.rundir import RunWriter
from taichi_pile.viz.container_figures import plot_drum_angle, save_figure

RADIUS, SEGMENTS, CENTRE = 0.25, 72, (0.0, 0.3)
N_DISCS, D_MIN, D_MAX = 220, 0.015, 0.025
T_SETTLE = 2.0
FRAME_EVERY = 0.05
# rate name: (omega rad/s, turning time s, t_min of the analysis s)
# (the slow drum needs 8 s to lift the settled bed to its first avalanche; the fast one's start-up is over by 3 s)
RATES = {"slow": (0.1, 40.0, 8.0), "fast": (2.0, 12.0, 3.0)}
WALL = {"mu_s": 1.0, "mu_d": 0.9}


def config(omega: float) -> tp.Config:
    """The configuration recorded with the run: the drum turning at omega from t = 0."""
    return tp.Config().replace(
        seed=0,
        domain={"floor": False},
        deposition={"n_discs": N_DISCS, "drop_point": list(CENTRE), "jitter": 0.0,
                    "diameters": {"distribution": "uniform", "min": D_MIN, "max": D_MAX}},
        container={"kind": "drum", "radius": RADIUS, "centre": list(CENTRE), "segments": SEGMENTS,
                   "omega": omega, "material": WALL},
        output={"snapshot_every": FRAME_EVERY},
    )


def lattice_fill(n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """n discs on a triangular lattice (spacing: the largest diameter plus 1 mm, so none touch)
    filling the drum from the bottom up; diameters uniform in [D_MIN, D_MAX]."""
    s = D_MAX + 0.001
    reach = geometry.drum_inner_radius(RADIUS, SEGMENTS) - D_MAX / 2 - 0.001
    pts = []
    for j in range(-int(RADIUS / s) - 1, int(RADIUS / s) + 2):
        y = j * s * math.sqrt(3) / 2
        for i in range(-int(RADIUS / s) - 1, int(RADIUS / s) + 2):
            x = (i + 0.5 * (j % 2)) * s
            if math.hypot(x, y) < reach:
                pts.append((CENTRE[0] + x, CENTRE[1] + y))
    pts = np.array(sorted(pts, key=lambda p: (p[1], p[0])))
    if len(pts) < n:
        raise SystemExit(f"only {len(pts)} lattice sites in the drum, {n} discs asked")
    return pts[:n], rng.uniform(D_MIN, D_MAX, size=n) / 2


def run_rate(name: str, omega: float, duration: float, out: Path) -> Path:
    cfg = config(omega)
    still = cfg.replace(container={"kind": "none"})  # the drum's walls are added by hand below
    sim = tp.Simulation(still, capacity=N_DISCS)
    wall = cfg.container.material.resolve(cfg.material)
    segs = geometry.drum(CENTRE, RADIUS, SEGMENTS)
    # the still drum is there for the last settling step (evaluated at T_SETTLE) and gone from the first turning
    # step on: with remove_at = T_SETTLE the last settling step would have no drum at all
    for a, b in segs:
        sim.add_wall(a, b, material=wall, remove_at=T_SETTLE + 0.5 * cfg.dt)
    pos, radii = lattice_fill(N_DISCS, np.random.default_rng([cfg.seed, 0]))
    sim.add_discs(pos, radii)
    steps_frame = int(round(FRAME_EVERY / cfg.dt))
    sim.advance(int(round(T_SETTLE / cfg.dt)))
    print(f"[{name}] settled for {T_SETTLE} s in the still drum: kinetic energy {sim.kinetic_energy():.2e} J")
    for a, b in segs:  # the same polygon, turning from now on
        sim.add_wall(a, b, material=wall, centre=CENTRE, omega=omega)

    path = out / f"drum_{name}"
    if path.exists():
        shutil.rmtree(path)
    writer = RunWriter(path, manifest=dict(_manifest(cfg, sim), rotation_started_at=T_SETTLE))
    shift = lambda s: dataclasses.replace(s, time=s.time - T_SETTLE)  # noqa: E731  time since the start of the rotation
    writer.add_frame(shift(sim.snapshot()))
    wall0 = time.perf_counter()
    n_frames = int(round(duration / FRAME_EVERY))
    for k in range(n_frames):
        sim.advance(steps_frame)
        writer.add_frame(shift(sim.snapshot()))
        if (k + 1) % 100 == 0:
            print(f"[{name}] t = {sim.time - T_SETTLE:6.2f} s of rotation, {time.perf_counter() - wall0:6.1f} s wall")
    wall_s = time.perf_counter() - wall0
    writer.finish(shift(sim.snapshot()), {
        "wall_time_s": wall_s, "steps": sim.step_count, "simulated_time_s": sim.time,
        "rotation_time_s": sim.time - T_SETTLE, "n_discs": sim.n_discs,
        "max_overlap_m": sim.max_overlap, "settled": False,
    })
    print(f"[{name}] omega = {omega} rad/s for {duration} s: {wall_s:.1f} s wall, max overlap {sim.max_overlap:.2e} m")
    return path


def analyse(name: str, omega: float, t_min: float, path: Path, docs: Path) -> dict:
    run = tp.load_run(path)
    res = analyze_drum(run.snapshots, centre=CENTRE, omega=omega, t_min=t_min)
    d = res.to_dict()
    d.update(omega=omega, t_min=t_min, froude=omega ** 2 * RADIUS / 9.81)
    final = run.final  # how full the drum is: the discs' own area over the drum's
    d["disc_area_fraction"] = float(np.sum(np.pi * final.radius ** 2) / (np.pi * RADIUS ** 2))
    (path / "drum.json").write_text(json.dumps(d, indent=1))
    title = f"drum, R = {RADIUS} m, omega = {omega} rad/s ({res.regime})"
    save_figure(plot_drum_angle(res, title=title), docs / f"drum_angle_{name}.png", dpi=120)
    print(f"[{name}] regime {res.regime}: {res.n_avalanches} avalanches; max stability "
          f"{res.max_stability:.1f} +- {res.max_stability_std:.1f} deg, repose {res.repose:.1f} +- "
          f"{res.repose_std:.1f} deg; mean angle {res.mean_angle:.1f} +- {res.angle_std:.1f} deg, "
          f"spread (5-95 %) {res.spread:.1f} deg; discs flowing (> {FLOW_SPEED} m/s relative to the drum): "
          f"median {res.flowing_median:.0f}, none in {100 * res.quiet_fraction:.1f} % of the frames; "
          f"discs' area {100 * d['disc_area_fraction']:.1f} % of the drum's")
    return d


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--rates", nargs="+", choices=sorted(RATES), default=["slow", "fast"])
    p.add_argument("--out", type=Path, default=Path("runs"))
    p.add_argument("--docs", type=Path, default=Path("docs"))
    p.add_argument("--no-run", action="store_true", help="analyse the runs already there")
    p.add_argument("--no-movie", action="store_true")
    p.add_argument("--duration", type=float, help="turning time (s) of every rate, instead of its own")
    args = p.parse_args()
    results = {}
    for name in args.rates:
        omega, duration, t_min = RATES[name]
        duration = args.duration or duration
        path = args.out / f"drum_{name}"
        if not args.no_run:
            run_rate(name, omega, duration, args.out)
        results[name] = analyse(name, omega, t_min, path, args.docs)
    if "slow" in results:
        slow = results["slow"]
        done = [v for v in slow["avalanches"] if v["complete"]]
        run = tp.load_run(args.out / "drum_slow")
        # the README still: the largest avalanche, half-way through, in the lab's frame
        if done:
            big = max(done, key=lambda v: v["drop"])
            t = 0.5 * (big["t_start"] + big["t_end"])
        else:
            t = None
        tp.write_still(run, args.docs / "drum.png", time=t, width=480, colour_by="speed")
        print(f"wrote {args.docs / 'drum.png'} (t = {t} s)")
        if not args.no_movie:
            w0 = time.perf_counter()
            movie = tp.write_movie(run, "movies/drum_slow.mp4", fps=30, width=640, colour_by="speed",
                                   reference_frame="drum", quality=5.0)
            print(f"wrote {movie}: {movie.stat().st_size / 1e6:.1f} MB in {time.perf_counter() - w0:.1f} s")


if __name__ == "__main__":
    main()
