"""The crossing optimisation problems of the paper (opt1, opt2): the run.

`optimise_problem` reads a problem file (crossgauge.optimise.problem), evaluates designs
(crossgauge.optimise.evaluation) with the problem's method (crossgauge.optimise.methods)
and writes the optimum, its history and the plots (crossgauge.optimise.plots). The names
of those modules are re-exported here.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from crossgauge.errors import CrossgaugeError, OutputExistsError
from crossgauge import _json as stable_json
from crossgauge.optimise.evaluation import (_MEMO, CrossingObjective, _parent_design, _simulate_case,  # noqa: F401
                                            candidate_design, design_tables, evaluate_design, geometry_hash,
                                            grindability, surface_grid)
from crossgauge.optimise.plots import _plt, _save_png, plot_convergence, plot_profiles, plot_s_w  # noqa: F401
from crossgauge.optimise.problem import (VAR_MEANING, VAR_NAMES, CrossingProblem, ProblemError,  # noqa: F401
                                         TableGrid, constraint_names, load_problem)

__all__ = [
    "CrossingProblem",
    "TableGrid",
    "load_problem",
    "evaluate_design",
    "CrossingObjective",
    "optimise_problem",
    "surface_grid",
    "grindability",
    "design_tables",
    "constraint_names",
]


# --------------------------------------------------------------------------- entry
def _round(o, nd=6):
    if isinstance(o, np.generic):
        o = o.item()
    if isinstance(o, float):
        return round(o, nd)
    if isinstance(o, dict):
        return {k: _round(v, nd) for k, v in o.items() if not str(k).startswith("_")}
    if isinstance(o, (list, tuple)):
        return [_round(v, nd) for v in o]
    return o


def optimise_problem(problem_path, output_json=None, workers=None, scheduler=None, resume=False,
                     force=False, progress=None, method=None) -> dict:
    """Solve a crossing problem by its method (MAM unless the problem file or `method`
    says otherwise: crossgauge.optimise.methods) and write its results.

    Writes the optimum design (a normal design JSON, `output_json` or the problem's
    `output`), its history (JSONL beside it: ``<stem>.history.jsonl``), and under
    ``plots/`` beside it: ``<stem>_convergence.png``, ``profiles.png`` (Figure 17 for the
    problem's [plots] designs that exist plus the optimum), ``<stem>_<wheel>.png`` (S and
    W of ref against the optimum, Figures 18-19) and ``<stem>_summary.json``.
    workers/scheduler: see `make_executor`. resume: continue an interrupted history;
    force: replace an earlier run's history (neither: an existing history is refused).
    progress: optional callable(message: str), also called once per evaluation.
    method: one of crossgauge.optimise.methods.METHODS (None: the problem file's); the
    [mam] table's max_evals, seed, x_resolution and feas_tol apply to every method.
    Returns the summary dict (also written as JSON).
    """
    from crossgauge._io import atomic_write_text, check_writable_place
    from crossgauge.geometry import design_from_dict, load_design
    from crossgauge.optimise import make_executor
    from crossgauge.optimise.methods import _check_method, method_options, minimize

    say = progress or (lambda msg: None)
    prob = load_problem(problem_path)
    method = _check_method(method) if method is not None else prob.method
    out = Path(output_json) if output_json is not None else Path(prob.output)
    hist = out.with_name(out.stem + ".history.jsonl")
    plots = out.parent / "plots"
    if hist.exists() and not resume and not force:  # before the reference simulations
        raise CrossgaugeError(f"{hist} holds an earlier run: add --resume to continue it or --force to "
                              "start afresh (or choose another -o)")
    # the run's own files (plots/profiles.png is the folder's shared figure, redrawn by
    # every run there): without --force or --resume none may exist, a user's file included
    own = [out, plots / f"{out.stem}_convergence.png", plots / f"{out.stem}_summary.json",
           *(plots / f"{out.stem}_{w}_{v:g}.png" for w, v in prob.cases)]
    taken = [f for f in own if f.exists()]
    if taken and not resume and not force:
        raise OutputExistsError(f"{taken[0]} already exists: choose another -o or add --force to "
                                "replace this run's files")
    if plots.exists() and not plots.is_dir():
        raise OutputExistsError(f"{plots} is a file, but the plots go into a folder of that name: "
                                "move it away or choose another -o")
    check_writable_place(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    ref_design = load_design(prob.reference_design)
    say(f"{prob.name}: evaluating the reference design {ref_design.name}")
    ref = evaluate_design(prob, ref_design, None, keep_results=True)
    obj = CrossingObjective(prob, ref)
    start = obj.start
    opts = method_options(method, prob.mam)
    label = "MAM" if method == "mam" else method
    say(f"{prob.name}: {label} from {start.name} x0 = {list(start.variables)}, budget {opts.max_evals}")
    if force and not resume:
        hist.unlink(missing_ok=True)  # the new run's history replaces it (atomically rewritten below)
    best = {"f": math.inf}

    def each(rec):
        feasible = rec["status"] == "ok" and max(rec["g"], default=-math.inf) <= 1 + opts.feas_tol
        if feasible and rec["f"] < best["f"]:
            best["f"] = rec["f"]
        shown = f"F0 {rec['f']:.4f}, {'feasible' if feasible else 'infeasible'}" if rec["status"] == "ok" \
            else f"failed ({rec['message']})"
        best_s = f"best feasible F0 {best['f']:.4f}" if math.isfinite(best["f"]) else "no feasible point yet"
        say(f"{prob.name}: evaluation {rec['eval'] + 1}/{opts.max_evals}: {shown}; {best_s}")

    with make_executor(workers, scheduler) as ex:
        res = minimize(obj, list(start.variables), list(prob.bounds), obj.constraints, method=method,
                       options=opts, executor=ex, history=hist, resume=resume, on_record=each)
    t_opt = time.perf_counter() - t0
    # Rewrite the history as exactly this run's records in order: a resumed run (possibly
    # with another budget) leaves the same bytes as an uninterrupted one, no stale lines.
    atomic_write_text(hist, "".join(json.dumps(r, allow_nan=False) + "\n" for r in res.history))
    if not math.isfinite(res.fun):
        raise CrossgaugeError(f"{prob.name}: no successful evaluation ({res.message}); see {hist}")
    say(f"{prob.name}: {res.message}; re-simulating the optimum")
    x = [float(v) for v in res.x]
    cand = candidate_design(prob, start, x)
    best = evaluate_design(prob, cand, ref, keep_results=True)
    data = cand.to_dict()
    data["name"] = prob.name
    data["description"] = (f"{prob.name}: {label} optimum of {Path(prob.source).name} from {start.name} "
                           f"(fatigue band {prob.band[0]:g}-{prob.band[1]:g} mm from TP).")
    notes = dict(data.get("notes", {}))
    notes["optimisation"] = (f"problem {Path(prob.source).name}; x = {[round(v, 4) for v in x]} "
                             f"(x1 section III, x2 section V, x3 P3, x4 raise, mm); F0 = {res.fun:.5f} "
                             f"(ref = 1); feasible = {bool(max(res.constraints) <= 1 + opts.feas_tol)}; "
                             f"nfev = {res.nfev}; {res.message}")
    notes["nose.section_heights"] = (f"x1 = {x[0]:.4f} (section III), x2 = {x[1]:.4f} (section V) from the "
                                     f"optimisation; sections I, II, IV kept from {start.name}.")
    notes["nose.p3_lateral"] = f"x3 = {x[2]:.4f} mm from the optimisation."
    notes["wing_rail.raise_mm"] = f"x4 = d = {x[3]:.4f} mm from the optimisation (L1, L2 kept)."
    data["notes"] = notes
    design = design_from_dict(data, source=prob.name)
    atomic_write_text(out, design.to_json())
    files = [str(out), str(hist)]
    plots.mkdir(parents=True, exist_ok=True)
    files.append(plot_convergence(res.history, plots / f"{out.stem}_convergence.png",
                                  f"{prob.name}: {label} convergence"))
    # [plots] designs in their order (the optimum in its place, or last): the same figure
    # whichever problem wrote it last
    pdesigns = [p for p in prob.plot_designs if Path(p).exists() or Path(p).resolve() == out.resolve()]
    if not any(Path(p).resolve() == out.resolve() for p in pdesigns):
        pdesigns.append(str(out))
    files.append(plot_profiles(pdesigns, plots / "profiles.png"))
    for w, v in prob.cases:
        tag = f"{w}@{v:g}"
        files.append(plot_s_w(ref["_results"][tag], best["_results"][tag],
                              plots / f"{out.stem}_{w}_{v:g}.png", f"{w}, {v:g} km/h: ref vs {prob.name}",
                              prob.min_force_n))
    summary = {
        "problem": Path(prob.source).name, "name": prob.name, "design_file": out.name,
        "x": x, "variables": dict(zip(VAR_NAMES, x)), "objective": res.fun,
        "constraints": dict(zip(constraint_names(prob), [float(v) for v in res.constraints])),
        "max_g": float(max(res.constraints)), "nfev": res.nfev, "nit": res.nit,
        "n_failed": sum(1 for r in res.history if r["status"] != "ok"),
        "success": res.success, "message": res.message, **({} if method == "mam" else {"method": method}),
        "reference": {"x": ref["x"], "objective": ref["objective"], "cases": ref["cases"]},
        "optimum": {k: v for k, v in best.items() if not k.startswith("_")},
        "bounds": dict(zip(VAR_NAMES, [list(b) for b in prob.bounds])),
        "grid": prob.grid.to_dict(),
    }
    summary = _round(summary)
    atomic_write_text(plots / f"{out.stem}_summary.json", stable_json.dumps(summary))
    files.append(str(plots / f"{out.stem}_summary.json"))
    summary["files"] = files
    summary["wall_s"] = round(time.perf_counter() - t0, 1)
    summary["optimise_s"] = round(t_opt, 1)
    say(f"{prob.name}: done in {summary['wall_s']} s")
    return summary
