"""Analytic test problems for the optimisers, with optional seeded noise.

Every problem is a picklable class instance (so it runs in process pools) with
``__call__(x) -> float`` (the objective), ``constraints(x) -> array (m,)`` (normalised,
feasible when <= 1; empty for unconstrained problems), ``bounds`` (list of (low, high)),
``x0`` (shape (n,)), ``f_opt`` (best known objective) and ``x_opt`` where known.

Noise is a deterministic function of (seed, x): the same x always gives the same noisy
value (as a simulation with a fixed mesh would), so runs are reproducible and a resumed
run sees the same values. ``noise`` is the standard deviation (absolute for Rosenbrock,
relative for the beam). ``noise=0`` gives the exact analytic functions.
"""

from __future__ import annotations

import hashlib

import numpy as np

__all__ = ["Rosenbrock", "CantileverBeam", "QuadraticLinear", "Branin", "Hartmann", "RosenSuzuki",
           "WeldedBeam", "ReciprocalSum"]


def _noise(seed: int, x: np.ndarray, k: int) -> np.ndarray:
    """k standard normal numbers determined by (seed, exact bytes of x)."""
    h = hashlib.blake2b(np.ascontiguousarray(x, float).tobytes(), digest_size=8).digest()
    return np.random.default_rng([seed, int.from_bytes(h, "little")]).standard_normal(k)


class Rosenbrock:
    """n-D Rosenbrock, f = sum 100 (x_{i+1} - x_i^2)^2 + (1 - x_i)^2 (+ noise * N(0,1)).

    Unconstrained; optimum x = (1, ..., 1), f = 0. Bounds [-2, 2]^n, x0 = (-1.2, 1, -1.2,
    1, ...) (the classical start). noise: absolute standard deviation of f.
    """

    def __init__(self, n: int = 2, noise: float = 0.0, seed: int = 0):
        self.n, self.noise, self.seed = n, noise, seed
        self.bounds = [(-2.0, 2.0)] * n
        self.x0 = np.array([-1.2 if i % 2 == 0 else 1.0 for i in range(n)])
        self.x_opt = np.ones(n)
        self.f_opt = 0.0

    def exact(self, x):
        x = np.asarray(x, float)
        return float(np.sum(100.0 * (x[1:] - x[:-1] ** 2) ** 2 + (1.0 - x[:-1]) ** 2))

    def __call__(self, x):
        f = self.exact(x)
        if self.noise:
            f += self.noise * float(_noise(self.seed, x, 1)[0])
        return f

    def constraints(self, x):
        return np.zeros(0)

    exact_constraints = constraints


class QuadraticLinear:
    """Quadratic with one linear constraint, closed-form optimum.

    minimise f = (x1 - 2)^2 + (x2 - 1)^2 subject to g = (x1 + x2) / 2 <= 1,
    bounds [0, 3]^2. The unconstrained minimum (2, 1) violates x1 + x2 <= 2; projecting it
    on the line gives x* = (1.5, 0.5), f* = 0.5, multiplier 1 (active constraint).
    """

    def __init__(self, noise: float = 0.0, seed: int = 0):
        self.noise, self.seed = noise, seed
        self.n = 2
        self.bounds = [(0.0, 3.0), (0.0, 3.0)]
        self.x0 = np.array([0.5, 0.5])
        self.x_opt = np.array([1.5, 0.5])
        self.f_opt = 0.5

    def __call__(self, x):
        x = np.asarray(x, float)
        f = float((x[0] - 2.0) ** 2 + (x[1] - 1.0) ** 2)
        if self.noise:
            f += self.noise * float(_noise(self.seed, x, 1)[0])
        return f

    def constraints(self, x):
        x = np.asarray(x, float)
        return np.array([(x[0] + x[1]) / 2.0])

    def exact(self, x):
        x = np.asarray(x, float)
        return float((x[0] - 2.0) ** 2 + (x[1] - 1.0) ** 2)

    exact_constraints = constraints


