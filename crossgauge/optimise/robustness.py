"""Robustness of crossing designs under track irregularities (the paper's Figures 21-22).

``robustness(design_paths, out_dir, ...)`` simulates every design for every wheel under
every irregularity at one speed and writes into ``out_dir`` (staged: nothing
half-written; an existing non-empty folder needs ``force``):

* ``robustness.json``: inputs, the contact-table grid, and one row per (design, wheel,
  irregularity) with the maximum nose pressure (MPa, the paper's fatigue zone), its
  location (mm from TP), the wing rail's maximum pressure beside it, whether that
  location lies in the design's fatigue band, the ratio to the first design's maximum
  (the reference when it is listed first), and the forbidden-contact flags;
* ``robustness.csv``: design, wheel, irregularity, max_pressure_mpa, max_pressure_x_mm
  (both of the nose), in_band, max_wing_pressure_mpa;
* ``max_pressure.png`` and ``max_pressure_location.png``: grouped bars per wheel and
  irregularity (location plot with the bands shaded).

The band of a design: from ``band_mm`` ({design name: (lo, hi)}) if it names the design,
else from the problem file that produced the design file: one of ``problems`` (problem
TOML paths) or a ``*.toml`` beside the design whose ``output`` is that file (opt1.toml for
optimisation/opt1.json: 250-450 mm); else none (``in_band`` empty). Not from the design's
name: a renamed optimum keeps its problem's band.
Contact tables: the optimisation grid (:class:`TableGrid`) widened to y -4..4 mm, because
irr_2 (5 mm lateral serpentine on the stock rail) moves the wheelset up to ~2.1 mm
laterally; a run that comes within 0.5 mm of the grid edge is an error, not a result.
The file contents depend only on the inputs (no times inside).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from crossgauge.errors import CrossgaugeError
from crossgauge import _json as stable_json

__all__ = ["robustness", "design_band"]



def design_band(path, name, band_mm=None, problems=()):
    """The fatigue band (lo, hi) mm from TP of the design file `path` named `name`, or
    None (module docstring)."""
    from crossgauge.optimise.problem import load_problem

    if band_mm and name in band_mm:
        return tuple(float(v) for v in band_mm[name])
    target = Path(path).resolve()
    for p in list(problems) + sorted(target.parent.glob("*.toml")):
        if problem_output(p, must=p in problems) == target:  # only the producing problem is validated
            return load_problem(p).band
    return None


def problem_output(p, must: bool = False):
    """The design file (resolved) a problem file writes (its `output`, else <name>.json
    beside it), from a cheap look at its TOML; None for a file that cannot be read (must:
    a one-line error instead)."""
    import tomllib

    try:
        raw = tomllib.loads(Path(p).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        if must:
            raise CrossgaugeError(f"problem file {p} cannot be read as TOML: fix it or leave it out") from None
        return None
    out = raw.get("output", f"{raw.get('name', Path(p).stem)}.json")
    return (Path(p).resolve().parent / out).resolve() if isinstance(out, str) else None


def _grid():
    from crossgauge.optimise.problem import TableGrid

    return TableGrid(dx_fine_mm=5.0, dx_coarse_mm=20.0, x_fine_from_mm=100.0, x_fine_to_mm=800.0,
                     y_min_mm=-4.0, y_max_mm=4.0, dy_mm=0.5)


def _row(design, wheel, irr, summary, band, ref_p):
    # the paper's fatigue zone: the maximum NOSE pressure and its place; the wing rail's
    # maximum beside it (the wheel's outer rim before the nose takes over can be higher)
    p = float(summary.max_nose_pressure_mpa)
    xm = float(summary.max_nose_pressure_x_mm)
    return {
        "design": design, "wheel": wheel, "irregularity": irr,
        "max_pressure_mpa": round(p, 3), "max_pressure_x_mm": round(xm, 3),
        "max_wing_pressure_mpa": round(float(summary.max_wing_pressure_mpa), 3),
        "wing_exceeds_nose": bool(summary.max_wing_pressure_mpa > summary.max_nose_pressure_mpa),
        "band_mm": list(band) if band else None,
        "in_band": (bool(band[0] <= xm <= band[1]) if band else None),
        "ratio_to_first": (round(p / ref_p, 6) if ref_p else None),
        "transition_x_mm": (None if summary.transition_x_mm is None else round(float(summary.transition_x_mm), 3)),
        "area_a_nose_contact": bool(summary.area_a_nose_contact),
        "area_c_wing_contact": bool(summary.area_c_wing_contact),
        "danger_zone_contact": bool(summary.danger_zone_contact),
    }


def _plots(rows, designs, wheels, irrs, out, bands):
    from crossgauge.optimise.plots import _plt, _save_png

    plt = _plt()
    cases = [(w, i) for w in wheels for i in irrs]
    colors = ["k", "tab:blue", "tab:red", "tab:green", "tab:orange"]
    idx = {(r["design"], r["wheel"], r["irregularity"]): r for r in rows}
    for key, ylab, fname in (("max_pressure_mpa", "maximum nose pressure (MPa)", "max_pressure.png"),
                             ("max_pressure_x_mm", "location of maximum nose pressure (mm from TP)",
                              "max_pressure_location.png")):
        fig, ax = plt.subplots(figsize=(9, 4.5))
        wbar = 0.8 / max(1, len(designs))
        for j, d in enumerate(designs):
            vals = [idx[(d, w, i)][key] for w, i in cases]
            ax.bar(np.arange(len(cases)) + (j - (len(designs) - 1) / 2) * wbar, vals, wbar,
                   color=colors[j % len(colors)], label=d)
        if key == "max_pressure_x_mm":
            for j, d in enumerate(designs):  # each design's band in its bar colour
                if bands.get(d):
                    ax.axhspan(*bands[d], color=colors[j % len(colors)], alpha=0.08)
        ax.set_xticks(np.arange(len(cases)), [f"{w}\n{i}" for w, i in cases], fontsize=8)
        ax.set_ylabel(ylab)
        ax.legend(fontsize=8)
        fig.tight_layout()
        _save_png(fig, out / fname)
        plt.close(fig)


def robustness(design_paths: list, out_dir, wheels=("S1002", "HIT-standin"),
               irregularities=("irr_1", "irr_2"), speed_kmh=140.0, force=False, progress=None,
               band_mm: dict | None = None, grid=None, problems=()) -> dict:
    """Simulate each design for each wheel and irregularity (module docstring); returns
    the content of robustness.json. progress: optional callable(message: str)."""
    from crossgauge._io import atomic_write_text, check_output_dir, staged_dir
    from crossgauge.damage import evaluate
    from crossgauge.dynamics.scenario import load_scenario
    from crossgauge.errors import DesignError
    from crossgauge.geometry import ParametricCrossing, load_design
    from crossgauge.optimise.evaluation import _simulate_case

    say = progress or (lambda msg: None)
    if not design_paths:
        raise CrossgaugeError("robustness needs at least one design file: give DESIGN...")
    if not wheels or not irregularities:
        raise CrossgaugeError("robustness needs at least one wheel and one irregularity")
    if not (isinstance(speed_kmh, (int, float)) and 0 < speed_kmh <= 400):
        raise CrossgaugeError(f"speed {speed_kmh!r}: give a speed in (0, 400] km/h")
    out = Path(out_dir)
    check_output_dir(out, force)  # fail before the long simulations
    grid = grid or _grid()
    designs = []
    for p in design_paths:
        try:
            designs.append(load_design(p))
        except DesignError as e:
            raise CrossgaugeError(f"{p}: {e}") from None
    names = [d.name for d in designs]
    if len(set(names)) != len(names):
        raise CrossgaugeError(f"two designs share a name ({names}): give each design once")
    targets = {Path(p).resolve() for p in design_paths}
    for p in problems:  # a --problem that writes none of the designs would be ignored
        if problem_output(p, must=True) not in targets:
            raise CrossgaugeError(f"problem file {p} does not write any of the designs given (its output: "
                                  f"{problem_output(p)}): give the problem that produced the design")
    bands = {d.name: design_band(p, d.name, band_mm, problems) for d, p in zip(designs, design_paths)}
    sc = load_scenario(None).with_(speed=float(speed_kmh) / 3.6)
    rows, first_p = [], {}
    total = len(designs) * len(wheels) * len(irregularities)
    done = 0
    for d in designs:
        cr = ParametricCrossing(d)
        band = bands.get(d.name)
        for w in wheels:
            for irr in irregularities:
                done += 1
                say(f"robustness {done}/{total}: {d.name}, {w}, {irr}, {speed_kmh:g} km/h")
                res = _simulate_case(cr, w, float(speed_kmh), grid, sc, irregularity=irr)
                s = evaluate(res, fatigue_band=band)
                ref_p = first_p.setdefault((w, irr), float(s.max_pressure_mpa))
                rows.append(_row(d.name, w, irr, s, band, ref_p))
    data = {
        "schema": "crossgauge.robustness/1",
        "designs": [{"name": d.name, "file": Path(p).name, "hash": d.hash, "variables": list(d.variables),
                     "band_mm": list(bands[d.name]) if bands[d.name] else None}
                    for d, p in zip(designs, design_paths)],
        "wheels": list(wheels), "irregularities": list(irregularities), "speed_kmh": float(speed_kmh),
        "grid": grid.to_dict(),
        "rows": rows,
    }
    buf = io.StringIO()
    cw = csv.writer(buf, lineterminator="\n")
    cw.writerow(["design", "wheel", "irregularity", "max_pressure_mpa", "max_pressure_x_mm", "in_band",
                 "max_wing_pressure_mpa"])
    for r in rows:
        cw.writerow([r["design"], r["wheel"], r["irregularity"], f"{r['max_pressure_mpa']:.3f}",
                     f"{r['max_pressure_x_mm']:.3f}", "" if r["in_band"] is None else str(r["in_band"]).lower(),
                     f"{r['max_wing_pressure_mpa']:.3f}"])
    with staged_dir(out, force) as st:
        atomic_write_text(st / "robustness.json", stable_json.dumps(data))
        atomic_write_text(st / "robustness.csv", buf.getvalue())
        _plots(rows, names, list(wheels), list(irregularities), st, bands)
    say(f"robustness: wrote {out}")
    return data
