"""Kalker's creep coefficients C11, C22, C23 (Kalker 1990, Table E.3), as in REFERENCE.md.

a is the contact semi-axis along rolling, b the lateral one. The table has two halves:
rows by a/b = 0.1 … 1.0 and rows by b/a = 0.9 … 0.1 (i.e. a/b > 1), each cell at
ν = 0, 0.25, 0.5. All coefficients are dimensionless.

Interpolation choice
--------------------
Both halves are put on one monotone coordinate

    s = a/b        for a/b ≤ 1,
    s = 2 − b/a    for a/b > 1,

on which the 19 table rows fall on the uniform grid s = 0.1, 0.2, …, 1.9 (s = 1 is the
circle). The coefficients are interpolated piecewise-linearly in s (i.e. linearly in the
table's own variable within each half, exact at every tabulated row, continuous across
a = b) and linearly in ν between the three tabulated ν. Outside the table (a/b < 0.1 or
b/a < 0.1) the end row is used (clamped) unless ``strict=True``, which raises ValueError;
clamping underestimates the coefficients of very elongated patches, which then lie outside
where the table (and usually Hertz) is trusted anyway.
"""

from __future__ import annotations

import numpy as np

__all__ = ["KALKER_TABLE_AB", "KALKER_TABLE_BA", "KALKER_NU", "kalker_coefficients"]

#: Poisson ratios of the table columns, dimensionless.
KALKER_NU = np.array([0.0, 0.25, 0.5])

# Rows: (ratio, C11[ν=0, .25, .5], C22[...], C23[...]).
#: First half: rows by a/b (a along rolling), a/b = 0.1 … 1.0.
KALKER_TABLE_AB = np.array([
    # a/b   C11 (ν=0, 0.25, 0.5)   C22                  C23
    [0.1, 2.51, 3.31, 4.85, 2.51, 2.52, 2.53, 0.334, 0.473, 0.731],
    [0.2, 2.59, 3.37, 4.81, 2.59, 2.63, 2.66, 0.483, 0.603, 0.809],
    [0.3, 2.68, 3.44, 4.80, 2.68, 2.75, 2.81, 0.607, 0.715, 0.889],
    [0.4, 2.78, 3.53, 4.82, 2.78, 2.88, 2.98, 0.720, 0.823, 0.977],
    [0.5, 2.88, 3.62, 4.83, 2.88, 3.01, 3.14, 0.827, 0.929, 1.07],
    [0.6, 2.98, 3.72, 4.91, 2.98, 3.14, 3.31, 0.930, 1.03, 1.18],
    [0.7, 3.09, 3.81, 4.97, 3.09, 3.28, 3.48, 1.03, 1.14, 1.29],
    [0.8, 3.19, 3.91, 5.05, 3.19, 3.41, 3.65, 1.13, 1.25, 1.40],
    [0.9, 3.29, 4.01, 5.12, 3.29, 3.54, 3.82, 1.23, 1.36, 1.51],
    [1.0, 3.40, 4.12, 5.20, 3.40, 3.67, 3.98, 1.33, 1.47, 1.63],
])

#: Second half: rows by b/a (a/b > 1), b/a = 0.9 … 0.1.
KALKER_TABLE_BA = np.array([
    # b/a   C11 (ν=0, 0.25, 0.5)   C22                  C23
    [0.9, 3.51, 4.22, 5.30, 3.51, 3.81, 4.16, 1.44, 1.59, 1.77],
    [0.8, 3.65, 4.36, 5.42, 3.65, 3.99, 4.39, 1.58, 1.75, 1.94],
    [0.7, 3.82, 4.54, 5.58, 3.82, 4.21, 4.67, 1.76, 1.95, 2.18],
    [0.6, 4.06, 4.78, 5.80, 4.06, 4.50, 5.04, 2.01, 2.23, 2.50],
    [0.5, 4.37, 5.10, 6.11, 4.37, 4.90, 5.56, 2.35, 2.62, 2.96],
    [0.4, 4.84, 5.57, 6.57, 4.84, 5.48, 6.31, 2.88, 3.24, 3.70],
    [0.3, 5.57, 6.34, 7.34, 5.57, 6.40, 7.51, 3.79, 4.32, 5.01],
    [0.2, 6.96, 7.78, 8.82, 6.96, 8.14, 9.79, 5.72, 6.63, 7.89],
    [0.1, 10.7, 11.7, 12.9, 10.7, 12.8, 16.0, 12.2, 14.6, 18.0],
])