class CantileverBeam:
    """Vanderplaats' 5-segment stepped cantilever beam (volume minimisation).

    Data (Vanderplaats, *Numerical Optimization Techniques for Engineering Design*, the
    stepped cantilever example): tip load P = 50 000 N, E = 2e7 N/cm^2, total length
    L = 500 cm in N = 5 segments of 100 cm, rectangular sections b_i x h_i (cm), segment 1
    at the wall. Variables x = (b_1..b_5, h_1..h_5), cm; bounds b in [1, 20], h in
    [5, 100] (the lower limits are the book's; upper limits generous). x0 = (5,..,40,..)
    (infeasible start, volume 100 000 cm^3).

    Objective: volume V = sum b_i h_i l_i, cm^3.
    Constraints (normalised, <= 1), m = 11:
    * sigma_i / 14 000 for i = 1..5, sigma_i = 6 M_i / (b_i h_i^2), M_i = P (L - s_{i-1})
      the moment at the wall side of segment i (s_i = sum of the first i lengths);
    * y_tip / 2.5, tip deflection by integrating M/(EI) segment by segment, I = b h^3/12:
      y'_i = y'_{i-1} + P l_i (L + l_i/2 - s_i) / (E I_i),
      y_i = y_{i-1} + y'_{i-1} l_i + P l_i^2 (L - s_i + 2 l_i/3) / (2 E I_i);
    * h_i / (20 b_i) for i = 1..5 (aspect ratio).

    Optimum: the book quotes V ~ 65 400 cm^3 for the continuous 5-segment design. Solved
    here with scipy SLSQP from 10 starts (x0, (3,..,60,..) and 8 random) to ftol 1e-14,
    all converging to the same point: V* = 65 419.66 cm^3 (``f_opt``),
    b = (3.134, 2.883, 2.580, 2.205, 1.750), h = (62.67, 57.66, 51.60, 44.09, 35.00);
    active: stresses of segments 4 and 5, the tip deflection and all five aspect ratios
    (stresses 1-3 at 0.87, 0.89, 0.94). This agrees with the quoted ~65 400.

    noise: relative standard deviation applied to V, sigma_i and y (the "simulated"
    responses); the aspect ratios are geometry and stay exact.
    """

    P = 50_000.0
    E = 2.0e7
    L = 500.0
    SIGMA = 14_000.0
    YMAX = 2.5
    ASPECT = 20.0

    def __init__(self, noise: float = 0.0, seed: int = 0, nseg: int = 5):
        self.noise, self.seed, self.nseg = noise, seed, nseg
        self.n = 2 * nseg
        self.l = np.full(nseg, self.L / nseg)
        self.bounds = [(1.0, 20.0)] * nseg + [(5.0, 100.0)] * nseg
        self.x0 = np.array([5.0] * nseg + [40.0] * nseg)
        self.f_opt = 65_419.66 if nseg == 5 else float("nan")
        self.x_opt = (
            np.array([3.134, 2.883, 2.580, 2.205, 1.750, 62.67, 57.66, 51.60, 44.09, 35.00])
            if nseg == 5 else None
        )

    def responses(self, x):
        """Exact (V, sigma (nseg,), y_tip, aspect (nseg,)) at x (cm)."""
        x = np.asarray(x, float)
        b, h = x[: self.nseg], x[self.nseg:]
        l = self.l
        s = np.cumsum(l)
        inertia = b * h**3 / 12.0
        moment = self.P * (self.L - (s - l))
        sigma = 6.0 * moment / (b * h**2)
        yp = y = 0.0
        for i in range(self.nseg):
            ei = self.E * inertia[i]
            y = y + yp * l[i] + self.P * l[i] ** 2 * (self.L - s[i] + 2.0 * l[i] / 3.0) / (2.0 * ei)
            yp = yp + self.P * l[i] * (self.L + l[i] / 2.0 - s[i]) / ei
        return float(np.sum(b * h * l)), sigma, float(y), h / (self.ASPECT * b)

    def _noisy(self, x):
        v, sigma, y, asp = self.responses(x)
        if self.noise:
            e = _noise(self.seed, x, 2 + self.nseg)
            v = v * (1 + self.noise * e[0])
            y = y * (1 + self.noise * e[1])
            sigma = sigma * (1 + self.noise * e[2:])
        return v, sigma, y, asp

    def __call__(self, x):
        return self._noisy(x)[0]

    def constraints(self, x):
        _, sigma, y, asp = self._noisy(x)
        return np.concatenate([sigma / self.SIGMA, [y / self.YMAX], asp])

    def exact(self, x):
        return self.responses(x)[0]

    def exact_constraints(self, x):
        _, sigma, y, asp = self.responses(x)
        return np.concatenate([sigma / self.SIGMA, [y / self.YMAX], asp])


class _Noisy:
    """Shared noise handling: ``_f(x)`` and ``_g(x)`` exact; noise absolute on f (``noise``
    x ``f_scale``) and on every g (``noise``, g is normalised, ~1 at the limit)."""

    f_scale = 1.0

    def __init__(self, noise: float = 0.0, seed: int = 0):
        self.noise, self.seed = noise, seed

    def _g(self, x):
        return np.zeros(0)

    def exact(self, x):
        return float(self._f(np.asarray(x, float)))

    def exact_constraints(self, x):
        return np.asarray(self._g(np.asarray(x, float)), float)

    def __call__(self, x):
        f = self.exact(x)
        if self.noise:
            f += self.noise * self.f_scale * float(_noise(self.seed, x, 1)[0])
        return f

    def constraints(self, x):
        g = self.exact_constraints(x)
        if self.noise and g.size:
            g = g + self.noise * _noise(self.seed + 1_000_003, x, g.size)
        return g


