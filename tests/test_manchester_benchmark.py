"""crossgauge's contact on the Manchester contact benchmark case A-2.2 against CONTACT.

Case A-2.2 of the Manchester contact benchmark (Shackleton & Iwnicki, Vehicle System
Dynamics 46 (2008) 129-149): new S1002 wheels on UIC60 rails canted 1:40, wheelset gauge
1435 mm at 14 mm below the rail top, back-to-back 1360 mm (taping lines 750 mm from the
track centre), nominal radius 460 mm, 10 kN vertical load per wheel; lateral wheelset
shift 0 : 0.5 : 10 mm with yaw 0 : 1.2 : 24 mrad and the benchmark's roll angles. The
profiles are the benchmark's own files (MBench_S1002_v3.prw, MBench_UIC60_v3.prr of the
CONTACT test bank; skipped without it, see conftest.testbank).

Outside truth: CONTACT (Vollebregt & Kalker; open source, Apache-2.0), repository
github.com/eve70a/CONTACT at commit 4cc09ad31c4f087ec582594951926a81bde05d52, files
examples/mbench_a22_left.ref_out and examples/mbench_a22_right.ref_out (inputs
examples/mbench_a22_{left,right}.inp, commit 424e4e6077facc8ac54d70114caf6a1dc2c1e931):
its full (boundary-element) solution of each case on a 0.2 mm grid, G = 82 GPa, nu = 0.28.
The table REF below copies, for the integer shifts, the numbers CONTACT prints.

How the benchmark's geometry is put to crossgauge's plain-rail search, which takes a
lateral shift only: the wheel profile is posed as the benchmark poses it, i.e. rotated by
the wheelset roll about the axle centre (750 mm inboard of the taping line, r0 above it;
at 10 mm the roll of -11.3 mrad moves the wheel 5.2 mm sideways at rail level and tilts
its profile by 11.3 mrad), and moved 750 (1 - cos yaw) mm inboard (0.22 mm at 24 mrad).
NOT modelled: the rest of the yaw, i.e. that a yawed wheel meets the rail ahead of the
axle plane (CONTACT's XCP(W): 0.03 mm on the tread, 12-17 mm on the flange flank): the
flank comparison carries it (see the tolerances). Sides: the wheelset moves towards the
right rail, so the right wheel is shifted y_w = +y towards its field side (flange towards
the rail), the left one y_w = -y.

Conventions of CONTACT's output used (checked on its own numbers): YCP(TR) is the
contact's track y (right rail at +717.5 mm gauge point), YCP(W) the lateral position on
the wheel profile from the taping line (track direction: for the right wheel + is its
field side, for the left wheel its flange side), ZCP(W) the wheel-profile height of the
contact reference point, which lies on the rail surface: inside the undeformed wheel by
the approach, so the rolling radius there is 460 + ZCP(W) + approach. DELTCP(TR) is the
contact angle in the track frame. PMAX the maximum pressure (MPa), APPROACH the normal
approach (mm), FN the normal force (N), NCON the number of loaded 0.2 x 0.2 mm cells.

Lengths mm, angles rad, forces N, pressures MPa.
"""

import math

import numpy as np
import pytest

from crossgauge.contact.normal import LEVELS_MM
from crossgauge.contact.search import PlainRailSurface, contact_search
from crossgauge.contact.tables import build_contact_table
from crossgauge.profiles import Profile, read_profile

R0 = 460.0  # mm, NOMRAD of the benchmark inputs
HALF_TAPING = 1360.0 / 2 + 70.0  # mm, FBDIST / 2 - FBPOS: taping line from track centre
HALF_GAUGE = 1435.0 / 2  # mm, GAUGWD / 2, gauge point from the track centre (GAUGHT 14)
YAW_PER_MM = 1.2e-3 / 0.5  # rad per mm of shift: yaw 0 : 1.2 : 24 mrad over 0 : 0.5 : 10
CELL_MM = 0.2  # CONTACT's DX = DS: its grid cell
#: MPa, CONTACT's elastic constants (GG 82000 MPa, POISS 0.28): E = 2 G (1 + nu)
E_MODULUS, POISSON = 2 * 82000.0 * 1.28, 0.28
#: mm, lateral grid of the search (the finest the existing validation uses, DS_BENCH
#: of test_contact_validation: where S1002 meets UIC60 the gap is near-conformal)
DS = 0.05

