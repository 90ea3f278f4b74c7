"""Rigid contact search and strip normal contact against outside truths on real profile
files of the CONTACT test bank (skipped when the bank is absent, see conftest.testbank).

1. Manchester contact benchmark pair (Shackleton & Iwnicki, "Comparison of wheel-rail
   contact codes for railway vehicle simulation: an introduction to the Manchester Contact
   Benchmark and initial results", Vehicle System Dynamics 46 (2008) 129-149): S1002 on
   UIC60 inclined 1:40, wheelset gauge 1435 mm (14 mm below the top), back-to-back
   1360 mm, r0 460 mm. The benchmark's published per-code tables could not be found
   (only the paper's figures are cited); the truths here are
   - the rail file's own geometry: it is already canted 1:40 (its header says so; the
     60E1 head is symmetric about its axis, EN 13674-1), so the search takes it upright;
   - CONTACT (Vollebregt & Kalker, open source, github.com/eve70a/CONTACT,
     examples/mbench_a22_right.ref_out, case 1: y_ws = 0, no roll or yaw): rigid first
     touch at z_ws = 0.1821 mm (wheelset down);
   - a brute-force first-touch search on the digitised points written here (numpy and
     scipy.signal only, nothing of crossgauge.contact), which also gives the shift at
     which the flange meets the gauge face and the rolling radius difference.
2. Circle on circle and circle on a plane (circ_r100.prw, circ_r300.prr, flat_plane.prr):
   first touch, contact point, contact angle and curvatures exact from geometry.
3. Two patches on a real profile: a measured wheel (Car7358) on 54E1 inclined 1:40 at a
   shift where two gap minima lie 0.040 mm apart: the contact table's strip-method force
   against the boundary-element solution of the half-space (Kalker 1990) on the actual
   3-D gap built here from the two profiles and the wheel radius.

Lengths mm, angles rad unless named _deg, forces N.
"""

import math

import numpy as np
import pytest

from crossgauge.contact.normal import LEVELS_MM, bem_normal
from crossgauge.contact.search import PlainRailSurface, contact_search
from crossgauge.contact.tables import plain_rail_table
from crossgauge.profiles import read_profile

R0 = 460.0  # mm, nominal rolling radius of the benchmark wheelset
#: mm, taping line outside the gauge line of a centred wheelset: back-to-back 1360,
#: taping line 70 mm from the flange back (EN 13715), gauge 1435
TAPING_OFF_GAUGE = 1360.0 / 2 + 70.0 - 1435.0 / 2
GAUGE_DEPTH = 14.0  # mm below the rail top, where the gauge is measured (EN 13848-1)
#: mm, search grid of the benchmark comparisons: where S1002 meets UIC60 the gap is
#: nearly conformal (at y_w = 6.5 mm five maxima of the digitised gap lie within 0.5 µm
#: over 0.75 mm of the flange root, across which the wheel slope turns by 4 deg), so the
#: first-touch point is ill-conditioned; the default 0.25 mm grid puts it up to 0.18 mm
#: (0.8 deg) from the exact maximum there, 0.05 mm within 0.04 mm (0.1 deg).
DS_BENCH = 0.05
#: mm, maxima of the brute-force touch height this close to the highest are ties: either
#: is the first touch (at y_w = 5 mm two lie 0.34 mm apart within 0.03 µm)
TIE_MM = 5e-4


def _profile(testbank, name):
    return read_profile(testbank / "profiles" / name)


@pytest.fixture(scope="module")
def mbench(testbank):
    return _profile(testbank, "MBench_S1002_v3.prw"), _profile(testbank, "MBench_UIC60_v3.prr")


# ---------------------------------------------------------------- brute force (independent)
def _gauge_y(y, z):
    """Lateral position of the rail's gauge point: where the gauge side (smaller y)
    first reaches GAUGE_DEPTH below the top, linear between the digitised points."""
    d = np.max(z) - GAUGE_DEPTH
    i = int(np.nonzero(z >= d)[0][0])  # first point (from the gauge side) at or above it
    return float(y[i - 1] + (d - z[i - 1]) * (y[i] - y[i - 1]) / (z[i] - z[i - 1]))


