"""The one in-memory cross-section type shared by wheels, rails and crossing slices.

Coordinates (crossgauge convention, converted once at the reader boundary):

* ``kind == "rail"``: ``y`` lateral (mm), ``z`` vertical, positive UP (mm).
* ``kind == "wheel"``: ``y`` is the wheel lateral coordinate S (mm, 0 at the taping line,
  field side positive, flange toward negative S) and ``z`` is the height F(S) (mm, positive
  towards the flange tip, i.e. downward in the track frame), as EN 13715 defines S1002.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ProfileEndError

_KINDS = ("wheel", "rail")

#: mm, arc-length step at which point data are sampled along their spline (`splined`):
#: a tenth of the narrowest patch half-width that matters (0.5 mm, a nose gauge corner).
SPLINE_STEP_MM = 0.05
#: deg, a polyline that turns by more than this at one data point has a kink there (a
#: wall meeting a top, a machined edge): the spline is split at it rather than rounding it
#: with an overshoot. Chosen, as CONTACT splits its profile splines at kinks: no rail or
#: wheel radius of 1 mm or more, sampled at 0.5 mm or finer, turns by 29 deg per point.
KINK_DEG = 30.0
#: a segment longer than this many times the profile's median point spacing stays straight
#: (`splined`): a long segment is a straight face or missing data (a roller's side face
#: 18 mm long between points 0.25 mm apart), and a spline through it bulges by tenths of a
#: mm. Chosen: 4x leaves the uneven spacing of measured files (0.1-0.6 mm) to the spline.
LONG_SEGMENT_FACTOR = 4.0


@dataclass(frozen=True)
class Profile:
    """A polyline cross-section.

    Attributes:
        name: short label (file stem or profile name).
        y: (n,) float array, lateral coordinate in mm (S for wheels).
        z: (n,) float array, vertical coordinate in mm (z up for rails, F for wheels).
        kind: "wheel" or "rail".
        source: where it came from (file path or "analytic ...").

    The points are in order along the curve. Readers orient them so that ``y[0] <= y[-1]``;
    ``y`` need not be monotone (vertical faces, folded-back flange faces).
    """

    name: str
    y: np.ndarray
    z: np.ndarray
    kind: str = "rail"
    source: str = ""

    def __post_init__(self) -> None:
        y = np.asarray(self.y, dtype=float).reshape(-1)
        z = np.asarray(self.z, dtype=float).reshape(-1)
        if y.shape != z.shape:
            raise ValueError(f"Profile {self.name!r}: y has {y.size} points, z has {z.size}")
        if y.size < 2:
            raise ValueError(f"Profile {self.name!r}: needs at least 2 points, got {y.size}")
        if not (np.all(np.isfinite(y)) and np.all(np.isfinite(z))):
            raise ValueError(f"Profile {self.name!r}: non-finite coordinates")
        if self.kind not in _KINDS:
            raise ValueError(f"Profile {self.name!r}: kind must be one of {_KINDS}, got {self.kind!r}")
        # Frozen dataclass: bypass __setattr__ once, and make the arrays read-only so the
        # profile really is immutable (it is shared between slices and caches).
        y.setflags(write=False)
        z.setflags(write=False)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "z", z)

    @property
    def n(self) -> int:
        """Number of points."""
        return int(self.y.size)

    def arc_length(self) -> np.ndarray:
        """(n,) cumulative arc length along the polyline in mm, starting at 0."""
        d = np.hypot(np.diff(self.y), np.diff(self.z))
        return np.concatenate(([0.0], np.cumsum(d)))

    def resampled(self, step: float) -> "Profile":
        """Resample at (about) ``step`` mm of arc length, keeping both end points.

        Arc length rather than y is used so vertical faces keep their points.
        Returns a new Profile with ceil(L/step)+1 points, evenly spaced in arc length.
        """
        if not step > 0:
            raise ValueError(f"resampled: step must be > 0 mm, got {step}")
        s = self.arc_length()
        # Drop repeated points: they make the arc-length abscissa non-increasing.
        keep = np.concatenate(([True], np.diff(s) > 0))
        s, y, z = s[keep], self.y[keep], self.z[keep]
        m = max(int(np.ceil(s[-1] / step)), 1) + 1
        t = np.linspace(0.0, s[-1], m)
        return Profile(self.name, np.interp(t, s, y), np.interp(t, s, z), self.kind, self.source)

    @property
    def is_point_data(self) -> bool:
        """True for points read from a file or measured (joined by `splined` where the
        contact needs a smooth surface); False for profiles sampled from their formulas
        (source "analytic ..."), whose fine sampling is already exact to 0.1 µm."""
        return not self.source.startswith("analytic")

    def splined(self, step_mm: float = SPLINE_STEP_MM, kink_deg: float = KINK_DEG) -> "Profile":
        """The curve through the points as an interpolating parametric cubic spline, sampled
        every ~``step_mm`` of arc length (and at every data point).

        Why: a contact patch on a nose corner is ~1 mm wide, and point data are 0.2-0.5 mm
        apart, so joined by straight lines the wheel-rail gap has a kink every few strips;
        each convex kink concentrates pressure (CONTACT's crossing cases: the maximum
        pressure 7-64 % off until profiles were splined). CONTACT joins profile points by a
        parametric smoothing spline in arc length (smoothing 0 = interpolating), split at
        kinks; this is that spline with smoothing 0 (not-a-knot ends), split where the
        polyline turns by more than ``kink_deg`` and at both ends of a segment longer than
        LONG_SEGMENT_FACTOR x the median spacing. Pieces of fewer than 4 points stay straight.
        """
        from scipy.interpolate import make_interp_spline

        if not step_mm > 0:
            raise ValueError(f"splined: step must be > 0 mm, got {step_mm}")
        pts = np.column_stack([self.y, self.z])
        seg = np.diff(pts, axis=0)
        keep = np.concatenate(([True], np.hypot(seg[:, 0], seg[:, 1]) > 1e-9))
        pts = pts[keep]
        if len(pts) < 3:  # one segment (or a single repeated point): nothing to spline
            return self
        seg = np.diff(pts, axis=0)
        s = np.concatenate(([0.0], np.cumsum(np.hypot(seg[:, 0], seg[:, 1]))))
        ang = np.arctan2(seg[:, 1], seg[:, 0])
        turn = np.abs((np.diff(ang) + np.pi) % (2 * np.pi) - np.pi)
        length = np.diff(s)
        long = np.nonzero(length > LONG_SEGMENT_FACTOR * np.median(length))[0]
        cuts = np.unique(np.concatenate(([0], 1 + np.nonzero(turn > np.radians(kink_deg))[0],
                                         long, long + 1, [len(pts) - 1])))
        out = [pts[:1]]
        for i0, i1 in zip(cuts[:-1], cuts[1:]):
            ss, pp = s[i0:i1 + 1], pts[i0:i1 + 1]
            m = max(int(np.ceil((ss[-1] - ss[0]) / step_mm)), 1)
            t = np.union1d(np.linspace(ss[0], ss[-1], m + 1), ss)
            if len(ss) >= 4:
                q = make_interp_spline(ss, pp, k=3)(t)
                q[np.searchsorted(t, ss)] = pp  # the data points exactly
            else:
                q = np.column_stack([np.interp(t, ss, pp[:, 0]), np.interp(t, ss, pp[:, 1])])
            out.append(q[1:])
        q = np.concatenate(out)
        return Profile(self.name, q[:, 0], q[:, 1], self.kind, self.source)

    def height(self, y) -> np.ndarray:
        """z at lateral position(s) ``y`` (mm) by linear interpolation; NaN outside the range.

        Only the single-valued part is used: walking along the curve, a point is kept when
        its y exceeds every y before it, so a folded-back stretch (overhang) is skipped and
        the first pass over a given y wins.
        """
        yq = np.asarray(y, dtype=float)
        run_max = np.maximum.accumulate(self.y)
        keep = np.concatenate(([True], self.y[1:] > run_max[:-1]))
        yy, zz = self.y[keep], self.z[keep]
        out = np.interp(yq, yy, zz)
        out = np.where((yq < yy[0]) | (yq > yy[-1]), np.nan, out)
        return out if out.ndim else float(out)

    @property
    def y_range(self) -> tuple[float, float]:
        """(min y, max y) in mm."""
        return float(self.y.min()), float(self.y.max())

    def require_inside_data(self, y, margin_mm: float = 0.0, what: str = "contact") -> None:
        """Raise ProfileEndError, naming this profile, if any ``y`` (mm, scalar or array)
        lies within ``margin_mm`` of an end of the profile's data (``y_range``) or beyond.

        For a wheel this is a contact on the end of the defined profile: the real wheel
        goes on to its outer face (or flange back), the data does not, so the contact
        geometry there is an artefact of where the profile stops. ``what`` names the
        query in the message (e.g. "wing-rail contact at axle x = -655 mm").
        NaN entries (no contact) are ignored.
        """
        yq = np.atleast_1d(np.asarray(y, dtype=float))
        lo, hi = self.y_range
        m = float(margin_mm)
        bad = np.isfinite(yq) & ((yq <= lo + m) | (yq >= hi - m))
        if not bad.any():
            return
        v = float(yq[np.argmax(bad)])
        coord = "S" if self.kind == "wheel" else "y"
        end = f"{coord} min" if abs(v - lo) <= abs(v - hi) else f"{coord} max"
        fix = ("use a wheel profile that reaches the outer face and the flange back (S1002 "
               "and HIT-standin do) or a profile file measured over the whole rim"
               if self.kind == "wheel" else "use a profile that covers the contact zone")
        raise ProfileEndError(
            f"{what} at {coord} = {v:.2f} mm is at the {end} end of the data of {self.kind} "
            f"profile {self.name!r} ({coord} = {lo:.2f} ... {hi:.2f} mm, {self.source or 'no source'}): "
            f"{fix}")
