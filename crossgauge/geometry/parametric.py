"""The parametric crossing: wing rails and nose of a design, exact at any x.

Plan view (design frame, mm): the nose lies between its gauge lines y = 0 (main route,
straight) and y = w(x) = (x - x_theoretical)/N (diverging route). The main-route wing
rail lies on the +y side with its gauge line one flangeway beyond the diverging gauge
line; the diverging-route wing rail lies on the -y side, one flangeway beyond y = 0.
Before the throat each wing rail is the straight closure rail of its route; it bends into
its flared line over the knuckle length (a parabolic transition, continuous in slope).

Heights: each wing rail is a rail head (54E1/60E1) whose top is raised by d with a
cosine-shaped bend between L1 and L2 before TP. The nose crown height runs through the
five section heights by monotone cubic (PCHIP) interpolation in x, so it never falls;
each nose cross-section is a clamped cubic B-spline with 6 control points from the top of
the main side face, over the crown, to the top of the diverging side face.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
from scipy.interpolate import BSpline, PchipInterpolator

from ..profiles.rails import rail_head
from .design import Design
from .section import Part, Section

KNOTS = np.array([0, 0, 0, 0, 1 / 3, 2 / 3, 1, 1, 1, 1], dtype=float)
SIDE_DROP_CTRL = 0.35  # P1, P4 sit this fraction of the edge drop below the crown: gives a
# crown radius of a few hundred mm at section V, like a rail's R300, so wheels meet a
# convex nose (a flat crown under a concave worn tread would be conformal).


def _knuckle(u: np.ndarray, n: float, length: float) -> np.ndarray:
    """Smooth max(0, u/n): 0 before, u/n after, a parabola over `length` (mm) around 0."""
    u = np.asarray(u, dtype=float)
    if length <= 0:
        return np.maximum(u, 0.0) / n
    half = length / 2
    out = np.where(u >= half, u / n, 0.0)
    mid = np.abs(u) < half
    return np.where(mid, (u + half) ** 2 / (2 * n * length), out)


class ParametricCrossing:
    """Exact geometry of a `Design`. All lengths mm, design frame."""

    kind = "parametric"

    def __init__(self, design: Design):
        self.design = design
        self.name = design.name
        self.head = rail_head(design.rail_profile)
        self.n = float(design.crossing_number)
        self.floor_z = -design.flangeway_depth
        self.x_extent = design.x_extent
        sx = np.array(design.section_x)
        self._height = PchipInterpolator(sx, np.array(design.nose.section_heights))
        g = design.nose.ground_from
        self._parent_height = PchipInterpolator(sx, np.array(g.section_heights)) if g else None
        self._sx = sx

    @cached_property
    def hash(self) -> str:
        return self.design.hash

    # --- plan view ---
    def wing_gauge_y(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Gauge lines (mm) of the diverging-route (-y) and main-route (+y) wing rails."""
        d = self.design
        u = np.asarray(x, dtype=float) - d.x_throat
        k = d.knuckle_length
        return -d.flangeway_width - _knuckle(-u, self.n, k), _knuckle(u, self.n, k)

    def wing_raise(self, x) -> np.ndarray:
        """Raise (mm) of the wing rail tops above the running surface at x (mm)."""
        w = self.design.wing_rail
        x0, x1 = -w.bend_start_before_tp, -w.bend_end_before_tp
        s = np.clip((np.asarray(x, dtype=float) - x0) / (x1 - x0), 0.0, 1.0)
        return w.raise_mm * 0.5 * (1.0 - np.cos(np.pi * s))

    def nose_width(self, x) -> np.ndarray:
        return (np.asarray(x, dtype=float) - self.design.x_theoretical) / self.n

    def nose_height(self, x) -> np.ndarray:
        """Nose crown z (mm) at x (mm): PCHIP through the sections, constant beyond V;
        for a design ground from a parent, never above the parent's crown."""
        x = np.clip(np.asarray(x, dtype=float), self._sx[0], self._sx[-1])
        if self._parent_height is None:
            return self._height(x)
        return np.minimum(self._height(x), self._parent_height(x))

    @property
    def x_tip(self) -> float:
        return self.design.x_tip

    # --- the nose cross-section ---
    def nose_control_points(self, x: float) -> np.ndarray:
        """(6, 2) float, mm: B-spline control points P0..P5 (y, z) of the nose at x."""
        nose = self.design.nose
        w = float(self.nose_width(x))
        h = float(self.nose_height(x))
        e = min(nose.edge_drop_max, 0.5 * w)
        w_v = float(self.nose_width(self._sx[-1]))
        y2 = min(0.3 * w, nose.p2_lateral_max)
        y3 = float(np.clip(nose.p3_lateral * w / w_v, y2 + 0.01 * w, 0.99 * w))
        zc = h - SIDE_DROP_CTRL * e
        pts = np.array(
            [[0.0, h - e], [0.0, zc], [y2, h], [y3, h], [w, zc], [w, h - e]], dtype=float
        )
        # Lift the curve so that its highest point is the crown height h exactly.
        spline = BSpline(KNOTS, pts, 3)
        t = np.linspace(0.0, 1.0, 801)
        pts[:, 1] += h - spline(t)[:, 1].max()
        return pts

    def nose_spline(self, x: float) -> BSpline:
        return BSpline(KNOTS, self.nose_control_points(x), 3)

    @staticmethod
    def _nose_params(n: int) -> np.ndarray:
        # Cosine spacing: more points near the side faces where the curve turns fastest.
        return 0.5 * (1.0 - np.cos(np.linspace(0.0, np.pi, n)))

    # --- sections ---
    def wing_outline(self, x: float, side: int, z_bottom: float, max_step: float = 0.5):
        """(n, 2) mm: top of a wing rail at x; side -1 (diverging) or +1 (main route)."""
        g_minus, g_plus = self.wing_gauge_y(x)
        half = self.head.half_width_at(-14.0)  # gauge line is 14 mm below the top
        yc = float(g_plus) + half if side > 0 else float(g_minus) - half
        o = self.head.outline(z_bottom - float(self.wing_raise(x)), max_step)
        return o + np.array([yc, float(self.wing_raise(x))])

    def nose_outline(self, x: float, z_bottom: float, n: int = 161) -> np.ndarray:
        """(n + 2, 2) mm: nose top from the main side-face foot to the diverging one."""
        top = self.nose_spline(x)(self._nose_params(n))
        top[0, 0], top[-1, 0] = 0.0, float(self.nose_width(x))  # exact faces
        foot_l = [[0.0, z_bottom]]
        foot_r = [[top[-1, 0], z_bottom]]
        return np.vstack([foot_l, top, foot_r])

    def has_nose(self, x: float) -> bool:
        return x >= self.x_tip

    def section(self, x: float, max_step: float = 0.5) -> Section:
        """The exact cross-section at x (mm), sampled at most `max_step` mm on the rails."""
        x = float(x)
        fz = self.floor_z
        parts = [Part("wing_diverging", self.wing_outline(x, -1, fz, max_step))]
        if self.has_nose(x):
            # Cosine spacing is at most pi/2 times the mean spacing: keep it below max_step.
            n = int(np.clip(np.ceil(1.6 * float(self.nose_width(x)) / max_step), 161, 4001))
            parts.append(Part("nose", self.nose_outline(x, fz, n=n)))
        parts.append(Part("wing_main", self.wing_outline(x, +1, fz, max_step)))
        surface = np.vstack([p.outline for p in parts])
        return Section(x=x, surface=surface, floor_z=fz, parts=tuple(parts))

    def exact_height(self, x: float, y) -> np.ndarray:
        """Upper surface z (mm) at (x, y) from the analytic arcs and the B-spline itself.

        Independent of the sampled polylines: the reference the templates and meshes are
        tested against.
        """
        y = np.atleast_1d(np.asarray(y, dtype=float))
        g_minus, g_plus = (float(v) for v in self.wing_gauge_y(x))
        half = self.head.half_width_at(-14.0)
        raise_ = float(self.wing_raise(x))
        z = np.full_like(y, self.floor_z)
        for yc in (g_minus - half, g_plus + half):
            z = np.maximum(z, raise_ + self.head.height(y - yc))
        if self.has_nose(x):
            spline = self.nose_spline(x)
            w = float(self.nose_width(x))
            on = (y >= 0.0) & (y <= w)
            yi = y[on]
            # t where the spline's y is yi: bisection on all points at once (y(0) = 0 < yi <
            # y(1) = w), 47 halvings to 1e-14 in t; the ends exactly
            lo, hi = np.zeros_like(yi), np.ones_like(yi)
            for _ in range(47):
                mid = 0.5 * (lo + hi)
                below = spline(mid)[:, 0] < yi
                lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
            t = np.where(yi == 0.0, 0.0, np.where(yi == w, 1.0, 0.5 * (lo + hi)))
            z[on] = np.maximum(z[on], spline(t)[:, 1])
        return z

    def solid(self, tolerance: float = 0.02):
        """Watertight manifold3d solid of the running part (see solid.py)."""
        from .solid import parametric_solid

        return parametric_solid(self, tolerance=tolerance)
