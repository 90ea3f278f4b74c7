"""Mid-range approximations for the Multipoint Approximation Method (MAM).

Every response (the objective and each constraint) is approximated inside the current
box by one of a small family of *intrinsically linear* forms: forms that become linear
in their coefficients after a fixed transformation of the variables and/or the response,
so that each one is fitted by ordinary weighted linear least squares.

Variables. The optimiser works in scaled variables ``u`` in [0, 1]^n (``u = (x - lb) /
(ub - lb)``). Two kinds of derived variables feed the forms:

* local ``t = (u - centre) / size``: the position inside the box, about [-0.5, 0.5];
  used by the linear, exponential, inverse and quadratic forms (good conditioning).
* positive ``p = alpha + gamma * u``: if every lower bound of variable i is > 0 then
  ``p_i = x_i / ub_i`` (the physical variable, rescaled: the multiplicative and
  reciprocal forms keep their physical meaning, e.g. a stress 6M/(b h^2) is exactly
  multiplicative), otherwise the shifted ``p_i = 1 + u_i`` in [1, 2]. Used by the
  multiplicative and reciprocal-variable forms, which need p > 0.

Responses. Forms that transform the response (log for multiplicative/exponential,
reciprocal for inverse) need y > 0: when some fitted y <= 0 the response is shifted,
``y' = y + s`` with ``s = -min(y) + max(ptp(y), 1e-8 (1 + |min y|))`` so y' lies in
[ptp, 2 ptp]; the model returns ``y' - s``.

The forms (coefficients a_0..a_n; ``n + 1`` of them, the separable quadratic ``2n + 1``,
the quadratic ``(n+1)(n+2)/2``):

=============  ==========================================  ==========================
name           model                                        linear after
=============  ==========================================  ==========================
linear         a0 + sum a_i t_i                             --
reciprocal     a0 + sum a_i / p_i                           variables 1/p
multiplicative a0 * prod p_i ** a_i                          log y, log p
exponential    exp(a0 + sum a_i t_i)                        log y
inverse        1 / (a0 + sum a_i t_i)                       1 / y
separable      a0 + sum a_i t_i + sum b_i t_i^2             -- (curvature per variable)
quadratic      a0 + sum a_i t_i + sum_{i<=j} a_ij t_i t_j   -- (only if enough points)
=============  ==========================================  ==========================

Fitting. Weighted least squares in the transformed space. The point weights ``w`` come
from the optimiser (points near the current best and feasible points weigh more). For a
transformed response ``z = T(y)`` each weight is multiplied by ``(dy/dz)^2`` (``y'^2`` for
log, ``y'^4`` for reciprocal): to first order this makes the transformed fit minimise the
weighted squared error of *y*, not of *T(y)*, so the forms are compared on equal terms.

Form selection: by the **weighted leave-one-out cross-validation error** (PRESS) in the
original response units, ``sqrt(sum w_i (y_i - yhat_(-i))^2 / sum w_i)``, where
``yhat_(-i)`` is the prediction at point i of the form fitted without point i (computed
exactly from the hat matrix, no refits: ``z_i - e_i / (1 - h_ii)``, back-transformed). A
form is only a candidate if there are at least ``ncoef + 1`` points and its design matrix
has full rank; ties go to the earlier (simpler) form in the table. With
``quadratic_bias`` < 1, a non-quadratic form beats a candidate quadratic only if its error
is below ``quadratic_bias`` times the quadratic's (few points make PRESS unreliable). If no form can be
cross-validated (too few points), the linear form is used with its plain weighted
residual as its error (minimum-norm solution if under-determined).

The separable quadratic (2n + 1 coefficients) gives each variable its own curvature
without the n(n-1)/2 cross terms: for n >= 4 the full quadratic needs more points than a
box holds, and with only monotone forms left a smooth interior optimum is approached by
box moves alone (Hartmann-6: bench/bench_optimisers.py, README).

Optionally (``assembly``) the candidate forms are also combined by regression into an
:class:`Assembly` (Polynkin and Toropov 2012), which replaces the best single form where
its error is lower. Every fit also carries ``resid``, its residual RMS with the degrees
of freedom removed, and ``noise``, the smallest ``resid`` of all the candidate forms fitted
to the same points: MAM's estimate of the response's noise. Why the smallest: a form's
residual is noise plus what the form misses (lack of fit); the selected form is the best
predictor, not necessarily the one that misses least, and with 10 variables and a curved
response (the cantilever's tip deflection) its residual was mostly lack of fit, 0.03-0.1
against a noise of 0.001, so the noise margin built on it kept every sub-problem optimum
7-20 % inside the constraint, behind the best point already found. The smallest residual
is the closest to the noise alone (it still holds the least lack of fit, so it errs on the
safe side) (noisy cantilever 75 -> 68 evaluations to 1 %, welded beam 1e-2 now within
1 % in 2 of 3 seeds, every returned point still truly feasible: bench/bench_optimisers.py).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, replace

import numpy as np

__all__ = ["FORMS", "LEGACY_FORMS", "Approximation", "Assembly", "Stack", "fit_response", "positive_map"]

#: Names of the available forms, in the tie-breaking order (simplest first).
FORMS = ("linear", "reciprocal", "multiplicative", "exponential", "inverse", "separable", "quadratic")

#: The forms before the separable quadratic was added (the path of the shipped opt1/opt2
#: runs: their problem files name these in [mam] forms).
LEGACY_FORMS = ("linear", "reciprocal", "multiplicative", "exponential", "inverse", "quadratic")

# (variable kind, response transform) of each form
_SPEC = {
    "linear": ("local", "identity"),
    "reciprocal": ("recip_pos", "identity"),
    "multiplicative": ("log_pos", "log"),
    "exponential": ("local", "log"),
    "inverse": ("local", "recip"),
    "separable": ("sep", "identity"),
    "quadratic": ("quad", "identity"),
}


def positive_map(lb: np.ndarray, ub: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Affine map ``p = alpha + gamma * u`` to strictly positive variables.

    lb, ub: shape (n,), physical bounds. Returns (alpha, gamma), each shape (n,).
    Where lb_i > 0, p_i = x_i / ub_i (physical ratio); otherwise p_i = 1 + u_i.
    """
    lb = np.asarray(lb, float)
    ub = np.asarray(ub, float)
    phys = lb > 0
    alpha = np.where(phys, lb / np.where(phys, ub, 1.0), 1.0)
    gamma = np.where(phys, (ub - lb) / np.where(phys, ub, 1.0), 1.0)
    return alpha, gamma


