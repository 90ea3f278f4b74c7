"""The strip method of normal contact (crossgauge.contact.normal) against outside truths:
Hertz theory for elliptic gaps (REFERENCE section 3, Johnson 1985 ch. 4), and the
boundary-element solution of the elastic half-space (Kalker 1990, Love 1929 influence
coefficients) for gaps with two minima, where Hertz does not apply."""

import numpy as np
import pytest

from crossgauge.contact import hertz
from crossgauge.contact.normal import bem_normal, strip_normal

E, NU = 210000.0, 0.3
E_STAR = E / (2 * (1 - NU**2))


@pytest.mark.parametrize("r_lat", [13.0, 80.0, 300.0, 2000.0])
def test_strip_method_is_hertz_for_an_elliptic_gap(r_lat):
    # wheel radius 460 mm rolling, lateral radii from the rail's gauge corner (13 mm) to
    # a nearly flat crown: A/B from 0.03 to 4.3. Hertz: N, p0, a, b for the same approach.
    A, B = 0.5 / 460.0, 0.5 / r_lat
    hp = hertz(A, B, 89000.0)
    ds = hp.b / 100.0
    m = 401
    y = (np.arange(m) - m // 2) * ds
    r = strip_normal((B * y**2)[None, :], np.full((1, m), A), ds, np.array([m // 2]), np.array([A]),
                     np.array([3.0 * B]), np.array([hp.approach]), E_STAR)
    assert r["N"][0, 0] == pytest.approx(89000.0, rel=5e-3)
    assert 1.5 * r["N"][0, 0] / (np.pi * r["a"][0, 0] * r["b"][0, 0]) == pytest.approx(hp.p0, rel=5e-3)
    assert r["p0"][0, 0] == pytest.approx(hp.p0, rel=5e-3)
    assert r["a"][0, 0] == pytest.approx(hp.a, rel=5e-3)
    assert r["b"][0, 0] == pytest.approx(hp.b, rel=5e-3)


def test_boundary_elements_reproduce_hertz():
    A, B = 0.5 / 460.0, 0.5 / 300.0
    hp = hertz(A, B, 89000.0)
    n = 30
    dx, dy = 2.4 * hp.a / n, 2.4 * hp.b / n
    x = (np.arange(n) - (n - 1) / 2) * dx
    y = (np.arange(n) - (n - 1) / 2) * dy
    X, Y = np.meshgrid(x, y, indexing="ij")
    p, N = bem_normal(A * X**2 + B * Y**2, dx, dy, hp.approach, E_STAR)
    assert N == pytest.approx(89000.0, rel=5e-3)
    assert p.max() == pytest.approx(hp.p0, rel=2e-2)  # the element at the centre averages p


def _two_minima_gap(y, B, sep_mm=4.0, step_mm=0.02):
    """A lateral gap with two minima sep_mm either side of 0, the second step_mm higher:
    the wheel's hollow over a crown, two patches that merge as the load grows."""
    return np.minimum(B * (y - sep_mm) ** 2, B * (y + sep_mm) ** 2 + step_mm)


@pytest.mark.parametrize("delta", [0.02, 0.05, 0.1, 0.15])
def test_two_patches_against_boundary_elements(delta):
    A, B = 0.5 / 460.0, 0.5 / 300.0
    ds = 0.1
    y = np.arange(-15.0, 15.0, ds)
    f = _two_minima_gap(y, B)
    jc = int(np.argmin(f))
    r = strip_normal(f[None, :], np.full((1, y.size), A), ds, np.array([jc]), np.array([A]), np.array([B]),
                     np.array([delta]), E_STAR)
    xx = np.linspace(-12.0, 12.0, 48)
    yb = y[::5]
    X, Y = np.meshgrid(xx, yb, indexing="ij")
    p, N_bem = bem_normal(A * X**2 + _two_minima_gap(Y, B), xx[1] - xx[0], 5 * ds, delta, E_STAR)
    # measured, strip against boundary elements, at δ = 0.02/0.03/0.04/0.05/0.07/0.1/0.15 mm:
    # -0.2/-4.6/-10.9/-11.0/-4.3/+2.3/+2.8 %. The largest errors come where the second
    # minimum (0.02 mm higher) comes into contact: the strip method's virtual
    # interpenetration (about half the approach, as Kik-Piotrowski's 0.55) lets it touch
    # only from δ ~ 0.04 mm, the elastic half-space a little earlier. 12 % bounds that.
    assert r["N"][0, 0] == pytest.approx(N_bem, rel=0.12)


def test_second_patch_takes_load_continuously():
    # as the approach grows past the step between the minima, the load grows without a
    # jump: N(δ) is smooth, and above the step it exceeds the one-minimum (Hertz) load
    A, B = 0.5 / 460.0, 0.5 / 300.0
    ds = 0.1
    y = np.arange(-15.0, 15.0, ds)
    f = _two_minima_gap(y, B)
    single = B * (y - 4.0) ** 2
    deltas = np.linspace(0.01, 0.2, 40)
    jc = np.array([int(np.argmin(f))])
    two = strip_normal(f[None, :], np.full((1, y.size), A), ds, jc, np.array([A]), np.array([B]), deltas, E_STAR)["N"][0]
    one = strip_normal(single[None, :], np.full((1, y.size), A), ds, jc, np.array([A]), np.array([B]), deltas,
                       E_STAR)["N"][0]
    hz = np.array([hertz(A, B, 1.0).c_h * d**1.5 for d in deltas])
    np.testing.assert_allclose(one, hz, rtol=5e-3)  # one minimum: Hertz
    assert np.all(np.diff(two) > 0)
    ratio = np.diff(np.log(two)) / np.diff(np.log(deltas))  # local exponent of N(δ)
    assert ratio.max() < 3.0  # engagement raises the exponent gradually (Hertz: 1.5)
    assert two[-1] > 1.2 * one[-1]  # the second minimum carries its share (measured 1.26x)


@pytest.mark.parametrize("nx, ny, dx, dy", [(7, 5, 0.1, 0.05), (12, 9, 0.031, 0.047)])
def test_grid_influence_is_the_pairwise_love_integral(nx, ny, dx, dy):
    """The influence matrix built from the cells' index differences equals Love's
    rectangle integral evaluated for every pair of cell centres, for the whole grid and
    for a subset of cells."""
    from crossgauge.contact.normal import _grid_influence, _rect_influence

    X, Y = np.meshgrid(np.arange(nx) * dx, np.arange(ny) * dy, indexing="ij")
    xs, ys = X.ravel(), Y.ravel()
    C = _rect_influence(xs[:, None] - xs[None, :], ys[:, None] - ys[None, :], 0.5 * dx, 0.5 * dy)
    np.testing.assert_allclose(_grid_influence(nx, ny, dx, dy), C, rtol=1e-11, atol=1e-14)
    cells = np.sort(np.random.default_rng(0).choice(nx * ny, nx * ny // 2, replace=False))
    np.testing.assert_allclose(_grid_influence(nx, ny, dx, dy, cells), C[np.ix_(cells, cells)],
                               rtol=1e-11, atol=1e-14)
