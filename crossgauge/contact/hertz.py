"""Hertz theory of elliptical contact between two elastic bodies.

Formulas: REFERENCE.md section 3 (equivalently Johnson, *Contact Mechanics*, ch. 4).
The undeformed gap is h = A x² + B y² with x along rolling and y lateral; A, B in 1/mm.
With g = minor/major semi-axis ratio (g ≤ 1) and k² = 1 − g², the shape equation is

    min(A, B) / max(A, B) = (K − E) / (E/g² − K),      K = K(k), E = E(k).

For accuracy at both ends (g → 1 and g → 1e-5) the ratio is evaluated in Carlson's
symmetric form, which has no cancellation near g = 1:

    K = R_F(0, g², 1),  K − E = (k²/3) R_D(0, g², 1),
    (K − E)/(E/g² − K) = g² R_D / (3 R_F − R_D).

The root g is found from a dense precomputed table (initial guess) polished by chord
Newton steps to machine precision, so the result is the exact root (not an interpolant);
any point that does not converge falls back to brentq. All functions accept numpy arrays.

Units: mm, N, MPa (N/mm²). E* = E / (2(1 − ν²)) for two bodies of the same steel.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq
from scipy.special import ellipe, ellipkm1, elliprd, elliprf

__all__ = [
    "HertzPatch",
    "hertz",
    "shape_factors",
    "normal_force_from_approach",
    "approach_from_normal_force",
    "G_MIN",
]

#: Smallest minor/major semi-axis ratio (dimensionless) accepted; curvature ratios that
#: need a more elongated patch raise ValueError (Hertz is meaningless there anyway).
G_MIN = 1e-5


def _ratio_of_g(g):
    """Curvature ratio min(A,B)/max(A,B) (dimensionless) for semi-axis ratio g ∈ (0, 1]."""
    g2 = np.square(g)
    rd = elliprd(0.0, g2, 1.0)
    rf = elliprf(0.0, g2, 1.0)
    return g2 * rd / (3.0 * rf - rd)


# Table in t = ln g against s = ln(ratio); s(t) is smooth and strictly increasing, so
# np.interp gives a good start and the local slope for the chord Newton iteration.
_T_TABLE = np.linspace(np.log(G_MIN), 0.0, 4001)
_S_TABLE = np.log(_ratio_of_g(np.exp(_T_TABLE)))
_S_TABLE[-1] = 0.0  # ratio(1) = 1 exactly; removes round-off at the sphere end
_SLOPE_TABLE = np.gradient(_S_TABLE, _T_TABLE)
_S_MIN = float(_S_TABLE[0])


_S_LIST = _S_TABLE.tolist()
_T_LIST = _T_TABLE.tolist()
_SLOPE_LIST = _SLOPE_TABLE.tolist()


def _solve_g_scalar(r):
    """Scalar twin of _solve_g with the same table and iteration, without numpy overhead
    (hertz() is called ~1e5 times per simulation). r : float in (0, 1]. Returns g."""
    if not 0.0 < r <= 1.0:
        raise ValueError("curvature ratio min(A,B)/max(A,B) must lie in (0, 1]")
    if r == 1.0:
        return 1.0
    s = math.log(r)
    if s < _S_MIN:
        raise ValueError(
            f"curvature ratio {r:.3g} needs a patch with b/a below "
            f"{G_MIN:g}; Hertz theory is not meaningful for such an elongated contact"
        )
    j = min(max(bisect_left(_S_LIST, s), 1), len(_S_LIST) - 1)
    w = (s - _S_LIST[j - 1]) / (_S_LIST[j] - _S_LIST[j - 1])
    t = _T_LIST[j - 1] + w * (_T_LIST[j] - _T_LIST[j - 1])
    slope = _SLOPE_LIST[j - 1] + w * (_SLOPE_LIST[j] - _SLOPE_LIST[j - 1])
    for _ in range(8):
        g2 = math.exp(2.0 * t)
        step = (math.log(_kee_scalar(g2)[2]) - s) / slope
        t = min(t - step, 0.0)
        if abs(step) <= 1e-10:
            return math.exp(t)
    return float(_solve_g(r))  # pragma: no cover - not reached on the tabulated range


def _kee_scalar(g2):
    """(K, E, curvature ratio) for g² (floats). scipy's ellipkm1/ellipe are ~10x faster than
    the Carlson functions on scalars; they are used where K − E does not cancel
    (k² > 0.05, loss < 2 digits) and Carlson's form near the sphere."""
    m = 1.0 - g2
    if m > 0.05:
        kk = float(ellipkm1(g2))  # K as a function of 1 − m: accurate as g → 0
        ee = float(ellipe(m))
        return kk, ee, (kk - ee) / (ee / g2 - kk)
    rd = float(elliprd(0.0, g2, 1.0))
    rf = float(elliprf(0.0, g2, 1.0))
    return rf, rf - m * rd / 3.0, g2 * rd / (3.0 * rf - rd)


