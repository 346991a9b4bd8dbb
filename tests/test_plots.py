"""Matplotlib figures of the pile and its force network (Agg only, no window)."""

import imageio.v3 as iio
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection, LineCollection

from taichi_pile.viz.figures import PlotError, plot_force_network, plot_pile, save_figure

from test_render import make_contacts, make_snapshot


def pile():
    pos = [(-0.05, 0.05), (0.05, 0.05), (0.0, 0.136)]
    c = make_contacts([(0, 1), (2, 0), (2, 1), (0, -1), (1, -1)], [0.0, 1.0, 2.0, 3.0, 4.0])
    return make_snapshot(pos, [0.05, 0.05, 0.05], contacts=c)


def test_plot_pile_discs_in_metres(tmp_path):
    snap = pile()
    ax = plot_pile(snap)
    assert isinstance(ax.figure.canvas, FigureCanvasAgg)
    discs = [c for c in ax.collections if isinstance(c, EllipseCollection)]
    assert len(discs) == 1 and len(discs[0].get_offsets()) == 3
    assert list(discs[0].get_array()) == [1, 2, 3]  # drop order, colour bar from 1
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    assert x0 < -0.1 and x1 > 0.1 and y0 < 0.0 and y1 > 0.186
    assert "(m)" in ax.get_xlabel() and "(m)" in ax.get_ylabel()
    out = save_figure(ax.figure, tmp_path / "pile.png", dpi=50)
    img = iio.imread(out)
    w, h = ax.figure.get_size_inches() * 50
    assert img.shape[:2] == (round(h), round(w))
    assert [p.name for p in tmp_path.iterdir()] == ["pile.png"]


def test_force_network_width_proportional_to_force(tmp_path):
    ax = plot_force_network(pile(), max_linewidth=4.0)
    lines = [c for c in ax.collections if isinstance(c, LineCollection)][0]
    segs = lines.get_segments()
    assert len(segs) == 4  # the zero-force contact is not drawn
    assert np.allclose(lines.get_linewidths(), [1.0, 2.0, 3.0, 4.0])
    assert np.allclose(segs[2], [(-0.05, 0.05), (-0.05, 0.0)])  # to the floor, straight down
    save_figure(ax, tmp_path / "net.pdf")
    assert (tmp_path / "net.pdf").read_bytes()[:4] == b"%PDF"


def test_bad_figure_arguments(tmp_path):
    with pytest.raises(ValueError, match="allowed: .png, .pdf, .svg"):
        save_figure(plot_pile(pile()).figure, tmp_path / "pile.gif")
    with pytest.raises(PlotError, match="colour_by"):
        plot_pile(pile(), colour_by="contact_mode")
    assert list(tmp_path.iterdir()) == []
