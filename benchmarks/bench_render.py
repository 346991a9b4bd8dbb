"""Renderer throughput: frames per second at 1280x720 with 600 discs (a synthetic pile framed
with the paper's drop point at 3 m), with and without the force network, for rendering alone
and for rendering + H.264 encoding of a run read from disk.

    python benchmarks/bench_render.py [--frames 120] [--arch cpu]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import taichi_pile as tp  # noqa: E402
from taichi_pile.io.rundir import RunWriter  # noqa: E402
from taichi_pile.io.snapshot import Contacts, Snapshot  # noqa: E402


def synthetic_pile(n: int = 600, seed: int = 0) -> Snapshot:
    """n discs in a triangular heap on the floor, contacts between neighbours and the floor."""
    rng = np.random.default_rng(seed)
    radius = rng.uniform(0.0075, 0.025, n)
    pos = np.zeros((n, 2))
    k, row = 0, 0
    while k < n:
        for x in np.arange(-1.2 + row * 0.025, 1.2 - row * 0.025, 0.05):
            if k < n:
                pos[k] = (x, 0.025 + 0.045 * row)
                k += 1
        row += 1
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    d[n - 1, :] = d[:, n - 1] = np.inf  # the last disc is the falling one: no contacts
    ii, jj = np.nonzero(np.triu(d < 0.052, 1))
    floor = np.nonzero((pos[:, 1] < 0.03) & (np.arange(n) < n - 1))[0]
    ci = np.concatenate([ii, floor]).astype(np.int32)
    cj = np.concatenate([jj, -np.ones(len(floor), int)]).astype(np.int32)
    m = len(ci)
    fn = rng.uniform(0.5, 5.0, m) * (6.0 - 5.0 * pos[ci, 1] / pos[:, 1].max())
    contacts = Contacts(ci, cj, fn, rng.normal(0, 0.5, m), np.full(m, 1e-4), rng.random(m) > 0.2, np.zeros(m))
    return Snapshot(10.0, pos, np.zeros((n, 2)), np.zeros(n), np.zeros(n), radius, np.full(n, 0.05),
                    np.arange(n), np.zeros((n, 2)), contacts)


def moving_frames(base: Snapshot, count: int, dt: float = 0.05) -> list[Snapshot]:
    """Frames in which the top layer creeps and the last disc falls from the drop point."""
    out = []
    top = base.position[:, 1] > 0.6 * base.position[:, 1].max()
    for f in range(count):
        pos = base.position.copy()
        pos[top, 0] += 0.002 * np.sin(0.3 * f)
        pos[-1] = (0.0, 3.0 - 0.5 * 9.81 * ((f * dt) % 0.7) ** 2)
        vel = np.zeros_like(pos)
        vel[-1, 1] = -9.81 * ((f * dt) % 0.7)
        out.append(Snapshot(f * dt, pos, vel, base.angle, base.omega, base.radius, base.mass, base.order,
                            base.force, base.contacts))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--arch", default="cpu")
    args = ap.parse_args()
    warnings.simplefilter("ignore", tp.StabilityWarning)  # the default Config's dt note
    arch = tp.init(arch=args.arch)
    from taichi_pile.viz.movie import write_movie
    from taichi_pile.viz.camera import View
    from taichi_pile.viz.render import render

    cfg = tp.Config()
    base = synthetic_pile()
    frames = moving_frames(base, args.frames)
    view = View.for_snapshots(base, 1280, 720, config=cfg)
    print(f"arch={arch}  1280x720  {base.n_discs} discs  {len(base.contacts)} contacts  "
          f"{args.frames} frames")
    print(f"{'case':<38}{'frames/s':>10}{'ms/frame':>10}{'1200 frames (s)':>17}")
    rows = []
    buf = np.empty((720, 1280, 3), np.uint8)
    for fn in (False, True):
        render(frames[0], view=view, force_network=fn, out=buf)  # warm-up (compiles once)
        t0 = time.perf_counter()
        for s in frames:
            render(s, view=view, force_network=fn, out=buf)
        rows.append((f"render{' + force network' if fn else ''}", time.perf_counter() - t0))

    with tempfile.TemporaryDirectory() as tmp:
        writer = RunWriter(Path(tmp) / "run", {"config": cfg.to_dict()})
        for s in frames:
            writer.add_frame(s)
        writer.finish(frames[-1], {})
        run = tp.load_run(Path(tmp) / "run")
        t0 = time.perf_counter()
        for s in run.snapshots:
            pass
        rows.append(("read frames from disk (no render)", time.perf_counter() - t0))
        for fn in (False, True):
            t0 = time.perf_counter()
            write_movie(run, Path(tmp) / "m.mp4", fps=30, force_network=fn)
            rows.append((f"read + render{' + force' if fn else ''} + encode .mp4", time.perf_counter() - t0))
    for name, secs in rows:
        fps = args.frames / secs
        print(f"{name:<38}{fps:>10.1f}{1000 / fps:>10.2f}{1200 / fps:>17.1f}")


if __name__ == "__main__":
    main()
