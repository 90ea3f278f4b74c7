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
def window_max(HT, w):
    """(ny, nxf − w + 1) mm: max of HT[j, i:i + w] (van Herk / Gil-Werman, O(1) each)."""
    ny, n = HT.shape
    out = np.empty((ny, max(n - w + 1, 0)))
    g = np.empty(n)  # max from the start of i's block of w samples to i
    h = np.empty(n)  # max from i to the end of its block
    for j in range(ny):
        for i in range(n):
            g[i] = HT[j, i] if i % w == 0 else max(g[i - 1], HT[j, i])
        for i in range(n - 1, -1, -1):
            h[i] = HT[j, i] if (i % w == w - 1 or i == n - 1) else max(h[i + 1], HT[j, i])
        for i in range(n - w + 1):
            out[j, i] = max(h[i], g[i + w - 1])
    return out


@njit(cache=True)
def xi_max_cells(HT, HT_max, ir, tr, k0, xi2, R2, on, any_on, drop_lo, drop_hi, r0, U, KS):
    """Per cell (axle row a, y_w index iw) and frame column j: U = max over ξ of
    z_rail(x_a + ξ, y_j) + sqrt(R² − ξ²) − r0 (mm), KS = its ξ index (first on ties);
    −inf where the column is off the wheel. Only the ξ the bounds cannot exclude are
    evaluated (see `ContactSearch.search_cells`).

    HT (ny, nxf) mm: the sampled rail, transposed (a column's ξ samples contiguous);
    HT_max = window_max(HT, nk).  ir, tr (c, nk): row index and weight (linear in x)
    of x_a + ξ_k.  xi2 (nk,) mm².  R2, on (m, ny): wheel radius² (mm²), on the wheel.  any_on (ny,).
    drop_lo, drop_hi (ny, nk) mm: circle drop at the smallest / largest radius of the
    column.  U, KS (c·m, ny) outputs, row a·m + iw.
    """
    c, nk = ir.shape
    m, ny = R2.shape
    sq0 = np.empty((m, ny))  # the wheel circle at ξ = 0, the same for every axle x
    for iw in range(m):
        for j in range(ny):
            sq0[iw, j] = np.sqrt(R2[iw, j] - xi2[k0]) if on[iw, j] else 0.0
    buf = np.empty((ny, nk))
    r_axle = np.empty(ny)  # rail at the axle, contiguous for pass 2
    cand = np.empty((ny, nk), dtype=np.int64)  # kept ξ indices of column j, increasing
    n_cand = np.zeros(ny, dtype=np.int64)  # 0: ξ = 0 alone
    for a in range(c):
        # the rail at x_a + ξ_k in column j: rows[j, k]. An axle x on the sampling grid
        # (tables) reads consecutive field rows as they are; else interpolate (as `_rows`)
        i0 = ir[a, 0]
        on_grid = True
        for k in range(nk):
            if tr[a, k] != 0.0 or ir[a, k] != i0 + k:
                on_grid = False
        if on_grid:
            rows = HT[:, i0:i0 + nk]
        else:
            for j in range(ny):
                for k in range(nk):
                    i, t = ir[a, k], tr[a, k]
                    buf[j, k] = HT[j, i] if t == 0.0 else (1 - t) * HT[j, i] + t * HT[j, i + 1]
            rows = buf[:, :]
        # pass 1, per column: which ξ the bounds keep (independent of y_w)
        for j in range(ny):
            n_cand[j] = 0
            r_axle[j] = rows[j, k0]
            if nk == 1 or not any_on[j]:
                continue
            rc = r_axle[j]
            # T(ξ) − T(0) in [D − drop_lo, D − drop_hi], D = rail rise over the axle.
            # Only |ξ| up to where the circle's drop exceeds the column's highest rise
            # in the window matter: beyond, D − drop_hi < −eps (rounding is monotone,
            # drop_hi grows with |ξ|), below ξ = 0's 0 in best_lo, so those ξ change
            # neither the g_max test, nor best_lo, nor the candidates.
            k_lo, k_hi = 0, nk
            if on_grid:
                d_max = HT_max[j, i0] - rc
                kk = 1
                while k0 + kk < nk and k0 - kk >= 0 and d_max - drop_hi[j, k0 + kk] >= -_BOUND_EPS:
                    kk += 1
                if k0 + kk < nk and k0 - kk >= 0:
                    k_lo, k_hi = k0 - kk + 1, k0 + kk
            g_max, best_lo = -np.inf, -np.inf
            for k in range(k_lo, k_hi):
                d = rows[j, k] - rc
                best_lo = max(best_lo, d - drop_lo[j, k])
                if k != k0:
                    g_max = max(g_max, d - drop_hi[j, k])
            if g_max < -_BOUND_EPS:
                continue  # no ξ off 0 can beat ξ = 0
            n, has0 = 0, False
            for k in range(k_lo, k_hi):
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
                    U[r, j] = r_axle[j] + sq0[iw, j] - r0