def _solve_g(ratio):
    """Root g ∈ [G_MIN, 1] of the shape equation, for ratio = min(A,B)/max(A,B) ∈ (0, 1].

    ratio : array_like, dimensionless. Returns an ndarray of the same shape.
    """
    r = np.asarray(ratio, dtype=float)
    if np.any(~(r > 0.0)) or np.any(r > 1.0 + 1e-15):
        raise ValueError("curvature ratio min(A,B)/max(A,B) must lie in (0, 1]")
    s = np.log(np.minimum(r, 1.0))
    if np.any(s < _S_MIN):
        raise ValueError(
            f"curvature ratio {float(np.min(r)):.3g} needs a patch with b/a below "
            f"{G_MIN:g}; Hertz theory is not meaningful for such an elongated contact"
        )
    t = np.interp(s, _S_TABLE, _T_TABLE)
    slope = np.interp(t, _T_TABLE, _SLOPE_TABLE)
    for _ in range(8):
        # chord Newton: the tabulated start and slope are within ~1e-6 of the truth, so
        # each step gains ~6 digits; once a step is below 1e-10 the error left after it
        # is ~1e-16, i.e. round-off (typically 2-3 steps)
        resid = np.log(_ratio_of_g(np.exp(t))) - s
        resid = np.where(s == 0.0, 0.0, resid)
        step = resid / slope
        t = np.minimum(t - step, 0.0)
        if np.all(np.abs(step) <= 1e-10):
            break
    else:  # pragma: no cover - safety net, not reached on the tabulated range
        flat_t, flat_s = t.reshape(-1), s.reshape(-1)
        for i, si in enumerate(flat_s):
            if si == 0.0:
                continue
            flat_t[i] = brentq(
                lambda tt: np.log(_ratio_of_g(np.exp(tt))) - si,
                float(_T_TABLE[0]), 0.0, xtol=1e-15, rtol=1e-15,
            )
        t = flat_t.reshape(t.shape)
    g = np.exp(t)
    return np.where(s == 0.0, 1.0, g)


def shape_factors(ratio):
    """Semi-axis ratio and elliptic integrals for a curvature ratio.

    Parameters
    ----------
    ratio : float or array_like, dimensionless
        min(A, B) / max(A, B), in (0, 1].

    Returns
    -------
    (g, K, E) : tuple of float or ndarray, dimensionless
        g = minor/major semi-axis (≤ 1), K = K(k), E = E(k) complete elliptic integrals of
        the first and second kind with modulus k = √(1 − g²) (scipy parameter m = k²).
    """
    if np.ndim(ratio) == 0:
        g = _solve_g_scalar(float(ratio))
        kk, ee, _ = _kee_scalar(g * g)
        return g, kk, ee
    g = _solve_g(ratio)
    g2 = g * g
    rf = elliprf(0.0, g2, 1.0)
    rd = elliprd(0.0, g2, 1.0)
    return g, rf, rf - (1.0 - g2) * rd / 3.0