def _spline_points(profile, step=0.01):
    """The profile's points joined by the interpolating parametric cubic spline in chord
    length (not-a-knot), as CONTACT joins profile points (smoothing 0) and crossgauge
    says it does (Profile.splined); built here with scipy's CubicSpline, sampled every
    `step` mm of chord. These benchmark files have no kinks on their running surfaces."""
    from scipy.interpolate import CubicSpline

    y, z = np.asarray(profile.y, dtype=float), np.asarray(profile.z, dtype=float)
    c = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(y), np.diff(z)))))
    keep = np.concatenate(([True], np.diff(c) > 0))
    cs = CubicSpline(c[keep], np.column_stack([y[keep], z[keep]]))
    q = cs(np.arange(0.0, c[-1], step))
    return q[:, 0], q[:, 1]


def _brute_first_touch(wheel, rail, y_w, step=0.002):
    """Every separate maximum of the touch height u(y) = z_rail(y) + F(S(y)) of a wheel
    shifted y_w (mm, towards its field side) over a plain rail, from the splined points:
    frame y = 0 at the gauge point, z = 0 at the top, S = y - TAPING_OFF_GAUGE - y_w.
    On a rail uniform along x the first touch is in the axle plane (the wheel circle
    is highest there), so the problem is 2-D. Returns arrays y (frame), u, S, gamma
    (the wheel's slope angle over S ± 0.25 mm) of the maxima, highest first."""
    from scipy.signal import find_peaks

    assert np.all(np.diff(rail.y) > 0) and np.all(np.diff(wheel.y) > 0), "single-valued profiles only"
    (ry, rz), (wy, wz) = _spline_points(rail), _spline_points(wheel)
    y = np.arange(ry[0], ry[-1], step)
    s = y - _gauge_y(ry, rz) - TAPING_OFF_GAUGE - y_w
    on = (s >= wy[0]) & (s <= wy[-1])
    y, s = y[on], s[on]
    u = np.interp(y, ry, rz) - np.max(rz) + np.interp(s, wy, wz)
    pk = find_peaks(np.r_[-np.inf, u, -np.inf], prominence=1e-4)[0] - 1
    pk = pk[np.argsort(-u[pk])]
    slope = (np.interp(s[pk] + 0.25, wy, wz) - np.interp(s[pk] - 0.25, wy, wz)) / 0.5
    return y[pk] - _gauge_y(ry, rz), u[pk], s[pk], np.arctan(-slope)


def _first_touch(surf, wheel, y_w, **kw):
    """crossgauge's highest contact point (the first to touch)."""
    return contact_search(surf, wheel, 0.0, y_w, r0=R0, **kw)[0]


# ---------------------------------------------------------------- 1. Manchester benchmark
def test_mbench_rail_file_is_canted_1_in_40(mbench):
    # the file's head is the EN 13674-1 60E1 head (as crossgauge.profiles.rails draws it)
    # canted 1:40: both put on their gauge point and top, their heights agree to 0.05 mm
    # over the head (measured 0.047); upright they differ by 0.61 mm, at 1:20 by 0.81
    _, rail = mbench
    file_head = PlainRailSurface(rail)
    y = np.linspace(0.5, 70.0, 300)

    def worst(inclination):
        return np.abs(file_head.height_y(y) - PlainRailSurface("60E1", inclination).height_y(y)).max()

    assert worst(1 / 40) < 0.06
    assert worst(0.0) > 0.5 and worst(1 / 20) > 0.5


def test_mbench_centred_first_touch_as_contact(mbench):
    wheel, rail = mbench
    p = _first_touch(PlainRailSurface(rail), wheel, 0.0)
    # CONTACT, examples/mbench_a22_right.ref_out case 1: "0, NR, z_ws, Fz: 0.1821 0.000";
    # printed to 0.1 µm, CONTACT's profile processing differs from the linear one here
    assert p.z_touch == pytest.approx(-0.1821, abs=2e-3)


