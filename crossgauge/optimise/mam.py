"""The Multipoint Approximation Method (MAM) of Toropov and co-workers.

A sequence of approximate sub-problems, each in a box-shaped sub-region (the "move
limits") of the scaled design space ``u in [0, 1]^n`` (``u = (x - lb) / (ub - lb)``):

1. plan of experiments: the points already evaluated inside the box, and around it within
   the box scaled by ``fit_region``, are re-used; new points are added in the box (greedy
   maximin among seeded random candidates, the RNG seeded by ``(options.seed,
   iteration)``, so the plan is a deterministic function of the state) until these hold
   ``max(n + 2, ceil(plan_factor (n + 1)))`` points and the in-box points span the box
   (full-rank linear design), at least ``min_new_points`` new ones; after an
   approximation that predicted its optimum well (error <= ``reuse_error``) the
   fit-region points count towards the span too, so a move needs fewer than n + 1 new
   points (not for n <= quadratic_plan_max_n, nor once the box is down to min_box), and
   with ``fit_grow`` > 1 the fit region then grows until it holds the plan's size;
2. the objective and every constraint are approximated by weighted least squares over
   intrinsically linear forms, the form chosen per response by weighted leave-one-out
   cross-validation error, biased towards the quadratic for small n (``quadratic_bias``)
   (:mod:`crossgauge.optimise.approximation`: linear, reciprocal, multiplicative,
   exponential, inverse, separable quadratic, quadratic; optionally their regression
   assembly); point weights favour points near the current best and feasible points;
3. the approximate sub-problem (minimise f~ subject to g~_j <= 1 - noise_margin sigma_j
   inside the box, sigma_j the noise estimate from the fits' residuals) is
   solved by scipy SLSQP (or trust-constr) from several starts; if it has no feasible
   point the maximum approximate constraint is minimised instead;
4. one true evaluation at its optimum;
5. move limits: approximation error at the new point > ``quality_bad`` -> shrink by
   ``shrink_bad``; otherwise if the optimum is on a box face that is not a global bound
   and the best point moved -> move (centre on the best point) and enlarge by
   ``enlarge`` if the error is <= ``quality_good`` or keep the size; otherwise (inside,
   or no improvement) -> shrink by ``shrink_inside``. If the last two moves of the centre make an obtuse angle (zig-zag)
   the size is further multiplied by ``shrink_zigzag``. A failed evaluation at the
   optimum shrinks the box by ``shrink_bad`` around the best point. The box is always
   centred on the best point found so far (feasible with the lowest objective, else the
   least infeasible).
6. stop when the box size <= ``min_box`` with a not-bad approximation and the optimum
   inside the box (converged), when the box size <= ``0.01 min_box`` (collapsed; the
   approximation stays bad, i.e. the responses are noise at this scale), or when
   ``max_evals`` / ``max_iter`` is spent (``success=False``); also ``success=False`` when
   the best point is infeasible (no feasible point found) or a callback raised StopIteration.
7. the returned point: the best feasible one whose g_j keep the noise margin (final fit's
   sigma_j) where one exists; ``fun`` the final fit's leave-one-out prediction there
   (``fun_estimate``), not the selected, and so low-biased, noisy value.

Constraints use the paper's normalised form ``g_j(x) <= 1``; scipy-style ones ('ineq'
dicts, ``NonlinearConstraint``) are converted to it (see :func:`minimize_mam`). The result
is a ``scipy.optimize.OptimizeResult`` (:class:`MAMResult`, codes in :data:`STATUS`).

Evaluations of one plan run concurrently through any :class:`concurrent.futures.Executor`
(results are consumed in plan order, so the outcome and the history file do not depend on
the executor). Every evaluation is appended to a JSON-lines history file (if given) as it
is consumed; ``resume=True`` reads the file, serves those x from a cache (exact float
match) and replays the deterministic run, so nothing is evaluated twice.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass

import numpy as np
from scipy.optimize import OptimizeResult

from crossgauge.errors import CrossgaugeError
from crossgauge import _json as stable_json
from crossgauge.optimise.approximation import FORMS, Stack, fit_response, positive_map
from crossgauge.optimise.executors import SerialExecutor

__all__ = ["MAMOptions", "MAMResult", "STATUS", "check_options", "minimize_mam"]


@dataclass(frozen=True)
class MAMOptions:
    """Every rule of the method and its default. Box sizes are fractions of each
    variable's range (scaled units, the box side length per variable)."""

    max_evals: int = 300
    """Budget: total true evaluations (including ones replayed from a history file)."""
    max_iter: int = 1000
    """Maximum number of sub-problems (iterations)."""
    initial_box: float = 0.25
    """Initial box side, fraction of each variable's range."""
    max_box: float = 0.5
    """Largest box side allowed when enlarging, fraction of range."""
    min_box: float = 1e-3
    """Stop (converged) when every box side is <= this (fraction of range) and the
    approximation is not bad and the sub-problem optimum is inside the box."""
    plan_factor: float = 1.5
    """Points wanted in the box per iteration: max(n + 2, ceil(plan_factor (n + 1)))."""
    quadratic_plan_max_n: int = 3
    """For n <= this (and 'quadratic' in forms), plan enough in-box points to fit the full
    quadratic form ((n+1)(n+2)/2 + 1): curved valleys need curvature."""
    quadratic_bias: float = 0.2
    """For n <= quadratic_plan_max_n, another form replaces the quadratic only if its CV
    error is below this times the quadratic's: with ~7-10 points PRESS often picked a
    linear/inverse/exponential form whose optimum was far off (noisy Rosenbrock 1e-3
    77/80/81 -> 63/68/62; 1.0: plain selection)."""
    min_new_points: int = 0
    """New plan points per iteration at least (besides the sub-problem optimum)."""
    reuse_error: float = 0.1
    """After an iteration whose approximation error at the new point was <= this (the
    measure of quality_good), the next plan counts the earlier points of the fit region,
    not only those inside the box, towards the linear span it needs: the local fit is
    known to be good, so the points just outside the moved box are re-used and new points
    are added only to keep the plan's size and span (Toropov's re-use of the history
    within the move limits). Why 0.1 (bench/bench_optimisers.py, seeds 0-2, evaluations
    to 1 %, with the noise estimate of approximation.py): noisy cantilever 10-D
    175/113/119 -> 68/71/64, no other problem worse; 0.05 gave the cantilever 89/79/79
    (before the noise estimate), 0.3 Hartmann-6 52 (42 without re-use), re-use after
    every not-bad approximation (1.0) Rosen-Suzuki 1e-2 25 (17) and Hartmann-6 54: points
    re-used around a box whose fit is only fair mislead the next fit. Not where the plan
    is sized for the full quadratic (n <= quadratic_plan_max_n): the linear span does not
    give the spread the quadratic needs, the re-used sub-problem optima lie along the
    active constraints (QuadraticLinear: the quadratic became unidentifiable and the box
    collapsed 0.02 off x*). Nor once the box is down to min_box: at that scale the
    responses are mostly noise, the re-used points are clustered sub-problem optima and
    the box collapsed without converging (welded beam 1e-3, seed 2). 0: never (the in-box
    points alone must span the box; the path of the shipped opt1/opt2 runs)."""
    fit_region: float = 3.0
    """Earlier points within the box scaled by this factor about its centre (per variable,
    >= 1) are fitted and count towards the plan: fewer new points per move (noisy
    Rosenbrock 1e-3: 139 -> 80 evaluations to 1 %, with quality_bad 1.0)."""
    fit_grow: float = 4.0
    """After a good approximation (the re-use of reuse_error), while the fit region holds
    fewer than the plan's max(n + 2, ceil(plan_factor (n + 1))) points, it is doubled, up
    to fit_region x fit_grow (box-side units), so that earlier points further out are
    fitted and counted instead of new plan points: after a shrink or a move the 3-box
    region often held 5-7 of the 17 points the cantilever's plan wants, and 10 new points
    were evaluated where the forms (multiplicative stresses and deflection) were known to
    predict well. 1: no growth (the earlier path, bit-identical). Why 4 (evaluations to
    1 % as bench/bench_optimisers.py measures them, seeds 0-9; the bench's own seeds 0-2
    and its 'MAM-nogrow' column in brackets): 4 takes the noisy cantilever 10-D, a
    benchmark problem, from a median of 70 to 52 (68/71/64 -> 52/60/55; COBYLA, the best
    peer, 45/43/42: 1.58x -> 1.28x; fit_grow 2: 59, 8: 58; with reuse_error 0.5 as well
    41, but Hartmann-6 42 -> 46), the welded beam 1e-2 from 5 of 10 seeds reached to 6
    (median 68), leaves Hartmann-6, Rosen-Suzuki 1e-2 and the reciprocal sum unchanged
    (medians 42, 18, 18), and costs the welded beam 1e-3 1-4 evaluations in 4 of 10
    seeds (median 20 -> 22, seed 2 18 -> 22; still a third of the best peer's, COBYQA
    45-70): the cantilever's gain is the larger. The shipped opt1/opt2 files pin
    reuse_error = 0, hence no growth: their runs are unchanged. What keeps the cantilever
    behind COBYLA is not the noise margin (with the true noise, 1e-3 of g, as the margin's
    sigma it takes 40/57/57) but the box's slow moves along the active constraints.
    With n <= quadratic_plan_max_n there is no re-use, hence no growth."""
    max_fit_points: int | None = None
    """Fit on at most this many fit-region points nearest to the best (None: max(8, 4(n+1)))."""
    forms: tuple[str, ...] = FORMS
    """Approximation forms tried per response (see approximation.FORMS), tie order."""
    weight_distance: float = 1.0
    """Point weight factor (1 + d^2)^(-weight_distance/2), d = distance from the best
    point in box-side units: nearer points weigh more."""
    weight_infeasible: float = 2.0
    """Point weight factor exp(-weight_infeasible * max(0, max_j g_j - 1)): feasible
    points weigh more."""
    quality_good: float = 0.05
    """Approximation error at the new point <= this is 'good' (relative objective error
    |f~ - f| / max(|f|, ptp f over fit points), absolute error of the g's, the larger)."""
    quality_bad: float = 1.0
    """Approximation error > this is 'bad' (box shrinks). 1.0, not 0.6: with points from
    around the box the fit is smoother and a fair error does not call for halving it."""
    shrink_bad: float = 0.5
    """Box size factor after a bad approximation or a failed evaluation."""
    shrink_inside: float = 0.85
    """Box size factor when the approximation is not bad and the optimum is inside."""
    enlarge: float = 1.2
    """Box size factor when the approximation is good and the optimum is on the boundary
    (1.0 when only fair)."""
    shrink_zigzag: float = 0.7
    """Extra factor when the last two moves of the box centre make an obtuse angle."""
    boundary_tol: float = 0.01
    """Optimum within boundary_tol * box side of a box face counts as on the boundary."""
    feas_tol: float = 1e-3
    """A point is feasible if max_j g_j <= 1 + feas_tol."""
    n_starts: int = 3
    """Starts of the sub-problem solver: best point, box centre, then seeded random."""
    subproblem_method: str = "SLSQP"
    """scipy.optimize.minimize method for the sub-problem: 'SLSQP' or 'trust-constr'."""
    seed: int = 0
    """Seed of the plan and start RNGs (combined with the iteration number)."""
    assembly: bool = False
    """Also try, per response, the regression assembly of the candidate forms (Polynkin and
    Toropov 2012; approximation.Assembly) and use it where its CV error is lower than the
    best single form's. Off by default: bench/bench_optimisers.py measures it (README)."""
    noise_margin: float = 2.0
    """Feasibility margin in noise standard deviations. Each sub-problem asks for
    g~_j <= 1 - noise_margin sigma_j, sigma_j the noise estimate of g_j from that fit's
    residuals (Approximation.noise: the smallest residual of the forms fitted), and the
    returned point is the best feasible one whose every g_j stays noise_margin sigma_j
    (final fit) below 1 + feas_tol where one exists, else the plain best. Why 2: a point
    at g = 1 - 2 sigma is truly feasible with ~98 % probability under Gaussian noise; with
    a noise-free response sigma is the small residual of a good fit and the margin
    vanishes as the box shrinks. 0: no margin, the plain best feasible point (the path of
    the shipped opt1/opt2 runs)."""
    fun_estimate: str = "fit"
    """``res.fun``: 'fit' = the final objective fit's leave-one-out prediction at res.x
    (the fit of the other nearby points, where res.x is one of the final fit's points;
    otherwise the evaluated value); 'evaluated' = the evaluated f there. Why 'fit': the
    best of many noisy values is biased low by the selection (its own noise made it the
    best), the prediction from its neighbours is not selected on that noise. The evaluated
    value is always in ``res.fun_evaluated``."""
    x_resolution: float | tuple[float, ...] | None = None
    """Physical resolution of the variables (one value, or one per variable; None: none).
    Every evaluated point is rounded to a multiple of it before it is evaluated and fitted,
    so the path does not depend on the last bits of the least-squares fits and sub-problem
    solves (which differ between BLAS kernels and CPUs): the same run gives the same
    evaluated points, history and optimum on every machine. Choose it well below the
    smallest box (min_box times the range), e.g. the manufacturing resolution."""


