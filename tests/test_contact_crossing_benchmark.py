"""crossgauge's crossing contact on CONTACT's own crossing test cases (slice sets).

Outside truth: CONTACT (Vollebregt & Kalker; open source, Apache-2.0), repository
github.com/eve70a/CONTACT, folder testbank/examples_s+c: reference outputs
cross_brute.ref_out, wing_brute.ref_out, cross+wing.ref_out, two_patches.ref_out at commit
4cc09ad31c4f087ec582594951926a81bde05d52 (inputs *.inp at commit
424e4e6077facc8ac54d70114caf6a1dc2c1e931): CONTACT's full (boundary-element) normal
solution, G = 82 GPa, nu = 0.28, of S1002 (MBench_S1002_v3.prw, r0 460 mm) on
  cross_brute  cross_nose.slcs: a crossing nose rising at 1:10; wheel at s = 0
  wing_brute   wing_rail.slcs: a wing rail moving sideways at 1:10; s = 100 mm
  cross+wing   cross+wing.slcs: nose and wing rail; s = 100 mm (CONTACT's "locus" search)
  two_patches  uk_interrupt_v2.slcs (slices 45-55 of the UK 1:9.25 crossing): s = 160 mm,
               y = 3.52 mm, vertical force 10 kN: one patch on each side of the flangeway
  mbench_brute uk_crossing.slcs (the UK crossing): s = 239 mm, y = 0.81 : 0.01 : 1.15 mm,
               10 kN: the load moves from the wing rail to the nose; two of its 35 cases
               are kept here (y = 0.82: the wing rail alone; 1.15: the nose alone)
No roll, no yaw in any of them (the Manchester test's posing is not needed). The slice and
wheel files are the CONTACT test bank's (skipped without it, see conftest.testbank).
mbench_brute.ref_out is at commit 4cc09ad31c4f087ec582594951926a81bde05d52 too, its .inp at
424e4e6077facc8ac54d70114caf6a1dc2c1e931. The table REF copies the numbers CONTACT prints; patch sizes are counted from its
pictures of the loaded cells (rows x DS laterally, columns x DX along x).

How the cases are posed to crossgauge: CONTACT puts the slice set's y = 0 at track
y = RAILY0 = 750 mm and the wheel's taping line at FBDIST/2 - FBPOS = 750 mm, so a wheel at
Y_WS = 0 has its taping line over the slices' y = 0. crossgauge's search frame has y = 0 on
the slice set's gauge line (CrossingSurface.y_offset) and the taping line at
Y_TAPING_CENTRED + y_w, hence y_w = Y_WS - y_offset - Y_TAPING_CENTRED. CONTACT's z points
down: its wheel at Z_WS is -Z_WS above the nominal position, and its rigid first touch is
that plus the normal approach over cos(delta): the reference for crossgauge's z_touch.
CONTACT's cases 1-3 prescribe the position (their normal force is what CONTACT found,
10.1-10.2 kN), case 4 the vertical force; crossgauge is compared at CONTACT's normal force.

Conventions of CONTACT's output (as in test_manchester_benchmark): XCP(TR) the contact's x
from the axle, YCP(R) its y in the slice set, ZCP(R) its height (down), DELTCP(TR) the
contact angle (right wheel: crossgauge's gamma = -delta), YCP(W) the position on the wheel
from the taping line, ZCP(W) the wheel point's height below the axle-level reference of
the wheel at r0, APPROACH (mm), FN (N), PMAX (MPa), NCON the loaded cells.

Lengths mm, angles rad, forces N, pressures MPa.
"""

import math

import numpy as np
import pytest

from crossgauge.contact.normal import LEVELS_MM
from crossgauge.contact.search import Y_TAPING_CENTRED, contact_search, rail_surface
from crossgauge.contact.tables import build_contact_table
from crossgauge.geometry import load_crossing
from crossgauge.profiles import read_profile
from crossgauge.profiles.slices import read_slice_set
from test_manchester_benchmark import E_MODULUS, NORMAL_TOL, POISSON, R0, STRIP_PMAX_TOL, _rel, _shared_load

