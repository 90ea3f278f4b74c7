"""Crossing optimisation problem files: reading and validation.

A problem file (TOML, ``optimisation/opt1.toml``) names the starting design, the
reference design (the normalisation of the objective), the wheels and speeds, the
objective weights, the fatigue band, the forbidden areas, the side limits of the design
variables x1..x4 (``Design.with_variables``), the MAM options and the contact-table grid
used during the optimisation. Every field is checked; a bad one raises a one-line
:class:`CrossgaugeError` naming the field and the fix.
The file's ``method`` names the optimiser (crossgauge.optimise.methods.METHODS, default
DEFAULT_METHOD); its [mam] table holds MAMOptions (max_evals, seed, x_resolution and
feas_tol apply to every method).
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from crossgauge.errors import CrossgaugeError

__all__ = ["CrossingProblem", "TableGrid", "ProblemError", "load_problem", "constraint_names", "VAR_NAMES"]

VAR_NAMES = ("x1", "x2", "x3", "x4")
VAR_MEANING = {
    "x1": "nose.section_heights[2], section III at 20N (mm)",
    "x2": "nose.section_heights[4], section V at 70N (mm)",
    "x3": "nose.p3_lateral, control point P3 at section V (mm)",
    "x4": "wing_rail.raise_mm, wing rail raise d (mm)",
}


class ProblemError(CrossgaugeError):
    """A problem file is missing, unreadable or has a bad field."""


# --------------------------------------------------------------------------- grid
@dataclass(frozen=True)
class TableGrid:
    """Contact-table grid: fine x steps where the wheel transfers (the bands and areas
    A/C), coarse ones over the wing-rail bend and the full-width nose, a narrow y range
    (the wheelset stays within about +-0.5 mm without irr_2, +-2.1 mm with it)."""

    dx_fine_mm: float = 5.0
    dx_coarse_mm: float = 20.0
    x_fine_from_mm: float = -400.0
    x_fine_to_mm: float = 800.0
    y_min_mm: float = -3.0
    y_max_mm: float = 3.0
    dy_mm: float = 0.5

    def x_grid(self, x_extent) -> np.ndarray:
        x0, x1 = math.ceil(x_extent[0]), math.floor(x_extent[1])
        a = max(x0, self.x_fine_from_mm)
        b = min(x1, self.x_fine_to_mm)
        parts = [np.arange(x0, a, self.dx_coarse_mm), np.arange(a, b + 1e-9, self.dx_fine_mm),
                 np.arange(b, x1 + 1e-9, self.dx_coarse_mm), [float(x1)]]
        return np.unique(np.round(np.concatenate(parts), 9))

    def y_grid(self) -> np.ndarray:
        return np.round(np.arange(self.y_min_mm, self.y_max_mm + 1e-9, self.dy_mm), 9)

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


# --------------------------------------------------------------------------- problem
@dataclass(frozen=True)
class CrossingProblem:
    """A validated problem file. Paths are absolute. Lengths mm, speeds km/h."""

    name: str
    source: str
    start_design: str
    reference_design: str
    output: str
    wheels: tuple
    speeds_kmh: tuple
    weights: dict
    band: tuple
    band_margin_mm: float
    peak_margin: float | None
    objective_pressure: str  # "crossing" (both rail parts) or "nose"
    wing_max_ratio: float | None  # wing-rail max pressure <= this x the reference's
    area_a_to_mm: float
    area_c_from_mm: float
    danger_angle_deg: float
    min_force_n: float
    bounds: tuple  # ((lo, hi),) * 4
    min_slope: float
    max_slope: float
    grind_parent: str | None
    grind_dx_mm: float
    grind_dy_mm: float
    grind_tol_mm: float
    grind_nose_from_mm: float | None
    grind_cap: tuple
    grind_hold: dict
    method: str  # the optimiser, crossgauge.optimise.methods.METHODS
    mam: dict
    grid: TableGrid
    scenario: str | None
    plot_designs: tuple
    text_hash: str = ""

    @property
    def cases(self) -> list:
        return [(w, v) for w in self.wheels for v in self.speeds_kmh]

    def case_weight(self, wheel) -> float:
        return float(self.weights[wheel]) / len(self.speeds_kmh)


_TOP_KEYS = {"name", "method", "start_design", "reference_design", "output", "wheels", "speeds_kmh",
             "scenario", "weights", "objective", "wing", "band", "areas", "variables", "geometry", "grindability",
             "mam", "grid", "plots"}


def _err(src, msg):
    raise ProblemError(f"{src}: {msg}")


def _num(d, key, src, sect, default=None, lo=None, hi=None):
    if key not in d:
        if default is None:
            _err(src, f"[{sect}] {key} is missing: add it (a number)")
        return float(default)
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        _err(src, f"[{sect}] {key} = {v!r} must be a finite number")
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        _err(src, f"[{sect}] {key} = {v} must lie in [{lo}, {hi}]")
    return float(v)


def _keys(d, allowed, src, sect):
    if not isinstance(d, dict):
        _err(src, f"[{sect}] must be a table")
    extra = sorted(set(d) - set(allowed))
    if extra:
        _err(src, f"[{sect}] unknown key {extra[0]!r}: allowed are {sorted(allowed)}")


def _mam_type_ok(annotation: str, v) -> bool:
    """Whether a TOML value fits a MAMOptions field of this (string) annotation."""
    if isinstance(v, bool):
        return annotation == "bool"
    if isinstance(v, (int, float)):
        return "float" in annotation or (annotation.startswith("int") and isinstance(v, int))
    if isinstance(v, str):
        return annotation.startswith("str")
    if isinstance(v, list):
        inner = annotation.split("tuple[", 1)[1] if "tuple[" in annotation else ""
        return bool(inner) and all(_mam_type_ok(inner.split(",")[0], e) for e in v)
    return False


def load_problem(path) -> CrossingProblem:
    """Read and validate a problem file (module docstring); relative paths in it are taken
    from the file's folder."""
    p = Path(path)
    src = str(p)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise ProblemError(f"problem file {p} not found: give the path of a problem TOML") from None
    except OSError as e:
        raise ProblemError(f"problem file {p} cannot be read: {e.strerror}") from None
    try:
        d = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ProblemError(f"{src}: not valid TOML ({str(e).splitlines()[0]}): fix the syntax") from None
    _keys(d, _TOP_KEYS, src, "top level")
    base = p.resolve().parent

    def path_of(key, required=True, default=None):
        v = d.get(key, default)
        if v is None:
            if required:
                _err(src, f"{key} is missing: give the design file path (relative to the problem file)")
            return None
        if not isinstance(v, str) or not v:
            _err(src, f"{key} = {v!r} must be a file path string")
        return str((base / v).resolve())

    name = d.get("name", p.stem)
    if not isinstance(name, str) or not name.replace("-", "").replace("_", "").replace(".", "").isalnum():
        _err(src, f"name = {name!r} must be letters, digits, '-', '_' or '.'")
    start = path_of("start_design")
    ref = path_of("reference_design")
    output = path_of("output", default=f"{name}.json")
    for key, f in (("start_design", start), ("reference_design", ref)):
        if not Path(f).exists():
            _err(src, f"{key} {f} does not exist: run the problem it comes from first or fix the path")
    wheels = d.get("wheels")
    from crossgauge.profiles import wheel_profile
    if not isinstance(wheels, list) or not wheels or not all(isinstance(w, str) for w in wheels):
        _err(src, 'wheels must be a non-empty list of wheel names, e.g. ["S1002", "HIT-standin"]')
    if len(set(wheels)) != len(wheels):
        _err(src, "wheels lists a wheel twice: give each wheel once")
    for w in wheels:
        try:
            wheel_profile(w)
        except Exception:
            _err(src, f"wheel {w!r} is not known: use a name `simulate --wheel` accepts (S1002, HIT-standin)")
    speeds = d.get("speeds_kmh", [140.0])
    if isinstance(speeds, (int, float)) and not isinstance(speeds, bool):
        speeds = [speeds]
    if (not isinstance(speeds, list) or not speeds
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and 0 < v <= 400 for v in speeds)):
        _err(src, "speeds_kmh must be a list of speeds in (0, 400] km/h, e.g. [140.0]")
    weights = d.get("weights")
    _keys(weights, wheels, src, "weights")
    if set(weights) != set(wheels):
        miss = sorted(set(wheels) - set(weights))[0]
        _err(src, f"[weights] has no weight for wheel {miss!r}: give one weight per wheel")
    wts = {w: _num(weights, w, src, "weights", lo=0.0, hi=1.0) for w in wheels}
    if not sum(wts.values()) > 0:
        _err(src, "[weights] must not all be 0")
    band = d.get("band", {})
    _keys(band, {"from_mm", "to_mm", "margin_mm", "peak_margin"}, src, "band")
    b0, b1 = _num(band, "from_mm", src, "band"), _num(band, "to_mm", src, "band")
    bm = _num(band, "margin_mm", src, "band", default=0.0, lo=0.0)
    if not b0 + 2 * bm < b1:
        _err(src, f"[band] from_mm + 2 margin_mm must be below to_mm ({b0}, {b1}, {bm})")
    obj = d.get("objective", {})
    _keys(obj, {"pressure"}, src, "objective")
    obj_p = obj.get("pressure", "crossing")
    if obj_p not in ("crossing", "nose"):
        _err(src, f"[objective] pressure = {obj_p!r}: use 'nose' or 'crossing'")
    wing = d.get("wing", {})
    _keys(wing, {"max_pressure_ratio"}, src, "wing")
    areas = d.get("areas", {})
    _keys(areas, {"a_nose_to_mm", "c_wing_from_mm", "danger_angle_deg", "min_force_n"}, src, "areas")
    gsec = d.get("geometry", {})
    _keys(gsec, {"min_slope", "max_slope"}, src, "geometry")
    var = d.get("variables")
    _keys(var, VAR_NAMES, src, "variables")
    bounds = []
    for k in VAR_NAMES:
        v = var.get(k)
        if (not isinstance(v, list) or len(v) != 2
                or not all(isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t) for t in v)
                or not v[0] < v[1]):
            _err(src, f"[variables] {k} = {v!r} must be [low, high] with low < high ({VAR_MEANING[k]})")
        bounds.append((float(v[0]), float(v[1])))
    gr = d.get("grindability", {})
    _keys(gr, {"parent", "dx_mm", "dy_mm", "tol_mm", "nose_from_mm", "cap_at_parent", "hold_near_parent"},
          src, "grindability")
    hold = gr.get("hold_near_parent", {})
    _keys(hold, VAR_NAMES, src, "grindability.hold_near_parent")
    hold = {k: _num(hold, k, src, "grindability.hold_near_parent", lo=1e-6) for k in hold}
    cap = gr.get("cap_at_parent", [])
    if not isinstance(cap, list) or not all(c in ("x1", "x2", "x4") for c in cap):
        _err(src, f"[grindability] cap_at_parent = {cap!r} must list some of x1, x2, x4 (the heights a "
                  "grinder can only lower)")
    parent = None
    if "parent" in gr:
        if not isinstance(gr["parent"], str) or not gr["parent"]:
            _err(src, "[grindability] parent must be a design file path")
        parent = str((base / gr["parent"]).resolve())
        if not Path(parent).exists():
            _err(src, f"[grindability] parent {parent} does not exist: run its problem first")
    mam = d.get("mam", {})
    from crossgauge.optimise.mam import MAMOptions
    _keys(mam, set(MAMOptions.__dataclass_fields__), src, "mam")
    for k, v in mam.items():
        if not _mam_type_ok(str(MAMOptions.__dataclass_fields__[k].type), v):
            _err(src, f"[mam] {k} = {v!r} has the wrong type ({MAMOptions.__dataclass_fields__[k].type})")
    from crossgauge.optimise.methods import DEFAULT_METHOD, METHODS
    method = d.get("method", DEFAULT_METHOD)
    if not isinstance(method, str) or method.lower() not in METHODS:
        _err(src, f"method = {method!r}: use one of {', '.join(METHODS)}")
    # [mam] values out of range fail here, not after the first evaluation (also under
    # another method: `optimise --method mam` runs the file's [mam] table)
    from crossgauge.optimise.mam import check_options
    from crossgauge.optimise.methods import method_options

    try:
        check_options(method_options("mam", mam))
    except CrossgaugeError as e:
        _err(src, f"[mam] {e}")
    gd = d.get("grid", {})
    _keys(gd, set(TableGrid.__dataclass_fields__), src, "grid")
    grid = TableGrid(**{k: _num(gd, k, src, "grid", default=getattr(TableGrid, k), lo=-5000.0, hi=5000.0)
                        for k in TableGrid.__dataclass_fields__ if k in gd})
    if min(grid.dx_fine_mm, grid.dx_coarse_mm, grid.dy_mm) <= 0 or grid.y_min_mm >= grid.y_max_mm:
        _err(src, "[grid] steps must be > 0 and y_min_mm < y_max_mm")
    scen = d.get("scenario")
    if scen is not None:
        if not isinstance(scen, str):
            _err(src, "scenario must be a scenario TOML path")
        scen = str((base / scen).resolve())
    plots = d.get("plots", {})
    _keys(plots, {"designs"}, src, "plots")
    pd = plots.get("designs", [])
    if not isinstance(pd, list) or not all(isinstance(s, str) for s in pd):
        _err(src, "[plots] designs must be a list of design file paths")
    prob = CrossingProblem(
        name=name, source=str(p.resolve()), start_design=start, reference_design=ref, output=output,
        wheels=tuple(wheels), speeds_kmh=tuple(float(v) for v in speeds), weights=wts,
        band=(b0, b1), band_margin_mm=bm,
        peak_margin=(_num(band, "peak_margin", src, "band", lo=0.0, hi=0.5) if "peak_margin" in band else None),
        objective_pressure=obj_p,
        wing_max_ratio=(_num(wing, "max_pressure_ratio", src, "wing", lo=0.1, hi=10.0)
                        if "max_pressure_ratio" in wing else None),
        area_a_to_mm=_num(areas, "a_nose_to_mm", src, "areas", default=250.0, lo=0.0),
        area_c_from_mm=_num(areas, "c_wing_from_mm", src, "areas", default=650.0, lo=0.0),
        danger_angle_deg=_num(areas, "danger_angle_deg", src, "areas", default=60.0, lo=1.0, hi=89.0),
        min_force_n=_num(areas, "min_force_n", src, "areas", default=500.0, lo=0.0),
        bounds=tuple(bounds),
        min_slope=_num(gsec, "min_slope", src, "geometry", default=0.0, lo=0.0),
        max_slope=_num(gsec, "max_slope", src, "geometry", default=0.05, lo=1e-4),
        grind_parent=parent,
        grind_dx_mm=_num(gr, "dx_mm", src, "grindability", default=10.0, lo=0.5),
        grind_dy_mm=_num(gr, "dy_mm", src, "grindability", default=0.5, lo=0.05),
        grind_tol_mm=_num(gr, "tol_mm", src, "grindability", default=0.0, lo=0.0),
        grind_nose_from_mm=(_num(gr, "nose_from_mm", src, "grindability", lo=-5000.0, hi=5000.0)
                            if "nose_from_mm" in gr else None),
        grind_cap=tuple(cap),
        grind_hold=hold,
        method=method.lower(), mam=dict(sorted(mam.items())), grid=grid, scenario=scen,
        plot_designs=tuple(str((base / s).resolve()) for s in pd),
        text_hash=hashlib.sha256(raw).hexdigest()[:12],
    )
    from crossgauge.geometry import load_design
    if prob.grind_cap or prob.grind_hold:
        pv = load_design(parent).variables
        bl = list(prob.bounds)
        for c in prob.grind_cap:
            i = VAR_NAMES.index(c)
            lo, hi = bl[i]
            if not lo < pv[i]:
                _err(src, f"[grindability] cap_at_parent: the parent's {c} = {pv[i]} is at or below the side "
                          f"limit {lo}: nothing left to grind")
            bl[i] = (lo, min(hi, float(pv[i])))
        for c, r in prob.grind_hold.items():
            i = VAR_NAMES.index(c)
            lo, hi = bl[i]
            bl[i] = (max(lo, float(pv[i]) - r), min(hi, float(pv[i]) + r))
            if not bl[i][0] < bl[i][1]:
                _err(src, f"[grindability] hold_near_parent {c}: empty range around the parent's {pv[i]}")
        prob = replace(prob, bounds=tuple(bl))
    x0 = load_design(start).variables
    for i, (lo, hi) in enumerate(prob.bounds):
        if not lo <= x0[i] <= hi:
            _err(src, f"the start design's {VAR_NAMES[i]} = {x0[i]} lies outside [variables] {VAR_NAMES[i]} "
                      f"= [{lo}, {hi}]: widen the side limit or change start_design")
    return prob


def constraint_names(problem: CrossingProblem) -> list:
    names = []
    for w, v in problem.cases:
        tag = f"{w}@{v:g}"
        wing_c = "nose_is_max" if problem.wing_max_ratio is None else "wing_vs_ref"
        names += [f"{tag}:{c}" for c in ("band_lo", "band_hi", wing_c, "area_a", "area_c", "danger")]
        if problem.peak_margin is not None:
            names.append(f"{tag}:peak_outside")
    names += ["rise_II_III", "rise_III_IV", "rise_IV_V", "slope_II_III", "slope_III_IV"]
    if problem.grind_parent:
        names.append("grind")
    return names