# ROLL_WS per integer shift (rad, from the .inp files; the same for both wheels)
ROLL = {0: 0.0, 1: -5.049e-05, 2: -1.128e-04, 3: -1.803e-04, 4: -2.557e-04, 5: -3.554e-04,
        6: -6.272e-04, 7: -6.393e-03, 8: -8.606e-03, 9: -1.010e-02, 10: -1.126431e-02}

# CONTACT's reference values, copied from the .ref_out files (cases 1, 3, ..., 21):
# side, y_ws, YCP(TR), DELTCP(TR), YCP(W), ZCP(W), APPROACH, FN, PMAX, NCON
REF = [
    ("left", 0, -751.8726, 0.0290, -1.8726, -0.0729, 1.596e-2, 9997, 338.3, 1291),
    ("left", 1, -755.2440, 0.0176, -6.2694, -0.1754, 1.946e-2, 10050, 423.9, 916),
    ("left", 2, -756.5056, 0.0134, -8.5660, -0.2114, 2.054e-2, 10040, 465.9, 830),
    ("left", 3, -757.2358, 0.0110, -10.3382, -0.2334, 2.128e-2, 10030, 498.8, 766),
    ("left", 4, -757.6645, 0.0096, -11.8167, -0.2490, 2.185e-2, 10030, 527.2, 727),
    ("left", 5, -757.8958, 0.0088, -13.1136, -0.2614, 2.232e-2, 10030, 552.8, 692),
    ("left", 6, -758.0210, 0.0084, -14.3878, -0.2730, 2.278e-2, 10020, 578.5, 658),
    ("left", 7, -758.6092, 0.0064, -18.6704, -0.3175, 2.412e-2, 10010, 666.7, 575),
    ("left", 8, -758.2223, 0.0077, -20.3458, -0.3418, 2.458e-2, 10020, 701.1, 549),
    ("left", 9, -757.6922, 0.0095, -21.5501, -0.3634, 2.489e-2, 10020, 725.3, 532),
    ("left", 10, -757.0975, 0.0115, -22.5401, -0.3844, 2.511e-2, 10020, 744.0, 515),
    ("right", 0, 751.8726, -0.0290, 1.8726, -0.0729, 1.596e-2, 9997, 338.3, 1291),
    ("right", 1, 741.9908, -0.0696, -9.0305, 0.4288, 2.448e-2, 9827, 741.3, 606),
    ("right", 2, 740.9147, -0.0806, -11.1296, 0.5853, 2.480e-2, 9799, 744.8, 505),
    ("right", 3, 739.9698, -0.0923, -13.0963, 0.7553, 2.439e-2, 9774, 713.2, 530),
    ("right", 4, 738.7381, -0.1078, -15.3505, 0.9806, 2.370e-2, 9745, 664.4, 561),
    ("right", 5, 727.0855, -0.2905, -28.0471, 3.2592, 2.719e-2, 9619, 1556.0, 389),
    ("right", 6, 725.1371, -0.4176, -31.1222, 4.3352, 2.728e-2, 9709, 1149.0, 332),
    ("right", 7, 719.0445, -1.0634, -41.1389, 18.3758, 3.563e-2, 14030, 2622.0, 224),
    ("right", 8, 719.8316, -0.9501, -42.3894, 20.3791, 3.494e-2, 12720, 2634.0, 199),
    ("right", 9, 720.4903, -0.8676, -43.4346, 21.7187, 3.447e-2, 11970, 2640.0, 186),
    ("right", 10, 721.0880, -0.7992, -44.3815, 22.7530, 3.411e-2, 11440, 2643.0, 177),
]
#: lateral width of CONTACT's patch at y = 0 (rows 6-84 of its 0.2 mm grid, both wheels)
CENTRED_PATCH_WIDTH = 79 * CELL_MM

