"""Point data joined by their spline (Profile.splined), against analytic shapes.

Outside truth: the circle and the straight lines the points were taken from. A chord
between points h apart on a radius R sags h^2/(8R) below the arc (6.3 µm for h = 0.5 mm on
the R5 corner of a crossing nose); an interpolating cubic spline's error is of order
h^4/R^3 (well under 0.1 µm there), and its curvature is the arc's, where a polyline has
none between its points and a kink at each.
"""

import numpy as np
import pytest

from crossgauge.profiles.profile import SPLINE_STEP_MM, Profile


def _arc(radius, step, span_rad=1.2):
    t = np.arange(-span_rad / 2, span_rad / 2 + 1e-12, step / radius)
    return Profile("arc", radius * np.sin(t), radius * np.cos(t) - radius, "rail", "points")


@pytest.mark.parametrize("radius,step", [(5.0, 0.5), (13.0, 0.5), (300.0, 1.0)])
def test_points_on_a_circle_give_the_circle(radius, step):
    p = _arc(radius, step)
    q = p.splined()
    r = np.hypot(q.y, q.z + radius)
    inner = np.abs(q.y) < 0.45 * radius * 1.2 * 0.8  # away from the not-a-knot ends
    assert np.max(np.abs(r[inner] - radius)) < 1e-4  # mm: 0.1 µm
    # the chords of the polyline sag h^2/(8R) at their middles: the spline does not
    mid = p.resampled(step / 20.0)
    sag = np.max(radius - np.hypot(mid.y, mid.z + radius))
    assert sag == pytest.approx(step**2 / (8 * radius), rel=0.02)
    # curvature of the samples (three-point circle) is 1/R inside
    d = np.diff(np.column_stack([q.y, q.z]), axis=0)
    ang = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    ds = np.hypot(d[:, 0], d[:, 1])
    kappa = np.abs(np.diff(ang)) / (0.5 * (ds[1:] + ds[:-1]))
    assert np.median(kappa[inner[1:-1]]) == pytest.approx(1.0 / radius, rel=0.02)
    # sampled every SPLINE_STEP_MM or finer, through every data point
    assert np.max(ds) <= SPLINE_STEP_MM * 1.001
    assert np.all(np.isin(np.round(p.y, 9), np.round(q.y, 9)))


def test_a_kink_and_a_long_face_stay_sharp_and_straight():
    # a flat top 0.25 mm sampled, a 90-degree corner, a vertical wall sampled 0.25 mm,
    # then one long straight segment (missing data) down to a floor sampled again
    top = np.column_stack([np.arange(-10.0, 0.0 + 1e-9, 0.25), np.zeros(41)])
    wall = np.column_stack([np.zeros(20), -np.arange(0.25, 5.0 + 1e-9, 0.25)])
    floor = np.column_stack([np.arange(12.0, 20.0 + 1e-9, 0.25), np.full(33, -30.0)])
    pts = np.vstack([top, wall, floor])
    q = Profile("step", pts[:, 0], pts[:, 1], "rail", "points").splined()
    assert np.max(q.z) < 1e-9  # no overshoot above the top at the corner
    assert np.max(q.y[q.z > -5.0]) < 1e-9  # nor beyond the wall
    seg = (q.y > 0.0) & (q.y < 12.0)  # the long segment: on the straight line
    line = -5.0 + (q.y[seg] / 12.0) * -25.0
    assert np.max(np.abs(q.z[seg] - line)) < 1e-9
