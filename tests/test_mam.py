"""MAM against outside truth: closed-form optima, Rosenbrock's (1, 1), the cantilever
beam's optimum solved independently by scipy SLSQP; robustness, resume, executors."""

from __future__ import annotations

import json
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from scipy.optimize import minimize

from crossgauge.errors import CrossgaugeError
from crossgauge.optimise import MAMOptions, make_executor, minimize_mam
from crossgauge.optimise.testproblems import CantileverBeam, QuadraticLinear, ReciprocalSum, Rosenbrock


def test_quadratic_linear_closed_form():
    p = QuadraticLinear()
    r = minimize_mam(p, p.x0, p.bounds, p.constraints, MAMOptions(max_evals=300))
    # closed form x* = (1.5, 0.5), f* = 0.5; tolerance 1e-2 in x (box resolution 1e-3 of 3)
    assert r.success, r.message
    np.testing.assert_allclose(r.x, [1.5, 0.5], atol=1e-2)
    assert abs(r.fun - 0.5) < 1e-2
    assert r.constraints[0] <= 1 + 1e-3


def test_constraints_as_list_of_callables_same_result():
    p = QuadraticLinear()
    opts = MAMOptions(max_evals=60)
    a = minimize_mam(p, p.x0, p.bounds, p.constraints, opts)
    b = minimize_mam(p, p.x0, p.bounds, [lambda x: (x[0] + x[1]) / 2.0], opts)
    np.testing.assert_array_equal(a.x, b.x)


def test_rosenbrock_reaches_1_1():
    p = Rosenbrock(2)
    r = minimize_mam(p, p.x0, p.bounds, options=MAMOptions(max_evals=400))
    assert np.linalg.norm(r.x - 1.0) < 1e-2, (r.x, r.nfev, r.message)


def test_noisy_rosenbrock_gets_close():
    # additive noise std 1e-3 on f: stated bar, within 0.35 of (1, 1) and true f < 0.05
    p = Rosenbrock(2, noise=1e-3, seed=3)
    r = minimize_mam(p, p.x0, p.bounds, options=MAMOptions(max_evals=400))
    assert np.linalg.norm(r.x - 1.0) < 0.35, r.x
    assert p.exact(r.x) < 0.05


def _slsqp_cantilever(p):
    best = None
    for x0 in (p.x0, np.array([3.0] * 5 + [60.0] * 5)):
        res = minimize(lambda x: p.exact(x) / 6e4, x0, method="SLSQP", bounds=p.bounds,
                       constraints=[{"type": "ineq", "fun": lambda x: 1 - p.exact_constraints(x)}],
                       options={"ftol": 1e-14, "maxiter": 1000})
        if res.success and (best is None or res.fun < best.fun):
            best = res
    return best.fun * 6e4


def test_cantilever_matches_independent_slsqp():
    p = CantileverBeam()
    v_ref = _slsqp_cantilever(p)
    assert abs(v_ref - p.f_opt) < 0.05  # the docstring's figure is this solution
    r = minimize_mam(p, p.x0, p.bounds, p.constraints, MAMOptions(max_evals=600))
    # within 0.5 % of the SLSQP volume and feasible to 1e-3
    assert abs(r.fun - v_ref) / v_ref < 5e-3, (r.fun, v_ref)
    assert np.max(p.exact_constraints(r.x)) <= 1 + 1e-3


class Flaky:
    """Quadratic that fails (raises) in one region and returns NaN in another."""

    def __call__(self, x):
        if x[0] > 2.5:
            raise RuntimeError("solver diverged")
        if x[1] > 2.5:
            return float("nan")
        return float((x[0] - 2.0) ** 2 + (x[1] - 1.0) ** 2)


def test_failed_evaluations_are_tolerated():
    p = QuadraticLinear()
    r = minimize_mam(Flaky(), [2.4, 2.4], p.bounds, p.constraints,
                     MAMOptions(max_evals=150, initial_box=0.4))
    st = {h["status"] for h in r.history}
    assert "failed" in st and "nonfinite" in st
    np.testing.assert_allclose(r.x, [1.5, 0.5], atol=2e-2)


class Counting:
    """Wraps a problem; counts calls, raises KeyboardInterrupt after `stop` calls."""

    def __init__(self, p, stop=None):
        self.p, self.stop, self.calls = p, stop, []

    def __call__(self, x):
        self.calls.append(tuple(x))
        if self.stop is not None and len(self.calls) > self.stop:
            raise KeyboardInterrupt
        return self.p(x)