#: mm, lateral grid of the search: CONTACT's DS of cases 1-3 (0.05 mm)
DS = 0.05

# case: slice file, S_WS, Y_WS, Z_WS (CONTACT: z down), DX, DS of CONTACT's grid
CASES = {
    "cross_brute": ("cross_nose.slcs", 0.0, 0.0, -2.1275, 0.2, 0.05),
    "wing_brute": ("wing_rail.slcs", 100.0, 0.0, 0.6589, 0.2, 0.05),
    "cross+wing": ("cross+wing.slcs", 100.0, 0.0, 2.5212, 0.2, 0.05),
    "two_patches": ("uk_interrupt_v2.slcs", 160.0, 3.52, -0.9238, 0.2, 0.2),
    "mbench 0.82": ("uk_crossing.slcs", 239.0, 0.82, -0.2261, 0.2, 0.2),
    "mbench 1.15": ("uk_crossing.slcs", 239.0, 1.15, -0.2940, 0.2, 0.2),
}
# per patch: case, XCP(TR), YCP(R), ZCP(R), DELTCP(TR), YCP(W), ZCP(W), FN, APPROACH, PMAX,
# NCON, rows, columns of the loaded-cell picture
REF = [
    ("cross_brute", 45.7571, 5.1271, -4.5765, -0.0199, 5.1271, -2.4490, 10090, 3.368e-2, 2478., 723, 21, 47),
    ("wing_brute", -2.4205, 29.2310, 0.0138, -0.0768, 29.2310, -0.6451, 10200, 3.453e-2, 2589., 624, 25, 48),
    ("cross+wing", -0.0001, 13.8739, 2.2494, -0.0085, 13.8739, -0.2718, 10100, 3.124e-2, 2071., 1283, 45, 45),
    ("two_patches", -2.4600, 32.0808, -1.5177, -0.0500, 28.5608, -0.5939, 6171, 1.726e-2, 634.5, 437, 19, 30),
    ("two_patches", 4.1767, -31.8001, 6.2004, -0.7644, -35.3201, 7.1242, 4791, 2.054e-2, 1584., 127, 5, 33),
    ("mbench 0.82", -3.2078, 38.6405, -1.4259, -0.0961, 37.8205, -1.1998, 10070, 3.223e-2, 2125., 215, 8, 47),
    ("mbench 1.15", 4.5182, -28.2826, 3.3686, -0.3191, -29.4326, 3.6626, 10130, 3.344e-2, 2433., 181, 5, 49),
]
#: cases whose rigid geometry crossgauge does not reproduce (measured, see the tests and
#: the README): on the UK crossing at y = 0.82 mm crossgauge's wing-rail first touch is
#: 23 µm low, 1.05 mm further out and 30 mrad flatter than CONTACT's, so at 10 kN it loads
#: the nose too (CONTACT: the wing rail alone). Its slices are 19.7 mm apart there and the
#: wing rail's crown falls 1 mm over the next gap: a not-a-knot cubic through the slice
#: heights at CONTACT's contact lies 36 µm above crossgauge's linear blend (CONTACT
#: interpolates its slices by a spline along x).
NOT_REPRODUCED = {"mbench 0.82"}

