"""The 5-value Gear predictor-corrector (MODEL.md section 5), as Taichi funcs on one disc.

r is a 5 x D matrix whose row q is the scaled derivative r_q = dt^q/q! d^q x/dt^q (D = 2 for
the position, 1 for the angle). The corrector coefficients c are a 5-vector passed in, so the
same code serves the velocity-dependent (19/90) and position-only (19/120) tables.
"""

import taichi as ti

# Corrector coefficients c_0..c_4 (MODEL.md section 5), by the kind of force (config key
# gear_corrector): velocity-dependent forces (Poschel & Schwager, the default) or forces that
# depend on positions only (Allen & Tildesley).
GEAR_COEFFICIENTS = {
    "velocity": (19.0 / 90.0, 0.75, 1.0, 0.5, 1.0 / 12.0),
    "position": (19.0 / 120.0, 0.75, 1.0, 0.5, 1.0 / 12.0),
}
# The number of scaled derivatives each scheme (config key integrator) keeps per coordinate.
GEAR_VALUES = {"gear5": 5}


@ti.func
def gear_predict(r):
    """Taylor (Pascal triangle) prediction of all five values one step ahead."""
    p = r
    for d in ti.static(range(r.m)):
        p[0, d] = r[0, d] + r[1, d] + r[2, d] + r[3, d] + r[4, d]
        p[1, d] = r[1, d] + 2.0 * r[2, d] + 3.0 * r[3, d] + 4.0 * r[4, d]
        p[2, d] = r[2, d] + 3.0 * r[3, d] + 6.0 * r[4, d]
        p[3, d] = r[3, d] + 4.0 * r[4, d]
    return p


@ti.func
def gear_correct(r, r2_new, c):
    """Correct the predicted values with D = r2_new - r2_pred; r2_new = dt^2/2 * acceleration."""
    out = r
    for d in ti.static(range(r.m)):
        delta = r2_new[d] - r[2, d]
        for q in ti.static(range(5)):
            out[q, d] = r[q, d] + c[q] * delta
    return out
