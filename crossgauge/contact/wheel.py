"""Wheel profiles prepared for the contact search: F(S) on a fine grid, its local slope
and curvature by least-squares quadratics (Savitzky-Golay), the nominal rolling radius.

Wheel coordinates (EN 13715): S lateral (mm, 0 at the taping line, field side +, flange
at −S), F(S) (mm, positive towards the flange tip); the wheel is a body of revolution of
radius R(S) = r0 + F(S).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from ..errors import CrossgaugeError

__all__ = ["ContactSearchError", "Wheel", "as_wheel"]


class ContactSearchError(CrossgaugeError):
    """A rail or wheel argument of the contact search cannot be used."""



# --------------------------------------------------------------------------- wheel
#: (wheel samples digest, step mm, half window in samples) -> (F', F'') arrays.
_SAVGOL_CACHE: dict = {}


class Wheel:
    """A wheel profile prepared for the search: F(S) on a fine grid, r0.

    profile : Profile of kind "wheel" (y = S, z = F).  r0 : mm.  step : mm, resampling.
    """

    def __init__(self, profile, r0: float = 460.0, step: float = 0.05):
        if getattr(profile, "kind", None) != "wheel":
            raise ContactSearchError(
                f"profile {getattr(profile, 'name', profile)!r} is not a wheel profile: "
                "pass a wheel (S1002, HIT-standin or a wheel profile file)")
        if not r0 > 0:
            raise ContactSearchError(f"r0 = {r0} mm: the nominal rolling radius must be > 0 (e.g. 460)")
        self.profile = profile
        self.name = profile.name
        self.r0 = float(r0)
        lo, hi = profile.y_range
        n = int(np.floor((hi - lo) / step))
        self.s = lo + step * np.arange(n + 1)
        # point data joined by their spline, not chords (Profile.splined)
        smooth = profile.splined() if profile.is_point_data else profile
        f = np.asarray(smooth.height(self.s), dtype=float)
        ok = np.isfinite(f)
        self.s, self.f = self.s[ok], f[ok]
        self.s_min, self.s_max = float(self.s[0]), float(self.s[-1])
        self.step = float(step)
        # the samples identify the Savitzky-Golay arrays (shared by every Wheel of them)
        self._sg_key = hashlib.sha256(self.s.tobytes() + self.f.tobytes()).hexdigest()
        #: identifies the profile's samples (table cache keys: a name alone does not)
        self.digest = self._sg_key[:16]

    def F(self, s):
        """F(S) (mm) at S (mm), linear between the fine samples; NaN outside."""
        s = np.asarray(s, dtype=float)
        out = np.interp(s, self.s, self.f)
        return np.where((s < self.s_min) | (s > self.s_max), np.nan, out)

    def derivatives(self, s0: float, half: float):
        """(F, F', F'') at s0 from least-squares quadratics over [s0 − half, s0 + half].

        Computed once per `half` for every sample by a Savitzky-Golay filter (exactly the
        local quadratic fit; at the profile ends the end window's fit), then interpolated.
        """
        d1, d2 = self._savgol(max(int(round(half / self.step)), 2))
        return (float(np.interp(s0, self.s, self.f)), float(np.interp(s0, self.s, d1)),
                float(np.interp(s0, self.s, d2)))

    def _savgol(self, n_half: int):
        """(F', F'') on the samples from quadratics over ±n_half samples, cached per
        wheel profile for the process: a table build needs ~40 windows, ~3 ms each."""
        key = (self._sg_key, self.step, n_half)
        if key not in _SAVGOL_CACHE:
            from scipy.signal import savgol_filter

            win = min(2 * n_half + 1, len(self.s) - (1 - len(self.s) % 2))
            d1 = savgol_filter(self.f, win, 2, deriv=1, delta=self.step, mode="interp")
            d2 = savgol_filter(self.f, win, 2, deriv=2, delta=self.step, mode="interp")
            if len(_SAVGOL_CACHE) >= 2000:  # ~50 kB each: bounded for long-lived processes
                _SAVGOL_CACHE.clear()
            _SAVGOL_CACHE[key] = (d1, d2)
        return _SAVGOL_CACHE[key]


    def derivatives_many(self, s0, half):
        """`derivatives` for arrays s0 (mm) and half (mm, scalar or per point)."""
        s0 = np.asarray(s0, dtype=float)
        half = np.broadcast_to(np.asarray(half, dtype=float), s0.shape)
        nh = np.maximum(np.round(half / self.step).astype(int), 2)
        f = np.interp(s0, self.s, self.f)
        d1 = np.empty_like(s0)
        d2 = np.empty_like(s0)
        for n_half in np.unique(nh):
            sel = nh == n_half
            a1, a2 = self._savgol(int(n_half))
            d1[sel] = np.interp(s0[sel], self.s, a1)
            d2[sel] = np.interp(s0[sel], self.s, a2)
        return f, d1, d2


def as_wheel(wheel, r0: float = 460.0) -> Wheel:
    """A Wheel from a Wheel, a wheel Profile, a wheel name or a wheel profile file."""
    if isinstance(wheel, Wheel):
        if abs(wheel.r0 - r0) > 1e-12:
            return Wheel(wheel.profile, r0)
        return wheel
    if isinstance(wheel, (str, Path)):
        from ..profiles import wheel_profile

        return Wheel(wheel_profile(wheel), r0)
    return Wheel(wheel, r0)
