"""`compare`: a scan against a (target) design and its templates -> report folder.

Pipeline: read -> units -> register -> clean (crop to the design, gate outliers by the
point-to-mesh distance) -> vertical and normal deviations -> maps, volumes -> stations
-> grinding plan, reachability, tolerance verdict -> report files (report.py), written
through a staging folder so that a failure leaves nothing behind.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .._io import check_output_dir, staged_dir
from ..errors import CrossgaugeError
from .deviation import design_surface
from .grinding import build_maps, group_median, plan_passes, unreachable_zones, volumes
from .io import ScanFormatError, column_median, is_profile_set, read_profile_set, read_scan
from .register import apply_transform, register
from .stations import measure_station, station_profile

REPORT_SCHEMA = "crossgauge.compare/1"


class CoverageError(CrossgaugeError):
    """The scan does not cover what is to be measured, or is not this crossing."""


class TemplatesMismatchError(CrossgaugeError):
    """The templates manifest belongs to another crossing."""


class TemplatesIntegrityError(CrossgaugeError):
    """A template package's files do not match the SHA-256 its manifest.json holds."""


@dataclass(frozen=True)
class CompareOptions:
    """Tolerances and settings (mm unless stated). Defaults in brackets.

    void_tol_mm [0.5]: largest void under a template before the crossing is out of
        tolerance (exit 1). grind_tol_mm [0.3]: largest material above the edge allowed.
    reach_tol_mm [0.1]: missing material below this is ignored for reachability.
    grind_min_mm [0.05]: map cells closer than this to the design count as at design.
    depth_per_pass_mm [0.2]: grinding depth per pass for the plan; a station's passes
        bring it to within grind_min_mm of the design.
    max_deviation_mm [10.0]: points farther from the design (normal distance) are
        outliers. outlier_gate_mm [0.8]: points this far from the median dz of their
        6 x 3 mm neighbourhood are outliers. map_dx_mm, map_dy_mm [2, 1]: map cells. max_slope [1.0]: running
        surface limit for vertical measures. slab_mm, bin_mm: station profile
        slab half-thickness and lateral bins ([3.0], [1.0]). min_band_coverage [0.5]: fraction of a
        station's bands that must be measured for it to count as covered (else it is
        reported as not covered). units [None = detect]: "mm", "m", "in", "ft" or
        "auto" (= None; the evidence goes into the report).
    max_coordinate_step_mm [0.01]: coarsest coordinate resolution of a scan file
        accepted (float32 at 155 km resolves 16 mm: refused); 0.01 mm rounds by at most
        0.005 mm, a quarter of a good scanner's noise.
    init [None]: 4x4 scan-to-design transform (mm); landmarks [None]: (k, 6) pairs.
    min_inlier_fraction [0.5], max_rmse_mm [0.15], max_uncertainty_mm [0.03]:
        registration trust limits. plots [True]: PNG maps and plots and report.html.
    ignore_integrity [False]: use a template package whose files do not match the SHA-256
        in its manifest.json (edited or missing files); the report says so.
    """

    void_tol_mm: float = 0.5
    grind_tol_mm: float = 0.3
    reach_tol_mm: float = 0.1
    grind_min_mm: float = 0.05
    depth_per_pass_mm: float = 0.2
    max_deviation_mm: float = 10.0
    outlier_gate_mm: float = 0.8
    map_dx_mm: float = 2.0
    map_dy_mm: float = 1.0
    max_slope: float = 1.0
    slab_mm: float = 3.0
    bin_mm: float = 1.0
    min_band_coverage: float = 0.5
    units: str | None = None
    init: tuple | None = None
    landmarks: tuple | None = None
    min_inlier_fraction: float = 0.5
    max_rmse_mm: float = 0.15
    max_uncertainty_mm: float = 0.03
    max_coordinate_step_mm: float = 0.01
    plots: bool = True
    ignore_integrity: bool = False


