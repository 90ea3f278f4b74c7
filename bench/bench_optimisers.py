"""MAM against scipy's optimisers: evaluations to 1 % and the value at budgets of 50 and 100.

Every method runs through ``crossgauge.optimise.methods.minimize`` (what ``crossgauge
optimise --method`` runs): one evaluation = f and every g at one x (a simulation), counted
once. Peers: COBYQA, COBYLA, SLSQP (finite differences), Nelder-Mead, Powell (exact L1
penalty) and differential evolution (population 5n, penalty), their settings in
``PeerOptions``. MAM: the current defaults (separable quadratic form, 2-sigma noise
margin, fit-region points re-used and the fit region grown after a good approximation),
``MAM-asm`` the same with the regression assembly of forms, ``MAM-nogrow`` the same with
``fit_grow=1`` (the fit region not grown, MAMOptions.fit_grow), ``MAM-old`` the forms
without the separable quadratic, no margin, no re-use (the shipped opt1/opt2 path).

Measures, per run (from its history):
* evaluations to 1 %: the first evaluation whose TRUE (noise-free) objective is within
  1 % of the best known, ``f_true - f* <= 0.01 max(|f*|, 1)``, and whose true
  constraints hold to ``max g <= 1 + 5e-3``; '-' not reached within the budget;
* value at 50 / 100: the true objective at the point the run would return after 50 / 100
  evaluations (the best by its observed values: feasible to 1e-3 with the lowest observed
  f), '*' marking a point that is truly infeasible (max g > 1 + 5e-3).
Medians over the seeds (a miss counts worse than any hit; not reached in most seeds: '-').

The benchmark problems (crossgauge.optimise.testproblems, the ones MAM was tuned on):
Rosenbrock 2-D with absolute noise 1e-3 and 1e-2, the 10-D stepped cantilever with
relative noise 1e-3 (noisy, constrained). Checked independently of them: the same
Rosenbrock problems from a seeded start (``seeded_start``: uniform in the bounds, the
classical start being one where a coordinate search is lucky), Hartmann-6,
Hartmann-3, Branin (smooth, unconstrained, Dixon and Szegoe 1978), Rosen-Suzuki with noise
1e-2, the welded beam with noise 1e-3 and 1e-2 and the 8-D reciprocal sum with noise 1e-3
(noisy, constrained; closed-form optimum).

``--crossing BUDGET``: opt1 and opt2 themselves (``optimisation/opt1.toml``,
``opt2.toml``), each method from the problem's start with BUDGET evaluations (one
evaluation = both wheels simulated, ~1 s CPU), the problem's own x_resolution and
feas_tol; target 1.01 x the best feasible F0 any run found (the shipped histories
included). MAM-old is the shipped problem file's own settings (its first evaluations are
the shipped run's).

Run: ``python bench/bench_optimisers.py [--workers 2] [--crossing 100]``. Prints the
library versions and the figures; asserts nothing.
"""

from __future__ import annotations

import json
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from crossgauge.optimise.approximation import LEGACY_FORMS
from crossgauge.optimise.mam import MAMOptions
from crossgauge.optimise.methods import PeerOptions, minimize
from crossgauge.optimise.testproblems import (Branin, CantileverBeam, Hartmann, ReciprocalSum, RosenSuzuki,
                                              Rosenbrock, WeldedBeam)

from _machine import versions as library_versions  # noqa: E402  (bench/ is the script's folder)

SEEDS = (0, 1, 2)
FEAS_TRUE = 5e-3
BUDGETS = (50, 100)
METHODS = ("MAM", "MAM-asm", "MAM-nogrow", "MAM-old", "cobyqa", "cobyla", "slsqp", "nelder-mead", "powell",
           "differential-evolution")
PEERS = tuple(m for m in METHODS if not m.startswith("MAM"))


