"""Matplotlib figures: the final pile (the paper's Figure 3, coloured by drop order) and its
force network (Figure 5), axes in metres; the analysis figures (the angle fit, the rose diagram
of contact normals, the normal-force distribution, the event timeline; `write_figures`) and a
sweep's angle of repose against the swept value (Figure 4).

Figures are plain `matplotlib.figure.Figure` objects on the Agg canvas: pyplot is never
imported, no window opens and no global backend is changed. Files are written atomically
(`save_figure`), like every file of a run directory.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..analysis import EVENT_KINDS, ReposeFit, aggregate, fit_angle_of_repose
from ..io.atomic import publish, temporary_next_to, write_failure
from ..io.snapshot import Snapshot
from .colours import event_colour, matplotlib_colour

FIGURE_FORMATS = (".png", ".pdf", ".svg")


class PlotError(ValueError):
    """A figure cannot be made or written; the message names the argument or file."""


def new_axes(figsize=(8.0, 4.0), projection: str | None = None):
    """A fresh Axes on its own Agg figure (no pyplot, no window)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig.add_subplot(projection=projection)


def _frame(ax, snap: Snapshot, margin: float = 0.05) -> None:
    """Equal axes in metres around the discs and walls, the floor drawn at y = 0 (when the
    snapshot has it), the walls present (wall_active) as dark lines over the discs."""
    from matplotlib.collections import LineCollection

    from .camera import wall_box

    box = wall_box([snap])
    if snap.n_discs:
        lo = (snap.position - snap.radius[:, None]).min(axis=0)
        hi = (snap.position + snap.radius[:, None]).max(axis=0)
        if box is not None:
            lo, hi = np.minimum(lo, box[0]), np.maximum(hi, box[1])
    else:
        lo, hi = box if box is not None else (np.array([-0.5, 0.0]), np.array([0.5, 0.5]))
    pad = margin * max(hi[0] - lo[0], hi[1] - lo[1], 1e-3)
    bottom = min(lo[1], 0.0) if snap.floor else lo[1]
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(bottom - pad, hi[1] + pad)
    ax.set_aspect("equal")
    if snap.floor:
        ax.axhspan(bottom - 2 * pad, 0.0, color="0.75", zorder=0, lw=0)
        ax.axhline(0.0, color="0.3", lw=1.0, zorder=1)
    if box is not None:
        walls = snap.walls[snap.wall_active].reshape(-1, 2, 2)
        ax.add_collection(LineCollection(walls, colors="0.2", linewidths=1.5, capstyle="round", zorder=4))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _discs(ax, snap: Snapshot, mask=None, **kw):
    from matplotlib.collections import EllipseCollection

    keep = slice(None) if mask is None else mask
    d = 2 * np.asarray(snap.radius, dtype=float)[keep]
    coll = EllipseCollection(d, d, np.zeros_like(d), units="xy", offsets=np.asarray(snap.position)[keep],
                             offset_transform=ax.transData, **kw)
    ax.add_collection(coll)
    return coll


def plot_pile(snap: Snapshot, ax=None, colour_by: str = "order", cmap: str = "viridis",
              colorbar: bool = True, n_order: int | None = None, title: str | None = None):
    """The pile as discs, coloured by drop order (dark first) or by "size", "speed" or "fixed".

    n_order: discs in the whole run (default: this snapshot's), so piles compare. Returns
    the Axes; ax.figure is the Figure to give to save_figure.
    """
    allowed = ("order", "size", "speed", "fixed")
    if colour_by not in allowed:
        raise PlotError(f"colour_by: must be one of {', '.join(map(repr, allowed))}; got {colour_by!r}")
    ax = new_axes() if ax is None else ax
    _frame(ax, snap)
    if colour_by == "fixed":
        coll = _discs(ax, snap, facecolors="#4a7bb7", edgecolors="0.15", linewidths=0.3)
    else:
        if colour_by == "order":
            values, label = np.asarray(snap.order) + 1, "drop order"
            vmin, vmax = 1, max(n_order or snap.n_discs, 1)
        elif colour_by == "size":
            values, label = 2000 * np.asarray(snap.radius), "diameter (mm)"
            vmin, vmax = (values.min(), values.max()) if len(values) else (0, 1)
        else:
            values, label = np.linalg.norm(snap.velocity, axis=1), "speed (m/s)"
            vmin, vmax = 0.0, max(float(values.max()) if len(values) else 0.0, 1e-12)
        coll = _discs(ax, snap, cmap=cmap, edgecolors="0.15", linewidths=0.3)
        coll.set_array(values)
        coll.set_clim(vmin, vmax)
        if colorbar:
            ax.figure.colorbar(coll, ax=ax, label=label, shrink=0.8)
    frozen = np.asarray(snap.frozen, bool)
    if frozen.any():  # glued discs: grey, over their colour
        _discs(ax, snap, mask=frozen, facecolors="0.38", edgecolors="0.15", linewidths=0.3)
    if title:
        ax.set_title(title)
    return ax


