"""The paper's experiment (MODEL.md section 7): discs dropped one by one until a pile forms.

deposit() drives a Simulation between events counted in time steps (no float drift): a release,
a snapshot, a settling check. Snapshots go to a run directory (snapshots.py) as they are taken;
the run is marked complete only after the final state and summary.json are written.
"""

from __future__ import annotations

import math
import platform
import time
import warnings
from pathlib import Path

import numpy as np

from ..config import Config
from ..progress import ProgressBar
from ..io.rundir import Run, RunWriter

# Fall time from the drop point, for the ETA only.
_SETTLE_GUESS = 1.0
# While the drop point is occupied, try again after this many steps.
_BLOCKED_RETRY = 20


def release_plan(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """The diameters and horizontal offsets of the discs in drop order (seeded)."""
    dep = cfg.deposition
    # one stream each, so that disc k does not depend on how many discs follow it
    sizes, jitter = (np.random.default_rng([cfg.seed, k]) for k in (0, 1))
    diameters = np.asarray(dep.diameters.sample(dep.n_discs, sizes), dtype=float)
    offsets = jitter.uniform(-dep.jitter, dep.jitter, size=dep.n_discs)
    return diameters, offsets


def _steps(seconds: float, dt: float) -> int:
    return max(1, int(round(seconds / dt)))


def deposit(cfg: Config | None = None, out: str | Path = "runs/deposition", progress: bool = True,
            simulation=None) -> Run:
    """Run the deposition of cfg and return the Run written to `out`.

    out must not hold a run already. progress: a progress bar on stderr (simulated time, discs
    released, steps/s, ETA). simulation: an empty Simulation to run in instead of a new one
    (its kernels are compiled already: `sim.reset(cfg)` between runs of one process).
    The returned Run is the same object tp.load_run(out) gives.
    """
    from ..engine import runtime
    from ..engine.simulation import Simulation

    cfg = cfg if cfg is not None else Config()
    dep, dt = cfg.deposition, cfg.dt
    diameters, offsets = release_plan(cfg)
    sim = simulation if simulation is not None else Simulation(cfg)
    if sim.n_discs or sim.capacity < dep.n_discs or sim.cfg != cfg:
        raise ValueError("simulation: must be empty, hold n_discs discs and run this cfg "
                         "(pass simulation.reset(cfg))")
    import taichi as ti

    writer = RunWriter(out, manifest={
        "config": cfg.to_dict(),
        "versions": {"taichi_pile": _version(), "taichi": ".".join(map(str, ti.__version__)),
                     "numpy": np.__version__, "python": platform.python_version()},
        "arch": runtime.current_arch(),
        "precision": runtime.precision(),
        "kernel_mode": sim.kernel_mode,
        "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    })

    interval = _steps(dep.interval, dt)
    snap_every = _steps(cfg.output.snapshot_every, dt)
    check_every = _steps(dep.settle_check, dt)
    max_wait = _steps(dep.max_wait, dt)
    final_cap = int(round(dep.final_settle_max / dt))
    x0, h0 = dep.drop_point
    energy_limit = dep.settle_energy

    expected = (dep.n_discs - 1) * dep.interval + _SETTLE_GUESS if dep.release == "interval" else None
    bar = ProgressBar(expected or dep.n_discs, label="deposition", enabled=progress)
    wall0 = time.perf_counter()
    disc_steps = 0
    released = 0
    last_release = 0
    settled = False
    blocked_since = None
    stopped_early = None

    def release() -> None:
        """Release the next disc if the drop point is clear; else note since when it is blocked."""
        nonlocal released, last_release, blocked_since, stopped_early
        r = diameters[released] / 2
        where = (x0 + offsets[released], h0)
        blocker = sim.first_overlap(where, r)
        if blocker >= 0:  # the previous disc has not fallen clear yet, or the pile is this high
            blocked_since = sim.step_count if blocked_since is None else blocked_since
            if sim.step_count - blocked_since >= max_wait:
                stopped_early = (f"disc {released} could not be released: disc {blocker} has "
                                 f"occupied the drop point for {dep.max_wait} s (the pile reached "
                                 f"h0 = {h0} m); raise deposition.drop_point")
                warnings.warn(stopped_early, RuntimeWarning, stacklevel=3)
            return
        blocked_since = None
        sim.add_disc(position=where, radius=r)
        released += 1
        last_release = sim.step_count

    def is_settled() -> bool:
        return sim.n_discs > 0 and sim.kinetic_energy() / sim.n_discs < energy_limit

    end_step = None
    while True:
        step = sim.step_count
        if released < dep.n_discs and stopped_early is None:
            if dep.release == "interval":
                due = step >= released * interval or blocked_since is not None
            else:
                due = released == 0 or blocked_since is not None or (
                    step % check_every == 0 and (step - last_release >= max_wait or is_settled()))
            if due:
                release()
        all_out = released == dep.n_discs or stopped_early is not None
        if step % snap_every == 0:
            writer.add_frame(sim.snapshot())
        if all_out:
            if end_step is None:
                end_step = step + final_cap
            if step % check_every == 0 and step > last_release and is_settled():
                settled = True
                break
            if step >= end_step:
                break
        # advance to the next event: a snapshot, a check, a release
        targets = [(step // snap_every + 1) * snap_every, (step // check_every + 1) * check_every]
        if not all_out and blocked_since is not None:
            targets.append(step + _BLOCKED_RETRY)
        elif not all_out and dep.release == "interval":
            targets.append(released * interval)
        target = min(t for t in targets if t > step)
        n_before = sim.n_discs
        sim.advance(target - step)
        disc_steps += n_before * (target - step)
        wall = time.perf_counter() - wall0
        rate = sim.step_count / wall if wall > 0 else 0.0
        done = sim.time if expected else released
        bar.update(done, f"t = {sim.time:7.2f} s  discs {released}/{dep.n_discs}  {rate:,.0f} steps/s")
    wall = time.perf_counter() - wall0
    bar.close(f"t = {sim.time:7.2f} s  discs {released}/{dep.n_discs}")

    final = sim.snapshot()
    if writer.manifest["frames"][-1]["time"] != final.time:  # the last frame is the final state
        writer.add_frame(final)
    from ..analysis import discs_apart_from_pile

    summary = {
        "n_discs": final.n_discs,
        "simulated_time": sim.time,
        "steps": sim.step_count,
        "wall_time_s": wall,
        "disc_steps": disc_steps,
        "disc_steps_per_s": disc_steps / wall if wall > 0 else math.nan,
        "steps_per_s": sim.step_count / wall if wall > 0 else math.nan,
        "settled": settled,
        "final_kinetic_energy": final.kinetic_energy(),
        "max_overlap_m": sim.max_overlap,
        "max_overlap_ratio": sim.max_overlap_ratio,
        "max_stability_index": sim.max_stability_index,
        "discs_apart_from_pile": discs_apart_from_pile(final),
        "neighbour_builds": sim.neighbour_builds,
        "kernel_mode": sim.kernel_mode,
        "frames": len(writer.manifest["frames"]),
        "stopped_early": stopped_early,
    }
    writer.finish(final, summary)
    return Run(out)


def _version() -> str:
    from .. import __version__

    return __version__