def seeded_start(p, seed):
    """p with x0 drawn uniformly inside its bounds (RNG seeded by (2026, seed)): the
    classical Rosenbrock start (-1.2, 1) has x2 = 1 already, so one coordinate line search
    along x1 (Powell's first) lands next to the optimum, an artefact of that start."""
    b = np.asarray(p.bounds, float)
    p.x0 = np.random.default_rng([2026, seed]).uniform(b[:, 0], b[:, 1])
    return p


# name, factory(seed), budget, benchmark?, noisy and constrained?
PROBLEMS = [
    ("Rosenbrock 2-D 1e-3", lambda s: Rosenbrock(2, noise=1e-3, seed=s), 400, True, False),
    ("Rosenbrock 2-D 1e-2", lambda s: Rosenbrock(2, noise=1e-2, seed=s), 400, True, False),
    ("Rosenbrock 2-D 1e-3 seeded start", lambda s: seeded_start(Rosenbrock(2, noise=1e-3, seed=s), s), 400,
     False, False),
    ("Rosenbrock 2-D 1e-2 seeded start", lambda s: seeded_start(Rosenbrock(2, noise=1e-2, seed=s), s), 400,
     False, False),
    ("Cantilever 10-D 1e-3", lambda s: CantileverBeam(noise=1e-3, seed=s), 400, True, True),
    ("Hartmann-6", lambda s: Hartmann(6), 200, False, False),
    ("Hartmann-3", lambda s: Hartmann(3), 200, False, False),
    ("Branin", lambda s: Branin(), 200, False, False),
    ("Rosen-Suzuki 1e-2", lambda s: RosenSuzuki(noise=1e-2, seed=s), 200, False, True),
    ("welded beam 1e-3", lambda s: WeldedBeam(noise=1e-3, seed=s), 200, False, True),
    ("welded beam 1e-2", lambda s: WeldedBeam(noise=1e-2, seed=s), 200, False, True),
    ("reciprocal sum 8-D 1e-3", lambda s: ReciprocalSum(8, noise=1e-3, seed=s), 200, False, True),
]


def options(method, budget, seed, base=None):
    """The options of a bench method; base: a problem file's [mam] values."""
    base = dict(base or {})
    base.update(max_evals=budget, seed=seed)
    if method.startswith("MAM"):
        if method != "MAM-old":  # the current defaults for what the shipped files pin
            for k in ("forms", "noise_margin", "fun_estimate", "reuse_error"):
                base.pop(k, None)
        else:
            base.setdefault("forms", LEGACY_FORMS)
            base.setdefault("noise_margin", 0.0)
            base.setdefault("fun_estimate", "evaluated")
            base.setdefault("reuse_error", 0.0)
        if method == "MAM-asm":
            base["assembly"] = True
        if method == "MAM-nogrow":
            base["fit_grow"] = 1.0
        return MAMOptions(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in base.items()})
    names = PeerOptions.__dataclass_fields__
    return PeerOptions(**{k: (tuple(v) if isinstance(v, list) else v) for k, v in base.items() if k in names})


def _method(name):
    return "mam" if name.startswith("MAM") else name


def measures(history, truth, f_opt, feas=1e-3):
    """(evaluations to 1 %, {budget: (true f, truly feasible)}) of one run's history.
    truth(x) -> (true f, true max g)."""
    tol = 0.01 * max(abs(f_opt), 1.0)
    hit, at, best = None, {}, None
    for i, r in enumerate(history):
        if r["status"] == "ok":
            ft, gt = truth(r["x"])
            if hit is None and gt <= 1 + FEAS_TRUE and ft - f_opt <= tol:
                hit = i + 1
            if max(r["g"], default=-np.inf) <= 1 + feas and (best is None or r["f"] < best[0]):
                best = (r["f"], ft, gt)
        if i + 1 in BUDGETS and best is not None:
            at[i + 1] = (best[1], best[2] <= 1 + FEAS_TRUE)
    for b in BUDGETS:  # a run that stopped early keeps its last best
        if b not in at and best is not None and len(history) < b:
            at[b] = (best[1], best[2] <= 1 + FEAS_TRUE)
    return hit, at


