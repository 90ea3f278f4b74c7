"""Report files of `compare`, written into a staging folder (renamed into place at the end).

Sign convention everywhere: negative = material missing (below / inside the design),
positive = material above the design (to grind). Lengths mm, areas mm^2, volumes mm^3,
all in the design frame (x from TP along the main line, y lateral, z up, 0 at the
running surface).

``report.json`` (schema ``crossgauge.compare/1``; keys sorted, 2-space indent):

- ``schema``, ``sign_convention``, ``measures`` (which distance is used where).
- ``scan``: ``file`` (several: joined by " + "), ``points`` (read), ``units`` (how
  detected), ``scale_to_mm``, ``cropped_points`` (kept), ``outliers_removed``,
  ``intensity`` (the scans carry the laser's return intensity). Profile sets: ``profiles``, ``kind``.
- ``design``: ``name``, ``hash``, ``kind``.
- ``registration``: ``rmse_mm`` (inlier RMSE of the point-to-surface distance),
  ``inlier_fraction`` (points within 3 sigma, of those over the design's x range),
  ``sigma_mm`` (robust residual scale), ``uncertainty_mm`` (1-sigma displacement
  uncertainty of the fit at the worst corner of the footprint), ``points_used``,
  ``method`` (winning coarse start, "init" or "landmarks"),
  ``transform_scan_to_design_mm`` (4 x 4, row-major: design = T @ [scan_mm, 1]).
- ``options``: the CompareOptions used (tolerances, cells).
- ``stations`` (one per template, by x): ``id``, ``x_mm``, ``bands_mm`` (the template's
  measuring bands, [y0, y1] pairs), ``band_coverage`` (0..1), ``covered`` (band coverage
  at least ``min_band_coverage``; when false every void and grinding value is null: not
  measured, not zero), ``not_covered_y_mm`` (band parts without points), ``void_area_mm2`` (area
  between the template edge and a lower measured profile), ``void_max_mm`` (largest gap)
  and ``void_max_y_mm`` (where; null if none), ``grind_area_mm2``, ``grind_max_mm``,
  ``grind_max_y_mm`` (material above the edge), ``rest_offset_mm`` and
  ``rest_points_y_mm`` (where a template lowered onto the profile would rest),
  ``flangeways`` [{``design_width_mm``, ``width_mm``, ``design_depth_mm``, ``depth_mm``,
  ``y_mm``}], ``grind_passes`` (passes of ``depth_per_pass_mm`` that bring the station to
  within ``grind_min_mm`` of the design).
- ``scans``: per scan file its ``file``, ``points``, ``units`` (given or detected, with
  the evidence), ``scale_to_mm``, ``stored`` (coordinate storage), ``resolution_mm``,
  ``intensity``, ``points_near_design`` and ``registration``; several scans of one
  crossing are registered one by one and merged (``registration`` then holds the worst).
- ``coverage``: ``stations_covered``, ``stations_not_covered`` (no verdict there),
  ``map_cells_measured``, ``map_cells_running_surface``; the maps show running surface
  without points as "not covered" (grey).
- ``height_difference`` (the paper's Figure 8a): ``x_mm``, ``design_mm``, ``scan_mm``:
  highest wing rail minus highest nose z at each map column; null for profile sets.
- ``summary``: ``grind_volume_mm3``, ``missing_volume_mm3`` (null for profile sets),
  ``grind_max_mm`` / ``grind_max_at_mm`` [x, y], ``missing_max_mm`` /
  ``missing_max_at_mm``, ``covered_area_mm2``, ``reachable_by_grinding`` (no material
  missing by more than ``reach_tol_mm``: the target can be reached by grinding alone),
  ``unreachable_zones`` [{``x_from_mm``, ``x_to_mm``, ``missing_max_mm``, ``at_mm``}],
  ``grind_passes_max``, ``within_tolerance`` (every covered station's void <=
  ``void_tol_mm`` and material above <= ``grind_tol_mm``), ``exit_code`` (0 within tolerance, 1 outside).

Other files:

- ``stations.csv``: one row per station, columns `CSV_COLS`.
- ``scan_deviation.ply``: the cleaned points in the design frame (binary little endian,
  x y z double, mm) with float properties ``scalar_signed_distance_mm`` (point to design
  surface) and ``scalar_dz_mm`` (vertical), and ``scalar_intensity`` when the scans carry
  the laser's return intensity: CloudCompare and MeshLab show them as scalar fields.
- ``deviation_map.png``: the plan view (dz in mm on a colour scale that reaches the
  largest deviation, the template stations coloured by verdict, the zones to grind and
  to repair by welding outlined, the worst place marked, the running surface the scan
  did not cover in grey), ``grinding_map.png`` (depth to grind per cell), ``height_difference.png`` (Figure 8a), ``station_<id>.png``
  (profile against the template edge, with the tolerance limits), and ``report.html``:
  one self-contained page for a tablet on site (the PNGs embedded as data URIs): the
  verdict, what to do, the worst place, a verdict and action per template, the
  tolerances used, the plots, the measurement details. A profile set has no maps:
  ``station_plan.png`` shows its stations in plan instead.

The crew's reading (`station_verdicts`, `worst_place`, `terminal_line`): a station is
outside tolerance when its largest void exceeds ``void_tol_mm`` (material missing: weld
repair, then grind to the template: grinding only removes material) or its material
above the edge exceeds ``grind_tol_mm`` (grind ``grind_passes`` passes). A zone on the
plan is "to repair" where the smoothed map misses more than ``reach_tol_mm`` (what
grinding cannot reach) and somewhere more than ``void_tol_mm``; "to grind" where it stands
above by more than ``grind_min_mm`` and somewhere more than ``grind_tol_mm``.

Same inputs, same bytes: PNGs carry no date, JSON keys are sorted.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json

import numpy as np

from .._io import atomic_write_bytes, atomic_write_text
from .io import write_ply

CSV_COLS = ["id", "x_mm", "void_area_mm2", "void_max_mm", "void_max_y_mm", "grind_area_mm2",
            "grind_max_mm", "grind_max_y_mm", "grind_passes", "band_coverage"]


def _png(fig) -> bytes:
    """PNG bytes of a figure. Layouts use fixed margins: tight_layout measures every text
    artist and took a third of the plotting time."""
    buf = io.BytesIO()
    # no date metadata: same report, same bytes
    fig.savefig(buf, format="png", dpi=110, metadata={"Software": None})
    import matplotlib.pyplot as plt

    plt.close(fig)
    return buf.getvalue()


def _mm(v, digits: int = 2) -> str:
    """A length in plain words: '0.88 mm', or 'not measured'."""
    return "not measured" if v is None else f"{float(v):.{digits}f} mm"


def _at(xy) -> str:
    """A place in plain words: 'x = 444 mm, y = 14.6 mm' (design frame)."""
    return "-" if not xy else f"x = {float(xy[0]):.0f} mm, y = {float(xy[1]):.1f} mm"


def _yes(v) -> str:
    return "yes" if v else "no"


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "es" if word.endswith("s") else "s")


def station_verdicts(report: dict) -> list[dict]:
    """The crew's reading of each template station, in report order.

    Each: ``id``, ``x_mm``, ``verdict`` ("within tolerance", "OUTSIDE tolerance" or
    "not covered"), ``excess_mm`` (the larger of void - void_tol and material above -
    grind_tol: positive = over the limit by this much, negative = margin left; None if
    not covered), ``limited_by`` ("void" or "material above"), ``weld`` and ``passes``
    (the repair), ``action`` (plain words)."""
    o = report["options"]
    out = []
    for st in report["stations"]:
        void, above = st.get("void_max_mm"), st.get("grind_max_mm")
        e = {"id": st["id"], "x_mm": st["x_mm"], "weld": False, "passes": 0}
        if void is None or above is None or st.get("covered") is False:
            e.update(verdict="not covered", excess_mm=None, limited_by=None,
                     action="not measured: scan this station again")
            out.append(e)
            continue
        ev, eg = void - o["void_tol_mm"], above - o["grind_tol_mm"]
        e["excess_mm"] = round(max(ev, eg), 4)
        e["limited_by"] = "void" if ev >= eg else "material above"
        acts = []
        if ev > 0:
            e["weld"] = True
            acts.append(f"weld repair: build up {void:.2f} mm at y = {st['void_max_y_mm']:.0f} mm, "
                        "then grind to the template")
        if eg > 0:
            e["passes"] = int(st.get("grind_passes") or 0)
            acts.append(f"grind {_plural(e['passes'], 'pass')} of {o['depth_per_pass_mm']:.2f} mm "
                        f"at y = {st['grind_max_y_mm']:.0f} mm")
        e["verdict"] = "OUTSIDE tolerance" if acts else "within tolerance"
        e["action"] = "; ".join(acts) if acts else "none"
        out.append(e)
    return out


def _by_how_much(v: dict, report: dict) -> str:
    if v["excess_mm"] is None:
        return "-"
    o = report["options"]
    lim = o["void_tol_mm"] if v["limited_by"] == "void" else o["grind_tol_mm"]
    what = "void" if v["limited_by"] == "void" else "material-above"
    if v["excess_mm"] > 0:
        return f"{v['excess_mm']:.2f} mm over the {lim:.2f} mm {what} limit"
    return f"{-v['excess_mm']:.2f} mm inside the {lim:.2f} mm {what} limit"


def worst_place(report: dict) -> str:
    """Where the crossing is worst, in plain words: the largest deviation against its
    limit (material missing against the void limit, material above against the grinding
    limit), on the whole map for a scan, at the stations for a profile set, with the
    nearest template."""
    o, s = report["options"], report["summary"]
    cands = []
    if s.get("missing_max_at_mm") is not None or s.get("grind_max_at_mm") is not None:
        for key, lim, what in (("missing", o["void_tol_mm"], "material missing"),
                               ("grind", o["grind_tol_mm"], "material above the design")):
            if s.get(f"{key}_max_at_mm") is not None:
                cands.append((s[f"{key}_max_mm"] / lim, s[f"{key}_max_mm"], lim, what,
                              s[f"{key}_max_at_mm"]))
    else:
        for st in report["stations"]:
            for key, lim, what in (("void", o["void_tol_mm"], "void under the template"),
                                   ("grind", o["grind_tol_mm"], "material above the template")):
                v, y = st.get(f"{key}_max_mm"), st.get(f"{key}_max_y_mm")
                if v and y is not None:
                    cands.append((v / lim, v, lim, what, [st["x_mm"], y]))
    if not cands:
        return "no deviation measured"
    _, v, lim, what, at = max(cands, key=lambda c: c[0])
    near = min(report["stations"], key=lambda st: abs(st["x_mm"] - at[0]), default=None)
    where = f" near template {near['id']} (x = {near['x_mm']:.0f} mm)" if near else ""
    return f"{v:.2f} mm {what} at {_at(at)}{where}, limit {lim:.2f} mm"


def terminal_line(report: dict, out_dir) -> str:
    """One line for the terminal: the report.html to open (report.json without plots),
    the verdict, the worst place, the templates not covered."""
    vs = station_verdicts(report)
    bad = [v for v in vs if v["verdict"] == "OUTSIDE tolerance"]
    nc = [v for v in vs if v["verdict"] == "not covered"]
    reg = report["registration"]
    if report["summary"]["within_tolerance"]:
        verdict = f"within tolerance at all {len(vs) - len(nc)} measured templates"
    else:
        verdict = f"OUTSIDE tolerance at {len(bad)} of {len(vs)} templates"
    extra = f", {len(nc)} not covered" if nc else ""
    page = "report.html" if report["options"].get("plots", True) else "report.json"
    return (f"{out_dir}/{page}: {verdict}{extra}; worst place: {worst_place(report)}; "
            f"registration RMSE {reg['rmse_mm']:.3f} mm"
            + (f"; not covered: {', '.join(v['id'] for v in nc)} (scan again)" if nc else ""))


def _zone_masks(maps, opt):
    """(to repair, to grind) cell masks of the plan view: connected zones of the smoothed
    map beyond what grinding reaches (missing > reach_tol) or standing above the design
    (> grind_min), kept where they somewhere pass their tolerance."""
    from scipy.ndimage import label

    from scipy.ndimage import maximum

    sm = np.nan_to_num(maps.dz_smooth, nan=0.0)
    out = []
    for depth, floor, limit in ((-sm, opt.reach_tol_mm, opt.void_tol_mm),
                                (sm, opt.grind_min_mm, opt.grind_tol_mm)):
        lab, n = label(depth > floor)
        deepest = np.atleast_1d(maximum(depth, lab, index=np.arange(1, n + 1))) if n else []
        out.append(np.isin(lab, [k + 1 for k, d in enumerate(deepest) if d > limit]))
    return out


# darker than the design's background (0.85) so that the running surface the scan did
# not reach stands apart from the design's steep faces (never measured)
NOT_COVERED_GREY = 0.6


def _not_covered(ax, maps, arr, ext):
    """Shade the running-surface cells without a measure in `arr` (not covered by the
    scan: unknown, not at design)."""
    if maps.running is None:
        return
    gap = np.where(maps.running & ~np.isfinite(arr), NOT_COVERED_GREY, np.nan)
    ax.imshow(gap.T, origin="lower", aspect="auto", cmap="gray", vmin=0, vmax=1, extent=ext)


def _plan_view(plt, maps, report, opt, verdicts):
    """The crossing from above: dz on a colour scale reaching the largest deviation,
    template stations by verdict, zones to repair and to grind, the worst place."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig, ax = plt.subplots(figsize=(11, 3.8))
    ext = [maps.x[0], maps.x[-1], maps.y[0], maps.y[-1]]
    ax.imshow(np.where(np.isfinite(maps.design_z), 0.85, np.nan).T, origin="lower",
              aspect="auto", cmap="gray", vmin=0, vmax=1, extent=ext)
    _not_covered(ax, maps, maps.dz, ext)
    lim = float(np.nanmax(np.abs(maps.dz))) if np.isfinite(maps.dz).any() else 1.0
    lim = max(lim, 0.1)
    im = ax.imshow(maps.dz.T, origin="lower", aspect="auto", cmap="RdBu", vmin=-lim, vmax=lim,
                   extent=ext)
    cb = fig.colorbar(im, ax=ax, fraction=0.04, pad=0.01)
    cb.set_label(f"dz (mm), scale to the largest: {lim:.2f} mm")
    weld, grind = _zone_masks(maps, opt)
    for mask, colour in ((weld, "black"), (grind, "darkorange")):
        if mask.any():
            ax.contour(maps.x, maps.y, mask.T.astype(float), levels=[0.5], colors=colour,
                       linewidths=1.5)
            if colour == "black":
                ax.contourf(maps.x, maps.y, mask.T.astype(float), levels=[0.5, 1.5],
                            colors="none", hatches=["///"])
    colours = {"within tolerance": "green", "OUTSIDE tolerance": "red", "not covered": "gray"}
    for v in verdicts:
        ax.axvline(v["x_mm"], color=colours[v["verdict"]], lw=1.2, ls="--")
        ax.text(v["x_mm"], maps.y[-1], v["id"], color=colours[v["verdict"]], ha="center",
                va="bottom", fontsize=8, fontweight="bold")
    s = report["summary"]
    for key, marker in (("missing", "v"), ("grind", "^")):
        at = s.get(f"{key}_max_at_mm")
        if at is not None and s.get(f"{key}_max_mm", 0) > opt.grind_min_mm:
            ax.plot(at[0], at[1], marker, ms=10, mfc="yellow", mec="black")
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_xlabel("x from TP along the main line (mm)")
    ax.set_ylabel("y lateral (mm)")
    ax.legend(handles=[
        Patch(facecolor="none", edgecolor="black", hatch="///", label="weld repair (missing beyond grinding)"),
        Patch(facecolor="none", edgecolor="darkorange", label="grind (material above)"),
        Line2D([], [], color="green", ls="--", label="template within tolerance"),
        Line2D([], [], color="red", ls="--", label="template OUTSIDE tolerance"),
        Line2D([], [], color="gray", ls="--", label="template not covered"),
        Patch(color=str(NOT_COVERED_GREY), label="running surface not covered by the scan"),
        Line2D([], [], marker="v", ls="", mfc="yellow", mec="black", label="most missing"),
        Line2D([], [], marker="^", ls="", mfc="yellow", mec="black", label="most above"),
    ], fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=4, frameon=False)
    fig.subplots_adjust(left=0.07, right=0.93, bottom=0.25, top=0.93)
    return fig


