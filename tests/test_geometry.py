"""The crossing model against independent constructions of the same geometry."""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crossgauge.geometry import ParametricCrossing, design_from_dict, load_crossing
from crossgauge.geometry.parametric import KNOTS
from conftest import REPO


def _cox_de_boor(t, knots, ctrl, k=3):
    """Textbook B-spline evaluation (Cox-de Boor recursion), independent of scipy."""

    def basis(i, p, u):
        if p == 0:
            last = u == knots[-1] and knots[i] < knots[i + 1] == knots[-1]
            return 1.0 if (knots[i] <= u < knots[i + 1]) or last else 0.0
        out = 0.0
        if knots[i + p] > knots[i]:
            out += (u - knots[i]) / (knots[i + p] - knots[i]) * basis(i, p - 1, u)
        if knots[i + p + 1] > knots[i + 1]:
            out += (knots[i + p + 1] - u) / (knots[i + p + 1] - knots[i + 1]) * basis(i + 1, p - 1, u)
        return out

    return np.array([sum(basis(i, k, u) * ctrl[i] for i in range(len(ctrl))) for u in t])


def test_nose_section_is_the_clamped_cubic_bspline(ref_crossing):
    for x in (0.0, 150.0, 420.0, 1050.0):
        ctrl = ref_crossing.nose_control_points(x)
        t = np.linspace(0, 1, 41)
        ours = ref_crossing.nose_spline(x)(t)
        assert np.abs(ours - _cox_de_boor(t, KNOTS, ctrl)).max() < 1e-9
        # Clamped: passes through P0 and P5, with vertical side tangents (P0P1, P4P5).
        assert np.allclose(ours[0], ctrl[0]) and np.allclose(ours[-1], ctrl[-1])
        assert ctrl[0, 0] == ctrl[1, 0] and ctrl[4, 0] == ctrl[5, 0]


def test_crown_heights_and_widths_at_the_five_sections(ref_crossing):
    d = ref_crossing.design
    for x, h in zip(d.section_x, d.nose.section_heights):
        nose = ref_crossing.section(x).parts[1].outline
        assert nose[:, 1].max() == pytest.approx(h, abs=1e-3)
        assert nose[-1, 0] - nose[0, 0] == pytest.approx(d.tip_width + x / d.crossing_number)


def _gauge_points(section, z_level):
    """y where the surface crosses z_level, found on the polyline itself."""
    y, z = section.surface[:, 0], section.surface[:, 1]
    above = z >= z_level
    idx = np.flatnonzero(np.diff(above.astype(int)) != 0)
    return np.array([y[i] + (z_level - z[i]) * (y[i + 1] - y[i]) / (z[i + 1] - z[i]) for i in idx])


def test_flangeways_are_their_design_width_at_the_gauge_line(ref_crossing):
    from crossgauge.geometry.section import Section

    d = ref_crossing.design
    for x in (300.0, 600.0, 1000.0):
        s = ref_crossing.section(x)
        wing_minus, nose, wing_plus = (Section(x, p.outline, s.floor_z) for p in s.parts)
        # Wing gauge lines: 14 mm below the raised rail top (EN 13848); nose gauge lines:
        # its vertical side faces, found below where the B-spline meets them.
        gm = _gauge_points(wing_minus, 3.0 - 14.0)[-1]
        gp = _gauge_points(wing_plus, 3.0 - 14.0)[0]
        n0, n1 = nose.surface[0, 0], nose.surface[-1, 0]
        assert n0 - gm == pytest.approx(d.flangeway_width, abs=0.01)
        assert gp - n1 == pytest.approx(d.flangeway_width, abs=0.01)
        assert n1 - n0 == pytest.approx(ref_crossing.nose_width(x))


def test_sampled_section_matches_the_analytic_surface(ref_crossing):
    rng = np.random.default_rng(1)
    for x in (-900.0, -200.0, 80.0, 333.0, 777.0, 1200.0):
        s = ref_crossing.section(x, max_step=0.25)
        y = rng.uniform(*s.y_range, 400)
        z = ref_crossing.exact_height(x, y)
        err = np.abs(s.height(y) - z)
        # Where the surface is no steeper than 45 degrees (the running tops), the polyline
        # is within its chord error; on steep faces a vertical error means nothing.
        gentle = np.abs(np.gradient(z[np.argsort(y)], np.sort(y)))[np.argsort(np.argsort(y))] < 1.0
        assert err[gentle].max() < 2e-3


def _slice_top(solid, x, y):
    """Top z of the manifold's cross-section at x, at lateral positions y (slow, exact)."""
    from shapely.geometry import LineString, Polygon
    from shapely.ops import unary_union

    # (x, y, z) -> (y, z, x): slicing at height x cuts the plane x = const.
    polys = solid.transform([[0, 1, 0, 0], [0, 0, 1, 0], [1, 0, 0, 0]]).slice(x).to_polygons()
    shape = unary_union([Polygon(p) for p in polys if len(p) >= 3]).buffer(0)
    tops = []
    for yi in y:
        cut = shape.intersection(LineString([(yi, -500), (yi, 500)]))
        tops.append(cut.bounds[3] if not cut.is_empty else np.nan)
    return np.array(tops)


