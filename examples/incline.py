"""A disc on an incline either side of the friction angle atan(mu_s), and a layer of discs on a
rough incline.

    python examples/incline.py                  (about a minute on one CPU core)

1. One disc (diameter 0.02 m, 0.05 kg, no rotation: it slides, as in the paper's model) on a
   smooth incline (container.kind = "incline", 3 m long) of the discs' own material, mu_s =
   0.5, mu_d = 0.4 (atan(mu_s) = 26.57 deg), at angles from 15 to 40 deg, loaded two ways:
   - "placed": put at rest on the incline at its equilibrium overlap, full gravity from t = 0;
   - "tilted": the same, but gravity starts normal to the incline and turns to the vertical
     over 0.5 s (the static spring is loaded slowly, as when a table is tilted).
   It holds when it is at rest (below the stick velocity eps) after 1 s. For a sliding disc the
   acceleration along the slope is fitted (s = s0 + v0 t + a t^2 / 2 over 0.2-1.0 s of the
   placed case) and set against g (sin theta - mu_d cos theta).
2. A layer of 120 discs (diameters uniform in 0.015-0.025 m) on a rough incline (a bed of
   glued discs of 0.02 m, container.rough) at 20, 30 and 40 deg: the mean velocity along the slope
   against time.

Writes docs/incline.png and runs/incline.json (every number printed).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

import taichi_pile as tp
from taichi_pile import geometry
from taichi_pile.viz.figures import new_axes, save_figure

G = 9.81
MU_S, MU_D = 0.5, 0.4
R, MASS = 0.01, 0.05
LENGTH = 3.0
ANGLES = [15.0, 20.0, 22.0, 24.0, 25.0, 26.0, 27.0, 28.0, 30.0, 35.0, 40.0]
T_RAMP, T_RUN = 0.5, 1.0
LAYER_ANGLES = [20.0, 30.0, 40.0]
LAYER_ROWS, LAYER_COLS, LAYER_D = 4, 30, (0.015, 0.025)
ROUGH_D = 0.02
T_LAYER = 2.0


def incline_config(angle: float, rough: bool = False, n_discs: int = 1) -> tp.Config:
    sizes = ({"distribution": "uniform", "min": LAYER_D[0], "max": LAYER_D[1]} if rough
             else {"distribution": "mono", "value": 2 * R})
    return tp.Config().replace(
        domain={"floor": False},  # the incline alone holds the discs
        material={"mu_s": MU_S, "mu_d": MU_D},
        deposition={"n_discs": n_discs, "mass": MASS, "diameters": sizes},
        container={"kind": "incline", "angle": angle, "length": LENGTH, "x": 0.0, "bottom": 0.0,
                   "rough": rough, "rough_diameter": ROUGH_D},
    )


def frame(cfg: tp.Config):
    """The incline's lower end a, the unit vector u up the slope and the upper normal n."""
    a, b = cfg.container.incline_segment(cfg.deposition.drop_point)
    u = np.subtract(b, a) / LENGTH
    return np.asarray(a, float), u, np.array([-u[1], u[0]])


def gravity_turned(angle: float, f: float) -> tuple[float, float]:
    """Gravity of magnitude G turned from the incline's normal (f = 0) to the vertical (f = 1)."""
    th = math.radians(angle) * (1.0 - f)  # the tilt of gravity from the vertical, towards the slope's normal
    return (G * math.sin(th), -G * math.cos(th))


def single_disc(sim: tp.Simulation, angle: float, loading: str) -> dict:
    cfg = incline_config(angle)
    sim.reset(cfg)
    a, u, n = frame(cfg)
    th = math.radians(angle)
    delta = MASS * G * math.cos(th) / cfg.material.k_n  # the equilibrium overlap under the normal load
    s0 = LENGTH - 0.3
    sim.add_disc(position=tuple(a + s0 * u + (R - delta) * n), radius=R)
    steps = 1000  # 0.01 s
    times, s = [], []
    if loading == "tilted":
        k_ramp = int(round(T_RAMP / (steps * cfg.dt)))
        for k in range(k_ramp):
            sim.gravity = gravity_turned(angle, (k + 0.5) / k_ramp)
            sim.advance(steps)
        sim.gravity = (0.0, -G)
    t_start = sim.time
    for _ in range(int(round(T_RUN / (steps * cfg.dt)))):
        sim.advance(steps)
        p = sim.snapshot().position[0]
        times.append(sim.time - t_start)
        s.append(float(np.dot(p - a, u)))
    times, s = np.array(times), np.array(s)
    travel = s0 - s[-1]
    speed = float(np.linalg.norm(sim.snapshot().velocity[0]))
    # holds: at rest (below the stick velocity eps) after 1 s; "slips" when it first moved more than 0.01 mm
    verdict = "slides" if speed > cfg.material.eps else ("holds" if travel < 1e-5 else "slips, stops")
    out = {"angle": angle, "loading": loading, "travel_m": float(travel), "final_speed": speed, "verdict": verdict,
           "holds": verdict != "slides", "predicted_a": float(G * (math.sin(th) - MU_D * math.cos(th)))}
    if not out["holds"]:
        w = times >= 0.2
        coef = np.polyfit(times[w], -(s[w] - s0), 2)  # distance down the slope
        out["measured_a"] = float(2 * coef[0])
        out["relative_error"] = out["measured_a"] / out["predicted_a"] - 1.0
    return out