def _station_plan(plt, report, verdicts):
    """Plan view of a profile set (no map between the stations): each template's measured
    bands at its x, coloured by verdict, with the largest void and material above marked
    where they are, sized by depth."""
    from matplotlib.lines import Line2D

    fig, ax = plt.subplots(figsize=(11, 3.8))
    colours = {"within tolerance": "green", "OUTSIDE tolerance": "red", "not covered": "gray"}
    top = max([st.get(k) or 0.0 for st in report["stations"] for k in ("void_max_mm", "grind_max_mm")]
              + [0.1])
    for st, v in zip(report["stations"], verdicts):
        c = colours[v["verdict"]]
        for a, b in st["bands_mm"]:
            ax.plot([st["x_mm"], st["x_mm"]], [a, b], color=c, lw=4, solid_capstyle="butt")
        ax.text(st["x_mm"], 1.01, st["id"], color=c, ha="center", va="bottom", fontsize=8,
                fontweight="bold", transform=ax.get_xaxis_transform())
        for key, marker in (("void", "v"), ("grind", "^")):
            val, y = st.get(f"{key}_max_mm"), st.get(f"{key}_max_y_mm")
            if val and y is not None and val > report["options"]["grind_min_mm"]:
                ax.plot(st["x_mm"], y, marker, ms=4 + 14 * val / top, mfc="yellow", mec="black")
    ax.set_xlabel("x from TP along the main line (mm)")
    ax.set_ylabel("y lateral (mm)")
    ax.legend(handles=[
        Line2D([], [], color="green", lw=4, label="measured band, template within tolerance"),
        Line2D([], [], color="red", lw=4, label="template OUTSIDE tolerance"),
        Line2D([], [], marker="v", ls="", mfc="yellow", mec="black", label=f"largest void (size: depth, largest {top:.2f} mm)"),
        Line2D([], [], marker="^", ls="", mfc="yellow", mec="black", label="largest material above"),
    ], fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.3, top=0.92)
    return fig