STATUS = {
    0: "converged: small box, approximation not bad, optimum inside",
    1: "box collapsed below 0.01 min_box (responses noisy at this scale)",
    2: "evaluation budget (max_evals) spent",
    3: "maximum number of iterations reached",
    4: "stopped by the callback (StopIteration)",
    5: "no feasible point found",
    6: "no successful evaluation",
}
"""``MAMResult.status`` codes and their messages. 0 and 1 end with ``success=True`` when the
best point is feasible; 5 replaces the ending's code whenever the best point is infeasible
(its message then says how the run ended as well)."""


class MAMResult(OptimizeResult):
    """Outcome of :func:`minimize_mam`: a ``scipy.optimize.OptimizeResult`` (a dict with
    attribute access, ``r.x`` is ``r['x']``).

    x: shape (n,), best point (physical units): feasible with the lowest objective, else the
    least infeasible; fun: objective there; constraints: shape (m,), the g_j(x) <= 1 form
    of every constraint there (scipy-style ones converted, see :func:`minimize_mam`);
    maxcv: largest constraint violation there in scipy's sense (>= 0, in the units of each
    constraint as given: max(0, -c) of an 'ineq' c(x) >= 0, the distance outside [lb, ub]
    of a NonlinearConstraint, max(0, g - 1) of a g <= 1 callable); nfev: evaluations in
    the history (this run's and replayed ones); n_cached: of these, served from the resumed
    history file; nit: iterations; status: an int, see :data:`STATUS`; success: True only
    if the run converged (status 0 or 1) at a feasible point (max g <= 1 + feas_tol);
    message; fun_evaluated: the evaluated objective at x (``fun`` is the final fit's
    estimate there with MAMOptions.fun_estimate 'fit'); noise: the noise estimate from the
    final fit's residuals ({'f': sigma_f, 'g': [sigma_g_j]}, response units, or None);
    history: list of one dict per evaluation with keys eval, iteration, kind
    ('start' | 'plan' | 'optimum'), x, f, g, status ('ok' | 'failed' | 'nonfinite'),
    message; box: final box side per variable (scaled).
    """

    def __repr__(self):
        # the history has one line per evaluation: shown by its length only
        if "history" not in self:
            return super().__repr__()
        short = OptimizeResult({k: v for k, v in self.items() if k != "history"})
        return f"{short!r}\n     history: {len(self['history'])} evaluations"