def plot_force_network(snap: Snapshot, ax=None, force_scale: float | None = None,
                       max_linewidth: float = 3.0, discs: bool = True, colour: bool = False,
                       cmap: str = "inferno_r", title: str | None = None):
    """Force chains: a line between the centres of touching discs and from a disc straight down
    to the floor, line width proportional to the normal force (max_linewidth points at
    force_scale, default the largest force), over faded discs when discs=True. Returns the Axes.
    """
    from matplotlib.collections import LineCollection

    from .camera import contact_ends, drawn_contacts

    ax = new_axes() if ax is None else ax
    _frame(ax, snap)
    if discs and snap.n_discs:
        _discs(ax, snap, facecolors="0.88", edgecolors="0.7", linewidths=0.3)
    c = snap.contacts
    fn = np.maximum(np.asarray(c.normal_force, dtype=float), 0.0)
    keep = fn > 0
    if force_scale is None:
        force_scale = float(fn.max()) if keep.any() else 1.0
    if not force_scale > 0:
        raise PlotError(f"force_scale: must be a positive force (N); got {force_scale!r}")
    keep &= drawn_contacts(snap, np.asarray(c.j))
    i, j, f = np.asarray(c.i)[keep], np.asarray(c.j)[keep], fn[keep]
    a = snap.position[i] if len(i) else np.zeros((0, 2))
    b = contact_ends(snap, i, j)
    widths = max_linewidth * np.minimum(f / force_scale, 1.0)
    kw = {"cmap": cmap, "array": f} if colour else {"colors": "0.05"}
    lines = LineCollection(np.stack([a, b], axis=1), linewidths=widths, capstyle="round", zorder=3, **kw)
    ax.add_collection(lines)
    if colour:
        lines.set_clim(0.0, force_scale)
        ax.figure.colorbar(lines, ax=ax, label="normal force (N)", shrink=0.8)
    ax.text(0.99, 0.98, f"line width {max_linewidth:g} pt = {force_scale:.3g} N", transform=ax.transAxes,
            ha="right", va="top", fontsize=8)
    if title:
        ax.set_title(title)
    return ax


def save_figure(fig, path, dpi: int = 200) -> Path:
    """Save a Figure (or the figure of an Axes) as .png, .pdf or .svg, atomically; returns path."""
    fig = getattr(fig, "figure", fig) if not hasattr(fig, "savefig") else fig
    path = Path(path)
    ext = path.suffix.lower()
    if ext not in FIGURE_FORMATS:
        raise PlotError(f"path: {str(path)!r} has an unsupported extension {ext or '(none)'}; "
                        f"allowed: {', '.join(FIGURE_FORMATS)}")
    tmp = temporary_next_to(path, PlotError)
    try:
        fig.savefig(tmp, dpi=dpi, format=ext[1:])
        publish(tmp, path)
    except OSError as exc:  # a full disk...: the figure's file named, nothing partial left
        raise PlotError(write_failure(path, exc)) from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


# ---- the analysis figures ----------------------------------------------------------------------


def write_figures(snap: Snapshot, results: dict[str, Any], out: str | Path) -> list[Path]:
    """The analysis figures of one run as PNG files in `out`: analysis_rose.png,
    analysis_forces.png, analysis_angle.png and, when `results` (analyze_run's) has events,
    analysis_events.png and analysis_event_sizes.png."""
    out = Path(out)
    final = results.get("final", results)
    ax = new_axes((5, 5), projection="polar")
    plot_rose(final["orientation"], ax)
    files = [save_figure(ax, out / "analysis_rose.png", dpi=120)]
    ax = new_axes((5, 4))
    plot_force_distribution(final["normal_force"], ax)
    files.append(save_figure(ax, out / "analysis_forces.png", dpi=120))
    ax = new_axes((9, 4.5))
    plot_angle_fit(snap, ax)
    files.append(save_figure(ax, out / "analysis_angle.png", dpi=120))
    if "events" in results:
        ax = new_axes((9, 3.5))
        plot_event_timeline(results["events"]["list"], ax)
        files.append(save_figure(ax, out / "analysis_events.png", dpi=120))
        ax = new_axes((6, 4))
        plot_event_sizes(results["events"]["list"], ax)
        files.append(save_figure(ax, out / "analysis_event_sizes.png", dpi=120))
    return files


