"""Track irregularities: rail position offsets along x, applied under the moving wheel.

An `Irregularity` is a vertical (dz, mm, + up: a dip is negative) or lateral (dy, mm, +
in the crossing frame's +y, towards the main wing rail) offset of one rail as a function
of x (mm, crossing frame), linear between the given points and zero outside them.
`rail` says which rail moves: "crossing" (the crossing-side rails: wing rails and nose),
"stock" (the opposite wheel's plain stock rail) or "both".

Shapes chosen (the paper gives only the words; the exact shapes are ours):
* irr_1: vertical dip of 8 mm over 10 m at the crossing side (late tamping), a full
  cosine dip ending at TP: dz(x) = −4 (1 − cos(2π (x + 10000)/10000)) mm for
  −10000 ≤ x ≤ 0, zero elsewhere; deepest (−8 mm) 5 m before TP, level again at TP with
  zero slope. Applied to the crossing-side rail only.
* irr_2: lateral serpentine of wavelength 12 m, amplitude 5 mm, on the stock-rail side
  from 16 m to 4 m before the nose point: dy(x) = 5 sin(2π (x + 16000)/12000) mm for
  −16000 ≤ x ≤ −4000 (exactly one wave, zero at both ends), zero elsewhere. Applied to
  the opposite wheel's stock rail (damaged fastenings on that side).

CSV files: a header line ``x_mm,dz_mm`` (vertical) or ``x_mm,dy_mm`` (lateral), then rows
of numbers, x strictly increasing; ``#`` starts a comment line. An optional third header
column is not allowed; the rail is "crossing" for dz and "stock" for dy unless given.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from crossgauge.errors import CrossgaugeError

__all__ = ["IrregularityError", "Irregularity", "irr_1", "irr_2", "read_irregularity_csv",
           "resolve_irregularities", "NAMED"]


class IrregularityError(CrossgaugeError):
    """An irregularity file or name cannot be used."""


@dataclass(frozen=True)
class Irregularity:
    """Rail offset along x. kind: "vertical" | "lateral". x_mm, d_mm: (n,) float, mm.
    rail: "crossing" | "stock" | "both". name: label for outputs."""

    kind: str
    x_mm: np.ndarray
    d_mm: np.ndarray
    rail: str
    name: str = ""

    @property
    def x_start_mm(self) -> float:
        return float(self.x_mm[0])

    def at(self, x_mm) -> np.ndarray:
        """Offset (mm) at x_mm (array, mm); zero outside the defined range."""
        return np.interp(x_mm, self.x_mm, self.d_mm, left=0.0, right=0.0)

    def slope(self, x_mm) -> np.ndarray:
        """d(offset)/dx (dimensionless) at x_mm, piecewise constant between the points."""
        dd = np.diff(self.d_mm) / np.diff(self.x_mm)
        i = np.searchsorted(self.x_mm, x_mm, side="right") - 1
        inside = (i >= 0) & (i < len(dd))
        return np.where(inside, dd[np.clip(i, 0, len(dd) - 1)], 0.0)


def irr_1(depth_mm=8.0, length_mm=10000.0, end_x_mm=0.0, step_mm=10.0) -> Irregularity:
    """The paper's irr_1: cosine dip of depth_mm over length_mm ending at end_x_mm (module
    docstring), on the crossing-side rail."""
    x = np.arange(end_x_mm - length_mm, end_x_mm + 1e-9, step_mm)
    d = -0.5 * depth_mm * (1.0 - np.cos(2.0 * math.pi * (x - x[0]) / length_mm))
    return Irregularity("vertical", x, d, "crossing", "irr_1")


def irr_2(amplitude_mm=5.0, wavelength_mm=12000.0, start_x_mm=-16000.0, end_x_mm=-4000.0,
          step_mm=10.0) -> Irregularity:
    """The paper's irr_2: lateral sine on the stock rail from start to end (module
    docstring)."""
    x = np.arange(start_x_mm, end_x_mm + 1e-9, step_mm)
    d = amplitude_mm * np.sin(2.0 * math.pi * (x - start_x_mm) / wavelength_mm)
    return Irregularity("lateral", x, d, "stock", "irr_2")


NAMED = {"irr_1": irr_1, "irr_2": irr_2}


def read_irregularity_csv(path, rail: str | None = None) -> Irregularity:
    """Read ``x_mm,dz_mm`` or ``x_mm,dy_mm`` CSV (module docstring) into an Irregularity."""
    p = Path(path)
    if not p.is_file():
        raise IrregularityError(f"irregularity file {p} not found: give a CSV with x_mm,dz_mm or x_mm,dy_mm")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise IrregularityError(f"{p}: not UTF-8 text: give a CSV with x_mm,dz_mm or x_mm,dy_mm") from None
    rows = []
    header = None
    # (read whole above: a binary file fails in one line, not half way through the rows)
    for n, rec in enumerate(csv.reader(text.splitlines()), start=1):
        if not rec or not "".join(rec).strip() or rec[0].strip().startswith("#"):
            continue
        if header is None:
            header = [c.strip().lower() for c in rec]
            if header not in (["x_mm", "dz_mm"], ["x_mm", "dy_mm"]):
                raise IrregularityError(
                    f"{p}:{n}: header {','.join(rec)!r}: the first line must be x_mm,dz_mm or x_mm,dy_mm")
            continue
        if len(rec) != 2:
            raise IrregularityError(f"{p}:{n}: expected 2 columns, got {len(rec)}: write x_mm,offset_mm")
        try:
            xv, dv = float(rec[0]), float(rec[1])
        except ValueError:
            raise IrregularityError(f"{p}:{n}: {','.join(rec)!r} is not two numbers: fix the row") from None
        if not (math.isfinite(xv) and math.isfinite(dv)):
            raise IrregularityError(f"{p}:{n}: non-finite value: give finite numbers")
        rows.append((xv, dv))
    if header is None or len(rows) < 2:
        raise IrregularityError(f"{p}: needs a header and at least 2 rows: add data rows")
    x = np.array([r[0] for r in rows])
    d = np.array([r[1] for r in rows])
    if np.any(np.diff(x) <= 0):
        bad = int(np.argmax(np.diff(x) <= 0)) + 2
        raise IrregularityError(f"{p}: x_mm not strictly increasing at data row {bad}: sort the rows")
    kind = "vertical" if header[1] == "dz_mm" else "lateral"
    rail = rail or ("crossing" if kind == "vertical" else "stock")
    if rail not in ("crossing", "stock", "both"):
        raise IrregularityError(f"rail {rail!r}: use 'crossing', 'stock' or 'both'")
    return Irregularity(kind, x, d, rail, p.stem)


def resolve_irregularities(spec) -> list:
    """None, a name ("irr_1", "irr_2"), a CSV path, an Irregularity, or a list of these
    → list of Irregularity."""
    if spec is None:
        return []
    if isinstance(spec, Irregularity):
        return [spec]
    if isinstance(spec, (list, tuple)):
        out = []
        for s in spec:
            out += resolve_irregularities(s)
        return out
    if isinstance(spec, str) and spec.strip().lower() in NAMED:
        return [NAMED[spec.strip().lower()]()]
    if isinstance(spec, (str, Path)):
        p = Path(spec)
        if p.suffix.lower() == ".csv" or p.exists():
            return [read_irregularity_csv(p)]
    raise IrregularityError(
        f"unknown irregularity {spec!r}: use irr_1, irr_2 or a CSV file (x_mm,dz_mm or x_mm,dy_mm)")


def rail_offsets(irrs, x_mm: np.ndarray) -> dict:
    """Sum of the irregularities at x_mm (mm): dict of arrays dz_cross, dz_stock, dy_cross,
    dy_stock (mm) and dy_cross_dx, dy_stock_dx (dimensionless)."""
    out = {k: np.zeros_like(x_mm, dtype=float) for k in
           ("dz_cross", "dz_stock", "dy_cross", "dy_stock", "dy_cross_dx", "dy_stock_dx")}
    for irr in irrs:
        v = irr.at(x_mm)
        sl = irr.slope(x_mm)
        sides = ("cross", "stock") if irr.rail == "both" else (("cross",) if irr.rail == "crossing" else ("stock",))
        for side in sides:
            if irr.kind == "vertical":
                out[f"dz_{side}"] += v
            else:
                out[f"dy_{side}"] += v
                out[f"dy_{side}_dx"] += sl
    return out