_CV_SCALE_FLOOR = 1e-12
"""|c(x0)| below this (a constraint active or zero at the start) gives the scale 1 instead:
dividing by it would blow g up (units of the constraint as given)."""


class _ScipyConstraint:
    """One scipy-style constraint (an 'ineq' dict or a NonlinearConstraint) as its
    components c_i(x) >= 0, each mapped to g_i = 1 - c_i(x) / s_i (s_i = |c_i(x0)|, or 1
    below _CV_SCALE_FLOOR). g_i <= 1 exactly where c_i >= 0, so feasibility is scipy's;
    the scale makes g_i(x0) 0 or 2 like a normalised stress/allowable ratio. Picklable if
    its functions are."""

    def __init__(self, item):
        from scipy.optimize import LinearConstraint, NonlinearConstraint

        if isinstance(item, dict):
            kind = item.get("type")
            if kind == "eq":
                raise CrossgaugeError(
                    "MAM handles inequality constraints only, not {'type': 'eq'}: eliminate a "
                    "variable, or give h(x) = 0 as two 'ineq' with a tolerance (h + t >= 0, t - h >= 0)")
            if kind != "ineq" or not callable(item.get("fun")):
                raise CrossgaugeError(
                    f"constraint dict {sorted(item)!r}: give {{'type': 'ineq', 'fun': c}} "
                    "(c(x) >= 0 feasible) and optionally 'args'")
            args = item.get("args", ())
            self.fun, self.args = item["fun"], tuple(args) if isinstance(args, (list, tuple)) else (args,)
            self.lb, self.ub = np.zeros(1), np.full(1, np.inf)
        elif isinstance(item, NonlinearConstraint):
            self.fun, self.args = item.fun, ()
            self.lb = np.atleast_1d(np.asarray(item.lb, float)).ravel()
            self.ub = np.atleast_1d(np.asarray(item.ub, float)).ravel()
            if np.any(self.lb == self.ub):
                raise CrossgaugeError(
                    "NonlinearConstraint with lb == ub is an equality, which MAM does not handle: "
                    "eliminate a variable, or widen [lb, ub] to a tolerance")
            if np.any(self.lb > self.ub) or np.any(np.isnan(self.lb)) or np.any(np.isnan(self.ub)):
                raise CrossgaugeError("NonlinearConstraint has lb > ub (or NaN); give lb < ub")
        elif isinstance(item, LinearConstraint):
            raise CrossgaugeError(
                "LinearConstraint is not supported by MAM; give NonlinearConstraint(lambda x: A @ x, lb, ub)")
        else:
            raise CrossgaugeError(
                f"constraint {item!r}: give a callable g(x) (<= 1 feasible), a dict "
                "{'type': 'ineq', 'fun': c} (c(x) >= 0 feasible) or a scipy NonlinearConstraint")
        self.scale = None

    def values(self, x):
        """c_i(x) >= 0 form: c - lb for finite lb, ub - c for finite ub, in that order."""
        v = np.atleast_1d(np.asarray(self.fun(x, *self.args), float)).ravel()
        lb = np.broadcast_to(self.lb, v.shape)
        ub = np.broadcast_to(self.ub, v.shape)
        lo, hi = np.isfinite(lb), np.isfinite(ub)
        return np.concatenate([v[lo] - lb[lo], ub[hi] - v[hi]])

    def set_scale(self, x0):
        try:
            c0 = np.abs(self.values(x0))
        except Exception:  # fails at the start (recorded by its evaluation): scale 1
            return
        self.scale = np.where(np.isfinite(c0) & (c0 >= _CV_SCALE_FLOOR), c0, 1.0)

    def __call__(self, x):
        c = self.values(x)
        if self.scale is None:
            return 1.0 - c
        if self.scale.size != c.size:
            raise CrossgaugeError(
                f"constraint {self.fun!r} gave {c.size} values at x but {self.scale.size} at x0; "
                "return the same number of values everywhere")
        return 1.0 - c / self.scale


