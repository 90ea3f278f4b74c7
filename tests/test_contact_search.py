"""Contact search and quasi-static contact against analytic truths (REFERENCE sections 2-3)."""

import json
import math

import numpy as np
import pytest

from crossgauge.contact.hertz import hertz
from crossgauge.contact.quasistatic import contact_report, format_report, quasistatic_contact
from crossgauge.contact.search import (
    Y_TAPING_CENTRED,
    ContactSearch,
    PlainRailSurface,
    contact_search,
    rail_surface,
)
from crossgauge.errors import CrossgaugeError
from crossgauge.geometry import load_crossing
from crossgauge.profiles import Profile

REF = "optimisation/ref.json"
S = np.linspace(-70.0, 60.0, 2601)


def _wheel(name, f):
    return Profile(name, S, f, "wheel", "synthetic test wheel")


def _crown_rail(r=300.0, half=30.0):
    y = np.linspace(-half, half, 1201)
    return Profile(f"R{r:g}", y, -r + np.sqrt(r * r - y * y), "rail", "synthetic crown")


def test_taping_offset_derivation():
    assert Y_TAPING_CENTRED == pytest.approx(1360 / 2 + 70 - 1435 / 2)


def test_cylinder_on_r300_crown_hertz_worked_case():
    pts = contact_search(_crown_rail(), _wheel("cyl", 0 * S), 0.0, 0.0)
    assert len(pts) == 1
    p = pts[0]
    assert abs(p.gamma) < 1e-3 and p.valid
    assert p.y_rail == pytest.approx(30.0, abs=0.3)  # crown centre (shifted to its gauge point)
    assert p.curv_A == pytest.approx(1 / (2 * 460), rel=1e-3)
    assert p.curv_B == pytest.approx(1 / (2 * 300), rel=1e-3)
    h = hertz(p.curv_A, p.curv_B, 89000.0)
    assert h.a == pytest.approx(6.889, rel=5e-3)
    assert h.b == pytest.approx(5.182, rel=5e-3)
    assert h.p0 == pytest.approx(1190.0, rel=5e-3)
    q = quasistatic_contact(_crown_rail(), _wheel("cyl", 0 * S), 0.0, 0.0, 89000.0)
    assert q.normal_force[0] == pytest.approx(89000.0, rel=1e-9)
    assert q.p0[0] == pytest.approx(1190.0, rel=5e-3)
    assert q.approach[0] == pytest.approx(0.0963, rel=5e-3)


def _flat_rail():
    # flat top 70 mm wide, sides slightly slanted so the polyline stays single-valued
    return Profile("flat", [-35.5, -35.0, 35.0, 35.5], [-20.0, 0.0, 0.0, -20.0], "rail", "flat")


def test_conical_wheel_on_flat_rail():
    cone = _wheel("cone20", -S / 20.0)
    surf = PlainRailSurface(_flat_rail())
    radii = []
    for yw in (-4.0, -2.0, 0.0, 2.0, 4.0):
        (p,) = contact_search(surf, cone, 0.0, yw)
        assert p.gamma == pytest.approx(math.atan(1 / 20), abs=1e-6)
        assert p.rolling_radius == pytest.approx(460.0 - p.s_wheel / 20.0, abs=1e-9)
        # the gauge-side edge of the top: 0.35 mm from the gauge point, which lies 14 mm
        # below the top on the side sloping 0.5 mm in 20 mm
        assert p.y_rail == pytest.approx(14.0 * 0.5 / 20.0, abs=0.3)
        radii.append(p.rolling_radius)
    slope = np.polyfit([-4, -2, 0, 2, 4], radii, 1)[0]
    assert slope == pytest.approx(1 / 20, rel=1e-6)  # rolling-radius change per mm = conicity


def test_s1002_on_54e1_tread_then_flange():
    cs = ContactSearch("54E1", "S1002", y_w_range=(0.0, 8.0))
    (p0,) = cs.surface.label(cs.search(0.0, 0.0))
    assert p0.part == "crown_side" and abs(p0.s_wheel) < 15.0 and math.degrees(p0.gamma) < 6
    s_prev, g_prev, jumped = p0.s_wheel, p0.gamma, False
    for yw in np.arange(0.5, 7.51, 0.5):  # up to flange contact (about 7 mm)
        p = max(cs.search(0.0, yw), key=lambda q: q.z_touch)
        assert p.s_wheel < s_prev + 1e-9  # towards the flange
        assert p.gamma > g_prev - 1e-3  # angle rises
        jumped |= (s_prev - p.s_wheel) > 5.0
        s_prev, g_prev = p.s_wheel, p.gamma
    assert jumped  # the contact jumps from the tread to the flange root
    pf = max(cs.search(0.0, 7.5), key=lambda q: q.z_touch)
    assert math.degrees(pf.gamma) == pytest.approx(math.degrees(math.atan(2.747477419)), abs=0.5)


class _Step:
    """Flat rail stepping up by h at x = x0 (uniform across y)."""

    uniform_x, floor_z, hash, name = False, None, "step", "step"

    def __init__(self, x0, h):
        self.x0, self.h = x0, h

    def heights(self, xs, y):
        return np.where(np.asarray(xs)[:, None] >= self.x0, self.h, 0.0) + 0 * np.asarray(y)[None, :]

    def label(self, pts):
        return pts

    def assign_slots(self, pts, m):
        return [(0, max(pts, key=lambda p: p.z_touch))], len(pts) - 1