@njit(cache=True)
def rail_at(H, y, i, t, yq, out):
    """out[p, s] = rail z (mm) at the frame x of point p and lateral yq[p, s] (mm): the
    sampled field H (nxf, ny) linear in x (row i[p], weight t[p]), then linear in y on
    the grid y (ny,) mm, clamped to its ends (as np.interp on a row)."""
    n, q = yq.shape
    ny = len(y)
    last = H.shape[0] - 1
    inv_dy = (ny - 1) / (y[ny - 1] - y[0]) if ny > 1 else 0.0  # 1/mm, the mean spacing
    for p in range(n):
        i0, tp = i[p], t[p]
        i1 = min(i0 + 1, last)  # a uniform surface has a single row
        for s in range(q):
            yc = min(max(yq[p, s], y[0]), y[ny - 1])
            # searchsorted(y, yc, "right"), the first y > yc: from the guess of an
            # evenly spaced grid, corrected against the grid values themselves
            lo = min(max(int(np.floor((yc - y[0]) * inv_dy)) + 1, 0), ny)
            while lo > 0 and y[lo - 1] > yc:
                lo -= 1
            while lo < ny and y[lo] <= yc:
                lo += 1
            jy = min(max(lo - 1, 0), ny - 2)
            f0 = (1 - tp) * H[i0, jy] + tp * H[i1, jy]
            f1 = (1 - tp) * H[i0, jy + 1] + tp * H[i1, jy + 1]
            slope = (f1 - f0) / (y[jy + 1] - y[jy])
            out[p, s] = slope * (yc - y[jy]) + f0


@njit(cache=True)
def _row_maxima(u, r, ny, no_rail_half, depth, buf):
    """Local maxima of u[r] (u[j] > u[j−1], u[j] >= u[j+1], −inf beyond the ends, above
    no_rail_half mm) at most `depth` mm below the highest: their count, indices in buf."""
    n, top = 0, -np.inf
    for j in range(ny):
        v = u[r, j]
        left = u[r, j - 1] if j > 0 else -np.inf
        right = u[r, j + 1] if j < ny - 1 else -np.inf
        if v > left and v >= right and v > no_rail_half:
            buf[n] = j
            n += 1
            if v > top:
                top = v
    k = 0
    for q in range(n):
        if u[r, buf[q]] >= top - depth:
            buf[k] = buf[q]
            k += 1
    return k


@njit(cache=True)
def merge_maxima(u, r, idx, n, merge_n, prominence):
    """The merge loop of `ContactSearch._maxima` on the n candidate indices idx (in
    place) of row r of u (mm): while two adjacent ones are closer than merge_n samples
    or their dip is shallower than `prominence` mm, drop the lower (the left on ties
    is kept), first pair first. Returns the new count."""
    changed = True
    while changed and n > 1:
        changed = False
        for k in range(n - 1):
            a, b = idx[k], idx[k + 1]
            dip = u[r, a]
            for jj in range(a, b + 1):
                dip = min(dip, u[r, jj])
            if (b - a) < merge_n or min(u[r, a], u[r, b]) - dip < prominence:
                for q in range(k + 1 if u[r, a] >= u[r, b] else k, n - 1):
                    idx[q] = idx[q + 1]
                n -= 1
                changed = True
                break
    return n


@njit(cache=True)
def cell_maxima(u, row_ok, no_rail_half, depth, merge_n, prominence):
    """The separate local maxima of every cell row of u (rows, ny) mm, as
    `ContactSearch._maxima`: local maxima within `depth` mm of the row's highest, then
    merged (merge_maxima); rows with row_ok False have none. Returns (row, j) arrays,
    by row then j."""
    rows, ny = u.shape
    buf = np.empty(ny, dtype=np.int64)
    cap = max(4 * rows, 16)  # grown by doubling (a few patches per cell)
    out_r = np.empty(cap, dtype=np.int64)
    out_j = np.empty(cap, dtype=np.int64)
    p = 0
    for r in range(rows):
        if not row_ok[r]:
            continue
        n = merge_maxima(u, r, buf, _row_maxima(u, r, ny, no_rail_half, depth, buf), merge_n, prominence)
        if p + n > cap:
            cap = 2 * (p + n)
            new_r, new_j = np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64)
            new_r[:p], new_j[:p] = out_r[:p], out_j[:p]
            out_r, out_j = new_r, new_j
        for q in range(n):
            out_r[p], out_j[p] = r, buf[q]
            p += 1
    return out_r[:p].copy(), out_j[:p].copy()


@njit(cache=True)
def wing_heights(y, yc_m, yc_p, r, by, bz, fz):
    """(nx, ny) mm: max(outline(y − yc_m), outline(y − yc_p)) + r, at least the floor fz,
    for the wing-rail outline polyline (by, bz) mm (by increasing, may repeat) shifted
    to yc_m, yc_p (nx,) mm and raised by r (nx,) mm (surface_fast.ParametricHeights).
    The outline lookups are np.interp's operations (its slopes, its end values), with
    the bracket walked from the previous y instead of searched."""
    nx, ny, n = len(yc_m), len(y), len(by)
    slope = np.empty(n - 1)
    for q in range(n - 1):
        slope[q] = (bz[q + 1] - bz[q]) / (by[q + 1] - by[q]) if by[q + 1] > by[q] else 0.0
    out = np.empty((nx, ny))
    for i in range(nx):
        best = np.full(ny, -np.inf)
        for yc in (yc_m[i], yc_p[i]):
            jj = 0
            for q in range(ny):
                x = y[q] - yc
                if x > by[n - 1]:
                    z = bz[n - 1]
                elif x < by[0]:
                    z = bz[0]
                else:
                    while jj > 0 and by[jj] > x:
                        jj -= 1
                    while jj < n - 1 and by[jj + 1] <= x:
                        jj += 1  # by[jj] <= x < by[jj + 1], or jj = n − 1
                    if jj == n - 1 or by[jj] == x:
                        z = bz[jj]
                    else:
                        z = slope[jj] * (x - by[jj]) + bz[jj]
                best[q] = max(best[q], z)
        for q in range(ny):
            out[i, q] = max(best[q] + r[i], fz)
    return out
