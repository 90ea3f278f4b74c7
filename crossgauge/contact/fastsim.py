"""Kalker's FASTSIM (simplified theory) for tangential rolling contact, and linear theory.

Frame and sign convention (Kalker's)
------------------------------------
x along rolling (the direction the contact point travels over the bodies, so material
enters the patch at the leading edge x = +a(y) and leaves at x = −a(y)), y lateral, z the
normal. Creepages are those of the body the forces act on (the wheel, Kalker's body 1)
relative to the other, divided by the rolling speed: ξ longitudinal and η lateral
(dimensionless), φ spin (1/mm). The returned forces are the creep forces exerted ON that
body; they oppose the creepage. In linear theory (Kalker):

    Fx = −G c² C11 ξ,     Fy = −G c² C22 η − G c³ C23 φ,     c = √(ab),

so a positive ξ gives a negative Fx. Mz is the moment about the patch centre (z axis),
Mz = ∫∫ (x t_y − y t_x) dA with t the traction on the same body.

Method (REFERENCE.md section 3)
-------------------------------
Flexibilities L1 = 8a/(3 C11 G), L2 = 8a/(3 C22 G), L3 = π a √(a/b) / (4 C23 G) (mm/MPa)
with Kalker's coefficients; the patch is cut into n_y strips of equal width in y, each strip
into n_x elements of equal length. Along each strip the traction is marched from the leading
edge (where it is zero) to the trailing edge, adding (ξ/L1 − φ y/L3, η/L2 + φ x/L3)·Δx per
step; wherever its magnitude exceeds the traction bound μ p_n it is scaled back to the bound
(slip). Tractions are sampled at element centres and the x-integral of the spin term is taken
exactly over each step, so in full adhesion the sampled tractions are exact and the forces
reproduce linear theory up to the O(n⁻²) quadrature error. The discrete normal pressure is
rescaled so that its grid sum equals N exactly, which makes the saturated force exactly μN.
All strips are processed at once with numpy; the only Python loop is over the n_x steps.

FASTSIM on the real patch (`fastsim_strips`)
--------------------------------------------
The same march on the strips of a non-elliptic patch as the strip normal method leaves
them (`normal.strip_normal(..., return_strips=True)`): strip j at lateral position y_j
(from the patch's first-touch point), half-length L_j along rolling, semi-elliptic
pressure p_j sqrt(1 − x²/L_j²); the forces of all strips summed. The flexibilities are
those of the patch's equivalent ellipse (a, b) with Kalker's coefficients of a/b, one set
per patch (Kik & Piotrowski 1996): on an elliptic patch this is `fastsim` with the
semi-elliptic bound, so small creepages give Kalker's linear theory and large ones μN.
Its linear limit in closed form (the contact tables' creep shape factors k2, k3, used by
the time loop) is in normal.py's docstring.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple, Optional

import numpy as np

from crossgauge.contact.kalker import kalker_coefficients

__all__ = ["FastsimResult", "LinearCreepForces", "fastsim", "fastsim_strips", "linear_theory"]


class LinearCreepForces(NamedTuple):
    """Kalker linear-theory creep forces on the body with the given creepages.

    fx : N, longitudinal.   fy : N, lateral.
    """

    fx: float
    fy: float


@dataclass(frozen=True)
class FastsimResult:
    """FASTSIM creep forces on the body with the given creepages (see module docstring).

    fx : N, longitudinal force.
    fy : N, lateral force.
    mz : N·mm, spin moment about the patch centre.
    slip_fraction : dimensionless, share of the patch area in slip (0 = full adhesion).
    x, y : ndarray (n_x, n_y), mm, element centres (None unless return_map=True);
        row i is the i-th element from the leading edge, column j the j-th strip from y = −b.
    tx, ty : ndarray (n_x, n_y), MPa, tangential tractions on the body (None unless mapped).
    pn : ndarray (n_x, n_y), MPa, normal pressure used for the traction bound (or None).
    slip : ndarray (n_x, n_y) of bool, True where the element slips (or None).
    """

    fx: float
    fy: float
    mz: float
    slip_fraction: float
    x: Optional[np.ndarray] = None
    y: Optional[np.ndarray] = None
    tx: Optional[np.ndarray] = None
    ty: Optional[np.ndarray] = None
    pn: Optional[np.ndarray] = None
    slip: Optional[np.ndarray] = None


class _UnitGrid(NamedTuple):
    x: np.ndarray  # (n_x, n_y) element centres / a
    y: np.ndarray  # (n_y,) strip centres / b
    step: np.ndarray  # (n_x, n_y) march step / a
    x_mid: np.ndarray  # (n_x, n_y) mean x over the step / a
    area: np.ndarray  # (n_y,) element area / (ab)
    pn: np.ndarray  # (n_x, n_y) pressure shape, scaled so that sum(pn * area) = 1


@lru_cache(maxsize=32)
def _unit_grid(n_x, n_y, pressure):
    """Grid on the unit disc, scaled per call by a, b: the geometry only depends on the
    grid size, and building it each call was most of FASTSIM's cost."""
    dy = 2.0 / n_y
    y = -1.0 + (np.arange(n_y) + 0.5) * dy
    half = np.sqrt(1.0 - y**2)  # strip half-lengths / a
    dx = 2.0 * half / n_x
    x = half - (np.arange(n_x)[:, None] + 0.5) * dx
    x_prev = np.vstack([half[None, :], x[:-1]])  # previous sample (leading edge for i = 0)
    q = np.maximum(1.0 - x**2 - y**2, 0.0)
    pn = q if pressure == "parabolic" else np.sqrt(q)
    area = dx * dy
    pn = pn / np.sum(pn * area)
    grid = _UnitGrid(x, y, x_prev - x, 0.5 * (x_prev + x), area, pn)
    for arr in grid:
        arr.setflags(write=False)  # shared between calls
    return grid


