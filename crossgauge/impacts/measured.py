"""The measured crossing as a slice set that `simulate` accepts, from compare's result.

compare registers a scan in the design frame and measures the vertical deviation dz =
z_scan − z_design(x, y) (mm; negative: material missing). Here the measured crossing is
the design's sections with that deviation added:

    z_measured(x, y) = z_design(x, y) + dz(x, y)

* dz on compare's cells (map_dx × map_dy, 2 × 1 mm, the median of the cell's points;
  crossgauge.scan.grinding.build_maps from the report's scan_deviation.ply and options),
  then smoothed with a Gaussian of `sigma_x_mm` × `sigma_y_mm` (8 × 2 mm) over the
  measured cells only: a cell's 0.02 mm scanner noise, left in, curves the surface by
  ~0.04 1/mm (over 1 mm cells) — ten times the curvature of a 300 mm nose crown — and the
  contact's curvatures (Hertz and the strip method read them) would be noise; the
  Gaussian averages ~50 cells (noise 0.003 mm). Wear and weld patches are smooth over
  tens of mm: a cosine of wavelength L keeps exp(−2π² σ²/L²) of its amplitude, 87 % of a
  24 mm wide nose batter across the nose (σy = 2 mm), 99 % of a 300 mm long one along it.
* Where the scan measured no running surface (steeper than compare's max_slope, i.e.
  gauge faces and corners, or a gap) the nearest measured value in the same section
  within `fill_mm` (6 mm) is used, so a worn top and its corner move together and no
  ridge of design height stands at the corner. Where the scan did not cover the crossing
  (before or after its x range, a gap along it) the design, reached from the last
  measured value over `taper_mm` (200 mm, a half cosine): a step there would be a dip or a
  ramp no wheel meets on the real crossing and would read as an impact. Never measured
  at all (the flangeway floors): the design.
* Sections every `dx_mm` (2 mm, compare's cell) over the design's x extent, each on its
  section polyline (0.25 mm steps) from `y_cut_mm` (default: 3 mm inside the flangeway
  next to the diverging wing rail, on its floor) to the field side: a slice set holds the
  main route's nose and wing rail only (crossgauge.contact.surfaces.slice_gauge_offset),
  so the diverging wing rail is left out; the wheels of the main route never touch it.

After grinding (`ground`): a plan of compare's grinding (its stations' `grind_passes`
of `depth_per_pass_mm`) removes up to passes × depth of material standing above the
design at every cell, never below the design (grinding follows the template); a cell
takes the plan of its nearest station (each template's zone reaches halfway to the next).
Missing material stays missing: grinding cannot add steel (compare's weld repair).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from crossgauge.errors import CrossgaugeError

__all__ = ["Deviation", "deviation_from_points", "deviation_from_compare", "ground",
           "measured_crossing", "SIGMA_X_MM", "SIGMA_Y_MM", "FILL_MM", "TAPER_MM"]

#: mm, Gaussian smoothing of the deviation along x and y (module docstring).
SIGMA_X_MM = 8.0
SIGMA_Y_MM = 2.0
#: mm, reach of a measured value into unmeasured cells of the same section.
FILL_MM = 6.0
#: mm, length over which the deviation returns to the design beyond what was measured:
#: a 1 mm deviation then slopes by at most 8 mrad, less than a rail joint's dip.
TAPER_MM = 200.0
#: mm, lateral grid of a measured crossing's slices: that of slice sets before they were
#: splined, kept for these sections sampled from the design (Profile.splined is for point
#: data; the 0.05 mm grid of splined sets would hold 46 MB and 3 s more for ref's 1338).
DESIGN_SLICE_DY_MM = 0.25


@dataclass(frozen=True)
class Deviation:
    """Vertical deviation of a measured crossing from its design on compare's cells.

    x_mm (nx,), y_mm (ny,) : cell centres, mm (design frame).  dz_mm : (nx, ny) mm,
    z_measured − z_design, NaN where not measured.  label : what it is (for reports).
    """

    x_mm: np.ndarray
    y_mm: np.ndarray
    dz_mm: np.ndarray
    label: str = "measured"

    @property
    def measured_x_range_mm(self):
        cols = np.isfinite(self.dz_mm).any(axis=1)
        if not cols.any():
            return None
        return float(self.x_mm[cols][0]), float(self.x_mm[cols][-1])


def deviation_from_points(design, pts, options: dict | None = None, label="measured") -> Deviation:
    """The cell deviation of design-frame points (n, 3) mm, as compare maps it (options:
    compare's map_dx_mm, map_dy_mm, max_slope, grind_min_mm)."""
    from crossgauge.scan.deviation import design_surface
    from crossgauge.scan.grinding import build_maps

    o = options or {}
    surf = design_surface(design)
    pts = np.asarray(pts, dtype=float)
    maps = build_maps(pts, surf.vertical(pts), surf, dx=float(o.get("map_dx_mm", 2.0)),
                      dy=float(o.get("map_dy_mm", 1.0)), max_slope=float(o.get("max_slope", 1.0)),
                      grind_min_mm=float(o.get("grind_min_mm", 0.05)))
    return Deviation(maps.x, maps.y, maps.dz, label)


def read_compare_report(compare_dir) -> dict:
    """compare's report.json of a compare output folder (or the file itself)."""
    from .._json import read_report

    return read_report(compare_dir, "crossgauge.compare/", "give the folder `crossgauge compare` wrote")


def check_same_design(report: dict, design, where) -> None:
    d = report.get("design", {})
    if d.get("hash") and d["hash"] != design.hash:
        raise CrossgaugeError(f"{where}: compared with design {d.get('name')!r} ({d['hash']}), not "
                              f"{design.name!r} ({design.hash}): give the design it was compared with")


def deviation_from_compare(compare_dir, design) -> tuple[Deviation, dict]:
    """(Deviation, report) of a compare output folder of a point-cloud scan: its
    scan_deviation.ply (the cleaned points, design frame, mm) mapped with its options."""
    from crossgauge.scan.io import read_scan

    rep = read_compare_report(compare_dir)
    check_same_design(rep, design, compare_dir)
    ply = Path(compare_dir) / "scan_deviation.ply"
    if rep.get("scan", {}).get("kind") == "profile set" or not ply.is_file():
        raise CrossgaugeError(f"{compare_dir}: no scan_deviation.ply (a profile set's compare keeps "
                              "no points): give the scan itself, or a compare folder of a point-cloud scan")
    cloud = read_scan(ply)
    name = rep.get("scan", {}).get("file", ply.name)
    return deviation_from_points(design, cloud.points, rep.get("options"), label=f"measured ({name})"), rep


def ground(dev: Deviation, plan: dict) -> Deviation:
    """The deviation after a grinding plan (compare report dict: stations' grind_passes,
    options.depth_per_pass_mm; module docstring)."""
    st = [s for s in plan.get("stations", []) if s.get("grind_passes") is not None]
    if not st:
        raise CrossgaugeError("the grinding plan has no station with grind_passes: give a compare "
                              "report.json of a scan that covers the templates")
    depth = float(plan.get("options", {}).get("depth_per_pass_mm", 0.2))
    sx = np.array([s["x_mm"] for s in st], dtype=float)
    removable = np.array([s["grind_passes"] for s in st], dtype=float) * depth
    nearest = np.argmin(np.abs(dev.x_mm[:, None] - sx[None, :]), axis=1)
    cut = np.clip(dev.dz_mm, 0.0, removable[nearest][:, None])
    return replace(dev, dz_mm=dev.dz_mm - np.where(np.isfinite(cut), cut, 0.0),
                   label=f"{dev.label} after grinding")


def _smooth_and_fill(dev: Deviation, sigma_x_mm, sigma_y_mm, fill_mm, taper_mm=TAPER_MM) -> np.ndarray:
    """dz on the cells, smoothed over measured cells, filled across and tapered along
    (module docstring); 0 (design) where nothing measured is near."""
    from scipy.ndimage import distance_transform_edt, gaussian_filter

    dz = dev.dz_mm
    ok = np.isfinite(dz)
    if not ok.any():
        return np.zeros_like(dz)
    dx = float(np.median(np.diff(dev.x_mm))) if len(dev.x_mm) > 1 else 1.0
    dy = float(np.median(np.diff(dev.y_mm))) if len(dev.y_mm) > 1 else 1.0
    sig = (sigma_x_mm / dx, sigma_y_mm / dy)
    # normalised convolution: the Gaussian mean of the measured cells only
    num = gaussian_filter(np.where(ok, dz, 0.0), sig, mode="constant")
    den = gaussian_filter(ok.astype(float), sig, mode="constant")
    with np.errstate(invalid="ignore", divide="ignore"):
        sm = np.where(ok, num / np.maximum(den, 1e-12), np.nan)
    # nearest measured cell in the same section (x sampling huge: no reach along x)
    dist, (ix, iy) = distance_transform_edt(~ok, sampling=(1e9, dy), return_indices=True)
    known = ok | (dist <= fill_mm)
    val = np.where(ok, sm, np.where(known, sm[ix, iy], 0.0))
    # beyond what was measured along x: the nearest known value in the same y column,
    # faded to the design over taper_mm
    dist, (ix, iy) = distance_transform_edt(~known, sampling=(dx, 1e9), return_indices=True)
    fade = np.where(dist < taper_mm, 0.5 * (1.0 + np.cos(np.pi * np.minimum(dist / taper_mm, 1.0))), 0.0)
    return np.where(known, val, val[ix, iy] * fade)


def measured_crossing(design, dev: Deviation | None, name: str, dx_mm: float = 2.0,
                      y_cut_mm: float | None = None, sigma_x_mm: float = SIGMA_X_MM,
                      sigma_y_mm: float = SIGMA_Y_MM, fill_mm: float = FILL_MM,
                      taper_mm: float = TAPER_MM):
    """A SlicedCrossing of design + deviation (module docstring); dev None: the design
    itself as a slice set (the reference a measured crossing is compared with)."""
    from scipy.interpolate import RegularGridInterpolator

    from crossgauge.geometry import SlicedCrossing
    from crossgauge.profiles.profile import Profile
    from crossgauge.profiles.slices import SliceSet

    xs, sections = _design_sections(design, float(dx_mm), y_cut_mm)
    interp = None
    if dev is not None:
        dz = _smooth_and_fill(dev, sigma_x_mm, sigma_y_mm, fill_mm, taper_mm)
        interp = RegularGridInterpolator((dev.x_mm, dev.y_mm), dz, bounds_error=False, fill_value=0.0)
    slices = []
    for x, s in zip(xs, sections):
        z = s[:, 1].copy()
        if interp is not None:
            z += interp(np.column_stack([np.full(len(s), x), s[:, 0]]))
        slices.append(Profile(f"x{x:+.0f}", s[:, 0].copy(), z, "rail", name))
    # the design's own sections (sampled from its formulas, as its passages use them) plus a
    # smooth deviation: no spline, on the 0.25 mm grid its parametric heights are read at
    return SlicedCrossing(SliceSet(name, xs, slices, source_path=name), dy=DESIGN_SLICE_DY_MM, spline=False)


_SECTIONS: dict = {}


def _design_sections(design, dx_mm: float, y_cut_mm):
    """(x (m,) mm, [(n, 2) section surface from y_cut_mm]) of the design every dx_mm,
    kept for the design's hash (a measured crossing, its design and the crossing after
    grinding share them: 1300 sections take about 2 s)."""
    key = (design.hash, dx_mm, y_cut_mm)
    if key not in _SECTIONS:
        x0, x1 = design.x_extent
        xs = np.arange(np.ceil(x0 / dx_mm) * dx_mm, x1 + 1e-9, dx_mm)
        cut = y_cut_mm
        if cut is None:
            # 3 mm inside the flangeway from the diverging wing rail's gauge face, where
            # it is nearest the main gauge line (y = 0)
            cut = max(float(design.wing_gauge_y(float(x))[0]) for x in xs[::25]) + 3.0
        secs = []
        for x in xs:
            s = design.section(float(x), max_step=0.25).surface
            secs.append(s[s[:, 0] >= cut])
        _SECTIONS.clear()  # one design at a time
        _SECTIONS[key] = (xs, secs)
    return _SECTIONS[key]
