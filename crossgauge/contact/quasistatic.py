"""Quasi-static normal contact of a loaded wheel on a rail or crossing, every patch.

The wheel is held at axle x (mm) and lateral wheelset displacement y_w (mm) and lowered
until the vertical components of its normal forces carry the wheel load:

    Σ_p N_p cos γ_p = load,   N_p = N_p(δ_p),   δ_p = max(z_touch,p − z, 0) · cos γ_p,

with N_p(δ) by the strip method over the patch's actual gap (`normal="strip"`, default, as
`simulate`: crossgauge.contact.normal on the gaps of `tables.patch_gaps`, the search a
contact table makes, so one patch per rail part as in a passage, with power laws between
the table's approach levels) or by Hertz from the first-touch curvatures
(`normal="hertz"`: N_p = c_h,p δ_p^1.5, every potential patch), or by boundary elements
over the strip method's gap (`normal="bem"`, the accurate reference: normal.bem_patch,
the classical method of CONTACT; a quarter to a third of a second per case): the
equilibrium of the strip method is refined by Newton steps on the wheel height with BEM
forces.

z the wheel height (axle height − r0, mm), z_touch,p the height at which patch p first
touches (crossgauge.contact.search), γ_p its contact angle. Approximation (documented):
the rigid vertical overlap z_touch − z is turned into the normal approach by cos γ (exact
for a translation along the normal's vertical component of a locally plane contact);
the patches are independent (no elastic interaction between them) and the wheelset is
held laterally (the net lateral force Σ N_p sin γ_p is reported, not balanced). c_h,p is
the Hertz constant for the patch curvatures A, B (REFERENCE section 3), reported with
either method. Where Hertz is outside its validity (see search.py flags) the result is
reported with hertz_valid = false.

`contact_report(...)` gives the JSON-ready dict the CLI `crossgauge contact` prints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from .hertz import hertz
from .tables import patch_gaps
from .search import (
    CONFORMAL,
    EDGE,
    VARYING,
    Y_TAPING_CENTRED,
    ContactPoint,
    ContactSearchError,
    contact_search,
    rail_surface,
)

__all__ = ["quasistatic_contact", "contact_report", "format_report", "QuasiStaticContact", "CONVENTIONS"]

#: mm, lateral step of the search for one contact (ContactSearch's default 0.25 mm is the
#: simulate grid's, for speed): a nose gauge-corner patch is ~1 mm wide, and the strip
#: method needs a few strips across it; CONTACT's test-bank cases use 0.05-0.2 mm.
QUASISTATIC_DS_MM = 0.05
#: normal-contact methods of one quasi-static contact (module docstring)
METHODS = ("strip", "hertz", "bem")
#: relative vertical-force residual at which the "bem" equilibrium stops
BEM_FORCE_TOL = 1e-4

CONVENTIONS = {
    "frame": "x along the main line from the nose tip TP (mm, + in the facing direction), "
             "y lateral (mm, 0 at the gauge line: the nose's main running edge on a crossing, "
             "the gauge point 14 mm below the top on a plain rail; + towards the wheel's field "
             "side, i.e. the main-route wing rail), z up (mm, 0 at the nominal running surface)",
    "wheel": "S lateral on the wheel profile (mm, 0 at the taping line, field side +, flange at "
             "-S); the taping line lies at y = 32.5 + y_w (centred wheelset, gauge 1435, back-to-"
             "back 1360: 1360/2 + 70 - 1435/2)",
    "y_mm": "lateral wheelset displacement y_w (mm), + towards the wheel's field side, which "
            "brings its flange against the gauge face",
    "xi_mm": "contact x minus axle x (mm), + ahead of the axle (the wheel meets a rising nose "
             "ahead of its lowest point)",
    "contact_angle": "slope angle of the common tangent, atan(dz/dy); + where the surface rises "
                     "towards the field side (tread cone, flange flank about +70 deg)",
    "wheel_height_mm": "axle height minus r0 in equilibrium (0 = taping-line circle on z = 0)",
    "approximation": "normal approach = (z_touch - z) cos(gamma); patches independent; wheelset "
                     "held laterally (net lateral force reported, not balanced)",
}

_FLAG_NAMES = ((CONFORMAL, "conformal"), (VARYING, "curvature_varies_within_patch"),
               (EDGE, "edge_contact"))


@dataclass
class QuasiStaticContact:
    """Equilibrium of a loaded wheel. Lengths mm, forces N, pressures MPa.

    wheel_height : axle height − r0 at equilibrium.  points : every potential patch.
    normal_force, approach, a, b, p0 : (P,) per patch (0 where not in contact).
    """

    wheel_height: float
    points: list
    normal_force: np.ndarray
    approach: np.ndarray
    a: np.ndarray
    b: np.ndarray
    p0: np.ndarray
    c_h: np.ndarray
    inputs: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        patches = []
        for k, p in enumerate(self.points):
            n = float(self.normal_force[k])
            patches.append({
                "part": p.part,
                "in_contact": n > 0.0,
                "rail_contact_mm": {"x": p.x_rail, "y": p.y_rail, "z": p.z_rail},
                "wheel_contact": {"s_mm": p.s_wheel, "xi_mm": p.x_contact},
                "contact_angle_deg": math.degrees(p.gamma),
                "contact_angle_rad": p.gamma,
                "rolling_radius_mm": p.rolling_radius,
                "z_touch_mm": p.z_touch,
                "approach_mm": float(self.approach[k]),
                "normal_force_n": n,
                "vertical_force_n": n * math.cos(p.gamma),
                "lateral_force_n": n * math.sin(p.gamma),
                "a_mm": float(self.a[k]),
                "b_mm": float(self.b[k]),
                "p0_mpa": float(self.p0[k]),
                "hertz_c_h_n_per_mm1_5": float(self.c_h[k]),
                "curv_A_per_mm": p.curv_A,
                "curv_B_per_mm": p.curv_B,
                "curvatures_per_mm": {"wheel_rolling": p.k_wheel_x, "wheel_lateral": p.k_wheel_y,
                                      "rail_rolling": p.k_rail_x, "rail_lateral": p.k_rail_y},
                "hertz_valid": p.valid,
                "validity_flags": [name for bit, name in _FLAG_NAMES if p.flags & bit],
            })
        total_v = float(sum(q["vertical_force_n"] for q in patches))
        total_l = float(sum(q["lateral_force_n"] for q in patches))
        out = dict(self.inputs)
        out.update({
            "wheel_height_mm": self.wheel_height,
            "n_patches": len(patches),
            "n_in_contact": int(sum(q["in_contact"] for q in patches)),
            "total_vertical_force_n": total_v,
            "total_lateral_force_n": total_l,
            "patches": patches,
            "conventions": dict(CONVENTIONS),
        })
        return out


def _rail_label(rail) -> str:
    return str(getattr(rail, "name", rail))


def quasistatic_contact(rail, wheel, x_mm, y_mm, load_n, r0=460.0, e_modulus=210000.0,
                        poisson=0.3, inclination=0.0, normal="strip", **search_kw) -> QuasiStaticContact:
    """Equilibrium contact of `wheel` loaded with `load_n` (N, vertical) on `rail`.

    rail : a crossing (load_crossing), "54E1"/"60E1", a rail Profile, a profile file, a
        design .json or a slice set (see search.rail_surface).
    wheel : "S1002", "HIT-standin", a wheel Profile or a wheel profile file.
    x_mm : axle x (mm, crossing frame; any value on a plain rail).  y_mm : wheelset
        displacement y_w (mm, + towards the field side).
    load_n : vertical wheel load (N, > 0).  r0 : mm.  e_modulus : MPa.  poisson : –.
    inclination : plain-rail cant (e.g. 1/40), ignored for crossings.
    normal : "strip" (default), "hertz" or "bem" (module docstring).
    search_kw : passed to the search (ds defaults to QUASISTATIC_DS_MM).
    Raises ContactSearchError (a CrossgaugeError) for a non-positive load or no contact.
    """
    if normal not in METHODS:
        raise ContactSearchError(f"normal method {normal!r}: use one of {', '.join(METHODS)}")
    search_kw.setdefault("ds", QUASISTATIC_DS_MM)
    load = float(load_n)
    if not (load > 0 and math.isfinite(load)):
        raise ContactSearchError(f"load {load_n!r} N: the wheel load must be a positive number of newtons (e.g. 89000)")
    surf = rail_surface(rail, inclination)
    pts = contact_search(surf, wheel, float(x_mm), float(y_mm), r0=r0, **search_kw)
    if not pts:
        raise ContactSearchError(
            f"no rail under the wheel at x = {x_mm} mm, y = {y_mm} mm: choose x and y over the rail")
    gam = np.array([p.gamma for p in pts])
    cg = np.cos(gam)
    zt = np.array([p.z_touch for p in pts])
    # c_h does not depend on the load: evaluate Hertz once at a unit force
    c_h = np.array([hertz(p.curv_A, p.curv_B, 1.0, e_modulus, poisson).c_h for p in pts])
    e_star = e_modulus / (2.0 * (1.0 - poisson**2))
    if normal == "hertz":
        laws, owners = [_hertz_law(c) for c in c_h], {}
    else:
        owners = _slot_owners(pts, patch_gaps(surf, wheel, float(x_mm), float(y_mm), r0=r0, **search_kw))
        laws = [_strip_law(owners[i], e_star) if i in owners else None for i in range(len(pts))]

    def approaches(z):
        return np.where([law is not None for law in laws], np.maximum(zt - z, 0.0) * cg, 0.0)

    def vertical(z):
        return float(sum(law(d)[0] * c for law, d, c in zip(laws, approaches(z), cg) if law is not None))

    z_hi = float(max(zt[k] for k, law in enumerate(laws) if law is not None))
    span = 1.0
    while vertical(z_hi - span) < load:
        span *= 2.0
        if span > 1e3:
            # no approach up to 1 m carries it: a load no wheel has, or a contact law of
            # almost no stiffness (profiles that barely touch)
            raise ContactSearchError(
                f"load {load:.6g} N: the contact carries it at no approach up to {span / 2:.0f} mm; give a "
                "wheel load in N (a static one is 50 000-125 000 N) or check the profiles")
    z = brentq(lambda zz: vertical(zz) - load, z_hi - span, z_hi, xtol=1e-12, rtol=1e-14)
    n, a, b, p0 = (np.zeros(len(pts)) for _ in range(4))
    if normal == "bem":
        z, n, p0 = _bem_equilibrium(owners, z, zt, cg, load, e_star)
    else:
        for k, (law, d_k) in enumerate(zip(laws, approaches(z))):
            if d_k > 0:
                n[k], a[k], b[k] = law(d_k)
                if normal == "hertz":
                    h = hertz(pts[k].curv_A, pts[k].curv_B, float(n[k]), e_modulus, poisson)
                    a[k], b[k], p0[k] = h.a, h.b, h.p0
                else:
                    p0[k] = 1.5 * n[k] / (math.pi * a[k] * b[k])
    d = approaches(z)
    wname = wheel if isinstance(wheel, str) else getattr(wheel, "name", str(wheel))
    inputs = {"rail": _rail_label(surf), "wheel": str(wname), "x_mm": float(x_mm), "y_mm": float(y_mm),
              "load_n": load, "r0_mm": float(r0), "e_modulus_mpa": float(e_modulus),
              "poisson": float(poisson), "inclination": float(inclination),
              "normal_method": normal, "y_taping_centred_mm": Y_TAPING_CENTRED}
    return QuasiStaticContact(wheel_height=float(z), points=pts, normal_force=n, approach=d,
                              a=a, b=b, p0=p0, c_h=c_h, inputs=inputs)


def _hertz_law(c_h):
    """δ (mm) -> (N, 0, 0): Hertz's N = c_h δ^1.5 (a, b from hertz() at that force)."""
    return lambda d: (float(c_h * d**1.5), 0.0, 0.0)


