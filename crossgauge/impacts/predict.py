"""`predict`: the fatigue area of a measured crossing from a population of wheel passages.

From compare's result (a compare folder, or a scan that is compared here first) the
measured crossing is built as a slice set (crossgauge.impacts.measured); the design is
built the same way (its own sections as a slice set) so that the two differ by the
measured deviation only; given a grinding plan, so is the crossing after grinding. The
same seeded population of wheels (crossgauge.impacts.population) runs over each, and
each gets its impact histogram, fatigue area (the shortest range holding `share` of the
impacts), mode, and the location of its highest simulated nose pressure. Where a
recording report of the same crossing is given (`crossgauge impacts`' report.json),
its histograms are put beside the predicted ones.

Files (lengths mm from TP, + towards the nose):

- ``report.json`` (schema ``crossgauge.predict/1``, keys sorted): ``design``,
  ``source`` (what was measured: compare folder or scan, registration, measured x
  range), ``measured_crossing`` (how it was built), ``population``, ``scenario``,
  ``impact_definition``, ``crossings``: ``design``, ``measured`` and (with a plan)
  ``after_grinding``, each with ``label``, ``summary`` (crossgauge.impacts.fatigue.summary
  of the impact locations, `impact_locations`, on bins common to all),
  ``max_nose_pressure`` (the highest over the passages: MPa, contact x, wheel, whether it
  lies in the fatigue area), ``reference_wheel`` (the crossing's `simulate` case, a new
  S1002 at the scenario's speed, centred: its impact and maximum nose pressure, whether that
  lies in the fatigue area), ``share_in_design_fatigue_area``, ``landed_on_nose``; ``grinding_plan`` (passes per
  station); ``wheel_profiles`` (with a fleet of measured wheels: each profile's file, name, S
  range and flange Sd/Sh/qR); ``moves`` (how the fatigue area moves, in words and numbers: measured to
  design, i.e. restored to the design, and measured to after grinding); ``recordings``
  (a recording report's summaries and the share of its impacts in the measured
  crossing's predicted area).
- ``passages.csv``: one row per crossing and wheel, columns `CSV_COLS`.
- ``report.html`` and ``histograms.png``: the histograms together (percentage of wheels
  against location, fatigue areas shaded, modes marked).

Same inputs, same bytes: JSON floats at 12 significant digits, PNGs without a date.
"""

from __future__ import annotations

import csv
import io
import tempfile
from pathlib import Path

import numpy as np

from crossgauge.errors import CrossgaugeError

from . import fatigue
from .population import Population, run_population

__all__ = ["predict", "SCHEMA", "CSV_COLS", "read_recording_report"]

SCHEMA = "crossgauge.predict/1"
RECORDING_SCHEMA = "crossgauge.impacts/"
CSV_COLS = ["crossing", "index", "wheel", "wear", "speed_kmh", "lateral_offset_mm", "lateral_mm",
            "nose_landing_x_mm", "impact_x_mm", "impact_nose_contact_x_mm", "peak_accel_m_s2",
            "max_nose_pressure_mpa", "max_nose_pressure_x_mm"]


def read_recording_report(path) -> dict:
    """A `crossgauge impacts` report.json (or its folder), checked for its schema."""
    from .._json import read_report

    fix = "give the report.json `crossgauge impacts` wrote (--recording)"
    rep = read_report(path, RECORDING_SCHEMA, fix)
    if not isinstance(rep.get("recordings"), list):
        raise CrossgaugeError(f"--recording {path}: no recordings in this report: {fix}")
    return rep