def package_integrity(manifest_path: Path, manifest: dict) -> list[str]:
    """The problems of a template package against its manifest: one entry per file the
    manifest lists whose SHA-256 differs ("edited") or that is absent ("missing"), or a
    manifest without hashes. Empty: every listed file is as make-templates wrote it."""
    from .._io import sha256_file

    hashes = manifest.get("sha256")
    if not isinstance(hashes, dict) or not hashes:
        return [f"{manifest_path.name} lists no file hashes"]
    problems = []
    for name, digest in sorted(hashes.items()):
        f = manifest_path.parent / name
        if not f.is_file():
            problems.append(f"{name} missing")
        elif sha256_file(f) != digest:
            problems.append(f"{name} edited (SHA-256 differs from the manifest)")
    return problems


INTEGRITY_ADVICE = ("the templates may not be the ones made for this design; make them again with "
                    "make-templates, or add --ignore-integrity to go on")


def check_package(manifest_path: Path, manifest: dict, ignore_integrity: bool = False,
                  advice: str = INTEGRITY_ADVICE) -> list[str]:
    """package_integrity's problems; raises TemplatesIntegrityError on the first (with
    `advice`) unless ignore_integrity."""
    problems = package_integrity(manifest_path, manifest)
    if problems and not ignore_integrity:
        more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
        raise TemplatesIntegrityError(f"template package {manifest_path.parent}: {problems[0]}{more}: {advice}")
    return problems