def _n_coef(form: str, n: int) -> int:
    if form == "quadratic":
        return (n + 1) * (n + 2) // 2
    return 2 * n + 1 if form == "separable" else n + 1


@dataclass(frozen=True)
class Approximation:
    """One fitted mid-range approximation of one response.

    Attributes: ``form`` (name from :data:`FORMS`), ``coef`` (shape (ncoef,)), ``shift``
    (response shift s, response units), ``error`` (selection error, response units:
    weighted LOO-CV RMS, or plain weighted residual RMS if ``cv`` is False), ``cv``,
    and the variable maps ``centre``, ``size`` (box, scaled units, shape (n,)),
    ``alpha``, ``gamma`` (positive-variable map, shape (n,)); ``resid`` (response units):
    the weighted RMS of the fit's own residuals with the degrees of freedom taken out,
    ``sqrt(sum w r^2 / sum w * m / (m - ncoef))``, an estimate of the response's noise
    (plus what the form misses); ``noise`` (response units): the smallest ``resid`` of the
    candidate forms fitted to the same points, the noise estimate MAM's margins use.
    """

    form: str
    coef: np.ndarray
    shift: float
    error: float
    cv: bool
    centre: np.ndarray
    size: np.ndarray
    alpha: np.ndarray
    gamma: np.ndarray
    resid: float = 0.0
    noise: float = 0.0

    # --- basis -----------------------------------------------------------------------
    def _phi(self, u: np.ndarray) -> np.ndarray:
        """Basis row(s) without the constant; u shape (n,) or (m, n)."""
        return _basis(_SPEC[self.form][0], u, self.centre, self.size, self.alpha, self.gamma)

    def __call__(self, u: np.ndarray) -> float:
        """Model value at one scaled point u, shape (n,); response units."""
        return self.at(self._phi(np.asarray(u, float)))

    def grad(self, u: np.ndarray) -> np.ndarray:
        """Gradient d model / d u at one scaled point u; shape (n,)."""
        u = np.asarray(u, float)
        kind, resp = _SPEC[self.form]
        a = self.coef[1:]
        n = u.size
        if kind == "local":
            dz = a / self.size
        elif kind == "log_pos":
            p = self.alpha + self.gamma * u
            dz = a * self.gamma / p
        elif kind == "recip_pos":
            p = self.alpha + self.gamma * u
            dz = -a * self.gamma / p**2
        elif kind == "sep":
            t = (u - self.centre) / self.size
            dz = (a[:n] + 2.0 * a[n:] * t) / self.size
        else:  # quad
            t = (u - self.centre) / self.size
            dz = a[:n].copy()
            k = n
            for i in range(n):
                for j in range(i, n):
                    c = a[k]
                    dz[i] += c * t[j]
                    dz[j] += c * t[i]
                    k += 1
            dz = dz / self.size
        if resp == "identity":
            return dz
        z = self.coef[0] + self._phi(u) @ a
        if resp == "log":
            dy = np.exp(min(z, 700.0))
        else:
            dy = -1.0 / _safe_z(z) ** 2
        return dy * dz

    def at(self, phi: np.ndarray) -> float:
        """Model value from the basis row phi = self._phi(u) (Stack shares it)."""
        return float(_back(_SPEC[self.form][1], self.coef[0] + phi @ self.coef[1:], self.shift))


