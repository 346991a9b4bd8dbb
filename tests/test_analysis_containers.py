"""Silo discharge, the Beverloo fit and the rotating drum's angle and avalanches, on synthetic
snapshot series with known answers (numpy only)."""

import math

import numpy as np
import pytest

from taichi_pile.analysis.drum import (AngleSeries, analyze_drum, detect_avalanches, drum_statistics,
                                       free_surface_angle, moved_discs)
from taichi_pile.analysis.silo import Orifice, discharge, discharge_rate, fit_beverloo, steady_rate
from taichi_pile.io.snapshot import Snapshot

R = 0.005  # disc radius (m)


def snap(pos, time=0.0, rad=R, mass=0.01, frozen=None):
    pos = np.asarray(pos, dtype=float).reshape(-1, 2)
    n = len(pos)
    z2 = np.zeros((n, 2))
    return Snapshot(time=time, position=pos, velocity=z2.copy(), angle=np.zeros(n), omega=np.zeros(n),
                    radius=np.asarray(rad, dtype=float) * np.ones(n), mass=np.asarray(mass, dtype=float) * np.ones(n),
                    order=np.arange(n), force=z2.copy(), frozen=frozen)


# ---- silo ---------------------------------------------------------------------------------------

Y0 = 0.1  # the silo floor
ORIFICE = Orifice(Y0, -0.02, 0.02)


def silo_series(n_leave=200, per_second=100.0, t0=0.3, dt=0.05, t_end=None, v=0.5):
    """n_leave discs leave through the orifice at per_second, disc i crossing at t0 + i / per_second,
    each falling at speed v near the orifice; 50 stay in the silo; two frozen discs lie below the
    floor; disc 0 bounces back above the floor after crossing and falls again; one disc starts below the floor."""
    t_cross = t0 + np.arange(n_leave) / per_second
    t_end = t_cross[-1] + 0.5 if t_end is None else t_end
    frames = []
    rng = np.random.default_rng(1)
    x_leave = rng.uniform(-0.015, 0.015, n_leave)
    for t in np.arange(0.0, t_end + 1e-9, dt):
        y = Y0 - v * (t - t_cross)
        if t_cross[0] + 0.1 <= t < t_cross[0] + 0.3:
            y[0] = Y0 + 0.01  # bounces back above the floor, then falls through again
        stay = np.stack([np.linspace(-0.05, 0.05, 50), np.full(50, 0.3)], axis=1)
        below = np.array([[-0.1, 0.05], [0.1, 0.05], [0.3, 0.0]])
        pos = np.concatenate([np.stack([x_leave, y], axis=1), stay, below])
        frozen = np.zeros(len(pos), dtype=bool)
        frozen[-3:-1] = True
        frames.append(snap(pos, time=t, frozen=frozen))
    return frames, t_cross


def test_discharge_counts_each_disc_once_at_its_crossing():
    frames, t_cross = silo_series()
    d = discharge(frames, ORIFICE)
    assert len(d.discs) == 200 and sorted(d.discs.tolist()) == list(range(200))
    assert d.total_mass == pytest.approx(200 * 0.01, rel=1e-12)
    assert d.initial_mass == pytest.approx(250 * 0.01, rel=1e-12)  # 200 leaving + 50 staying
    assert d.fraction == pytest.approx(0.8, rel=1e-12)
    assert d.outside == 0
    # linear interpolation in y between frames recovers the crossing times of discs falling at constant speed
    assert np.allclose(d.crossing_times, t_cross, atol=1e-9)
    # at the frame times: the discs crossed by then
    expect = 0.01 * np.searchsorted(t_cross, d.times, side="right")
    assert np.allclose(d.mass, expect, atol=1e-12)
    assert d.mean_diameter == pytest.approx(2 * R)