class _ConstraintSet:
    """Picklable wrapper: a callable returning an array of g_j (<= 1), or a list of scalar
    g callables, scipy 'ineq' dicts and NonlinearConstraints (one of these alone too)."""

    def __init__(self, constraints, x0):
        from scipy.optimize import LinearConstraint, NonlinearConstraint

        if isinstance(constraints, (dict, NonlinearConstraint, LinearConstraint)):
            constraints = [constraints]
        if constraints is None or (isinstance(constraints, (list, tuple)) and len(constraints) == 0):
            self.items, self.vector = (), False
        elif callable(constraints):
            self.items, self.vector = (constraints,), True
        elif isinstance(constraints, (list, tuple)):
            self.items = tuple(c if callable(c) else _ScipyConstraint(c) for c in constraints)
            self.vector = False
        else:
            raise CrossgaugeError(
                "constraints must be a callable returning an array of g_j(x) (<= 1), a list of "
                "callables, scipy 'ineq' dicts or NonlinearConstraints; pass e.g. constraints=[g1, g2]"
            )
        for c in self.items:
            if isinstance(c, _ScipyConstraint):
                c.set_scale(x0)

    def __call__(self, x):
        if self.vector:
            return np.atleast_1d(np.asarray(self.items[0](x), float)).ravel()
        if not any(isinstance(c, _ScipyConstraint) for c in self.items):
            return np.array([float(c(x)) for c in self.items], float)
        return np.concatenate([c(x) if isinstance(c, _ScipyConstraint) else [float(c(x))]
                               for c in self.items]).astype(float)

    def scales(self, m):
        """Per g_j, the factor from g_j - 1 to the violation in the constraint's own units."""
        parts = [c.scale if isinstance(c, _ScipyConstraint) else np.ones(1) for c in self.items]
        if self.vector or any(p is None for p in parts):  # (no scale: 1, failed at x0)
            return np.ones(m)
        return np.concatenate(parts) if parts else np.ones(0)


class _WithArgs:
    """Picklable ``fun(x, *args)``."""

    def __init__(self, fun, args):
        self.fun, self.args = fun, tuple(args)

    def __call__(self, x):
        return self.fun(x, *self.args)


def _evaluate(fun, cons, x):
    """One true evaluation (runs in a worker): returns (f, g, status, message)."""
    try:
        f = float(fun(x))
        g = cons(x)
    except Exception as exc:  # a failed simulation is data, not a crash
        return None, None, "failed", f"{type(exc).__name__}: {exc}"
    if not (math.isfinite(f) and np.all(np.isfinite(g))):
        return (f if math.isfinite(f) else None), None, "nonfinite", f"non-finite f={f!r} or g"
    # rounded as written to the history, so a resumed run sees the values a fresh one did
    return stable_json.stable(f), [stable_json.stable(float(v)) for v in g], "ok", ""


def _check_inputs(x0, bounds):
    try:
        if hasattr(bounds, "lb") and hasattr(bounds, "ub"):
            lb = np.asarray(bounds.lb, float).ravel()
            ub = np.asarray(bounds.ub, float).ravel()
        else:
            b = np.asarray(bounds, float)
            if b.ndim != 2 or b.shape[1] != 2:
                raise ValueError
            lb, ub = b[:, 0].copy(), b[:, 1].copy()
    except (TypeError, ValueError):
        raise CrossgaugeError(
            "bounds must be a sequence of (low, high) pairs, one per variable, or a "
            "scipy.optimize.Bounds; pass e.g. bounds=[(0, 1), (0, 2)]"
        ) from None
    x0 = np.asarray(x0, float).ravel()
    if x0.size != lb.size:
        raise CrossgaugeError(
            f"x0 has {x0.size} values but bounds has {lb.size} pairs; give one (low, high) per variable"
        )
    if not (np.all(np.isfinite(lb)) and np.all(np.isfinite(ub))):
        raise CrossgaugeError("bounds must be finite (MAM scales variables by them); give finite low and high")
    if np.any(ub <= lb):
        i = int(np.argmax(ub <= lb))
        raise CrossgaugeError(f"bounds of variable {i} have high <= low ({lb[i]}, {ub[i]}); give low < high")
    if np.any(~np.isfinite(x0)) or np.any(x0 < lb) or np.any(x0 > ub):
        i = int(np.argmax(~np.isfinite(x0) | (x0 < lb) | (x0 > ub)))
        raise CrossgaugeError(
            f"x0[{i}] = {x0[i]} is outside its bounds [{lb[i]}, {ub[i]}]; move x0 inside the bounds"
        )
    return x0, lb, ub


class _Run:
    """State of one optimisation run (evaluation bookkeeping and the history file)."""

    def __init__(self, fun, cons, lb, ub, opts, executor, history, resume, on_record=None):
        self.fun, self.cons, self.lb, self.ub, self.opts = fun, cons, lb, ub, opts
        self.on_record = on_record
        self.executor = executor
        self.n = lb.size
        self.res = None if opts.x_resolution is None else np.broadcast_to(
            np.asarray(opts.x_resolution, float), lb.shape).copy()
        self.records: list[dict] = []
        self.U: list[np.ndarray] = []  # scaled points of the records
        self.cache: dict[tuple, dict] = {}
        self.n_cached = 0
        self.m: int | None = None
        self.file = None
        if history is not None:
            path = os.fspath(history)
            if resume and os.path.exists(path):
                with open(path, encoding="utf-8") as fh:
                    lines = fh.read().split("\n")
                good = []
                for line in lines:
                    if not line.strip():
                        continue
                    try:
                        rec = json.loads(line)
                    except json.JSONDecodeError:
                        break  # a line cut by the interruption: re-evaluate that point
                    good.append(line)
                    self.cache[tuple(rec["x"])] = rec
                # rewrite without a torn last line so appends stay well-formed
                with open(path, "w", encoding="utf-8") as fh:
                    fh.write("".join(g + "\n" for g in good))
            elif os.path.exists(path) and not resume:
                raise CrossgaugeError(
                    f"history file {path} already exists; pass resume=True to continue it or remove it"
                )
            self.file = open(path, "a", encoding="utf-8")

    def close(self):
        if self.file is not None:
            self.file.close()

    def to_x(self, u):
        x = self.lb + np.asarray(u, float) * (self.ub - self.lb)
        if self.res is not None:
            # the multiple of the resolution, written with 12 digits (58.855, not
            # 58.855000000000004: the same number, as a person would type it)
            x = np.clip(np.round(x / self.res) * self.res, self.lb, self.ub)
            x = np.array([float(f"{v:.12g}") for v in x])
        return x

    def _record(self, x, res, k, kind, u):
        f, g, status, msg = res
        if status == "ok":
            if self.m is None:
                self.m = len(g)
            elif len(g) != self.m:
                raise CrossgaugeError(
                    f"constraints returned {len(g)} values at x={list(x)} but {self.m} before; "
                    "return the same number of g values at every x"
                )
        rec = {"eval": len(self.records), "iteration": k, "kind": kind, "x": [float(v) for v in x],
               "f": f, "g": g, "status": status, "message": msg}
        self.records.append(rec)
        self.U.append(np.asarray(u, float))
        if self.file is not None:
            # f, g rounded in _evaluate; x exact (the resume key)
            self.file.write(json.dumps(rec, allow_nan=False) + "\n")
            self.file.flush()
        if self.on_record is not None:
            self.on_record(rec)
        return rec

    def evaluate(self, us, k, kind):
        """Evaluate scaled points us (list of (n,) arrays) in order; returns records."""
        xs = [self.to_x(u) for u in us]
        if self.res is not None:  # fit on the points as evaluated (rounded)
            us = [(x - self.lb) / (self.ub - self.lb) for x in xs]
        out: list = [None] * len(us)
        todo = []
        for i, x in enumerate(xs):
            rec = self.cache.get(tuple(float(v) for v in x))
            if rec is None:
                todo.append(i)
        futures = {}
        # A serial executor would run the whole plan at submit time, before any record is
        # written: evaluate in order instead, so an interruption keeps every finished one.
        if self.executor is not None and len(todo) > 1 and not isinstance(self.executor, SerialExecutor):
            futures = {i: self.executor.submit(_evaluate, self.fun, self.cons, xs[i]) for i in todo}
        for i, (x, u) in enumerate(zip(xs, us)):
            key = tuple(float(v) for v in x)
            if key in self.cache:
                c = self.cache[key]
                self.n_cached += 1
                res = (c["f"], c["g"], c["status"], c["message"])
                rec = {**c, "eval": len(self.records)}
                if rec["status"] == "ok" and self.m is None:
                    self.m = len(rec["g"])
                self.records.append(rec)
                self.U.append(np.asarray(u, float))
                if self.on_record is not None:
                    self.on_record(rec)
                out[i] = rec
                continue
            if i in futures:
                res = futures[i].result()
            elif self.executor is not None:
                res = self.executor.submit(_evaluate, self.fun, self.cons, x).result()
            else:
                res = _evaluate(self.fun, self.cons, x)
            out[i] = self._record(x, res, k, kind, u)
        return out