def _stations_from(crossing, templates_manifest, ignore_integrity: bool = False):
    """([(id, x, bands)], templates note for the report) from a manifest (its parsed dict,
    its manifest.json or its package folder), or from the crossing's default device.

    A package on disk is checked against its manifest's SHA-256 of every file: an edited
    or incomplete package raises TemplatesIntegrityError unless ignore_integrity."""
    if templates_manifest is not None:
        if isinstance(templates_manifest, dict):
            p, man = Path("manifest.json"), templates_manifest
        else:
            p = Path(templates_manifest)
            if p.is_dir():
                p = p / "manifest.json"
            try:
                man = json.loads(p.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                man = None
        try:
            stations = [(e["id"], float(e["x_mm"]), [tuple(b) for b in e["bands_mm"]])
                        for e in man["templates"]]
        except (KeyError, TypeError, ValueError):
            raise CrossgaugeError(f"{p}: not a readable templates manifest.json: give the "
                                  "manifest of a make-templates folder") from None
        d = man.get("design", {})
        if d.get("hash") and d["hash"] != crossing.hash:
            raise TemplatesMismatchError(
                f"{p}: templates are for design {d.get('name')!r} ({d['hash']}), not "
                f"{crossing.name!r} ({crossing.hash}): make templates for this design")
        if isinstance(templates_manifest, dict):
            return stations, {"source": "manifest given as data",
                              "integrity": "not checked (no package folder)"}
        problems = check_package(p, man, ignore_integrity)
        note = (f"IGNORED (--ignore-integrity): {'; '.join(problems)}" if problems else
                f"verified: all {len(man['sha256'])} files match the manifest's SHA-256")
        return stations, {"source": p.name if p.name != "manifest.json"
                          else f"{p.parent.name}/{p.name}", "integrity": note}
    from ..templates import build_plates, load_device
    from ..templates.device import default_device_path

    dev = load_device(default_device_path(getattr(crossing, "n", None)))
    return ([(pl.id, float(pl.x), [tuple(b) for b in pl.edge.bands])
             for pl in build_plates(crossing, dev)],
            {"source": f"default device {dev.name}", "integrity": "not applicable (no package)"})


def _height_difference(crossing, maps) -> dict | None:
    """Wing rails minus nose top z (mm) along x, design and scan (paper Fig. 8a)."""
    if not hasattr(crossing, "wing_gauge_y"):
        return None
    xs, dd, dm = [], [], []
    for i, x in enumerate(maps.x):
        if x < crossing.x_tip + 5 or x > crossing.design.section_x[-1]:
            continue
        g_div, g_main = (float(v) for v in crossing.wing_gauge_y(x))
        w = float(crossing.nose_width(x))
        nose = (maps.y >= 0) & (maps.y <= w)
        wing = (maps.y >= g_main) | (maps.y <= g_div)
        zd, zm = maps.design_z[i], maps.design_z[i] + maps.dz[i]
        if not (np.isfinite(zm[nose]).any() and np.isfinite(zm[wing]).any()):
            continue
        xs.append(round(float(x), 1))
        dd.append(round(float(np.nanmax(zd[wing]) - np.nanmax(zd[nose])), 4))
        dm.append(round(float(np.nanmax(zm[wing]) - np.nanmax(zm[nose])), 4))
    return {"x_mm": xs, "design_mm": dd, "scan_mm": dm}


def _unit_candidates(cloud, opt) -> tuple[list, str | None]:
    """(units to consider, the reason when that settles it)."""
    from .io import UNIT_NAMES, plausible_units, unit_scale

    if opt.units not in (None, "auto"):
        unit_scale(opt.units)
        return [opt.units], f"given: {UNIT_NAMES[opt.units]}"
    if cloud.units_hint is not None:
        return [cloud.units_hint], (f"{UNIT_NAMES[cloud.units_hint]}: the file format stores "
                                    f"{cloud.units_hint}")
    cands, ext = plausible_units(cloud.points)
    if not cands:
        raise ScanFormatError(
            f"{Path(cloud.source).name}: its largest extent {ext:.4g} is no plausible scan of "
            "a crossing in mm, m, in or ft (0.15-20 m): give --units")
    if len(cands) == 1:
        return cands, (f"detected {UNIT_NAMES[cands[0]]}: the largest extent {ext:.4g} is "
                       f"{ext * _scale(cands[0]) / 1000:.2f} m if in {UNIT_NAMES[cands[0]]}, "
                       "no other unit gives a plausible scan size (0.15-20 m)")
    return cands, None


def _scale(u: str) -> float:
    from .io import UNIT_SCALES

    return UNIT_SCALES[u]


def _choose_units(cloud, cands, surf, say):
    """(unit, evidence, locate candidates in it): the unit in which the design's top view
    matches the scan best (locate.py)."""
    from .io import UNIT_NAMES, plausible_units
    from .locate import locate

    _, ext = plausible_units(cloud.points)
    c = column_median(cloud.points)
    found = {}
    for u in cands:
        say(f"trying the scan in {UNIT_NAMES[u]}")
        found[u] = locate((cloud.points - c) * _scale(u), surf)
    best = {u: max(f, key=lambda k: k.score, default=None) for u, f in found.items()}
    score = {u: (b.score, b.match) if b is not None else (0.0, 0.0) for u, b in best.items()}
    u = max(cands, key=lambda k: score[k][0])
    others = ", ".join(f"{UNIT_NAMES[k]} {score[k][0]:.0f} ({100 * score[k][1]:.0f} %)"
                       for k in cands if k != u)
    return u, (f"detected {UNIT_NAMES[u]}: the largest extent {ext:.4g} is "
               f"{ext * _scale(u) / 1000:.2f} m if in {UNIT_NAMES[u]}; the design's top view "
               f"matches best in {UNIT_NAMES[u]} (score {score[u][0]:.0f} rail-top cells of 4 mm, {100 * score[u][1]:.0f} % "
               f"on the running surface) against {others}"), found[u]


def _register_scan(path, cloud, surf, opt, say):
    """One scan read from path: choose its units, check its resolution, register it.
    Returns (design-frame points near the design (n, 3), their intensity or None, the
    scan's report entry, the Registration)."""
    cands, units_note = _unit_candidates(cloud, opt)
    # the resolution first (cheap): refused when too coarse in every plausible unit,
    # named in the likeliest
    if min(cloud.step * _scale(u) for u in cands) > opt.max_coordinate_step_mm:
        _too_coarse(path, cloud, cands[0], opt)
    found = None
    if units_note is None:
        unit, units_note, found = _choose_units(cloud, cands, surf, say)
    else:
        unit = cands[0]
    scale = _scale(unit)
    step_mm = cloud.step * scale
    if step_mm > opt.max_coordinate_step_mm:
        _too_coarse(path, cloud, unit, opt)
    pts_scan = cloud.points * scale
    say(f"registering {len(pts_scan)} points of {Path(path).name}")
    init = np.asarray(opt.init, dtype=float) if opt.init is not None else None
    lm = np.asarray(opt.landmarks, dtype=float) if opt.landmarks is not None else None
    if lm is not None:
        lm = np.hstack([lm[:, :3] * scale, lm[:, 3:]])
    # the units' trial located the crossing on the same recentred points (the median
    # commutes with the scaling): its candidates serve as the registration's starts
    reg = register(pts_scan, surf, init=init, landmarks=lm, candidates=found,
                   min_inlier_fraction=opt.min_inlier_fraction, max_rmse_mm=opt.max_rmse_mm,
                   max_uncertainty_mm=opt.max_uncertainty_mm)
    T = reg.transform
    # float64 all the way: the transform carries the recentring
    pts = apply_transform(T, pts_scan)
    crop = ((pts[:, 0] >= surf.gx[0]) & (pts[:, 0] <= surf.gx[-1])
            & (pts[:, 1] >= surf.gy[0]) & (pts[:, 1] <= surf.gy[-1])
            & (pts[:, 2] >= surf.floor_z - 15.0) & (pts[:, 2] <= surf.z_top + 20.0))
    entry = {"file": Path(path).name, "points": int(len(pts)), "units": units_note,
             "scale_to_mm": scale, "stored": cloud.stored,
             "resolution_mm": float(f"{step_mm:.3g}"),
             "intensity": cloud.intensity is not None,
             "points_near_design": int(crop.sum()),
             "registration": _registration_entry(reg)}
    inten = cloud.intensity[crop] if cloud.intensity is not None else None
    return pts[crop], inten, entry, reg


def _too_coarse(path, cloud, unit: str, opt):
    from .io import UNIT_NAMES

    step_mm = cloud.step * _scale(unit)
    big = float(np.max(np.abs(cloud.points))) * _scale(unit)
    raise ScanFormatError(
        f"{Path(path).name}: its {cloud.stored} coordinates resolve only {step_mm:.3g} mm at "
        f"{big / 1e6:.3g} km from the origin (in {UNIT_NAMES[unit]}; need "
        f"{opt.max_coordinate_step_mm} mm): export it as double precision (float64) or "
        "with a local origin subtracted")


def _registration_entry(reg) -> dict:
    return {"rmse_mm": round(reg.rmse_mm, 5), "inlier_fraction": round(reg.inlier_fraction, 5),
            "sigma_mm": round(reg.sigma_mm, 5), "uncertainty_mm": round(reg.uncertainty_mm, 5),
            "points_used": reg.points_used, "method": reg.method,
            "transform_scan_to_design_mm": [[round(float(v), 10) for v in r]
                                            for r in reg.transform]}


def compare(scan_path, crossing, out_dir, templates_manifest=None, options=None,
            force: bool = False, progress=None) -> dict:
    """Compare a scan (point cloud file or profile-set folder) with `crossing` (the target
    design) and write the report folder `out_dir`. Returns the report dict.

    scan_path: one path, or a list of point-cloud files of the same crossing (several
    scanner positions): each is registered on its own and their points are merged.
    Raises a CrossgaugeError subclass (nothing written) on bad input or an
    untrustworthy registration; `report["summary"]["within_tolerance"]` gives exit 0/1.
    """
    opt = options or CompareOptions()
    say = progress or (lambda m: None)
    check_output_dir(Path(out_dir), force)
    stations, templates_note = _stations_from(crossing, templates_manifest, opt.ignore_integrity)
    paths = list(scan_path) if isinstance(scan_path, (list, tuple)) else [scan_path]
    if not paths:
        raise ScanFormatError("no scan given: give a point-cloud file or a profile-set folder")
    if len(paths) == 1 and is_profile_set(paths[0]):
        return _compare_profiles(paths[0], crossing, out_dir, stations, templates_note, opt,
                                 force, say)
    clouds = []
    for path in paths:  # every file read (and a bad one refused) before the design surface is built
        if is_profile_set(path):
            raise ScanFormatError(f"{path}: a profile set is compared on its own: give it "
                                  "alone, or only point-cloud files together")
        say(f"reading {Path(path).name}")
        clouds.append(read_scan(path))
    surf = design_surface(crossing)
    parts, intens, entries, regs = [], [], [], []
    for path, cloud in zip(paths, clouds):
        p, inten, entry, reg = _register_scan(path, cloud, surf, opt, say)
        parts.append(p)
        intens.append(inten)
        entries.append(entry)
        regs.append(reg)
    pts = np.vstack(parts)
    inten = (np.concatenate(intens) if all(v is not None for v in intens) else None)
    del parts, clouds
    say("cleaning and deviations")
    dn = surf.signed_distance(pts)
    keep = np.abs(dn) <= opt.max_deviation_mm
    n_out = int((~keep).sum())
    pts, dn = pts[keep], dn[keep]
    inten = inten[keep] if inten is not None else None
    dz = surf.vertical(pts)
    # Local gate: wear is smooth over a few mm, spurious returns are not. A point more
    # than outlier_gate_mm from the median dz of its 6 x 3 mm neighbourhood is dropped.
    cx = ((pts[:, 0] - surf.gx[0]) / 6.0).astype(np.int64)
    cy = ((pts[:, 1] - surf.gy[0]) / 3.0).astype(np.int64)
    key = cx * (int((surf.gy[-1] - surf.gy[0]) / 3.0) + 2) + cy
    fin = np.isfinite(dz)
    # the points are cropped to the design's footprint: the keys are bounded, no unique
    key = np.clip(key, 0, None)
    cmed = group_median(key[fin], dz[fin], int(key.max()) + 1 if len(key) else 1)[key]
    good = ~fin | (np.abs(dz - cmed) <= opt.outlier_gate_mm)
    n_out += int((~good).sum())
    pts, dn, dz = pts[good], dn[good], dz[good]
    inten = inten[good] if inten is not None else None
    maps = build_maps(pts, dz, surf, dx=opt.map_dx_mm, dy=opt.map_dy_mm,
                      max_slope=opt.max_slope, grind_min_mm=opt.grind_min_mm)
    vol = volumes(maps)
    say("stations")
    st_out, profiles = [], []
    for sid, x, bands in stations:
        m, prof = _measure(pts, dz, sid, x, bands, crossing, opt)
        st_out.append(m)
        profiles.append(prof)
    if not any(s["covered"] for s in st_out):
        raise CoverageError(
            f"the scan covers none of the {len(st_out)} template stations (at x = "
            f"{min(s['x_mm'] for s in st_out):.0f} .. {max(s['x_mm'] for s in st_out):.0f} mm) "
            f"by {100 * opt.min_band_coverage:.0f} % of their bands: scan the crossing where "
            "the templates stand")
    zones = unreachable_zones(maps, opt.reach_tol_mm)
    within = _within_tolerance(st_out, opt)
    report = {
        "schema": REPORT_SCHEMA,
        "sign_convention": "negative: material missing (below the design); positive: "
                           "material above the design (to grind)",
        "measures": {
            "stations, maps, volumes": "vertical dz = z_scan - z_design(x, y) (exact sections)",
            "scan PLY scalar, cleaning, registration": "signed point-to-mesh distance "
                                                       "(Open3D RaycastingScene, float64 re-projection)"},
        "scan": {"file": " + ".join(e["file"] for e in entries),
                 "points": sum(e["points"] for e in entries),
                 "units": "; ".join(e["units"] for e in entries),
                 "scale_to_mm": entries[0]["scale_to_mm"], "cropped_points": int(len(pts)),
                 "outliers_removed": n_out, "intensity": inten is not None},
        "scans": entries,
        "design": {"name": crossing.name, "hash": crossing.hash,
                   "kind": getattr(crossing, "kind", "")},
        "templates": templates_note,
        # one scan: its registration; several: the worst of each figure (each scan's own
        # in "scans")
        "registration": (entries[0]["registration"] if len(entries) == 1 else {
            "rmse_mm": max(e["registration"]["rmse_mm"] for e in entries),
            "inlier_fraction": min(e["registration"]["inlier_fraction"] for e in entries),
            "sigma_mm": max(e["registration"]["sigma_mm"] for e in entries),
            "uncertainty_mm": max(e["registration"]["uncertainty_mm"] for e in entries),
            "points_used": sum(e["registration"]["points_used"] for e in entries),
            "method": f"{len(entries)} scans, each registered on its own"}),
        "options": {k: v for k, v in asdict(opt).items() if k not in ("init", "landmarks")},
        "stations": st_out,
        "coverage": _coverage(st_out, maps),
        "warnings": _design_mismatch(maps, crossing.name),
        "height_difference": _height_difference(crossing, maps),
        "summary": {
            "grind_volume_mm3": round(vol["grind_volume_mm3"], 2),
            "missing_volume_mm3": round(vol["missing_volume_mm3"], 2),
            "grind_max_mm": round(vol["grind_max_mm"], 4), "grind_max_at_mm": vol["grind_max_at_mm"],
            "missing_max_mm": round(vol["missing_max_mm"], 4),
            "missing_max_at_mm": vol["missing_max_at_mm"],
            "covered_area_mm2": round(vol["covered_area_mm2"], 1),
            "reachable_by_grinding": not zones,
            "unreachable_zones": zones,
            "grind_passes_max": max((s["grind_passes"] or 0 for s in st_out), default=0),
            "within_tolerance": bool(within),
            "exit_code": 0 if within else 1,
        },
    }
    say("writing the report")
    from .report import write_report

    with staged_dir(Path(out_dir), force) as stage:
        write_report(stage, report, pts, dn, dz, maps, profiles, opt, intensity=inten)
    return report


_NOT_MEASURED = ("void_area_mm2", "void_max_mm", "void_max_y_mm", "grind_area_mm2",
                 "grind_max_mm", "grind_max_y_mm", "rest_offset_mm")


def _measure(pts, dz, sid, x, bands, crossing, opt):
    """One template station: its report entry and its profile for the plots. A station
    whose bands the scan covers by less than min_band_coverage is `covered: false` with
    no void or grinding values (they are unknown there, not zero); `not_covered_y_mm`
    lists the band parts without points either way."""
    yb, zd, med = station_profile(pts, dz, x, crossing, slab_mm=opt.slab_mm, bin_mm=opt.bin_mm)
    m = measure_station(yb, zd, med, bands, opt.bin_mm, opt.grind_min_mm)
    covered = m["band_coverage"] >= opt.min_band_coverage
    if not covered:
        m.update({k: None for k in _NOT_MEASURED}, rest_points_y_mm=[])
        med = np.full_like(med, np.nan)  # the plot shows no partial profile as a measure
    passes = plan_passes(m["grind_max_mm"] or 0.0, opt.depth_per_pass_mm, opt.grind_min_mm)
    entry = {"id": sid, "x_mm": round(float(x), 3), **m, "covered": bool(covered),
             "not_covered_y_mm": _gaps(yb, med, bands, opt.bin_mm),
             "grind_passes": passes if covered else None}
    return entry, (sid, x, yb, zd, med, bands)


def _gaps(yb, med, bands, bin_mm: float) -> list:
    """[y0, y1] (mm) runs of band bins without a measure."""
    inb = np.zeros(len(yb), dtype=bool)
    for a, b in bands:
        inb |= (yb >= a) & (yb <= b)
    miss = np.concatenate([[0], (inb & ~np.isfinite(med)).astype(np.int8), [0]])
    d = np.diff(miss)
    return [[round(float(yb[i] - 0.5 * bin_mm), 1), round(float(yb[j - 1] + 0.5 * bin_mm), 1)]
            for i, j in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1))]