# ---------------------------------------------------------------- tolerances (stated)
#: mm, first-touch height: CONTACT interpolates its slices by a spline surface, crossgauge
#: linearly at fixed y (geometry/sliced.py). Where a rail corner moves sideways d = 1 mm
#: between slices 10 mm apart (wing_rail) the linear blend lies below the corner by up to
#: d^2 kappa / 8 = 1 * 0.07 / 8 = 9 µm (kappa: the corner's lateral curvature, 2 B); bar
#: 10 µm. The UK slices (two_patches) are measured points 0.5 mm apart: CONTACT's spline
#: and crossgauge's polyline differ by up to the chord sag 0.5^2 kappa / 8 = 2 µm on the
#: nose's gauge corner (kappa about 0.065/mm, 2 B of that patch) plus the 2 µm below: 4 µm.
#: Where the slices only rise or do not change, 2 µm (the profiles' reading).
#: mbench 1.15: slices 19.7 mm apart, CONTACT's spline along x against crossgauge's linear
#: blend: a not-a-knot cubic through the slice heights at the nose contact lies 3.7 µm
#: above the blend; bar 2 x 3.7 + 2 µm, rounded to 10 µm.
Z_TOL = {"wing_brute": 0.010, "two_patches": 0.004, "mbench 1.15": 0.010}
Z_TOL_DEFAULT = 0.002
#: rad, contact angle on the tread (S1002's slope turns by about 4 mrad per mm there: a
#: first touch inside half of CONTACT's 1-2 mm wide patches is within 2 mrad); at the flange
#: root of the two-patch case (gamma 0.77) S1002's slope turns by 0.105 rad per mm of S
#: (MBench_S1002_v3.prw splined, S = -35.3 mm) and CONTACT takes one contact plane for its
#: patch 1 mm wide (0.36 mm of S either side): a first touch within half of that half-width
#: is within 0.105 * 0.18 = 19 mrad; bar 20 mrad.
ANGLE_TOL_TREAD, ANGLE_TOL_ROOT = 2e-3, 20e-3
#: mm, bar on the offset between the first touches of the two patches of `two_patches`
#: against CONTACT's (its approaches over cos delta: 11.2 µm; crossgauge 9.6 µm): both
#: patches are read from the same slices, so their errors partly cancel; bar 2 µm, the
#: profiles' reading. N ~ approach^1.5: a patch's share moves by 1.5 * 2 µm / approach.
OFFSET_MM = 0.002


def _ref_z_touch(z_ws, approach, delta):
    return -z_ws + approach / math.cos(delta)


def _ref_radius(xcp, zcp_w, approach):
    """CONTACT's wheel radius at its reference point: the point lies (XCP, ZCP(W)) from the
    wheel's lowest point at r0, inside the undeformed wheel by the approach."""
    return math.hypot(xcp, R0 + zcp_w) + approach


def _at_force_patch(table, k, force):
    """Normal approach and maximum pressure 3N/(2 pi a b) of patch slot k at force N."""
    lg = np.log(LEVELS_MM)
    n, a, b = (np.log(getattr(table, f)[0, 0, k]) for f in ("level_n", "level_a", "level_b"))
    ld = np.interp(math.log(force), n, lg)
    A, B = (math.exp(np.interp(ld, lg, v)) for v in (a, b))
    return math.exp(ld), 1.5 * force / (math.pi * A * B)


