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
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import NamedTuple, Optional

import numpy as np

from crossgauge.contact.kalker import kalker_coefficients

__all__ = ["FastsimResult", "LinearCreepForces", "fastsim", "linear_theory"]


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
            n_x=40, n_y=40, pressure="parabolic", return_map=False):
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

    c11, c22, c23 = kalker_coefficients(a, b, poisson)
    l1 = 8.0 * a / (3.0 * c11 * shear_modulus)  # mm/MPa
    l2 = 8.0 * a / (3.0 * c22 * shear_modulus)
    l3 = np.pi * a * np.sqrt(a / b) / (4.0 * c23 * shear_modulus)

    unit = _unit_grid(n_x, n_y, pressure)
    x = a * unit.x  # (n_x, n_y) element centres, mm, leading edge first
    y = b * unit.y  # (n_y,) strip centres, mm
    area = (a * b) * unit.area  # (n_y,) element area per strip, mm²
    pn = (normal_force / (a * b)) * unit.pn  # (n_x, n_y) MPa, grid sum p_n dA = N exactly
    bound = mu * pn  # (n_x, n_y), MPa
    step = a * unit.step  # (n_x, n_y) mm, dx/2 for the first element, dx after
    # tractions as complex numbers tx + i·ty: half the numpy calls per step
    inc = step * (xi / l1 - phi * y / l3) + 1j * (step * (eta / l2 + phi * a / l3 * unit.x_mid))
    trac = np.empty((n_x, n_y), dtype=complex)
    scale = np.empty((n_x, n_y))
    p = np.zeros(n_y, dtype=complex)
    mag = np.empty(n_y)
    with np.errstate(divide="ignore", invalid="ignore"):
        for k in range(n_x):
            p += inc[k]
            np.abs(p, out=mag)
            # scale back onto the bound where it is exceeded; direction is kept
            # (bound/0 = inf → 1; 0/0 only when μ = 0, handled below)
            np.minimum(np.divide(bound[k], mag, out=scale[k]), 1.0, out=scale[k])
            p *= scale[k]
            trac[k] = p
    if mu == 0.0:
        trac[:] = 0.0
        scale[:] = 0.0
    slip = scale < 1.0
    tx = trac.real
    ty = trac.imag

    # forces on the body: opposite to the accumulated (creepage-direction) traction
    tx = -tx
    ty = -ty
    fx = float(np.sum(tx * area))
    fy = float(np.sum(ty * area))
    mz = float(np.sum((x * ty - y * tx) * area))
    slip_fraction = float(np.sum(slip * unit.area) / (n_x * np.sum(unit.area)))
    if not return_map:
        return FastsimResult(fx, fy, mz, slip_fraction)
    return FastsimResult(fx, fy, mz, slip_fraction, x=x, y=np.broadcast_to(y, x.shape).copy(),
                         tx=tx, ty=ty, pn=pn, slip=slip)
