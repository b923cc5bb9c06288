"""Piecewise polynomials of a plan: the cubics of the rows inside the intervals.

A row's value inside interval k is a cubic in the normalised time
r = (t - t_k) / dt_k through its exact values at `INTERVAL_FRACTIONS` (left
end, thirds, right end).  These helpers fit those cubics (`CubicsThrough`),
bound them (`CubicRange`), find their extremes exactly (`CubicExtremes`,
`CubicCandidates`), and build Drake trajectories from polynomial
coefficients (`PolynomialFromCoefficients`).
"""

from __future__ import annotations

import numpy as np
from pydrake.trajectories import PiecewisePolynomial

# Samples of every interval at the normalised times r = tau / dt below:
# the ends reuse the grid's m*, b*, the thirds are new path points.
INTERVAL_FRACTIONS = np.linspace(0.0, 1.0, 4)

# The Lebesgue constant of cubic interpolation at four equispaced nodes on
# [0, 1] (1.6311), rounded up.
_LEBESGUE_4 = 1.64



def CubicExtremes(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The largest and smallest values (M,) over r in [0, 1] of the cubics of
    coefficients c (M, 4) (r^0..r^3): at the ends or where the derivative
    c1 + 2 c2 r + 3 c3 r^2 vanishes, exactly."""
    _, value = CubicCandidates(c)
    return value.max(axis=1), value.min(axis=1)


def CubicCandidates(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points r (M, 5) in [0, 1] where the cubics of coefficients c
    (M, 4) (r^0..r^3) may take their extremes -- the ends and the roots of
    c1 + 2 c2 r + 3 c3 r^2 inside (others repeat r = 0) -- and the cubics'
    values there (M, 5)."""
    A, B, C = 3.0 * c[:, 3], 2.0 * c[:, 2], c[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        disc = np.sqrt(np.where(B * B - 4 * A * C >= 0, B * B - 4 * A * C, np.nan))
        q = -0.5 * (B + np.where(B >= 0, disc, -disc))
        roots = np.stack([q / A, C / q, -C / B], axis=-1)  # (M, 3)
    roots = np.where(np.isfinite(roots) & (roots > 0) & (roots < 1), roots, 0.0)
    r = np.concatenate([np.zeros((len(c), 1)), np.ones((len(c), 1)), roots], axis=-1)
    return r, c[:, :1] + c[:, 1:2] * r + c[:, 2:3] * r**2 + c[:, 3:4] * r**3


def CubicRange(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (high, low) (n, K) of the cubics through samples (n, 4, K) at
    r = 0, 1/3, 2/3, 1 over [0, 1].  The cubic minus the chord through its
    end samples interpolates the residuals (0, d1, d2, 0), so it stays within
    the Lebesgue constant times max |d|: high = max(v0, v3) + 1.64 max |d|,
    low = min(v0, v3) - 1.64 max |d|; tight when the samples lie nearly on a
    line, as they do on a fine grid."""
    v0, v1, v2, v3 = samples[:, 0], samples[:, 1], samples[:, 2], samples[:, 3]
    d = np.maximum(np.abs(v1 - (2.0 * v0 + v3) / 3.0), np.abs(v2 - (v0 + 2.0 * v3) / 3.0))
    bulge = _LEBESGUE_4 * d
    return np.maximum(v0, v3) + bulge, np.minimum(v0, v3) - bulge


def CubicsThrough(values: np.ndarray) -> np.ndarray:
    """Coefficients (n, 4, K) of r^0..r^3 of the cubics through values
    (n, 4, K) at `INTERVAL_FRACTIONS`."""
    vander = np.vander(INTERVAL_FRACTIONS, 4, increasing=True)
    return np.linalg.solve(vander, values)


def PolynomialFromCoefficients(breaks, coeffs) -> PiecewisePolynomial:
    """A scalar Drake piecewise polynomial with breaks (n + 1,) [s] whose piece
    i has the coefficients coeffs[i][0] (of tau^0, tau^1, ..., tau = t -
    breaks[i])."""
    from pydrake.polynomial import Polynomial

    polys = [np.array([[Polynomial(list(c[0]))]]) for c in coeffs]
    return PiecewisePolynomial(polys, list(breaks))