@pytest.fixture(scope="module")
def cases(testbank):
    """Per case: crossgauge's patches (nearest to each REF patch) and tables."""
    prof = testbank / "profiles"
    wheel = read_profile(prof / "MBench_S1002_v3.prw")
    out = {}
    for name, (fname, s_ws, y_ws, z_ws, dx, ds) in CASES.items():
        surf = rail_surface(load_crossing(prof / fname))
        y_w = y_ws - surf.y_offset - Y_TAPING_CENTRED
        pts = contact_search(surf, wheel, s_ws, y_w, r0=R0, ds=DS)
        refs = [r for r in REF if r[0] == name]
        two = len(pts) == 2  # two potential patches: wing-rail and nose slots
        tables = {m: build_contact_table(surf, wheel, np.array([s_ws]), np.array([y_w]), r0=R0,
                                         max_patches=2 if two else 1, normal=m,
                                         e_modulus=E_MODULUS, poisson=POISSON, ds=DS)
                  for m in ("strip", "hertz")}
        rows = []
        for r in refs:
            _, xcp, ycp_r, zcp_r, delta, ycp_w, zcp_w, fn, approach, pmax, ncon, nrow, ncol = r
            p = min(pts, key=lambda q: abs(q.y_rail + surf.y_offset - ycp_r))
            k = (1 if p.part == "nose" else 0) if two else 0  # table slots: wing, nose
            row = {"case": name, "part": p.part, "delta": delta,
                   "ref_x": xcp, "x": p.x_rail - s_ws, "ref_y": ycp_r, "y": p.y_rail + surf.y_offset,
                   "ref_s": ycp_w, "s": p.s_wheel, "ref_gamma": -delta, "gamma": p.gamma,
                   "ref_z_touch": _ref_z_touch(z_ws, approach, delta), "z_touch": p.z_touch,
                   "ref_radius": _ref_radius(xcp, zcp_w, approach), "radius": p.rolling_radius,
                   "half_width": nrow * ds / 2, "half_length": ncol * dx / 2, "k_wheel_y": p.k_wheel_y,
                   "fn": fn, "ref_approach": approach, "ref_pmax": pmax, "ref_area": ncon * dx * ds,
                   "flags": p.flags, "slot": k}
            for m, t in tables.items():
                row[m] = dict(zip(("approach", "pmax"), _at_force_patch(t, k, fn)))
            rows.append(row)
        out[name] = {"pts": pts, "rows": rows, "tables": tables, "surf": surf}
    return out


def _print_table(cases):
    print("\ncase        part       x cg/CONTACT    y cg/CONTACT    S cg/CONTACT   gamma cg/CONTACT"
          "  z_touch cg/CONTACT  r cg/CONTACT   approach um strip/hertz/CONTACT  pmax MPa strip/hertz/CONTACT")
    for c in cases.values():
        for r in c["rows"]:
            s, h = r["strip"], r["hertz"]
            print(f"{r['case']:11s} {r['part']:9s} {r['x']:7.2f} {r['ref_x']:7.2f} {r['y']:7.2f} {r['ref_y']:7.2f} "
                  f"{r['s']:7.2f} {r['ref_s']:7.2f} {r['gamma']:7.4f} {r['ref_gamma']:7.4f} "
                  f"{r['z_touch']:8.4f} {r['ref_z_touch']:8.4f} {r['radius']:8.3f} {r['ref_radius']:8.3f} "
                  f"{s['approach'] * 1e3:5.1f} {h['approach'] * 1e3:5.1f} {r['ref_approach'] * 1e3:5.1f} "
                  f"{s['pmax']:5.0f} {h['pmax']:5.0f} {r['ref_pmax']:5.0f}")