def layer(angle: float) -> dict:
    """A layer of LAYER_ROWS x LAYER_COLS discs on the rough incline, released at rest on a
    lattice just above the bed's tops near the upper end; the mean velocity along the slope."""
    cfg = incline_config(angle, rough=True, n_discs=LAYER_ROWS * LAYER_COLS)
    sim = tp.Simulation(cfg)
    a, u, n = frame(cfg)
    rng = np.random.default_rng([cfg.seed, 0])
    s = LAYER_D[1] + 0.001
    pos = []
    for j in range(LAYER_ROWS):
        for i in range(LAYER_COLS):
            along = LENGTH - 0.1 - (i + 0.5 * (j % 2)) * s
            pos.append(a + along * u + (ROUGH_D + s / 2 + 0.001 + j * s * math.sqrt(3) / 2) * n)
    radii = rng.uniform(*LAYER_D, size=len(pos)) / 2
    ids = sim.add_discs(np.array(pos), radii)
    times, vel = [], []
    t0 = time.perf_counter()
    for _ in range(int(round(T_LAYER / 0.02))):
        sim.advance(2000)
        snap = sim.snapshot()
        v = snap.velocity[ids] @ (-u)  # down the slope
        times.append(sim.time)
        vel.append(float(v.mean()))
    return {"angle": angle, "times": times, "mean_velocity": vel, "wall_s": time.perf_counter() - t0,
            "n_discs": len(ids), "glued": int(np.sum(snap.frozen))}


def figure(singles: list[dict], layers: list[dict], path: Path) -> None:
    import matplotlib.figure

    fig = matplotlib.figure.Figure(figsize=(11, 4.2))
    ax1, ax2 = fig.subplots(1, 2)
    th = np.linspace(min(ANGLES) - 1, max(ANGLES) + 1, 200)
    crit = math.degrees(math.atan(MU_S))
    pred = np.where(th > crit, G * (np.sin(np.radians(th)) - MU_D * np.cos(np.radians(th))), 0.0)
    ax1.plot(th, pred, "-", color="0.4", lw=1, label="g (sin - mu_d cos) above atan(mu_s), 0 below")
    ax1.axvline(crit, color="C3", ls="--", lw=0.8, label=f"atan(mu_s) = {crit:.2f} deg")
    for loading, marker, colour in (("placed", "o", "C0"), ("tilted", "s", "C1")):
        rows = [r for r in singles if r["loading"] == loading]
        ax1.plot([r["angle"] for r in rows], [r.get("measured_a", 0.0) for r in rows], marker, mfc="none",
                 color=colour, ms=7 if loading == "placed" else 10, label=f"measured, {loading}")
    ax1.set_xlabel("incline angle (deg)")
    ax1.set_ylabel("acceleration down the slope (m/s^2)")
    ax1.set_title("one disc, mu_s = 0.5, mu_d = 0.4 (0 = holds)")
    ax1.legend(fontsize=8, loc="upper left")
    ax1.grid(alpha=0.3)
    for r in layers:
        ax2.plot(r["times"], r["mean_velocity"], "-", label=f"{r['angle']:.0f} deg")
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("mean velocity down the slope (m/s)")
    ax2.set_title(f"a layer of {layers[0]['n_discs']} discs on a rough incline" if layers else "")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("runs/incline.json"))
    p.add_argument("--figure", type=Path, default=Path("docs/incline.png"))
    p.add_argument("--no-layer", action="store_true")
    args = p.parse_args()
    t0 = time.perf_counter()
    sim = tp.Simulation(incline_config(ANGLES[0]))
    singles = []
    for angle in ANGLES:
        for loading in ("placed", "tilted"):
            r = single_disc(sim, angle, loading)
            singles.append(r)
            extra = (f"a = {r['measured_a']:.4f} m/s^2 (g (sin - mu_d cos) = {r['predicted_a']:.4f}, "
                     f"relative error {r['relative_error']:+.1e})") if not r["holds"] else ""
            print(f"{angle:5.1f} deg {loading:6s}: {r['verdict']:12s} "
                  f"({1000 * r['travel_m']:.3g} mm in {T_RUN} s) {extra}")
    print(f"single disc: {time.perf_counter() - t0:.1f} s wall")
    layers = []
    if not args.no_layer:
        for angle in LAYER_ANGLES:
            r = layer(angle)
            layers.append(r)
            v = np.array(r["mean_velocity"])
            print(f"layer at {angle:.0f} deg: mean velocity {v[len(v) // 2]:.3f} m/s at t = {r['times'][len(v) // 2]:.2f} s, "
                  f"{v[-1]:.3f} m/s at {r['times'][-1]:.2f} s ({r['wall_s']:.1f} s wall)")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"single": singles, "layer": layers}, indent=1))
    figure(singles, layers, args.figure)
    print(f"wrote {args.out}, {args.figure}; {time.perf_counter() - t0:.1f} s wall in all")


if __name__ == "__main__":
    main()