@dataclass(frozen=True)
class HertzPatch:
    """Hertz contact patch. Fields are floats, or ndarrays if hertz() got arrays.

    a : mm, semi-axis along rolling (x).
    b : mm, lateral semi-axis (y).
    p0 : MPa, peak pressure 3N/(2πab).
    approach : mm, mutual approach δ of distant points.
    c_h : N/mm^1.5, Hertz constant in N = c_h δ^1.5 (1 N/mm^1.5 = 10^4.5 N/m^1.5).
    g : dimensionless, minor/major semi-axis ratio (≤ 1), as in REFERENCE.md.
    b_over_a : dimensionless, b/a (> 1 when the patch is wider than long).
    ellip_k, ellip_e : dimensionless, K(k) and E(k) with k² = 1 − g².
    normal_force : N, the load the patch was computed for.
    """

    a: float
    b: float
    p0: float
    approach: float
    c_h: float
    g: float
    b_over_a: float
    ellip_k: float
    ellip_e: float
    normal_force: float

    @property
    def area(self):
        """Patch area πab, mm²."""
        return np.pi * self.a * self.b

    @property
    def c_h_si(self):
        """Hertz constant in N/m^1.5 (for comparison with literature values ~1e11)."""
        return self.c_h * 1e3**1.5

    def pressure(self, x, y):
        """Hertz pressure p0 √(1 − x²/a² − y²/b²), MPa, zero outside the patch.

        x, y : float or array_like, mm, in the patch frame (x along rolling).
        Works for a scalar patch only (x, y broadcast against each other).
        """
        q = 1.0 - (np.asarray(x) / self.a) ** 2 - (np.asarray(y) / self.b) ** 2
        return self.p0 * np.sqrt(np.maximum(q, 0.0))


def hertz(A, B, normal_force, e_modulus=210000.0, poisson=0.3):
    """Hertz elliptical contact for the gap h = A x² + B y².

    Parameters
    ----------
    A : float or array_like, 1/mm
        Gap coefficient along rolling, ½(1/R_wx + 1/R_rx), > 0.
    B : float or array_like, 1/mm
        Lateral gap coefficient, ½(1/R_wy + 1/R_ry), > 0.
    normal_force : float or array_like, N, > 0.
    e_modulus : float, MPa
        Young's modulus of both bodies (same material), default 210000 (steel).
    poisson : float, dimensionless
        Poisson's ratio of both bodies, default 0.3.

    Returns
    -------
    HertzPatch
        Scalar fields for scalar input, otherwise ndarrays of the broadcast shape.

    Raises
    ------
    ValueError
        For non-positive A, B, force or modulus, ν outside [0, 0.5), or a patch more
        elongated than G_MIN.
    """
    if np.ndim(A) == 0 and np.ndim(B) == 0 and np.ndim(normal_force) == 0:
        return _hertz_scalar(float(A), float(B), float(normal_force),
                             float(e_modulus), float(poisson))
    A_, B_, n_ = np.broadcast_arrays(
        np.asarray(A, dtype=float), np.asarray(B, dtype=float),
        np.asarray(normal_force, dtype=float),
    )
    scalar = A_.ndim == 0
    if np.any(~(A_ > 0.0)) or np.any(~(B_ > 0.0)):
        raise ValueError("Hertz: curvature coefficients A and B must be > 0 (1/mm); "
                         "a flat or concave-dominated gap has no elliptical patch")
    if np.any(~(n_ > 0.0)):
        raise ValueError("Hertz: normal_force must be > 0 N (no contact otherwise)")
    if not e_modulus > 0.0:
        raise ValueError("Hertz: e_modulus must be > 0 MPa")
    if not 0.0 <= poisson < 0.5:
        raise ValueError("Hertz: poisson must lie in [0, 0.5)")

    e_star = e_modulus / (2.0 * (1.0 - poisson**2))  # MPa, two equal bodies
    lo = np.minimum(A_, B_)
    hi = np.maximum(A_, B_)
    g, kk, ee = shape_factors(lo / hi)
    rho = 2.0 / (A_ + B_)  # mm
    sqrt_g = np.sqrt(g)
    c = np.cbrt(3.0 * n_ * rho * ee / (4.0 * np.pi * e_star * sqrt_g))  # mm, √(ab)
    major = c / sqrt_g
    minor = c * sqrt_g
    # the longer semi-axis lies along the smaller curvature
    a = np.where(A_ <= B_, major, minor)
    b = np.where(A_ <= B_, minor, major)
    p0 = 3.0 * n_ / (2.0 * np.pi * a * b)
    approach = 2.0 * minor**2 * kk / (rho * ee)
    c_h = (np.sqrt(2.0) * np.pi / 3.0) * e_star * np.sqrt(rho) * np.sqrt(ee) / (kk**1.5 * g)
    fields = dict(a=a, b=b, p0=p0, approach=approach, c_h=c_h, g=g, b_over_a=b / a,
                  ellip_k=kk, ellip_e=ee, normal_force=n_)
    if scalar:
        fields = {k: float(v) for k, v in fields.items()}
    return HertzPatch(**fields)