def _source_deviation(source, design, say, compare_options=None):
    """(Deviation, compare report, source entry) of a compare folder or a scan file."""
    from .measured import deviation_from_compare

    src = Path(source)
    if src.is_dir() and (src / "report.json").is_file():
        dev, rep = deviation_from_compare(src, design)
        kind = "compare folder"
    else:
        from crossgauge.scan import CompareOptions, compare
        from crossgauge.scan.io import is_profile_set

        if is_profile_set(src):
            raise CrossgaugeError(f"{src}: a profile set's compare keeps no registered surface to "
                                  "build a crossing from: scan the crossing (point cloud)")
        say(f"comparing {src.name} with the design")
        opt = compare_options or CompareOptions(plots=False)
        with tempfile.TemporaryDirectory(prefix="cg-predict-") as tmp:
            compare(src, design, Path(tmp) / "compare", options=opt, progress=say)
            dev, rep = deviation_from_compare(Path(tmp) / "compare", design)
        kind = "scan (compared here)"
    reg = rep.get("registration", {})
    entry = {"kind": kind, "path": src.name, "scan": rep.get("scan", {}).get("file"),
             "registration_rmse_mm": reg.get("rmse_mm"),
             "within_tolerance": rep.get("summary", {}).get("within_tolerance"),
             "measured_x_range_mm": (list(dev.measured_x_range_mm) if dev.measured_x_range_mm else None)}
    return dev, rep, entry


def _plan_entry(plan: dict) -> dict:
    st = [{"id": s.get("id"), "x_mm": s["x_mm"], "grind_passes": s["grind_passes"]}
          for s in plan.get("stations", []) if s.get("grind_passes") is not None]
    return {"depth_per_pass_mm": float(plan.get("options", {}).get("depth_per_pass_mm", 0.2)),
            "passes_max": max((s["grind_passes"] for s in st), default=0), "stations": st}


def impact_locations(passages) -> np.ndarray:
    """mm from TP, where each passage's impact loads the nose: the nose contact point at
    the impact (the axle where the wheel was not on the nose then). The contact point,
    not the axle ESAH-M times (3-4 mm behind it), because the fatigue area is a place on
    the nose surface and crossgauge.damage locates pressures at the contact point too."""
    return np.array([p.impact_x_mm if p.impact_nose_contact_x_mm is None else p.impact_nose_contact_x_mm
                     for p in passages], dtype=float)


def _max_pressure(passages, area) -> dict:
    k = int(np.argmax([p.max_nose_pressure_mpa for p in passages]))
    p = passages[k]
    x = p.max_nose_pressure_x_mm
    return {"mpa": p.max_nose_pressure_mpa, "x_mm": x, "wheel": p.wheel, "index": p.index,
            "in_fatigue_area": bool(area[0] <= x <= area[1])}


def _reference_passage(crossing, scenario) -> object:
    """The crossing's `simulate` case: a new S1002 at the scenario's speed, centred, on
    the ideal track."""
    from crossgauge.dynamics.scenario import Scenario, load_scenario

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    v = round(sc.speed * 3.6, 6)
    ref = Population(n_wheels=1, wear_levels=(0.0,), wear_weights=None, speed_kmh=v, speed_sd_kmh=0.0,
                     speed_range_kmh=(v, v), lateral_sd_mm=0.0, lateral_max_mm=0.0, track="none")
    return run_population(crossing, ref, scenario=sc, signals=False)[0]


def _move_text(what: str, a: dict, b: dict) -> str:
    (a0, a1), (b0, b1) = a["fatigue_area_mm"], b["fatigue_area_mm"]
    if (a0, a1) == (b0, b1):
        return f"{what} leaves the predicted fatigue area at {a0:.0f}-{a1:.0f} mm from TP"
    dc = 0.5 * (b0 + b1 - a0 - a1)  # the area's centre: the mode is one 25 mm bin coarse
    way = "towards the nose tip" if dc < 0 else "away from the nose tip"
    return (f"{what} would move the predicted fatigue area from {a0:.0f}-{a1:.0f} mm to "
            f"{b0:.0f}-{b1:.0f} mm from TP (its centre {abs(dc):.0f} mm {way}; mode "
            f"{a['mode_mm']:.0f} -> {b['mode_mm']:.0f} mm)")


