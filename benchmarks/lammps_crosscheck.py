"""Cross-check of the Coulomb-spring law (material.tangential = "coulomb-spring") against LAMMPS
`pair_style gran/hooke/history` and `fix wall/gran hooke/history`, contact by contact.

    python benchmarks/lammps_crosscheck.py [--lmp /usr/bin/lmp]

The cases, the same in both codes (2D, no rotation: LAMMPS `fix nve` leaves omega at zero):
- "oblique": two equal discs collide off-centre in zero gravity (normal 2 m/s, tangential 0.5
  m/s, e = 0.5, mu = 0.5): the spring starts at the cap and ends stuck; the velocities after
  separation are compared;
- "oblique45", "oblique60": the same collision at 45 and 60 degrees from the line of centres
  (2.1 m/s, e = 0.5, mu = 0.3) with an unclipped normal force (clip_normal = false; LAMMPS
  without limit_damping), whose attractive tail both codes keep capping the friction with:
  mu |F_n|;
- "slide": a disc at rest on the floor is given v0 = 1 m/s (mu = 0.3) and slides to rest on the
  wall/gran floor; the stopping distance v0^2 / (2 mu g) is compared.

LAMMPS's damping is per unit mass: gamma_n(LAMMPS) = gamma_n / m_eff and gamma_t(LAMMPS) =
gamma_t / m_eff with m_eff = m/2 for a pair of equal discs and m for the floor;
`limit_damping` (pair only: this LAMMPS's wall/gran lacks it) is taichi-pile's clip_normal.
LAMMPS integrates with velocity Verlet, taichi-pile with the 5-value Gear scheme; both converge
to the same contact mechanics. In the collision both are first order in dt (the contact's end
falls between steps): the velocities after it differ by 1.5e-3, 7.6e-4, 3.7e-4 relative at
dt = 1e-5, 5e-6, 2.5e-6 s, hence dt = 5e-6 s for that case. The slide agrees to 3e-5 at 1e-5 s.
"""

from __future__ import annotations

import argparse
import math
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

import taichi_pile as tp
from taichi_pile import laws

LMP = "/usr/bin/lmp"
M, R, K, G = 0.05, 0.0125, 1e5, 9.81

CASES = {
    "oblique": dict(mu=0.5, restitution=0.5, dt=5e-6, steps=2000, gravity=0.0,
                    discs=[((-2 * R - 1e-4, 0.5), (2.0, 0.5)), ((0.0, 0.5), (0.0, 0.0))]),
    # unclipped (clip_normal = false, no limit_damping): the normal force turns attractive at the
    # end of the contact, and both codes keep the friction at mu |F_n| through that tail
    "oblique45": dict(mu=0.3, restitution=0.5, dt=1.25e-6, steps=8000, gravity=0.0, clip=False,
                      discs=[((-2 * R - 1e-4, 0.5), (1.5, 1.5)), ((0.0, 0.5), (0.0, 0.0))]),
    "oblique60": dict(mu=0.3, restitution=0.5, dt=1.25e-6, steps=8000, gravity=0.0, clip=False,
                      discs=[((-2 * R - 1e-4, 0.5), (1.0, math.sqrt(3.0))), ((0.0, 0.5), (0.0, 0.0))]),
    "slide": dict(mu=0.3, restitution=0.5, dt=1e-5, steps=50000, gravity=G,
                  discs=[((0.0, R - M * G / K), (1.0, 0.0))]),
}


def material(case: dict) -> tp.Config:
    """taichi-pile's configuration of a case: the Coulomb spring with the paper's gamma_t."""
    gamma_t = laws.paper_tangential_damping(M, K)
    mat = dict(tangential="coulomb-spring", k_n=K, k_t=K, restitution=case["restitution"],
               mu_s=case["mu"], mu_d=case["mu"], gamma_t=gamma_t, clip_normal=case.get("clip", True))
    return tp.Config().replace(material=mat, gravity=(0.0, -case["gravity"]), dt=case["dt"],
                               numerics=dict(kernel_mode="serial"))


def lammps_coefficients(cfg: tp.Config, m_eff: float) -> str:
    """'k_n k_t gamma_n gamma_t mu 1' of LAMMPS's hooke/history for contacts of reduced mass m_eff."""
    mat = cfg.material
    gamma_n = laws.normal_damping(mat.zeta, m_eff, mat.k_n)
    return f"{mat.k_n!r} {mat.k_t!r} {gamma_n / m_eff!r} {mat.gamma_t / m_eff!r} {mat.mu_s!r} 1"