class Branin(_Noisy):
    """Branin-Hoo (Dixon and Szegoe 1978): f = (x2 - 5.1 x1^2/(4 pi^2) + 5 x1/pi - 6)^2
    + 10 (1 - 1/(8 pi)) cos x1 + 10 on x1 in [-5, 10], x2 in [0, 15]; three global minima
    f* = 0.397887 at (-pi, 12.275), (pi, 2.275), (9.42478, 2.475). x0 = (2.5, 7.5), the
    centre. Unconstrained."""

    def __init__(self, noise: float = 0.0, seed: int = 0):
        super().__init__(noise, seed)
        self.n = 2
        self.bounds = [(-5.0, 10.0), (0.0, 15.0)]
        self.x0 = np.array([2.5, 7.5])
        self.f_opt = 0.397887
        self.x_opt = np.array([np.pi, 2.275])

    def _f(self, x):
        a, b, c, r, s, t = 1.0, 5.1 / (4 * np.pi**2), 5 / np.pi, 6.0, 10.0, 1 / (8 * np.pi)
        return a * (x[1] - b * x[0] ** 2 + c * x[0] - r) ** 2 + s * (1 - t) * np.cos(x[0]) + s


class Hartmann(_Noisy):
    """Hartmann 3-D and 6-D (Dixon and Szegoe 1978) on [0, 1]^n, f = -sum_i alpha_i
    exp(-sum_j A_ij (x_j - P_ij)^2). Published minima: n = 3, f* = -3.86278 at (0.114614,
    0.555649, 0.852547); n = 6, f* = -3.32237 at (0.20169, 0.150011, 0.476874, 0.275332,
    0.311652, 0.6573). x0 = the centre (0.5, ...). Unconstrained."""

    ALPHA = np.array([1.0, 1.2, 3.0, 3.2])
    A3 = np.array([[3.0, 10, 30], [0.1, 10, 35], [3.0, 10, 30], [0.1, 10, 35]])
    P3 = 1e-4 * np.array([[3689, 1170, 2673], [4699, 4387, 7470], [1091, 8732, 5547], [381, 5743, 8828]])
    A6 = np.array([[10, 3, 17, 3.5, 1.7, 8], [0.05, 10, 17, 0.1, 8, 14], [3, 3.5, 1.7, 10, 17, 8],
                   [17, 8, 0.05, 10, 0.1, 14]])
    P6 = 1e-4 * np.array([[1312, 1696, 5569, 124, 8283, 5886], [2329, 4135, 8307, 3736, 1004, 9991],
                          [2348, 1451, 3522, 2883, 3047, 6650], [4047, 8828, 8732, 5743, 1091, 381]])

    def __init__(self, n: int = 6, noise: float = 0.0, seed: int = 0):
        if n not in (3, 6):
            raise ValueError("Hartmann is defined for n = 3 or 6")
        super().__init__(noise, seed)
        self.n = n
        self.bounds = [(0.0, 1.0)] * n
        self.x0 = np.full(n, 0.5)
        self.A, self.P = (self.A3, self.P3) if n == 3 else (self.A6, self.P6)
        self.f_opt = -3.86278 if n == 3 else -3.32237
        self.x_opt = (np.array([0.114614, 0.555649, 0.852547]) if n == 3
                      else np.array([0.20169, 0.150011, 0.476874, 0.275332, 0.311652, 0.6573]))

    def _f(self, x):
        return -float(np.sum(self.ALPHA * np.exp(-np.sum(self.A * (x - self.P) ** 2, axis=1))))


class RosenSuzuki(_Noisy):
    """Rosen-Suzuki (Hock and Schittkowski 1981, problem 43): f = x1^2 + x2^2 + 2 x3^2 +
    x4^2 - 5 x1 - 5 x2 - 21 x3 + 7 x4 subject to three quadratic constraints q <= (8, 10,
    5), normalised g = q / (8, 10, 5) <= 1; bounds [-3, 3]^4, x0 = 0 (feasible). Published
    optimum x* = (0, 1, 2, -1), f* = -44, all three constraints active. Noise on f is
    ``noise`` x 44 (relative to |f*|)."""

    f_scale = 44.0
    UB = np.array([8.0, 10.0, 5.0])

    def __init__(self, noise: float = 0.0, seed: int = 0):
        super().__init__(noise, seed)
        self.n = 4
        self.bounds = [(-3.0, 3.0)] * 4
        self.x0 = np.zeros(4)
        self.f_opt = -44.0
        self.x_opt = np.array([0.0, 1.0, 2.0, -1.0])

    def _f(self, x):
        return x[0] ** 2 + x[1] ** 2 + 2 * x[2] ** 2 + x[3] ** 2 - 5 * x[0] - 5 * x[1] - 21 * x[2] + 7 * x[3]

    def _g(self, x):
        q = np.array([x[0] ** 2 + x[1] ** 2 + x[2] ** 2 + x[3] ** 2 + x[0] - x[1] + x[2] - x[3],
                      x[0] ** 2 + 2 * x[1] ** 2 + x[2] ** 2 + 2 * x[3] ** 2 - x[0] - x[3],
                      2 * x[0] ** 2 + x[1] ** 2 + x[2] ** 2 + 2 * x[0] - x[1] - x[3]])
        return q / self.UB