def test_wheel_roundness_meets_step_ahead():
    x0, h, r = 100.0, 5.0, 460.0
    cs = ContactSearch(_Step(x0, h), _wheel("cyl", 0 * S), y_w_range=(0, 0), x_range=(0, 120),
                       dxi=0.5, xi_max=100.0)
    lead = math.sqrt(2 * r * h - h * h)  # first touch this far ahead of the axle
    for xa in np.arange(0.0, 110.1, 2.5):
        p = max(cs.search(xa, 0.0), key=lambda q: q.z_touch)
        xi = x0 - xa
        expect = h if xi <= 0 else max(0.0, h + math.sqrt(r * r - xi * xi) - r)
        assert p.z_touch == pytest.approx(expect, abs=2e-3), xa
        if 0 < xi < lead:
            assert p.x_contact == pytest.approx(xi, abs=0.5)  # touches at the step, ahead
    p = max(cs.search(x0 - lead + 0.5, 0.0), key=lambda q: q.z_touch)
    assert p.x_contact > 60  # just after first touch the step is met ~67 mm ahead


@pytest.fixture(scope="module")
def ref_search():
    c = load_crossing(REF)
    surf = rail_surface(c)
    return c, surf, ContactSearch(surf, "S1002", x_range=(-600, 1400))


def test_ref_crossing_wing_then_nose(ref_search):
    c, surf, cs = ref_search
    parts = lambda x: sorted(p.part for p in surf.label(cs.search(x, 0.0)))
    assert parts(-500.0) == ["wing_main"]
    assert parts(1300.0) == ["nose"]
    assert parts(300.0) == ["nose", "wing_main"]


def test_ref_crossing_transition_range():
    c = load_crossing(REF)
    loaded = {}
    for x in np.arange(0.0, 801.0, 20.0):
        q = quasistatic_contact(c, "S1002", x, 0.0, 89000.0)
        loaded[x] = sorted(p.part for p, n in zip(q.points, q.normal_force) if n > 0)
    assert loaded[0.0] == ["wing_main"] and loaded[800.0] == ["nose"]
    # transfer from wing to nose happens once, inside 0-800 mm from TP
    xs = sorted(loaded)
    first_nose = min(x for x in xs if "nose" in loaded[x])
    assert 0 < first_nose < 800
    assert all("nose" in loaded[x] for x in xs if x >= first_nose)


def test_report_is_json_with_units():
    r = contact_report("54E1", "S1002", 0.0, 0.0, 89000.0, inclination=1 / 40)
    json.dumps(r)
    q = r["patches"][0]
    for k in ("normal_force_n", "p0_mpa", "a_mm", "b_mm", "contact_angle_deg", "contact_angle_rad"):
        assert k in q
    assert r["total_vertical_force_n"] == pytest.approx(89000.0, rel=1e-9)
    assert "conventions" in r and "S1002" in format_report(r)
    r = contact_report(REF, "S1002", 400.0, 0.0, 89000.0)
    assert r["rail"] == "ref"


@pytest.mark.parametrize("rail", ["BOGUS", "no/such/file.json", "no/such/rail.prr"])
def test_bad_rail_is_user_error(rail):
    with pytest.raises(CrossgaugeError):
        contact_report(rail, "S1002", 0.0, 0.0, 89000.0)


def test_bad_load_and_wheel_are_user_errors():
    with pytest.raises(CrossgaugeError):
        contact_report("54E1", "S1002", 0.0, 0.0, -5.0)
    with pytest.raises(CrossgaugeError):
        contact_report("54E1", "NOWHEEL", 0.0, 0.0, 89000.0)


@pytest.mark.parametrize("method,tol", [("hertz", 5e-3), ("strip", 5e-3), ("bem", 2e-2)])
def test_every_normal_method_gives_the_hertz_worked_case(method, tol):
    # the cylinder on the R300 crown is a Hertz contact (A = 1/920, B = 1/600 per mm): at
    # 89 kN p0 = 1190 MPa and the approach 0.0963 mm (REFERENCE section 3). The strip
    # method is exact in this limit; boundary elements on BEM_CELLS x BEM_CELLS give the
    # centre element's mean pressure (a 30 x 30 grid is within 2 %, test_normal_contact)
    q = quasistatic_contact(_crown_rail(), _wheel("cyl", 0 * S), 0.0, 0.0, 89000.0, normal=method)
    k = int(np.argmax(q.normal_force))
    assert q.normal_force[k] == pytest.approx(89000.0, rel=1e-3)
    assert q.p0[k] == pytest.approx(1190.0, rel=tol)
    assert q.approach[k] == pytest.approx(0.0963, rel=tol)


@pytest.mark.parametrize("method", ["strip", "hertz", "bem"])
def test_contact_command_with_each_normal_method(cli, method):
    # the command line end to end: the wheel load is carried (vertical force sum), the
    # method is named, and every method finds the same first-touch patch on 60E1
    r = cli("contact", "--rail", "60E1", "--wheel", "S1002", "--y", "2", "--load", "89000",
            "--normal", method, "--json")
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["normal_method"] == method
    assert rep["total_vertical_force_n"] == pytest.approx(89000.0, rel=1e-3)
    loaded = [q for q in rep["patches"] if q["in_contact"]]
    assert loaded and all(q["p0_mpa"] > 0 for q in loaded)
