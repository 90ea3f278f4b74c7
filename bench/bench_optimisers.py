"""MAM vs scipy optimisers on noisy analytic problems: evaluations to come within 1 %.

One evaluation = one call giving f and all g at one x (a simulation); the scipy methods
are wrapped so that f and g at the same x count once. Measure: the first evaluation whose
TRUE (noise-free) objective is within 1 % of the best known, ``f_true - f* <= 0.01 *
max(|f*|, 1)`` (so 0.01 absolute for Rosenbrock, f* = 0), and whose true constraints are
feasible to ``max g <= 1 + 5e-3``. Budget per run: 400 (Rosenbrock), 1000 (beam); a run
that never gets there counts as "-" (not reached). Median over the seeds.

Peers: COBYQA, COBYLA (constraints g <= 1 as ineq 1 - g >= 0), Nelder-Mead (bounded,
exact L1 penalty f + P sum max(0, g - 1), P = 1e6 for the beam), SLSQP with
finite-difference gradients. Prints figures, asserts nothing.

Run: ``python bench/bench_optimisers.py`` (about a minute on 2 cores).
"""

from __future__ import annotations

import time
import warnings

import numpy as np
from scipy.optimize import minimize

from crossgauge.optimise import MAMOptions, minimize_mam
from crossgauge.optimise.testproblems import CantileverBeam, Rosenbrock

SEEDS = (0, 1, 2)
FEAS = 5e-3


class Counter:
    """Counts distinct x evaluated; records when the 1 % target is first met."""

    def __init__(self, p, budget):
        self.p, self.budget = p, budget
        self.seen: dict[bytes, tuple] = {}
        self.hit: int | None = None
        self.tol = 0.01 * max(abs(p.f_opt), 1.0)

    def eval(self, x):
        x = np.asarray(x, float)
        k = x.tobytes()
        if k not in self.seen:
            if len(self.seen) >= self.budget:
                raise StopIteration
            f, g = self.p(x), self.p.constraints(x)
            self.seen[k] = (f, g)
            ft, gt = self.p.exact(x), self.p.exact_constraints(x)
            ok = (gt.size == 0 or np.max(gt) <= 1 + FEAS) and ft - self.p.f_opt <= self.tol
            if ok and self.hit is None:
                self.hit = len(self.seen)
        return self.seen[k]


def run_scipy(method, p, budget):
    c = Counter(p, budget)
    lb = np.array([b[0] for b in p.bounds])
    ub = np.array([b[1] for b in p.bounds])
    m = p.constraints(p.x0).size
    fun = lambda x: c.eval(np.clip(x, lb, ub))[0]  # noqa: E731
    cons = lambda x: 1.0 - c.eval(np.clip(x, lb, ub))[1]  # noqa: E731
    kw = {}
    if method == "Nelder-Mead":
        P = 1e6 if m else 0.0
        fun = lambda x: (lambda fg: fg[0] + P * np.sum(np.maximum(0, fg[1] - 1)))(  # noqa: E731
            c.eval(np.clip(x, lb, ub)))
        kw = dict(options={"maxfev": budget * 2, "xatol": 1e-10, "fatol": 1e-12})
    elif method == "COBYLA":
        kw = dict(options={"maxiter": budget * 2, "rhobeg": 0.1 * float(np.min(ub - lb)), "tol": 1e-10})
    elif method == "COBYQA":
        kw = dict(options={"maxfev": budget * 2, "final_tr_radius": 1e-10})
    elif method == "SLSQP":
        kw = dict(options={"maxiter": budget, "ftol": 1e-12})
    if m and method != "Nelder-Mead":
        kw["constraints"] = [{"type": "ineq", "fun": cons}]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            minimize(fun, p.x0, method=method, bounds=p.bounds, **kw)
    except StopIteration:
        pass
    return c.hit, len(c.seen)


def run_mam(p, budget):
    c = Counter(p, budget)
    fun = lambda x: c.eval(x)[0]  # noqa: E731
    cons = lambda x: c.eval(x)[1]  # noqa: E731
    try:
        minimize_mam(fun, p.x0, p.bounds, cons, MAMOptions(max_evals=budget))
    except StopIteration:
        pass
    return c.hit, len(c.seen)


def main():
    problems = [
        ("Rosenbrock 2-D, noise 1e-3 abs", lambda s: Rosenbrock(2, noise=1e-3, seed=s), 400),
        ("Rosenbrock 2-D, noise 1e-2 abs", lambda s: Rosenbrock(2, noise=1e-2, seed=s), 400),
        ("Cantilever 10-D, noise 1e-3 rel", lambda s: CantileverBeam(noise=1e-3, seed=s), 1000),
    ]
    methods = ["MAM", "COBYQA", "COBYLA", "Nelder-Mead", "SLSQP"]
    t0 = time.time()
    rows = []
    for name, make, budget in problems:
        per = {}
        for meth in methods:
            hits = []
            for s in SEEDS:
                p = make(s)
                hit, _ = run_mam(p, budget) if meth == "MAM" else run_scipy(meth, p, budget)
                hits.append(hit)
            per[meth] = hits
        rows.append((name, budget, per))

    def med(h):
        ok = [v for v in h if v is not None]
        if len(ok) * 2 <= len(h):  # not reached in most seeds
            return None
        # a miss counts as worse than any hit
        return float(np.median([v if v is not None else np.inf for v in h]))

    print(f"evaluations to within 1 % of f* (feasible to {FEAS}); seeds {SEEDS}; '-' not reached")
    hdr = f"{'problem':34s}" + "".join(f"{m:>18s}" for m in methods) + f"{'MAM/best peer':>15s}"
    print(hdr)
    print("-" * len(hdr))
    notes = []
    for name, budget, per in rows:
        cells = []
        for m in methods:
            h = per[m]
            cells.append("/".join("-" if v is None else str(v) for v in h))
        peers = [med(per[m]) for m in methods[1:]]
        peers_ok = [(v, m) for v, m in zip(peers, methods[1:]) if v is not None and np.isfinite(v)]
        mm = med(per["MAM"])
        if peers_ok and mm is not None and np.isfinite(mm):
            bv, bm = min(peers_ok)
            ratio = f"{mm / bv:.2f} ({bm})"
            if mm / bv > 0.5:
                notes.append(f"{name}: MAM needs {mm:.0f} vs {bm} {bv:.0f} -> NOT at most half")
        elif mm is not None and np.isfinite(mm):
            ratio = "no peer reached"
        else:
            ratio = "MAM not reached"
            notes.append(f"{name}: MAM did not reach the target in most seeds")
        print(f"{name:34s}" + "".join(f"{c:>18s}" for c in cells) + f"{ratio:>15s}")
    print()
    print("cells: per-seed evaluations; ratio of medians (miss = worse than any hit)")
    for n_ in notes:
        print("note:", n_)
    print(f"wall time {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
