"""Find the crossing in a scan: a start pose for the registration from the top view.

A scan in track holds bearers, ballast, fastenings and other rails besides the crossing,
seen from one side and covering part of it. What every scan of a crossing shares is the
top view of its running surfaces: the rail tops are the highest layer of the scene, and
the crossing's nose between its flaring wing rails is a pattern no plain rail has.

1. Up: the normal of the scene's best plane (its smallest principal axis), both signs
   tried; refined twice by a trimmed plane fit to the top layer (points within
   `top_band_mm` below the highest dense layer), which the rail tops are.
2. The top layer's occupancy on a `cell_mm` grid in that plane is correlated (FFT) with
   the design's, rotated every `step_deg`: design cells of the running surface score +1,
   design cells below it (flangeways) `-FLANGEWAY_PENALTY`, cells off the design 0, so
   other rails and clutter beside the crossing cost nothing and a rail lying where the
   design has a flangeway costs.
3. The best poses (distinct angles) are refined on a finer grid and handed to the ICP;
   a pose scoring under `MIN_SCORE_RATIO` of the best one (of either up sign) is dropped
   before each of those two stages.

`match` of a candidate: the share of its overlapping scan top cells that lie on the
design's running surface; `covered`: the share of the design's running surface cells
the scan covers. A scan whose best match is poor holds no crossing of this design.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TOP_MM = -30.0  # design cells above this z are running surface (the nose tip is at -14)
# A scan cell on a design flangeway costs twice what one on the running surface earns: a
# plane (a bearer, the ballast bed, a plate) covering the whole footprint scores below 0.
FLANGEWAY_PENALTY = 2.0
MAX_CELLS = 700  # coarse image cells across the scene (12 mm cells up to 8.4 m)
FINE_MARGIN_MM = 300.0  # the fine stage keeps the top layer this near the coarse hit
# A pose whose score is under this share of the best pose's puts under half as many scan
# cells on the running surface (net of flangeways): not the crossing but a part of it
# matched elsewhere (the nose turned 180 degrees, one wing rail on the other). Refining
# and fitting it costs two thirds of a compare and never wins the ICP's count of fitting
# points; 0.5 keeps every pose near the best one.
MIN_SCORE_RATIO = 0.5


def _strong(score: float, best: float) -> bool:
    """Whether a pose's score is worth refining beside the best one's (MIN_SCORE_RATIO);
    when no pose scores above 0 (no crossing in the scan) all are kept, so that the
    refusal names the best match."""
    return best <= 0.0 or score >= MIN_SCORE_RATIO * best


@dataclass
class Candidate:
    """A start pose: transform (4, 4) scan (recentred, mm) -> design (mm)."""

    transform: np.ndarray
    score: float
    match: float
    covered: float
    name: str


def _plane_frame(u: np.ndarray):
    """Right-handed (e1, e2, u) with u the unit up vector."""
    a = np.eye(3)[int(np.argmin(np.abs(u)))]
    e1 = np.cross(a, u)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(u, e1), u


def _top_layer(P: np.ndarray, u: np.ndarray, band: float, iterations: int = 3):
    """(refined up vector u, top level c0 along u (mm), mask of the top-layer points).

    The top level is the 99th percentile of the heights (the rail tops hold more than
    1 % of a scan's points; the stray points above them far fewer); u is refined by a
    plane h = c0 + c1 a + c2 b fitted to the points within `band` of it, trimmed to
    15 mm, which tilts it onto the rail tops."""
    for _ in range(iterations):
        e1, e2, u = _plane_frame(u)
        h = P @ u
        top = float(np.percentile(h, 99.0))
        m = np.abs(h - top) < band
        if m.sum() < 30:
            break
        A = np.column_stack([np.ones(m.sum()), P[m] @ e1, P[m] @ e2])
        hm = h[m]
        for trim in (band, 15.0):
            c, *_ = np.linalg.lstsq(A, hm, rcond=None)
            ok = np.abs(A @ c - hm) < trim
            if ok.sum() < 30:
                break
            A, hm = A[ok], hm[ok]
        n = u - c[1] * e1 - c[2] * e2
        u = n / np.linalg.norm(n)
    h = P @ u
    top = float(np.percentile(h, 99.0))
    return u, top, (h > top - band) & (h < top + 20.0)


def _design_image(surf, cell: float):
    """(image (nx, ny) float32: +1 running surface, -penalty below it, 0 off the design;
    x0, y0 of cell (0, 0)); cells from the design's own height grid. Kept on the surface
    per cell size: every scan compared with a design looks for it in the same images."""
    images = surf.__dict__.setdefault("_top_view_images", {})
    if cell not in images:
        if len(images) > 16:  # scenes of many sizes (a network run): keep a few
            images.clear()
        images[cell] = _design_image_of(surf, cell)
    return images[cell]


def _design_image_of(surf, cell: float):
    gx, gy, gz = surf.gx, surf.gy, surf.gz
    nx = int(np.ceil((gx[-1] - gx[0]) / cell)) + 1
    ny = int(np.ceil((gy[-1] - gy[0]) / cell)) + 1
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    i = ((X - gx[0]) / cell).astype(np.int64).ravel()
    j = ((Y - gy[0]) / cell).astype(np.int64).ravel()
    z = gz.ravel()
    top = np.zeros((nx, ny))
    low = np.zeros((nx, ny))
    fin = np.isfinite(z)
    np.add.at(top, (i[fin & (z > TOP_MM)], j[fin & (z > TOP_MM)]), 1.0)
    np.add.at(low, (i[fin & (z <= TOP_MM)], j[fin & (z <= TOP_MM)]), 1.0)
    img = np.where(top >= low, 1.0, np.where(low > 0, -FLANGEWAY_PENALTY, 0.0))
    img[(top == 0) & (low == 0)] = 0.0
    # single precision: the images hold +1, 0 and -2 and a correlation sums at most a
    # few 10^4 of them, far inside float32's 24 bits; its FFTs take a third of the time
    return img.astype(np.float32), gx[0], gy[0]


def _fft_shape(design_shape, xy: np.ndarray, angles, cell: float) -> tuple:
    """FFT shape for correlating the design image with the scan points xy (m, 2) mm
    turned by each of the angles (rad): per axis at least the design's cells plus the
    widest turned scan's, so that no offset wraps onto another (a scan turned 45 degrees
    is up to 1.4 times as wide as it is unturned). The extents come from the convex hull."""
    from scipy import fft
    from scipy.spatial import ConvexHull, QhullError

    try:
        xy = xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):  # degenerate (collinear) points: all of them
        pass
    c, s = np.cos(angles), np.sin(angles)
    # turned as locate turns them: xy @ [[c, s], [-s, c]] = (c x - s y, s x + c y)
    ex = np.ptp(np.outer(xy[:, 0], c) - np.outer(xy[:, 1], s), axis=0).max()
    ey = np.ptp(np.outer(xy[:, 0], s) + np.outer(xy[:, 1], c), axis=0).max()
    # real=True: sizes of 2, 3 and 5 only, which the real transforms take fastest
    return tuple(fft.next_fast_len(int(d + e / cell + 3), real=True) for d, e in zip(design_shape, (ex, ey)))


def _raster(scan_xy: np.ndarray, cell: float):
    """(lower corner (2,) mm, occupancy image float32): the cells of size cell holding
    a point of scan_xy (m, 2) mm."""
    lo = np.array([scan_xy[:, 0].min(), scan_xy[:, 1].min()])  # by columns (io.column_median)
    ij = np.floor((scan_xy - lo) / cell).astype(np.int64)
    S = np.zeros((ij[:, 0].max() + 1, ij[:, 1].max() + 1), dtype=np.float32)
    S[ij[:, 0], ij[:, 1]] = 1.0
    return lo, S


def _correlate(scan_xy: np.ndarray, D: np.ndarray, Df, shape, cell: float):
    """Best offset of the scan occupancy on the design image D: (score, di, dj, origin
    of the scan image, hits on running cells, scan cells overlapping the design)."""
    from scipy import fft

    lo, S = _raster(scan_xy, cell)
    # corr[k] = sum_p S[p] D[p + k]: D's spectrum times the conjugate of S's
    score, (di, dj) = _peak(fft.irfft2(Df * np.conj(fft.rfft2(S, shape)), shape), S.shape, False)
    return score, int(di), int(dj), lo, S


def _peak(corr: np.ndarray, scan_shape, convolution: bool):
    """(largest value, its offset (2,) int) of a correlation (or, convolution=True, of the
    convolution that stands for the flipped scan's correlation) on the FFT grid."""
    k = int(np.argmax(corr))
    d = np.array(np.unravel_index(k, corr.shape))
    ss = np.array(scan_shape)
    if convolution:  # offsets -(Ss - 1) .. Ds - 1 at indices 0 .. Ds + Ss - 2: no wrap
        d = d - (ss - 1)
    else:  # offsets wrap around: one beyond the design image is a negative one
        d = np.where(d > np.array(corr.shape) - ss, d - np.array(corr.shape), d)
    return float(corr.flat[k]), d


def _correlate_opposite(scan_xy: np.ndarray, D: np.ndarray, Df, shape, cell: float):
    """_correlate's best (score, offset t2 (2,) mm) for the scan points scan_xy and for
    them turned half a turn, from one spectrum: turned by pi the image is S flipped, and
    its correlation with D is S's convolution with D, read Ss - 1 cells on. The flipped
    image's lower corner is at -lo - Ss cell (mm, turned frame)."""
    from scipy import fft

    lo, S = _raster(scan_xy, cell)
    Sf = fft.rfft2(S, shape)
    out = []
    for conv, spec, origin in ((False, Df * np.conj(Sf), lo), (True, Df * Sf, -lo - np.array(S.shape) * cell)):
        score, d = _peak(fft.irfft2(spec, shape), S.shape, conv)
        out.append((score, -origin + d * cell))
    return out


def _overlap(S, D, di, dj):
    """(scan cells on running cells, scan cells on the design at all) at offset (di, dj)."""
    si, sj = np.nonzero(S)
    ti, tj = si + di, sj + dj
    ok = (ti >= 0) & (ti < D.shape[0]) & (tj >= 0) & (tj < D.shape[1])
    v = D[ti[ok], tj[ok]]
    return int((v > 0).sum()), int((v != 0).sum())


def locate(P: np.ndarray, surf, *, cell_mm: float = 12.0, step_deg: float = 3.0,
           fine_cell_mm: float = 4.0, top_band_mm: float = 30.0, keep: int = 3,
           max_points: int = 60_000, seed: int = 0) -> list[Candidate]:
    """Start poses for scan points P (n, 3) float64 mm, recentred, best first."""
    from scipy import fft

    rng = np.random.default_rng(seed)
    Q = P[rng.choice(len(P), min(len(P), max_points), replace=False)] if len(P) > max_points else P
    w, v = np.linalg.eigh(np.cov((Q - Q.mean(0)).T))
    n0 = v[:, 0]
    Dfine, x0f, y0f = _design_image(surf, fine_cell_mm)
    n_top_design = max(int((Dfine > 0).sum()), 1)
    coarse = []  # (sign, up frame, top level, centred top layer, its mean, angle, offset, score)
    for sign in (1.0, -1.0):
        u, c0, top = _top_layer(Q, sign * n0, top_band_mm)
        if top.sum() < 50:
            continue
        e1, e2, u = _plane_frame(u)
        T2 = Q[top] @ np.column_stack([e1, e2])
        mean2 = T2.mean(0)
        T2 = T2 - mean2
        # a scene much larger than the crossing is imaged coarser (at most MAX_CELLS
        # across); the fine stage looks near the coarse hit only
        cell = max(cell_mm, float(np.ptp(T2, axis=0).max()) / MAX_CELLS)
        Dc, x0c, y0c = _design_image(surf, cell)
        # every step_deg over half a turn, each angle with its opposite (one spectrum)
        angles = np.radians(np.arange(0.0, 180.0, step_deg))
        shape = _fft_shape(Dc.shape, T2, angles, cell)
        Df = fft.rfft2(Dc, shape)
        res = []
        for th in angles:
            c, s = np.cos(th), np.sin(th)
            xy = T2 @ np.array([[c, s], [-s, c]])
            for turn, (score, t2) in zip((0.0, np.pi), _correlate_opposite(xy, Dc, Df, shape, cell)):
                res.append((score, th + turn, t2 + [x0c, y0c]))
        res.sort(key=lambda r: -r[0])
        picked = []
        for score, th, t2 in res:
            if all(abs(np.angle(np.exp(1j * (th - t)))) > np.radians(10) for t, _, _ in picked):
                picked.append((th, t2, score))
            if len(picked) == keep:
                break
        coarse += [(sign, (e1, e2, u), c0, T2, mean2, th, t2, score) for th, t2, score in picked]
    best_coarse = max((r[-1] for r in coarse), default=0.0)
    lo_d = np.array([surf.gx[0], surf.gy[0]]) - FINE_MARGIN_MM
    hi_d = np.array([surf.gx[-1], surf.gy[-1]]) + FINE_MARGIN_MM
    found = []
    for sign, (e1, e2, u), c0, T2, mean2, th0, t2c, coarse_score in coarse:
        if not _strong(coarse_score, best_coarse):
            continue
        c, s = np.cos(th0), np.sin(th0)
        xy = T2 @ np.array([[c, s], [-s, c]]) + t2c
        near = np.all((xy > lo_d) & (xy < hi_d), axis=1)
        if near.sum() < 50:
            continue
        L = T2[near]
        angles = th0 + np.radians(np.arange(-step_deg, step_deg + 1e-9, 0.5))
        shape_f = _fft_shape(Dfine.shape, L, angles, fine_cell_mm)
        Dff = fft.rfft2(Dfine, shape_f)
        best = None
        for th in angles:
            c, s = np.cos(th), np.sin(th)
            xy = L @ np.array([[c, s], [-s, c]])
            score, di, dj, lo, S = _correlate(xy, Dfine, Dff, shape_f, fine_cell_mm)
            if best is None or score > best[0]:
                best = (score, th, di, dj, lo, S)
        score, th, di, dj, lo, S = best
        hits, over = _overlap(S, Dfine, di, dj)
        # scan 2-D point q (centred) -> design (x, y) = R(th) q - lo + (di, dj) cell + origin
        c, s = np.cos(th), np.sin(th)
        R2 = np.array([[c, -s], [s, c]])
        t2 = -lo + np.array([di, dj]) * fine_cell_mm + [x0f, y0f]
        T = np.eye(4)
        T[:2, :3] = R2 @ np.vstack([e1, e2])
        T[2, :3] = u
        T[:2, 3] = t2 - R2 @ mean2
        T[2, 3] = -c0
        found.append(Candidate(T, score, hits / max(over, 1), hits / n_top_design,
                               f"top view {'up' if sign > 0 else 'down'} "
                               f"{np.degrees(th) % 360:.1f} deg"))
    best_fine = max((f.score for f in found), default=0.0)
    found = [f for f in found if _strong(f.score, best_fine)]
    found.sort(key=lambda c: -c.score)
    return found