def run_analytic(task):
    pi, method, seed = task
    name, make, budget, _, _ = PROBLEMS[pi]
    p = make(seed)
    r = minimize(p, p.x0, p.bounds, p.constraints, method=_method(method), options=options(method, budget, seed))

    def truth(x):
        g = p.exact_constraints(np.asarray(x))
        return p.exact(np.asarray(x)), (float(np.max(g)) if g.size else -np.inf)

    hit, at = measures(r.history, truth, p.f_opt)
    fx = p.exact(r.x)  # bias of res.fun, in units of the true value
    return pi, method, seed, hit, at, float(r.fun - fx)


def _median(hits):
    ok = [h for h in hits if h is not None]
    if len(ok) * 2 <= len(hits):
        return None
    return float(np.median([h if h is not None else np.inf for h in hits]))


def _fmt_value(vals):
    """Median true value at a budget over seeds; '*' if any seed's point is truly infeasible."""
    v = [a[0] for a in vals if a is not None]
    if not v:
        return "-"
    bad = any(a is not None and not a[1] for a in vals)
    return f"{np.median(v):.4g}{'*' if bad else ''}"


def analytic(workers):
    tasks = [(pi, m, s) for pi in range(len(PROBLEMS)) for m in METHODS for s in SEEDS]
    t0 = time.time()
    out = []
    with ProcessPoolExecutor(workers) as ex:
        for k, o in enumerate(ex.map(run_analytic, tasks, chunksize=1)):
            out.append(o)
            print(f"  run {k + 1}/{len(tasks)}: {PROBLEMS[o[0]][0]}, {o[1]}, seed {o[2]}", flush=True)
    res = {(pi, m, s): (hit, at, bias) for pi, m, s, hit, at, bias in out}
    print(f"\nevaluations to 1 % of f* (true values, feasible to {FEAS_TRUE}), per seed {SEEDS}; "
          f"'-' not reached; then the median true value at {BUDGETS[0]} / {BUDGETS[1]} evaluations")
    notes = []
    for pi, (name, _, budget, bench, noisy_con) in enumerate(PROBLEMS):
        print(f"\n{name} (budget {budget}{', benchmark' if bench else ''}"
              f"{', noisy constrained' if noisy_con else ''})")
        meds = {}
        for m in METHODS:
            hits = [res[(pi, m, s)][0] for s in SEEDS]
            meds[m] = _median(hits)
            cells = "/".join("-" if h is None else str(h) for h in hits)
            vals = [[res[(pi, m, s)][1].get(b) for s in SEEDS] for b in BUDGETS]
            med = "-" if meds[m] is None else f"{meds[m]:.0f}"
            extra = ""
            if m == "MAM":
                extra = f"   res.fun - f_true(res.x): median {np.median([res[(pi, m, s)][2] for s in SEEDS]):+.3g}"
            print(f"  {m:24s}{cells:>16s}  median {med:>5s}   at {BUDGETS[0]}: {_fmt_value(vals[0]):>10s}"
                  f"   at {BUDGETS[1]}: {_fmt_value(vals[1]):>10s}{extra}")
        peers = [(v, m) for m, v in meds.items() if m in PEERS and v is not None and np.isfinite(v)]
        mam = meds["MAM"]
        if peers:
            bv, bm = min(peers)
            ratio = "MAM not reached" if mam is None or not np.isfinite(mam) else f"{mam / bv:.2f}x"
            print(f"  MAM / best peer ({bm} {bv:.0f}): {ratio}")
            if bench and (mam is None or not np.isfinite(mam) or mam > 1.5 * bv):
                notes.append(f"{name}: MAM {ratio} the best peer's evaluations (> 1.5x)")
            if noisy_con and (mam is None or not np.isfinite(mam) or mam >= bv):
                notes.append(f"{name}: MAM not better than {bm}")
        else:
            print(f"  no peer reached 1 % in most seeds (MAM median {'-' if mam is None else f'{mam:.0f}'})")
    for n_ in notes:
        print("note:", n_)
    print(f"analytic problems: {time.time() - t0:.0f} s")


