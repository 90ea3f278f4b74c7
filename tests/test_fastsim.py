"""FASTSIM and Kalker coefficients against outside truths: Kalker linear theory, Coulomb
saturation μN, the closed-form strip solution of the simplified theory, the REFERENCE table
and Kalker's a/b → 0 asymptotes."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from crossgauge.contact import fastsim, kalker_coefficients, linear_theory
from crossgauge.contact.kalker import KALKER_TABLE_AB, KALKER_TABLE_BA

G = 80000.0  # MPa
NU = 0.28
N = 80000.0  # N
UNLIMITED_MU = 1e6

SHAPES = [(2.0, 10.0), (3.0, 6.0), (5.0, 5.0), (6.0, 4.0), (8.0, 2.0), (10.0, 1.5)]  # a, b mm


def rel(x, ref):
    return abs(x / ref - 1.0)


# ---- Kalker table ----------------------------------------------------------------------

def test_table_nodes_reproduced():
    # a few cells straight from REFERENCE.md (a/b half and b/a half)
    assert kalker_coefficients(0.5, 1.0, 0.25) == pytest.approx((3.62, 3.01, 0.929), abs=1e-12)
    assert kalker_coefficients(1.0, 1.0, 0.5) == pytest.approx((5.20, 3.98, 1.63), abs=1e-12)
    assert kalker_coefficients(1.0, 0.3, 0.0) == pytest.approx((5.57, 5.57, 3.79), abs=1e-12)
    assert kalker_coefficients(10.0, 1.0, 0.5) == pytest.approx((12.9, 16.0, 18.0), abs=1e-12)
    assert kalker_coefficients(0.1, 1.0, 0.0) == pytest.approx((2.51, 2.51, 0.334), abs=1e-12)
    for row in KALKER_TABLE_AB:
        for j, nu in enumerate((0.0, 0.25, 0.5)):
            got = kalker_coefficients(row[0], 1.0, nu)
            assert got == pytest.approx((row[1 + j], row[4 + j], row[7 + j]), abs=1e-12)
    for row in KALKER_TABLE_BA:
        for j, nu in enumerate((0.0, 0.25, 0.5)):
            got = kalker_coefficients(1.0, row[0], nu)
            assert got == pytest.approx((row[1 + j], row[4 + j], row[7 + j]), abs=1e-12)


def test_table_physics():
    # Kalker: for ν = 0, C11 = C22 (decoupled directions) on every row
    for ab in np.linspace(0.1, 10.0, 37):
        c11, c22, _ = kalker_coefficients(ab, 1.0, 0.0)
        assert c11 == pytest.approx(c22, abs=1e-12)
    # Kalker's asymptote a/b → 0: C11 → π²/(4(1−ν)), C22 → π²/4; the a/b = 0.1 row is within 3%
    for nu in (0.0, 0.25, 0.5):
        c11, c22, _ = kalker_coefficients(0.1, 1.0, nu)
        assert rel(c11, math.pi**2 / (4.0 * (1.0 - nu))) < 0.03
        assert rel(c22, math.pi**2 / 4.0) < 0.03


def test_interpolation_between_rows_and_in_nu():
    # midway in s between a/b = 0.5 and 0.6, and midway in ν between 0 and 0.25
    c11, _, _ = kalker_coefficients(0.55, 1.0, 0.125)
    assert c11 == pytest.approx(0.25 * (2.88 + 2.98 + 3.62 + 3.72), abs=1e-12)
    # the table rises with a/b (except C11 at ν = 0.5, which dips 4.85 → 4.80 over
    # a/b = 0.1 … 0.3 in Kalker's table); piecewise-linear interpolation keeps that
    ab = np.concatenate([np.linspace(0.1, 1.0, 50), 1.0 / np.linspace(0.99, 0.1, 50)])
    for nu in (0.0, 0.1, 0.25, 0.3, 0.5):
        c11, c22, c23 = kalker_coefficients(ab, np.ones_like(ab), nu)
        assert np.all(np.diff(c22) >= 0.0) and np.all(np.diff(c23) >= 0.0)
        if nu <= 0.3:
            assert np.all(np.diff(c11) >= 0.0)


def test_kalker_out_of_range():
    assert kalker_coefficients(0.05, 1.0, 0.3) == kalker_coefficients(0.1, 1.0, 0.3)  # clamped
    with pytest.raises(ValueError):
        kalker_coefficients(0.05, 1.0, 0.3, strict=True)
    with pytest.raises(ValueError):
        kalker_coefficients(1.0, 1.0, 0.6)
    with pytest.raises(ValueError):
        kalker_coefficients(0.0, 1.0, 0.3)


# ---- linear limit -------------------------------------------------------------------------

@pytest.mark.parametrize("a, b", SHAPES)
@pytest.mark.parametrize("pressure", ["parabolic", "elliptic"])
def test_pure_longitudinal_matches_linear_theory(a, b, pressure):
    xi = 1e-4
    r = fastsim(a, b, N, xi, 0.0, 0.0, UNLIMITED_MU, G, NU, pressure=pressure)
    lin = linear_theory(a, b, xi, 0.0, 0.0, G, NU)
    assert rel(r.fx, lin.fx) < 0.01
    assert abs(r.fy) < 1e-9 * abs(lin.fx)
    assert r.slip_fraction == 0.0


@pytest.mark.parametrize("a, b", SHAPES)
def test_pure_lateral_matches_linear_theory(a, b):
    eta = -2e-4
    r = fastsim(a, b, N, 0.0, eta, 0.0, UNLIMITED_MU, G, NU)
    lin = linear_theory(a, b, 0.0, eta, 0.0, G, NU)
    assert rel(r.fy, lin.fy) < 0.01
    assert abs(r.fx) < 1e-9 * abs(lin.fy)
    assert r.fy > 0.0  # negative η, force opposes it


@pytest.mark.parametrize("a, b", SHAPES)
def test_spin_gives_lateral_force_of_linear_theory(a, b):
    # FASTSIM's spin flexibility L3 is chosen so that the C23 lateral force of linear
    # theory is reproduced in full adhesion; the known FASTSIM spin error (vs Kalker's exact
    # CONTACT, up to ~10-15%) shows in the partly slipping regime, which we cannot check
    # without CONTACT data. Here: sign and the linear limit, at discretisation tolerance 1%.
    phi = 1e-5  # 1/mm
    r = fastsim(a, b, N, 0.0, 0.0, phi, UNLIMITED_MU, G, NU)
    lin = linear_theory(a, b, 0.0, 0.0, phi, G, NU)
    assert lin.fy < 0.0 and r.fy < 0.0
    assert rel(r.fy, lin.fy) < 0.01
    assert abs(r.fx) < 1e-9 * abs(r.fy)
    # spin also produces a moment opposing it
    assert r.mz < 0.0


def test_linear_theory_formula():
    # Fx = −G c² C11 ξ, Fy = −G c² C22 η − G c³ C23 φ with c = √(ab), REFERENCE.md
    a, b = 6.0, 4.0
    c11, c22, c23 = kalker_coefficients(a, b, NU)
    lin = linear_theory(a, b, 1e-3, 2e-3, 3e-5, G, NU)
    c = math.sqrt(a * b)
    assert lin.fx == pytest.approx(-G * c**2 * c11 * 1e-3, rel=1e-14)
    assert lin.fy == pytest.approx(-G * c**2 * c22 * 2e-3 - G * c**3 * c23 * 3e-5, rel=1e-14)


# ---- sign, saturation -------------------------------------------------------------------

def test_sign_positive_xi_gives_negative_fx():
    assert fastsim(6.0, 4.0, N, 1e-3, 0.0, 0.0, 0.3, G, NU).fx < 0.0
    assert fastsim(6.0, 4.0, N, -1e-3, 0.0, 0.0, 0.3, G, NU).fx > 0.0
    assert fastsim(6.0, 4.0, N, 0.0, 1e-3, 0.0, 0.3, G, NU).fy < 0.0


@pytest.mark.parametrize("pressure", ["parabolic", "elliptic"])
@pytest.mark.parametrize("a, b", [(3.0, 6.0), (6.0, 4.0), (9.0, 2.0)])
@pytest.mark.parametrize("xi, eta", [(0.2, 0.0), (0.0, -0.2), (0.15, 0.1)])
def test_large_creepage_saturates_at_mu_n(pressure, a, b, xi, eta):
    mu = 0.35
    r = fastsim(a, b, N, xi, eta, 0.0, mu, G, NU, pressure=pressure)
    assert rel(math.hypot(r.fx, r.fy), mu * N) < 0.01
    # the saturated force points against the creepage
    assert r.fx * xi <= 0.0 and r.fy * eta <= 0.0
    assert r.slip_fraction > 0.95


@pytest.mark.parametrize("a, b", [(3.0, 6.0), (6.0, 4.0)])
def test_full_slip_force_opposes_creepage_direction(a, b):
    # Coulomb: in full slip the force opposes the slip, i.e. the creepage. FASTSIM meets this
    # only where L1 = L2 (C11 = C22, i.e. ν = 0); for ν > 0 its slip direction leans towards
    # (C11 ξ, C22 η), a known artefact of the simplified theory, so the check uses ν = 0.
    xi, eta, mu = 0.15, 0.1, 0.35
    r = fastsim(a, b, N, xi, eta, 0.0, mu, G, 0.0)
    assert rel(math.hypot(r.fx, r.fy), mu * N) < 0.01
    assert abs(math.atan2(r.fy, r.fx) - math.atan2(-eta, -xi)) < 0.01  # rad


def test_force_is_monotone_in_creepage_and_bounded():
    xis = np.linspace(0.0, 0.02, 21)
    fx = [fastsim(6.0, 4.0, N, x, 0.0, 0.0, 0.3, G, NU).fx for x in xis]
    assert np.all(np.diff(fx) <= 0.0)
    assert np.all(np.abs(fx) <= 0.3 * N * (1 + 1e-12))


# ---- nonlinear regime against the closed-form simplified theory ---------------------------

def _simplified_theory_fx(a, b, normal_force, xi, mu, c11):
    """Kalker's simplified theory, pure ξ, parabolic bound, solved in closed form per strip.

    Strip of half-length s: adhesion traction (ξ/L1)(s − x) meets the bound
    k(s² − x²), k = μ·2N/(πab)/a², at x* = ε − s with ε = ξ/(L1 k); slip behind it.
    Integrated over y with scipy quad. Returns Fx on the body (N).
    """
    l1 = 8.0 * a / (3.0 * c11 * G)
    k = mu * 2.0 * normal_force / (math.pi * a * b) / a**2
    eps = xi / (l1 * k)

    def strip(y):
        s = a * math.sqrt(max(0.0, 1.0 - (y / b) ** 2))
        if eps >= 2.0 * s:
            return k * 4.0 * s**3 / 3.0
        xs = eps - s
        adhesion = (xi / l1) * (2.0 * s - eps) ** 2 / 2.0
        slipping = k * (s**2 * (xs + s) - (xs**3 + s**3) / 3.0)
        return adhesion + slipping

    total, _ = quad(strip, -b, b, epsabs=0.0, epsrel=1e-11, limit=200)
    return -total


@pytest.mark.parametrize("a, b", [(6.0, 4.0), (3.0, 7.0), (8.0, 2.0)])
@pytest.mark.parametrize("load", [0.1, 0.5, 0.9])
def test_partial_slip_matches_closed_form_strip_solution(a, b, load):
    mu = 0.3
    c11, _, _ = kalker_coefficients(a, b, NU)
    # choose ξ so that the linear force would be `load` × (3 μN): partial slip regime
    xi = load * 3.0 * mu * N / (G * a * b * c11)
    ref = _simplified_theory_fx(a, b, N, xi, mu, c11)
    r = fastsim(a, b, N, xi, 0.0, 0.0, mu, G, NU, n_x=60, n_y=60)
    assert 0.0 < abs(ref) < mu * N
    assert rel(r.fx, ref) < 0.005
    assert 0.0 < r.slip_fraction < 1.0


def test_grid_convergence():
    # combined creepage and spin in partial slip: successive refinements converge
    args = (6.0, 4.0, N, 6e-4, -4e-4, 2e-4, 0.3, G, NU)
    grids = [10, 20, 40, 80, 160]
    res = [fastsim(*args, n_x=n, n_y=n) for n in grids]
    fine = res[-1]
    errs = [math.hypot(r.fx - fine.fx, r.fy - fine.fy) / math.hypot(fine.fx, fine.fy)
            for r in res[:-1]]
    assert all(e2 < e1 for e1, e2 in zip(errs, errs[1:]))
    assert errs[-1] < 0.005  # 80 × 80 within 0.5% of 160 × 160
    assert errs[2] < 0.01  # the default 40 × 40 within 1%
    assert abs(res[-2].mz - fine.mz) < 0.01 * abs(fine.mz)


def test_map_output_shapes_and_bound():
    r = fastsim(6.0, 4.0, N, 1e-3, 5e-4, 1e-4, 0.3, G, NU, n_x=12, n_y=9, return_map=True)
    for arr in (r.x, r.y, r.tx, r.ty, r.pn, r.slip):
        assert arr.shape == (12, 9)
    assert np.all(np.hypot(r.tx, r.ty) <= 0.3 * r.pn * (1 + 1e-12))
    area = (2 * 4.0 / 9) * (2 * np.sqrt(6.0**2 * (1 - (r.y[0] / 4.0) ** 2)) / 12)
    assert np.sum(r.pn * area) == pytest.approx(N, rel=1e-12)
    assert r.fx == pytest.approx(np.sum(r.tx * area), rel=1e-12)


@pytest.mark.parametrize("kwargs", [dict(a=0.0), dict(normal_force=0.0), dict(mu=-0.1),
                                    dict(shear_modulus=0.0), dict(pressure="flat"),
                                    dict(n_x=1)])
def test_fastsim_invalid_inputs(kwargs):
    base = dict(a=6.0, b=4.0, normal_force=N, xi=1e-3, eta=0.0, phi=0.0, mu=0.3,
                shear_modulus=G, poisson=NU)
    base.update(kwargs)
    with pytest.raises(ValueError):
        fastsim(**base)


@pytest.mark.parametrize("pressure, peak_factor", [("parabolic", 2.0 / math.pi),
                                                   ("elliptic", 1.5 / math.pi)])
def test_pressure_distribution_peak(pressure, peak_factor):
    # the grid pressure is the stated law: peak 2N/(πab) (Kalker parabolic) or 3N/(2πab)
    # (Hertz); grid normalisation to ΣpΔA = N changes it only by the quadrature error
    a, b = 6.0, 4.0
    r = fastsim(a, b, N, 0.0, 0.0, 0.0, 0.3, G, NU, n_x=41, n_y=41, pressure=pressure,
                return_map=True)
    assert rel(r.pn.max(), peak_factor * N / (a * b)) < 0.01
    assert r.fx == 0.0 and r.fy == 0.0


def test_kalker_scalar_and_array_paths_agree():
    ab = np.concatenate([np.linspace(0.05, 1.0, 97), 1.0 / np.linspace(0.999, 0.05, 97)])
    for nu in (0.0, 0.1, 0.25, 0.33, 0.5):
        vec = np.array(kalker_coefficients(ab, np.ones_like(ab), nu)).T
        sca = np.array([kalker_coefficients(float(q), 1.0, nu) for q in ab])
        np.testing.assert_allclose(sca, vec, rtol=1e-13, atol=0)


def test_zero_friction_gives_no_force():
    r = fastsim(6.0, 4.0, N, 1e-3, 1e-3, 1e-4, 0.0, G, NU)
    assert (r.fx, r.fy, r.mz, r.slip_fraction) == (0.0, 0.0, 0.0, 1.0)