# Regimes, by CONTACT's contact angle: tread (< 0.2 rad, one patch), flange root with a
# second contact region (right wheel 5-6 mm: 0.29-0.42 rad; at 5 mm CONTACT's one patch
# has two separate loaded areas), flank (right wheel 7-10 mm: 0.8-1.07 rad).
TREAD, ROOT, FLANK = "tread", "root", "flank"


def _regime(delta):
    return TREAD if abs(delta) < 0.2 else (ROOT if abs(delta) < 0.6 else FLANK)


# ---------------------------------------------------------------- tolerances (stated)
#: mm, contact position on the rail and on the wheel: CONTACT's reference point is that of
#: its loaded patch on its 0.2 mm grid and its own profile interpolation; crossgauge's the
#: rigid first touch on linear interpolation. Where the gap is near-conformal (tread on
#: the R300 crown, flange root) 1 µm of height moves the maximum by tenths of a mm: bar
#: 2.5 grid cells. At y = 0 the patch is 15.8 mm wide (conformal): the first touch is only
#: required to lie inside it (half its width).
POS_TOL = 2.5 * CELL_MM
#: rad, contact angle: on the tread a position within POS_TOL on the R300 crown changes
#: the angle by at most 0.5/300 = 1.7 mrad: bar 2 mrad. Flange root (two contact regions
#: merged into one CONTACT patch; the angle turns 0.12 rad over the 3 mm root, 0.04 rad
#: per mm): a position within POS_TOL, 0.04 * 0.5 = 20 mrad.
#: Flank: yaw is not modelled (see the module docstring): CONTACT's flank contact is
#: 12-17 mm ahead of the axle plane of a wheel yawed 17-24 mrad: bar 20 mrad (1.1 deg).
ANGLE_TOL = {TREAD: 2e-3, ROOT: 0.04 * POS_TOL, FLANK: 20e-3}
def _pos_tol(y):
    return CENTRED_PATCH_WIDTH / 2 if y == 0 else POS_TOL


def _radius_tol(y, gamma):
    """mm, rolling radius: a contact the position tolerance further along the profile
    changes the radius by that times tan(gamma), plus 0.01 mm for the profiles' reading."""
    return 0.01 + _pos_tol(y) * abs(math.tan(gamma))


#: relative, normal contact (approach, maximum pressure) on single-patch tread contacts:
#: the strip method is exact in the Hertz limit (0.5 %, tests/test_normal_contact.py);
#: CONTACT's boundary elements of 0.2 mm resolve the maximum pressure of patches 9-16 mm
#: long to about 1 %: bar 3 %.
NORMAL_TOL = 0.03
#: the strip method's maximum pressure on patches off the tread (flank, crossing noses and
#: wing rails), elliptic or not, against CONTACT's boundary elements: the accuracy
#: crossgauge states for it (README, normal contact). Measured: flank -2.5 ... -3.4 %,
#: CONTACT's crossing cases -11 ... +9 % (test_contact_crossing_benchmark).
STRIP_PMAX_TOL = 0.12
#: relative, contact area: CONTACT counts whole 0.2 mm cells of the loaded area (its
#: outline is ragged by up to one cell: 2-3 % of these areas); crossgauge's is the
#: equivalent ellipse pi a b = 3 N / (2 p0): bar 6 % on the tread.
AREA_TOL = 0.06


# ---------------------------------------------------------------- crossgauge side
def _posed_wheel(wheel, side_sign, roll, yaw):
    """The wheel profile posed as the benchmark poses it, in crossgauge's per-wheel frame
    (S towards the field side, F towards larger radius): rotated by the wheelset roll
    about the axle centre (S = -HALF_TAPING, F = -R0; in this frame the track's roll is
    side_sign * roll, as the left wheel's frame is mirrored) and moved inboard by the
    yaw's cosine."""
    th = side_sign * roll
    c, s = math.cos(th), math.sin(th)
    p, d = wheel.y + HALF_TAPING, wheel.z + R0
    y = p * c - d * s - HALF_TAPING - HALF_TAPING * (1.0 - math.cos(yaw))
    z = p * s + d * c - R0
    return Profile(name=f"{wheel.name}-posed", y=y, z=z, kind="wheel")