def lammps_input(case: dict, cfg: tp.Config, dump: str) -> str:
    lines = ["units si", "dimension 2", "atom_style sphere", "atom_modify map array", "boundary p f p",
             "comm_modify vel yes", "region box block -2 2 -0.1 2 -0.01 0.01", "create_box 1 box"]
    for k, ((x, y), (vx, vy)) in enumerate(case["discs"], start=1):
        lines += [f"create_atoms 1 single {x!r} {y!r} 0.0", f"set atom {k} diameter {2 * R!r}",
                  f"set atom {k} mass {M!r}", f"set atom {k} vx {vx!r} vy {vy!r}"]
    limit = " limit_damping" if cfg.material.clip_normal else ""
    lines += [f"pair_style gran/hooke/history {lammps_coefficients(cfg, M / 2)}{limit}",
              "pair_coeff * *", "neighbor 0.002 bin", "neigh_modify delay 0 every 1 check yes",
              f"timestep {case['dt']!r}", "fix integrate all nve",
              f"fix floor all wall/gran hooke/history {lammps_coefficients(cfg, M)} yplane 0.0 NULL"]
    if case["gravity"]:
        lines.append(f"fix gravity all gravity {case['gravity']!r} vector 0 -1 0")
    lines += ["fix planar all enforce2d", "thermo 0", f"run {case['steps']}",
              f"write_dump all custom {dump} id x y vx vy modify sort id format float %.17g"]
    return "\n".join(lines) + "\n"


def read_dump(path: Path) -> np.ndarray:
    """The atoms of a LAMMPS dump as rows of its columns (here id, x, y, vx, vy, and with
    rotation omega), in the dump's order (`modify sort id`)."""
    lines = path.read_text().splitlines()
    start = lines.index(next(line for line in lines if line.startswith("ITEM: ATOMS"))) + 1
    return np.array([[float(v) for v in line.split()] for line in lines[start:]])


def run_lammps(name: str, lmp: str = LMP) -> np.ndarray:
    """Final (x, y, vx, vy) per disc of a case, from LAMMPS."""
    case = CASES[name]
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "in.case").write_text(lammps_input(case, material(case), "final.dump"))
        subprocess.run([lmp, "-in", "in.case", "-log", "none", "-screen", "none"], cwd=tmp, check=True,
                       timeout=120)
        return read_dump(tmp / "final.dump")[:, 1:5]


def run_taichi_pile(name: str, sim: tp.Simulation | None = None) -> np.ndarray:
    """Final (x, y, vx, vy) per disc of a case, from taichi-pile (sim: an empty Simulation of
    material(case), or None to build one)."""
    case = CASES[name]
    sim = sim or tp.Simulation(material(case), capacity=8)
    for pos, vel in case["discs"]:
        sim.add_disc(pos, R, velocity=vel)
    sim.advance(case["steps"])
    s = sim.snapshot()
    return np.hstack([s.position, s.velocity])


def compare(name: str, ours: np.ndarray, theirs: np.ndarray) -> dict:
    """The quantity each case is about, in both codes, and its relative difference."""
    if name.startswith("oblique"):  # the velocities after the collision
        a, b = ours[:, 2:4].ravel(), theirs[:, 2:4].ravel()
    else:  # the stopping distance
        a, b = ours[:, 0], theirs[:, 0]
    rel = float(np.max(np.abs(a - b) / np.abs(b)))
    return {"case": name, "taichi-pile": a, "LAMMPS": b, "relative difference": rel}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lmp", default=shutil.which("lmp") or LMP)
    args = ap.parse_args(argv)
    tp.init(arch="cpu", precision="f64")
    for name in CASES:
        row = compare(name, run_taichi_pile(name), run_lammps(name, args.lmp))
        print(f"{name:8s} taichi-pile {np.array2string(row['taichi-pile'], precision=7)}")
        print(f"{'':8s} LAMMPS      {np.array2string(row['LAMMPS'], precision=7)}")
        print(f"{'':8s} relative difference {row['relative difference']:.2e}")
    analytic = 1.0 / (2 * CASES["slide"]["mu"] * G)
    print(f"slide analytic v0^2 / (2 mu g) = {analytic:.6f} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
