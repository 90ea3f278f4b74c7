"""Normal contact from the actual wheel-rail gap: a strip method exact in the Hertz limit,
and a boundary-element solution of the half-space problem as the accurate reference.

Why not Hertz: on a crossing the gap is far from a quadratic. Where the tread meets the
R300/R80 junction of a rail head, the lateral curvature changes 4.5x within 5 mm; where the
wheel's hollow bridges the wing-rail crown the gap has two minima. Hertz takes the gap's
curvature at one point, so its stiffness jumps with the point, and it loads one of two
minima. The strip method below takes the gap over the whole patch.

Strip method (`strip_normal`, after Kik & Piotrowski 1996 / Piotrowski & Kik, VSD 46, 2008,
with an elliptic correction in the spirit of Vollebregt's KPEC; own formulation)
-------------------------------------------------------------------------------------------
Input per patch: the lateral gap f(y_j) >= 0 at strips y_j (width dy, in the contact plane;
f = 0 at the first-touch point y_c, measured normal to the contact plane; +inf where the
strip is on another rail body) and the rolling-direction gap coefficient A_j per strip
(h(x, y_j) = f_j + A_j x²). For a normal approach δ:
1. From Hertz for the patch's curvature pair (A_c, B_eff) the ratios eps_x = A_c a_H²/δ and
   eps_y = B_eff b_H²/δ (functions of A_c/B_eff only; 1/2 and 1/2 for a circle).
   B_eff is the secant lateral curvature over the patch: δ_v / b_v², with b_v the half-width
   of the interpenetration around y_c (for an elliptic gap exactly B), iterated twice from
   the point curvature.
2. The contact strips are where the virtual interpenetration w_j = 1 − f_j/δ_v > 0,
   δ_v = eps_y δ; strip half-length L_j = sqrt(eps_x δ w_j / A_j).
3. Pressure p(x, y_j) = p0 sqrt(w_j) sqrt(1 − x²/L_j²): semi-elliptic in each strip.
4. p0 from the half-space (Boussinesq) condition at the first-touch point, as Kik-Piotrowski:
   δ = 1/(π E*) ∫∫ p/r dA, E* = E/(2(1 − ν²)) for two equal steels. Per strip the x
   integral and the strip's lateral extent are integrated exactly (via `_c_table`).
5. N = p0 Σ_j (π/2) L_j sqrt(w_j) dy.
For an elliptic gap f = B y², A_j = A this is the Hertz solution exactly (ellipse a_H, b_H,
pressure p0 sqrt(1 − x²/a² − y²/b²), which satisfies the centre condition): tested to
0.5 % against `hertz`. For other gaps the patch follows the gap: several minima in one
patch are loaded as they come into contact, continuously.

Equivalent ellipse for the tangential problem and the RCF index: semi-axes a, b with
π a b = 3N/(2 p0) (so the paper's S = 3N/(2πab) is the maximum pressure p0) and
a/b = L_c / b_v (length over width of the patch at y_c).

Tangential contact on the strip patch ("equivalent strip method")
----------------------------------------------------------------
`fastsim.fastsim_strips` runs Kalker's FASTSIM strip by strip on this patch (the strips'
half-lengths L_j and semi-elliptic pressures), with one flexibility per patch from the
equivalent ellipse (a, b) and Kalker's coefficients of a/b: the choice of Kik &
Piotrowski (1996) for their non-elliptic patches; it makes FASTSIM on an elliptic patch
Kalker's linear theory exactly. In linear theory (no slip) that FASTSIM gives in closed form
    Fx = −G ab (k2 C11) ξ,   Fy = −G ab (k2 C22) η − G (ab)^1.5 (k3 C23) φ,
    k2 = 3 Σ L_j² dy / (4 a² b),   k3 = 8 Σ L_j³ dy / (3π a³ b)
(1 and 1 on an ellipse, where Σ L_j² dy → 4a²b/3 and Σ L_j³ dy → 3π a³ b/8). The
contact tables store k2, k3 per node and level, and the time loop multiplies Kalker's
coefficients by them (kernel.py unchanged: the effective C11, C22, C23 of the real patch,
saturated by Shen-Hedrick-Elkins as before). The spin term's longitudinal share
(−φ y/L3, which sums to a force ∝ Σ y_j L_j² dy on a patch asymmetric about its first-
touch point) is left out of the time loop; `fastsim_strips` keeps it. Checked against
Kalker's coefficients on ellipses and against a boundary-element solution of linear
theory (full adhesion) on non-elliptic strip patches (tests/test_fastsim.py).

Boundary-element reference (`bem_normal`): piecewise-constant pressure on a rectangular
grid, influence coefficients of the elastic half-space for a uniformly loaded rectangle
(Love 1929), non-negative pressures by an active-set iteration; the classical method of
CONTACT (Kalker 1990), used to check the strip method on non-Hertzian gaps.
"""