def test_history_resume_without_repeats(tmp_path):
    p = Rosenbrock(2, noise=1e-3)
    opts = MAMOptions(max_evals=120)
    full_path = tmp_path / "full.jsonl"
    full = minimize_mam(p, p.x0, p.bounds, options=opts, history=full_path)
    part_path = tmp_path / "part.jsonl"
    f1 = Counting(p, stop=37)
    with pytest.raises(KeyboardInterrupt):
        minimize_mam(f1, p.x0, p.bounds, options=opts, history=part_path)
    assert len(part_path.read_text().splitlines()) == 37
    f2 = Counting(p)
    res = minimize_mam(f2, p.x0, p.bounds, options=opts, history=part_path, resume=True)
    done = f1.calls[:37]
    assert not set(done) & set(f2.calls)  # nothing evaluated twice
    assert len(set(f2.calls)) == len(f2.calls) == full.nfev - 37
    assert res.n_cached == 37
    np.testing.assert_array_equal(res.x, full.x)
    assert res.fun == full.fun and res.nfev == full.nfev and res.nit == full.nit
    assert part_path.read_bytes() == full_path.read_bytes()
    rec = json.loads(full_path.read_text().splitlines()[0])
    assert set(rec) >= {"x", "f", "g", "iteration", "status"}


def test_existing_history_without_resume_is_an_error(tmp_path):
    p = QuadraticLinear()
    h = tmp_path / "h.jsonl"
    h.write_text("")
    with pytest.raises(CrossgaugeError):
        minimize_mam(p, p.x0, p.bounds, p.constraints, history=h)


def test_deterministic_history_bytes(tmp_path):
    p = CantileverBeam(noise=1e-3)
    opts = MAMOptions(max_evals=60)
    minimize_mam(p, p.x0, p.bounds, p.constraints, opts, history=tmp_path / "a")
    minimize_mam(p, p.x0, p.bounds, p.constraints, opts, history=tmp_path / "b")
    assert (tmp_path / "a").read_bytes() == (tmp_path / "b").read_bytes()


def test_process_pool_same_result():
    p = CantileverBeam(noise=1e-3)
    opts = MAMOptions(max_evals=80)
    a = minimize_mam(p, p.x0, p.bounds, p.constraints, opts)
    with ProcessPoolExecutor(2) as ex:
        b = minimize_mam(p, p.x0, p.bounds, p.constraints, opts, executor=ex)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.history == b.history


def test_make_executor_serial_and_pool():
    p = QuadraticLinear()
    opts = MAMOptions(max_evals=40)
    a = minimize_mam(p, p.x0, p.bounds, p.constraints, opts)
    with make_executor(None, None) as ex:
        b = minimize_mam(p, p.x0, p.bounds, p.constraints, opts, executor=ex)
    with make_executor(2, None) as ex:
        c = minimize_mam(p, p.x0, p.bounds, p.constraints, opts, executor=ex)
    assert a.history == b.history == c.history


def test_dask_local_cluster_same_result():
    distributed = pytest.importorskip("distributed")
    p = QuadraticLinear()
    opts = MAMOptions(max_evals=40)
    a = minimize_mam(p, p.x0, p.bounds, p.constraints, opts)
    cluster = distributed.LocalCluster(n_workers=1, processes=False, dashboard_address=None)
    try:
        with make_executor(None, cluster.scheduler_address) as ex:
            b = minimize_mam(p, p.x0, p.bounds, p.constraints, opts, executor=ex)
    finally:
        cluster.close()
    assert a.history == b.history


@pytest.mark.parametrize(
    "x0,bounds",
    [
        ([0.5], [(0, 1), (0, 1)]),  # shape mismatch
        ([5.0, 0.5], [(0, 1), (0, 1)]),  # outside bounds
        ([0.5, 0.5], [(1, 0), (0, 1)]),  # low > high
        ([0.5, 0.5], [(0, np.inf), (0, 1)]),  # infinite
        ([0.5, 0.5], [0, 1, 2]),  # not pairs
    ],
)
def test_user_errors(x0, bounds):
    with pytest.raises(CrossgaugeError):
        minimize_mam(lambda x: float(np.sum(x)), x0, bounds)