def _hertz_scalar(A, B, n, e_modulus, poisson):
    """hertz() for Python floats: same formulas with math, ~10x less overhead."""
    if not (A > 0.0 and B > 0.0):
        raise ValueError("Hertz: curvature coefficients A and B must be > 0 (1/mm); "
                         "a flat or concave-dominated gap has no elliptical patch")
    if not n > 0.0:
        raise ValueError("Hertz: normal_force must be > 0 N (no contact otherwise)")
    if not e_modulus > 0.0:
        raise ValueError("Hertz: e_modulus must be > 0 MPa")
    if not 0.0 <= poisson < 0.5:
        raise ValueError("Hertz: poisson must lie in [0, 0.5)")
    e_star = e_modulus / (2.0 * (1.0 - poisson**2))  # MPa
    g, kk, ee = shape_factors(min(A, B) / max(A, B))
    rho = 2.0 / (A + B)  # mm
    sqrt_g = math.sqrt(g)
    c = (3.0 * n * rho * ee / (4.0 * math.pi * e_star * sqrt_g)) ** (1.0 / 3.0)  # mm
    major, minor = c / sqrt_g, c * sqrt_g
    a, b = (major, minor) if A <= B else (minor, major)
    return HertzPatch(
        a=a, b=b, p0=3.0 * n / (2.0 * math.pi * a * b),
        approach=2.0 * minor**2 * kk / (rho * ee),
        c_h=(math.sqrt(2.0) * math.pi / 3.0) * e_star * math.sqrt(rho * ee) / (kk**1.5 * g),
        g=g, b_over_a=b / a, ellip_k=kk, ellip_e=ee, normal_force=n,
    )


def normal_force_from_approach(approach, c_h):
    """Hertz normal force N = c_h δ^1.5, zero where δ ≤ 0 (loss of contact).

    approach : float or array_like, mm.   c_h : float or array_like, N/mm^1.5.
    Returns N (float for scalar input).
    """
    d = np.maximum(np.asarray(approach, dtype=float), 0.0)
    out = np.asarray(c_h, dtype=float) * d**1.5
    return float(out) if out.ndim == 0 else out


def approach_from_normal_force(normal_force, c_h):
    """Inverse of normal_force_from_approach: δ = (N / c_h)^(2/3), mm; 0 for N ≤ 0.

    normal_force : float or array_like, N.   c_h : float or array_like, N/mm^1.5, > 0.
    """
    n = np.maximum(np.asarray(normal_force, dtype=float), 0.0)
    out = (n / np.asarray(c_h, dtype=float)) ** (2.0 / 3.0)
    return float(out) if out.ndim == 0 else out