# Combined on the uniform coordinate s (see module docstring).
_S = np.concatenate([KALKER_TABLE_AB[:, 0], 2.0 - KALKER_TABLE_BA[:, 0]])
_VALUES = np.concatenate([KALKER_TABLE_AB[:, 1:], KALKER_TABLE_BA[:, 1:]]).reshape(-1, 3, 3)
# _VALUES[row, coefficient (C11, C22, C23), ν column]


_VALUES_LIST = _VALUES.tolist()
_S_LIST = _S.tolist()


def _kalker_scalar(q, poisson):
    """Same interpolation as kalker_coefficients for one a/b (float), in plain Python:
    FASTSIM calls this per contact and numpy's per-call overhead dominated (~90 us)."""
    s = q if q <= 1.0 else 2.0 - 1.0 / q
    s = min(max(s, _S_LIST[0]), _S_LIST[-1])
    i = min(int((s - _S_LIST[0]) / 0.1), len(_S_LIST) - 2)  # rows are 0.1 apart in s
    ws = (s - _S_LIST[i]) / (_S_LIST[i + 1] - _S_LIST[i])
    j = 0 if poisson <= 0.25 else 1
    wn = (poisson - KALKER_NU[j]) / (KALKER_NU[j + 1] - KALKER_NU[j])
    lo, hi = _VALUES_LIST[i], _VALUES_LIST[i + 1]
    out = []
    for c in range(3):
        v_lo = (1.0 - wn) * lo[c][j] + wn * lo[c][j + 1]
        v_hi = (1.0 - wn) * hi[c][j] + wn * hi[c][j + 1]
        out.append((1.0 - ws) * v_lo + ws * v_hi)
    return tuple(out)


def _s_coordinate(a_over_b):
    q = np.asarray(a_over_b, dtype=float)
    return np.where(q <= 1.0, q, 2.0 - 1.0 / np.where(q > 0, q, 1.0))


def kalker_coefficients(a, b, poisson, strict=False):
    """Kalker's creep coefficients for an elliptical patch.

    Parameters
    ----------
    a : float or array_like, mm
        Semi-axis along rolling, > 0.
    b : float or array_like, mm
        Lateral semi-axis, > 0. Only a/b matters.
    poisson : float, dimensionless
        Combined Poisson's ratio, 0 ≤ ν ≤ 0.5.
    strict : bool
        If True, raise ValueError outside 0.1 ≤ a/b ≤ 10 instead of clamping.

    Returns
    -------
    (C11, C22, C23) : tuple of float or ndarray, dimensionless.
    """
    if np.ndim(a) == 0 and np.ndim(b) == 0:
        a, b, poisson = float(a), float(b), float(poisson)
        if not (a > 0.0 and b > 0.0):
            raise ValueError("kalker_coefficients: semi-axes a and b must be > 0 mm")
        if not 0.0 <= poisson <= 0.5:
            raise ValueError("kalker_coefficients: poisson must lie in [0, 0.5]")
        if strict and not 0.1 - 1e-12 <= a / b <= 10.0 + 1e-9:
            raise ValueError("kalker_coefficients: a/b outside the table range [0.1, 10]")
        return _kalker_scalar(a / b, poisson)
    a_ = np.asarray(a, dtype=float)
    b_ = np.asarray(b, dtype=float)
    if np.any(~(a_ > 0.0)) or np.any(~(b_ > 0.0)):
        raise ValueError("kalker_coefficients: semi-axes a and b must be > 0 mm")
    if not 0.0 <= poisson <= 0.5:
        raise ValueError("kalker_coefficients: poisson must lie in [0, 0.5]")
    s = _s_coordinate(a_ / b_)
    if strict and (np.any(s < _S[0] - 1e-12) or np.any(s > _S[-1] + 1e-12)):
        raise ValueError("kalker_coefficients: a/b outside the table range [0.1, 10]")
    s = np.clip(s, _S[0], _S[-1])

    # linear in ν: weights of the two bracketing columns
    j = 0 if poisson <= 0.25 else 1
    w = (poisson - KALKER_NU[j]) / (KALKER_NU[j + 1] - KALKER_NU[j])
    col = (1.0 - w) * _VALUES[:, :, j] + w * _VALUES[:, :, j + 1]  # (rows, 3)

    out = tuple(np.interp(s, _S, col[:, i]) for i in range(3))
    if np.ndim(s) == 0:
        return tuple(float(v) for v in out)
    return out
