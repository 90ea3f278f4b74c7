"""Hertz contact against outside truths: REFERENCE.md worked and published cases, Johnson's
sphere formulas, Johnson's ellipse relations via scipy's elliptic integrals, equilibrium."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import dblquad
from scipy.optimize import brentq
from scipy.special import ellipe, ellipk

from crossgauge.contact import (
    approach_from_normal_force,
    hertz,
    normal_force_from_approach,
    shape_factors,
)

STEEL_E = 210000.0  # MPa
STEEL_NU = 0.3
MM15_TO_M15 = 1e3**1.5  # N/mm^1.5 -> N/m^1.5


def rel(x, ref):
    return abs(x / ref - 1.0)


def test_reference_worked_case():
    # 460 mm rolling radius on a 300 mm crown, cylindrical tread, 89 kN (REFERENCE.md §3)
    p = hertz(0.5 / 460.0, 0.5 / 300.0, 89000.0, STEEL_E, STEEL_NU)
    assert rel(p.b_over_a, 0.7522) < 5e-3
    assert rel(p.a, 6.889) < 5e-3
    assert rel(p.b, 5.182) < 5e-3
    assert rel(p.p0, 1190.0) < 5e-3
    assert rel(p.approach, 0.0963) < 5e-3
    assert rel(p.c_h * MM15_TO_M15, 9.41e10) < 5e-3
    assert rel(p.c_h_si, 9.41e10) < 5e-3


def test_reference_published_case():
    g_mod, nu = 82000.0, 0.28
    p = hertz(8.4642e-4, 2.40616e-3, 82000.0, 2.0 * g_mod * (1.0 + nu), nu)
    assert rel(p.a, 8.0) < 5e-3
    assert rel(p.b, 4.0) < 5e-3
    assert rel(p.approach, 0.09267) < 5e-3
    assert rel(p.p0, 1223.5) < 5e-3


@pytest.mark.parametrize("radius, force", [(50.0, 1000.0), (300.0, 89000.0), (1e4, 5e5)])
def test_sphere_limit_johnson(radius, force):
    # Johnson, Contact Mechanics §4.2: a = (3PR/(4E*))^(1/3), δ = a²/R, p0 = 3P/(2πa²),
    # P = (4/3) E* √R δ^1.5, with 1/E* = Σ(1−ν²)/E and the relative radius R = 1/(2A).
    e_star = 1.0 / (2.0 * (1.0 - STEEL_NU**2) / STEEL_E)
    a_ref = (3.0 * force * radius / (4.0 * e_star)) ** (1.0 / 3.0)
    curv = 1.0 / (2.0 * radius)
    p = hertz(curv, curv, force, STEEL_E, STEEL_NU)
    assert rel(p.a, a_ref) < 1e-12 and rel(p.b, a_ref) < 1e-12
    assert rel(p.approach, a_ref**2 / radius) < 1e-12
    assert rel(p.p0, 3.0 * force / (2.0 * math.pi * a_ref**2)) < 1e-12
    assert rel(p.c_h, 4.0 / 3.0 * e_star * math.sqrt(radius)) < 1e-12
    # continuity: a hair away from the sphere the solver must not jump
    q = hertz(curv * (1 + 1e-9), curv, force, STEEL_E, STEEL_NU)
    assert rel(q.a, a_ref) < 1e-8 and rel(q.b, a_ref) < 1e-8


@pytest.mark.parametrize("A, B", [(1e-4, 1e-2), (1e-3, 1.2e-3), (5e-3, 1e-3), (2e-5, 3e-2),
                                  (1e-6, 1.0)])
def test_johnson_ellipse_relations(A, B):
    # Johnson eq. (3.65)-(3.67) with the major semi-axis a' along the smaller curvature,
    # e² = 1 − (b'/a')², evaluated with scipy's ellipk/ellipe (parameter m = e²):
    # A' = p0 b'/(E* a'² e²)(K − E), B' = p0 b'/(E* a'² e²)((a'/b')² E − K), δ = p0 b' K / E*.
    force = 50000.0
    e_star = STEEL_E / (2.0 * (1.0 - STEEL_NU**2))
    p = hertz(A, B, force, STEEL_E, STEEL_NU)
    major, minor = max(p.a, p.b), min(p.a, p.b)
    m = 1.0 - (minor / major) ** 2
    kk, ee = ellipk(m), ellipe(m)
    pre = p.p0 * minor / (e_star * major**2 * m)
    assert rel(pre * (kk - ee), min(A, B)) < 1e-7
    assert rel(pre * ((major / minor) ** 2 * ee - kk), max(A, B)) < 1e-7
    assert rel(p.p0 * minor * kk / e_star, p.approach) < 1e-9
    # the longer axis lies along the smaller curvature
    assert (p.a >= p.b) == (A <= B)
    # equilibrium (also Johnson): P = (2/3) π a b p0
    assert rel(2.0 / 3.0 * math.pi * p.a * p.b * p.p0, force) < 1e-12


def test_pressure_integrates_to_normal_force():
    p = hertz(0.5 / 460.0, 0.5 / 300.0, 89000.0)
    total, _ = dblquad(
        lambda y, x: p.pressure(x, y),
        -p.a, p.a,
        lambda x: -p.b * math.sqrt(max(0.0, 1 - (x / p.a) ** 2)),
        lambda x: p.b * math.sqrt(max(0.0, 1 - (x / p.a) ** 2)),
        epsabs=1e-6, epsrel=1e-9,
    )
    assert rel(total, 89000.0) < 1e-6
    assert p.pressure(0.0, 0.0) == pytest.approx(p.p0)
    assert p.pressure(p.a * 1.01, 0.0) == 0.0


def _exact_g(ratio):
    """Independent root of the REFERENCE shape equation, scipy ellipk/ellipe + brentq."""
    def f(g):
        m = 1.0 - g * g
        kk, ee = ellipk(m), ellipe(m)
        return (kk - ee) / (ee / g**2 - kk) - ratio
    return brentq(f, 1e-6, 1.0 - 1e-9, xtol=1e-15, rtol=1e-15)


@pytest.mark.parametrize("ratio", np.concatenate([np.logspace(-5, -1e-4, 25), [0.5, 0.99]]))
def test_shape_root_against_independent_brentq(ratio):
    g, kk, ee = shape_factors(ratio)
    assert rel(g, _exact_g(ratio)) < 1e-9
    m = 1.0 - g * g
    assert rel(kk, ellipk(m)) < 1e-10
    assert rel(ee, ellipe(m)) < 1e-12


def test_very_elongated_patch():
    # g ~ 1e-3 must still be solved; ratio for g = 1e-3 from the defining equation
    g_true = 1e-3
    m = 1.0 - g_true**2
    ratio = (ellipk(m) - ellipe(m)) / (ellipe(m) / g_true**2 - ellipk(m))
    g, _, _ = shape_factors(ratio)
    assert rel(g, g_true) < 1e-8
    p = hertz(ratio * 1e-2, 1e-2, 1e4)
    assert rel(p.b_over_a, g_true) < 1e-8


def test_vectorised_matches_scalar():
    A = np.array([1e-4, 1e-3, 1.087e-3, 5e-3, 2e-3])
    B = np.array([1e-2, 1e-3, 1.667e-3, 1e-3, 2e-3 * (1 + 1e-12)])
    N = np.array([1e3, 2e4, 89e3, 1e5, 5e4])
    pv = hertz(A, B, N)
    for i in range(len(A)):
        ps = hertz(float(A[i]), float(B[i]), float(N[i]))
        for field in ("a", "b", "p0", "approach", "c_h"):
            assert getattr(pv, field)[i] == pytest.approx(getattr(ps, field), rel=1e-14)


def test_force_approach_inverse():
    p = hertz(0.5 / 460.0, 0.5 / 300.0, 89000.0)
    assert rel(normal_force_from_approach(p.approach, p.c_h), 89000.0) < 1e-12
    assert rel(approach_from_normal_force(89000.0, p.c_h), p.approach) < 1e-12
    assert normal_force_from_approach(-0.01, p.c_h) == 0.0
    np.testing.assert_array_equal(normal_force_from_approach(np.array([-1.0, 0.0]), 1.0), 0.0)


@pytest.mark.parametrize("args", [(0.0, 1e-3, 1e4), (1e-3, -1e-3, 1e4), (1e-3, 1e-3, 0.0),
                                  (1e-3, 1e-3, -5.0), (float("nan"), 1e-3, 1e4)])
def test_invalid_inputs_raise_value_error(args):
    with pytest.raises(ValueError):
        hertz(*args)


def test_too_elongated_raises():
    with pytest.raises(ValueError, match="elongated"):
        hertz(1e-14, 1.0, 1e4)


curv = st.floats(1e-5, 1e-1)
force = st.floats(10.0, 1e6)


@settings(max_examples=60, deadline=None)
@given(curv, curv, force, st.floats(1.1, 50.0))
def test_scaling_with_force(A, B, n, factor):
    p1 = hertz(A, B, n)
    p2 = hertz(A, B, n * factor)
    s13 = factor ** (1.0 / 3.0)
    assert rel(p2.a, p1.a * s13) < 1e-10
    assert rel(p2.b, p1.b * s13) < 1e-10
    assert rel(p2.p0, p1.p0 * s13) < 1e-10
    assert rel(p2.approach, p1.approach * s13**2) < 1e-10
    assert rel(p2.c_h, p1.c_h) < 1e-10


@settings(max_examples=60, deadline=None)
@given(curv, curv, force)
def test_swapping_curvatures_swaps_axes(A, B, n):
    p = hertz(A, B, n)
    q = hertz(B, A, n)
    assert rel(q.a, p.b) < 1e-12 and rel(q.b, p.a) < 1e-12
    assert rel(q.p0, p.p0) < 1e-12 and rel(q.approach, p.approach) < 1e-12


def test_vectorised_shape_root_against_independent_brentq():
    ratios = np.logspace(-5, -1e-5, 40)
    g, kk, ee = shape_factors(ratios)
    g_ref = np.array([_exact_g(r) for r in ratios])
    np.testing.assert_allclose(g, g_ref, rtol=1e-9, atol=0)
    np.testing.assert_allclose(kk, ellipk(1 - g**2), rtol=1e-10)
    np.testing.assert_allclose(ee, ellipe(1 - g**2), rtol=1e-12)
