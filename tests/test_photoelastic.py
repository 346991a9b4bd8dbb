"""colour_by "stress" and "photoelastic" (viz/colours.py): the fringes of a row of discs under
uniform diagonal stresses of growing size, rendered, against sin^2(pi (sigma_1 - sigma_2) / f)."""

import math

import numpy as np
import pytest

import taichi_pile as tp
from taichi_pile.io.snapshot import Contacts, Snapshot
from taichi_pile.viz import colours
from taichi_pile.viz.camera import View

R = 0.01
K = 12  # pairs, pressed with forces F_k = k dF, k = 1 .. K


def _pressed_row(df=0.5):
    """K pairs of discs side by side along x, pair k pressed together with F_k = k df between two
    vertical walls: each disc's stress is uniform and diagonal, sigma = diag(2 F_k / (pi R), 0)."""
    pos, walls, ii, jj, fn = [], [], [], [], []
    for k in range(K):
        cx = 5 * R * k
        pos += [(cx - R, 0.5), (cx + R, 0.5)]
        walls += [(cx - 2 * R, 0.4, cx - 2 * R, 0.6), (cx + 2 * R, 0.6, cx + 2 * R, 0.4)]
        # disc 2k+1 on disc 2k (normal +x), disc 2k on wall 2k, disc 2k+1 on wall 2k+1
        ii += [2 * k + 1, 2 * k, 2 * k + 1]
        jj += [2 * k, -2 - 2 * k, -3 - 2 * k]
        fn += [(k + 1) * df] * 3
    m, n = len(ii), len(pos)
    c = Contacts(np.array(ii, np.int32), np.array(jj, np.int32), np.array(fn), np.zeros(m), np.zeros(m),
                 np.ones(m, bool), np.zeros(m))
    z = np.zeros((n, 2))
    return Snapshot(time=0.0, position=np.array(pos), velocity=z, angle=np.zeros(n), omega=np.zeros(n),
                    radius=np.full(n, R), mass=np.full(n, 0.05), order=np.arange(n), force=z.copy(), contacts=c,
                    walls=np.array(walls), wall_active=np.ones(len(walls), bool), floor=False)


def test_uniform_diagonal_stress_renders_fringes_at_the_formulas_spacing():
    """The view's fringe constant is f = 2 F_max / (pi R) / FRINGE_ORDERS, so pair k shows
    (sigma_1 - sigma_2) / f = FRINGE_ORDERS k / K orders: the centre pixel of each disc is
    sin^2(pi 1.5 k / 12) of the light within 2 levels of 255; bright fringes (orders 1/2, 3/2)
    at k = 4 and 12, dark ones (orders 0, 1) at k = 0 and 8: one fringe every K / 1.5 = 8
    pairs, i.e. every f of sigma_1 - sigma_2."""
    snap = _pressed_row()
    view = View.for_snapshots(snap, width=1200, height=200)
    p_top, fringe = colours.stress_scales(view)
    assert fringe == pytest.approx(2 * (K * 0.5) / (math.pi * R) / colours.FRINGE_ORDERS, rel=1e-8)
    img = tp.render(snap, view=view, colour_by="photoelastic", overlays=False)
    px, py = view.camera.to_pixels(snap.position)
    centre = img[np.round(py).astype(int), np.round(px).astype(int)].astype(float)
    k = np.repeat(np.arange(1, K + 1), 2)
    expected = np.sin(np.pi * colours.FRINGE_ORDERS * k / K)[:, None] ** 2 * np.asarray(colours.PHOTOELASTIC_LIGHT)
    assert np.abs(centre - expected).max() <= 2.0
    grey = centre[::2, 0] / colours.PHOTOELASTIC_LIGHT[0]
    assert np.argmax(grey[:6]) + 1 == 4 and grey[3] > 0.99  # order 1/2 at k = 4
    assert np.argmin(grey) + 1 == 8 and grey[7] < 0.01  # order 1 at k = 8
    assert grey[11] > 0.99  # order 3/2 at k = 12


def test_stress_colours_grow_with_the_pressure():
    """colour_by="stress": pair k's pressure p = F_k / (pi R) over the top p = F_max / (pi R)
    is k / K: its colour is the map at k / K, exactly."""
    snap = _pressed_row()
    view = View.for_snapshots(snap, width=600, height=100)
    fills = colours.disc_colours(snap, "stress", view)
    k = np.repeat(np.arange(1, K + 1), 2)
    assert np.array_equal(fills, colours.map_to_lut(k / K, colours.STRESS_LUT))
    assert colours.colour_bar("stress", view).high == f"{K * 0.5 / (math.pi * R):.3g}"