from __future__ import annotations

import numpy as np

__all__ = ["LEVELS_MM", "strip_normal", "bem_normal", "bem_patch", "BEM_CELLS"]

#: boundary-element cells across a patch's length and across its width (`bem_patch`):
#: 40 x 40 over the interpenetration's bounding box, about 1250 of them inside an
#: ellipse; the maximum pressure of a Hertz patch on a 30 x 30 grid is within 2 %
#: (tests/test_normal_contact.py), and the dense influence matrix stays ~12 MB.
BEM_CELLS = 40

#: mm, normal approaches at which a contact table holds the strip method's results: 7
#: levels, ratio 2, 0.005-0.32 mm (89 kN on a Hertz patch of a 460 mm wheel on a 300 mm
#: crown is 0.096 mm, 400 kN 0.26 mm); between levels the force is a power law,
#: beyond them the end power law is extended.
LEVELS_MM = 0.005 * 2.0 ** np.arange(7)

_C_TABLE = None  # (ln t grid, C(t)), see _c_table


def _c_table():
    """C(t) = ∫_0^t g(s) ds with g(t) = ∫_{-1}^{1} sqrt(1 − u²)/sqrt(u² + t²) du (the x
    integral of a semi-elliptic strip of half-length 1 seen from lateral distance t), on a
    grid uniform in ln t. Swapping the order of integration and putting u = sin θ:
    C(t) = 2 ∫_0^{π/2} cos²θ asinh(t / sin θ) dθ, by 16-point Gauss-Legendre on 56
    geometric intervals of θ from 1e-12 (the log singularity at θ = 0 is integrable and
    [0, 1e-12] adds < 1e-10): converged to 1e-12 relative (doubling the intervals changes
    nothing), in ~40 ms."""
    global _C_TABLE
    if _C_TABLE is None:
        lt = np.linspace(np.log(1e-7), np.log(1e4), 561)
        edges = np.concatenate([[0.0], np.geomspace(1e-12, 0.5 * np.pi, 57)])
        xg, wg = np.polynomial.legendre.leggauss(16)
        a, b = edges[:-1, None], edges[1:, None]
        th = (0.5 * (b - a) * xg + 0.5 * (a + b)).ravel()
        wt = (0.5 * (b - a) * wg).ravel()
        c = 2.0 * (np.cos(th) ** 2 * wt) @ np.arcsinh(np.exp(lt)[None, :] / np.sin(th)[:, None])
        _C_TABLE = (lt, c)
    return _C_TABLE


_EPS_TABLE = None


def _eps_table():
    """(ln(A/B) grid, eps_x, eps_y) of the Hertz solution, uniform in ln(A/B)."""
    global _EPS_TABLE
    if _EPS_TABLE is None:
        from .hertz import hertz

        lr = np.linspace(np.log(1e-4), np.log(1e4), 801)
        A = np.exp(0.5 * lr)
        B = np.exp(-0.5 * lr)
        hp = hertz(A, B, 1000.0)
        _EPS_TABLE = (lr, A * np.asarray(hp.a) ** 2 / np.asarray(hp.approach),
                      B * np.asarray(hp.b) ** 2 / np.asarray(hp.approach))
    return _EPS_TABLE