def _flexibilities(a, b, c11, c22, c23, shear_modulus):
    """Kalker's FASTSIM flexibilities L1, L2, L3 (mm/MPa) of the ellipse a, b (mm)."""
    l1 = 8.0 * a / (3.0 * c11 * shear_modulus)
    l2 = 8.0 * a / (3.0 * c22 * shear_modulus)
    l3 = np.pi * a * np.sqrt(a / b) / (4.0 * c23 * shear_modulus)
    return l1, l2, l3


def _march(step, x_mid, y, bound, xi, eta, phi, l1, l2, l3, mu):
    """FASTSIM's march along every strip at once, leading edge first (row 0).

    step, x_mid : (n_x, n_y) mm, march step and mean x over it; y : (n_y,) mm strip centres;
    bound : (n_x, n_y) MPa, traction bound μ p_n. Returns the tractions ON the body
    (tx, ty, MPa, opposite to the accumulated creepage-direction traction) and the slip map.
    """
    n_x, n_y = step.shape
    # tractions as complex numbers tx + i·ty: half the numpy calls per step
    inc = step * (xi / l1 - phi * y / l3) + 1j * (step * (eta / l2 + phi / l3 * x_mid))
    trac = np.empty((n_x, n_y), dtype=complex)
    # where the bound is 0 (μ = 0, off the patch) the traction is 0: scale 0, never 0/0
    scale = np.zeros((n_x, n_y))
    live = bound > 0.0
    p = np.zeros(n_y, dtype=complex)
    mag = np.empty(n_y)
    with np.errstate(divide="ignore"):
        for k in range(n_x):
            p += inc[k]
            np.abs(p, out=mag)
            # scale back onto the bound where it is exceeded; direction is kept
            # (bound/0 = inf → 1)
            np.divide(bound[k], mag, out=scale[k], where=live[k])
            np.minimum(scale[k], 1.0, out=scale[k])
            p *= scale[k]
            trac[k] = p
    if mu == 0.0:
        trac[:] = 0.0
        scale[:] = 0.0
    return -trac.real, -trac.imag, scale < 1.0