def test_quadratic_form_recovers_exact_quadratic():
    # y = 1 + 2 t1 - 3 t2 + 0.5 t1^2 - 1.5 t1 t2 + 4 t2^2 in local t = (u - c) / s: the
    # weighted least-squares fit must return these coefficients (basis 1, t, t_i t_j i<=j)
    from crossgauge.optimise.approximation import fit_response

    rng = np.random.default_rng(7)
    c, s = np.array([0.4, 0.6]), np.array([0.2, 0.3])
    u = c + (rng.random((9, 2)) - 0.5) * s
    t = (u - c) / s
    y = 1 + 2 * t[:, 0] - 3 * t[:, 1] + 0.5 * t[:, 0] ** 2 - 1.5 * t[:, 0] * t[:, 1] + 4 * t[:, 1] ** 2
    a = fit_response(u, y, rng.random(9) + 0.5, c, s, np.ones(2), np.ones(2), ("linear", "quadratic"))
    assert a.form == "quadratic" and a.cv
    np.testing.assert_allclose(a.coef, [1, 2, -3, 0.5, -1.5, 4], atol=1e-9)
    # gradient against the analytic one at a point, d/du = (d/dt) / s
    u0 = np.array([0.45, 0.5])
    t0 = (u0 - c) / s
    g = np.array([2 + t0[0] - 1.5 * t0[1], -3 - 1.5 * t0[0] + 8 * t0[1]]) / s
    np.testing.assert_allclose(a.grad(u0), g, rtol=1e-9)


def test_fit_region_reuses_points_around_the_box():
    # re-using the points around the box needs fewer new plan points per iteration
    p = Rosenbrock(2)
    per_iter = {}
    for region in (1.0, 3.0):
        r = minimize_mam(p, p.x0, p.bounds, options=MAMOptions(max_evals=60, fit_region=region))
        per_iter[region] = sum(h["kind"] == "plan" for h in r.history) / r.nit
    assert per_iter[3.0] < 0.7 * per_iter[1.0], per_iter


def test_reuse_after_good_fit_reaches_closed_form_optimum_sooner():
    # minimise sum x_i subject to mean(1/x_i) <= 1 on [0.25, 4]^8 (ReciprocalSum): by the
    # AM-HM inequality sum x >= n^2 / sum(1/x) >= n, so x* = (1, ..., 1), f* = n = 8.
    # After a good approximation the fit-region points count towards the plan's span
    # (MAMOptions.reuse_error): moves need fewer than n + 1 new points, so 1 % of f* is
    # reached with fewer evaluations than when the in-box points alone must span the box.
    p = ReciprocalSum(8)
    n = p.n

    def first_within_1pct(reuse_error):
        r = minimize_mam(p, p.x0, p.bounds, p.constraints, MAMOptions(max_evals=60, reuse_error=reuse_error))
        hit = next(i + 1 for i, h in enumerate(r.history)
                   if h["g"][0] <= 1 + 1e-3 and h["f"] <= 1.01 * n)
        return r, hit

    r, hit = first_within_1pct(0.05)
    np.testing.assert_allclose(r.x, 1.0, atol=0.05)
    assert abs(r.fun - n) < 0.01 * n and r.constraints[0] <= 1 + 1e-3
    _, hit_in_box = first_within_1pct(0.0)
    assert hit < hit_in_box, (hit, hit_in_box)


def test_fit_grow_reaches_cantilever_optimum_with_fewer_evaluations():
    # Vanderplaats' stepped cantilever, noise-free: V* = 65 419.66 cm^3 (SLSQP from 10
    # starts to ftol 1e-14, the book's ~65 400; testproblems.CantileverBeam). Its stresses
    # and aspect ratios are exactly multiplicative, so after a good approximation the
    # points further out predict well: growing the fit region (MAMOptions.fit_grow) counts
    # them instead of new plan points, and 1 % of V* (feasible) comes sooner.
    p = CantileverBeam()

    def run(grow):
        r = minimize_mam(p, p.x0, p.bounds, p.constraints, MAMOptions(max_evals=90, fit_grow=grow))
        hit = next((i + 1 for i, h in enumerate(r.history)
                    if max(h["g"]) <= 1 + 1e-3 and h["f"] <= 1.01 * p.f_opt), None)
        return r, hit

    r, hit = run(4.0)
    _, hit_plain = run(1.0)
    assert hit is not None and hit_plain is not None and hit < hit_plain, (hit, hit_plain)
    assert abs(r.fun_evaluated - p.f_opt) < 0.005 * p.f_opt and max(r.constraints) <= 1 + 1e-3
    with pytest.raises(CrossgaugeError, match="fit_grow"):
        minimize_mam(p, p.x0, p.bounds, p.constraints, MAMOptions(fit_grow=0.5))