@pytest.fixture(scope="module")
def mbench_sweep(mbench):
    """First touch over wheelset shifts -8 ... 8 mm (every 0.5 mm, + towards the wheel's
    field side: its mate on the other rail then has -y_w): per shift the crossgauge point
    and the brute-force maximum it found (the highest or a tie with it) as (z of the
    highest, y, S, gamma, rolling radius r0 + F(S))."""
    wheel, rail = mbench
    surf = PlainRailSurface(rail)  # already canted
    shifts = np.arange(-8.0, 8.01, 0.5)
    pts, brute = [], []
    for y_w in shifts:
        p = _first_touch(surf, wheel, y_w, ds=DS_BENCH)
        yb, ub, sb, gb = _brute_first_touch(wheel, rail, y_w)
        tie = np.nonzero(ub >= ub[0] - TIE_MM)[0]
        k = tie[np.argmin(np.abs(yb[tie] - p.y_rail))]
        pts.append(p)
        wy, wz = _spline_points(wheel)
        brute.append((ub[0], yb[k], sb[k], gb[k], R0 + float(np.interp(sb[k], wy, wz))))
    return shifts, pts, brute


def test_mbench_contact_positions_and_angles_against_brute_force(mbench_sweep):
    errs = []
    for y_w, p, (zb, yb, sb, gb, _) in zip(*mbench_sweep):
        if not 0.0 <= y_w <= 8.0:  # the range the benchmark comparison asks
            continue
        errs.append((abs(p.z_touch - zb), abs(p.y_rail - yb), abs(p.s_wheel - sb),
                     abs(math.degrees(p.gamma - gb))))
        assert errs[-1][0] < 2e-3, y_w  # touch height, mm
        assert errs[-1][1] < 0.2 and errs[-1][2] < 0.2, y_w  # on the rail and on the wheel
        assert errs[-1][3] < 0.5, y_w  # contact angle, deg
    print("max |error| z, y_rail, S (mm), gamma (deg):", np.max(errs, axis=0))


def test_mbench_rolling_radius_difference(mbench_sweep):
    # wheelset shifted y: one wheel at y_w = y, its mate at y_w = -y; RRD = r(y) - r(-y)
    shifts, pts, brute = mbench_sweep
    r = dict(zip(shifts, (p.rolling_radius for p in pts)))
    rb = dict(zip(shifts, (b[4] for b in brute)))
    tan_g = dict(zip(shifts, (abs(math.tan(b[3])) for b in brute)))
    errs = []
    for y in shifts[shifts > 0]:
        rrd, rrd_b = r[y] - r[-y], rb[y] - rb[-y]
        assert rrd_b > 0 and rrd > 0, y  # the wheel moved towards its flange rolls larger
        errs.append(abs(rrd - rrd_b))
        # a contact 0.05 mm further along the profile (the search's grid) changes the
        # radius by 0.05 tan(gamma): 0.003 mm on the tread, 0.14 mm on the 70 deg flank
        assert errs[-1] < 0.01 + 0.05 * (tan_g[y] + tan_g[-y]), y
    print("|RRD error| (mm) per shift:", np.round(errs, 4))


def _onset(angle_deg_at, lo, hi, threshold_deg=60.0, tol=2e-3):
    """The shift in [lo, hi] (mm) where the first-touch contact angle passes threshold
    (flange contact), by bisection (angle below it at lo, above at hi)."""
    assert angle_deg_at(lo) < threshold_deg < angle_deg_at(hi)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if angle_deg_at(mid) > threshold_deg else (mid, hi)
    return 0.5 * (lo + hi)


def test_mbench_flange_contact_where_flange_meets_gauge_face(mbench):
    # the shift at which the flange flank first touches the gauge face, from the raw
    # points (brute force) and from the search; below it the contact is on the tread or
    # the flange root (< 35 deg), above it on the flank (~70 deg)
    wheel, rail = mbench
    surf = PlainRailSurface(rail)
    brute = _onset(lambda y: math.degrees(_brute_first_touch(wheel, rail, y)[3][0]), 6.0, 8.0)
    found = _onset(lambda y: math.degrees(_first_touch(surf, wheel, y, ds=DS_BENCH).gamma), 6.0, 8.0)
    print(f"flange contact from y_w = {brute:.3f} mm (brute force), {found:.3f} mm (search)")
    assert 6.0 < brute < 8.0
    assert found == pytest.approx(brute, abs=0.02)


# ---------------------------------------------------------------- 2. circles (analytic)
R_WHEEL_Y, R_RAIL_Y = 100.0, 300.0  # mm, lateral radii of circ_r100.prw and circ_r300.prr