def test_steady_rate_of_a_constant_discharge():
    frames, _ = silo_series(n_leave=300, per_second=80.0)
    d = discharge(frames, ORIFICE)
    st = steady_rate(d)
    assert st.rate == pytest.approx(0.8, rel=0.01)  # 80 discs/s of 0.01 kg
    assert st.error < 0.01 * 0.8
    assert st.n_points == pytest.approx(0.6 * 300, abs=2)
    assert 0.3 + 0.2 * 300 / 80 - 0.02 < st.t_start < 0.3 + 0.2 * 300 / 80 + 0.02
    rate = discharge_rate(d, bin_width=0.5)
    inside = (rate.edges[:-1] >= 0.3) & (rate.edges[1:] <= 0.3 + 299 / 80)
    assert inside.sum() >= 5
    assert np.allclose(rate.rate[inside], 0.8, rtol=0.03)
    assert np.all(rate.rate[rate.edges[1:] <= 0.3] == 0)
    assert float(np.sum(rate.rate * 0.5)) == pytest.approx(d.total_mass, rel=1e-12)


def test_steady_rate_leaves_out_the_start_and_the_emptying():
    """A rate that starts slowly and tails off: the 20-80 % window sees only the steady middle."""
    per = np.concatenate([np.full(20, 0.05), np.full(160, 0.01), np.full(20, 0.05)])  # s between crossings
    t_cross = 0.2 + np.cumsum(per)
    frames = []
    for t in np.arange(0.0, t_cross[-1] + 0.3, 0.02):
        frames.append(snap(np.stack([np.zeros(200), Y0 - 0.5 * (t - t_cross)], axis=1), time=t))
    st = steady_rate(discharge(frames, ORIFICE))
    assert st.rate == pytest.approx(1.0, rel=0.01)  # 100 discs/s of 0.01 kg in the middle


def test_a_leak_beside_the_orifice_is_reported():
    frames = [snap([[0.0, 0.2], [0.2, 0.2]], time=0.0), snap([[0.0, 0.05], [0.2, 0.05]], time=0.1)]
    d = discharge(frames, ORIFICE)
    assert len(d.discs) == 2 and d.outside == 1


C0, K0, D_DISC = 2.5, 1.5, 0.01
WIDTHS = np.array([0.04, 0.05, 0.06, 0.08, 0.10, 0.12])


def test_beverloo_recovers_exact_parameters():
    W = C0 * (WIDTHS - K0 * D_DISC) ** 1.5
    fit = fit_beverloo(WIDTHS, W, D_DISC)
    assert fit.C == pytest.approx(C0, rel=1e-3)
    assert fit.k == pytest.approx(K0, rel=1e-3)
    assert fit.residual < 1e-6 * W.mean()
    assert not fit.k_at_bound
    assert np.allclose(fit.predict(WIDTHS), W, rtol=1e-3)
    fit3 = fit_beverloo(WIDTHS[:3], W[:3], D_DISC)  # the fewest widths that determine both
    assert fit3.k == pytest.approx(K0, rel=1e-3) and fit3.C == pytest.approx(C0, rel=1e-3)
    bulk = 0.85 * 2500.0
    assert fit_beverloo(WIDTHS, W, D_DISC, bulk_density=bulk).c_dimensionless == pytest.approx(
        C0 / (bulk * math.sqrt(9.81)), rel=1e-3)


def test_beverloo_noisy_within_its_uncertainty():
    W = C0 * (WIDTHS - K0 * D_DISC) ** 1.5
    sigma = 0.03 * W
    rng = np.random.default_rng(7)
    hits_k = hits_c = 0
    trials = 300
    for _ in range(trials):
        fit = fit_beverloo(WIDTHS, W + sigma * rng.standard_normal(len(W)), D_DISC, sigma=sigma)
        hits_k += abs(fit.k - K0) <= fit.k_error
        hits_c += abs(fit.C - C0) <= fit.C_error
    # one standard error covers about 68 % of the fits
    assert 0.58 < hits_k / trials < 0.78
    assert 0.58 < hits_c / trials < 0.78
    fit = fit_beverloo(WIDTHS, W + sigma * rng.standard_normal(len(W)), D_DISC)  # errors from the residuals
    assert abs(fit.k - K0) < 3 * fit.k_error and abs(fit.C - C0) < 3 * fit.C_error
    assert 0 < fit.k_error < 1.0