def _maxg(rec):
    return max(rec["g"]) if rec["g"] else -np.inf


def _best_index(run, feas_tol):
    ok = [i for i, r in enumerate(run.records) if r["status"] == "ok"]
    if not ok:
        return None
    feas = [i for i in ok if _maxg(run.records[i]) <= 1 + feas_tol]
    if feas:
        return min(feas, key=lambda i: (run.records[i]["f"], i))
    return min(ok, key=lambda i: (_maxg(run.records[i]), run.records[i]["f"], i))


def _box(centre, size):
    size = np.minimum(size, 1.0)
    lo = np.clip(centre - size / 2, 0.0, 1.0 - size)  # shift, not cut, at global bounds
    return lo, lo + size


def _span_ok(pts, lo, size):
    if len(pts) < lo.size + 1:
        return False
    t = (np.asarray(pts) - lo) / size
    X = np.hstack([np.ones((len(pts), 1)), t])
    s = np.linalg.svd(X, compute_uv=False)
    return s[-1] > 1e-3 * s[0]


def _plan(existing, n_span, lo, size, n_new_min, n_want, rng, n_max):
    """Greedy maximin new points in the box; returns a list of (n,) scaled points.

    existing: the re-used points (those inside the box first, then the others of the fit
    region); the plan ends when there are n_want points in all and the first n_span
    existing ones with the new ones span the box."""
    n = lo.size
    cand = lo + rng.random((max(64, 40 * n), n)) * size
    pts = [np.asarray(p) for p in existing]
    box_pts = pts[:n_span]
    new = []
    while len(new) < n_max and (len(new) < n_new_min or len(pts) < n_want
                                or not _span_ok(box_pts, lo, size)):
        if pts:
            d = np.min(np.linalg.norm((cand[:, None, :] - np.asarray(pts)[None]) / size, axis=2), axis=1)
            j = int(np.argmax(d))
        else:
            j = 0
        new.append(cand[j].copy())
        pts.append(cand[j].copy())
        box_pts.append(cand[j].copy())
        cand = np.delete(cand, j, axis=0)
        if len(cand) == 0:
            break
    return new


def _near_points(run, lo, size, region):
    """Indices of the ok points inside the box [lo, lo + size], and of those outside it
    but within the fit region (the box scaled by ``region`` about its centre)."""
    tol = 1e-12
    c = lo + size / 2
    inbox, near = [], []
    for i, r in enumerate(run.records):
        if r["status"] != "ok":
            continue
        a = np.abs(run.U[i] - c)
        if np.all(a <= size / 2 + tol):
            inbox.append(i)
        elif np.all(a <= region * size / 2 + tol):
            near.append(i)
    return inbox, near


def _solve_sub(fa, gas, lo, size, starts, method):
    """Minimise fa subject to ga <= 1 inside [lo, lo + size]; returns scaled u."""
    from scipy.optimize import minimize

    n = lo.size
    m = len(gas)
    fs = max(abs(fa(lo + 0.5 * size)), 1e-12)  # objective scale for SLSQP's tolerances

    def f(t):
        return fa(lo + t * size) / fs

    def df(t):
        return fa.grad(lo + t * size) * size / fs

    def gvec(t):
        return 1.0 - gas(lo + t * size)

    def gjac(t):
        return -gas.jac(lo + t * size) * size

    bounds = [(0.0, 1.0)] * n
    cands = []
    for t0 in starts:
        cands.append(np.clip(t0, 0, 1))
        try:
            if m:
                if method == "trust-constr":
                    from scipy.optimize import NonlinearConstraint

                    con = NonlinearConstraint(gvec, 0.0, np.inf, jac=gjac)
                    r = minimize(f, t0, jac=df, bounds=bounds, constraints=[con], method="trust-constr",
                                 options={"maxiter": 300, "gtol": 1e-10, "xtol": 1e-12})
                else:
                    r = minimize(f, t0, jac=df, bounds=bounds, method="SLSQP",
                                 constraints=[{"type": "ineq", "fun": gvec, "jac": gjac}],
                                 options={"maxiter": 300, "ftol": 1e-12})
            else:
                r = minimize(f, t0, jac=df, bounds=bounds, method="L-BFGS-B" if method == "SLSQP" else method,
                             options={"maxiter": 300})
            if np.all(np.isfinite(r.x)):
                cands.append(np.clip(r.x, 0, 1))
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):
            pass

    def score(t):
        v = -np.min(gvec(t)) if m else -np.inf  # max_j g~_j - 1
        return v, f(t)

    scored = [(score(t), i, t) for i, t in enumerate(cands)]
    feas = [s for s in scored if s[0][0] <= 1e-6]
    if feas:
        return lo + min(feas, key=lambda s: (s[0][1], s[1]))[2] * size
    # no feasible approximate point: minimise the largest approximate constraint
    t0 = min(scored, key=lambda s: (s[0][0], s[1]))[2]
    z0 = np.append(t0, score(t0)[0])

    def cons_s(z):
        return z[-1] - (-gvec(z[:-1]))

    def jac_s(z):
        return np.hstack([-gjac(z[:-1]), np.ones((m, 1))])

    try:
        r = minimize(lambda z: z[-1] + 1e-6 * f(z[:-1]), z0, method="SLSQP",
                     jac=lambda z: np.append(1e-6 * df(z[:-1]), 1.0),
                     bounds=bounds + [(None, None)],
                     constraints=[{"type": "ineq", "fun": cons_s, "jac": jac_s}],
                     options={"maxiter": 300, "ftol": 1e-12})
        t1 = np.clip(r.x[:-1], 0, 1)
        if score(t1)[0] < score(t0)[0]:
            t0 = t1
    except (ValueError, ArithmeticError, np.linalg.LinAlgError):
        pass
    return lo + t0 * size


