"""The README's stills: each final pile coloured by drop order, and its force network.

    python examples/readme_stills.py                       # runs/paper_{poly,mono}disperse -> docs/
    python examples/readme_stills.py --width 900 --runs runs/paper_polydisperse --out docs

The camera frames each final pile alone (View.for_pile, as `taichi-pile still` does by
default), with the movie's colour and force scales (drop order 1 .. n; line width proportional
to F_n, full width at the largest normal force of the final state).
Writes docs/pile_<name>.png and docs/force_network_<name>.png, <name> = the run directory's
name without "paper_".
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import taichi_pile as tp
from taichi_pile.viz.movie import write_png
from taichi_pile.viz.camera import View
from taichi_pile.viz.render import render


def shrink_png(path: Path) -> None:
    """Re-save a PNG with an adaptive 256-colour palette (a third of the size for the
    repository; octree keeps the colour bar's gradient)."""
    try:
        from PIL import Image
    except ImportError:
        return
    Image.open(path).convert("RGB").quantize(colors=256, method=Image.Quantize.FASTOCTREE,
                                             dither=Image.Dither.NONE).save(path, optimize=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", nargs="+", default=["runs/paper_polydisperse", "runs/paper_monodisperse"])
    ap.add_argument("--out", default="docs")
    ap.add_argument("--width", type=int, default=900)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for rd in args.runs:
        run = tp.load_run(rd)
        name = Path(rd).name.removeprefix("paper_")
        view = View.for_pile(run, args.width)
        prev = run.snapshots[-1] if len(run.snapshots) else run.final
        img = render(run.final, view=view, colour_by="order", previous=prev)
        write_png(np.asarray(img), out / f"pile_{name}.png")
        img = render(run.final, view=view, colour_by="order", force_network=True, previous=prev)
        write_png(np.asarray(img), out / f"force_network_{name}.png")
        for f in (out / f"pile_{name}.png", out / f"force_network_{name}.png"):
            shrink_png(f)
        print(f"{rd}: {out / f'pile_{name}.png'}, {out / f'force_network_{name}.png'} "
              f"({view.camera.width} x {view.camera.height})")


if __name__ == "__main__":
    main()
