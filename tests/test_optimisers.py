"""MAM's newer parts (separable quadratic form, regression assembly, noise margin, fitted
fun) and the scipy methods behind `crossgauge.optimise.methods.minimize`, against
published optima and closed forms; history, resume and workers for a scipy method."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from crossgauge.errors import CrossgaugeError
from crossgauge.optimise.approximation import fit_response, positive_map
from crossgauge.optimise.mam import MAMOptions
from crossgauge.optimise.methods import METHODS, PeerOptions, minimize
from crossgauge.optimise.testproblems import Branin, Hartmann, ReciprocalSum, RosenSuzuki, WeldedBeam


def test_separable_form_recovers_an_exact_separable_quadratic():
    # y = 1 + 2 t1 - 3 t2 + 0.5 t3 + 4 t1^2 + 0 t2^2 - 2 t3^2 in the box's local variables
    rng = np.random.default_rng(0)
    n, m = 3, 12
    centre, size = np.full(n, 0.5), np.full(n, 0.4)
    u = centre + (rng.random((m, n)) - 0.5) * size
    t = (u - centre) / size
    y = 1 + t @ [2.0, -3.0, 0.5] + t**2 @ [4.0, 0.0, -2.0]
    a, g = positive_map(np.zeros(n), np.ones(n))
    fit = fit_response(u, y, np.ones(m), centre, size, a, g, forms=("linear", "separable"))
    assert fit.form == "separable"
    np.testing.assert_allclose(fit.coef, [1, 2, -3, 0.5, 4, 0, -2], atol=1e-8)
    # gradient against the analytic one, d/du = (a_i + 2 b_i t_i) / size_i
    u1 = np.array([0.45, 0.6, 0.52])
    t1 = (u1 - centre) / size
    np.testing.assert_allclose(fit.grad(u1), (np.array([2.0, -3, 0.5]) + 2 * np.array([4.0, 0, -2]) * t1) / size,
                               rtol=1e-8)
    assert fit.resid < 1e-8  # exact data: the noise estimate is nil


def test_assembly_blends_forms_where_neither_alone_fits():
    # y = 5 u1 + 2 / p2 is linear in u1 and reciprocal in u2: the regression assembly of
    # the two fitted forms has a lower CV error than either form alone
    rng = np.random.default_rng(1)
    n, m = 2, 14
    centre, size = np.full(n, 0.5), np.full(n, 0.8)
    u = centre + (rng.random((m, n)) - 0.5) * size
    a, g = positive_map(np.zeros(n), np.ones(n))
    p = a + g * u
    y = 5 * u[:, 0] + 2.0 / p[:, 1]
    single = fit_response(u, y, np.ones(m), centre, size, a, g, forms=("linear", "reciprocal"))
    both = fit_response(u, y, np.ones(m), centre, size, a, g, forms=("linear", "reciprocal"), assembly=True)
    assert both.form == "assembly" and both.error < single.error
    assert np.all(both.weights > 0)


@pytest.mark.parametrize("prob, tol", [(Hartmann(6), 1e-3), (Branin(), 1e-4)])
def test_mam_reaches_published_optima_of_smooth_problems(prob, tol):
    # Hartmann-6 f* = -3.32237, Branin f* = 0.397887 (Dixon and Szegoe 1978)
    r = minimize(prob, prob.x0, prob.bounds, method="mam", options=MAMOptions(max_evals=200))
    assert r.success, r.message
    assert abs(prob.exact(r.x) - prob.f_opt) < tol * max(1.0, abs(prob.f_opt))


def test_welded_beam_published_optimum_without_noise():
    # Deb (2000): f* = 1.724852 at (0.205730, 3.470489, 9.036624, 0.205730)
    p = WeldedBeam()
    r = minimize(p, p.x0, p.bounds, p.constraints, method="mam", options=MAMOptions(max_evals=300, feas_tol=0.0))
    assert r.success, r.message
    assert abs(r.fun - p.f_opt) < 2e-3 * p.f_opt
    np.testing.assert_allclose(r.x, p.x_opt, rtol=2e-2)


def test_noise_margin_keeps_the_returned_point_truly_feasible_and_fun_unbiased():
    # welded beam with noise 1e-3 on f and every g: with the margin the returned point is
    # feasible without the noise in every seed, within 1 % of f*, and res.fun (the fit's
    # prediction) is within 3 noise sigma of the true value there, not the lucky low value
    for seed in (0, 1, 2):
        p = WeldedBeam(noise=1e-3, seed=seed)
        r = minimize(p, p.x0, p.bounds, p.constraints, method="mam",
                     options=MAMOptions(max_evals=200, seed=seed))
        assert np.max(p.exact_constraints(r.x)) <= 1.0
        assert p.exact(r.x) <= 1.01 * p.f_opt
        sigma = 1e-3 * p.f_scale
        assert abs(r.fun - p.exact(r.x)) < 3 * sigma
        assert r.noise["f"] == pytest.approx(sigma, rel=0.6)  # estimated from the residuals
        assert r.fun_evaluated == pytest.approx(p(r.x), rel=1e-11)  # as recorded (12 digits)


def test_returned_point_is_truly_feasible_when_many_noisy_points_crowd_the_constraint():
    # min sum x_i subject to mean(1/x_i) <= 1 (8-D, noise 1e-3 on g): x* = 1, f* = 8 by the
    # AM-HM inequality. Run to its budget, MAM ends with many points whose observed g sits
    # within the noise of 1: the one of lowest f is the one its noise flattered (seed 1's
    # observed 0.9989 was truly 1.0012 when only the observed g kept the margin). The
    # returned point must hold the true constraint to feas_tol, within 1 % of f*.
    for seed in (1, 4):
        p = ReciprocalSum(8, noise=1e-3, seed=seed)
        r = minimize(p, p.x0, p.bounds, p.constraints, method="mam", options=MAMOptions(max_evals=200, seed=seed))
        assert np.max(p.exact_constraints(r.x)) <= 1 + 1e-3, seed
        assert abs(p.exact(r.x) - 8.0) <= 0.01 * 8.0, seed


def test_zero_margin_and_evaluated_fun_are_the_plain_rule():
    p = RosenSuzuki(noise=1e-2, seed=0)
    r = minimize(p, p.x0, p.bounds, p.constraints, method="mam",
                 options=MAMOptions(max_evals=120, noise_margin=0.0, fun_estimate="evaluated"))
    ok = [h for h in r.history if h["status"] == "ok" and max(h["g"]) <= 1 + 1e-3]
    assert r.fun == min(h["f"] for h in ok) == r.fun_evaluated


@pytest.mark.parametrize("method", ["cobyqa", "cobyla"])
def test_scipy_methods_reach_rosen_suzuki(method):
    # Hock-Schittkowski 43: f* = -44 at (0, 1, 2, -1)
    p = RosenSuzuki()
    r = minimize(p, p.x0, p.bounds, p.constraints, method=method, options=PeerOptions(max_evals=200))
    assert r.success and abs(r.fun + 44.0) < 0.05, r.message
    assert r.nfev == len(r.history) <= 200 and r.history[0]["kind"] == "start"
    assert r.maxcv <= 1e-3 * 10  # feas_tol of the normalised g, in the constraint's units


@pytest.mark.parametrize("method", ["cobyla", "cobyqa", "slsqp"])
def test_a_start_on_the_upper_bounds_moves_into_the_box(method):
    """An infeasible start on the upper bound of every variable (opt2 starts at opt1, on
    its grinding bounds, outside its band): the method still reaches the closed-form
    optimum inside, f = (x-1)^2 + (y-2)^2 with x + y <= 3.5 on [0, 3]^2: (1, 2), f* = 0."""
    r = minimize(lambda x: (x[0] - 1.0) ** 2 + (x[1] - 2.0) ** 2, [3.0, 3.0], [(0.0, 3.0), (0.0, 3.0)],
                 [lambda x: (x[0] + x[1]) / 3.5], method=method, options=PeerOptions(max_evals=120))
    assert r.nfev > 3 and np.allclose(r.x, [1.0, 2.0], atol=2e-2), (r.nfev, r.x, r.message)


def _history_of(tmp_path, name, method, executor=None, budget=40, resume=False, stop=None):
    p = WeldedBeam(noise=1e-3, seed=3)
    fun = p if stop is None else _Stopping(p, stop)
    path = tmp_path / f"{name}.jsonl"
    try:
        minimize(fun, p.x0, p.bounds, p.constraints, method=method, executor=executor, history=path,
                 resume=resume, options=PeerOptions(max_evals=budget, seed=5))
    except KeyboardInterrupt:
        pass
    return path


class _Stopping:
    """The problem's objective, interrupted (KeyboardInterrupt) at call `stop`."""

    def __init__(self, p, stop):
        self.p, self.stop, self.calls = p, stop, 0

    def __call__(self, x):
        self.calls += 1
        if self.calls == self.stop:
            raise KeyboardInterrupt
        return self.p(x)


@pytest.mark.parametrize("method", ["cobyqa", "differential-evolution"])
def test_scipy_method_resume_and_workers_give_the_same_history(tmp_path, method):
    full = _history_of(tmp_path, "full", method).read_bytes()
    assert len(full.splitlines()) == 40
    cut = _history_of(tmp_path, "cut", method, stop=15)
    assert len(cut.read_text().splitlines()) == 14
    _history_of(tmp_path, "cut", method, resume=True)
    assert cut.read_bytes() == full
    with ProcessPoolExecutor(2) as ex:
        assert _history_of(tmp_path, "pool", method, executor=ex).read_bytes() == full


def test_unknown_method_is_refused():
    p = Branin()
    with pytest.raises(CrossgaugeError, match="unknown method"):
        minimize(p, p.x0, p.bounds, method="newton")
    assert "mam" in METHODS and "cobyqa" in METHODS