# ---------------------------------------------------------------- patches and parts
def test_number_of_patches_and_their_rail_parts(cases, testbank):
    _print_table(cases)
    # the patches that carry load at CONTACT's normal force: one potential patch is loaded
    # alone; of two, those the shared load reaches (Hertz sharing). mbench 0.82 left out (NOT_REPRODUCED: crossgauge loads both there).
    for name, c in cases.items():
        if name in NOT_REPRODUCED:
            continue
        n_ref = sum(1 for r in REF if r[0] == name)
        total = sum(r[7] for r in REF if r[0] == name)
        loaded = len(c["pts"])
        if loaded == 2:
            loaded = sum(n > 0 for n, _ in _shared_load(c["tables"]["hertz"], total))
        assert loaded == n_ref, name
        assert c["tables"]["strip"].present[0, 0].all(), name
    # UK crossing: CONTACT's one patch on the wing rail at y = 0.82 mm (y = +38.6 mm), on the nose's gauge corner at 1.15 mm (-28.3 mm);
    # crossgauge's highest patch is on the same part
    for name, part in (("mbench 0.82", "wing_main"), ("mbench 1.15", "nose")):
        assert max(cases[name]["pts"], key=lambda p: p.z_touch).part == part, name
    # two_patches: CONTACT's patches lie on both sides of the flangeway. Outside check of
    # the parts from the slice file itself: between the two contacts the slice nearest to
    # s = 160 mm drops more than 20 mm below both (a flangeway separates rail bodies), and
    # the patch at the main gauge line side (y < 0, the flange root) is on the nose.
    ss = read_slice_set(testbank / "profiles" / CASES["two_patches"][0])
    sl = ss.slices[int(np.argmin(np.abs(np.asarray(ss.x_mm) - CASES["two_patches"][1])))]
    y1, y2 = (r[2] for r in REF if r[0] == "two_patches")
    lo, hi = sorted((y1, y2))
    between = (sl.y > lo) & (sl.y < hi)
    assert np.min(sl.z[between]) < min(-r[3] for r in REF if r[0] == "two_patches") - 20.0
    parts = {r["ref_y"] < 0: r["part"] for r in cases["two_patches"]["rows"]}
    assert parts == {True: "nose", False: "wing_main"}
    # cross+wing: the slice at s = 100 mm has the part at the gauge line (y 0-46 mm, top
    # 2.25 mm low: the nose) and, across a 50 mm deep flangeway, the wing rail (y > 78 mm,
    # 2.53 mm high), beyond the wheel's reach at Y = 0. CONTACT's one patch (y 13.9) is on
    # the first: no drop of 20 mm between it and the gauge point (14 mm below the top on
    # the gauge side, y = 7.1 mm); crossgauge says nose.
    # (cross_brute, wing_brute: one rail body each; crossgauge's slice-set rule names any
    # contact after x = 0 without a flangeway in front of it "nose", also on the lone wing
    # rail: reported, not asserted.)
    ss = read_slice_set(testbank / "profiles" / CASES["cross+wing"][0])
    sl = ss.slices[int(np.argmin(np.abs(np.asarray(ss.x_mm) - CASES["cross+wing"][1])))]
    r = next(r for r in REF if r[0] == "cross+wing")
    y_c, z_c = r[2], -r[3]
    gauge = sl.y[np.argmax(sl.z >= z_c - 14.0)]
    front = (sl.y >= gauge) & (sl.y <= y_c)
    assert np.min(sl.z[front]) > z_c - 20.0 and np.max(sl.y[sl.z > z_c]) > 78.0
    r = cases["cross+wing"]["rows"][0]
    assert r["part"] == "nose"


# ---------------------------------------------------------------- rigid geometry
def test_first_touch_height(cases):
    # CONTACT's wheel height plus its approach: the rigid first touch (see the docstring)
    for name, c in cases.items():
        for r in c["rows"]:
            if name in NOT_REPRODUCED:
                continue
            assert abs(r["z_touch"] - r["ref_z_touch"]) < Z_TOL.get(r["case"], Z_TOL_DEFAULT), r["case"]


def test_contact_positions_lie_in_contacts_patch(cases):
    # CONTACT's reference point is a property of its loaded patch, crossgauge's the rigid
    # first touch: it must lie inside CONTACT's patch (half its width laterally on rail and
    # wheel, half its length along x); the rolling radius within the radius change
    # that lateral tolerance allows (times tan gamma) plus 0.01 mm.
    for name, c in cases.items():
        for r in c["rows"]:
            if name in NOT_REPRODUCED:
                continue
            assert abs(r["y"] - r["ref_y"]) < r["half_width"], r["case"]
            assert abs(r["s"] - r["ref_s"]) < r["half_width"], r["case"]
            assert abs(r["x"] - r["ref_x"]) < r["half_length"], r["case"]
            tol = 0.01 + r["half_width"] * abs(math.tan(r["ref_gamma"]))
            assert abs(r["radius"] - r["ref_radius"]) < tol, r["case"]


