"""Wheel profiles: analytic S1002 (EN 13715), a stand-in for the paper's "HIT" wheel, a resolver.

Wheel coordinates (EN 13715): S lateral in mm, 0 at the taping line, field side positive,
flange back at S = -70; F(S) height in mm, positive towards the flange tip.

Both analytic wheels span the whole rim, flange back (S = -70) to outer face (S = +65):
EN 13715 draws S1002 on a rim 135 mm wide with the taping line 70 mm from the flange
back, so the outer face is at S = 135 - 70 = +65; its sections A-H stop at S = +60 and
the last 5 mm are the outer chamfer (`outer_chamfer`). A wheel that ended at S = +60
put wing-rail contacts on the end of its data instead of on its real outer rim.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ProfileFormatError
from .profile import Profile

__all__ = ["s1002", "s1002_profile", "hit_standin", "HIT_STANDIN", "wheel_profile",
           "S_MIN", "S_MAX", "S_TREAD_END", "SECTION_BOUNDS", "RIM_WIDTH_MM",
           "OUTER_CHAMFER_ANGLE_DEG", "outer_chamfer", "flange_parameters"]

#: mm, rim width of the EN 13715 S1002 drawing (flange back to outer face).
RIM_WIDTH_MM = 135.0
#: mm, S of the flange back (EN 13715: the taping line is 70 mm from it).
S_MIN = -70.0
#: mm, S of the outer face: rim width minus the 70 mm from flange back to taping line.
S_MAX = S_MIN + RIM_WIDTH_MM
#: mm, field-side end of the EN 13715 sections A-H (the 1:15 line of section A).
S_TREAD_END = 60.0
#: deg, slope of the outer chamfer at the outer face, from the wheel axis.
#: CHOSEN, not sourced: no open copy of the EN 13715 / UIC 510-2 rim drawing giving the
#: chamfer's dimensions could be found (searches of public pages, docs and code,
#: 2026-12). Its lateral extent is fixed by the rim width (S 60 -> 65); it is drawn as a
#: circular arc tangent to the 1:15 line of section A at S = 60 and reaching 45 deg (the
#: usual machined edge break) at the outer face: radius 5 / (sin 45 - sin 3.81) = 7.8 mm,
#: outer face 2.3 mm below the tread's end. The arc rather than a straight 45 deg
#: chamfer: a straight one leaves a knife edge at S = 60 on which a wing rail rests with
#: a curvature set only by the sampling (ref with S1002: 7300-8300 MPa by Hertz there);
#: no machined edge is sharp and none stays sharp in service (the test bank's measured
#: wheels, e.g. Car7216_0001r.whl and avg_wheel.whl, end in rounded edges of ~10-15 mm).
OUTER_CHAMFER_ANGLE_DEG = 45.0

# Section limits, from the outer face (S = 65, chamfer) and the field-side end of the
# tread (S = 60) to the flange back (S = -70).
SECTION_BOUNDS = (S_MAX, S_TREAD_END, 32.15796, -26.0, -35.0, -38.426669071,
                  -39.764473993, -49.662510381, -62.764705882, S_MIN)

# Section A: the 1:15 field-side slope of the tread (REFERENCE.md: "outer chamfer 1:15").
_AA, _BA = 1.364323640, 0.066666667
# Section B, the tread polynomial: AB - BB S + CB S^2 - DB S^3 + ... + IB S^8 (alternating).
_B = (0.0, -3.358537058e-2, 1.565681624e-3, -2.810427944e-5, 5.844240864e-8,
      -1.562379023e-8, 5.309217349e-15, -5.957839843e-12, 2.646656573e-13)
# Section C, the throat polynomial: -AC - BC S - ... - HC S^7 (all negative).
_C = tuple(-c for c in (4.320221063e3, 1.038384026e3, 1.065501873e2, 6.051367875,
                        2.054332446e-1, 4.169739389e-3, 4.687195829e-5, 2.252755540e-7))
_AD, _BD, _CD = 16.446, 13.0, 26.210665
_AE, _BE = 93.576667419, 2.747477419
_AF, _BF, _CF = 8.834924130, 20.0, 58.558326413
_AG, _BG, _CG = 16.0, 12.0, 55.0
_AH, _BH, _CH = 9.519259302, 20.5, 49.5


def _poly(coefs, s):
    # Horner in S; coefs[k] multiplies S**k.
    out = np.zeros_like(s)
    for c in reversed(coefs):
        out = out * s + c
    return out


def _arc(a, b, c, s, sign):
    # Clip tiny negative radicands at the arc ends (rounding of the published limits).
    return a + sign * np.sqrt(np.maximum(b * b - (s + c) ** 2, 0.0))


def outer_chamfer(s, f_tread_end: float, angle_deg: float = OUTER_CHAMFER_ANGLE_DEG):
    """F(S) in mm of the outer chamfer at S in mm (S_TREAD_END <= S <= S_MAX).

    A circular arc tangent to section A's 1:15 line at (S_TREAD_END, f_tread_end), falling
    away from the rail (F decreasing) until its slope reaches ``angle_deg`` from the wheel
    axis at the outer face S_MAX. With θ the local slope angle, θa = atan(1/15):
    S = 60 + R (sin θ − sin θa), F = f_tread_end − R (cos θa − cos θ),
    R = (S_MAX − 60) / (sin angle − sin θa).
    """
    ta, te = np.arctan(_BA), np.radians(angle_deg)
    r = (S_MAX - S_TREAD_END) / (np.sin(te) - np.sin(ta))
    sin_t = np.sin(ta) + (np.asarray(s, dtype=float) - S_TREAD_END) / r
    return f_tread_end - r * (np.cos(ta) - np.sqrt(np.maximum(1.0 - sin_t**2, 0.0)))


def s1002(s):
    """S1002 height F(S) in mm at lateral position(s) S in mm (scalar or array, vectorised).

    Defined for -70 <= S <= 65: the EN 13715 sections A-H (REFERENCE.md section 2) on
    -70 <= S <= 60 and the outer chamfer (`outer_chamfer`, an arc to 45 deg, chosen) on
    60 < S <= 65 up to the outer face; NaN outside. A join point belongs to the section
    on its field side (A at 32.15796, B at -26, ...); this matters only at the two
    polynomial joins (-26, -35), which jump by up to 1.2e-4 mm (inherent in the published
    coefficients); the chamfer meets section A without a step or a kink.
    """
    S = np.asarray(s, dtype=float)
    b = SECTION_BOUNDS[1:]
    conds = [
        (S <= SECTION_BOUNDS[0]) & (S > b[0]),
        (S <= b[0]) & (S >= b[1]),
        (S < b[1]) & (S >= b[2]),
        (S < b[2]) & (S >= b[3]),
        (S < b[3]) & (S >= b[4]),
        (S < b[4]) & (S >= b[5]),
        (S < b[5]) & (S >= b[6]),
        (S < b[6]) & (S >= b[7]),
        (S < b[7]) & (S >= b[8]),
    ]
    vals = [
        outer_chamfer(S, _AA - _BA * S_TREAD_END),
        _AA - _BA * S,
        _poly(_B, S),
        _poly(_C, S),
        _arc(_AD, _BD, _CD, S, -1.0),
        -_AE - _BE * S,
        _arc(_AF, _BF, _CF, S, +1.0),
        _arc(_AG, _BG, _CG, S, +1.0),
        _arc(_AH, _BH, _CH, S, +1.0),
    ]
    out = np.select(conds, vals, default=np.nan)
    return out if out.ndim else float(out)


def _grid(step_mm: float) -> np.ndarray:
    if not step_mm > 0:
        raise ValueError(f"step_mm must be > 0, got {step_mm}")
    n = int(round((S_MAX - S_MIN) / step_mm))
    return np.linspace(S_MIN, S_MAX, n + 1)


def s1002_profile(step_mm: float = 0.1) -> Profile:
    """S1002 sampled over S in [-70, 65] mm (flange back to outer face) at ``step_mm``
    (rounded to fit): (n,) S and F arrays."""
    s = _grid(step_mm)
    return Profile("S1002", s, s1002(s), "wheel",
                   f"analytic S1002 (EN 13715), outer chamfer arc to {OUTER_CHAMFER_ANGLE_DEG:g} deg (chosen)")


# ---------------------------------------------------------------- HIT stand-in

#: Hollow depth (mm) of the stand-in's tread, at its centre.
HIT_HOLLOW_DEPTH_MM = 1.8
#: Centre of the hollow (mm of S), a little field-side of the taping line, where wear
#: on tangent track concentrates.
HIT_HOLLOW_CENTRE_MM = 5.0
#: Half-width of the hollow (mm): it fades to 0 at S = centre -/+ this.
HIT_HOLLOW_HALF_WIDTH_MM = 30.0
#: Flange thinning (mm): the flange face is moved toward the flange back by this much.
HIT_FLANGE_THINNING_MM = 2.0
# The thinning is full on the flange face between these S and fades to 0 at the throat
# (-26) and at the flange tip (-55), so the flange back and the tread are untouched.
_THIN_FACE = (-49.0, -38.0)
_THIN_ENDS = (-55.0, -26.0)
#: Added field-side drop: a false-flange-like slope of 1:40 beyond the hollow, typical of
#: hollow-worn wheels.
_FIELD_DROP_SLOPE = 1.0 / 40.0


def _hollow(s: np.ndarray) -> np.ndarray:
    # Raised-cosine dip: smooth (C1) at its ends, so no spurious kinks in contact geometry.
    u = (s - HIT_HOLLOW_CENTRE_MM) / HIT_HOLLOW_HALF_WIDTH_MM
    return np.where(np.abs(u) < 1.0, 0.5 * HIT_HOLLOW_DEPTH_MM * (1.0 + np.cos(np.pi * u)), 0.0)


def _smoothstep(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _thin_shift(s: np.ndarray) -> np.ndarray:
    # d(S) >= 0; S -> S + d(S) stays monotone (|d'| < 1), so the profile stays a graph.
    up = _smoothstep((s - _THIN_ENDS[0]) / (_THIN_FACE[0] - _THIN_ENDS[0]))
    down = _smoothstep((_THIN_ENDS[1] - s) / (_THIN_ENDS[1] - _THIN_FACE[1]))
    return HIT_FLANGE_THINNING_MM * np.minimum(up, down)


def hit_standin_height(s):
    """F(S) in mm of the HIT stand-in at S in mm (vectorised; NaN outside [-70, 65],
    flange back to outer face).

    Definition (an S1002 worn into a hollow tread with a thinner flange):
      F_hit(S) = F_s1002(S + d(S)) - h(S) - g(S) + h(0)
    where
      * h is a raised-cosine hollow of depth 1.8 mm centred at S = 5 mm, half-width
        30 mm (zero outside -25 ... 35 mm). Subtracting it lowers the tread (material
        worn away);
      * d(S) >= 0 moves the flange face toward the flange back by 2.0 mm between
        S = -49 and -38, fading (smoothstep) to 0 at the throat (S = -26) and at the flange
        tip (S = -55), so the flange back and the tread are untouched: the flange gets
        thinner, as a worn flange does (see the test for the thickness);
      * g(S) = (S - 35)/40 for S > 35 (else 0) adds a 1:40 field-side drop (the outer
        side of a hollow, the "false flange" shoulder stays below the tread); it goes on
        over S1002's outer chamfer (60 < S <= 65), so the edge stays smooth (no kink);
      * + h(0) re-zeros the profile at the taping line, F_hit(0) = 0.
    The flange height above the taping line grows by ~h(0) (about 1.7 mm), as on real
    hollow-worn wheels.
    """
    S = np.asarray(s, dtype=float)
    inside = (S >= S_MIN) & (S <= S_MAX)
    sh = np.clip(S + _thin_shift(S), S_MIN, S_MAX)  # clip guards rounding at the ends
    g = np.where(S > 35.0, (S - 35.0) * _FIELD_DROP_SLOPE, 0.0)
    f = s1002(sh) - _hollow(S) - g + float(_hollow(np.array(0.0)))
    out = np.where(inside, f, np.nan)
    return out if out.ndim else float(out)


def hit_standin(step_mm: float = 0.1) -> Profile:
    """Stand-in for the paper's unpublished "HIT" wheel: a hollow-worn, thin-flange S1002.

    Returns a wheel Profile over S in [-70, 65] mm, flange back to its outer face (the
    same 135 mm rim as S1002 and its outer chamfer; see ``hit_standin_height`` for the
    formula). Why it is a fair stand-in: the paper uses HIT as a second wheel with
    clearly different contact geometry from new S1002. A hollow tread (1.8 mm deep)
    turns the rolling-radius difference curve and the contact-point positions around
    (two-point/conformal tread contact, a false flange on the field side), which is the
    kind of difference that matters at a crossing nose: a hollow wheel lands on the nose
    later and hits the wing rail harder. The thinner flange (-2 mm at 10 mm height) shifts
    the flange contact. It is defined in code, so the tool works without external data,
    and it is NOT the real HIT profile; results with it are indicative only.
    """
    s = _grid(step_mm)
    return Profile("HIT-standin", s, hit_standin_height(s), "wheel",
                   "analytic stand-in for HIT: S1002 with 1.8 mm hollow tread, flange -2 mm")


def flange_parameters(profile: Profile) -> dict:
    """The flange dimensions of a wheel Profile (mm), as EN 15313 defines them and a
    MiniProf writes them into a .whl header (Sd/Sh/qR):

    sh_mm : flange height, the flange tip's F above the tread at the taping line (S = 0);
    sd_mm : flange thickness, from the flange back datum (S = -70, 70 mm from the taping
        line; MiniProf's X = 0) to the flange face 10 mm above the taping line;
    qr_mm : the flange face's slope measure, lateral distance on the face between that
        point and the point 2 mm below the flange tip.
    New S1002: the nominal 32.5, 28.0 and 10.8 mm. None for a profile with no flange
    (no data over S < 0 rising 10 mm above the taping line).
    """
    y, z = profile.y, profile.z
    if not (y[0] < 0.0 < y[-1]) or not (y < 0).any():
        return None
    f0 = float(profile.height(0.0))
    tip = int(np.argmax(np.where(y < 0.0, z, -np.inf)))
    face = (y >= y[tip]) & (y <= 0.0)  # from the tip down the face to the taping line
    yy, zz = y[face], z[face]

    def s_at(h):
        k = np.nonzero((zz[:-1] >= h) & (zz[1:] < h))[0]
        if not k.size:
            return None
        k = int(k[0])
        return float(yy[k] + (h - zz[k]) * (yy[k + 1] - yy[k]) / (zz[k + 1] - zz[k]))

    s10, s2 = s_at(f0 + 10.0), s_at(float(z[tip]) - 2.0)
    if s10 is None or s2 is None:
        return None
    return {"sd_mm": s10 - S_MIN, "sh_mm": float(z[tip]) - f0, "qr_mm": s10 - s2}


#: Ready-made stand-in profile at 0.1 mm spacing.
HIT_STANDIN = hit_standin()

_NAMES = {
    "s1002": s1002_profile,
    "hit-standin": hit_standin,
    "hit_standin": hit_standin,
    "hit": hit_standin,
}


def wheel_profile(name_or_path) -> Profile:
    """A wheel Profile by name ("S1002", "HIT-standin"; case-insensitive) or from a file.

    A path (any supported suffix, see ``readers.read_profile``) is read as a wheel.
    Unknown names raise ProfileFormatError.
    """
    if isinstance(name_or_path, str) and name_or_path.strip().lower() in _NAMES:
        return _NAMES[name_or_path.strip().lower()]()
    p = Path(name_or_path)
    if p.suffix:
        from .readers import read_profile  # local: readers import nothing from here, keep it lazy anyway
        prof = read_profile(p, kind="wheel")
        lo, hi = prof.y_range
        if not lo < 0.0 < hi:  # every wheel computation starts from the rolling radius at S = 0
            raise ProfileFormatError(f"{p}: S = {lo:.1f} ... {hi:.1f} mm does not span the taping line "
                                     "(S = 0, 70 mm from the flange back): give a profile of the whole "
                                     "wheel, flange and tread")
        return prof
    raise ProfileFormatError(
        f"unknown wheel profile {str(name_or_path)!r}; use S1002, HIT-standin, or a profile "
        f"file path (.prw .whl .csv ...)")