def _basis_key(a):
    """What a basis row depends on: the variable kind and the maps (None: not shared)."""
    if not isinstance(a, Approximation):
        return None
    return (_SPEC[a.form][0],) + tuple(getattr(a, k).tobytes() for k in ("centre", "size", "alpha", "gamma"))


class Stack:
    """Approximations of several responses, each raised by a margin (response units),
    evaluated together: the sub-problem solver asks for every constraint at once some 10^5
    times a run. A basis row is computed once per variable kind and maps (linear,
    exponential and inverse share theirs), then each response takes its own dot product,
    so the values are each approximation's own, bit for bit. An Assembly is evaluated
    alone."""

    def __init__(self, approximations, margins=None):
        self.items = list(approximations)
        self.margins = np.zeros(len(self.items)) if margins is None else np.asarray(margins, float)
        groups: dict = {}
        self.alone = []
        for j, a in enumerate(self.items):
            key = _basis_key(a)
            if key is None:
                self.alone.append(j)
            else:
                groups.setdefault(key, []).append(j)
        self.groups = [(self.items[idx[0]], idx) for idx in groups.values()]

    def __len__(self) -> int:
        return len(self.items)

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """Values (m,) at the scaled point u (n,), margins added."""
        u = np.asarray(u, float)
        out = np.empty(len(self.items))
        for lead, idx in self.groups:
            phi = lead._phi(u)
            for j in idx:
                out[j] = self.items[j].at(phi)
        for j in self.alone:
            out[j] = self.items[j](u)
        return out + self.margins

    def jac(self, u: np.ndarray) -> np.ndarray:
        """Gradients (m, n) at the scaled point u (n,)."""
        u = np.asarray(u, float)
        return np.array([a.grad(u) for a in self.items]).reshape(len(self.items), u.size)


@functools.lru_cache(maxsize=None)
def _pairs(n: int):
    """np.triu_indices(n), once per n: the sub-problem solvers evaluate a quadratic form
    some 10^5 times per run, and building the indices was a third of that time."""
    return np.triu_indices(n)


def _basis(kind, u, centre, size, alpha, gamma):
    if kind == "local":
        return (u - centre) / size
    if kind == "log_pos":
        return np.log(alpha + gamma * u)
    if kind == "recip_pos":
        return 1.0 / (alpha + gamma * u)
    t = (u - centre) / size
    if kind == "sep":
        return np.hstack([t, t**2])
    t2 = np.atleast_2d(t)
    iu, ju = _pairs(t2.shape[1])
    out = np.hstack([t2, t2[:, iu] * t2[:, ju]])
    return out[0] if t.ndim == 1 else out


