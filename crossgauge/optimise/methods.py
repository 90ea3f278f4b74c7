"""One entry for every optimiser: MAM and scipy's, with the same history, resume and
parallel evaluations.

``minimize(fun, x0, bounds, constraints, method=..., options=..., executor=..., history=...,
resume=..., on_record=...)`` runs ``method`` (one of :data:`METHODS`) on the same problem
as :func:`crossgauge.optimise.mam.minimize_mam` takes it (g <= 1 callables, scipy 'ineq'
dicts or ``NonlinearConstraint``), records every evaluation in the same JSON-lines history
(the same record keys; ``kind`` 'start' for x0, 'step' for a scipy method's evaluations,
``iteration`` the method's iteration count when it asked for the point) and returns an
``OptimizeResult`` with the same fields as MAM's (x, fun, constraints, maxcv, nfev, nit,
status, success, message, history, n_cached), so runs of different methods compare.

The scipy methods work in the scaled variables ``u = (x - lb) / (ub - lb)`` in [0, 1]^n
(as MAM does internally: a step means the same fraction of every range), with the bounds
as box bounds, from x0:

* 'cobyqa', 'cobyla', 'slsqp': the constraints as ``1 - g_j(x) >= 0`` (SLSQP with
  finite-difference gradients, step ``fd_step``); initial trust-region radius / rhobeg
  ``initial_step`` (fraction of the ranges);
* 'nelder-mead', 'powell', 'differential-evolution': no constraint interface (or, for
  DE, none that shares an evaluation between f and g), so the exact L1 penalty
  ``f + P sum_j max(0, g_j - 1)`` with ``P = penalty * max(|f(x0)|, 1)``: g is
  normalised (1 at the limit) and a Lagrange multiplier of a normalised constraint is of
  the order of |f|, so P must be several times |f|; 100 keeps the optimum of the penalised
  function the constrained one without making the simplex crawl along the boundary.
  Nelder-Mead's initial simplex is x0 plus ``initial_step`` along each variable.
  Differential evolution ('best1bin', seeded by ``seed``, population ``popsize`` x n,
  x0 its first member, ``updating='deferred'``) evaluates each generation as one batch,
  in parallel through the executor.

Every evaluation counts towards ``max_evals`` once (f and g at the same x are one
evaluation, as in MAM); a repeated x is served from the run's records and not counted.
A failed evaluation (the simulation raised, or gave a non-finite value) is recorded as in
MAM and shown to the method as ``f = max ok f + |spread| + 1``, every ``g = 2``
(infeasible): worse than any point seen, so the method steps back. Resume replays the
deterministic run from the history (the methods are deterministic for a seed), so nothing
is evaluated twice; the executor changes nothing but the wall time.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from scipy.optimize import OptimizeResult

from crossgauge.errors import CrossgaugeError

__all__ = ["METHODS", "DEFAULT_METHOD", "PeerOptions", "minimize", "method_options"]

METHODS = ("mam", "cobyqa", "cobyla", "slsqp", "nelder-mead", "powell", "differential-evolution")
"""Names accepted by :func:`minimize` and ``crossgauge optimise --method``."""

DEFAULT_METHOD = "cobyla"
"""The method of a problem file without ``method``: the benchmark on the crossing problems
themselves (bench/bench_optimisers.py --crossing 100, README "Optimisers") chose it:
within 1 % of the best F0 found in 11 evaluations on opt1 (the next, COBYQA/Nelder-Mead,
36; MAM 81 with the shipped settings) and 37 on opt2 (Powell 7, SLSQP 12): the fewest
summed over both (48; SLSQP 49, Nelder-Mead 53, COBYQA 67, MAM 113)."""


@dataclass(frozen=True)
class PeerOptions:
    """Options of the scipy methods. The first four have MAMOptions' names and meaning, so
    a problem file's [mam] values of them apply to every method."""

    max_evals: int = 300
    """Budget: distinct evaluations (including ones replayed from a history file)."""
    seed: int = 0
    """Seed of differential evolution (the other methods are deterministic)."""
    x_resolution: float | tuple[float, ...] | None = None
    """Evaluated points rounded to multiples of this (physical units), as in MAM."""
    feas_tol: float = 1e-3
    """A point is feasible if max_j g_j <= 1 + feas_tol (the returned best point)."""
    initial_step: float = 0.1
    """First step / trust-region radius, fraction of each range (COBYQA, COBYLA,
    Nelder-Mead): 0.1 is scipy's usual scale on [0, 1] and half MAM's initial box side."""
    penalty: float = 100.0
    """Exact L1 penalty factor (x max(|f(x0)|, 1)) of the penalised methods (module doc)."""
    fd_step: float = 1e-3
    """SLSQP's finite-difference step in scaled units: 0.1 % of each range, above the
    noise of a simulation's last digits and below any feature of interest."""
    popsize: int = 5
    """Differential evolution population = popsize x n: scipy's default 15 would spend a
    budget of 100 evaluations on the first generation of a 4-variable problem."""