def plot_rose(orientation: dict[str, Any], ax, label: str | None = None, color: str = "C0") -> None:
    """Rose diagram of contact normals on a polar axis (the [0, 180) bins mirrored)."""
    c = np.radians(np.asarray(orientation["bin_centres"], dtype=float))
    f = np.asarray(orientation["fraction"], dtype=float)
    if len(c) == 0:
        return
    width = c[1] - c[0] if len(c) > 1 else np.pi
    ax.bar(np.concatenate([c, c + np.pi]), np.concatenate([f, f]), width=width, bottom=0.0,
           color=color, alpha=0.7, edgecolor="k", linewidth=0.3, label=label)
    ax.set_title(f"contact orientations (n = {orientation['n']})")


def plot_force_distribution(nf: dict[str, Any], ax, label: str | None = None) -> None:
    """P(f), f = F_n / <F_n>, on a log axis against the exponential exp(-f)."""
    e = np.asarray(nf.get("edges") or [], dtype=float)
    d = np.asarray(nf.get("density") or [], dtype=float)
    if len(e) < 2:
        return
    xc = 0.5 * (e[1:] + e[:-1])
    ok = d > 0
    ax.semilogy(xc[ok], d[ok], "o-", ms=3, label=label or f"n = {nf['n']}")
    ax.semilogy(xc, np.exp(-xc), "k--", lw=0.8, label="exp(-f)")
    ax.set_xlabel("f = F_n / <F_n>")
    ax.set_ylabel("P(f)")
    ax.legend()


def plot_angle_fit(snap: Snapshot, ax, title: str | None = None) -> ReposeFit:
    """The pile (discs of the pile grey, surface discs dark, apart discs light) with the two
    fitted flanks and their angles."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    fit = fit_angle_of_repose(snap)
    s = fit.surface
    colours = np.where(s.pile, "0.7", "0.92").astype(object)
    colours[s.discs] = "0.35"
    circles = [Circle((float(p[0]), float(p[1])), float(r)) for p, r in zip(snap.position, snap.radius)]
    ax.add_collection(PatchCollection(circles, facecolors=list(colours), edgecolors="none"))
    for f, col in ((fit.left, "C3"), (fit.right, "C0")):
        if math.isnan(f.angle):
            continue
        ax.plot(f.points[:, 0], f.points[:, 1], ".", color=col, ms=4)
        xa, xb = f.x_range
        cx, cy = f.centre
        dx, dy = f.direction
        ts = np.array([(xa - cx) / dx, (xb - cx) / dx])
        ax.plot(cx + ts * dx, cy + ts * dy, "-", color=col, lw=1.5,
                label=f"{f.side}: {f.angle:.1f} +- {f.error:.1f} deg")
    ax.axhline(0.0, color="k", lw=0.8)
    if len(snap.radius):
        pad = float(snap.radius.max())
        pile = s.pile if s.pile.any() else np.ones(snap.n_discs, dtype=bool)
        ax.set_xlim(float((snap.position[pile, 0]).min()) - 3 * pad, float((snap.position[pile, 0]).max()) + 3 * pad)
        ax.set_ylim(-pad, max(fit.height, pad) * 1.15 + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if ax.get_legend_handles_labels()[0]:  # no flank could be fitted on a tiny pile
        ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title or "angle of repose")
    return fit


def plot_event_timeline(events: list[dict[str, Any]], ax) -> None:
    """The events (analyze_run's list) against time, one line a kind, marker area ~ size; each
    kind in its colour of viz/colours.py, the movie's (its timeline strip and lit discs)."""
    for k, kind in enumerate(EVENT_KINDS):
        ev = [e for e in events if e["kind"] == kind]
        if not ev:
            continue
        t = [0.5 * (e["t_start"] + e["t_end"]) for e in ev]
        sz = [e["size"] for e in ev]
        ax.scatter(t, [k] * len(t), s=8 + 6 * np.asarray(sz, dtype=float), alpha=0.5, label=f"{kind} ({len(ev)})",
                   color=matplotlib_colour(event_colour(kind)))
    ax.set_yticks(range(len(EVENT_KINDS)))
    ax.set_yticklabels([k.replace("_", " ") for k in EVENT_KINDS])
    ax.set_xlabel("time (s)")
    ax.set_title("events (marker area ~ size)")


def plot_event_sizes(events: list[dict[str, Any]], ax) -> None:
    """How many events of each kind had each size (discs), on log-log axes, each kind in its
    colour of viz/colours.py (the movie's)."""
    for kind in EVENT_KINDS:
        sizes = np.array([e["size"] for e in events if e["kind"] == kind], dtype=int)
        if len(sizes) == 0:
            continue
        values, counts = np.unique(sizes, return_counts=True)
        ax.loglog(values, counts, "o-", ms=4, lw=0.8, label=f"{kind.replace('_', ' ')} ({len(sizes)})",
                  color=matplotlib_colour(event_colour(kind)))
    ax.set_xlabel("event size (discs moved)")
    ax.set_ylabel("number of events")
    ax.set_title("event sizes")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)