def _safe_z(z):
    # keep the inverse form finite if the sub-problem solver probes where a0 + a.t -> 0
    if np.ndim(z) == 0:  # one point (the sub-problems): no array round trip
        z = float(z)
        return z if abs(z) >= 1e-12 else (-1e-12 if z < 0 else 1e-12)
    z = np.asarray(z, float)
    return np.where(np.abs(z) < 1e-12, np.where(z < 0, -1e-12, 1e-12), z)


def _back(resp: str, z, shift: float):
    if resp == "identity":
        return z
    if resp == "log":
        return np.exp(np.minimum(z, 700.0)) - shift
    return 1.0 / _safe_z(z) - shift


def _shift_for(y: np.ndarray) -> float:
    lo = float(np.min(y))
    if lo > 0:
        return 0.0
    return -lo + max(float(np.ptp(y)), 1e-8 * (1.0 + abs(lo)))


def fit_response(
    u: np.ndarray,
    y: np.ndarray,
    w: np.ndarray,
    centre: np.ndarray,
    size: np.ndarray,
    alpha: np.ndarray,
    gamma: np.ndarray,
    forms: tuple[str, ...] = FORMS,
    quadratic_bias: float = 1.0,
    assembly: bool = False,
) -> Approximation:
    """Fit every candidate form to one response and return the best one.

    u: shape (m, n), scaled points; y: shape (m,), response values (finite); w: shape
    (m,), non-negative point weights; centre, size: shape (n,), the box (scaled units,
    size > 0); alpha, gamma: shape (n,), from :func:`positive_map`. ``forms``: names
    to try, in tie-breaking order. ``quadratic_bias`` in (0, 1]: the other forms' errors
    are divided by it when the quadratic is a candidate (1: plain comparison). Returns the
    :class:`Approximation` with the smallest (so biased) weighted LOO-CV error (see the
    module docstring). ``assembly``: also try the regression assembly of the candidate
    forms (:class:`Assembly`) and return it where its error is lower than the best form's.
    """
    u = np.asarray(u, float)
    y = np.asarray(y, float)
    w = np.asarray(w, float)
    m, n = u.shape
    wsum = float(np.sum(w))
    fits: list[Approximation] = []
    loo: list[np.ndarray] = []  # each fit's leave-one-out predictions (for the assembly)
    for form in forms:
        ncoef = _n_coef(form, n)
        if m < ncoef + 1:
            continue
        kind, resp = _SPEC[form]
        shift = 0.0 if resp == "identity" else _shift_for(y)
        yp = y + shift
        if resp == "identity":
            z, dydz2 = y, np.ones(m)
        elif resp == "log":
            z, dydz2 = np.log(yp), yp**2
        else:
            z, dydz2 = 1.0 / yp, yp**4
        phi = _basis(kind, u, centre, size, alpha, gamma)
        X = np.hstack([np.ones((m, 1)), phi])
        if not np.all(np.isfinite(X)):
            continue
        we = w * dydz2
        # normalise weights so their scale (y'^4 can be huge or tiny) does not matter
        we = we / np.max(we)
        sw = np.sqrt(we)
        A = X * sw[:, None]
        b = z * sw
        q, r = np.linalg.qr(A)
        diag = np.abs(np.diag(r))
        if diag.min() <= 1e-10 * max(diag.max(), 1e-300):
            continue  # rank deficient: this form cannot be identified from these points
        coef = np.linalg.solve(r, q.T @ b)
        h = np.sum(q**2, axis=1)
        if np.max(h) > 1 - 1e-9:
            continue  # a point fitted exactly: its LOO residual is undefined
        # LOO residuals in the weighted transformed space, mapped back to z units
        e = (b - A @ coef) / (1.0 - h)
        z_loo = z - e / np.where(sw > 0, sw, 1.0)
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            y_loo = _back(resp, z_loo, shift)
        if not np.all(np.isfinite(y_loo)):
            continue
        err = _sig(float(np.sqrt(np.sum(w * (y - y_loo) ** 2) / wsum)))
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            r = y - _back(resp, X @ coef, shift)
        resid = _sig(float(np.sqrt(np.sum(w * r**2) / wsum * m / (m - ncoef)))) if np.all(np.isfinite(r)) else err
        fits.append(Approximation(form, _sig(coef), shift, err, True, centre, size, alpha, gamma, resid))
        loo.append(y_loo)
    has_quad = any(a.form == "quadratic" for a in fits)
    best: Approximation | None = None
    best_e = np.inf
    for a in fits:
        e = a.error if (a.form == "quadratic" or not has_quad) else a.error / quadratic_bias
        if best is None or e < best_e * (1 - 1e-12):
            best, best_e = a, e
    if best is not None:
        noise = min(a.resid for a in fits)
        if assembly and len(fits) >= 2:
            asm = _assemble(fits, np.array(loo).T, y, w)
            if asm is not None and asm.error < best.error * (1 - 1e-12):
                return replace(asm, noise=noise)
        return replace(best, noise=noise)
    # too few points for cross-validation: linear, plain residual, minimum-norm
    X = np.hstack([np.ones((m, 1)), _basis("local", u, centre, size, alpha, gamma)])
    sw = np.sqrt(w / np.max(w))
    coef, *_ = np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)
    err = _sig(float(np.sqrt(np.sum(w * (y - X @ coef) ** 2) / wsum)))
    return Approximation("linear", _sig(coef), 0.0, err, False, centre, size, alpha, gamma)