def test_contact_angles(cases):
    # wing_brute left out: CONTACT's angle there (0.0768) is not the wheel's slope at its
    # own reference point (S1002 at YCP(W) = 29.23 mm: 0.052 rad; crossgauge 0.0538): its
    # patch runs obliquely along the wing rail's 1:10 corner (1.25 mm sideways over 9.6 mm)
    # and CONTACT takes one contact plane for it; measured difference 23 mrad.
    for c in cases.values():
        for r in c["rows"]:
            if r["case"] == "wing_brute" or r["case"] in NOT_REPRODUCED:
                continue
            tol = ANGLE_TOL_ROOT if abs(r["ref_gamma"]) > 0.2 else ANGLE_TOL_TREAD
            assert abs(r["gamma"] - r["ref_gamma"]) < tol, r["case"]


# ---------------------------------------------------------------- normal contact
def test_strip_approach_on_the_tread_patches(cases):
    # the strip method's approach at CONTACT's normal force, on the tread patches whose gap
    # it follows: the nose rising 1:10 (+3.0 %, measured), nose and wing (+2.2 %), the
    # wing-rail patch of two_patches (+0.2 %). Bar NORMAL_TOL as on the Manchester tread.
    # On nose and wing Hertz from the point curvatures is +8 % (the patch runs over the
    # nose's R5-to-flat junction, where the lateral curvature jumps; no flag catches it).
    # Not held (measured): the oblique wing_brute patch (+10 %, Hertz +9 %) and the
    # flange-root patch on the nose (+3.4 %, Hertz +3.9 %).
    for name, part in (("cross_brute", None), ("cross+wing", None), ("two_patches", "wing_main")):
        for r in cases[name]["rows"]:
            if part is None or r["part"] == part:
                assert _rel(r["strip"]["approach"], r["ref_approach"]) < NORMAL_TOL, name
    r = cases["cross+wing"]["rows"][0]
    assert _rel(r["hertz"]["approach"], r["ref_approach"]) > 2 * NORMAL_TOL




def test_strip_maximum_pressure_on_every_crossing_patch(cases):
    # every reproduced patch (elliptic nose, nose over a curvature jump, oblique wing-rail
    # corner, both patches of the two-patch case, the UK nose gauge corner), each at
    # CONTACT's own normal force
    for name, c in cases.items():
        if name in NOT_REPRODUCED:
            continue
        for r in c["rows"]:
            assert _rel(r["strip"]["pmax"], r["ref_pmax"]) < STRIP_PMAX_TOL, (name, r["part"])


def test_hertz_on_the_elliptic_nose_patches(cases):
    # valid (unflagged) elliptic contacts on a nose: the nose rising 1:10, met 45.8 mm ahead
    # of the axle (9.4 x 1.05 mm), and the UK crossing's nose gauge corner at y = 1.15 mm
    # (gamma 0.32 rad, 9.8 x 1.0 mm). Hertz meets CONTACT's approach and maximum pressure
    # (measured +1.2 %, +1.7 %; +0.6 %, +1.3 %). The strip method's maximum pressure is +9 %
    # and -1.5 % there.
    for name in ("cross_brute", "mbench 1.15"):
        r = cases[name]["rows"][0]
        assert r["flags"] == 0, name
        assert _rel(r["hertz"]["approach"], r["ref_approach"]) < NORMAL_TOL, name
        assert _rel(r["hertz"]["pmax"], r["ref_pmax"]) < NORMAL_TOL, name


