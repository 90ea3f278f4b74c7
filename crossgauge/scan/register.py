"""Registration of a scan onto the design: coarse from the crossing's own shape, then a
trimmed, robust point-to-plane ICP.

Coarse: the crossing is found in the scan's top view (`locate.py`: the rail tops are
the highest layer of a scene in track; the nose between its flaring wing rails is
matched against the design's running surface over every heading); the best few starts
are refined by a short ICP with shrinking trimming distances (40 -> 10 mm) on the
points near the design (bearers, ballast and other rails drop out), and the one that
fits most points wins. The nose tip, the nose crown rising along x and the flaring wing
rails fix the position along the crossing; an initial transform (`init`) or landmark
pairs replace the coarse search when given.

Fine: point-to-plane Gauss-Newton on the true closest points of the design mesh, with
Tukey biweights on a robust (MAD) residual scale, so that the worn or built-up zones
(residuals of tenths of a mm and more) get no weight and the unworn steel decides.

Trust: the fit is refused (RegistrationError, naming the criterion that failed) when
too few points fit (inlier fraction), when the inlier RMSE is too large, or when the fit
is ill-conditioned (the predicted displacement uncertainty anywhere on the part of the
crossing the scan covers is too large, e.g. a scan of a plain rail length that slides).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import CrossgaugeError
from .io import column_median

HELP = ("give an initial pose with --init FILE (4x4 scan-to-design transform, mm) or "
        "--landmarks FILE (3+ rows: scan x y z, design x y z)")


class RegistrationError(CrossgaugeError):
    """The scan cannot be aligned with the design trustworthily."""


@dataclass
class Registration:
    """Result. transform : (4, 4) scan (mm, after unit scaling) -> design frame (mm)."""

    transform: np.ndarray
    rmse_mm: float
    inlier_fraction: float
    sigma_mm: float
    points_used: int
    uncertainty_mm: float
    method: str
    candidates: list = field(default_factory=list)


def _rot(w: np.ndarray) -> np.ndarray:
    """Rotation matrix of the rotation vector w (rad)."""
    th = float(np.linalg.norm(w))
    if th < 1e-15:
        return np.eye(3)
    k = w / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def apply_transform(T, p):
    """Points p (n, 3) mapped by the 4x4 transform T, float64. einsum, not matmul: an
    (n, 3) @ (3, 3) product goes through BLAS threads and took 2.2 s for 5 M points on a
    loaded 2-core machine, einsum 0.3 s."""
    return np.einsum("ij,kj->ik", p, T[:3, :3]) + T[:3, 3]


def kabsch(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """4x4 rigid transform taking points src (k, 3) onto dst (k, 3), least squares."""
    ms, md = src.mean(0), dst.mean(0)
    U, _, Vt = np.linalg.svd((src - ms).T @ (dst - md))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(Vt.T @ U.T))])
    R = Vt.T @ D @ U.T
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = md - R @ ms
    return T


def _design_cloud(surf, step: float = 4.0) -> np.ndarray:
    """Points (n, 3) of the design's upper surface on a step mm grid (its top view)."""
    gx = surf.gx[:: max(1, int(round(step / surf.dx)))]
    gy = surf.gy[:: max(1, int(round(step / surf.dy)))]
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    Z = surf.height(X.ravel(), Y.ravel())
    ok = np.isfinite(Z)
    return np.column_stack([X.ravel()[ok], Y.ravel()[ok], Z[ok]])


def icp_step(surf, P, T, pivot, weight_fn):
    """One Gauss-Newton step. Returns (new T, residuals (n,), weights (n,), H (6, 6))."""
    Q = apply_transform(T, P)
    d, c, n = surf.closest(Q)
    w = weight_fn(d)
    q = Q - pivot
    J = np.hstack([np.cross(q, n), n])
    Jw = J * w[:, None]
    H = Jw.T @ J
    g = Jw.T @ np.where(w > 0, d, 0.0)  # points without a closest point weigh 0
    if np.sum(w > 0) < 50:
        return T, d, w, H
    delta = -np.linalg.solve(H + 1e-9 * np.trace(H) * np.eye(6), g)
    D = np.eye(4)
    D[:3, :3] = _rot(delta[:3])
    D[:3, 3] = pivot + delta[3:] - D[:3, :3] @ pivot
    return D @ T, d, w, H


def _trim(dmax):
    return lambda d: (np.abs(d) < dmax).astype(float)


def _tukey(c):
    def f(d):
        u = np.clip(np.abs(d) / c, 0.0, 1.0)
        return (1.0 - u * u) ** 2
    return f