def test_noise_estimate_is_the_noise_not_the_lack_of_fit():
    # a response no form reproduces exactly (an exponential of a quadratic) plus Gaussian
    # noise of known sigma: Approximation.noise, the smallest residual of the forms fitted,
    # estimates sigma; the residual of a form that misses the curvature is far larger
    from crossgauge.optimise.approximation import fit_response

    rng = np.random.default_rng(3)
    sigma, n, m = 0.01, 4, 80
    c, s = np.full(n, 0.5), np.full(n, 0.4)
    u = c + (rng.random((m, n)) - 0.5) * s
    t = (u - c) / s
    y = np.exp(0.3 * t.sum(axis=1)) + 2.0 * (t**2).sum(axis=1) + sigma * rng.standard_normal(m)
    a = fit_response(u, y, np.ones(m), c, s, np.ones(n), np.ones(n))
    assert 0.7 * sigma < a.noise < 1.4 * sigma, a.noise
    lin = fit_response(u, y, np.ones(m), c, s, np.ones(n), np.ones(n), ("linear",))
    assert lin.resid > 10 * sigma and lin.noise == lin.resid


def _evals_to_optimum(bias, seed, budget=150, tol=0.01):
    """Evaluations until noisy Rosenbrock (1e-3) is within tol of its analytic optimum
    f* = 0 (true f), or None within the budget."""
    p = Rosenbrock(2, noise=1e-3, seed=seed)
    true_f = []

    def f(x):
        true_f.append(p.exact(x))
        return p(x)

    minimize_mam(f, p.x0, p.bounds, options=MAMOptions(max_evals=budget, quadratic_bias=bias, seed=seed))
    return next((i + 1 for i, v in enumerate(true_f) if v - p.f_opt <= tol), None)


def test_mam_reaches_noisy_rosenbrock_optimum_over_seeds():
    # noisy Rosenbrock (1e-3) over 8 seeds: a noisy optimiser's single path depends on the
    # last bits of its least-squares solves and on each noise draw, so the property is
    # asserted over seeds. Measured (3 OpenBLAS kernels, before and after the fit
    # coefficients were rounded to 10 digits): the default (quadratic_bias 0.2) reached
    # f* to 0.01 in 7/8 seeds, medians 84.5-89 evaluations; plain selection (1.0) 6/8 to 8/8,
    # medians 90.5-96.5: which of the two reaches more often on one set of seeds flips with such
    # details, so only the default's reach is asserted here.
    from crossgauge.optimise.approximation import fit_response

    runs = [_evals_to_optimum(0.2, s) for s in range(8)]
    reached = sum(v is not None for v in runs)
    median = float(np.median([v if v is not None else np.inf for v in runs]))
    assert reached >= 6 and median <= 110, runs
    # selection: a nearly linear response gives the linear form by plain PRESS, the
    # quadratic (which contains it, same gradient) with the bias
    rng = np.random.default_rng(1)
    c, s = np.array([0.5, 0.5]), np.array([0.2, 0.2])
    u = c + (rng.random((10, 2)) - 0.5) * s
    y = 1 + 2 * u[:, 0] - u[:, 1] + 1e-3 * rng.standard_normal(10)
    assert fit_response(u, y, np.ones(10), c, s, np.ones(2), np.ones(2), ("linear", "quadratic"),
                        quadratic_bias=1.0).form == "linear"
    a = fit_response(u, y, np.ones(10), c, s, np.ones(2), np.ones(2), ("linear", "quadratic"),
                     quadratic_bias=0.2)
    assert a.form == "quadratic" and abs(a.grad(c)[0] - 2) < 0.1


_KERNEL_RUN = """
import sys
from crossgauge.optimise.mam import MAMOptions, minimize_mam
from crossgauge.optimise.testproblems import Rosenbrock
p = Rosenbrock(2, noise=1e-3, seed=0)
res = minimize_mam(p, p.x0, p.bounds, options=MAMOptions(max_evals=60, x_resolution={res}),
                   history=sys.argv[1])
"""