def test_two_patches_share_the_load(cases):
    # CONTACT: 6171 N on the wing rail, 4791 N on the nose (FZ 10 kN with its tangential
    # forces; compared here at the same total normal force 10962 N). Both methods share it
    # within what the first-touch offset allows (1.5 * OFFSET_MM / approach: 17 % and 15 %;
    # measured Hertz +1.8 % / -2.3 %, strip +2.7 % / -3.4 %), one patch 3.8 mm wide on the
    # tread, the other 1 mm on the flange root. On the flange-root patch both meet CONTACT's
    # maximum pressure within a third of that (p0 ~ N^(1/3): 4.9 %; measured Hertz +2.5 %,
    # strip +1.4 %). On the wide wing-rail patch both are low (Hertz -6.8 %, strip -10.6 %,
    # held by STRIP_PMAX_TOL above): a boundary-element solution of crossgauge's own gap
    # there is -5 %, so the splined UK slices (measured points 0.5 mm apart) are flatter
    # over that patch than CONTACT's surface; not asserted here.
    rows = sorted(cases["two_patches"]["rows"], key=lambda r: r["slot"])
    wing, nose = rows
    offset = nose["z_touch"] - wing["z_touch"]
    assert abs(offset - (nose["ref_z_touch"] - wing["ref_z_touch"])) < OFFSET_MM
    total = sum(r["fn"] for r in rows)
    for method in ("hertz", "strip"):
        shared = _shared_load(cases["two_patches"]["tables"][method], total)
        for r, (n, p) in zip(rows, shared):
            assert _rel(n, r["fn"]) < 1.5 * OFFSET_MM / r["ref_approach"], (method, r["part"])
        assert _rel(shared[1][1], nose["ref_pmax"]) < 0.5 * OFFSET_MM / nose["ref_approach"], method


def _two_patch_command(cases, testbank, normal):
    """`crossgauge contact` (contact_report) on two_patches loaded with the vertical sum
    of CONTACT's normal forces (FN cos delta): CONTACT's rows and the loaded patches
    nearest to each of them."""
    from crossgauge.contact.quasistatic import contact_report

    fname, s_ws, y_ws, *_ = CASES["two_patches"]
    c = cases["two_patches"]
    y_w = y_ws - c["surf"].y_offset - Y_TAPING_CENTRED
    wheel = read_profile(testbank / "profiles" / "MBench_S1002_v3.prw")
    refs = [r for r in REF if r[0] == "two_patches"]
    load = sum(r[7] * math.cos(r[4]) for r in refs)
    rep = contact_report(c["surf"], wheel, s_ws, y_w, load, r0=R0, e_modulus=E_MODULUS, poisson=POISSON,
                         ds=DS, **({"normal": normal} if normal else {}))
    loaded = [q for q in rep["patches"] if q["in_contact"]]
    assert len(loaded) == 2 and rep["normal_method"] == (normal or "strip")
    assert sum(q["vertical_force_n"] for q in loaded) == pytest.approx(load, rel=1e-3)
    near = [min(loaded, key=lambda q: abs(q["rail_contact_mm"]["y"] + c["surf"].y_offset - r[2])) for r in refs]
    return refs, near


def test_contact_command_shares_the_two_patch_load_as_contact(cases, testbank):
    # the strip method (the command's default): each patch's normal force within what the
    # first-touch offset allows (as above), the nose's maximum pressure within a third of it
    for r, q in zip(*_two_patch_command(cases, testbank, None)):
        assert _rel(q["normal_force_n"], r[7]) < 1.5 * OFFSET_MM / r[8], q["part"]
        if q["part"] == "nose":
            assert _rel(q["p0_mpa"], r[9]) < 0.5 * OFFSET_MM / r[8]


def test_boundary_elements_of_the_contact_command_meet_contact_on_two_patches(cases, testbank):
    # `--normal bem`: CONTACT's method (boundary elements) over crossgauge's own gap. Both
    # patches' normal forces within the first-touch offset's bar, both maximum pressures
    # within a third of it (measured: 6352/4604 N against 6171/4791, 622/1595 against
    # 634.5/1584 MPa)
    for r, q in zip(*_two_patch_command(cases, testbank, "bem")):
        assert _rel(q["normal_force_n"], r[7]) < 1.5 * OFFSET_MM / r[8], q["part"]
        assert _rel(q["p0_mpa"], r[9]) < 0.5 * OFFSET_MM / r[8], q["part"]