class WeldedBeam(_Noisy):
    """Welded beam (Ragsdell and Phillips 1976, as in Deb 2000 and Coello 2000): minimise
    the cost f = 1.10471 h^2 l + 0.04811 t b (14 + l) ($) of a cantilever of length
    L = 14 in welded to a support, tip load P = 6000 lb, E = 30e6 psi, G = 12e6 psi;
    x = (h, l, t, b) in inches, bounds h in [0.125, 5], l, t in [0.1, 10], b in [0.1, 5]
    (Deb's). Constraints, normalised <= 1: shear stress tau / 13 600 psi, bending stress
    sigma / 30 000 psi, h / b, buckling P / P_c, tip deflection delta / 0.25 in, and the
    cost-side 0.10471 h^2 + 0.04811 t b (14 + l) <= 5. Best known f* = 1.724852 at
    (0.205730, 3.470489, 9.036624, 0.205730) (Deb 2000; Coello 2000 1.7249), with the
    shear, bending, h <= b and buckling constraints active. x0 = (1, 5, 5, 1) (feasible,
    f 10.09). Noise on f is ``noise`` x 1.72 (relative to f*)."""

    f_scale = 1.724852
    P, L, E, G = 6000.0, 14.0, 30e6, 12e6

    def __init__(self, noise: float = 0.0, seed: int = 0):
        super().__init__(noise, seed)
        self.n = 4
        self.bounds = [(0.125, 5.0), (0.1, 10.0), (0.1, 10.0), (0.1, 5.0)]
        self.x0 = np.array([1.0, 5.0, 5.0, 1.0])
        self.f_opt = 1.724852
        self.x_opt = np.array([0.205730, 3.470489, 9.036624, 0.205730])

    def _f(self, x):
        h, l, t, b = x
        return 1.10471 * h**2 * l + 0.04811 * t * b * (14.0 + l)

    def _g(self, x):
        h, l, t, b = x
        P, L, E, G = self.P, self.L, self.E, self.G
        tau1 = P / (np.sqrt(2.0) * h * l)
        M = P * (L + l / 2.0)
        R = np.sqrt(l**2 / 4.0 + ((h + t) / 2.0) ** 2)
        J = 2.0 * (np.sqrt(2.0) * h * l * (l**2 / 12.0 + ((h + t) / 2.0) ** 2))
        tau2 = M * R / J
        tau = np.sqrt(tau1**2 + 2.0 * tau1 * tau2 * l / (2.0 * R) + tau2**2)
        sigma = 6.0 * P * L / (b * t**2)
        delta = 4.0 * P * L**3 / (E * t**3 * b)
        pc = 4.013 * E * np.sqrt(t**2 * b**6 / 36.0) / L**2 * (1.0 - t / (2.0 * L) * np.sqrt(E / (4.0 * G)))
        cost2 = 0.10471 * h**2 + 0.04811 * t * b * (14.0 + l)
        return np.array([tau / 13600.0, sigma / 30000.0, h / b, P / pc, delta / 0.25, cost2 / 5.0])


class ReciprocalSum(_Noisy):
    """Minimise f = sum x_i subject to g = mean(1 / x_i) <= 1, n variables on [0.25, 4]^n,
    x0 = (3, ..., 3) (feasible, f = 3n). Closed form: by the AM-HM inequality sum x >=
    n^2 / sum(1/x) >= n, with equality only at x* = (1, ..., 1): f* = n, the constraint
    active (a stiffness-like reciprocal constraint against a linear cost, as in sizing
    problems). Noise on f is ``noise`` x n (relative to f*), on g ``noise``."""

    def __init__(self, n: int = 8, noise: float = 0.0, seed: int = 0):
        super().__init__(noise, seed)
        self.n = n
        self.f_scale = float(n)
        self.bounds = [(0.25, 4.0)] * n
        self.x0 = np.full(n, 3.0)
        self.f_opt = float(n)
        self.x_opt = np.ones(n)

    def _f(self, x):
        return float(np.sum(x))

    def _g(self, x):
        return np.array([float(np.mean(1.0 / x))])
