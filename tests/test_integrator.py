"""The Gear predictor-corrector on an undamped harmonic oscillator, in a small kernel."""

import math

import numpy as np
import pytest
import taichi as ti

from taichi_pile.engine.integrator import GEAR_COEFFICIENTS, gear_correct, gear_predict

OMEGA = 2 * math.pi


@ti.kernel
def _oscillate(dt: ti.f64, steps: ti.i32, c0: ti.f64, c1: ti.f64, c2: ti.f64, c3: ti.f64, c4: ti.f64) -> ti.f64:
    """x'' = -omega^2 x, x(0) = 1, v(0) = 0; returns the position error at the end."""
    c = ti.Vector([c0, c1, c2, c3, c4])
    w2 = OMEGA * OMEGA
    r = ti.Matrix.zero(ti.f64, 5, 1)
    r[0, 0] = 1.0
    r[2, 0] = 0.5 * dt * dt * (-w2)  # r2 from the initial force, as MODEL.md section 5 asks
    ti.loop_config(serialize=True)
    for _ in range(steps):
        p = gear_predict(r)
        r = gear_correct(p, ti.Vector([0.5 * dt * dt * (-w2 * p[0, 0])]), c)
    return r[0, 0] - ti.cos(OMEGA * steps * dt)


def errors(kind, dts, periods=2.0):
    c = GEAR_COEFFICIENTS[kind]
    return np.array([abs(_oscillate(dt, int(round(periods / dt)), *c)) for dt in dts])


def test_predictor_is_the_pascal_triangle():
    @ti.kernel
    def run() -> ti.types.matrix(5, 1, ti.f64):
        r = ti.Matrix([[1.0], [2.0], [3.0], [4.0], [5.0]])
        return gear_predict(r)

    got = run().to_numpy().ravel()
    assert got.tolist() == [15.0, 2 + 6 + 12 + 20, 3 + 12 + 30, 4 + 20, 5]


@pytest.mark.parametrize("kind", ["position", "velocity"])
def test_global_error_falls_at_the_schemes_order(kind):
    """Over 20 periods the error of both coefficient tables falls by 2^4 to 2^5.3 as dt
    halves (measured: position 5.05, 5.11; velocity 4.86, 4.76): at least the fourth order
    the scheme is named for, and not the second order of a scheme that lost a derivative."""
    dts = [4e-3, 2e-3, 1e-3]
    e = errors(kind, dts, periods=20.0)
    orders = np.log2(e[:-1] / e[1:])
    assert np.all((orders > 3.8) & (orders < 5.6)), orders