def _check_patch(a, b, shear_modulus, poisson):
    if not (a > 0.0 and b > 0.0):
        raise ValueError("contact semi-axes a and b must be > 0 mm")
    if not shear_modulus > 0.0:
        raise ValueError("shear_modulus must be > 0 MPa")
    if not 0.0 <= poisson <= 0.5:
        raise ValueError("poisson must lie in [0, 0.5]")


def linear_theory(a, b, xi, eta, phi, shear_modulus, poisson):
    """Kalker's linear creep forces (small creepage, no slip).

    Parameters
    ----------
    a, b : float, mm
        Semi-axes along rolling and lateral.
    xi, eta : float, dimensionless
        Longitudinal and lateral creepage.
    phi : float, 1/mm
        Spin creepage.
    shear_modulus : float, MPa.
    poisson : float, dimensionless.

    Returns
    -------
    LinearCreepForces(fx, fy), N.
    """
    _check_patch(a, b, shear_modulus, poisson)
    c11, c22, c23 = kalker_coefficients(a, b, poisson)
    c2 = a * b  # mm², c = √(ab)
    fx = -shear_modulus * c2 * c11 * xi
    fy = -shear_modulus * c2 * c22 * eta - shear_modulus * c2**1.5 * c23 * phi
    return LinearCreepForces(float(fx), float(fy))


def fastsim(a, b, normal_force, xi, eta, phi, mu, shear_modulus, poisson,
            n_x=40, n_y=40, pressure="parabolic", return_map=False, coefficients=None):
    """Creep forces by Kalker's FASTSIM.

    Parameters
    ----------
    a, b : float, mm
        Semi-axes along rolling and lateral, > 0.
    normal_force : float, N, > 0.
    xi, eta : float, dimensionless
        Longitudinal and lateral creepage.
    phi : float, 1/mm
        Spin creepage.
    mu : float, dimensionless
        Coefficient of friction, ≥ 0.
    shear_modulus : float, MPa
        Combined shear modulus G (80000 for steel).
    poisson : float, dimensionless
        Combined Poisson's ratio, for the Kalker coefficients.
    n_x : int
        Elements per strip, along rolling (≥ 2).
    n_y : int
        Number of strips across the patch (≥ 1).
    pressure : {"parabolic", "elliptic"}
        Traction bound: Kalker's parabolic p = 2N/(πab)(1 − x²/a² − y²/b²) or the Hertz
        ellipsoidal p = 3N/(2πab) √(1 − x²/a² − y²/b²).
    return_map : bool
        If True, the result also carries the element grid, tractions and slip map.
    coefficients : (C11, C22, C23) or None
        Creep coefficients for the flexibilities instead of Kalker's of a/b (the time loop's
        effective coefficients of a strip patch, normal.py "equivalent strip method").

    Returns
    -------
    FastsimResult with fx, fy in N and mz in N·mm.
    """
    _check_patch(a, b, shear_modulus, poisson)
    if not normal_force > 0.0:
        raise ValueError("normal_force must be > 0 N")
    if not mu >= 0.0:
        raise ValueError("mu must be >= 0")
    if int(n_x) < 2 or int(n_y) < 1:
        raise ValueError("need n_x >= 2 and n_y >= 1")
    if pressure not in ("parabolic", "elliptic"):
        raise ValueError("pressure must be 'parabolic' or 'elliptic'")
    n_x, n_y = int(n_x), int(n_y)

    c11, c22, c23 = kalker_coefficients(a, b, poisson) if coefficients is None else coefficients
    l1, l2, l3 = _flexibilities(a, b, c11, c22, c23, shear_modulus)

    unit = _unit_grid(n_x, n_y, pressure)
    x = a * unit.x  # (n_x, n_y) element centres, mm, leading edge first
    y = b * unit.y  # (n_y,) strip centres, mm
    area = (a * b) * unit.area  # (n_y,) element area per strip, mm²
    pn = (normal_force / (a * b)) * unit.pn  # (n_x, n_y) MPa, grid sum p_n dA = N exactly
    step = a * unit.step  # (n_x, n_y) mm, dx/2 for the first element, dx after
    tx, ty, slip = _march(step, a * unit.x_mid, y, mu * pn, xi, eta, phi, l1, l2, l3, mu)
    fx = float(np.sum(tx * area))
    fy = float(np.sum(ty * area))
    mz = float(np.sum((x * ty - y * tx) * area))
    slip_fraction = float(np.sum(slip * unit.area) / (n_x * np.sum(unit.area)))
    if not return_map:
        return FastsimResult(fx, fy, mz, slip_fraction)
    return FastsimResult(fx, fy, mz, slip_fraction, x=x, y=np.broadcast_to(y, x.shape).copy(),
                         tx=tx, ty=ty, pn=pn, slip=slip)