def test_solid_is_watertight_manifold_and_follows_the_exact_surface(ref_crossing):
    import manifold3d as mf
    import trimesh

    from crossgauge.geometry.solid import mesh_arrays

    solid = ref_crossing.solid()
    assert solid.status() == mf.Error.NoError and solid.genus() == 0
    v, f = mesh_arrays(solid)
    tm = trimesh.Trimesh(v, f, process=False)
    assert tm.is_watertight and tm.is_winding_consistent and tm.volume > 0
    # Cuts of the mesh at x between stations lie on the exact surface within the loft
    # tolerance (0.02 mm between stations) plus the lateral chords of the lofted polygons,
    # which on a 45-degree corner show vertically: 0.05 mm on the running tops.
    for x in (-700.3, 10.7, 212.9, 505.5, 1049.1):
        s = ref_crossing.section(x)
        y = np.linspace(*s.y_range, 300)
        z_exact = ref_crossing.exact_height(x, y)
        slope = np.abs(np.gradient(z_exact, y))
        ok = slope < 1.0
        z_mesh = _slice_top(solid, x, y[ok])
        assert np.nanmax(np.abs(z_mesh - z_exact[ok])) < 0.05


def _design(n, heights, raise_mm, p3_frac, tip):
    data = json.loads((REPO / "optimisation" / "ref.json").read_text())
    data.update(name=f"n{n}", crossing_number=n, tip_width=tip)
    w_v = tip + 70.0
    data["nose"].update(section_heights=heights, p3_lateral=p3_frac * w_v)
    data["wing_rail"]["raise_mm"] = raise_mm
    return design_from_dict(data)


design_strategy = st.builds(
    _design,
    n=st.sampled_from([9.0, 12.0, 15.0, 18.0]),
    heights=st.lists(st.floats(0.0, 5.0), min_size=5, max_size=5).map(
        lambda steps: list(np.round(-20.0 + np.cumsum(steps) * (20.0 / max(sum(steps), 1e-9)) * 0.9, 3))
    ),
    raise_mm=st.floats(0.0, 6.0),
    p3_frac=st.floats(0.3, 0.8),
    tip=st.floats(5.0, 15.0),
)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(design_strategy)
def test_random_designs_give_one_closed_body(design):
    import manifold3d as mf

    c = ParametricCrossing(design)
    solid = c.solid()
    assert solid.status() == mf.Error.NoError and solid.genus() == 0
    lo = solid.bounding_box()
    assert lo[0] == pytest.approx(c.x_extent[0]) and lo[3] == pytest.approx(c.x_extent[1])


def test_uk_slices_model_reproduces_the_measured_slices(testbank):
    path = testbank / "profiles" / "uk_crossing.slcs"
    c = load_crossing(path, x_range=(-1000.0, 2200.0))
    # Read one slice file directly: two columns, metres, z positive downward (CONTACT).
    raw = np.loadtxt(testbank / "profiles" / "uk_crossing" / "Crossing_60.txt")
    y, z = raw[:, 0] * 1000.0, -raw[:, 1] * 1000.0
    x60 = float(c.sliceset.x_mm[59])
    h = c.section(x60).height(y)
    slope = np.abs(np.gradient(z, y))
    ok = slope < 1.0
    # The model samples the slices on a 0.25 mm lateral grid: where a data vertex falls
    # between grid points on a bend, the grid's chord is a few hundredths off.
    assert np.abs(h[ok] - z[ok]).max() < 0.03
    import trimesh

    from crossgauge.geometry.solid import mesh_arrays

    v, f = mesh_arrays(c.solid())
    assert trimesh.Trimesh(v, f, process=False).is_watertight


def test_a_design_ground_from_its_parent_stands_nowhere_above_it(ref_crossing):
    """Grinding only removes steel. Lowering section III lifts the monotone (PCHIP) crown
    between sections I and II (the end slope at II falls); with `ground_from` the crown is
    the lower of both profiles, so the child lies at or below the parent everywhere."""
    parent = ref_crossing.design
    x1, x2, x3, x4 = parent.variables
    child = parent.with_variables(x1 - 1.2, x2 - 0.2, x3, x4 - 0.5, name="child")
    xs = np.arange(parent.x_extent[0], parent.x_extent[1], 5.0)
    ys = np.arange(-110.0, 200.0, 0.5)
    free = ParametricCrossing(child)
    ground = ParametricCrossing(child.ground_from_design(parent))
    # analytic check of the coupling: the unconstrained child's crown rises above the
    # parent's between sections I and II
    sx = parent.section_x
    xi = np.linspace(sx[0], sx[1], 200)
    assert np.max(free.nose_height(xi) - ref_crossing.nose_height(xi)) > 0.02
    worst = -np.inf
    for x in xs:
        worst = max(worst, float(np.nanmax(ground.exact_height(x, ys) - ref_crossing.exact_height(x, ys))))
    assert worst <= 1e-9
    # where the new profile is lower it is the child's own (the section heights hold)
    for i in (2, 3, 4):
        assert ground.nose_height(sx[i]) == pytest.approx(child.nose.section_heights[i], abs=1e-9)
    # the record survives a round trip and changes the hash
    again = design_from_dict(json.loads(ground.design.to_json()), source="test")
    assert again.nose.ground_from.hash == parent.hash and again.hash != child.hash


def test_exact_height_solves_the_nose_spline_as_brentq_does():
    """exact_height's nose (all points bisected at once) against scipy's brentq solving the
    B-spline's y(t) = y for each point alone: the same heights to 1e-9 mm."""
    from scipy.optimize import brentq

    c = load_crossing(REPO / "optimisation" / "opt1.json")
    for x in (30.0, 400.0, 1100.0):
        spline, w = c.nose_spline(x), float(c.nose_width(x))
        y = np.linspace(0.01, w - 0.01, 57)
        z_nose = np.array([float(spline(brentq(lambda t: spline(t)[0] - yi, 0.0, 1.0, xtol=1e-13))[1])
                           for yi in y])
        z = c.exact_height(x, y)
        assert np.all(z >= z_nose - 1e-9)  # the surface is the highest of its parts
        top = z <= z_nose + 1e-6  # where the nose is that highest part, its height is the spline's
        assert top.sum() > 10
        np.testing.assert_allclose(z[top], z_nose[top], atol=1e-9)
