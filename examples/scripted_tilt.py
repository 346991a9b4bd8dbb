"""A scripted simulation through the API: build a small heap disc by disc, then tilt gravity
slowly (the "tilting table" experiment) and report the tilt at which the heap starts to flow.

    python examples/scripted_tilt.py            (under a minute on one CPU core)

Writes movies/scripted_tilt.png, the heap just after it started to flow, coloured by speed.
"""

import math
from pathlib import Path

import imageio.v3 as iio
import numpy as np

import taichi_pile as tp

G = 9.81
cfg = tp.Config().replace(
    deposition={"n_discs": 80, "diameters": {"distribution": "mono", "value": 0.02}},
    material={"mu_s": 0.6, "mu_d": 0.5},
)
sim = tp.Simulation(cfg)

# 1. build: drop the discs from 0.3 m, one every 0.1 s (by then the previous one has fallen
#    5 cm, clear of the drop point), with a small random offset
rng = np.random.default_rng(1)
for k in range(cfg.deposition.n_discs):
    sim.add_disc(position=(rng.uniform(-0.01, 0.01), 0.3), radius=0.01)
    sim.advance(10_000)
sim.advance(100_000)  # let it settle for 1 s
print(f"heap of {sim.n_discs} discs built at t = {sim.time:.2f} s, "
      f"kinetic energy {sim.kinetic_energy():.2e} J")

# 2. tilt: 0.5 degree every 0.05 s (gravity is a run-time parameter: no recompilation)
flowing = None
for step in range(1, 121):
    theta = math.radians(0.5 * step)
    sim.gravity = (G * math.sin(theta), -G * math.cos(theta))
    sim.advance(5000)
    snap = sim.snapshot()
    speed = np.linalg.norm(snap.velocity, axis=1)
    sliding = 1.0 - snap.contacts.static.mean()
    if step % 10 == 0:
        print(f"tilt {math.degrees(theta):5.1f} deg: mean speed {speed.mean():.2e} m/s, "
              f"sliding contacts {100 * sliding:4.1f} %")
    if speed.mean() > 0.05:
        flowing = math.degrees(theta)
        break

if flowing is None:
    print("the heap held up to 60 degrees")
else:
    print(f"the heap flows from a tilt of {flowing:.1f} deg (tan = {math.tan(math.radians(flowing)):.2f}, "
          f"mu_s = {cfg.material.mu_s})")
    out = Path("movies/scripted_tilt.png")
    out.parent.mkdir(exist_ok=True)
    iio.imwrite(out, tp.render(snap, width=800, colour_by="speed"))
    print(f"wrote {out}")
