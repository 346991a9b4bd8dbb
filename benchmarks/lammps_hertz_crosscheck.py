"""Cross-check of the Hertz-Mindlin law (material.normal = "hertz") against LAMMPS, contact by
contact (docs/laws.md section 4).

    python benchmarks/lammps_hertz_crosscheck.py [--lmp /usr/bin/lmp]

LAMMPS's side, 2D (`dimension 2`, `fix enforce2d`; `fix nve/sphere disc`, I = m R^2 / 2, with
rotation, `fix nve` without):
- "elastic-*": `pair_style gran/hertz/history` with k_n = 4/3 E*, k_t = 8 G* and no damping: its
  force sqrt(R_eff delta) (k_n delta), its tangential sqrt(R_eff delta) k_t xi capped at mu |F_n|
  and its torque -R_i F_t are the law of docs/laws.md 4.1 and 4.3 exactly (its dashpot, ~
  sqrt(delta), is not Tsuji's: hence no damping there);
- "pair-*": `pair_style granular` with `hertz/material E e' nu damping tsuji tangential mindlin
  NULL x_gamma_t mu limit_damping`, E and nu as taichi-pile has them, e' the restitution whose
  Tsuji polynomial is taichi-pile's alpha (LAMMPS would take alpha from the polynomial of e,
  which misses e), x_gamma_t = 2 sqrt(m 8 G*) / (alpha sqrt(m_eff 4/3 E*)) taichi-pile's
  "paper" gamma_t at Mindlin's stiffness. Its torque on disc i is -(R_i - delta / 2) F_t, not
  taichi-pile's (and MODEL.md's, and gran/*/history's) -R_i F_t: the cases with rotation there
  are at 1 m/s, where delta / (2 R) is 0.2 %;
- "floor-*": `fix wall/gran granular hertz 4/3 E* e' damping tsuji tangential mindlin 8 G* ...`
  (its k_n and k_t given as numbers: LAMMPS's wall derives them from E and nu its own way).
Each case is one impact in zero gravity: two equal discs (the second at rest) meeting with
their line of centres at `angle` from the velocity, or a disc hitting the floor at `angle` from
its normal (with `spin`, a spin before the impact); the velocities (and R omega) after it are
compared, relative to the impact speed. Both codes are first order in dt at the end of a
contact (it falls between steps): dt = 1e-6 s, about 1,300 steps a contact at 1 m/s.
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import tempfile
import sys
from pathlib import Path

import numpy as np

import taichi_pile as tp
from taichi_pile import laws

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the Hookean cross-check beside this file
from lammps_crosscheck import read_dump  # noqa: E402  (the dump's rows: id, x, y, vx, vy, omega)

LMP = "/usr/bin/lmp"
M, R, E, NU = 0.05, 0.0125, 1e8, 0.3
K_HERTZ = 4.0 / 3.0 * laws.hertz_modulus(E, NU)
K_MINDLIN = 8.0 * laws.mindlin_modulus(E, NU)
DT = 1e-6


def _case(kind, angle, speed, rotation, restitution=0.5, mu=0.3, spin=0.0, clip=True):
    return dict(kind=kind, angle=angle, speed=speed, rotation=rotation, restitution=restitution, mu=mu,
                spin=spin, clip=clip)


CASES = {
    # the law with friction and rotation, undamped: gran/hertz/history
    **{f"elastic-{a}deg-{v:g}ms-rot": _case("elastic", a, v, True, restitution=1.0)
       for a in (0, 30, 60) for v in (1.0, 4.0)},
    # Tsuji's dashpot and the paper's gamma_t: pair granular, without rotation (its torque's
    # lever arm is R - delta / 2, taichi-pile's R: at 1 m/s they differ by 5e-4 and less)
    **{f"pair-{a}deg-{v:g}ms": _case("pair", a, v, False) for a in (0, 30, 60) for v in (1.0, 4.0)},
    **{f"pair-{a}deg-1ms-rot": _case("pair", a, 1.0, True) for a in (30, 60)},
    "pair-45deg-unclipped": _case("pair", 45, 2.0, False, clip=False),
    # the floor: fix wall/gran granular, with and without rotation, and a spinning disc
    **{f"floor-{a}deg{'-rot' if rot else ''}": _case("floor", a, 2.0, rot)
       for a in (0, 30, 60) for rot in (False, True)},
    "floor-45deg-spin": _case("floor", 45, 2.0, True, spin=-150.0),
    "floor-45deg-unclipped-rot": _case("floor", 45, 2.0, True, clip=False),
}


def material(case: dict) -> tp.Config:
    """taichi-pile's configuration of a case (the paper's gamma_t, or none for "elastic")."""
    mat = dict(normal="hertz", youngs_modulus=E, poisson_ratio=NU, tangential="coulomb-spring",
               restitution=case["restitution"], mu_s=case["mu"], mu_d=case["mu"], clip_normal=case["clip"],
               gamma_t=0.0 if case["kind"] == "elastic" else "paper")
    return tp.Config().replace(material=mat, gravity=(0.0, 0.0), dt=DT, rotation=case["rotation"],
                               numerics=dict(kernel_mode="serial"))


def discs(case: dict) -> list:
    """((x, y), (vx, vy), omega) of each disc, 1e-5 m before the contact."""
    th, v = math.radians(case["angle"]), case["speed"]
    gap = 1e-5
    if case["kind"] == "floor":  # falling at angle th from the floor's normal
        return [((0.0, R + gap), (v * math.sin(th), -v * math.cos(th)), case["spin"])]
    b = 2 * R * math.sin(th)  # the impact parameter: the centres' line at th from the velocity
    return [((-2 * R * math.cos(th) - gap, b), (v, 0.0), 0.0), ((0.0, 0.0), (0.0, 0.0), 0.0)]


def lammps_restitution(alpha: float) -> float:
    """e' whose Tsuji polynomial (LAMMPS's `damping tsuji`) is alpha (it falls on [0, 1])."""
    lo, hi = 0.0, 1.0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if laws.tsuji_polynomial(mid) > alpha:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def x_gamma_t(alpha: float, m_eff: float, m_small: float) -> float:
    """LAMMPS's tangential damping, a multiple of its normal dashpot, for taichi-pile's "paper"
    gamma_t = 2 sqrt(m_small 8 G* a)."""
    return 2.0 * math.sqrt(m_small * K_MINDLIN) / (alpha * math.sqrt(m_eff * K_HERTZ))


def lammps_input(case: dict, dump: str) -> str:
    lines = ["units si", "dimension 2", "atom_style sphere", "atom_modify map array", "boundary p f p",
             "comm_modify vel yes", "region box block -2 2 -0.1 2 -0.01 0.01", "create_box 1 box"]
    for k, ((x, y), (vx, vy), w) in enumerate(discs(case), start=1):
        lines += [f"create_atoms 1 single {x!r} {0.5 + y!r} 0.0" if case["kind"] != "floor" else
                  f"create_atoms 1 single {x!r} {y!r} 0.0",
                  f"set atom {k} diameter {2 * R!r}", f"set atom {k} mass {M!r}",
                  f"set atom {k} vx {vx!r} vy {vy!r}", f"set atom {k} omega 0.0 0.0 {w!r}"]
    limit = " limit_damping" if case["clip"] else ""
    alpha = laws.hertz_damping_coefficient(case["restitution"], case["clip"])
    e_lmp = lammps_restitution(alpha)
    mu = case["mu"]
    if case["kind"] == "elastic":
        lines.append(f"pair_style gran/hertz/history {K_HERTZ!r} {K_MINDLIN!r} 0.0 0.0 {mu!r} 1{limit}")
        lines.append("pair_coeff * *")
    else:
        lines.append("pair_style granular")
        lines.append(f"pair_coeff * * hertz/material {E!r} {e_lmp!r} {NU!r} damping tsuji tangential mindlin NULL "
                     f"{x_gamma_t(alpha, M / 2, M)!r} {mu!r}{limit}")
    lines += ["neighbor 0.002 bin", "neigh_modify delay 0 every 1 check yes", f"timestep {DT!r}",
              "fix integrate all nve/sphere disc" if case["rotation"] else "fix integrate all nve"]
    if case["kind"] == "floor":
        lines.append(f"fix floor all wall/gran granular hertz {K_HERTZ!r} {e_lmp!r} damping tsuji tangential mindlin "
                     f"{K_MINDLIN!r} {x_gamma_t(alpha, M, M)!r} {mu!r}{limit} yplane 0.0 NULL")
    lines += ["fix planar all enforce2d", "thermo 0", f"run {steps(case)}",
              f"write_dump all custom {dump} id x y vx vy omegaz modify sort id format float %.17g"]
    return "\n".join(lines) + "\n"


def steps(case: dict) -> int:
    """Twice the elastic contact time at the case's speed (a damped contact is shorter)."""
    m_eff, r_eff = (M, R) if case["kind"] == "floor" else (M / 2, R / 2)
    t_c = laws.hertz_impact(m_eff, r_eff, K_HERTZ, case["speed"])[0]
    return int(2.0 * t_c / DT) + 20