def method_options(method: str, values: dict):
    """The options object of `method` from a dict of option values (a problem file's
    [mam] table): MAMOptions for 'mam', else PeerOptions with the keys it shares."""
    from crossgauge.optimise.mam import MAMOptions

    conv = {k: (tuple(v) if isinstance(v, list) else v) for k, v in values.items()}
    if method == "mam":
        return MAMOptions(**conv)
    names = {f.name for f in fields(PeerOptions)}
    return PeerOptions(**{k: v for k, v in conv.items() if k in names})


def _check_method(method) -> str:
    m = str(method).lower()
    if m not in METHODS:
        raise CrossgaugeError(f"unknown method {method!r}: use one of {', '.join(METHODS)}")
    return m


def minimize(fun, x0, bounds, constraints=(), method: str = DEFAULT_METHOD, options=None, executor=None,
             history=None, resume=False, on_record=None, args=(), callback=None) -> OptimizeResult:
    """Minimise ``fun(x, *args)`` subject to constraints and bounds by `method` (module
    docstring). options: MAMOptions for 'mam', PeerOptions for the others (None:
    defaults). callback (scipy methods): called with the best x so far after each of the
    method's iterations; StopIteration ends the run."""
    from crossgauge.optimise.mam import MAMOptions, minimize_mam

    method = _check_method(method)
    if method == "mam":
        return minimize_mam(fun, x0, bounds, constraints, options, executor, history, resume, on_record,
                            args, callback)
    opts = options if options is not None else PeerOptions()
    if isinstance(opts, MAMOptions):  # the shared names carry over
        opts = PeerOptions(**{f.name: getattr(opts, f.name) for f in fields(PeerOptions)
                              if hasattr(opts, f.name)})
    if not isinstance(opts, PeerOptions):
        raise CrossgaugeError("options of a scipy method must be a PeerOptions; build one with "
                              "PeerOptions(max_evals=...)")
    if not (isinstance(opts.max_evals, int) and opts.max_evals >= 1):
        raise CrossgaugeError(f"max_evals {opts.max_evals!r}: give a positive integer")
    return _Peer(fun, x0, bounds, constraints, method, opts, executor, history, resume, on_record, args,
                 callback).run()


class _Budget(Exception):
    """The evaluation budget is spent (raised through scipy's loop)."""