def check_options(opts) -> None:
    """Raise a one-line CrossgaugeError naming the first MAMOptions value out of range
    (checked before any evaluation: by minimize_mam, and by the problem file's loader)."""
    if not isinstance(opts, MAMOptions):
        raise CrossgaugeError("options must be a MAMOptions; build one with MAMOptions(max_evals=...)")
    for fo in opts.forms:
        if fo not in FORMS:
            raise CrossgaugeError(f"unknown approximation form {fo!r} in MAMOptions.forms; use names from {FORMS}")
    if opts.fun_estimate not in ("fit", "evaluated"):
        raise CrossgaugeError(f"MAMOptions.fun_estimate {opts.fun_estimate!r}: use 'fit' or 'evaluated'")
    if not (isinstance(opts.noise_margin, (int, float)) and opts.noise_margin >= 0):
        raise CrossgaugeError(f"MAMOptions.noise_margin {opts.noise_margin!r}: give a number >= 0 (sigmas)")
    if not (isinstance(opts.reuse_error, (int, float)) and opts.reuse_error >= 0):
        raise CrossgaugeError(f"MAMOptions.reuse_error {opts.reuse_error!r}: give a number >= 0 (0: no re-use)")
    if not (isinstance(opts.fit_grow, (int, float)) and opts.fit_grow >= 1):
        raise CrossgaugeError(f"MAMOptions.fit_grow {opts.fit_grow!r}: give a number >= 1 (1: no growth)")


def minimize_mam(
    fun: Callable[[np.ndarray], float],
    x0: Sequence[float],
    bounds,
    constraints=(),
    options: MAMOptions | None = None,
    executor: Executor | None = None,
    history: str | os.PathLike | None = None,
    resume: bool = False,
    on_record: Callable[[dict], None] | None = None,
    args: tuple = (),
    callback: Callable | None = None,
) -> MAMResult:
    """Minimise ``fun(x, *args)`` subject to constraints and bounds by MAM.

    fun: callable, x shape (n,) physical units -> float. Must be picklable if an executor
    with processes is used (a module-level function or class instance).
    x0: shape (n,), start point, inside the bounds; evaluated first.
    bounds: n (low, high) pairs or a scipy.optimize.Bounds; finite, low < high. The
    variables are scaled to [0, 1] by them.
    constraints: a callable x -> array (m,) of g_j(x), or a list of callables x -> float;
    each feasible when <= 1 (normalise e.g. stress/allowable). () for none. As scipy gives
    them too (alone or in the list): ``{'type': 'ineq', 'fun': c, 'args': (...)}`` with
    c(x, *args) >= 0 feasible (scalar or array), and ``NonlinearConstraint(c, lb, ub)``
    (each finite lb gives c - lb >= 0, each finite ub gives ub - c >= 0). Each such
    component c_i >= 0 becomes g_i = 1 - c_i(x) / |c_i(x0)| (scale 1 where |c_i(x0)| <
    1e-12), so g_i <= 1 exactly where scipy calls it feasible; ``res.constraints`` holds
    these g_i, ``res.maxcv`` the violation in c's own units. The scipy-style constraints
    are called once more at x0 in this process to fix the scales. MAM counts a point
    feasible when max g <= 1 + ``options.feas_tol``, i.e. c_i >= -feas_tol |c_i(x0)|:
    feas_tol=0 gives scipy's c >= 0 (to the 12 digits g is recorded with; Rosen-Suzuki then
    converges on its optimum, while with the default 1e-3 the best point may sit in that
    band, maxcv <= 1e-3 |c(x0)|). Equalities ('eq' dicts,
    lb == ub) are refused: MAM's sub-problems and move limits need a region to work in.
    options: :class:`MAMOptions` (defaults if None).
    executor: a concurrent.futures.Executor to evaluate each plan concurrently (None:
    in-process, serially). The result does not depend on it.
    history: path of a JSON-lines file; every evaluation is appended and flushed.
    resume: continue the run recorded in ``history``: recorded x are not re-evaluated.
    on_record: called with each evaluation's record (dict: eval, x, f, g, status, message)
    as it is added, e.g. to show progress.
    args: extra positional arguments of fun, as in scipy.
    callback: called once per completed iteration after the box update (not for the one
    the budget cuts short, which ``nit`` counts), as scipy's: with the keyword
    ``intermediate_result`` (a :class:`MAMResult` of the best point so far: x, fun,
    constraints, maxcv, nfev, nit, n_cached, box) if its parameter has that name, else with
    the best x; raising StopIteration
    ends the run (status 4). Not called in an iteration without a successful evaluation.
    Returns a :class:`MAMResult` (status codes in :data:`STATUS`).
    """
    opts = options if options is not None else MAMOptions()
    check_options(opts)
    if not callable(fun):
        raise CrossgaugeError("fun must be callable x -> float; pass a function")
    if resume and history is None:
        raise CrossgaugeError("resume=True needs history=<path of the JSON-lines file>; pass history")
    x0, lb, ub = _check_inputs(x0, bounds)
    if opts.x_resolution is not None:
        r = np.asarray(opts.x_resolution, float).ravel()
        if r.size not in (1, lb.size) or not np.all(np.isfinite(r) & (r > 0)):
            raise CrossgaugeError(
                f"MAMOptions.x_resolution {opts.x_resolution!r}: give one positive value or one per "
                f"variable ({lb.size}), e.g. x_resolution=0.001")
    if callback is not None and not callable(callback):
        raise CrossgaugeError("callback must be callable(intermediate_result); pass a function or None")
    if not isinstance(args, tuple):
        args = (args,)  # scipy's minimize does the same with a single extra argument
    if args:
        fun = _WithArgs(fun, args)
    cons = _ConstraintSet(constraints, x0)
    run = _Run(fun, cons, lb, ub, opts, executor, history, resume, on_record)
    try:
        return _mam(run, x0, opts, _as_new_style(callback))
    finally:
        run.close()


def _as_new_style(callback):
    """scipy's rule: a callback whose parameter is named ``intermediate_result`` gets the
    result object, any other gets the best x."""
    if callback is None:
        return None
    import inspect

    try:
        new_style = "intermediate_result" in inspect.signature(callback).parameters
    except (TypeError, ValueError):  # builtins without a signature
        new_style = False
    if new_style:
        return lambda r: callback(intermediate_result=r)
    return lambda r: callback(np.copy(r.x))


def _maxcv(run: _Run, g):
    """Largest violation in scipy's sense (>= 0, each constraint's own units) of g."""
    return float(max(0.0, np.max((g - 1.0) * run.cons.scales(g.size)))) if g.size else 0.0