def _move(what, a, b) -> dict:
    return {"text": _move_text(what, a, b), "from_mm": a["fatigue_area_mm"], "to_mm": b["fatigue_area_mm"],
            "mode_shift_mm": round(b["mode_mm"] - a["mode_mm"], 1),
            "centre_shift_mm": round(0.5 * (sum(b["fatigue_area_mm"]) - sum(a["fatigue_area_mm"])), 1)}


def predict(source, design, out_dir=None, plan=None, recording=None, population=None,
            scenario=None, workers=1, scheduler=None, share: float = fatigue.DEFAULT_SHARE,
            bin_mm: float = fatigue.DEFAULT_BIN_MM, force: bool = False, progress=None,
            bar=None, deviation=None) -> dict:
    """Predict the fatigue area of a measured crossing (module docstring); returns the
    report dict and, with out_dir, writes the report folder.

    source : a compare output folder or a scan file (compared here, plots off); ignored
        when `deviation` (a measured.Deviation) is given.
    design : the crossing (geometry.load_crossing of a design JSON) it was compared with.
    plan : None, or a compare report dict / folder / report.json whose stations'
        grind_passes are the grinding plan.  recording : None or an impacts report.json.
    population : a Population (default: 200 wheels, seed 0).  progress : callable(msg).
    bar : optional callable(label) -> callable(done, total) for the passages.
    """
    from .measured import check_same_design, ground, measured_crossing, read_compare_report

    say = progress or (lambda m: None)
    pop = population or Population()
    if not hasattr(design, "wing_gauge_y"):
        raise CrossgaugeError("predict needs the parametric design the crossing was compared with "
                              "(a design .json), not a slice set")
    plan_rep = None
    if plan is not None:
        plan_rep = plan if isinstance(plan, dict) else read_compare_report(plan)
        check_same_design(plan_rep, design, "--grinding-plan")
    rec_rep = read_recording_report(recording) if recording is not None else None
    if out_dir is not None:
        from crossgauge._io import check_output_dir

        check_output_dir(Path(out_dir), force)
    if deviation is None:
        dev, _, src_entry = _source_deviation(source, design, say)
    else:
        dev = deviation
        src_entry = {"kind": "deviation given", "path": dev.label,
                     "measured_x_range_mm": list(dev.measured_x_range_mm) if dev.measured_x_range_mm else None}
    say("building the design and the measured crossing as slice sets")
    crossings = {"design": (f"design {design.name}", measured_crossing(design, None, f"{design.name}-slices"))}
    crossings["measured"] = (dev.label, measured_crossing(design, dev, f"{design.name}-measured"))
    if plan_rep is not None:
        g = ground(dev, plan_rep)
        unchanged = np.array_equal(g.dz_mm, dev.dz_mm, equal_nan=True)  # a plan without passes
        crossings["after_grinding"] = (g.label, crossings["measured"][1] if unchanged
                                       else measured_crossing(design, g, f"{design.name}-ground"))
    runs = {}
    for key, (label, crossing) in crossings.items():
        same = next((k for k in runs if crossings[k][1].hash == crossing.hash), None)
        if same is not None:  # a plan that grinds nothing: the same crossing, the same passages
            runs[key] = runs[same]
            continue
        say(f"{pop.n_wheels} wheel passages over the {key.replace('_', ' ')} crossing")
        runs[key] = run_population(crossing, pop, scenario=scenario, workers=workers, scheduler=scheduler,
                                   progress=bar(key) if bar else None, signals=False)
    located = {k: impact_locations(ps) for k, ps in runs.items()}
    every = np.concatenate(list(located.values()))
    hist_range = (float(every.min()), float(every.max()))
    design_area = fatigue.fatigue_area(located["design"], share)
    out_cross = {}
    for key, (label, crossing) in crossings.items():
        s = fatigue.summary(located[key], share, bin_mm, hist_range)
        ref = _reference_passage(crossing, scenario)
        lo, hi = s["fatigue_area_mm"]
        out_cross[key] = {"label": label, "crossing_hash": crossing.hash, "summary": s,
                          "max_nose_pressure": _max_pressure(runs[key], s["fatigue_area_mm"]),
                          "reference_wheel": {
                              "wheel": ref.wheel, "speed_kmh": ref.speed_kmh,
                              "max_nose_pressure_mpa": ref.max_nose_pressure_mpa,
                              "max_nose_pressure_x_mm": ref.max_nose_pressure_x_mm,
                              "impact_x_mm": float(impact_locations([ref])[0]),
                              "in_fatigue_area": bool(lo <= ref.max_nose_pressure_x_mm <= hi)},
                          "share_in_design_fatigue_area": round(fatigue.share_within(located[key], *design_area), 4),
                          "landed_on_nose": int(sum(p.nose_landing_x_mm is not None for p in runs[key]))}
    moves = {"restored_to_design": _move("Restoring the crossing to its design (weld repair where material "
                                         "is missing, then grinding to the templates)",
                                         out_cross["measured"]["summary"], out_cross["design"]["summary"])}
    if plan_rep is not None:
        pe = _plan_entry(plan_rep)
        what = (f"The grinding plan (up to {pe['passes_max']} passes of {pe['depth_per_pass_mm']:g} mm)"
                if pe["passes_max"] else "The grinding plan (no passes: nothing stands above the design)")
        moves["after_grinding"] = _move(what, out_cross["measured"]["summary"],
                                        out_cross["after_grinding"]["summary"])
    from crossgauge.dynamics.scenario import Scenario, load_scenario

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    report = {
        "schema": SCHEMA,
        "units": "lengths mm from TP (+ towards the nose), speeds km/h, accelerations m/s^2, pressures MPa",
        "design": {"name": design.name, "hash": design.hash},
        "source": src_entry,
        "measured_crossing": _measured_entry(dev),
        "population": pop.to_dict(),
        "scenario": {"name": sc.name, "file": Path(sc.source).name if sc.source else None},
        "impact_definition": "the nose contact point at the largest |vertical acceleration| of the "
                             "crossing body from the wheel's landing on the nose (first nose force "
                             "> 500 N): crossgauge.impacts.population and predict.impact_locations",
        "share": share, "bin_mm": bin_mm,
        "crossings": out_cross,
        "moves": moves,
    }
    if pop.wheel_profiles:
        report["wheel_profiles"] = [_wheel_profile_entry(w) for w in pop.wheel_profiles]
    if plan_rep is not None:
        report["grinding_plan"] = _plan_entry(plan_rep)
    if rec_rep is not None:
        area = out_cross["measured"]["summary"]["fatigue_area_mm"]
        located_rec = _recorded_locations(recording)
        report["recordings"] = [_recording_entry(r, area, located_rec) for r in rec_rep["recordings"]]
    if out_dir is not None:
        _write(Path(out_dir), report, runs, force)
    return report


