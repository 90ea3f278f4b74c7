"""The measured profile at each template station against the template's working edge.

Inside a template's measured bands its edge equals the design section (templates/edge.py),
so the gap between the edge, held at its design position by the bar, and the measured
surface is -dz: a void where dz < 0 and material above the edge (to grind) where dz > 0.
The measured profile at station x_s is the median dz of the points within `slab_mm` of
x_s in `bin_mm` lateral bins, each dz taken against the design at the point's own x (so a
slab a few mm thick adds no error where the nose rises along x).

Rest points: where a template lowered onto the measured profile would first touch it
(the bins within 0.02 mm of the largest dz inside the bands). Flangeways: at each
flangeway of the design section (where the design lies below z = -14 mm, the gauge
level), the width between the last measured bins above -14 mm on either side and the
depth from the running surface z = 0 to the lowest measured bin.
"""

from __future__ import annotations

import warnings

import numpy as np

from .grinding import group_median

GAUGE_Z = -14.0


def _runs(mask):
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def station_profile(pts: np.ndarray, dz: np.ndarray, x_s: float, crossing, *,
                    slab_mm: float, bin_mm: float):
    """(y bins (k,), design z (k,), dz (k,) median, NaN where unmeasured) at x_s."""
    sec = crossing.section(float(x_s), max_step=0.25)
    y0, y1 = sec.y_range
    yb = y0 + bin_mm * (np.arange(int((y1 - y0) / bin_mm)) + 0.5)
    m = (np.abs(pts[:, 0] - x_s) <= slab_mm) & np.isfinite(dz)
    k = ((pts[m, 1] - y0) / bin_mm).astype(np.int64)
    ok = (k >= 0) & (k < len(yb))
    med = group_median(k[ok], dz[m][ok], len(yb))
    # running median over 3 bins: a bin holds one or two points of a sparse scan, and
    # the largest of a hundred single-point bins would read the noise (3 sigma) as a void
    st = np.vstack([np.roll(med, -1), med, np.roll(med, 1)])
    st[0, -1] = st[2, 0] = np.nan
    with warnings.catch_warnings():  # all-NaN columns (no bin measured): NaN, no warning
        warnings.simplefilter("ignore", RuntimeWarning)
        sm = np.nanmedian(st, axis=0)
    med = np.where(np.isfinite(med), sm, np.nan)
    return yb, sec.height(yb), med


def measure_station(yb, zd, med, bands, bin_mm: float, floor_mm: float = 0.0) -> dict:
    """Void, grinding target, rest points and flangeways at one station (mm, mm^2).

    floor_mm: gaps and heights up to this (the scanner's resolution, `grind_min_mm`) do
    not add to the void and grinding areas, so that noise on an unworn section does not
    read as area; the largest gap and height are reported as measured."""
    inb = np.zeros(len(yb), dtype=bool)
    for a, b in bands:
        inb |= (yb >= a) & (yb <= b)
    meas = inb & np.isfinite(med)
    res = {"bands_mm": [[round(float(a), 3), round(float(b), 3)] for a, b in bands],
           "band_coverage": round(float(meas.sum() / max(inb.sum(), 1)), 4)}
    if not meas.any():
        res.update(void_area_mm2=None, void_max_mm=None, void_max_y_mm=None,
                   grind_area_mm2=None, grind_max_mm=None, grind_max_y_mm=None,
                   rest_points_y_mm=[])
        return res
    d = np.where(meas, med, np.nan)
    void = np.clip(-d, 0, None)
    grind = np.clip(d, 0, None)
    iv, ig = int(np.nanargmax(void)), int(np.nanargmax(grind))
    top = np.nanmax(d)
    rest = yb[meas & (d >= top - 0.02)]
    res.update(
        void_area_mm2=round(float(np.nansum(np.where(void > floor_mm, void, 0.0)) * bin_mm), 4),
        void_max_mm=round(float(void[iv]), 4),
        void_max_y_mm=round(float(yb[iv]), 2) if void[iv] > 0 else None,
        grind_area_mm2=round(float(np.nansum(np.where(grind > floor_mm, grind, 0.0)) * bin_mm), 4),
        grind_max_mm=round(float(grind[ig]), 4),
        grind_max_y_mm=round(float(yb[ig]), 2) if grind[ig] > 0 else None,
        rest_offset_mm=round(float(top), 4),
        rest_points_y_mm=[round(float(v), 2) for v in (rest[:1].tolist() + rest[-1:].tolist())],
    )
    zm = zd + med
    fl = []
    for a, b in _runs(zd < GAUGE_Z):
        if a == 0 or b == len(yb):
            continue  # the outer sides are not flangeways
        left = np.flatnonzero(np.isfinite(zm[:a + 1]) & (zm[:a + 1] >= GAUGE_Z))
        right = np.flatnonzero(np.isfinite(zm[b - 1:]) & (zm[b - 1:] >= GAUGE_Z))
        inside = zm[a:b]
        fl.append({
            "design_width_mm": round(float(yb[b - 1] - yb[a] + bin_mm), 2),
            "width_mm": round(float(yb[b - 1 + right[0]] - yb[left[-1]] - bin_mm), 2)
            if len(left) and len(right) else None,
            "design_depth_mm": round(float(-np.min(zd[a:b])), 2),
            "depth_mm": round(float(-np.nanmin(inside)), 2) if np.isfinite(inside).any() else None,
            "y_mm": [round(float(yb[a]), 2), round(float(yb[b - 1]), 2)],
        })
    res["flangeways"] = fl
    return res