def test_beverloo_refuses_fewer_than_three_widths():
    with pytest.raises(ValueError, match="at least 3 orifice widths"):
        fit_beverloo([0.04, 0.06], [0.1, 0.2], D_DISC)
    with pytest.raises(ValueError, match="2 rates"):
        fit_beverloo([0.04, 0.06, 0.08], [0.1, 0.2], D_DISC)
    with pytest.raises(ValueError, match="finite"):
        fit_beverloo([0.04, 0.06, 0.08], [0.1, math.nan, 0.3], D_DISC)


# ---- drum ---------------------------------------------------------------------------------------


def tilted_heap(angle_deg, half_width=0.3, depth=0.06, seed=3):
    """Hexagonally packed discs (radius R) below the line y = tan(angle) x over |x| < half_width,
    down to `depth` below it, slightly jittered."""
    rng = np.random.default_rng(seed)
    s = math.tan(math.radians(angle_deg))
    pts = []
    for k in range(-200, 200):
        y = math.sqrt(3) * R * k
        for q in range(int(-half_width / (2 * R)) - 1, int(half_width / (2 * R)) + 2):
            x = 2 * R * q + (k % 2) * R
            if abs(x) <= half_width and s * x - depth <= y <= s * x - R:
                pts.append((x, y))
    return np.array(pts) + rng.uniform(-0.05 * R, 0.05 * R, (len(pts), 2))


@pytest.mark.parametrize("angle", [25.0, -32.0, 0.0])
def test_surface_angle_of_a_tilted_heap(angle):
    pts = tilted_heap(angle)
    fit = free_surface_angle(snap(pts))
    assert fit.angle == pytest.approx(angle, abs=0.5)
    assert fit.error < 0.5
    assert fit.n_points > 15


def test_surface_angle_ignores_discs_in_flight_and_glued_discs():
    pts = tilted_heap(28.0)
    extra = np.array([[0.0, 0.08], [0.03, 0.12], [-0.05, 0.1]])  # two in flight, one glued
    frozen = np.zeros(len(pts) + 3, dtype=bool)
    frozen[-1] = True
    fit = free_surface_angle(snap(np.concatenate([pts, extra]), frozen=frozen))
    assert fit.angle == pytest.approx(28.0, abs=0.5)


def sawtooth(period=1.0, rise_time=0.9, lo=30.0, hi=35.0, n_periods=10, dt=0.01, noise=0.1, seed=5):
    t = np.arange(0.0, n_periods * period + 0.5, dt)
    ph = np.mod(t, period)
    a = np.where(ph < rise_time, lo + (hi - lo) * ph / rise_time,
                 hi - (hi - lo) * (ph - rise_time) / (period - rise_time))
    return t, a + noise * np.random.default_rng(seed).standard_normal(len(t))


def test_sawtooth_avalanches():
    t, a = sawtooth()
    av = detect_avalanches(t, a, threshold=2.0)
    assert len(av) == 10 and all(v.complete for v in av)
    for n, v in enumerate(av):
        assert v.t_start == pytest.approx(n + 0.9, abs=0.05)
        assert v.t_end == pytest.approx(n + 1.0, abs=0.05)
        assert v.angle_before == pytest.approx(35.0, abs=0.35)
        assert v.angle_after == pytest.approx(30.0, abs=0.35)
        assert v.drop == pytest.approx(5.0, abs=0.6)
    res = drum_statistics(AngleSeries(t, a, np.zeros_like(t), np.zeros(len(t))), av, threshold=2.0)
    assert res.regime == "avalanching" and res.n_avalanches == 10
    assert res.max_stability == pytest.approx(35.0, abs=0.3) and res.max_stability_std < 0.2
    assert res.repose == pytest.approx(30.0, abs=0.3) and res.repose_std < 0.2
    # a clockwise drum: the same series negative gives the same avalanches, in magnitude
    av_neg = detect_avalanches(t, -a, threshold=2.0)
    assert [v.t_start for v in av_neg] == [v.t_start for v in av]
    assert av_neg[0].angle_before == pytest.approx(av[0].angle_before)
    # a threshold above the drop finds none
    assert detect_avalanches(t, a, threshold=6.0) == []


