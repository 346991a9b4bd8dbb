"""A Simulation holding a run's pile: `tp.Simulation.from_run(run, time=None)`.

The run's final state (float64, final.npz) or, with `time`, its frame nearest to that time
(display precision: float32 positions and contact records), loaded with add_discs and
restore_contacts as a layered deposit (experiments/deposition.py, start_from) does, in a world
of the run's configuration at the snapshot's time and step (moving walls, a turning drum and
a gate's removal go on from where they were). What a snapshot does not hold (the Gear
matrices' higher derivatives, the previous-step v_t) starts at zero: the world goes on from
the pile, not bit for bit as the run would have (a checkpoint, Simulation.load, does that).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..io.rundir import Run, load_run
from ..io.snapshot import RunError


def snapshot_of(run: Run, time: float | None):
    """The run's final snapshot, or the frame nearest to `time` (s)."""
    if time is None:
        return run.final
    times = run.snapshots.times
    if len(times) == 0:
        raise RunError(f"{run.path}: the run has no frames")
    if not np.isfinite(time):
        raise ValueError(f"time: must be a finite number of seconds, got {time!r}")
    return run.snapshots[int(np.argmin(np.abs(times - float(time))))]


def simulation_from_run(cls, run, time: float | None = None, capacity: int | None = None):
    """A new `cls` (Simulation) in the run's final state, or the state of its frame nearest
    to `time`; run: a Run or a run directory. capacity: room for discs to be added later
    (default: the discs of the snapshot)."""
    if isinstance(run, (str, Path)):
        run = load_run(run, allow_incomplete=time is not None)
    snap = snapshot_of(run, time)
    cfg = run.config
    if len(cfg.glued_discs[1]):  # the glued bed is in the snapshot already (frozen discs)
        cfg = cfg.replace(container={"rough": False})
    sim = cls(cfg, capacity=max(snap.n_discs, int(capacity or 0), 1))
    sim.add_discs(snap.position, snap.radius, velocities=snap.velocity, masses=snap.mass,
                  omegas=snap.omega if cfg.rotation else None, angles=snap.angle, frozen=snap.frozen,
                  species=snap.species)
    sim.restore_contacts(snap.contacts)
    # the world's clock at the snapshot's step, so that walls move on from where they were
    sim.stepper.set_step(int(snap.step))
    return sim
