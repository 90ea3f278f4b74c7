"""The top-view search's FFT correlations (crossgauge.scan.locate) against direct sums.

Outside truth: the correlation of an occupancy image with the design image summed cell by
cell (no FFT), and the images' extents at every angle computed point by point."""

import numpy as np
import pytest
from scipy import fft

from crossgauge.scan import locate as L


def _direct(S, D, k):
    """sum_p S[p] D[p + k], by loops over the cells of S."""
    tot = 0.0
    for i, j in zip(*np.nonzero(S)):
        a, b = i + k[0], j + k[1]
        if 0 <= a < D.shape[0] and 0 <= b < D.shape[1]:
            tot += S[i, j] * D[a, b]
    return tot


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fft_shape_holds_every_turned_scan_without_wrap(seed):
    """Per axis the FFT holds the design's cells plus the widest turned scan's (a linear,
    not circular, correlation), also for a long thin scan turned 45 degrees."""
    rng = np.random.default_rng(seed)
    xy = rng.normal(size=(3000, 2)) * [900.0, 60.0]
    D = np.zeros((rng.integers(30, 80), rng.integers(5, 20)), dtype=np.float32)
    cell = 12.0
    angles = np.radians(np.arange(0.0, 180.0, 3.0))
    shape = L._fft_shape(D.shape, xy, angles, cell)
    for th in angles:
        c, s = np.cos(th), np.sin(th)
        for turn in (1.0, -1.0):  # the opposite angle turns the points by pi
            _, S = L._raster(turn * (xy @ np.array([[c, s], [-s, c]])), cell)
            assert all(sh >= d + si - 1 for sh, d, si in zip(shape, D.shape, S.shape))


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_a_scan_and_its_opposite_score_as_direct_sums(seed):
    """_correlate_opposite's best score for the points equals the direct sum of their raster
    at the returned offset and no offset scores more; for the points turned half a turn the
    same holds for the flipped raster, whose cells hold the turned points at the corner the
    offset is read from."""
    rng = np.random.default_rng(seed)
    D = rng.choice(np.array([0.0, 1.0, -2.0], dtype=np.float32), size=(26, 9), p=[0.3, 0.6, 0.1])
    xy = rng.uniform(0.0, 1.0, size=(150, 2)) * [200.0, 70.0]
    cell = 12.0
    shape = L._fft_shape(D.shape, xy, np.array([0.0]), cell)
    Df = fft.rfft2(D, shape)
    lo, S = L._raster(xy, cell)
    corner = -lo - np.array(S.shape) * cell  # the flipped raster's lower corner (turned frame)
    ij = np.floor((xy - lo) / cell).astype(int)
    p = np.array(S.shape) - 1 - ij  # each turned point's cell in the flipped raster
    assert np.all((-xy > corner + p * cell - 1e-9) & (-xy <= corner + (p + 1) * cell + 1e-9))
    for img, origin, (score, t2) in zip((S, S[::-1, ::-1]), (lo, corner),
                                         L._correlate_opposite(xy, D, Df, shape, cell)):
        k = np.rint((t2 + origin) / cell).astype(int)  # t2 = -origin + k cell
        assert np.allclose(t2, -origin + k * cell)
        assert _direct(img, D, k) == pytest.approx(score, abs=1e-3)
        best = max(_direct(img, D, (a, b)) for a in range(-img.shape[0] + 1, D.shape[0])
                   for b in range(-img.shape[1] + 1, D.shape[1]))
        assert score == pytest.approx(best, abs=1e-3)
