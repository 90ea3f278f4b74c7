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

__all__ = ["Rosenbrock", "CantileverBeam", "QuadraticLinear"]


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