@pytest.mark.parametrize("offset", [-120.0, -60.0, 0.0, 60.0, 120.0])
def test_circle_on_circle_exact(testbank, offset):
    # A wheel crowned R100 across (circ_r100.prw, F = sqrt(100² - S²) - 100) over a rail
    # crowned R300 (circ_r300.prr, top at y = 0): in the axle plane two convex circles
    # touch on the line through their centres, 400 mm apart. With the wheel's centre
    # `offset` mm laterally from the rail's (sin phi = offset / 400): first touch
    # u = 400 cos phi - 400 (wheel centre 100 above the wheel's lowest point, rail centre
    # 300 below its top), contact 300 sin phi from the rail's centre, angle -phi, on the
    # wheel at S = -100 sin phi.
    wheel, rail = _profile(testbank, "circ_r100.prw"), _profile(testbank, "circ_r300.prr")
    y_centre = math.sqrt(R_RAIL_Y**2 - (R_RAIL_Y - GAUGE_DEPTH) ** 2)  # frame y of the rail's centre
    y_w = y_centre + offset - TAPING_OFF_GAUGE
    p = _first_touch(PlainRailSurface(rail), wheel, y_w)
    phi = math.asin(offset / (R_WHEEL_Y + R_RAIL_Y))
    assert p.z_touch == pytest.approx((R_WHEEL_Y + R_RAIL_Y) * (math.cos(phi) - 1.0), abs=2e-4)
    assert p.y_rail == pytest.approx(y_centre + R_RAIL_Y * math.sin(phi), abs=0.05)
    assert p.s_wheel == pytest.approx(-R_WHEEL_Y * math.sin(phi), abs=0.05)
    assert math.degrees(p.gamma) == pytest.approx(-math.degrees(phi), abs=0.05)
    # Hertz curvatures: lateral 1/100 and 1/300 (convex), rolling cos(gamma)/R of the
    # body of revolution at the contact radius R = r0 + F(S)
    assert p.k_wheel_y == pytest.approx(1.0 / R_WHEEL_Y, rel=5e-3)
    assert p.k_rail_y == pytest.approx(1.0 / R_RAIL_Y, rel=5e-3)
    radius = R0 + math.sqrt(R_WHEEL_Y**2 - p.s_wheel**2) - R_WHEEL_Y
    assert p.rolling_radius == pytest.approx(radius, abs=1e-3)
    assert p.k_wheel_x == pytest.approx(math.cos(phi) / radius, rel=1e-3)
    assert p.curv_B == pytest.approx(0.5 * (1.0 / R_WHEEL_Y + 1.0 / R_RAIL_Y), rel=5e-3)


@pytest.mark.parametrize("y_w", [-20.0, 0.0, 30.0])
def test_circle_on_plane_exact(testbank, y_w):
    # the same wheel on a flat rail (flat_plane.prr, z = 0 over y = -50 ... 50; its gauge
    # point is its gauge-side end, no point lies 14 mm below): contact under the wheel's
    # lowest point S = 0, at frame y = taping line, angle 0, u = 0, lateral curvatures
    # 1/100 and 0
    wheel, rail = _profile(testbank, "circ_r100.prw"), _profile(testbank, "flat_plane.prr")
    p = _first_touch(PlainRailSurface(rail), wheel, y_w)
    assert p.z_touch == pytest.approx(0.0, abs=2e-4)
    assert p.y_rail == pytest.approx(TAPING_OFF_GAUGE + y_w, abs=0.05)
    assert p.s_wheel == pytest.approx(0.0, abs=0.05)
    assert p.gamma == pytest.approx(0.0, abs=1e-3)
    assert p.k_wheel_y == pytest.approx(1.0 / R_WHEEL_Y, rel=5e-3)
    assert p.k_rail_y == pytest.approx(0.0, abs=1e-6)
    assert p.curv_B == pytest.approx(0.5 / R_WHEEL_Y, rel=5e-3)
    assert p.curv_A == pytest.approx(0.5 / R0, rel=1e-3)


