"""Matplotlib figures for papers: the final pile (the paper's Figure 3, coloured by drop order)
and its force network (Figure 5), axes in metres.

Figures are plain `matplotlib.figure.Figure` objects on the Agg canvas: pyplot is never
imported, no window opens and no global backend is changed.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..io.atomic import publish, temporary_next_to
from ..io.snapshot import Snapshot

FIGURE_FORMATS = (".png", ".pdf", ".svg")


class PlotError(ValueError):
    """A figure cannot be made or written; the message names the argument or file."""


def new_axes(figsize=(8.0, 4.0)):
    """A fresh Axes on its own Agg figure (no pyplot, no window)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig.add_subplot()


def _frame(ax, snap: Snapshot, margin: float = 0.05) -> None:
    """Equal axes in metres around the discs, the floor drawn at y = 0."""
    if snap.n_discs:
        lo = (snap.position - snap.radius[:, None]).min(axis=0)
        hi = (snap.position + snap.radius[:, None]).max(axis=0)
    else:
        lo, hi = np.array([-0.5, 0.0]), np.array([0.5, 0.5])
    pad = margin * max(hi[0] - lo[0], hi[1] - lo[1], 1e-3)
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(min(lo[1], 0.0) - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.axhspan(min(lo[1], 0.0) - 2 * pad, 0.0, color="0.75", zorder=0, lw=0)
    ax.axhline(0.0, color="0.3", lw=1.0, zorder=1)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def _discs(ax, snap: Snapshot, **kw):
    from matplotlib.collections import EllipseCollection

    d = 2 * np.asarray(snap.radius, dtype=float)
    coll = EllipseCollection(d, d, np.zeros_like(d), units="xy", offsets=np.asarray(snap.position),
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
    i, j, f = np.asarray(c.i)[keep], np.asarray(c.j)[keep], fn[keep]
    a = snap.position[i] if len(i) else np.zeros((0, 2))
    b = np.where((j >= 0)[:, None], snap.position[np.maximum(j, 0)] if len(j) else a,
                 np.stack([a[:, 0], np.zeros(len(a))], axis=1))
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
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path
