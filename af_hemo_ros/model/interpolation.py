"""The cubic Hermite interpolant of one integration step, and what the beat loop derives from it
(compiled with numba): values inside the step, level crossings, exact step integrals.

A step from (y_a, f_a) to (y_b, f_b) of length h is interpolated by the cubic Hermite
polynomial in s = (t - t_a)/h; events, output samples and the beat integrals all use it, so they
agree with each other.
"""
from __future__ import annotations

from numba import njit


@njit(cache=True, error_model='numpy')
def hermite(ya, fa, yb, fb, h, s, out):
    """Cubic Hermite interpolant at fraction s of a step of length h."""
    s2 = s * s
    s3 = s2 * s
    h00 = 2.0 * s3 - 3.0 * s2 + 1.0
    h10 = (s3 - 2.0 * s2 + s) * h
    h01 = -2.0 * s3 + 3.0 * s2
    h11 = (s3 - s2) * h
    for i in range(ya.shape[0]):
        out[i] = h00 * ya[i] + h10 * fa[i] + h01 * yb[i] + h11 * fb[i]


@njit(cache=True, error_model='numpy')
def crossing_fraction(ya, fa, yb, fb, h, i, level, s_lin):
    """Fraction s of the step where the cubic Hermite interpolant of component i crosses
    `level` (bisection; y_a - level and y_b - level have opposite signs). s_lin is the linear
    estimate, returned if the cubic does not bracket the crossing."""
    ga = ya[i] - level
    gb = yb[i] - level
    if ga == 0.0:
        return 0.0
    if ga * gb > 0.0:
        return s_lin
    lo = 0.0
    hi = 1.0
    for _ in range(40):
        s = 0.5 * (lo + hi)
        s2 = s * s
        s3 = s2 * s
        g = ((2.0 * s3 - 3.0 * s2 + 1.0) * ya[i] + (s3 - 2.0 * s2 + s) * h * fa[i]
             + (-2.0 * s3 + 3.0 * s2) * yb[i] + (s3 - s2) * h * fb[i]) - level
        if (g > 0.0) == (ga > 0.0):
            lo = s
        else:
            hi = s
    return 0.5 * (lo + hi)


@njit(cache=True, error_model='numpy', inline='always')
def step_moments(y, f0, yb, fb, i, ref, hh, c2):
    """Integrals of (x - ref) and (x - ref)^2 over one step of length hh for state i, exact
    for the cubic Hermite interpolant (c2 = hh^2 / 12). Pressures are integrated as deviations
    from their beat-start value: no cancellation in the variance of a slow signal like p_pvn."""
    a = y[i] - ref
    b = yb[i] - ref
    return (0.5 * hh * (a + b) + c2 * (f0[i] - fb[i]),
            0.5 * hh * (a * a + b * b) + c2 * 2.0 * (a * f0[i] - b * fb[i]))