class _Peer:
    """One run of a scipy method through MAM's evaluation bookkeeping (mam._Run)."""

    def __init__(self, fun, x0, bounds, constraints, method, opts, executor, history, resume, on_record,
                 args, callback):
        from crossgauge.optimise.mam import _check_inputs, _ConstraintSet, _Run, _WithArgs

        if resume and history is None:
            raise CrossgaugeError("resume=True needs history=<path of the JSON-lines file>; pass history")
        if not callable(fun):
            raise CrossgaugeError("fun must be callable x -> float; pass a function")
        x0, lb, ub = _check_inputs(x0, bounds)
        if not isinstance(args, tuple):
            args = (args,)
        if args:
            fun = _WithArgs(fun, args)
        self.method, self.opts, self.callback = method, opts, callback
        self.run_ = _Run(fun, _ConstraintSet(constraints, x0), lb, ub, opts, executor, history, resume,
                         on_record)
        self.u0 = (x0 - lb) / (ub - lb)
        self.seen: dict[tuple, dict] = {}
        self.nit = 0
        self.P = None

    # --- evaluations ---------------------------------------------------------------
    def _key(self, u):
        return tuple(float(v) for v in self.run_.to_x(np.clip(u, 0.0, 1.0)))

    def _records(self, us, kind="step"):
        """Records of the scaled points us, evaluating the new ones (in order, as one
        concurrent batch) within the budget; raises _Budget after recording what fits."""
        us = [np.clip(np.asarray(u, float), 0.0, 1.0) for u in us]
        keys = [self._key(u) for u in us]
        new, seen_now = [], set()
        for u, k in zip(us, keys):
            if k not in self.seen and k not in seen_now:
                new.append(u)
                seen_now.add(k)
        room = self.opts.max_evals - len(self.run_.records)
        if new and room > 0:
            for rec in self.run_.evaluate(new[:room], self.nit, kind):
                self.seen[tuple(rec["x"])] = rec
        if len(new) > room:
            raise _Budget
        return [self.seen[k] for k in keys]

    def _fg(self, rec):
        """(f, g) the method sees for a record (a failure: worse than anything seen)."""
        if rec["status"] == "ok":
            return float(rec["f"]), np.asarray(rec["g"], float)
        ok = [r["f"] for r in self.run_.records if r["status"] == "ok"]
        f = (max(ok) + (max(ok) - min(ok)) + 1.0) if ok else 1.0
        return f, np.full(self.run_.m or 0, 2.0)

    def fg(self, u):
        return self._fg(self._records([u])[0])

    def penalised(self, fg):
        f, g = fg
        return f + self.P * float(np.sum(np.maximum(0.0, g - 1.0)))

    # --- the run -------------------------------------------------------------------
    def run(self) -> OptimizeResult:
        from scipy.optimize import differential_evolution, minimize as sp_minimize

        from crossgauge.optimise.mam import _as_new_style

        run, opts, n = self.run_, self.opts, self.run_.n
        message, status = "", 0
        cb_user = _as_new_style(self.callback)
        try:
            f0, _ = self._fg(self._records([self.u0], "start")[0])
            self.P = opts.penalty * max(abs(f0), 1.0)

            def step(*_a, **_k):
                self.nit += 1
                if cb_user is not None:
                    best = self._best()
                    if best is not None:
                        cb_user(OptimizeResult(x=np.array(run.records[best]["x"]), fun=run.records[best]["f"],
                                               nfev=len(run.records), nit=self.nit))

            bounds = [(0.0, 1.0)] * n
            m = run.m or 0
            if self.method == "differential-evolution":
                def batch(func, population):
                    return [self.penalised(self._fg(r)) for r in self._records(list(population))]

                r = differential_evolution(lambda u: self.penalised(self.fg(u)), bounds, x0=self.u0,
                                           seed=opts.seed, popsize=opts.popsize, updating="deferred",
                                           workers=batch, maxiter=10 * opts.max_evals, tol=0.0, atol=0.0,
                                           polish=False, init="latinhypercube", callback=step)
            else:
                kw: dict = {}
                # COBYLA's first simplex steps +rhobeg along each variable, and its bounds are
                # constraints it may step over: from a start on an upper bound (opt2 starts at
                # opt1, on the grinding bounds) every first step leaves the box, is clipped
                # back onto the start, reads no change and COBYLA stops after one evaluation.
                # Such a variable is mirrored (v = 1 - u) so that the step points into the box;
                # starts further inside, and the other methods, see u itself.
                flip = (self.u0 + opts.initial_step > 1.0) & (self.method == "cobyla")
                to_u = lambda v: np.where(flip, 1.0 - np.asarray(v, float), v)  # noqa: E731
                fun = lambda v: self.fg(to_u(v))[0]  # noqa: E731
                if self.method in ("nelder-mead", "powell"):
                    fun = lambda v: self.penalised(self.fg(to_u(v)))  # noqa: E731
                if self.method == "nelder-mead":
                    # x0 plus initial_step along each variable (minus where that leaves [0, 1])
                    h = np.where(self.u0 + opts.initial_step <= 1.0, opts.initial_step, -opts.initial_step)
                    simplex = np.vstack([self.u0, self.u0 + np.diag(h)])
                    kw["options"] = {"maxfev": 10 * opts.max_evals, "initial_simplex": simplex,
                                     "xatol": 1e-9, "fatol": 1e-12}
                elif self.method == "powell":
                    kw["options"] = {"maxfev": 10 * opts.max_evals, "xtol": 1e-9, "ftol": 1e-12}
                elif self.method == "cobyla":
                    kw["options"] = {"maxiter": 10 * opts.max_evals, "rhobeg": opts.initial_step, "tol": 1e-9}
                elif self.method == "cobyqa":
                    kw["options"] = {"maxfev": 10 * opts.max_evals, "initial_tr_radius": opts.initial_step,
                                     "final_tr_radius": 1e-9}
                elif self.method == "slsqp":
                    kw["options"] = {"maxiter": opts.max_evals, "ftol": 1e-12, "eps": opts.fd_step}
                if m and self.method in ("cobyqa", "cobyla", "slsqp"):
                    kw["constraints"] = [{"type": "ineq", "fun": lambda v: 1.0 - self.fg(to_u(v))[1]}]
                x_start = to_u(self.u0)
                name = {"nelder-mead": "Nelder-Mead", "slsqp": "SLSQP"}.get(self.method, self.method.upper())
                if self.method == "powell":
                    name = "Powell"
                import warnings

                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # bounds/constraint notes of the scipy methods
                    r = sp_minimize(fun, x_start, method=name, bounds=bounds, callback=step, **kw)
            message = f"{self.method}: {r.message}"
            status = 0 if r.success else 3
        except _Budget:
            status, message = 2, "evaluation budget (max_evals) spent"
        except StopIteration:
            status, message = 4, "stopped by the callback (StopIteration)"
        finally:
            run.close()
        return self._result(status, message)

    def _best(self):
        from crossgauge.optimise.mam import _best_index

        return _best_index(self.run_, self.opts.feas_tol)

    def _result(self, status, message) -> OptimizeResult:
        from crossgauge.optimise.mam import STATUS, MAMResult, _maxcv

        run = self.run_
        common = dict(nfev=len(run.records), nit=self.nit, n_cached=run.n_cached, history=run.records,
                      method=self.method)
        ib = self._best()
        if ib is None:
            return MAMResult(x=run.to_x(self.u0), fun=float("nan"), constraints=np.array([]), maxcv=float("nan"),
                             status=6, success=False, message=STATUS[6], **common)
        best = run.records[ib]
        g = np.array(best["g"], float)
        maxcv = _maxcv(run, g)
        if g.size and np.max(g) > 1 + self.opts.feas_tol:
            message = f"{STATUS[5]} (max g = {np.max(g):.6g}, maxcv = {maxcv:.6g}); {message}"
            status = 5
        return MAMResult(x=np.array(best["x"]), fun=float(best["f"]), fun_evaluated=float(best["f"]),
                         constraints=g, maxcv=maxcv, status=status, success=status == 0, message=message,
                         **common)

