"""numba kernels of the vectorised contact search (`ContactSearch.search_cells`).

Plain loops over the same floating-point operations in the same order as the numpy
code they replaced (no fastmath: no reassociation, no FMA contraction), so the tables
are bit-identical; `cache=True` keeps the one-off compile (a few s) out of later runs.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: mm, slack of the ξ-pruning bound comparisons (rounding of the bounds).
_BOUND_EPS = 1e-9


@njit(cache=True)
def xi_max_cells(HT, ir, tr, k0, xi2, R2, on, any_on, drop_lo, drop_hi, r0, U, KS):
    """Per cell (axle row a, y_w index iw) and frame column j: U = max over ξ of
    z_rail(x_a + ξ, y_j) + sqrt(R² − ξ²) − r0 (mm), KS = its ξ index (first on ties);
    −inf where the column is off the wheel. Only the ξ the bounds cannot exclude are
    evaluated (see `ContactSearch.search_cells`).

    HT (ny, nxf) mm: the sampled rail, transposed (a column's ξ samples contiguous).
    ir, tr (c, nk): row index and weight (linear in x) of x_a + ξ_k.  xi2 (nk,) mm².
    R2, on (m, ny): wheel radius² (mm²), on the wheel.  any_on (ny,).
    drop_lo, drop_hi (ny, nk) mm: circle drop at the smallest / largest radius of the
    column.  U, KS (c·m, ny) outputs, row a·m + iw.
    """
    c, nk = ir.shape
    m, ny = R2.shape
    rows = np.empty((ny, nk))  # rail at x_a + ξ_k in column j
    cand = np.empty((ny, nk), dtype=np.int64)  # kept ξ indices of column j, increasing
    n_cand = np.zeros(ny, dtype=np.int64)  # 0: ξ = 0 alone
    for a in range(c):
        # pass 1, per column: which ξ the bounds keep (independent of y_w)
        for j in range(ny):
            for k in range(nk):
                i, t = ir[a, k], tr[a, k]
                rows[j, k] = HT[j, i] if t == 0.0 else (1 - t) * HT[j, i] + t * HT[j, i + 1]
            rc = rows[j, k0]
            n_cand[j] = 0
            if nk == 1 or not any_on[j]:
                continue
            # T(ξ) − T(0) in [D − drop_lo, D − drop_hi], D = rail rise over the axle
            g_max, best_lo = -np.inf, -np.inf
            for k in range(nk):
                d = rows[j, k] - rc
                g = d - drop_lo[j, k]
                if g > best_lo:
                    best_lo = g
                if k != k0:
                    g = d - drop_hi[j, k]
                    if g > g_max:
                        g_max = g
            if g_max < -_BOUND_EPS:
                continue  # no ξ off 0 can beat ξ = 0
            n, has0 = 0, False
            for k in range(nk):
                if ((rows[j, k] - rc) - drop_hi[j, k]) >= best_lo - _BOUND_EPS:
                    if k == k0:
                        if best_lo > _BOUND_EPS:
                            continue  # ξ = 0 only if nothing is surely better
                        has0 = True
                    cand[j, n] = k
                    n += 1
            if not (n == 1 and has0):
                n_cand[j] = n
        # pass 2, per cell: the maximum over the kept ξ (first on ties)
        for iw in range(m):
            r = a * m + iw
            for j in range(ny):
                KS[r, j] = k0
                if not on[iw, j]:
                    U[r, j] = -np.inf
                elif n_cand[j] > 0:
                    t_max, k_best = -np.inf, -1
                    for q in range(n_cand[j]):
                        k = cand[j, q]
                        v = rows[j, k] + np.sqrt(R2[iw, j] - xi2[k])
                        if np.isnan(v):
                            v = -np.inf
                        if k_best < 0 or v > t_max:
                            t_max, k_best = v, k
                    U[r, j] = t_max - r0
                    KS[r, j] = k_best
                else:
                    U[r, j] = rows[j, k0] + np.sqrt(R2[iw, j] - xi2[k0]) - r0