def test_x_resolution_gives_the_same_path_under_other_blas_kernels(tmp_path):
    # OpenBLAS kernels round the least-squares fits differently (Sandybridge and Haswell
    # differ from the 8th evaluation of this run on without x_resolution); rounding every
    # evaluated point to the resolution makes the histories byte-identical.
    import os
    import subprocess
    import sys

    resolution = 1e-6
    out = {}
    for core in ("Haswell", "Sandybridge"):
        env = {**os.environ, "OPENBLAS_CORETYPE": core}
        h = tmp_path / f"{core}.jsonl"
        subprocess.run([sys.executable, "-c", _KERNEL_RUN.format(res=resolution), str(h)], env=env,
                       check=True, timeout=300)
        out[core] = h.read_bytes()
        for line in h.read_text().splitlines():
            x = np.array(json.loads(line)["x"])
            np.testing.assert_allclose(x / resolution, np.round(x / resolution), atol=1e-6)
    assert out["Haswell"] == out["Sandybridge"]


# --- scipy's face: OptimizeResult, scipy-style constraints, args, callback -------------


def _rs_f(x):
    """Rosen-Suzuki (Schittkowski 1981, Hock-Schittkowski problem 43): published optimum
    x* = (0, 1, 2, -1), f* = -44, all three constraints active."""
    return x[0] ** 2 + x[1] ** 2 + 2 * x[2] ** 2 + x[3] ** 2 - 5 * x[0] - 5 * x[1] - 21 * x[2] + 7 * x[3]


def _rs_q(x):
    """The three constraint functions of Rosen-Suzuki, feasible when q <= (8, 10, 5)."""
    return np.array([x[0] ** 2 + x[1] ** 2 + x[2] ** 2 + x[3] ** 2 + x[0] - x[1] + x[2] - x[3],
                     x[0] ** 2 + 2 * x[1] ** 2 + x[2] ** 2 + 2 * x[3] ** 2 - x[0] - x[3],
                     2 * x[0] ** 2 + x[1] ** 2 + x[2] ** 2 + 2 * x[0] - x[1] - x[3]])


_RS_UB = np.array([8.0, 10.0, 5.0])
_RS_BOUNDS = [(-3.0, 3.0)] * 4
_RS_X0 = np.zeros(4)  # feasible start, c(x0) = (8, 10, 5)


def _rs_c(x, i):
    """Constraint i in scipy's 'ineq' form, c_i(x) >= 0."""
    return _RS_UB[i] - _rs_q(x)[i]


@pytest.mark.parametrize("form", ["dicts", "nonlinear_ub", "nonlinear_lb"])
def test_rosen_suzuki_scipy_constraints_reach_published_optimum(form):
    from scipy.optimize import NonlinearConstraint, OptimizeResult

    cons = {
        "dicts": [{"type": "ineq", "fun": _rs_c, "args": (i,)} for i in range(3)],
        "nonlinear_ub": NonlinearConstraint(_rs_q, -np.inf, _RS_UB),
        "nonlinear_lb": [NonlinearConstraint(lambda x: _RS_UB - _rs_q(x), 0.0, np.inf)],
    }[form]
    # feas_tol 0: feasible exactly where scipy says so (c >= 0); measured: converged at
    # 159 evaluations, within 1 % of f* after 52
    r = minimize_mam(_rs_f, _RS_X0, _RS_BOUNDS, cons, MAMOptions(max_evals=300, feas_tol=0.0))
    assert isinstance(r, OptimizeResult)
    assert r.success and r.status == 0, r.message
    np.testing.assert_allclose(r.x, [0.0, 1.0, 2.0, -1.0], atol=1e-3)
    assert abs(r.fun + 44.0) < 1e-3
    # g is recorded to 12 significant digits (the history's rounding), so feasibility holds
    # to ~1e-12 |c(x0)|
    assert r.maxcv == 0.0 and np.all(_rs_q(r.x) <= _RS_UB + 1e-9)
    # works where scipy's result does: indexing, attributes, keys
    assert r["x"] is r.x and r["fun"] == r.fun and r["nfev"] == r.nfev == len(r.history)
    assert {"x", "fun", "nfev", "nit", "status", "success", "message", "maxcv"} <= set(r.keys())
    assert isinstance(r.status, int) and r.constraints.shape == (3,)


def test_maxcv_is_in_the_constraints_own_units():
    # default feas_tol 1e-3 on g = 1 - c / |c(x0)|: a best point may violate c_i by up to
    # 1e-3 |c_i(x0)| = 1e-3 (8, 10, 5); maxcv is that violation of c, as scipy measures it
    cons = [{"type": "ineq", "fun": _rs_c, "args": (i,)} for i in range(3)]
    r = minimize_mam(_rs_f, _RS_X0, _RS_BOUNDS, cons, MAMOptions(max_evals=100))
    violation = np.max(np.maximum(0.0, _rs_q(r.x) - _RS_UB))
    assert abs(r.maxcv - violation) <= 1e-9 * 8
    assert r.maxcv <= 1e-3 * 10 + 1e-12
    assert abs(r.fun + 44.0) < 0.44  # within 1 % of f*