def _unposed(side_sign, roll, yaw, s_posed, f_posed):
    """A point of the posed wheel back in the wheel's own profile coordinates (S, F)."""
    th = -side_sign * roll
    c, s = math.cos(th), math.sin(th)
    p = s_posed + HALF_TAPING + HALF_TAPING * (1.0 - math.cos(yaw))
    d = f_posed + R0
    return p * c - d * s - HALF_TAPING, p * s + d * c - R0


def _at_force(table, force):
    """Normal approach, equivalent semi-axes a, b at the normal force `force` from a
    one-cell contact table's levels (log-log between the levels: a power law)."""
    n, a, b = (np.log(getattr(table, f)[0, 0, 0]) for f in ("level_n", "level_a", "level_b"))
    ld = np.interp(math.log(force), n, np.log(LEVELS_MM))
    lg = np.log(LEVELS_MM)
    return math.exp(ld), math.exp(np.interp(ld, lg, a)), math.exp(np.interp(ld, lg, b))


@pytest.fixture(scope="module")
def a22(testbank):
    """Per REF row: CONTACT's values in crossgauge's frames and crossgauge's results."""
    prof = testbank / "profiles"
    wheel = read_profile(prof / "MBench_S1002_v3.prw")
    surf = PlainRailSurface(read_profile(prof / "MBench_UIC60_v3.prr"))  # already canted 1:40
    rows = []
    for side, y, ycp_tr, delta, ycp_w, zcp_w, approach, fn, pmax, ncon in REF:
        sg = 1 if side == "right" else -1
        roll, yaw = ROLL[y], YAW_PER_MM * y
        posed = _posed_wheel(wheel, sg, roll, yaw)
        p = contact_search(surf, posed, 0.0, sg * y, r0=R0, ds=DS)[0]
        S, F = _unposed(sg, roll, yaw, p.s_wheel, float(np.interp(p.s_wheel, posed.y, posed.z)))
        row = {
            "side": side, "y": y, "regime": _regime(delta),
            # CONTACT's values in crossgauge's frames: rail y from the gauge point towards
            # the field side, S from the taping line towards the field side, gamma > 0
            # towards the flange
            "ref_y_rail": sg * ycp_tr - HALF_GAUGE, "ref_s": sg * ycp_w, "ref_gamma": -sg * delta,
            "ref_radius": R0 + zcp_w + approach, "ref_approach": approach, "ref_pmax": pmax,
            "ref_area": ncon * CELL_MM**2, "fn": fn,
            "y_rail": p.y_rail, "s": S, "gamma": p.gamma, "radius": R0 + F,
        }
        for method in ("strip", "hertz"):
            t = build_contact_table(surf, posed, np.array([0.0]), np.array([float(sg * y)]), r0=R0,
                                    max_patches=1, normal=method, e_modulus=E_MODULUS,
                                    poisson=POISSON, ds=DS)
            d, a, b = _at_force(t, fn)
            row[method] = {"approach": d, "pmax": 1.5 * fn / (math.pi * a * b), "area": math.pi * a * b}
        rows.append(row)
    return rows


def _print_table(rows):
    print("\nside y  y_rail cg/CONTACT   S cg/CONTACT   gamma cg/CONTACT   r cg/CONTACT"
          "   approach um strip/hertz/CONTACT   pmax MPa strip/hertz/CONTACT")
    for r in rows:
        s, h = r["strip"], r["hertz"]
        print(f"{r['side']:5s} {r['y']:2d} {r['y_rail']:7.2f} {r['ref_y_rail']:7.2f} {r['s']:7.2f} "
              f"{r['ref_s']:7.2f} {r['gamma']:7.4f} {r['ref_gamma']:7.4f} {r['radius']:8.3f} "
              f"{r['ref_radius']:8.3f} {s['approach'] * 1e3:5.1f} {h['approach'] * 1e3:5.1f} "
              f"{r['ref_approach'] * 1e3:5.1f} {s['pmax']:5.0f} {h['pmax']:5.0f} {r['ref_pmax']:5.0f}")


