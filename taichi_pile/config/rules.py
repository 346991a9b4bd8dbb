"""The rules that join sections of a configuration: walls inside a periodic domain, a release
point clear of every wall, periods of at least one time step, what fits the engine's tables and
memory, and the stability of the time step (docs/MODEL.md section 6). Each takes a Config whose
sections are valid by themselves, and raises ConfigError naming the key to change."""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

import numpy as np

from .. import geometry, laws
from ..laws import C_REFUSE
from .checks import MAX_MEMORY, MAX_WALL_MATERIALS, MAX_WALLS, StabilityWarning, fail

if TYPE_CHECKING:
    from .configuration import Config


def check_all(cfg: Config) -> laws.TimeStepReport:
    """Every rule, in the order a user would fix them; the time-step report of cfg."""
    check_walls_in_period(cfg)
    check_release_clear(cfg)
    check_periods(cfg)
    check_memory(cfg)
    return check_time_step(cfg)


def check_periods(cfg: Config) -> None:
    """Every period of the run is at least one time step."""
    dep = cfg.deposition
    for key, value in (("output.snapshot_every", cfg.output.snapshot_every),
                       ("deposition.interval", dep.interval),
                       ("deposition.settle_check", dep.settle_check),
                       ("deposition.max_wait", dep.max_wait)):
        if value < cfg.dt:
            fail(key, f"must be at least one time step (dt = {cfg.dt:g} s), got {value!r}")


def check_walls_in_period(cfg: Config) -> None:
    """With a periodic x of length L, every wall stays within [r, L - r] (r the largest
    disc radius) wherever its motion takes it: walls have no periodic image, so a disc
    across x = 0 or x = L from a wall nearer the edge than r would pass through it."""
    length = cfg.domain.periodic_x
    if not length:
        return
    r = cfg.largest_diameter / 2
    n_own = len(cfg.walls)
    for w, wall in enumerate(cfg.all_walls):
        key = f"walls[{w}]" if w < n_own else "container"
        lo, hi = geometry.wall_x_reach(wall.a, wall.b, wall.velocity, wall.centre, wall.omega, wall.remove_at)
        if lo < r or hi > length - r:
            what = f"walls[{w}]" if w < n_own else f"the {cfg.container.kind}'s wall {w - n_own}"
            fail(key, f"{what} reaches x from {lo:g} to {hi:g} m; with domain.periodic_x = "
                  f"{length:g} every wall must stay within [{r:g}, {length - r:g}] m (the largest "
                  f"disc radius inside [0, L): walls have no periodic image)")


def check_release_clear(cfg: Config) -> None:
    """A disc of the largest radius released at the drop point (with the jitter) touches no
    wall and no glued disc at t = 0. (release = "fill" releases none there.)"""
    dep = cfg.deposition
    if dep.release == "fill":
        return
    reach = cfg.largest_diameter / 2 + dep.jitter
    n_own = len(cfg.walls)
    for w, wall in enumerate(cfg.all_walls):
        for point in dep.release_points(reach):  # the drop point, or along a line or sieve
            if geometry.distance_to_segment(point, wall.segment) <= reach:
                which = f"walls[{w}]" if w < n_own else f"the {cfg.container.kind}'s wall {w - n_own}"
                key = "deposition.drop_point" if dep.source == "point" else "deposition.source_width"
                fail(key, f"{point}: a disc of the largest radius released there would touch "
                      f"{which} ({wall.a} to {wall.b})")
    positions, radii = cfg.glued_discs
    if len(radii):
        gap = np.hypot(*(positions - np.asarray(dep.drop_point)).T) - radii
        if gap.min() <= reach:
            fail("deposition.drop_point", f"{dep.drop_point}: a disc of the largest radius released "
                  f"there would touch the glued disc at {tuple(positions[int(gap.argmin())])}")


