"""Throughput of crossgauge.contact against naive peers. Prints figures; asserts nothing.

Run: .venv/bin/python bench/bench_contact.py

Peers (written here only for timing, same formulas):
- Hertz: scipy.optimize.brentq on the shape equation with scipy.special.ellipk/ellipe, one
  contact per call.
- FASTSIM: the same march written as a pure-Python double loop over elements. It does not
  rescale the grid pressure to sum to N, so its forces differ by the O(n⁻²) quadrature error
  (printed as |dF|/|F|).
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.optimize import brentq
from scipy.special import ellipe, ellipk

from crossgauge.contact import fastsim, hertz, kalker_coefficients

E_MOD, NU, G_MOD = 210000.0, 0.3, 80000.0  # MPa, -, MPa


def best_rate(fn, n_calls, repeats=5):
    """Best-of-`repeats` calls per second of fn() run n_calls times."""
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n_calls):
            fn()
        best = min(best, time.perf_counter() - t0)
    return n_calls / best


def naive_hertz(A, B, n):
    """Peer: brentq on (K − E)/(E/g² − K) = min/max with ellipk/ellipe, then the formulas."""
    r = min(A, B) / max(A, B)
    if r == 1.0:
        g = 1.0
    else:
        g = brentq(lambda g: (ellipk(1 - g * g) - ellipe(1 - g * g))
                   / (ellipe(1 - g * g) / g**2 - ellipk(1 - g * g)) - r, 1e-6, 1 - 1e-12)
    m = 1 - g * g
    kk, ee = ellipk(m), ellipe(m)
    e_star = E_MOD / (2 * (1 - NU**2))
    rho = 2 / (A + B)
    c = (3 * n * rho * ee / (4 * math.pi * e_star * math.sqrt(g))) ** (1 / 3)
    a, b = c / math.sqrt(g), c * math.sqrt(g)
    return a, b, 3 * n / (2 * math.pi * a * b), 2 * b * b * kk / (rho * ee)


def naive_fastsim(a, b, n, xi, eta, phi, mu, nx, ny):
    """Peer: FASTSIM as a pure-Python element loop (parabolic bound, no normalisation)."""
    c11, c22, c23 = kalker_coefficients(a, b, NU)
    l1 = 8 * a / (3 * c11 * G_MOD)
    l2 = 8 * a / (3 * c22 * G_MOD)
    l3 = math.pi * a * math.sqrt(a / b) / (4 * c23 * G_MOD)
    dy = 2 * b / ny
    fx = fy = 0.0
    for j in range(ny):
        y = -b + (j + 0.5) * dy
        s = a * math.sqrt(1 - (y / b) ** 2)
        dx = 2 * s / nx
        px = py = 0.0
        x_prev = s
        for i in range(nx):
            x = s - (i + 0.5) * dx
            st = x_prev - x
            px += st * (xi / l1 - phi * y / l3)
            py += st * (eta / l2 + phi * 0.5 * (x + x_prev) / l3)
            bound = mu * 2 * n / (math.pi * a * b) * max(0.0, 1 - (x / a) ** 2 - (y / b) ** 2)
            mag = math.hypot(px, py)
            if mag > bound:
                px, py = px * bound / mag, py * bound / mag
            fx -= px * dx * dy
            fy -= py * dx * dy
            x_prev = x
    return fx, fy


def main():
    A, B, N = 0.5 / 460.0, 0.5 / 300.0, 89000.0  # 1/mm, 1/mm, N
    rate_scalar = best_rate(lambda: hertz(A, B, N, E_MOD, NU), 20000)
    rate_naive = best_rate(lambda: naive_hertz(A, B, N), 2000)
    rng = np.random.default_rng(1)
    n_vec = 100000
    Av = rng.uniform(1e-4, 1e-2, n_vec)
    Bv = rng.uniform(1e-4, 1e-2, n_vec)
    Nv = rng.uniform(1e3, 2e5, n_vec)
    rate_vec = best_rate(lambda: hertz(Av, Bv, Nv, E_MOD, NU), 1, repeats=5) * n_vec
    check = hertz(A, B, N, E_MOD, NU)
    peer = naive_hertz(A, B, N)
    print("hertz (one contact per call)")
    print(f"  crossgauge scalar     : {rate_scalar:12,.0f} contacts/s")
    print(f"  crossgauge vectorised : {rate_vec:12,.0f} contacts/s  (arrays of {n_vec:,})")
    print(f"  naive brentq peer     : {rate_naive:12,.0f} contacts/s")
    print(f"  ratio scalar/naive    : {rate_scalar / rate_naive:8.1f}x;  "
          f"vectorised/naive: {rate_vec / rate_naive:8.1f}x")
    print(f"  agreement on a        : {abs(check.a / peer[0] - 1):.1e} relative")

    args = (6.0, 4.0, 80000.0, 1e-3, 5e-4, 1e-4, 0.3)  # a, b mm; N; ξ; η; φ 1/mm; μ
    print("fastsim (partial slip, combined creepage and spin)")
    for nx, ny in ((10, 10), (20, 20), (40, 40)):
        rate_fs = best_rate(lambda: fastsim(*args, G_MOD, NU, n_x=nx, n_y=ny), 300)
        rate_nv = best_rate(lambda: naive_fastsim(*args, nx, ny), 20 if nx > 20 else 50)
        r = fastsim(*args, G_MOD, NU, n_x=nx, n_y=ny)
        fx_n, fy_n = naive_fastsim(*args, nx, ny)
        print(f"  grid {nx:3d} x {ny:<3d}: crossgauge {rate_fs:9,.0f} calls/s, "
              f"pure-Python peer {rate_nv:9,.0f} calls/s, ratio {rate_fs / rate_nv:6.1f}x; "
              f"|dF|/|F| = {math.hypot(r.fx - fx_n, r.fy - fy_n) / math.hypot(r.fx, r.fy):.1e}")


if __name__ == "__main__":
    main()