def _coverage(st_out, maps) -> dict:
    """What the scan measured: stations covered or not, the running-surface area."""
    return {"stations_covered": [s["id"] for s in st_out if s["covered"]],
            "stations_not_covered": [s["id"] for s in st_out if not s["covered"]],
            "map_cells_measured": int(np.isfinite(maps.dz).sum()),
            "map_cells_running_surface": int(maps.running.sum())}


#: mm and share: wear only takes material away, so a running surface standing more than
#: MISMATCH_ABOVE_MM above the design over more than MISMATCH_ABOVE_SHARE of what was
#: measured (2 % of a 1:15 crossing's scanned running surface is about 8000 mm^2, e.g.
#: 200 x 40 mm) is likely another design, or an unground weld build-up: a warning, not a
#: refusal. (An opt1 crossing compared with ref: 6.8 % above 1 mm; with opt1 itself and the
#: shipped worn scan with ref: none.)
MISMATCH_ABOVE_MM = 1.0
MISMATCH_ABOVE_SHARE = 0.02


def _design_mismatch(maps, design_name: str) -> list:
    """Warnings (strings) when the scan stands well above the design over much of its
    running surface (MISMATCH_ABOVE_MM, MISMATCH_ABOVE_SHARE)."""
    dz = maps.dz_smooth[maps.running & np.isfinite(maps.dz_smooth)]
    if not len(dz):
        return []
    share = float(np.mean(dz > MISMATCH_ABOVE_MM))
    if share <= MISMATCH_ABOVE_SHARE:
        return []
    return [f"{100 * share:.0f} % of the measured running surface stands more than "
            f"{MISMATCH_ABOVE_MM:g} mm above design {design_name!r}: wear does not add material; "
            "unless the crossing was built up by welding, check --design before grinding"]