def _slot_owners(pts, gaps) -> dict:
    """{index of the search point: its slot's gap (tables.patch_gaps)}: per rail part the
    slot's patch is the search point of that part nearest to it laterally; the other
    points carry no patch (one per rail part, as in a passage's table)."""
    owners = {}
    for g in gaps:
        same = [i for i, p in enumerate(pts) if p.part == g["name"]]
        if same:
            owners[min(same, key=lambda i: abs(pts[i].y_rail - g["y_rail"]))] = g
    return owners


def _strip_law(gap, e_star):
    """δ (mm) -> (N, a, b) of one patch by the strip method: power laws between its
    results at the table approach levels (normal.LEVELS_MM), as a passage interpolates."""
    from .normal import LEVELS_MM, strip_normal

    res = strip_normal(gap["f"][None, :], gap["A"][None, :], np.array([gap["dy"]]), np.array([gap["jc"]]),
                       np.array([gap["curv_A"]]), np.array([gap["curv_B"]]), LEVELS_MM, e_star)
    return _power_law(np.log(LEVELS_MM), [np.log(np.maximum(res[k][0], 1e-300)) for k in ("N", "a", "b")])


def _bem_equilibrium(owners, z, zt, cg, load, e_star):
    """(wheel height, normal forces, maximum pressures) of the boundary-element solution
    of every slot patch, from the strip method's equilibrium z: Newton steps on z with the
    local stiffness of N ~ δ^1.5 until the vertical forces carry `load` to BEM_FORCE_TOL."""
    from .normal import bem_patch

    n, pmax = np.zeros(len(zt)), np.zeros(len(zt))
    for _ in range(12):
        d = np.zeros(len(zt))
        for i, g in owners.items():
            d[i] = max(zt[i] - z, 0.0) * cg[i]
            n[i], pmax[i], _ = bem_patch(g["f"], g["A"], g["dy"], d[i], e_star)
        v = float(np.sum(n * cg))
        if abs(v - load) <= BEM_FORCE_TOL * load:
            break
        dv = float(np.sum(np.where(d > 0, 1.5 * n / np.maximum(d, 1e-12), 0.0) * cg * cg))  # -dV/dz
        if dv <= 0:
            raise ContactSearchError("no boundary-element equilibrium: no patch in contact; check the profiles")
        z += (v - load) / dv
    return z, n, pmax