# the panels of the time-series figure: (columns on one axis, y label)
TIMESERIES_PANELS = (
    (("kinetic_energy", "potential_energy"), "energy (J)"),
    (("height", "width"), "length (m)"),
    (("angle_left", "angle_right"), "angle of repose (deg)"),
    (("packing",), "packing fraction (core)"),
    (("coordination",), "mean coordination (pile)"),
    (("n_discs", "contacts"), "discs, contacts"),
    (("static_fraction",), "static fraction (disc-disc)"),
    (("max_overlap_ratio",), "largest overlap / smaller radius"),
    (("events",), "events so far"),
)


def plot_timeseries(ts: np.ndarray, path: str | Path, dpi: int = 110) -> Path:
    """The run's time series (Run.timeseries) as a grid of panels against time, each with its
    quantity and unit on the y axis; the energies on a log axis. Returns the file written."""
    return save_figure(timeseries_figure(ts), path, dpi=dpi)


def timeseries_figure(ts: np.ndarray):
    """The Figure of plot_timeseries."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from ..analysis.timeseries import COLUMNS

    LABELS = {name: label for name, _, label in COLUMNS}  # noqa: N806 - a table
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11, 8.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 3, sharex=True)
    t = ts["time"] if len(ts) else np.zeros(0)
    for ax, (names, ylabel) in zip(axes.flat, TIMESERIES_PANELS):
        for name in names:
            y = np.asarray(ts[name], dtype=float)
            ax.plot(t, y, lw=1.0, label=LABELS[name])
        if names[0] == "kinetic_energy" and len(t) and np.any(np.asarray(ts["kinetic_energy"]) > 0):
            ax.set_yscale("log")
        ax.set_ylabel(ylabel)
        if len(names) > 1:
            ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle("how the pile evolved (a point a frame)")
    return fig


# ---- sweeps ----------------------------------------------------------------------------------


def plot_angle_vs(rows: list[dict[str, Any]], x: str, keys: list[str], path: Path, title: str | None = None,
                  together: Sequence[str] = ()) -> Path:
    """Figure 4 of a sweep's result rows (results.csv): angle of repose (mean of both flanks,
    over seeds; error bars one standard deviation) against the swept value x, one line per
    combination of the other keys, written to `path`. together: keys that change with x
    (zipped with it in the sweep file); they are not other series but named in the axis label."""
    together = [k for k in together if k != x]
    others = [k for k in keys if k != x and k not in together]
    ax = new_axes((6, 4.5))
    for key, pts in aggregate(rows, x, others).items():
        xs = [float(p[0]) for p in pts]
        label = ", ".join(f"{k} = {v}" for k, v in zip(others, key)) or None
        ax.errorbar(xs, [p[1] for p in pts], yerr=[p[2] for p in pts], marker="o", capsize=3, label=label)
    if together:
        pairs = {}
        for r in rows:
            pairs.setdefault(r.get(x), tuple(r.get(k) for k in together))
        ticks = sorted(pairs, key=float)
        ax.set_xticks([float(t) for t in ticks])
        ax.set_xticklabels([f"{t}\n" + "\n".join(f"{v}" for v in pairs[t]) for t in ticks], fontsize=8)
        ax.set_xlabel(f"{x} (below: {', '.join(together)})")
    else:
        ax.set_xlabel(x)
    ax.set_ylabel("angle of repose (deg)")
    ax.set_title(title or "angle of repose (mean of both flanks, +- 1 std over seeds)")
    if others:
        ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return save_figure(ax, path, dpi=120)