def strip_normal(f, A, dy, jc, A_c, B_c, delta, e_star, iterations: int = 2, return_strips: bool = False):
    """Strip-method normal contact of n patches at normal approaches `delta`.

    f : (n, m) gap normal to the contact plane (mm), 0 at strip jc, +inf off the patch's body.
    A : (n, m) rolling-direction gap coefficient per strip (1/mm, > 0).
    dy : (n,) strip width in the contact plane (mm).  jc : (n,) int, first-touch strip.
    A_c, B_c : (n,) gap coefficients at the first-touch point (1/mm; B_c only starts the
        secant iteration, clamp it > 0).
    delta : (L,) normal approaches (mm, > 0).  e_star : E/(2(1 − ν²)) (MPa).
    iterations : secant updates of B_eff after the start (module docstring, step 1).
    return_strips : also return the patch strip by strip (for `fastsim.fastsim_strips`).
    Returns dict of (n, L) arrays: "N" (N), "p0" (MPa), "a", "b" (mm, equivalent ellipse),
    "b_v" (mm, half-width of the patch around jc), "B_eff" (1/mm), "k2", "k3" (creep
    shape factors, module docstring); with return_strips also (n, L, m) arrays
    "half_length" (mm, L_j, 0 off the patch) and "peak_pressure" (MPa, p0 sqrt(w_j)).
    """
    from ._normal_kernel import strip_levels

    f = np.ascontiguousarray(f, dtype=float)
    n, m = f.shape
    A = np.ascontiguousarray(np.broadcast_to(np.maximum(np.asarray(A, float), 1e-9), (n, m)))
    dy = np.ascontiguousarray(np.broadcast_to(np.asarray(dy, float), (n,)))
    jc = np.ascontiguousarray(np.asarray(jc, dtype=np.int64))
    A_c = np.ascontiguousarray(np.broadcast_to(np.maximum(np.asarray(A_c, float), 1e-9), (n,)))
    B_c = np.ascontiguousarray(np.broadcast_to(np.maximum(np.asarray(B_c, float), 1e-9), (n,)))
    delta = np.ascontiguousarray(np.atleast_1d(np.asarray(delta, float)))
    lt, c = _c_table()
    lr, ex, ey = _eps_table()
    out = np.zeros((8, n, len(delta)))
    strips = np.zeros((n, len(delta), m, 2) if return_strips else (0, 0, 0, 2))
    strip_levels(f, A, dy, jc, A_c, B_c, delta, float(e_star), int(iterations),
                 float(lt[0]), float(lt[1] - lt[0]), c, float(lr[0]), float(lr[1] - lr[0]), ex, ey, out,
                 strips)
    res = dict(zip(("N", "p0", "a", "b", "b_v", "B_eff", "k2", "k3"), out))
    if return_strips:
        res["half_length"] = strips[..., 0]
        res["peak_pressure"] = strips[..., 1]
    return res


def _rect_influence(xc, yc, hx, hy):
    """Displacement coefficient (mm per MPa, without the 1/(π E*) factor) at (xc, yc) of a
    uniform unit pressure on the rectangle [−hx, hx] × [−hy, hy]: ∫∫ dA / r (Love 1929)."""
    def F(x, y):
        r = np.sqrt(x * x + y * y)
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = np.where(np.abs(x) > 0, x * np.log(np.where(y + r > 0, y + r, 1.0)), 0.0)
            t2 = np.where(np.abs(y) > 0, y * np.log(np.where(x + r > 0, x + r, 1.0)), 0.0)
        return t1 + t2

    x1, x2 = xc - hx, xc + hx
    y1, y2 = yc - hy, yc + hy
    return F(x2, y2) - F(x1, y2) - F(x2, y1) + F(x1, y1)


def _grid_influence(nx: int, ny: int, dx: float, dy: float, cells=None):
    """The influence matrix of _rect_influence between the cells of an nx x ny grid of
    dx x dy cells: (k, k) for the k row-major flat cell indices `cells` (None: all).
    It depends on the cells' index differences only, so F is evaluated on the
    (2 nx - 1) x (2 ny - 1) differences and gathered, not once per pair of cells."""
    di = np.arange(-(nx - 1), nx) * dx
    dj = np.arange(-(ny - 1), ny) * dy
    T = _rect_influence(di[:, None], dj[None, :], 0.5 * dx, 0.5 * dy)
    i, j = np.divmod(np.arange(nx * ny) if cells is None else np.asarray(cells), ny)
    return T[(i[:, None] - i[None, :]) + nx - 1, (j[:, None] - j[None, :]) + ny - 1]