def _wheel_profile_entry(entry: str) -> dict:
    """A fleet wheel's record: its file, the profile's name (file name and point digest:
    crossgauge.impacts.population.measured_wheel), S range and flange dimensions (mm)."""
    from crossgauge.profiles.wheels import flange_parameters

    from .population import measured_wheel

    w = measured_wheel(entry)
    fp = flange_parameters(w)
    return {"entry": Path(entry).name, "profile": w.name, "s_range_mm": [round(v, 3) for v in w.y_range],
            "flange_mm": {k: round(v, 3) for k, v in fp.items()}}


def _measured_entry(dev) -> dict:
    from .measured import FILL_MM, SIGMA_X_MM, SIGMA_Y_MM, TAPER_MM

    return {"z": "design section + compare's vertical deviation dz (crossgauge.impacts.measured)",
            "slice_spacing_mm": 2.0, "smoothing_sigma_mm": [SIGMA_X_MM, SIGMA_Y_MM], "fill_mm": FILL_MM,
            "outside_measured": f"design (no scan data there), reached over {TAPER_MM:g} mm",
            "measured_x_range_mm": list(dev.measured_x_range_mm) if dev.measured_x_range_mm else None}


def _recorded_locations(recording) -> dict:
    """{recording file: impact locations (mm)} from the wheels.csv beside an impacts
    report.json ({} when there is none)."""
    p = Path(recording)
    f = (p if p.is_dir() else p.parent) / "wheels.csv"
    out: dict = {}
    if not f.is_file():
        return out
    with f.open(newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            try:
                out.setdefault(row["recording"], []).append(float(row["x_mm"]))
            except (KeyError, ValueError):
                continue  # a wheel without a located impact (empty x_mm)
    return {k: np.asarray(v) for k, v in out.items()}


def _recording_entry(r: dict, area, located: dict) -> dict:
    s = r.get("summary")
    out = {"file": r.get("file"), "wheels": r.get("wheels"), "located": r.get("located"), "summary": s}
    x = located.get(r.get("file"))
    if s and x is not None and x.size:
        out["share_in_predicted_area"] = round(fatigue.share_within(x, *area), 4)
        out["share_from"] = "wheels.csv"
    elif s:
        out["share_from"] = "histogram (no wheels.csv beside the report)"
        # the recording's histogram against the predicted area: the share of its impacts
        # in bins wholly inside it (bins cut by the area's ends counted in proportion)
        e = np.asarray(s["histogram"]["edges_mm"], float)
        c = np.asarray(s["histogram"]["counts"], float)
        inside = np.clip(np.minimum(e[1:], area[1]) - np.maximum(e[:-1], area[0]), 0, None) / np.diff(e)
        out["share_in_predicted_area"] = round(float((c * inside).sum() / max(c.sum(), 1.0)), 4)
    return out


def _csv(runs) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLS)
    for key, ps in runs.items():
        for p in ps:
            d = p.to_dict()
            w.writerow([key] + ["" if d[c] is None else d[c] for c in CSV_COLS[1:]])
    return buf.getvalue()