def write_report(stage, report, pts, dn, dz, maps, profiles, opt, intensity=None) -> None:
    atomic_write_text(stage / "report.json", json.dumps(report, indent=2, sort_keys=True) + "\n")
    verdicts = station_verdicts(report)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLS + ["verdict", "excess_mm", "action"])
    for s, v in zip(report["stations"], verdicts):
        w.writerow(["" if s.get(c) is None else s.get(c) for c in CSV_COLS]
                   + [v["verdict"], "" if v["excess_mm"] is None else v["excess_mm"], v["action"]])
    atomic_write_text(stage / "stations.csv", buf.getvalue())
    if pts is not None:
        scalars = {"scalar_signed_distance_mm": dn.astype(np.float32),
                   "scalar_dz_mm": np.nan_to_num(dz, nan=0.0).astype(np.float32)}
        if intensity is not None:  # the scanner's return intensity, as read
            scalars["scalar_intensity"] = intensity.astype(np.float32)
        atomic_write_bytes(stage / "scan_deviation.ply", write_ply(pts, scalars=scalars))
    if not opt.plots:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    images = []  # (file name, heading, png bytes)

    def add(name, heading, fig):
        data = _png(fig)
        atomic_write_bytes(stage / name, data)
        images.append((name, heading, data))

    if maps is not None:
        add("deviation_map.png", "Plan view: vertical deviation from the design (red: material "
            "missing, blue: material above), template stations and the zones to repair or grind",
            _plan_view(plt, maps, report, opt, verdicts))
        from matplotlib.patches import Patch

        fig, ax = plt.subplots(figsize=(11, 3.2))
        g = maps.grind
        ext = [maps.x[0], maps.x[-1], maps.y[0], maps.y[-1]]
        _not_covered(ax, maps, g, ext)
        top = max(float(np.nanmax(g)) if np.isfinite(g).any() else 0.0, 0.1)
        im = ax.imshow(g.T, origin="lower", aspect="auto", cmap="viridis", vmin=0, vmax=top,
                       extent=ext)
        if maps.running is not None and (maps.running & ~np.isfinite(g)).any():
            ax.legend(handles=[Patch(color=str(NOT_COVERED_GREY), label="not covered by the scan")],
                      loc="upper left", fontsize=7)
        fig.colorbar(im, ax=ax, fraction=0.04, pad=0.01).set_label(
            f"depth (mm), scale to the largest: {top:.2f} mm")
        ax.set_xlabel("x from TP along the main line (mm)")
        ax.set_ylabel("y lateral (mm)")
        fig.subplots_adjust(left=0.07, right=0.93, bottom=0.16, top=0.97)
        add("grinding_map.png", "Plan view: depth of material to grind down to the design", fig)
    else:
        add("station_plan.png", "Plan view: the template stations of the profile set, their "
            "measured bands by verdict, and where each has its largest void or material above",
            _station_plan(plt, report, verdicts))
    hd = report.get("height_difference")
    if hd and hd["x_mm"]:
        fig, ax = plt.subplots(figsize=(8, 3))
        ax.plot(hd["x_mm"], hd["design_mm"], label="design")
        ax.plot(hd["x_mm"], hd["scan_mm"], label="scan")
        ax.set_xlabel("x from TP (mm)")
        ax.set_ylabel("wing rail - nose (mm)")
        ax.legend()
        fig.subplots_adjust(left=0.1, right=0.98, bottom=0.17, top=0.95)
        add("height_difference.png", "Height of the wing rails above the nose along the "
            "crossing, design and scan (the paper's Figure 8a)", fig)
    vt, gt = opt.void_tol_mm, opt.grind_tol_mm
    for (sid, x, yb, zd, med, bands), v in zip(profiles, verdicts):
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 4.2), sharex=True)
        a1.plot(yb, zd, "k-", lw=1, label="design / template edge")
        a1.plot(yb, zd + med, "r.", ms=2, label="scan")
        for a, b in bands:
            a1.axvspan(a, b, color="0.9")
        a1.set_ylabel("z (mm)")
        a1.legend(fontsize=7)
        a2.plot(yb, med, "b.", ms=2)
        a2.axhline(0, color="k", lw=0.5)
        a2.axhline(-vt, color="r", lw=0.8, ls="--")
        a2.axhline(gt, color="darkorange", lw=0.8, ls="--")
        a2.set_ylabel("dz (mm)")
        a2.set_xlabel("y lateral (mm); grey: the template's measured bands")
        fig.subplots_adjust(left=0.1, right=0.98, bottom=0.12, top=0.97, hspace=0.12)
        add(f"station_{sid}.png", f"Template {sid} at x = {x:.0f} mm ({v['verdict']}): measured "
            f"profile against the template edge (top); deviation dz with the void limit "
            f"-{vt:.2f} mm (red) and the grinding limit +{gt:.2f} mm (orange) (bottom)", fig)
    atomic_write_text(stage / "report.html", _page(report, verdicts, images))