def _power_law(lg, curves):
    """δ -> tuple of exp(curve) at ln δ: piecewise linear in (ln δ, ln value), the end
    segments extended (Hertz is a single power law, so it is reproduced exactly)."""
    def law(d):
        x = math.log(max(d, 1e-12))
        j = int(np.clip(np.searchsorted(lg, x) - 1, 0, len(lg) - 2))
        w = (x - lg[j]) / (lg[j + 1] - lg[j])
        return tuple(math.exp(c[j] + w * (c[j + 1] - c[j])) for c in curves)
    return law


def contact_report(rail, wheel, x_mm, y_mm, load_n, r0=460.0, e_modulus=210000.0,
                   poisson=0.3, inclination=0.0, normal="strip", **search_kw) -> dict:
    """`quasistatic_contact(...)` as a JSON-ready dict (units in the key names)."""
    return quasistatic_contact(rail, wheel, x_mm, y_mm, load_n, r0=r0, e_modulus=e_modulus,
                               poisson=poisson, inclination=inclination, normal=normal,
                               **search_kw).to_dict()


def format_report(report: dict) -> str:
    """A few human-readable lines of a contact_report dict (for the CLI without --json)."""
    lines = [f"{report['wheel']} on {report['rail']} at x = {report['x_mm']:g} mm, "
             f"y = {report['y_mm']:g} mm, load {report['load_n']:g} N: wheel height "
             f"{report['wheel_height_mm']:.4f} mm, {report['n_in_contact']} of "
             f"{report['n_patches']} patches in contact ({report['normal_method']} normal contact)"]
    for q in report["patches"]:
        r = q["rail_contact_mm"]
        w = q["wheel_contact"]
        flags = ", ".join(q["validity_flags"]) or "ok"
        lines.append(
            f"  {q['part'] or 'rail':12s} y {r['y']:7.2f} z {r['z']:7.2f} S {w['s_mm']:7.2f} "
            f"xi {w['xi_mm']:6.1f} mm  gamma {q['contact_angle_deg']:6.2f} deg  "
            f"N {q['normal_force_n']:9.0f} N  a {q['a_mm']:6.3f} b {q['b_mm']:6.3f} mm  "
            f"p0 {q['p0_mpa']:7.1f} MPa  Hertz {flags}")
    return "\n".join(lines)