@dataclass(frozen=True)
class Assembly:
    """A mid-range metamodel assembly (Polynkin and Toropov 2012): a linear combination
    ``sum_k b_k F_k(u)`` of the fitted forms F_k, b_k >= 0, the weights found by weighted
    linear regression. The b_k are fitted to the forms' leave-one-out predictions
    (stacked regression, Breiman 1996: a weight fitted on the forms' own fitted values
    would favour the most flexible form), non-negative so that the assembly stays a blend
    of forms, not an extrapolation of their differences. ``error``: the weighted RMS of
    ``y - sum b_k yhat_(-i),k`` (response units, slightly optimistic: the b_k were fitted
    to the same LOO predictions); ``resid``: the weighted blend of the parts' resid;
    ``noise``: as for :class:`Approximation` (the smallest resid of the forms)."""

    parts: tuple
    weights: np.ndarray
    error: float
    resid: float
    noise: float = 0.0
    form: str = "assembly"
    cv: bool = True

    def __call__(self, u):
        return float(sum(b * a(u) for a, b in zip(self.parts, self.weights)))

    def grad(self, u):
        return sum(b * a.grad(u) for a, b in zip(self.parts, self.weights))


def _assemble(fits, Y, y, w):
    """The :class:`Assembly` of fits (Y: (m, k) their LOO predictions), or None."""
    from scipy.optimize import nnls

    sw = np.sqrt(w / np.max(w))
    try:
        b, _ = nnls(Y * sw[:, None], y * sw)
    except (ValueError, RuntimeError):
        return None
    keep = b > 1e-9 * max(float(b.sum()), 1e-300)
    if keep.sum() < 2:
        return None  # one form alone: the single-form selection covers it
    b = _sig(b)
    err = _sig(float(np.sqrt(np.sum(w * (y - Y @ b) ** 2) / np.sum(w))))
    parts = tuple(f for f, k in zip(fits, keep) if k)
    bk = b[keep]
    resid = _sig(float(np.sum(bk * np.array([p.resid for p in parts])) / max(float(bk.sum()), 1e-300)))
    return Assembly(parts, bk, err, resid)


#: significant digits of fitted coefficients and CV errors
FIT_DIGITS = 10


def _sig(a):
    """a (float or array) rounded to FIT_DIGITS significant digits. Why: LAPACK's QR and
    solve round the last bits differently under other BLAS kernels and CPUs; a sub-problem
    built from identical coefficients has the identical optimum, so the optimiser's path
    (and with MAMOptions.x_resolution its evaluated points) is the same everywhere. 1e-10
    relative is far below any response's noise."""
    if np.ndim(a) == 0:
        return float(f"{float(a):.{FIT_DIGITS}g}")
    return np.array([float(f"{v:.{FIT_DIGITS}g}") for v in np.ravel(a)]).reshape(np.shape(a))