def test_scipy_dicts_give_the_same_run_as_g_callables():
    # the documented map g_i = 1 - c_i(x) / |c_i(x0)|, written by hand, gives the same path
    opts = MAMOptions(max_evals=60)
    a = minimize_mam(_rs_f, _RS_X0, _RS_BOUNDS, [{"type": "ineq", "fun": _rs_c, "args": (i,)} for i in range(3)],
                     opts)
    scale = np.abs(_RS_UB - _rs_q(_RS_X0))
    b = minimize_mam(_rs_f, _RS_X0, _RS_BOUNDS, lambda x: 1.0 - (_RS_UB - _rs_q(x)) / scale, opts)
    assert [h["x"] for h in a.history] == [h["x"] for h in b.history]
    assert [h["f"] for h in a.history] == [h["f"] for h in b.history]


@pytest.mark.parametrize("cons", [lambda x: [1.9], {"type": "ineq", "fun": lambda x: -0.9}])
def test_infeasible_problem_reports_failure(cons):
    # g = 1.9 everywhere (c = -0.9): no feasible point exists; maxcv 0.9 either way
    p = QuadraticLinear()
    r = minimize_mam(p, p.x0, p.bounds, [cons] if isinstance(cons, dict) else cons, MAMOptions(max_evals=40))
    assert not r.success and r.status == 5
    assert "no feasible point" in r.message
    assert abs(r.maxcv - 0.9) < 1e-9


@pytest.mark.parametrize(
    "cons",
    [{"type": "eq", "fun": lambda x: x[0] - 1}, {"type": "ineq"}, "g <= 1",
     "nlc_equality"],
)
def test_unsupported_constraints_are_refused(cons):
    from scipy.optimize import NonlinearConstraint

    if cons == "nlc_equality":
        cons = NonlinearConstraint(lambda x: x[0], 1.0, 1.0)
    p = QuadraticLinear()
    with pytest.raises(CrossgaugeError):
        minimize_mam(p, p.x0, p.bounds, [cons])


def test_args_reach_fun():
    # f(x, a, w) = w sum (x - a)^2: closed-form minimum x = a, f = 0
    a = np.array([0.3, -0.7])

    def f(x, centre, weight):
        return weight * float(np.sum((x - centre) ** 2))

    r = minimize_mam(f, [1.0, 1.0], [(-2, 2), (-2, 2)], args=(a, 3.0), options=MAMOptions(max_evals=150))
    np.testing.assert_allclose(r.x, a, atol=1e-2)
    assert r.success and r.fun < 1e-3


def test_callback_each_iteration_and_stop_iteration():
    from scipy.optimize import OptimizeResult

    p = QuadraticLinear()
    seen = []

    def cb(intermediate_result):
        seen.append(intermediate_result)
        if len(seen) == 4:
            raise StopIteration

    r = minimize_mam(p, p.x0, p.bounds, p.constraints, MAMOptions(max_evals=200), callback=cb)
    assert len(seen) == 4 and r.nit == 4
    assert r.status == 4 and not r.success and "callback" in r.message
    assert all(isinstance(s, OptimizeResult) for s in seen)
    assert [s.nit for s in seen] == [1, 2, 3, 4]
    # best so far: feasible, never worse; the last one is the returned point
    assert all(s.maxcv == 0.0 for s in seen) and all(b.fun <= a.fun for a, b in zip(seen, seen[1:]))
    np.testing.assert_array_equal(seen[-1].x, r.x)
    # the old style callback(xk) gets the point; a callback does not change the path
    xs = []
    # (30: below the ~59 evaluations this problem converges in, so the budget ends the run)
    full = minimize_mam(p, p.x0, p.bounds, p.constraints, MAMOptions(max_evals=30), callback=xs.append)
    plain = minimize_mam(p, p.x0, p.bounds, p.constraints, MAMOptions(max_evals=30))
    # the budget ends the run inside iteration nit (counted, not completed): no call for it
    assert full.status == 2 and len(xs) == full.nit - 1
    assert isinstance(xs[0], np.ndarray) and xs[0].shape == (2,)
    assert full.history == plain.history