# ---------------------------------------------------------------- rigid geometry
def test_a22_contact_positions(a22):
    _print_table(a22)
    for r in a22:
        tol = _pos_tol(r["y"])
        assert abs(r["y_rail"] - r["ref_y_rail"]) < tol, (r["side"], r["y"])
        assert abs(r["s"] - r["ref_s"]) < tol, (r["side"], r["y"])


def test_a22_contact_angles(a22):
    for r in a22:
        if r["y"] == 0:
            # conformal: the rail's slope turns by 53 mrad across CONTACT's 15.8 mm patch;
            # the angle is asked to lie within that span (measured difference 4.8 mrad)
            assert abs(r["gamma"] - r["ref_gamma"]) < CENTRED_PATCH_WIDTH / 2 / 300.0
            continue
        assert abs(r["gamma"] - r["ref_gamma"]) < ANGLE_TOL[r["regime"]], (r["side"], r["y"])


def test_a22_rolling_radius_and_difference(a22):
    by = {(r["side"], r["y"]): r for r in a22}
    rrd = []
    for y in range(11):
        lft, rgt = by[("left", y)], by[("right", y)]
        for r in (lft, rgt):
            assert abs(r["radius"] - r["ref_radius"]) < _radius_tol(y, r["ref_gamma"]), (r["side"], y)
        d, d_ref = rgt["radius"] - lft["radius"], rgt["ref_radius"] - lft["ref_radius"]
        assert abs(d - d_ref) < _radius_tol(y, lft["ref_gamma"]) + _radius_tol(y, rgt["ref_gamma"]), y
        rrd.append((y, round(d, 3), round(d_ref, 3)))
    print("rolling radius difference r_right - r_left (mm): y, crossgauge, CONTACT:", rrd)
    # the wheelset moved towards the right rail: the right wheel rolls larger, more so as
    # it moves (CONTACT: 0.61 mm at 1 mm, 1.23 at 4, 3.52 at 5 (flange root), 23.1 at 10)
    assert all(d > 0 for _, d, _ in rrd[1:])
    assert all(b[1] > a[1] for a, b in zip(rrd[1:], rrd[2:]))


# ---------------------------------------------------------------- normal contact at 10 kN
def _rel(a, b):
    return abs(a - b) / b


def test_a22_normal_contact_on_the_tread(a22):
    # single-patch tread contacts away from the centred conformal one: both wheels
    for r in a22:
        if r["regime"] != TREAD or r["y"] == 0:
            continue
        s = r["strip"]
        assert _rel(s["approach"], r["ref_approach"]) < NORMAL_TOL, (r["side"], r["y"])
        assert _rel(s["pmax"], r["ref_pmax"]) < NORMAL_TOL, (r["side"], r["y"])
        if r["side"] == "left" or r["y"] > 1:
            # the right wheel at 1 mm: CONTACT's patch is pear-shaped (5 mm wide, 7.4 mm
            # long on its flange side, 1 mm on its field side), its equivalent ellipse is
            # not its area (-17 %)
            assert _rel(s["area"], r["ref_area"]) < AREA_TOL, (r["side"], r["y"])


def test_a22_strip_holds_where_hertz_does_not(a22):
    # right wheel at 1 mm: the near-conformal, pear-shaped patch 9 mm towards the flange
    # from the taping line; CONTACT 741 MPa. The
    # strip method follows the gap (measured -0.8 %), Hertz from the point curvatures is
    # 9 % low; and at y = 0 (the 15.8 mm wide conformal patch, CONTACT 16.0 µm) Hertz's
    # approach is 9 % high, the strip method's within NORMAL_TOL.
    r = next(r for r in a22 if (r["side"], r["y"]) == ("right", 1))
    assert _rel(r["strip"]["pmax"], r["ref_pmax"]) < NORMAL_TOL
    assert r["hertz"]["pmax"] < (1 - 2 * NORMAL_TOL) * r["ref_pmax"]
    for r in (r for r in a22 if r["y"] == 0):
        assert _rel(r["strip"]["approach"], r["ref_approach"]) < NORMAL_TOL, r["side"]
        assert r["hertz"]["approach"] > (1 + 2 * NORMAL_TOL) * r["ref_approach"], r["side"]


