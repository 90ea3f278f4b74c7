"""Wear and repair descriptions: vertical offsets of the running surface, mm.

A wear description is a list of patches. Each patch is a dict:

- ``kind``: free label ("nose_batter", "wing_wear", "weld_buildup", ...).
- ``x_mm``: [x0, x1], its extent along the crossing (mm, design frame).
- ``y_mm``: [y0, y1], its lateral extent (mm), measured from ``ref``.
- ``ref``: "design" (y as is, 0 at the nose main gauge line) or "wing_main" / "wing_div"
  (y measured from that wing rail's gauge line, positive away from the flangeway), so a
  patch can follow a wing rail as it flares.
- ``dz_mm``: the offset at full strength (negative: material missing, positive: build-up).
- ``shape``: "dome" (cos^2 in x and y, the full offset only at the centre, like a
  batter) or "plateau" (full offset inside, cosine ramps of ``ramp_mm`` at the edges, like
  a weld deposit).

The offsets of overlapping patches add. Everything here is vectorised over points.
"""

from __future__ import annotations

import numpy as np

from ..errors import CrossgaugeError


class WearSpecError(CrossgaugeError):
    """A wear description is malformed."""


_REFS = ("design", "wing_main", "wing_div")


def validate_wear(wear) -> list[dict]:
    """Check a wear list; returns normalised copies. Raises WearSpecError."""
    if wear is None:
        return []
    if not isinstance(wear, (list, tuple)):
        raise WearSpecError("wear must be a list of patches: give [] for an as-designed scan")
    out = []
    for i, p in enumerate(wear):
        try:
            q = {
                "kind": str(p.get("kind", "wear")),
                "x_mm": [float(p["x_mm"][0]), float(p["x_mm"][1])],
                "y_mm": [float(p["y_mm"][0]), float(p["y_mm"][1])],
                "ref": str(p.get("ref", "design")),
                "dz_mm": float(p["dz_mm"]),
                "shape": str(p.get("shape", "dome")),
                "ramp_mm": float(p.get("ramp_mm", 5.0)),
            }
        except (KeyError, TypeError, IndexError, ValueError):
            raise WearSpecError(
                f"wear patch {i}: needs x_mm [x0, x1], y_mm [y0, y1] and dz_mm numbers"
            ) from None
        if q["x_mm"][1] <= q["x_mm"][0] or q["y_mm"][1] <= q["y_mm"][0]:
            raise WearSpecError(f"wear patch {i}: x_mm and y_mm must be increasing pairs")
        if q["ref"] not in _REFS or q["shape"] not in ("dome", "plateau"):
            raise WearSpecError(
                f"wear patch {i}: ref must be one of {_REFS} and shape 'dome' or 'plateau'"
            )
        out.append(q)
    return out


def _profile(u: np.ndarray, a: float, b: float, shape: str, ramp: float) -> np.ndarray:
    """0..1 weight of coordinate u over [a, b] (mm)."""
    if shape == "dome":
        s = (u - a) / (b - a)
        w = np.sin(np.pi * np.clip(s, 0.0, 1.0)) ** 2
        return np.where((s > 0) & (s < 1), w, 0.0)
    ramp = min(ramp, 0.5 * (b - a))
    lo = np.clip((u - a) / ramp, 0.0, 1.0)
    hi = np.clip((b - u) / ramp, 0.0, 1.0)
    return (0.5 - 0.5 * np.cos(np.pi * lo)) * (0.5 - 0.5 * np.cos(np.pi * hi))


def wear_offset(crossing, wear: list[dict], x, y) -> np.ndarray:
    """Vertical offset dz (mm) of the surface at design-frame points (x, y) (mm), (n,)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    dz = np.zeros(np.broadcast(x, y).shape)
    for p in wear:
        yy = y
        if p["ref"] != "design":
            g_div, g_main = crossing.wing_gauge_y(x)
            yy = y - g_main if p["ref"] == "wing_main" else g_div - y
        wx = _profile(x, *p["x_mm"], p["shape"], p["ramp_mm"])
        wy = _profile(yy, *p["y_mm"], p["shape"], p["ramp_mm"])
        dz = dz + p["dz_mm"] * wx * wy
    return dz
