"""A crossing given as measured or tabulated cross-sections (a slice set).

Each slice's points are joined by their spline (Profile.splined, as CONTACT joins profile
points) and its upper surface put on one lateral grid (GRID_DY_MM); between slices the
surface is interpolated linearly in x at fixed y. That is exact at the slices and, between them,
as good as the slice spacing allows (a gauge face moving sideways by s/N between slices
s apart shows as a ramp rather than a moving wall): keep slices dense where the nose
changes, as measured sets are.
"""

from __future__ import annotations

import hashlib
from functools import cached_property

import numpy as np

from ..errors import GeometryError
from ..profiles.profile import KINK_DEG, SPLINE_STEP_MM
from .section import Section

#: mm, lateral grid of the slices' upper surfaces: the spline step, so the contact search
#: (lateral steps down to 0.05 mm) sees the splined slices, not chords of 0.25 mm (a 5 mm
#: nose radius sags 1.6 µm over 0.25 mm: 5 % of a 30 µm approach).
GRID_DY_MM = SPLINE_STEP_MM
#: mm, vertex spacing of the solid (mesh) of a slice set.
SOLID_DY_MM = 0.25


def _upper_envelope(y: np.ndarray, z: np.ndarray, grid: np.ndarray, fill: float) -> np.ndarray:
    """z of the highest point of polyline (y, z) over each grid y; `fill` where absent."""
    if np.all(np.diff(y) >= 0):  # single-valued in y: interpolate
        left = np.interp(grid, y, z)
        right = np.interp(-grid, -y[::-1], z[::-1])  # the top of any vertical face
        return np.where((grid < y[0]) | (grid > y[-1]), fill, np.maximum(left, right))
    # every (segment, grid point under it) pair at once; a vertical face counts its top
    y0, y1, z0, z1 = y[:-1], y[1:], z[:-1], z[1:]
    i0 = np.searchsorted(grid, np.minimum(y0, y1), side="left")
    i1 = np.searchsorted(grid, np.maximum(y0, y1), side="right")
    cnt = np.maximum(i1 - i0, 0)
    seg = np.repeat(np.arange(len(y0)), cnt)
    gi = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt) + i0[seg]
    dy = y1[seg] - y0[seg]
    flat = dy == 0
    t = np.where(flat, 0.0, (grid[gi] - y0[seg]) / np.where(flat, 1.0, dy))
    zz = np.where(flat, np.maximum(z0[seg], z1[seg]), z0[seg] + t * (z1[seg] - z0[seg]))
    out = np.full(grid.shape, -np.inf)
    np.maximum.at(out, gi, zz)
    return np.where(np.isfinite(out), out, fill)


class SlicedCrossing:
    """Geometry of a SliceSet (crossgauge.profiles.slices), mm, design frame.

    The x origin is the slice set's own (CONTACT's U_OFFSET applied); say in the device
    definition where its tip point lies if it differs.
    """

    kind = "slices"

    def __init__(self, sliceset, x_range: tuple[float, float] | None = None, dy: float = GRID_DY_MM,
                 spline: bool = True):
        """spline: join point-data slices by their spline (False: as polylines, for slices
        sampled from a design's formulas, e.g. a measured crossing built on the design)."""
        xs = np.asarray(sliceset.x_mm, dtype=float)
        keep = np.ones(len(xs), dtype=bool)
        if x_range is not None:
            # Keep the slices inside the range plus one on each side, to interpolate.
            lo = max(np.searchsorted(xs, x_range[0], side="right") - 1, 0)
            hi = min(np.searchsorted(xs, x_range[1], side="left") + 1, len(xs))
            keep[:] = False
            keep[lo:hi] = True
        self.sliceset = sliceset
        self.spline = bool(spline)
        self.name = sliceset.name
        self.x = xs[keep]
        # point data joined by their spline (Profile.splined: kinks in a polyline gap
        # concentrate contact pressure); slices sampled from a formula as they are
        profiles = [p.splined() if spline and p.is_point_data else p for p, k in zip(sliceset.slices, keep) if k]
        if len(self.x) < 2:
            raise GeometryError(f"slice set {self.name!r} needs at least 2 slices in the range")
        for xk, p in zip(self.x, profiles):
            across = float(np.ptp(np.asarray(p.y, dtype=float)))
            if not across >= 2 * dy:
                raise GeometryError(f"slice set {self.name!r}: the slice at x = {xk:g} mm spans "
                                    f"{across:g} mm across: a slice is a cross-section of the rails, "
                                    "its points spread over their width")
        y_lo = min(float(np.min(p.y)) for p in profiles)
        y_hi = max(float(np.max(p.y)) for p in profiles)
        self.floor_z = min(float(np.min(p.z)) for p in profiles)
        n = int(np.ceil((y_hi - y_lo) / dy))
        self.y = np.linspace(y_lo, y_lo + n * dy, n + 1)
        self.z = np.vstack(
            [_upper_envelope(np.asarray(p.y), np.asarray(p.z), self.y, self.floor_z) for p in profiles]
        )
        self.x_extent = (float(self.x[0]), float(self.x[-1]))
        self.x_tip = 0.0

    @cached_property
    def hash(self) -> str:
        h = hashlib.sha256(f"spline {self.spline} {SPLINE_STEP_MM} {KINK_DEG} grid {self.y[1] - self.y[0]:.6g}".encode())
        h.update(np.ascontiguousarray(self.sliceset.x_mm, dtype="<f8").tobytes())
        for p in self.sliceset.slices:
            h.update(np.ascontiguousarray(p.y, dtype="<f8").tobytes())
            h.update(np.ascontiguousarray(p.z, dtype="<f8").tobytes())
        return h.hexdigest()[:12]

    def section(self, x: float, max_step: float | None = None) -> Section:
        """Cross-section at x (mm), interpolated between the bracketing slices."""
        x = float(np.clip(x, self.x[0], self.x[-1]))
        i = int(np.clip(np.searchsorted(self.x, x, side="right") - 1, 0, len(self.x) - 2))
        t = (x - self.x[i]) / (self.x[i + 1] - self.x[i])
        z = (1 - t) * self.z[i] + t * self.z[i + 1]
        return Section(x=x, surface=np.column_stack([self.y, z]), floor_z=self.floor_z)

    def exact_height(self, x: float, y) -> np.ndarray:
        return self.section(x).height(y)

    def solid(self, tolerance: float = 0.02):
        from .solid import heightfield_solid

        # a vertex every SOLID_DY_MM (the contact grid is finer than a mesh needs);
        # merging the flat parts within a quarter of the tolerance cuts the triangles
        # about ninefold (UK 1:9.25 set).
        k = max(int(round(SOLID_DY_MM / (self.y[1] - self.y[0]))), 1)
        solid = heightfield_solid(self.x, self.y[::k], self.z[:, ::k], self.floor_z - 20.0)
        return solid.simplify(tolerance / 4.0)