# ----------------------------------------------------------------------------- crossing
OPT = Path(__file__).resolve().parents[1] / "optimisation"


def run_crossing(task):
    """One method on one shipped crossing problem: its history (list of records)."""
    import tempfile

    from crossgauge.geometry import load_design
    from crossgauge.optimise.crossing import CrossingObjective, evaluate_design, load_problem

    problem, method, budget = task
    prob = load_problem(OPT / f"{problem}.toml")
    ref = evaluate_design(prob, load_design(prob.reference_design), None)
    obj = CrossingObjective(prob, ref)
    opts = options(method, budget, prob.mam.get("seed", 0), prob.mam)
    with tempfile.TemporaryDirectory() as tmp:
        r = minimize(obj, list(obj.start.variables), list(prob.bounds), obj.constraints, method=_method(method),
                     options=opts, history=Path(tmp) / "h.jsonl")
    return problem, method, r.history


def crossing(budget, workers):
    t0 = time.time()
    tasks = [(p, m, budget) for p in ("opt1", "opt2") for m in METHODS if m not in ("MAM-asm", "MAM-nogrow")]
    out = []
    with ProcessPoolExecutor(workers) as ex:
        for k, o in enumerate(ex.map(run_crossing, tasks, chunksize=1)):
            out.append(o)
            print(f"  run {k + 1}/{len(tasks)}: {o[0]}, {o[1]}", flush=True)
    for problem in ("opt1", "opt2"):
        hists = {m: h for p, m, h in out if p == problem}
        shipped = [json.loads(line) for line in (OPT / f"{problem}.history.jsonl").read_text().splitlines()]
        feas = [r["f"] for h in list(hists.values()) + [shipped] for r in h
                if r["status"] == "ok" and max(r["g"]) <= 1 + 1e-3]
        fbest = min(feas)
        print(f"\n{problem}: best feasible F0 found {fbest:.4f} (shipped run {min(r['f'] for r in shipped if r['status'] == 'ok' and max(r['g']) <= 1.001):.4f}); "
              f"target F0 <= {1.01 * fbest:.4f}; budget {budget}")
        for m in hists:
            truth = {tuple(r["x"]): (r["f"], max(r["g"])) for r in hists[m] if r["status"] == "ok"}
            hit, at = measures(hists[m], lambda x: truth[tuple(x)], fbest, 1e-3)
            vals = [at.get(b) for b in BUDGETS]
            print(f"  {m:24s} evaluations to 1 %: {'-' if hit is None else hit:>4}   "
                  + "   ".join(f"F0 at {b}: {'-' if v is None else f'{v[0]:.4f}'}" for b, v in zip(BUDGETS, vals))
                  + f"   (ran {len(hists[m])})")
    print(f"crossing problems: {time.time() - t0:.0f} s")


def print_versions():
    try:
        from threadpoolctl import threadpool_info

        blas = "; ".join(f"{i.get('internal_api')} {i.get('version')} {i.get('architecture')}"
                         for i in threadpool_info() if i.get("user_api") == "blas")
    except ImportError:
        blas = "(threadpoolctl not installed)"
    print(f"{library_versions('scipy')}, BLAS {blas or '?'}, OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', '(auto)')}; "
          f"seeds {SEEDS}")


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2, help="processes (runs in parallel)")
    ap.add_argument("--crossing", type=int, metavar="BUDGET", default=0,
                    help="also run opt1 and opt2 with every method for BUDGET evaluations (e.g. 100)")
    ap.add_argument("--only-crossing", action="store_true", help="skip the analytic problems")
    a = ap.parse_args()
    print_versions()
    if not a.only_crossing:
        analytic(a.workers)
    if a.crossing:
        crossing(a.crossing, a.workers)