def test_a22_hertz_on_the_flange_flank(a22):
    # the flank patch (right wheel 7-10 mm, CONTACT's normal force 11.4-14.0 kN) is a
    # Hertzian ellipse (a/b about 15); Hertz meets CONTACT's approach and maximum pressure
    for r in a22:
        if r["regime"] != FLANK:
            continue
        h = r["hertz"]
        assert _rel(h["approach"], r["ref_approach"]) < NORMAL_TOL, r["y"]
        assert _rel(h["pmax"], r["ref_pmax"]) < NORMAL_TOL, r["y"]
        # the strip method, on the splined profiles (before: -11 ... +16 % on their polylines)
        assert _rel(r["strip"]["pmax"], r["ref_pmax"]) < STRIP_PMAX_TOL, r["y"]


def _shared_load(table, force):
    """Two patches of a one-cell table sharing the normal force `force`: the wheel sinks
    dz below the first touch, patch k's normal approach is (dz - (z_max - z_k)) cos(gamma_k);
    dz by bisection. Returns per patch (normal force, maximum pressure 3N/(2 pi a b))."""
    z, g = table.z_touch[0, 0], table.gamma[0, 0]
    lg = np.log(LEVELS_MM)

    def patches(dz):
        out = []
        for k in range(len(z)):
            dn = (dz - (z.max() - z[k])) * math.cos(g[k])
            if dn <= 0:
                out.append((0.0, 0.0))
                continue
            n, a, b = (math.exp(np.interp(math.log(dn), lg, np.log(getattr(table, f)[0, 0, k])))
                       for f in ("level_n", "level_a", "level_b"))
            out.append((n, 1.5 * n / (math.pi * a * b)))
        return out

    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if sum(n for n, _ in patches(mid)) < force else (lo, mid)
    return patches(0.5 * (lo + hi))


def test_a22_two_patches_at_the_flange_root(testbank):
    # right wheel at 5 mm: CONTACT's patch has two separate loaded areas (its picture:
    # one at the flange root, one 9 mm towards the tread), PMAX 1556 MPa at FN 9619 N.
    # crossgauge finds two patches (0.30 and 0.13 rad, the second 19 µm below the first
    # touch); the whole load on the first gives 1748 MPa (strip, +12 %). Shared, the
    # second carries 2.1 kN and the maximum is 1634 MPa (+5.0 %); Hertz shared: 1200 MPa.
    # Bar 6 %, wider than NORMAL_TOL because the split hangs on the 19 µm offset of the
    # two first touches (1 µm of profile interpolation moves 0.2 kN between them) and
    # CONTACT takes both areas in one contact plane (0.29 rad) with its tangential
    # forces at friction 0.3; crossgauge each in its own plane, normal load only.
    prof = testbank / "profiles"
    surf = PlainRailSurface(read_profile(prof / "MBench_UIC60_v3.prr"))
    side, y, *_, fn, pmax, _ = next(r for r in REF if r[:2] == ("right", 5))
    posed = _posed_wheel(read_profile(prof / "MBench_S1002_v3.prw"), 1, ROLL[y], YAW_PER_MM * y)
    found = {}
    for method in ("strip", "hertz"):
        t = build_contact_table(surf, posed, np.array([0.0]), np.array([float(y)]), r0=R0, max_patches=2,
                                normal=method, e_modulus=E_MODULUS, poisson=POISSON, ds=DS)
        assert t.present[0, 0].all()
        found[method] = _shared_load(t, fn)
    print("two patches, (N, pmax MPa) per patch:", found, "CONTACT pmax", pmax)
    (n1, p1), (n2, p2) = found["strip"]
    assert min(n1, n2) > 0.1 * fn  # both patches carry load
    assert _rel(max(p1, p2), pmax) < 0.06
    assert max(p for _, p in found["hertz"]) < (1 - 2 * NORMAL_TOL) * pmax