def _table(header, rows) -> str:
    e = html.escape
    return ("<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in header) + "</tr>"
            + "".join("<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in r) + "</tr>" for r in rows)
            + "</table>")


def _scan_details(report) -> list[list[str]]:
    """Rows of the measurement details for each scan file when several were merged, the
    scanner's intensity and what the scan covered."""
    rows = []
    scans = report.get("scans") or []
    if len(scans) > 1:
        for sc in scans:
            r = sc["registration"]
            rows.append([f"scan {sc['file']}", f"{sc['points']} points ({sc['units']}), "
                         f"resolution {sc['resolution_mm']} mm ({sc['stored']}); registration "
                         f"RMSE {r['rmse_mm']:.3f} mm, {100 * r['inlier_fraction']:.0f} % fit"])
    if report["scan"].get("intensity"):
        rows.append(["laser return intensity", "kept: scalar_intensity in scan_deviation.ply"])
    cov = report.get("coverage")
    if cov:
        n = len(cov["stations_covered"]) + len(cov["stations_not_covered"])
        nc = cov["stations_not_covered"]
        rows.append(["template stations covered by the scan",
                     f"{len(cov['stations_covered'])} of {n}"
                     + (f"; not covered: {', '.join(nc)} (scan again there)" if nc else "")])
        if cov["map_cells_running_surface"]:
            rows.append(["running surface measured",
                         f"{100 * cov['map_cells_measured'] / cov['map_cells_running_surface']:.0f} % "
                         f"({cov['map_cells_measured']} of {cov['map_cells_running_surface']} map "
                         "cells; grey on the plan view: not covered by the scan)"])
    for w in report.get("warnings", []):
        rows.append(["WARNING", w])
    return rows


def _page(report, verdicts, images) -> str:
    e = html.escape
    s, o, reg, sc = report["summary"], report["options"], report["registration"], report["scan"]
    ok = s["within_tolerance"]
    bad = [v for v in verdicts if v["verdict"] == "OUTSIDE tolerance"]
    nc = [v for v in verdicts if v["verdict"] == "not covered"]
    verdict = ("WITHIN TOLERANCE" if ok else
               f"OUTSIDE TOLERANCE at {len(bad)} of {len(verdicts)} templates")
    todo = []
    for z in s.get("unreachable_zones") or []:
        if z["missing_max_mm"] <= o["void_tol_mm"]:
            continue
        span = (f"from x = {z['x_from_mm']:.0f} to {z['x_to_mm']:.0f} mm: up to "
                f"{z['missing_max_mm']:.2f} mm of material missing (deepest at {_at(z['at_mm'])})")
        if ok:  # the templates pass: the map sees it between their stations
            todo.append(f"Watch {span}, more than the void limit but between the template "
                        "stations: check it at the next inspection.")
        else:
            todo.append(f"Weld repair {span}, beyond what grinding can reach; build up, then "
                        "grind to the templates.")
    for v in verdicts:
        if v["verdict"] != "within tolerance":
            todo.append(f"Template {v['id']} (x = {v['x_mm']:.0f} mm): {v['action']}.")
    if not todo:
        todo.append("Nothing: every measured template is within tolerance.")
    rows = []
    for st, v in zip(report["stations"], verdicts):
        rows.append([v["id"], f"{v['x_mm']:.0f}", v["verdict"], _mm(st.get("void_max_mm")),
                     _mm(st.get("grind_max_mm")), _by_how_much(v, report), v["action"]])
    tol = [["largest void under a template", f"{o['void_tol_mm']:.2f} mm"],
           ["largest material above a template edge", f"{o['grind_tol_mm']:.2f} mm"],
           ["missing material that grinding cannot reach (weld repair)",
            f"more than {o['reach_tol_mm']:.2f} mm"],
           ["deviation counted as at design (scanner resolution)", f"{o['grind_min_mm']:.2f} mm"],
           ["grinding depth per pass", f"{o['depth_per_pass_mm']:.2f} mm"]]
    tpl = report.get("templates") or {}
    details = [["scan file", sc["file"]],
               ["points read", str(sc.get("points", sc.get("profiles", "-")))],
               ["units", str(sc.get("units", "mm"))],
               ["design", f"{report['design']['name']} ({report['design']['hash']})"],
               ["templates", str(tpl.get("source", "-"))],
               ["template package integrity", str(tpl.get("integrity", "-"))],
               ["registration", f"RMSE {reg['rmse_mm']:.3f} mm, {100 * reg['inlier_fraction']:.0f} % "
                                f"of points fit the design ({reg.get('method', '')})"],
               *_scan_details(report),
               ["material to grind (volume)", f"{s['grind_volume_mm3'] / 1e3:.1f} cm³"],
               ["material missing (volume)", f"{s['missing_volume_mm3'] / 1e3:.1f} cm³"],
               ["target reachable by grinding alone", _yes(s["reachable_by_grinding"])]]
    imgs = "".join(f'<h2>{e(h)}</h2><img alt="{e(n)}" src="data:image/png;base64,'
                   f'{base64.b64encode(d).decode()}">' for n, h, d in images)
    cls = "ok" if ok else "bad"
    return f"""<!doctype html><html><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>crossgauge compare: {e(report['design']['name'])}, {e(sc['file'])}</title>
<style>body{{font-family:sans-serif;margin:1em auto;max-width:1250px;padding:0 1em;overflow-wrap:break-word}}
td,th{{border:1px solid #ccc;padding:2px 6px;text-align:left;vertical-align:top}}
table{{border-collapse:collapse;font-size:90%;width:100%}}img{{max-width:100%;height:auto;display:block}}
.v{{font-size:150%;font-weight:bold;padding:.3em .5em}}.ok{{background:#d8f0d8}}.bad{{background:#f6d0d0}}
h2{{font-size:110%;margin-top:1.4em}}</style></head><body>
<h1>Crossing {e(report['design']['name'])}: scan {e(sc['file'])} against the design</h1>
<p class="v {cls}">{e(verdict)}{e(f', {len(nc)} not covered') if nc else ''}</p>
<h2>What to do</h2><ul>{''.join(f'<li>{e(t)}</li>' for t in todo)}</ul>
<h2>Worst place</h2><p>{e(worst_place(report))}.</p>
<h2>Verdict and action at each template station</h2>
{_table(["template", "x from TP (mm)", "verdict", "largest void", "material above the edge",
         "by how much", "action"], rows)}
<h2>Tolerances used</h2>{_table(["limit", "value"], tol)}
<p>Sign: negative dz = material missing (below the design), positive = material above the design
(to grind). Lengths in mm, design frame: x from TP along the main line, y lateral, z up.</p>
{imgs}
<h2>Measurement details</h2>{_table(["item", "value"], details)}
</body></html>
"""