def bem_normal(gap, dx, dy, delta, e_star, max_iter: int = 200):
    """Boundary-element normal contact on a grid: pressures p >= 0 (MPa) on (nx, ny)
    elements of size dx × dy (mm) for the rigid gap `gap` (nx, ny) (mm, >= 0 somewhere 0)
    and approach `delta` (mm). Conditions: in contact (p > 0) the deformed gap
    gap − δ + u(p) = 0; outside p = 0 and gap − δ + u >= 0; u = (1/(π E*)) Σ C p.
    Active-set iteration (Kalker's NORM). Returns (p (nx, ny), N (N))."""
    nx, ny = gap.shape
    C = _grid_influence(nx, ny, dx, dy)
    p = _active_set(C / (np.pi * e_star), gap.ravel() - delta, max_iter)
    return p.reshape(nx, ny), float(p.sum() * dx * dy)


def _active_set(C, h, max_iter: int = 200):
    """Pressures p >= 0 (MPa) with h + C p = 0 where p > 0 and h + C p >= 0 elsewhere
    (C: displacement per pressure, mm/MPa; h: rigid gap minus approach, mm): Kalker's
    NORM active-set iteration, from the cells where the bodies interpenetrate."""
    act = h < 0
    p = np.zeros(len(h))
    for _ in range(max_iter):
        p[:] = 0.0
        if act.any():
            idx = np.nonzero(act)[0]
            p[idx] = np.linalg.solve(C[np.ix_(idx, idx)], -h[idx])
        neg = act & (p < 0)
        pen = ~act & (h + C @ p < -1e-12)
        if not neg.any() and not pen.any():
            break
        act = (act & ~neg) | pen
    return np.maximum(p, 0.0)


def bem_patch(f, A, dy, delta, e_star, cells: int = BEM_CELLS):
    """Boundary-element solution of one patch's normal problem, from the gap the strip
    method uses: h(x, y_j) = f_j + A_j x² (f, A per lateral column y_j = (j − jc) dy, mm
    and 1/mm, f = inf off the patch), at approach `delta` (mm).

    The grid covers the rigid interpenetration h < δ (the contact area lies inside it:
    the half-space displacements are compressive, so gap − δ + u = 0 needs gap ≤ δ) with
    `cells` elements along x and laterally (f and A interpolated linearly between columns
    where that is coarser than the columns), and only the cells with h < δ take part.
    Returns (N (N), maximum element pressure (MPa), contact area (mm²))."""
    f = np.asarray(f, dtype=float)
    A = np.asarray(A, dtype=float)
    j = np.flatnonzero(np.isfinite(f) & (f < delta))
    if len(j) == 0 or not delta > 0:
        return 0.0, 0.0, 0.0
    y = j * float(dy)
    # laterally: the columns with f < δ and one either side, in `cells` cells if finer
    y0, y1 = y[0] - dy, y[-1] + dy
    hy = max(float(dy), (y1 - y0) / cells)
    yc = np.arange(y0 + 0.5 * hy, y1, hy)
    fin = np.isfinite(f)
    ya = np.flatnonzero(fin) * float(dy)
    fy = np.interp(yc, ya, f[fin], left=np.inf, right=np.inf)
    Ay = np.interp(yc, ya, A[fin])
    ok = fy < delta
    half_len = float(np.max(np.sqrt((delta - fy[ok]) / np.maximum(Ay[ok], 1e-12))))
    hx = 2.0 * half_len / cells
    xc = (np.arange(cells) - (cells - 1) / 2.0) * hx
    gap = fy[None, :] + Ay[None, :] * xc[:, None] ** 2
    inside = np.flatnonzero((gap < delta).ravel())
    C = _grid_influence(cells, len(yc), hx, hy, inside) / (np.pi * e_star)
    p = _active_set(C, gap.ravel()[inside] - delta)
    return float(p.sum() * hx * hy), float(p.max()), float(np.count_nonzero(p) * hx * hy)
