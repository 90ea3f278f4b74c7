"""Rail surfaces for the contact search: z_rail(x, y) of a crossing (a parametric design
or a slice set, `geometry.Crossing`) or of a plain rail extruded along x, and the rule
that puts each contact into a patch slot (wing rail / nose; crown / gauge corner).
Frames and slot rules: crossgauge.contact.search and crossgauge.contact.tables.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from ..errors import CrossgaugeError, ProfileFormatError
from ..geometry.crossing import Crossing
from .wheel import ContactSearchError

if TYPE_CHECKING:
    from .search import ContactPoint

__all__ = ["RailSurface", "CrossingSurface", "PlainRailSurface", "rail_surface", "slice_gauge_offset",
           "NO_RAIL"]

#: mm, height written where there is no rail (outside a section): far below any wheel.
NO_RAIL = -1000.0


def _highest_per_part(pts, names):
    """[(slot, highest point of part names[slot])], number of the others (dropped)."""
    out, dropped = [], 0
    for slot, name in enumerate(names):
        cand = [p for p in pts if p.part == name]
        if cand:
            out.append((slot, max(cand, key=lambda p: p.z_touch)))
            dropped += len(cand) - 1
    return out, dropped


@runtime_checkable
class RailSurface(Protocol):
    """What the contact search needs of a rail: CrossingSurface, PlainRailSurface, or any
    analytic surface with the same face (the tests' step, the dipped joint).

    name, hash : labels.  uniform_x : True if z does not depend on x (plain rail).
    floor_z : flangeway floor z (mm) or None.  heights(xs, y) : (len(xs), len(y)) rail z
    (mm), NO_RAIL where there is none.  label(pts) : names the part of each contact.
    assign_slots(pts, max_patches) : [(slot, point)], n_dropped.
    """

    name: str
    hash: str
    uniform_x: bool
    floor_z: float | None

    def heights(self, xs, y): ...

    def label(self, pts): ...

    def assign_slots(self, pts, max_patches: int): ...


def _best_per_group(cell, group, z, keep):
    """Per (cell, group) the kept patch with the largest z (the first one on ties, as
    max() over a list): slot = group there, −1 elsewhere; also the number of kept
    patches that lost (sum over groups of len − 1)."""
    n = len(cell)
    slot = np.full(n, -1, dtype=int)
    idx = np.nonzero(keep)[0]
    if len(idx) == 0:
        return slot, 0
    order = idx[np.lexsort((idx, -z[idx], group[idx], cell[idx]))]
    c, g = cell[order], group[order]
    first = np.r_[True, (c[1:] != c[:-1]) | (g[1:] != g[:-1])]
    win = order[first]
    slot[win] = group[win]
    return slot, int(len(idx) - len(win))


# --------------------------------------------------------------------------- surfaces
def slice_gauge_offset(crossing) -> float:
    """mm, the main gauge line of a slice set in its own y: per slice the gauge-side
    point 14 mm below its top, median over the slices. The point is interpolated (as
    PlainRailSurface's gauge point) between the lowest y where z >= top − 14 and its
    neighbour below that depth: the slices are sampled on a grid of crossing.y (0.5 mm on
    the UK set), so the nearest grid point alone is up to a step off.

    Measured sets need not put y = 0 on the gauge line (the UK 1:9.25 benchmark set has
    y = 0 on the rail centre line, the gauge face at y ≈ −34.5 mm); the search frame
    does (module docstring), so the wheel's taping line lands on the running surface
    and not on the rail's field side. Assumes, like the slot rule in tables.py, that the
    slices hold the main-route side only (nose and one wing rail), field side at +y.
    """
    y = np.asarray(crossing.y, dtype=float)
    g = []
    for z in np.asarray(crossing.z, dtype=float):
        depth = float(np.max(z)) - 14.0
        i = int(np.argmin(np.where(z >= depth, y, np.inf)))
        gauge = float(y[i])
        if i > 0 and z[i - 1] < depth:  # y increases: i − 1 is the gauge-side neighbour
            gauge += (depth - z[i]) * (y[i - 1] - y[i]) / (z[i - 1] - z[i])
        g.append(gauge)
    return float(np.median(g))


class CrossingSurface:
    """z_rail(x, y) of a crossing from its sections (ParametricCrossing or SlicedCrossing)."""

    uniform_x = False

    def __init__(self, crossing):
        if not isinstance(crossing, Crossing):
            raise ContactSearchError(f"{crossing!r} is not a crossing: load one with geometry.load_crossing")
        self.crossing = crossing
        self.name = crossing.name
        self.hash = str(crossing.hash)
        self.floor_z = float(crossing.floor_z)
        self.parametric = crossing.kind == "parametric"
        self.x_tip = float(crossing.x_tip)
        #: mm, lateral position of the main gauge line in the crossing's own y: the frame
        #: y of this surface is crossing y − y_offset (0 for designs, whose y = 0 is the
        #: nose's main gauge line by construction).
        self.y_offset = 0.0
        if crossing.kind == "slices":
            self.y_offset = slice_gauge_offset(crossing)

    def heights(self, xs, y) -> np.ndarray:
        """(len(xs), len(y)) rail z (mm) from crossing.section(x).height(y); no rail → −1000.

        Parametric crossings and slice sets take the vectorised equivalents in
        surface_fast.py (the same polylines, ~10× faster); others build every section.
        """
        from . import surface_fast

        kind = self.crossing.kind
        y = np.asarray(y, dtype=float) + self.y_offset
        if kind == "parametric":
            return surface_fast.ParametricHeights(self.crossing, max_step=0.5).heights(xs, y)
        if kind == "slices":
            return surface_fast.sliced_heights(self.crossing, xs, y)
        out = np.empty((len(xs), len(y)))
        for i, x in enumerate(xs):
            out[i] = self.crossing.section(float(x), max_step=0.5).height(y)
        return np.where(np.isfinite(out), out, NO_RAIL)

    def patch_names(self, max_patches: int):
        return ["wing_main", "nose"][:max_patches] if max_patches == 2 else ["highest"]

    def part_of(self, p: ContactPoint) -> str:
        """'wing_main', 'nose' or 'other' (diverging wing rail) for a parametric crossing."""
        c = self.crossing
        x = p.x_rail
        if x >= self.x_tip and -1.0 <= p.y_rail <= float(c.nose_width(x)) + 1.0:
            return "nose"
        g_minus, g_plus = (float(v) for v in c.wing_gauge_y(x))
        if p.y_rail >= g_plus - 1.0:
            return "wing_main"
        return "other"

    def _on_nose_many(self, x, y, z) -> np.ndarray:
        """For slice-set contacts at frame (x, y, z): True where the contact is on the
        nose, i.e. at or after the tip (x >= x_tip) and on the part that starts at the
        main gauge line: no flangeway (a point more than 20 mm below the contact)
        between y = 1 mm and the contact. A wing-rail contact has the flangeway between
        it and the gauge line; before the tip the straight wing rail owns the gauge line.
        The sections are taken at x rounded to 1 mm (a 20 mm drop does not care)."""
        from .surface_fast import sliced_heights

        x, y, z = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (x, y, z))
        out = np.zeros(len(x), dtype=bool)
        after = x >= self.x_tip
        if not after.any():
            return out
        xs, ys, zs = x[after], y[after], z[after]
        ux, inv = np.unique(np.round(xs), return_inverse=True)
        step = 0.5
        grid = 1.0 + step * np.arange(max(int(np.ceil((float(np.max(ys)) - 1.0) / step)) + 1, 1))
        Z = sliced_heights(self.crossing, ux, grid + self.y_offset)  # (nu, ng)
        low = np.minimum.accumulate(Z, axis=1)  # lowest point from the gauge line out to y
        k = np.clip(np.floor((ys - 1.0) / step).astype(int), -1, len(grid) - 1)
        lowest = np.where(k >= 0, low[inv, np.maximum(k, 0)], np.inf)
        out[after] = ~(lowest < zs - 20.0)
        return out

    def _sliced_parts(self, pts):
        """Parts of a slice set's contacts (no part names there): see tables.py."""
        if not pts:
            return []
        nose = self._on_nose_many([p.x_rail for p in pts], [p.y_rail for p in pts], [p.z_rail for p in pts])
        return ["nose" if q else "wing_main" for q in nose]

    def label(self, pts):
        if self.parametric:
            for p in pts:
                p.part = self.part_of(p)
        else:
            for p, name in zip(pts, self._sliced_parts(pts)):
                p.part = name
        return pts

    def assign_slots(self, pts, max_patches: int):
        """[(slot, point)], n_dropped. Slot 0 wing rail, 1 nose (2 slots); else highest."""
        self.label(pts)
        keep = [p for p in pts if p.part != "other"]
        dropped = len(pts) - len(keep)
        if max_patches == 1:
            return ([(0, max(keep, key=lambda p: p.z_touch))] if keep else []), dropped
        out, more = _highest_per_part(keep, ("wing_main", "nose"))
        return out, dropped + more


    def assign_slots_arrays(self, pts: dict, max_patches: int):
        """`assign_slots` for the flat patch arrays of `ContactSearch.search_cells`.

        Returns (slot per patch, −1 where dropped; n_dropped counted as assign_slots).
        """
        ix, iy = pts["ix"], pts["iy"]
        n = len(ix)
        cell = ix.astype(np.int64) * (int(iy.max()) + 1 if n else 1) + iy
        y, x = pts["y_rail"], pts["x_rail"]
        WING, NOSE, OTHER = 0, 1, 2
        if self.parametric:
            c = self.crossing
            nose = (x >= self.x_tip) & (y >= -1.0) & (y <= np.asarray(c.nose_width(x), dtype=float) + 1.0)
            g_plus = np.asarray(c.wing_gauge_y(x)[1], dtype=float) * np.ones(n)
            part = np.where(nose, NOSE, np.where(y >= g_plus - 1.0, WING, OTHER))
        else:
            # nose: after the tip, on the part that starts at the main gauge line
            # (see _on_nose_many); any other contact is on the wing rail
            part = np.where(self._on_nose_many(x, y, pts["z_rail"]), NOSE, WING)
        keep = part != OTHER
        dropped = int(n - keep.sum())
        group = part if max_patches == 2 else np.zeros(n, dtype=int)
        slot, extra = _best_per_group(cell, group, pts["z_touch"], keep)
        if max_patches == 2:
            dropped += extra
        return slot, dropped


class PlainRailSurface:
    """A plain rail extruded along x, in the wheel-local frame (module docstring).

    rail : "54E1" / "60E1", a rail Profile, or a rail profile file (gauge side at
        smaller y, as the head outlines are symmetric this only matters for files).
    inclination : cant (dimensionless, 1/40 typical; 0 upright): the head is rotated so
        its top faces the track centre (rises towards the field side, like the tread).
    """

    uniform_x = True
    floor_z = None

    def __init__(self, rail="54E1", inclination: float = 0.0):
        from ..profiles import Profile
        from ..profiles.rails import RAIL_HEADS, rail_head

        corner = None
        if isinstance(rail, Profile):
            if rail.kind != "rail":
                raise ContactSearchError(f"profile {rail.name!r} is a wheel, not a rail: pass a rail profile")
            prof = rail.splined() if rail.is_point_data else rail
            y, z, self.name = np.asarray(prof.y), np.asarray(prof.z), rail.name
        elif isinstance(rail, str) and rail.upper().replace(" ", "") in set(RAIL_HEADS) | {"UIC54", "UIC60"}:
            head = rail_head(rail)
            o = head.outline(-60.0, max_step=0.1)
            y, z, self.name = o[:, 0], o[:, 1], head.name
            corner = (-head.y_mid_end, float(head.height(head.y_mid_end)))
        else:
            from ..profiles import read_profile

            p = Path(rail)
            if not p.suffix:
                raise ProfileFormatError(
                    f"unknown rail {str(rail)!r}: use 54E1, 60E1, a rail profile file, "
                    "a design .json or a slice set (.slcs)")
            prof = read_profile(p, kind="rail").splined()  # point data: joined by their spline
            y, z, self.name = np.asarray(prof.y), np.asarray(prof.z), prof.name
        th = np.arctan(float(inclination))
        c, s = np.cos(th), np.sin(th)
        yr, zr = y * c - z * s, y * s + z * c
        top = zr.max()
        zr = zr - top
        # gauge point 14 mm below the top, interpolated on the outline between the
        # gauge-side-most point at or above that depth and its neighbour below it (the
        # point itself lies up to one point spacing off: 0.023 mm laterally on the
        # Manchester benchmark UIC60 file, 63 µm of height on a 70° flank)
        i = int(np.argmin(np.where(zr >= -14.0, yr, np.inf)))
        below = [k for k in (i - 1, i + 1) if 0 <= k < len(zr) and zr[k] < -14.0]
        gauge = float(yr[i])
        if below:
            k = min(below, key=lambda k: yr[k])
            gauge += (-14.0 - zr[i]) * (yr[k] - yr[i]) / (zr[k] - zr[i])
        yr = yr - gauge
        self.inclination = float(inclination)
        # single-valued upper part (a folded-back stretch is skipped, as Profile.height)
        run = np.maximum.accumulate(yr)
        keep = np.concatenate(([True], yr[1:] > run[:-1]))
        self._y, self._z = yr[keep], zr[keep]
        if corner is not None:
            cy, cz = corner
            self.y_corner = float(cy * c - cz * s - gauge)
        else:
            self.y_corner = 10.0
        self.hash = hashlib.sha256(
            np.ascontiguousarray(np.column_stack([self._y, self._z]), dtype="<f8").tobytes()
        ).hexdigest()[:12]

    def height_y(self, y) -> np.ndarray:
        y = np.asarray(y, dtype=float)
        out = np.interp(y, self._y, self._z)
        return np.where((y < self._y[0]) | (y > self._y[-1]), NO_RAIL, out)

    def heights(self, xs, y) -> np.ndarray:
        return np.broadcast_to(self.height_y(y), (len(xs), len(np.asarray(y)))).copy()

    def patch_names(self, max_patches: int):
        return ["crown_side", "gauge_corner"] if max_patches == 2 else ["rail"]

    def label(self, pts):
        for p in pts:
            p.part = "gauge_corner" if p.y_rail <= self.y_corner else "crown_side"
        return pts

    def assign_slots(self, pts, max_patches: int):
        self.label(pts)
        if not pts:
            return [], 0
        if max_patches == 1:
            return [(0, max(pts, key=lambda p: p.z_touch))], len(pts) - 1
        return _highest_per_part(pts, ("crown_side", "gauge_corner"))


    def assign_slots_arrays(self, pts: dict, max_patches: int):
        """`assign_slots` for flat patch arrays (see CrossingSurface.assign_slots_arrays)."""
        ix, iy = pts["ix"], pts["iy"]
        n = len(ix)
        cell = ix.astype(np.int64) * (int(iy.max()) + 1 if n else 1) + iy
        keep = np.ones(n, dtype=bool)
        if max_patches == 1:
            group = np.zeros(n, dtype=int)
        else:
            group = np.where(pts["y_rail"] <= self.y_corner, 1, 0)  # crown_side 0, gauge_corner 1
        slot, extra = _best_per_group(cell, group, pts["z_touch"], keep)
        return slot, int(extra)


def rail_surface(rail, inclination: float = 0.0):
    """A rail surface from a crossing, a surface, a rail Profile, a rail name or a file.

    Files: .json (design) and .slcs are crossings (load_crossing); other suffixes are read
    as rail profiles (read_profile); a .csv that is not a profile is tried as a slice set.
    """
    if isinstance(rail, RailSurface):
        return rail
    if isinstance(rail, Crossing):
        return CrossingSurface(rail)
    if isinstance(rail, (str, Path)):
        p = Path(rail)
        suf = p.suffix.lower()
        if suf in (".json", ".slcs"):
            from ..geometry import load_crossing

            if not p.exists():
                raise ContactSearchError(f"rail file {p} not found: check the path")
            return CrossingSurface(load_crossing(p))
        if suf == ".csv":
            try:
                return PlainRailSurface(p, inclination)
            except CrossgaugeError:
                from ..geometry import load_crossing

                return CrossingSurface(load_crossing(p))
    return PlainRailSurface(rail, inclination)