# ---------------------------------------------------------------- 3. two patches (BEM)
E_MODULUS, POISSON = 210000.0, 0.3  # MPa, steel (the contact table's defaults)
E_STAR = E_MODULUS / (2.0 * (1.0 - POISSON**2))
#: a measured wheel on 54E1 inclined 1:40 where the rigid search finds the tread's two
#: shoulders 6 mm apart touching 0.040 mm apart in height (found by scanning the test
#: bank's Car7* wheels over y_w = -8 ... 8 mm on 54E1 and uic60_true)
TWO_PATCH_WHEEL, TWO_PATCH_RAIL, TWO_PATCH_YW = "Car7358_0001r.whl", "54E1", 3.0


@pytest.fixture(scope="module")
def two_patch(testbank):
    wheel = _profile(testbank, TWO_PATCH_WHEEL)
    surf = PlainRailSurface(TWO_PATCH_RAIL, inclination=1 / 40)
    pts = contact_search(surf, wheel, 0.0, TWO_PATCH_YW, r0=R0)
    table = plain_rail_table(TWO_PATCH_RAIL, wheel, y_grid=np.array([TWO_PATCH_YW]), inclination=1 / 40,
                             r0=R0, max_patches=1, normal="strip")
    return wheel, surf, pts, table


def test_two_patch_case_has_two_separate_minima(two_patch):
    _, _, pts, _ = two_patch
    assert len(pts) >= 2
    assert pts[0].z_touch - pts[1].z_touch < 0.1  # mm: both touch within 0.1 mm of approach
    assert abs(pts[0].y_rail - pts[1].y_rail) > 3.0  # mm apart: two patches, not one


@pytest.mark.parametrize("delta", [0.08, 0.16])
def test_two_patch_strip_force_against_boundary_elements(two_patch, delta):
    # The 3-D rigid gap at the first touch, from the profiles: at lateral y (frame) the
    # wheel point S = y - taping line - y_w of radius R = r0 + F(S) stands
    # u_max - u(y) above the rail in the axle plane and R - sqrt(R² - x²) more at x along
    # the rail; normal to the contact plane (angle gamma of the first touch) and in it,
    # as the table takes its strips. Both solved at the normal approach delta, where both
    # minima carry load (the second engages at 0.040 cos gamma mm).
    wheel, surf, pts, table = two_patch
    gamma = pts[0].gamma
    level = int(np.argmin(np.abs(LEVELS_MM - delta)))
    assert LEVELS_MM[level] == pytest.approx(delta)
    n_table = float(table.level_n[0, 0, 0, level])
    # mm, boundary elements: 1000-2000 here; halving them changes N_BEM by 0.5 %
    dy, dx = 0.5, 0.6
    y = np.arange(pts[0].y_rail - 30.0, pts[0].y_rail + 30.0, dy)
    s = y - TAPING_OFF_GAUGE - TWO_PATCH_YW
    radius = R0 + wheel.height(s)  # the single-valued part (the flange back folds over)
    u = surf.height_y(y) + radius - R0
    lateral = (u.max() - u) * math.cos(gamma)  # normal gap in the axle plane
    near = np.nonzero(lateral < 1.5 * delta)[0]
    cols = slice(near[0] - 2, near[-1] + 3)  # the columns that can touch, and a margin
    x_half = math.sqrt(2.0 * radius.max() * 1.5 * delta)
    x = np.arange(-x_half, x_half + 1e-9, dx)
    R = radius[cols][None, :]
    gap = (lateral[cols][None, :] + (R - np.sqrt(R * R - x[:, None] ** 2)) * math.cos(gamma))
    p, n_bem = bem_normal(gap, dx, dy / math.cos(gamma), delta, E_STAR)
    loaded = np.nonzero(p.max(axis=0) > 0)[0]
    assert np.any(np.diff(loaded) > 1)  # the BEM patch is two patches (a gap between)
    print(f"delta {delta} mm: strip {n_table:.0f} N, BEM {n_bem:.0f} N ({n_table / n_bem - 1:+.1%}), "
          f"{p.size} elements")
    # Kik-Piotrowski-type methods are within ~10 % of the half-space load on such gaps
    # (Piotrowski & Kik, VSD 46 (2008) 27-48). Measured: -9.2 % at 0.08 mm, -9.6 % at
    # 0.16 mm (-8.7 %, -9.3 % with the elements halved); one patch loaded (0.02, 0.04 mm):
    # within 2 %.
    assert n_table == pytest.approx(n_bem, rel=0.10)