def _histograms_png(report) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from crossgauge.scan.report import _png

    series = [(c["label"], c["summary"]) for c in report["crossings"].values()]
    series += [(f"recorded: {r['file']}", r["summary"]) for r in report.get("recordings", []) if r["summary"]]
    fig, ax = plt.subplots(figsize=(8.0, 3.8))
    fig.subplots_adjust(left=0.09, right=0.98, bottom=0.14, top=0.9)
    colours = ["#1f77b4", "#d62728", "#2ca02c", "#7f7f7f", "#9467bd", "#8c564b"]
    for k, (label, s) in enumerate(series):
        col = colours[k % len(colours)]
        e = np.asarray(s["histogram"]["edges_mm"], float)
        pct = 100.0 * np.asarray(s["histogram"]["counts"], float) / max(s["n_impacts"], 1)
        ax.stairs(pct, e, color=col, linewidth=1.6, linestyle="-" if k < 3 else "--",
                  label=f"{label}: {s['fatigue_area_mm'][0]:.0f}-{s['fatigue_area_mm'][1]:.0f} mm")
        ax.axvspan(*s["fatigue_area_mm"], color=col, alpha=0.10)
        ax.axvline(s["mode_mm"], color=col, linewidth=0.8, linestyle=":")
    ax.set_xlabel("impact location, mm from TP")
    ax.set_ylabel("wheels, %")
    ax.set_title(f"impact histograms; shaded: fatigue area ({100 * report['share']:.0f} % of the impacts)")
    ax.legend(fontsize=7, loc="upper right")
    return _png(fig)