def _result(run: _Run, ib, u0, nit, status, size) -> MAMResult:
    """The MAMResult of record ib (None: no successful evaluation) ending with ``status``
    (an ending code 0-4); an infeasible best point turns it into 5 (success False).
    status None: the callback's intermediate result (no status, success, message, history)."""
    common = dict(nfev=len(run.records), nit=nit, n_cached=run.n_cached, box=np.array(size, float))
    if status is None:
        best = run.records[ib]
        g = np.array(best["g"], float)
        return MAMResult(x=np.array(best["x"]), fun=float(best["f"]), constraints=g,
                         maxcv=_maxcv(run, g), **common)
    common["history"] = run.records
    if ib is None:
        return MAMResult(x=run.to_x(u0), fun=float("nan"), constraints=np.array([]), maxcv=float("nan"),
                         status=6, success=False, message=STATUS[6], **common)
    best = run.records[ib]
    g = np.array(best["g"], float)
    maxcv = _maxcv(run, g)
    message = STATUS[status]
    if g.size and np.max(g) > 1 + run.opts.feas_tol:
        message = f"{STATUS[5]} (max g = {np.max(g):.6g}, maxcv = {maxcv:.6g}); {message}"
        status = 5
    return MAMResult(x=np.array(best["x"]), fun=float(best["f"]), constraints=g, maxcv=maxcv, status=status,
                     success=status in (0, 1), message=message, **common)


def _point_weights(run: _Run, fit, d, opts: MAMOptions):
    """Fit weights of records `fit` at distances d (box-side units) from the best point:
    nearer and feasible points weigh more (MAMOptions.weight_distance, weight_infeasible)."""
    viol = np.array([max(0.0, _maxg(run.records[i]) - 1.0) for i in fit])
    w = (1 + d**2) ** (-opts.weight_distance / 2) * np.exp(-opts.weight_infeasible * viol)
    return np.maximum(w / w.max(), 1e-3)  # floor keeps far points from vanishing (rank)