def test_an_avalanche_cut_off_by_the_end_of_the_series():
    t, a = sawtooth(n_periods=2)
    keep = t < 1.95
    av = detect_avalanches(t[keep], a[keep])
    assert len(av) == 2 and av[0].complete and not av[1].complete
    res = drum_statistics(AngleSeries(t[keep], a[keep], 0 * t[keep], 0 * t[keep]), av)
    assert res.n_avalanches == 1


def test_constant_angle_is_continuous_flow():
    t = np.arange(0.0, 10.0, 0.01)
    a = 33.0 + 0.3 * np.random.default_rng(2).standard_normal(len(t))
    av = detect_avalanches(t, a)
    assert av == []
    res = drum_statistics(AngleSeries(t, a, 0 * t, 0 * t), av)
    assert res.regime == "continuous"
    assert res.mean_angle == pytest.approx(33.0, abs=0.05) and res.angle_std == pytest.approx(0.3, rel=0.1)
    assert math.isnan(res.max_stability) and math.isnan(res.repose)
    drift = drum_statistics(AngleSeries(t, 20 + t, 0 * t, 0 * t), [])  # no avalanche, but no steady angle
    assert drift.regime == "undetermined"


def test_moved_discs_apart_from_the_rotation():
    rng = np.random.default_rng(4)
    p = rng.uniform(-0.1, 0.1, (50, 2))
    omega, dt = 0.5, 0.4
    th = omega * dt
    rot = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    centre = np.array([0.01, -0.02])
    q = centre + (p - centre) @ rot.T
    q[[3, 17, 40]] += [0.0, -3 * R]  # three discs slid down
    a, b = snap(p, time=1.0), snap(q, time=1.0 + dt)
    assert moved_discs(a, b, centre, omega).tolist() == [3, 17, 40]
    assert len(moved_discs(a, b)) > 40  # the rigid rotation alone moves most discs by more than a radius


def test_analyze_drum_on_a_tilting_heap():
    """A heap whose surface rises from 30 to 34 degrees, slumps to 30, rises again; the avalanche's
    discs are those of the wedge that slid."""
    times = np.arange(0.0, 3.0, 0.1)
    angles = np.concatenate([np.linspace(30, 34, 10), [32.0, 30.0], np.linspace(30.5, 34, 18)])
    base = tilted_heap(30.0, depth=0.1)
    frames = []
    s0 = math.tan(math.radians(30.0))
    for t, ang in zip(times, angles):
        # discs above the 30 degree line are raised to lie below the tilted one (a wedge growing)
        p = base.copy()
        s = math.tan(math.radians(ang))
        p[:, 1] += np.clip(p[:, 0], 0, None) * (s - s0) - np.clip(-p[:, 0], 0, None) * (s - s0)
        frames.append(snap(p, time=t))
    res = analyze_drum(frames, threshold=2.0)
    assert res.n_avalanches == 1
    v = res.avalanches[0]
    assert v.t_start == pytest.approx(0.9) and v.t_end == pytest.approx(1.1)
    assert v.angle_before == pytest.approx(34.0, abs=0.5) and v.angle_after == pytest.approx(30.0, abs=0.5)
    d0, d1 = frames[9].position, frames[11].position
    expect = int(np.sum(np.hypot(*(d1 - d0).T) > R))
    assert v.size == expect and v.size > 20
    late = analyze_drum(frames, threshold=2.0, t_min=1.5)  # the start-up left out: no avalanche
    assert late.n_avalanches == 0 and len(late.series.times) == 15