def check_memory(cfg: Config) -> None:
    """The world's capacity (the discs to drop and a rough bed's glued discs) against
    MAX_MEMORY, and its walls and wall materials against the engine's tables."""
    per_disc = cfg.numerics.bytes_per_disc()
    glued = cfg.container.glued_count(cfg.deposition.drop_point)
    need = (cfg.deposition.n_discs + glued) * per_disc
    if need > MAX_MEMORY:
        what = f"{cfg.deposition.n_discs} discs" + (f" and {glued} glued discs of the rough bed" if glued else "")
        fail("container.rough_diameter" if glued > cfg.deposition.n_discs else "deposition.n_discs",
              f"{what} would need about {need / 2**30:.0f} GiB ({per_disc} bytes a disc with these "
              f"numerics.max_contacts and max_neighbours); at most {MAX_MEMORY // per_disc} discs fit "
              f"the {MAX_MEMORY // 2**30} GiB allowed")
    walls = cfg.all_walls
    if len(walls) > MAX_WALLS:
        key = "walls" if len(cfg.walls) > MAX_WALLS or cfg.container.kind == "none" else f"container ({cfg.container.kind})"
        fail(key, f"{len(cfg.walls)} walls and {len(walls) - len(cfg.walls)} container segments: a world "
                   f"holds at most {MAX_WALLS} walls")
    materials = list(dict.fromkeys(w.material.resolve(cfg.material) for w in walls))
    if len(materials) > MAX_WALL_MATERIALS:
        k = next((k for k, w in enumerate(cfg.walls)
                  if materials.index(w.material.resolve(cfg.material)) >= MAX_WALL_MATERIALS), None)
        fail("container.material" if k is None else f"walls[{k}].material", f"{len(materials)} distinct wall materials: a world holds at most "
                                      f"{MAX_WALL_MATERIALS} (walls of one material share it)")


def check_time_step(cfg: Config) -> laws.TimeStepReport:
    """Refuse a dt that is unstable or unresolved for one contact (at validation)."""
    rep = laws.time_step_report(cfg)
    why = laws.time_step_problem(rep)
    if why and cfg.rotation:
        # a rolling resistance alone can make a contact unstable: name its key, not dt
        for prefix, mat in (("material", cfg.material), ("floor", cfg.floor_material)):
            r_small = cfg.deposition.diameters.smallest / 2
            c_rolling = cfg.dt * laws.rolling_rate(mat, cfg.deposition.mass_of(r_small))
            if c_rolling > C_REFUSE:
                fail(f"{prefix}.mu_r", f"{mat.mu_r!r} is refused: the {mat.rolling} rolling resistance alone gives "
                      f"the smallest disc stability index C = {c_rolling:.3g} at dt = {cfg.dt:g} s (at most "
                      f"{C_REFUSE}; docs/laws.md section 3): lower mu_r" +
                      (" or eta_r" if mat.rolling == "elastic-plastic" else " or raise eps"))
    if why:
        fail(
            "dt",
            f"dt = {cfg.dt:g} s is refused: {why}; the shortest collision time is "
            f"{rep.collision_time:.4e} s and the largest dt allowed is {rep.dt_max:.3e} s",
        )
    return rep


def warn_worst_case(cfg: Config) -> laws.TimeStepReport:
    """Warn (not refuse) when the worst case of the size distribution could pass C = 0.30:
    the largest disc surrounded by the smallest, all contacts static. Called when a
    Simulation is created, so that it speaks of the configuration actually run.

    Silent where the worst case is no worse than the paper's own (dt, sizes and masses,
    materials: C = 0.43 from 13 of the smallest static around the largest): the paper's run
    is known to stay far below it (C = 0.17 at most; a run stops with an error above 0.30
    anyway), so every run at its parameters, whatever its friction, is. The remedies named
    are only those that apply to cfg."""
    rep = laws.time_step_report(cfg)
    if rep.c_worst > C_REFUSE and rep.c_worst > _paper_worst_case() * (1 + 1e-9):
        remedies = [f"lower dt (to {cfg.dt * C_REFUSE / rep.c_worst:.2g} s for C <= {C_REFUSE})",
                    "lower material.gamma_t"]
        if cfg.rotation:
            remedies.append("turn rotation off")
        warnings.warn(
            f"dt = {cfg.dt:g} s: the largest disc surrounded by {rep.worst_contacts} of the "
            f"smallest, all contacts static, would have stability index C = {rep.c_worst:.2f} "
            f"(> {C_REFUSE}); the run stops if a disc really gets there. To be safe: "
            f"{', '.join(remedies[:-1])} or {remedies[-1]}.",
            StabilityWarning,
            stacklevel=3,
        )
    return rep


def as_safe_as_the_paper(cfg: Config) -> bool:
    """Whether cfg's worst case (the largest disc among the smallest, all static) is no worse
    than the paper's own configuration's, whose runs stay below C = 0.27."""
    return laws.time_step_report(cfg).c_worst <= _paper_worst_case() * (1 + 1e-9)


def _paper_worst_case() -> float:
    """The worst-case stability index of the paper's configuration (Config())."""
    from .configuration import Config
    return laws.time_step_report(Config()).c_worst