def _near_design(Q: np.ndarray, surf, margin: float) -> np.ndarray:
    """Points (design frame) within `margin` mm of the design's bounding box: the
    crossing, not the bearers, ballast, fastenings or other rails around it."""
    return ((Q[:, 0] > surf.gx[0] - margin) & (Q[:, 0] < surf.gx[-1] + margin)
            & (Q[:, 1] > surf.gy[0] - margin) & (Q[:, 1] < surf.gy[-1] + margin)
            & (Q[:, 2] > surf.floor_z - margin) & (Q[:, 2] < surf.z_top + margin))


def register(points: np.ndarray, surf, *, init: np.ndarray | None = None,
             landmarks: np.ndarray | None = None, max_points: int = 25_000,
             min_inlier_fraction: float = 0.5, max_rmse_mm: float = 0.15,
             max_uncertainty_mm: float = 0.03, min_match: float = 0.6,
             candidates: list | None = None, seed: int = 0) -> Registration:
    """Align scan points (n, 3) float64 mm (scan frame) with the design `surf`.

    init : optional 4x4 scan-to-design transform. landmarks : optional (k >= 3, 6) rows
    of scan xyz and design xyz (mm). Without them the start comes from the top view
    (`locate`): a scan whose best match puts less than `min_match` of its overlapping
    rail-top cells on the design's running surface holds no crossing of this design.
    candidates: `locate` results for these (recentred on their median) points, when
    already found. Only points near the design after the start pose take part (the
    crossing, not the track around it). Raises RegistrationError naming the criterion
    that failed.
    """
    rng = np.random.default_rng(seed)
    centre = column_median(points)
    C = np.eye(4)
    C[:3, 3] = -centre  # recentre in float64 before anything else
    P_all = points - centre
    pivot = _design_cloud(surf).mean(0)
    starts = []
    if landmarks is not None:
        lm = np.asarray(landmarks, dtype=float)
        if lm.ndim != 2 or lm.shape[0] < 3 or lm.shape[1] != 6:
            raise RegistrationError("landmarks need 3 or more rows of 6 numbers "
                                    "(scan x y z, design x y z, mm)")
        starts.append(("landmarks", kabsch(lm[:, :3] - centre, lm[:, 3:])))
    elif init is not None:
        starts.append(("init", np.asarray(init, dtype=float) @ np.linalg.inv(C)))
    else:
        from .locate import locate

        cands = candidates if candidates is not None else locate(P_all, surf, seed=seed)
        good = [c for c in cands if c.match >= min_match]
        if not good:
            best = max(cands, key=lambda c: c.match, default=None)
            got = f"{100 * best.match:.0f} %" if best is not None else "none"
            raise RegistrationError(
                f"no crossing of this design found in the scan: at best {got} of the scan's "
                f"rail-top cells over the design lie on its running surface (need "
                f"{100 * min_match:.0f} %): is this a scan of this crossing, in these units "
                f"(--units)? Else {HELP}")
        starts += [(c.name, c.transform) for c in good]
    # the starts are judged, and the ICP subsamples drawn, on a random 500 000 points:
    # enough for 25 000 near the crossing when half the scan or more is clutter
    P_pick = (P_all[np.sort(rng.choice(len(P_all), 500_000, replace=False))]
              if len(P_all) > 500_000 else P_all)
    results = []
    for name, T in starts:
        Q = apply_transform(T, P_pick)
        near = np.flatnonzero(_near_design(Q, surf, 60.0))
        if len(near) < 200:
            results.append([0.0, name, T])
            continue
        coarse = P_pick[near[rng.choice(len(near), min(len(near), 3_000), replace=False)]]
        for dmax in (40.0, 20.0, 10.0):
            for _ in range(4):
                T, d, w, _ = icp_step(surf, coarse, T, pivot, _trim(dmax))
        # the number of points that fit, not their share: a start that crops less
        # of the scan must not win by fitting a smaller piece
        results.append([float(np.mean(np.abs(d) < 2.0)) * len(near), name, T])
    results.sort(key=lambda r: -r[0])
    best = results[0]
    T = best[2]
    near = np.flatnonzero(_near_design(apply_transform(T, P_pick), surf, 20.0))
    if len(near) < 200:
        raise RegistrationError(
            f"registration not trustworthy: only {len(near)} scan points lie on the design "
            f"after the start pose: is this a scan of this crossing? {HELP}")
    P_near = P_pick[near]
    sub = P_near[rng.choice(len(P_near), min(len(P_near), max_points), replace=False)]
    coarse = sub[: min(len(sub), 3_000)]
    for dmax in (5.0, 2.0, 1.0):
        for _ in range(4):
            T, d, w, _ = icp_step(surf, coarse, T, pivot, _trim(dmax))
    name = best[1]
    # Fine: robust scale from the inliers, Tukey weights, on the large subsample.
    D = _design_cloud(surf)
    sigma = 0.05
    H = np.zeros((6, 6))
    for it in range(15):
        c = max(4.685 * sigma, 0.03)
        T_new, d, w, H = icp_step(surf, sub, T, pivot, _tukey(c if it > 2 else 1.0))
        inl = np.abs(d) < c
        if inl.sum() > 10:
            sigma = max(1.4826 * float(np.median(np.abs(d[inl] - np.median(d[inl])))), 0.005)
        step = np.abs(apply_transform(T_new, D[::50]) - apply_transform(T, D[::50])).max()
        T = T_new
        if step < 2e-4 and it > 4:
            break
    Q = apply_transform(T, sub)
    d = surf.signed_distance(Q)
    in_x = (Q[:, 0] > surf.gx[0]) & (Q[:, 0] < surf.gx[-1])
    inl = np.abs(d) < max(3.0 * sigma, 0.05)
    frac = float(inl.sum() / max(in_x.sum(), 1)) if in_x.any() else 0.0
    rmse = float(np.sqrt(np.mean(d[inl] ** 2))) if inl.any() else float("inf")
    # Parameter covariance sigma^2 H^-1 (H from the Tukey-weighted last step), mapped
    # to displacements at the corners of the part of the footprint the scan covers
    # (deviations are measured there only; a partial scan is not judged by the far end).
    unc = float("inf")
    try:
        cov = sigma**2 * np.linalg.inv(H)
        xa, xb = ((float(Q[inl, 0].min()), float(Q[inl, 0].max())) if inl.sum() > 10
                  else (surf.gx[0], surf.gx[-1]))
        corners = np.array([[x, y, 0.0] for x in (xa, xb)
                            for y in (surf.gy[0], surf.gy[-1])]) - pivot
        worst = 0.0
        for q in corners:
            J = np.hstack([-_skew(q), np.eye(3)])  # d(displacement)/d(params)
            worst = max(worst, float(np.sqrt(max(np.max(np.linalg.eigvalsh(J @ cov @ J.T)), 0.0))))
        unc = worst
    except np.linalg.LinAlgError:
        pass
    T_full = T @ C
    reg = Registration(transform=T_full, rmse_mm=rmse, inlier_fraction=frac,
                       sigma_mm=sigma, points_used=len(sub), uncertainty_mm=unc,
                       method=name, candidates=[(r[1], round(r[0], 4)) for r in results])
    if frac < min_inlier_fraction:
        raise RegistrationError(
            f"registration not trustworthy: inlier fraction {frac:.2f} is below "
            f"{min_inlier_fraction:.2f} (only {100 * frac:.0f} % of the scan points over the "
            f"design lie within {max(3.0 * sigma, 0.05):.2f} mm of it): is this scan of this "
            f"crossing, in these units (--units)? Else {HELP}")
    if rmse > max_rmse_mm:
        raise RegistrationError(
            f"registration not trustworthy: inlier RMSE {rmse:.3f} mm is above the limit "
            f"{max_rmse_mm} mm: is this a scan of this crossing, in these units (--units), with "
            f"a scanner noise under {max_rmse_mm} mm? Else {HELP}")
    if not np.isfinite(unc) or unc > max_uncertainty_mm:
        raise RegistrationError(
            f"registration not trustworthy: the scan does not fix the crossing's position "
            f"(uncertainty {unc:.3f} mm > {max_uncertainty_mm} mm from {int(inl.sum())} points "
            f"scattered by {rmse:.3f} mm about the design: the uncertainty falls with the "
            f"scatter and as 1/sqrt of the points; scan more densely or with less noise, and "
            f"the nose tip and the wing rails' flare): {HELP}")
    return reg


def _skew(q):
    return np.array([[0, -q[2], q[1]], [q[2], 0, -q[0]], [-q[1], q[0], 0]])


def pose_error(T_reg: np.ndarray, T_truth_design_to_scan: np.ndarray, surf) -> tuple[float, float]:
    """(largest displacement mm over the design footprint, rotation angle deg) of
    T_reg @ T_truth, which is the identity for a perfect registration."""
    E = T_reg @ T_truth_design_to_scan
    ang = np.degrees(np.arccos(np.clip((np.trace(E[:3, :3]) - 1) / 2, -1, 1)))
    D = _design_cloud(surf, step=20.0)
    disp = np.linalg.norm(apply_transform(E, D) - D, axis=1).max()
    return float(disp), float(ang)