def run_lammps(name: str, lmp: str = LMP) -> np.ndarray:
    """Final (vx, vy, R omega) per disc of a case, from LAMMPS."""
    case = CASES[name]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "in.case").write_text(lammps_input(case, "final.dump"))
        subprocess.run([lmp, "-in", "in.case", "-log", "none", "-screen", "none"], cwd=tmp, check=True,
                       timeout=120)
        d = read_dump(tmp / "final.dump")
    return np.column_stack([d[:, 3], d[:, 4], R * d[:, 5]])


def run_taichi_pile(name: str, sim: tp.Simulation | None = None) -> np.ndarray:
    """Final (vx, vy, R omega) per disc of a case, from taichi-pile (sim: an empty Simulation
    of material(case), or None to build one)."""
    case = CASES[name]
    sim = sim or tp.Simulation(material(case), capacity=8)
    for (x, y), vel, w in discs(case):
        sim.add_disc((x, y if case["kind"] == "floor" else 0.5 + y), R, velocity=vel, omega=w)
    sim.advance(steps(case))
    s = sim.snapshot()
    assert len(s.contacts) == 0, "the contact has not ended"
    return np.column_stack([s.velocity, R * s.omega])


def compare(name: str, ours: np.ndarray, theirs: np.ndarray) -> dict:
    """The velocities after the impact in both codes, and their largest difference relative to
    the impact speed."""
    rel = float(np.max(np.abs(ours - theirs)) / CASES[name]["speed"])
    return {"case": name, "taichi-pile": ours.ravel(), "LAMMPS": theirs.ravel(), "relative difference": rel}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lmp", default=shutil.which("lmp") or LMP)
    args = ap.parse_args(argv)
    tp.init(arch="cpu", precision="f64")
    for name in CASES:
        row = compare(name, run_taichi_pile(name), run_lammps(name, args.lmp))
        print(f"{name:26s} taichi-pile {np.array2string(row['taichi-pile'], precision=6)}")
        print(f"{'':26s} LAMMPS      {np.array2string(row['LAMMPS'], precision=6)}")
        print(f"{'':26s} relative difference {row['relative difference']:.2e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