def _within_tolerance(st_out, opt) -> bool:
    """Every covered station within both tolerances (uncovered ones are not judged:
    `coverage.stations_not_covered` names them)."""
    return all((s["void_max_mm"] or 0) <= opt.void_tol_mm and
               (s["grind_max_mm"] or 0) <= opt.grind_tol_mm for s in st_out if s.get("covered", True))


def _trapz(st_out, key) -> float:
    """Integral along x (mm^3) of a station area (mm^2), trapezoidal rule."""
    xs = np.array([s["x_mm"] for s in st_out], dtype=float)
    a = np.array([s[key] or 0.0 for s in st_out], dtype=float)
    if len(xs) < 2:
        return 0.0
    o = np.argsort(xs)
    xs, a = xs[o], a[o]
    return round(float(np.sum(0.5 * (a[1:] + a[:-1]) * np.diff(xs))), 2)


def _add_station(p, x, name, sec, crossing, tmpl, opt, st_out, profiles) -> None:
    """Measure one profile p (n, 2) (y, z) mm in the design frame at station x."""
    pts = np.column_stack([np.full(len(p), x), p])
    sid, bands = tmpl.get(round(float(x), 1), (name, [tuple(sec.y_range)]))
    m, prof = _measure(pts, p[:, 1] - sec.height(p[:, 0]), sid, x, bands, crossing, opt)
    st_out.append(m)
    profiles.append(prof)


