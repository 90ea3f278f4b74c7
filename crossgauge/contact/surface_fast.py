"""Vectorised rail heights of a crossing on an (x, y) grid, identical to its sections.

`CrossingSurface.heights` needs z_rail on a 1 mm x grid over the whole table (about
2800 cross-sections for the default simulate grid). Building each `Section` object with
`crossing.section(x)` costs a few ms (B-spline objects, rail outlines rebuilt every time)
and was a third of the table build. Here the same polylines are rebuilt from pieces
that do not depend on x, so the heights are those of `section(x, max_step).height(y)`
up to rounding (tests/test_contact_tables.py checks 1e-9 mm):

* wing rails: `head.outline(z_bottom, max_step)` depends on z_bottom only through its
  two foot points, so the outline is built once and its feet are moved per x (the
  lookups on it: a numba kernel with np.interp's operations, _kernels.wing_heights);
* nose: the clamped cubic B-spline with fixed knots is a fixed basis matrix times the
  6 control points, so the 801-point lift and the n-point top are matrix products;
* slice sets: the linear interpolation between the bracketing slices, as `section`.
"""

from __future__ import annotations

import numpy as np

_NO_RAIL = -1000.0


class ParametricHeights:
    """Heights of a ParametricCrossing's sections, sampled with `max_step`."""

    def __init__(self, crossing, max_step: float = 0.5):
        from scipy.interpolate import BSpline

        from ..geometry.parametric import KNOTS, SIDE_DROP_CTRL

        self.c = crossing
        self.max_step = float(max_step)
        self.fz = float(crossing.floor_z)
        head = crossing.head
        self.head = head
        self.half = head.half_width_at(-14.0)
        self.base = head.outline(self.fz, self.max_step)  # feet replaced per x
        self.side_drop = SIDE_DROP_CTRL
        self._basis = lambda t: BSpline(KNOTS, np.eye(6), 3)(t)  # (len(t), 6)
        self._B801 = self._basis(np.linspace(0.0, 1.0, 801))
        self._Bn = {}

    def heights(self, xs, y) -> np.ndarray:
        """(len(xs), len(y)) z (mm); −1000 where the section has no surface."""
        from ._kernels import wing_heights

        c = self.c
        nose = c.design.nose
        y = np.asarray(y, dtype=float)
        xs = np.asarray(xs, dtype=float)
        out = np.empty((len(xs), len(y)))
        # every x-dependent scalar of the wing outlines and the nose, for all x at once
        g_minus, g_plus = (np.asarray(v, dtype=float) * np.ones_like(xs) for v in c.wing_gauge_y(xs))
        r = np.asarray(c.wing_raise(xs), dtype=float) * np.ones_like(xs)
        zb = self.fz - r
        hw = self.head.half_width + (self.head.flank_z - zb) * self.head.flank_slope
        yc_m, yc_p = g_minus - self.half, g_plus + self.half
        has = xs >= float(c.x_tip)
        w = np.asarray(c.nose_width(xs), dtype=float)
        h = np.asarray(c.nose_height(xs), dtype=float) * np.ones_like(xs)
        e = np.minimum(nose.edge_drop_max, 0.5 * w)
        w_v = float(c.nose_width(c._sx[-1]))
        y2 = np.minimum(0.3 * w, nose.p2_lateral_max)
        y3 = np.clip(nose.p3_lateral * w / w_v, y2 + 0.01 * w, 0.99 * w)
        zc = h - self.side_drop * e
        pz = np.column_stack([h - e, zc, h, h, zc, h - e])  # (nx, 6)
        lift = np.zeros_like(xs)
        if has.any():
            lift[has] = h[has] - (pz[has] @ self._B801.T).max(axis=1)
        pz = pz + lift[:, None]
        py = np.column_stack([0.0 * w, 0.0 * w, y2, y3, w, w])
        n_nose = np.clip(np.ceil(1.6 * w / self.max_step), 161, 4001).astype(int)
        # Section.height of the stacked polyline [wing_div, nose, wing_main] joined by
        # flangeway floors equals the max of: each wing outline with its flank continued
        # down (a wing's feet sit on the floor, so below fz only the floor shows), the
        # floor z = fz, and the nose top over 0 <= y <= w; NaN (−1000) outside the
        # outermost feet. Both wing outlines are one fixed polyline shifted by (yc, r).
        far = self.head.outline(self.fz - 500.0, self.max_step)  # flanks reach far below
        by, bz = np.ascontiguousarray(far[:, 0]), np.ascontiguousarray(far[:, 1])
        Y = y[None, :]
        out = wing_heights(y, yc_m, yc_p, r, by, bz, self.fz)  # numba: np.interp per row, fused
        need = [int(n) for n in np.unique(n_nose[has]) if int(n) not in self._Bn]
        if need:  # the basis for every new point count in one evaluation
            ts = [0.5 * (1.0 - np.cos(np.linspace(0.0, np.pi, n))) for n in need]
            Ball = self._basis(np.concatenate(ts))
            for n, part in zip(need, np.split(Ball, np.cumsum(need)[:-1])):
                self._Bn[n] = part
        for i in np.nonzero(has)[0]:
            B = self._Bn[int(n_nose[i])]
            ty, tz = B @ py[i], B @ pz[i]
            ty[0], ty[-1] = 0.0, w[i]
            j0, j1 = np.searchsorted(y, [0.0, w[i]], side="left")[0], np.searchsorted(y, w[i], side="right")
            if j1 > j0:
                out[i, j0:j1] = np.maximum(out[i, j0:j1], np.interp(y[j0:j1], ty, tz))
        lo, hi = yc_m - hw, yc_p + hw  # the outermost feet
        return np.where((Y < lo[:, None]) | (Y > hi[:, None]), _NO_RAIL, out)


def sliced_heights(crossing, xs, y) -> np.ndarray:
    """SlicedCrossing.section(x).height(y) for all xs at once (x clipped to the slices)."""
    y = np.asarray(y, dtype=float)
    sx, gy, gz = crossing.x, crossing.y, crossing.z
    x = np.clip(np.asarray(xs, dtype=float), sx[0], sx[-1])
    i = np.clip(np.searchsorted(sx, x, side="right") - 1, 0, len(sx) - 2)
    t = ((x - sx[i]) / (sx[i + 1] - sx[i]))[:, None]
    # the slice grid is strictly increasing, so both interpolation orders of
    # Section.height agree: interpolate the slices laterally first (one weight set)
    j = np.clip(np.searchsorted(gy, y, side="right") - 1, 0, len(gy) - 2)
    ty = np.clip((y - gy[j]) / (gy[j + 1] - gy[j]), 0.0, 1.0)
    zl = gz[:, j] * (1.0 - ty) + gz[:, j + 1] * ty  # (n_slices, ny)
    z = (1.0 - t) * zl[i] + t * zl[i + 1]
    return np.where((y < gy[0]) | (y > gy[-1]), _NO_RAIL, z)