def _page(report, png: bytes) -> str:
    import base64
    import html

    from crossgauge.scan.report import _table

    e = html.escape
    rows = []
    for key, c in report["crossings"].items():
        s, mp, rw = c["summary"], c["max_nose_pressure"], c["reference_wheel"]
        rows.append([c["label"], f"{s['fatigue_area_mm'][0]:.0f}-{s['fatigue_area_mm'][1]:.0f}",
                     f"{s['fatigue_area_length_mm']:.0f}", f"{s['mode_mm']:.0f}", f"{s['n_impacts']}",
                     f"{mp['mpa']:.0f} MPa at {mp['x_mm']:.0f} mm ({'inside' if mp['in_fatigue_area'] else 'outside'})",
                     f"impact {rw['impact_x_mm']:.0f} mm; {rw['max_nose_pressure_mpa']:.0f} MPa at "
                     f"{rw['max_nose_pressure_x_mm']:.0f} mm ({'inside' if rw['in_fatigue_area'] else 'outside'})",
                     f"{100 * c['share_in_design_fatigue_area']:.0f} %"])
    for r in report.get("recordings", []):
        s = r["summary"]
        if s:
            rows.append([f"recorded: {r['file']}", f"{s['fatigue_area_mm'][0]:.0f}-{s['fatigue_area_mm'][1]:.0f}",
                         f"{s['fatigue_area_length_mm']:.0f}", f"{s['mode_mm']:.0f}", f"{s['n_impacts']}", "-", "-",
                         f"{100 * r['share_in_predicted_area']:.0f} % in the measured crossing's predicted area"])
    table = _table(["crossing", "fatigue area, mm", "length, mm", "mode, mm", "wheels",
                    "highest nose pressure (area)", "new S1002 alone (area)", "share in the design's area"], rows)
    moves = "".join(f"<p>{e(m['text'])}.</p>" for m in report["moves"].values())
    pop = report["population"]
    src = report["source"]
    img = base64.b64encode(png).decode("ascii")
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>crossgauge predict: {e(report['design']['name'])}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:1em auto;padding:0 1em}}
table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:3px 8px;text-align:left}}</style></head>
<body><h1>Predicted fatigue area: {e(report['design']['name'])}</h1>
<p>Measured: {e(str(src.get('scan') or src.get('path')))} ({e(src['kind'])}); the crossing is the design's
sections plus the measured deviation, the design where the scan has none
(measured x range {e(str(src.get('measured_x_range_mm')))} mm).
{pop['n_wheels']} wheel passages per crossing (seed {pop['seed']}): {_wheels_text(pop)},
{pop['speed_kmh']:g} ± {pop['speed_sd_kmh']:g} km/h in {e(str(pop['speed_range_kmh']))} km/h{_freight_text(pop)},
lateral offset sd {pop['lateral_sd_mm']:g} mm within ±{pop['lateral_max_mm']:g} mm.
Impact: {e(report['impact_definition'])}.</p>
{moves}
{table}
<p><img src="data:image/png;base64,{img}" alt="impact histograms" style="max-width:100%"></p>
</body></html>
"""


def _wheels_text(pop: dict) -> str:
    import html

    if pop.get("wheel_profiles"):
        names = ", ".join(Path(w).name for w in pop["wheel_profiles"])
        return html.escape(f"wheel profiles {names} (shares {pop['wheel_weights'] or 'equal'})")
    return html.escape(f"wear from new S1002 to the HIT stand-in {pop['wear_levels']} "
                       f"(shares {pop['wear_weights'] or 'equal'})")


def _freight_text(pop: dict) -> str:
    if not pop.get("freight_share"):
        return ""
    return (f"; {100 * pop['freight_share']:.0f} % freight at {pop['freight_speed_kmh']:g} ± "
            f"{pop['freight_speed_sd_kmh']:g} km/h")


def _write(out: Path, report, runs, force) -> None:
    from crossgauge._io import atomic_write_bytes, atomic_write_text, staged_dir
    from crossgauge._json import dumps

    png = _histograms_png(report)
    with staged_dir(out, force) as stage:
        atomic_write_text(stage / "report.json", dumps(report))
        atomic_write_text(stage / "passages.csv", _csv(runs))
        atomic_write_bytes(stage / "histograms.png", png)
        atomic_write_text(stage / "report.html", _page(report, png))