def _compare_profiles(path, crossing, out_dir, stations, templates_note, opt, force,
                      say) -> dict:
    """A profile set: each profile is aligned in 2-D (y, z shift and tilt) to the design
    section at its station, trimmed, then measured like a scan station."""
    ps = read_profile_set(path)
    st_out, profiles = [], []
    worst_rmse, worst_frac = 0.0, 1.0
    tmpl = {round(x, 1): (sid, bands) for sid, x, bands in stations}
    frames = ps.frames or ("gauge",) * len(ps.x_mm)
    for x, prof, name, frame in zip(ps.x_mm, ps.profiles, ps.names, frames):
        sec = crossing.section(float(x), max_step=0.25)
        p = prof.copy()
        if frame == "design":  # already in the design frame (read-photos): no alignment
            _add_station(p, x, name, sec, crossing, tmpl, opt, st_out, profiles)
            continue
        # coarse: match the highest points, then 2-D point-to-curve ICP with trimming
        p[:, 1] += np.max(sec.surface[:, 1]) - np.max(p[:, 1])
        p[:, 0] += np.median(sec.surface[:, 0]) - np.median(p[:, 0])
        # Trimming shrinks from 20 mm to 0.3 mm, then Tukey biweights on the robust (MAD)
        # residual scale: worn or built-up zones (tenths of a mm off) get no weight and the
        # unworn steel decides, as in the 3-D registration.
        dmax, sigma = 20.0, None
        for it in range(80):
            z = sec.height(p[:, 0])
            r = p[:, 1] - z
            slope = (sec.height(p[:, 0] + 0.05) - sec.height(p[:, 0] - 0.05)) / 0.1
            fin = np.isfinite(r) & np.isfinite(slope) & (np.abs(slope) < 3)
            if sigma is None:
                w = (fin & (np.abs(r) < dmax)).astype(float)
            else:
                c = max(4.685 * sigma, 0.03)
                w = np.where(fin, (1.0 - np.clip(np.abs(np.nan_to_num(r)) / c, 0, 1) ** 2) ** 2, 0.0)
            ok = w > 0
            if ok.sum() < 10:
                raise CoverageError(f"profile {name}: does not match the design section at x = "
                                    f"{x:.0f} mm: check its station in stations.csv")
            # small motion (dy, dz, tilt a about the centroid): p' = p + (dy - a (z - zc),
            # dz + a (y - yc)); residual r' = r + dz + a (y - yc) - slope (dy - a (z - zc))
            yc, zc = p[ok, 0].mean(), p[ok, 1].mean()
            A = np.column_stack([-slope[ok], np.ones(ok.sum()),
                                 (p[ok, 0] - yc) + slope[ok] * (p[ok, 1] - zc)])
            sw = np.sqrt(w[ok])
            sol, *_ = np.linalg.lstsq(A * sw[:, None], -r[ok] * sw, rcond=None)
            ca, sa = np.cos(sol[2]), np.sin(sol[2])
            q = p - [yc, zc]
            p = np.column_stack([ca * q[:, 0] - sa * q[:, 1], sa * q[:, 0] + ca * q[:, 1]]) + [yc, zc]
            p += [sol[0], sol[1]]
            if sigma is None:
                dmax = max(dmax * 0.6, 0.3)
                if dmax == 0.3 and np.abs(sol).max() < 1e-6:
                    sigma = 0.05
            else:
                rr = r[ok & (np.abs(np.nan_to_num(r)) < max(4.685 * sigma, 0.03))]
                if len(rr) > 10:
                    sigma = max(1.4826 * float(np.median(np.abs(rr - np.median(rr)))), 0.005)
                if np.abs(sol).max() < 1e-7 and it > 30:
                    break
        r = p[:, 1] - sec.height(p[:, 0])
        inl = np.isfinite(r) & (np.abs(r) < 0.1)
        worst_frac = min(worst_frac, float(inl.mean()))
        worst_rmse = max(worst_rmse, float(np.sqrt(np.mean(r[inl] ** 2))) if inl.any() else 9.0)
        _add_station(p, x, name, sec, crossing, tmpl, opt, st_out, profiles)
    if not any(s["covered"] for s in st_out):
        raise CoverageError(
            f"the profiles cover none of their stations' template bands by "
            f"{100 * opt.min_band_coverage:.0f} %: measure the whole section, wing rail to "
            "wing rail, at each station")
    if worst_frac < opt.min_inlier_fraction:
        from .register import HELP, RegistrationError

        raise RegistrationError(f"profile registration not trustworthy (inlier fraction "
                                f"{worst_frac:.2f}): {HELP}")
    within = _within_tolerance(st_out, opt)
    vmax = max((s["void_max_mm"] or 0) for s in st_out)
    report = {
        "schema": REPORT_SCHEMA, "sign_convention": "negative: material missing; positive: above",
        "scan": {"file": Path(path).name, "profiles": len(ps.x_mm), "kind": "profile set"},
        "design": {"name": crossing.name, "hash": crossing.hash},
        "templates": templates_note,
        "registration": {"rmse_mm": round(worst_rmse, 5), "inlier_fraction": round(worst_frac, 5),
                         "method": "per-profile 2-D trimmed ICP (y, z, tilt)" if "gauge" in frames
                         else "none: profiles in the design frame (frame = design)"},
        "options": {k: v for k, v in asdict(opt).items() if k not in ("init", "landmarks")},
        "stations": st_out, "height_difference": None,
        # volumes between the stations: the station areas integrated along x by the
        # trapezoidal rule (a profile set measures sections only; stations ~200 mm apart)
        "volumes_from": "station areas, trapezoidal rule along x",
        "summary": {"grind_volume_mm3": _trapz(st_out, "grind_area_mm2"),
                    "missing_volume_mm3": _trapz(st_out, "void_area_mm2"),
                    "missing_max_mm": vmax, "reachable_by_grinding": vmax <= opt.reach_tol_mm,
                    "unreachable_zones": [
                        {"x_from_mm": s["x_mm"], "x_to_mm": s["x_mm"],
                         "missing_max_mm": s["void_max_mm"], "at_mm": [s["x_mm"], s["void_max_y_mm"]]}
                        for s in st_out if (s["void_max_mm"] or 0) > opt.reach_tol_mm],
                    "within_tolerance": bool(within),
                    "exit_code": 0 if within else 1},
    }
    from .report import write_report

    with staged_dir(Path(out_dir), force) as stage:
        write_report(stage, report, None, None, None, None, profiles, opt)
    return report