# ---- figures ------------------------------------------------------------------------------------


def test_container_figures(tmp_path):
    import imageio.v3 as iio
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from taichi_pile.viz.container_figures import (plot_beverloo, plot_discharge, plot_drum_angle,
                                                   write_container_figures)

    frames, _ = silo_series(n_leave=100)
    d = discharge(frames, ORIFICE)
    st = steady_rate(d)
    ax = plot_discharge(d, st, rate=discharge_rate(d, 0.2))
    assert isinstance(ax.figure.canvas, FigureCanvasAgg)
    fitted = [ln for ln in ax.get_lines() if ln.get_label().startswith("steady")][0]
    xs, ys = fitted.get_data()
    assert (ys[1] - ys[0]) / (xs[1] - xs[0]) == pytest.approx(1.0, rel=0.01)  # 100 discs/s of 0.01 kg

    W = C0 * (WIDTHS - K0 * D_DISC) ** 1.5
    fit = fit_beverloo(WIDTHS, W, D_DISC, sigma=0.02 * W)
    ax = plot_beverloo(fit)
    curve = [ln for ln in ax.get_lines() if ln.get_label().startswith("C (D")][0]
    cx, cy = curve.get_data()
    assert np.allclose(cy, C0 * np.clip(cx - K0 * D_DISC, 0, None) ** 1.5, rtol=1e-3, atol=1e-9)

    t, a = sawtooth(n_periods=4)
    res = drum_statistics(AngleSeries(t, a, 0 * t, 0 * t), detect_avalanches(t, a))
    ax = plot_drum_angle(res)
    before = [ln for ln in ax.get_lines() if ln.get_label().startswith("before")][0]
    assert len(before.get_xdata()) == 4 and np.allclose(before.get_ydata(), 35.0, atol=0.35)

    files = write_container_figures(tmp_path, silo=[(d, st)], beverloo=fit, drum=res)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["drum_angle.png", "silo_beverloo.png", "silo_discharge_0.png"]
    assert all(iio.imread(f).shape[2] in (3, 4) for f in files)


def test_flowing_discs_are_counted_relative_to_the_drum():
    """Discs turning with the drum at omega about its centre do not flow; one sliding at
    0.1 m/s against it does, and a glued disc never counts."""
    from taichi_pile.analysis.drum import flowing_discs

    centre, omega = np.array([0.0, 0.3]), 0.5
    p = centre + np.array([[0.0, -0.2], [0.1, -0.15], [-0.1, -0.15], [0.05, -0.2]])
    rel = p - centre
    v = omega * np.stack([-rel[:, 1], rel[:, 0]], axis=1)
    v[3] += (0.1, 0.0)
    s = snap(p, frozen=np.array([False, False, True, False]))
    s.velocity = v
    assert flowing_discs(s, tuple(centre), omega) == 1
    assert flowing_discs(s, tuple(centre), omega, speed=0.2) == 0


def test_the_regime_follows_whether_the_flow_ever_stops():
    """An angle that saws up and down: with frames where nothing flows between the drops it
    is avalanching; with the flow never stopping (at most 2 % of the frames quiet) it is
    continuous, whatever the angle does."""
    t, a = sawtooth()
    av = detect_avalanches(t, a)
    quiet = np.where((np.arange(len(t)) % 100) < 50, 0, 20)  # half the frames at rest
    assert drum_statistics(AngleSeries(t, a, 0 * t, 0 * t), av, flowing=quiet).regime == "avalanching"
    always = np.full(len(t), 20)
    always[:10] = 0  # 1 % quiet
    res = drum_statistics(AngleSeries(t, a, 0 * t, 0 * t), av, flowing=always)
    assert res.regime == "continuous" and res.quiet_fraction == pytest.approx(10 / len(t)) and res.flowing_median == 20
