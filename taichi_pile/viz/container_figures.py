"""Matplotlib figures of the container analyses: a silo's discharged mass against time with the
fitted steady line (and the binned rate), the steady rate against the orifice width with the
fitted Beverloo law, and a drum's free-surface angle against time with its avalanches.

Agg only, no pyplot, as in viz/figures.py: each function draws on the Axes it is given (or a
new one) and returns it; `save_figure` writes any of them atomically.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

import numpy as np

from ..analysis.drum import DrumAnalysis
from ..analysis.silo import BeverlooFit, DischargeRate, SiloDischarge, SteadyRate
from .figures import new_axes, save_figure

__all__ = ["plot_discharge", "plot_beverloo", "plot_drum_angle", "save_figure", "write_container_figures"]


def plot_discharge(d: SiloDischarge, steady: SteadyRate | None = None, rate: DischargeRate | None = None,
                   ax=None, title: str | None = None):
    """The discharged mass (kg) against time: the crossings as a step curve, the steady window
    shaded and the fitted line over it (its rate in the legend); with `rate`, the binned rate on
    a second axis (kg/s). Returns the Axes."""
    ax = new_axes((7, 4)) if ax is None else ax
    t = np.concatenate([[d.times[0]], d.crossing_times, [d.times[-1]]])
    m = np.concatenate([[0.0], d.crossing_mass, [d.total_mass]])
    ax.step(t, m, where="post", color="C0", lw=1.2, label=f"discharged ({d.total_mass:.3g} kg)")
    if steady is not None and not math.isnan(steady.rate):
        ax.axvspan(steady.t_start, steady.t_end, color="C1", alpha=0.12, lw=0)
        ts = np.array([steady.t_start, steady.t_end])
        ax.plot(ts, steady.intercept + steady.rate * ts, "-", color="C1", lw=2.0,
                label=f"steady: {steady.rate:.4g} +- {steady.error:.2g} kg/s "
                      f"({100 * steady.lo:.0f}-{100 * steady.hi:.0f} % of the mass)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("discharged mass (kg)")
    if rate is not None and len(rate.rate):
        ax2 = ax.twinx()
        ax2.stairs(rate.rate, rate.edges, color="0.5", lw=0.8, label="rate (binned)")
        ax2.set_ylabel("rate (kg/s)", color="0.4")
        ax2.set_ylim(bottom=0.0)
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(title or f"silo discharge, orifice {1000 * d.orifice.width:.1f} mm")
    return ax


def plot_beverloo(fit: BeverlooFit, ax=None, title: str | None = None):
    """The steady rates W against the orifice width D (error bars: their sigma, when the fit had
    them) and the fitted law W = C (D - k d)^(3/2). Returns the Axes."""
    ax = new_axes((6, 4.5)) if ax is None else ax
    D = fit.widths
    yerr = fit.sigma if fit.sigma is not None else None
    ax.errorbar(D, fit.rates, yerr=yerr, fmt="o", color="C0", capsize=3, label="steady rate")
    x0 = max(fit.k * fit.d, 0.0)
    xs = np.linspace(x0, 1.05 * float(D.max()), 200)
    ax.plot(xs, fit.predict(xs), "-", color="C3",
            label=f"C (D - k d)^3/2: C = {fit.C:.3g} +- {fit.C_error:.2g}, k = {fit.k:.2f} +- {fit.k_error:.2f}")
    ax.axvline(fit.k * fit.d, color="C3", lw=0.8, ls=":")
    ax.set_xlabel("orifice width D (m)")
    ax.set_ylabel("discharge rate W (kg/s)")
    ax.set_xlim(left=0.0)
    ax.set_ylim(bottom=0.0)
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(title or f"Beverloo law, d = {1000 * fit.d:.1f} mm")
    return ax


def plot_drum_angle(res: DrumAnalysis, ax=None, title: str | None = None):
    """The free-surface angle (magnitude along the rotation, degrees) against time; each
    avalanche shaded from start to end, with its angle before (triangle up) and after (down);
    the maximum angle of stability and the angle of repose as dashed lines, or the mean angle
    of a continuous flow. Returns the Axes."""
    ax = new_axes((8, 3.5)) if ax is None else ax
    s = res.series
    ax.plot(s.times, res.sign * s.angles, "-", color="0.3", lw=0.9, label="free-surface angle")
    for v in res.avalanches:
        ax.axvspan(v.t_start, v.t_end, color="C3" if v.complete else "0.6", alpha=0.2, lw=0)
    done = [v for v in res.avalanches if v.complete]
    if done:
        ax.plot([v.t_start for v in done], [v.angle_before for v in done], "^", color="C3", ms=5,
                label=f"before ({len(done)} avalanches)")
        ax.plot([v.t_end for v in done], [v.angle_after for v in done], "v", color="C0", ms=5, label="after")
        ax.axhline(res.max_stability, color="C3", ls="--", lw=0.8,
                   label=f"max. stability {res.max_stability:.1f} +- {res.max_stability_std:.1f} deg")
        ax.axhline(res.repose, color="C0", ls="--", lw=0.8,
                   label=f"repose {res.repose:.1f} +- {res.repose_std:.1f} deg")
    elif not math.isnan(res.mean_angle):
        ax.axhline(res.mean_angle, color="C2", ls="--", lw=0.8,
                   label=f"{res.regime}: {res.mean_angle:.1f} +- {res.angle_std:.1f} deg")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("angle (deg)")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(title or f"drum free-surface angle ({res.regime})")
    return ax


def write_container_figures(out, silo: Sequence[tuple[SiloDischarge, SteadyRate]] = (),
                            beverloo: BeverlooFit | None = None, drum: DrumAnalysis | None = None) -> list[Path]:
    """The figures of whatever is given, as PNG files in `out`: silo_discharge_<n>.png for each
    (discharge, steady rate) pair, silo_beverloo.png, drum_angle.png."""
    out = Path(out)
    files = []
    for n, (d, st) in enumerate(silo):
        files.append(save_figure(plot_discharge(d, st, rate=None), out / f"silo_discharge_{n}.png", dpi=120))
    if beverloo is not None:
        files.append(save_figure(plot_beverloo(beverloo), out / "silo_beverloo.png", dpi=120))
    if drum is not None:
        files.append(save_figure(plot_drum_angle(drum), out / "drum_angle.png", dpi=120))
    return files