def _mam(run: _Run, x0, opts: MAMOptions, callback=None) -> MAMResult:
    n = run.n
    lb, ub = run.lb, run.ub
    alpha, gamma = positive_map(lb, ub)
    n_want = max(n + 2, math.ceil(opts.plan_factor * (n + 1)))
    quadratic_plan = "quadratic" in opts.forms and n <= opts.quadratic_plan_max_n
    if quadratic_plan:
        n_want = max(n_want, (n + 1) * (n + 2) // 2 + 1)
    max_fit = opts.max_fit_points or max(8, 4 * (n + 1))
    qbias = opts.quadratic_bias if n <= opts.quadratic_plan_max_n else 1.0
    u0 = np.clip((x0 - lb) / (ub - lb), 0.0, 1.0)
    run.evaluate([u0], 0, "start")
    size = np.full(n, float(opts.initial_box))
    ib = _best_index(run, opts.feas_tol)
    centre = run.U[ib].copy() if ib is not None else u0.copy()
    prev_move = None
    last_fit = None
    reuse = False  # the last approximation predicted its optimum well (MAMOptions.reuse_error)
    status, k = 3, 0
    for k in range(1, opts.max_iter + 1):
        remaining = opts.max_evals - len(run.records)
        if remaining <= 0:
            status = 2
            break
        lo, hi = _box(centre, size)
        sz = hi - lo
        region = opts.fit_region
        inbox, near = _near_points(run, lo, sz, region)
        while reuse and len(inbox) + len(near) < n_want and region < opts.fit_region * opts.fit_grow:
            # a good fit: points further out are counted before new ones (MAMOptions.fit_grow)
            region = min(2.0 * region, opts.fit_region * opts.fit_grow)
            inbox, near = _near_points(run, lo, sz, region)
        rng = np.random.default_rng([opts.seed, k])
        n_span = len(inbox) + (len(near) if reuse else 0)
        new = _plan([run.U[i] for i in inbox + near], n_span, lo, sz, opts.min_new_points, n_want,
                    rng, remaining - 1)
        if new:
            run.evaluate(new, k, "plan")
        if len(run.records) >= opts.max_evals:
            status = 2
            break
        ib = _best_index(run, opts.feas_tol)
        inbox, near = _near_points(run, lo, sz, region)
        if ib is None or not inbox:
            # nothing evaluated successfully yet: shrink around the start and try again
            size = np.maximum(size * opts.shrink_bad, 1e-12)
            continue
        ub_best = run.U[ib]
        cand = inbox + near
        dist = [np.linalg.norm((run.U[i] - ub_best) / sz) for i in cand]
        fit = [cand[j] for j in np.argsort(dist, kind="stable")[:max_fit]]
        Uf = np.array([run.U[i] for i in fit])
        w = _point_weights(run, fit, np.linalg.norm((Uf - ub_best) / sz, axis=1), opts)
        cb = lo + sz / 2
        yf = np.array([run.records[i]["f"] for i in fit])
        fa = fit_response(Uf, yf, w, cb, sz, alpha, gamma, opts.forms, qbias, opts.assembly)
        m = run.m or 0
        G = np.array([run.records[i]["g"] for i in fit]).reshape(len(fit), m)
        gas = [fit_response(Uf, G[:, j], w, cb, sz, alpha, gamma, opts.forms, qbias, opts.assembly)
               for j in range(m)]
        last_fit = (fit, Uf, yf, w, cb, sz, fa, gas)
        srng = np.random.default_rng([opts.seed, k, 1])
        starts = [np.clip((ub_best - lo) / sz, 0, 1), np.full(n, 0.5)]
        starts += [srng.random(n) for _ in range(max(0, opts.n_starts - 2))]
        # noise margin: the sub-problem aims at g~_j <= 1 - noise_margin sigma_j, so that the
        # points near the optimum stay feasible under the noise (MAMOptions.noise_margin)
        sub_g = Stack(gas, [opts.noise_margin * ga.noise for ga in gas] if opts.noise_margin > 0 else None)
        u_star = _solve_sub(fa, sub_g, lo, sz, starts[: max(1, opts.n_starts)], opts.subproblem_method)
        u_star = np.clip(u_star, lo, hi)
        # re-use an existing evaluation at exactly this x instead of repeating it
        x_star = tuple(float(v) for v in run.to_x(u_star))
        same = [i for i, r in enumerate(run.records) if tuple(r["x"]) == x_star]
        rec = run.records[same[0]] if same else run.evaluate([u_star], k, "optimum")[0]
        ib = _best_index(run, opts.feas_tol)
        new_centre = run.U[ib].copy() if ib is not None else centre
        on_boundary = bool(np.any(((u_star - lo) < opts.boundary_tol * sz) & (lo > 0))
                           or np.any(((hi - u_star) < opts.boundary_tol * sz) & (hi < 1)))
        if rec["status"] != "ok":
            factor, err = opts.shrink_bad, np.inf
        else:
            ef = abs(fa(u_star) - rec["f"]) / max(abs(rec["f"]), float(np.ptp(yf)), 1e-300)
            eg = max([abs(ga(u_star) - gv) for ga, gv in zip(gas, rec["g"])], default=0.0)
            err = max(ef, eg)
            if err > opts.quality_bad:
                factor = opts.shrink_bad
            elif on_boundary and np.any(new_centre != centre):
                factor = opts.enlarge if err <= opts.quality_good else 1.0
            else:
                factor = opts.shrink_inside
        reuse = (opts.reuse_error > 0 and err <= opts.reuse_error and not quadratic_plan
                 and bool(np.max(size) > opts.min_box))
        if same:
            # the optimum is a point already evaluated: the box would repeat unchanged
            factor = min(factor, opts.shrink_inside)
        move = new_centre - centre
        if np.any(move != 0):
            if prev_move is not None and float(move @ prev_move) < 0:
                factor *= opts.shrink_zigzag
            prev_move = move
        centre = new_centre
        size = np.minimum(size * factor, opts.max_box)
        if callback is not None:
            try:
                callback(_result(run, ib, u0, k, None, size))
            except StopIteration:
                status = 4
                break
        if np.max(size) <= opts.min_box and err <= opts.quality_bad and not on_boundary:
            status = 0
            break
        if np.max(size) <= 0.01 * opts.min_box:
            status = 1
            break
    else:
        k = opts.max_iter
    ib = _best_index(run, opts.feas_tol)
    noise = _noise_estimate(last_fit)
    ib = _safe_best(run, ib, noise, opts, last_fit, alpha, gamma, qbias)
    res = _result(run, ib, u0, k, status, size)
    if ib is not None:
        res.fun_evaluated = res.fun
        res.noise = {"f": noise[0], "g": noise[1]} if noise else None
        if opts.fun_estimate == "fit":
            res.fun = _fitted_fun(run, ib, last_fit, opts, alpha, gamma, qbias)
    return res


def _noise_estimate(last_fit):
    """(sigma_f, [sigma_g_j]) from the final fit's residuals (response units), or None."""
    if last_fit is None:
        return None
    fa, gas = last_fit[6], last_fit[7]
    return float(fa.noise), [float(ga.noise) for ga in gas]


#: candidates, in order of observed f, whose constraints are predicted from their
#: neighbours before the returned point falls back to the observed rule (_safe_best)
SAFE_CANDIDATES = 20


def _safe_best(run, ib, noise, opts, last_fit, alpha, gamma, qbias):
    """The best feasible point whose g_j stay noise_margin sigma_j below the feasibility
    limit (MAMOptions.noise_margin), by its observed g_j and by the g_j predicted at it
    from the other points about it (`_predicted`), if such a point exists.

    Why the prediction too: the lowest observed f among many noisy points near an active
    constraint is the point whose noise made its g look low; its neighbours' fit does not
    carry that point's own noise. Measured (seeds 0-9, one BLAS thread, truly g > 1 /
    g > 1 + feas_tol, the observed rule alone -> both): reciprocal sum 8-D 1e-3, run to
    its budget, 6/1 -> 3/0 (the worst 1.0012 -> 1.0002); welded beam 1e-3 1/0 -> 0/0;
    cantilever 1e-3 8/0 -> 7/0; welded beam 1e-2 0/0 and Rosen-Suzuki 1e-2 1/1 (1.0047,
    half a sigma) either way; the objective there costs at most 0.1 % of f*. The first
    SAFE_CANDIDATES points safe by observation are checked in order of f; where none is
    safe by both, the observed rule stands."""
    if ib is None or noise is None or opts.noise_margin <= 0 or not run.m:
        return ib
    if _maxg(run.records[ib]) > 1 + opts.feas_tol:
        return ib  # no feasible point at all
    lim = 1 + opts.feas_tol - opts.noise_margin * np.asarray(noise[1], float)

    def observed_safe(i):
        r = run.records[i]
        return r["status"] == "ok" and bool(np.all(np.asarray(r["g"], float) <= lim))

    cands = sorted((i for i in range(len(run.records)) if observed_safe(i)),
                   key=lambda i: (run.records[i]["f"], i))
    for i in cands[:SAFE_CANDIDATES]:
        pred = _predicted(run, i, last_fit, opts, alpha, gamma, qbias, "g")
        # within one cross-validation error of the margin: on a noise-free response the
        # prediction misses by its lack of fit, which the margin (from the same tiny
        # residuals) does not cover
        if pred is None or bool(np.all(pred[0] <= lim + pred[1])):
            return i
    return cands[0] if cands else ib


def _fitted_fun(run, ib, last_fit, opts, alpha, gamma, qbias):
    """The objective at point ib predicted from the other points about it
    (MAMOptions.fun_estimate 'fit', `_predicted`); the evaluated f where too few other
    points exist."""
    f_eval = float(run.records[ib]["f"])
    v = _predicted(run, ib, last_fit, opts, alpha, gamma, qbias, "f")
    return f_eval if v is None else float(v[0][0])


def _predicted(run, ib, last_fit, opts, alpha, gamma, qbias, what):
    """(values, cross-validation errors), arrays of f (what 'f': one) or of every g_j (what
    'g') at point ib predicted from the other points about it: the same fit as the last
    iteration's (box of the final size centred on ib, doubled until enough points are near,
    its fit-region points nearest to ib, the same weights and forms), without ib itself;
    None where too few other points exist or a prediction is not finite."""
    if last_fit is None:
        return None
    sz = np.array(last_fit[5], float)
    uc = run.U[ib]
    while True:  # the box doubled until 2n + 2 other points are near (the final box may be far)
        lo = np.clip(uc - sz / 2, 0.0, 1.0 - sz)
        inbox, near = _near_points(run, lo, sz, opts.fit_region)
        cand = [i for i in inbox + near if i != ib]
        if len(cand) >= 2 * run.n + 2 or np.all(sz >= 1.0):
            break
        sz = np.minimum(2 * sz, 1.0)
    if len(cand) < run.n + 2:
        return None
    max_fit = opts.max_fit_points or max(8, 4 * (run.n + 1))
    d = np.array([np.linalg.norm((run.U[i] - uc) / sz) for i in cand])
    order = np.argsort(d, kind="stable")[:max_fit]
    fit = [cand[j] for j in order]
    w = _point_weights(run, fit, d[order], opts)
    U = np.array([run.U[i] for i in fit])
    ys = ([np.array([run.records[i]["f"] for i in fit])] if what == "f" else
          list(np.array([run.records[i]["g"] for i in fit], float).reshape(len(fit), run.m).T))
    fits = [fit_response(U, y, w, lo + sz / 2, sz, alpha, gamma, opts.forms, qbias, opts.assembly) for y in ys]
    v = np.array([a(uc) for a in fits], float)
    if not np.all(np.isfinite(v)):
        return None
    return v, np.array([a.error for a in fits], float)