def fastsim_strips(y, half_length, peak_pressure, dy, a, b, xi, eta, phi, mu, shear_modulus,
                   poisson, n_x=40, return_map=False):
    """Creep forces by FASTSIM per strip of a non-elliptic patch (module docstring).

    Parameters
    ----------
    y : (m,) mm, strip centres across the patch (the spin's and Mz's origin at y = 0).
    half_length : (m,) mm, L_j >= 0 (0: the strip is not in contact).
    peak_pressure : (m,) MPa, pressure at the strip's middle x = 0 (semi-elliptic along x).
    dy : float, mm, strip width.
    a, b : float, mm, the patch's equivalent ellipse (flexibilities; strip_normal's a, b).
    xi, eta, phi, mu, shear_modulus, poisson, return_map : as `fastsim`.
    n_x : int, elements per strip (>= 2).

    Returns
    -------
    FastsimResult (fx, fy in N, mz in N·mm); the normal force it saturates to is
    N = Σ (π/2) L_j p_j dy, exactly (the grid pressure is rescaled to it per strip).
    """
    _check_patch(a, b, shear_modulus, poisson)
    y = np.asarray(y, dtype=float).ravel()
    half = np.asarray(half_length, dtype=float).ravel()
    pk = np.asarray(peak_pressure, dtype=float).ravel()
    if not (y.shape == half.shape == pk.shape) or not np.all(half >= 0.0) or not np.all(pk >= 0.0):
        raise ValueError("y, half_length, peak_pressure need one value per strip, L_j >= 0 mm, p_j >= 0 MPa")
    if not dy > 0.0 or not mu >= 0.0 or int(n_x) < 2:
        raise ValueError("need dy > 0 mm, mu >= 0 and n_x >= 2")
    on = half > 0.0
    y, half, pk = y[on], half[on], pk[on]
    n_x = int(n_x)
    c11, c22, c23 = kalker_coefficients(a, b, poisson)
    l1, l2, l3 = _flexibilities(a, b, c11, c22, c23, shear_modulus)
    dx = 2.0 * half / n_x  # (m,)
    x = half - (np.arange(n_x)[:, None] + 0.5) * dx  # (n_x, m), leading edge first
    x_prev = np.vstack([half[None, :], x[:-1]])
    area = dx * dy  # (m,)
    shape = np.sqrt(np.maximum(1.0 - (x / half) ** 2, 0.0))
    # per strip: the grid sum of the pressure equals the strip's exact (π/2) L_j p_j dy
    pn = shape * (0.5 * np.pi * half * pk * dy / (np.sum(shape, axis=0) * area))
    tx, ty, slip = _march(x_prev - x, 0.5 * (x_prev + x), y, mu * pn, xi, eta, phi, l1, l2, l3, mu)
    fx = float(np.sum(tx * area))
    fy = float(np.sum(ty * area))
    mz = float(np.sum((x * ty - y * tx) * area))
    total = n_x * np.sum(area)
    slip_fraction = float(np.sum(slip * area) / total) if total > 0.0 else 0.0
    if not return_map:
        return FastsimResult(fx, fy, mz, slip_fraction)
    return FastsimResult(fx, fy, mz, slip_fraction, x=x, y=np.broadcast_to(y, x.shape).copy(),
                         tx=tx, ty=ty, pn=pn, slip=slip)
