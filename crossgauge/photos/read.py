"""Reading a photo of a seated template: the gap between its working edge and the rail.

Pipeline (one photo): markers (cv2.aruco, DICT_4X4_250) -> which template (ids 4(n-1)..)
-> camera: a calibration (calibrate-camera), or a nominal phone camera (26 mm equivalent)
whose radial distortion k1 is fitted with the plane to the photo's own marker corners
-> plate-plane homography (plate (y, z) mm -> image) from the marker corners -> tilt
(the plate normal against the optical axis) -> image profiles across the edge: every
COLUMN_MM along the plate, grey levels sampled every SAMPLE_MM in z from above the edge
to below it through the homography and the lens model (no full rectified image: only the
strip around the edge is resampled) -> a blurred two-edge model fitted per profile.

The model: plate (level P + P' (z - z_e)) above z_e, the lit gap (level G) between, rail
(level R + R' (z - z_r)) below z_r, each step blurred by a Gaussian of sigma (the photo's
blur, mm): with S_e = S((z - z_e)/sigma), S_r = S((z_r - z)/sigma), S the normal CDF,
    I(z) = G (1 - S_e - S_r) + (P + P' (z - z_e)) S_e + (R + R' (z - z_r)) S_r
(the slopes take up uneven light and rust across the profile). The blur is isotropic in
the image (px): its sigma_px, a straight line along the plate (defocus follows the plate's
distance), is fitted to the edges of the wide gaps (the bridges over the flangeways, deep
voids), and each profile's sigma in mm follows from the plate-plane metric of the
homography and the lens and the edge's slope (_spread_mm_per_px); it is then scaled to the
photo's contact steps (the median blur of the contact model fitted to the profiles whose
gap reads below half the blur). With sigma and the gap brightness G(y) known every profile
is fitted for z_e and z_r with P and R free (variable projection: P, R by linear least
squares inside a damped Gauss-Newton on z_e, z_r). A gap narrower than the blur shows only
as the step narrowing (the blurred two-edge profile's second moment is sigma^2 - kappa
gap^2, kappa = (G - P)(G - R)/(P - R)^2), so gaps below UNRESOLVED blurs are read as the
signed squared gap q of least residual (q < 0: a step wider than the blur), which noise
about contact leaves centred on zero; the gap is sign(q) sqrt(|q|). Per band
(reading_bands) a void needs its smoothed q above VOID_K times the band's own scatter and
its depth at VOID_FLOOR_MM.

Uncertainty (mm, 1 sigma) of a gap: the fit's standard error (residual scatter and the
Jacobian) combined with the scale error of the marker fit: a corner off by the fit's RMS
(px) times the image scale (mm/px) over the marker size is the relative error of every
length read in the plate plane, the gap's included (a shift of the plane moves z_e and
z_r together and does not change the gap).

Refusals (PhotoError, exit 2): unreadable image; no or too few markers (< MIN_MARKERS of
the plate's 4); markers of several templates or of a template the manifest does not
have; too oblique (tilt > max_tilt_deg); too blurred (sigma > max_blur_mm); the plate
edge seen where the template's is not (another design's plate with the same number);
package markers (markers.py) coding another package than the manifest's, or not seen.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import CrossgaugeError
from .camera import Camera, phone_camera, read_grey
from .markers import (DICTIONARY, MARKERS_PER_PLATE, PACKAGE_BASE, PACKAGE_DICTIONARY, aruco_dictionary,
                      template_of)
from .render import VOID_FLOOR_MM, band_voids

COLUMN_MM = 0.5  # lateral step of the band profiles, at most: 2 per compare bin (1 mm)
SAMPLE_MM = 0.04  # step along a profile: a third of a pixel at 0.12 mm/px
ABOVE_MM = 1.5  # profile from this far above the template's edge ...
BELOW_MM = 4.0  # ... to this far below it: the deepest void read
# band ends: the edge steps up to a bridge there, and a profile within a few blurs of the
# step sees the plate beyond it too. Band profiles keep the larger of END_CLEAR_MM and
# END_CLEAR_SIGMAS blurs clear of a band's ends (at 2.5 sigma 0.6 % of the blur lies beyond
# the step); further (1 mm before) missed the voids that run into a band's end
END_CLEAR_MM = 0.3
END_CLEAR_SIGMAS = 2.5
PASS1_EVERY = 4  # pass 1 (blur and backlight, which vary slowly along the plate) every 4th column ...
PASS1_CLEAR_MM = 1.0  # ... clear of the edge's steps by this
SMOOTH_PROFILES = 5  # running median along the edge: 2 mm at COLUMN_MM, a fifth of the narrowest void bar (10 mm)
# a band has a void only where its smoothed squared gap exceeds VOID_K times its own
# scatter (3 sigma: a band of ~100 profiles smoothed in fives has ~20 independent values,
# and the chance that noise alone puts one of them 3 sigma high is 20 x 0.13 % = 3 %) and
# its depth reaches render.VOID_FLOOR_MM (the 0.1 mm feeler gauge, below which the truth
# gives a void no width either): the bench (bench/check_photos.py) finds unworn bands
# reading up to 0.07-0.1 mm where the plate edge is steep near a band's end (a step a few
# per cent narrower than the blur model there, the same over several millimetres: not
# noise), so the floor, not the scatter, is what keeps them from reading as voids
VOID_K = 3.0
BLUR_TREND_MM = 20.0  # wide gaps over less than this (a tenth of a plate) give the blur no slope
#: mm, the edge blur (sigma on the plate, camera blur times scale) up to which shallow voids
#: read true: 12 MP at 1.2 px gives 0.11-0.16 mm; at about 0.20 mm (1.8 px, or a 3 MP photo)
#: false voids of 0.14-0.26 mm appear (README, limits of a photo): such photos are read
#: with a warning
SHARP_SIGMA_MM = 0.18
UNRESOLVED = 1.2  # gaps below this many blur sigmas are read as a signed squared gap (_signed_gap_rss)
MIN_MARKERS = 3  # of 4: three give 12 corners, the homography's 8 unknowns with margin


class PhotoError(CrossgaugeError):
    """A photo cannot be read: unreadable, too few markers, wrong template, too oblique
    or too blurred."""


@dataclass(frozen=True)
class ReadOptions:
    """max_tilt_deg [40]: the steepest view accepted (the issue's bar is 25 degrees; a
    plate seen at 40 degrees is foreshortened by 23 % and its edge strip by as much).
    max_blur_mm [0.35]: the largest blur (Gaussian sigma on the plate) accepted: beyond,
    a 0.1 mm gap dims below the noise. max_marker_rms_px [2.0]: corners off the fitted
    plane by more (a bent plate, a wrong calibration) are refused. max_edge_offset_mm
    [0.5]: the seen edge's median distance from the template's edge beyond which the
    photo is of another plate. void_k [VOID_K = 3]: a band's void must stand this many
    times its own scatter above contact (reading_bands)."""

    max_tilt_deg: float = 40.0
    max_blur_mm: float = 0.35
    max_marker_rms_px: float = 2.0
    max_edge_offset_mm: float = 0.5
    void_k: float = VOID_K


@dataclass
class PhotoReading:
    template: dict  # the manifest entry
    y: np.ndarray  # (k,) mm, profile positions (in bands)
    gap: np.ndarray  # (k,) mm
    gap_sd: np.ndarray  # (k,) mm
    z_edge_seen: np.ndarray  # (k,) mm
    info: dict
    H: np.ndarray  # (3, 3) plate (y, z) mm -> normalised undistorted image
    camera: Camera  # the lens model used (calibration or nominal with fitted k1)


def _detect(gray, dictionary: str = DICTIONARY):
    import cv2

    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    det = cv2.aruco.ArucoDetector(aruco_dictionary(dictionary), params)
    corners, ids, _ = det.detectMarkers(gray)
    if ids is None:
        return {}
    return {int(i): c.reshape(4, 2).astype(np.float64) for i, c in zip(ids.ravel(), corners)}


def _homography(plane: np.ndarray, norm: np.ndarray) -> np.ndarray:
    import cv2

    H, _ = cv2.findHomography(plane, norm, 0)
    return H / H[2, 2]


def _apply(H, yz):
    q = H @ np.vstack([yz.T, np.ones(len(yz))])
    return q[0] / q[2], q[1] / q[2]


def fit_plane(plane: np.ndarray, pix: np.ndarray, camera: Camera | None, shape):
    """(camera, H plane -> normalised undistorted image, RMS px) from corner pairs.
    With no calibration, a nominal phone camera whose k1 is fitted with H."""
    from scipy.optimize import least_squares

    if camera is not None:
        H = _homography(plane, camera.undistort(pix))
        u, v = camera.distort(*_apply(H, plane))
        return camera, H, float(np.sqrt(np.mean((u - pix[:, 0]) ** 2 + (v - pix[:, 1]) ** 2)))
    cam0 = phone_camera(shape[1], shape[0])
    H0 = _homography(plane, cam0.undistort(pix))

    def resid(p):
        cam = Camera(cam0.width, cam0.height, cam0.fx, cam0.fy, cam0.cx, cam0.cy, (p[8], 0, 0, 0, 0))
        H = np.append(p[:8], 1.0).reshape(3, 3)
        u, v = cam.distort(*_apply(H, plane))
        return np.concatenate([u - pix[:, 0], v - pix[:, 1]])

    sol = least_squares(resid, np.append(H0.ravel()[:8], 0.0), method="lm", x_scale="jac")
    cam = Camera(cam0.width, cam0.height, cam0.fx, cam0.fy, cam0.cx, cam0.cy, (float(sol.x[8]), 0, 0, 0, 0))
    H = np.append(sol.x[:8], 1.0).reshape(3, 3)
    return cam, H, float(np.sqrt(np.mean(sol.fun ** 2) * 2))


def tilt_deg(H: np.ndarray) -> float:
    """Angle (deg) between the plate normal and the optical axis, from H (plane mm ->
    normalised image): H ~ [r1 r2 t]."""
    r1, r2 = H[:, 0] / np.linalg.norm(H[:, 0]), H[:, 1] / np.linalg.norm(H[:, 1])
    n = np.cross(r1, r2)
    return float(np.degrees(np.arccos(min(abs(n[2]) / np.linalg.norm(n), 1.0))))


def _norm_cdf(t):
    from scipy.special import ndtr

    return ndtr(t)


def _gram(B):
    """B^T B per profile, (k, m, m), by batched matrix products (BLAS), for B (k, n, m)."""
    return np.matmul(B.transpose(0, 2, 1), B)


def _bt(B, v):
    """B^T v per profile, (k, m, 1), for B (k, n, m) and v (k, n)."""
    return np.matmul(B.transpose(0, 2, 1), v[..., None])


def _fit(I, z, ze, zr, sigma, G=None, iters=10, fit_sigma=None):
    """Damped Gauss-Newton per profile over (z_e, z_r), and (log sigma_e, log sigma_r)
    when G is None; the levels by linear least squares inside (G, P, R, or P, R with G
    known). I, z: (k, n); ze, zr: (k,); sigma: (k, 2) mm, the blur of the plate edge and
    of the rail's outline (a start when fitted); G: (k,) or None. Returns z_e, z_r,
    sigma (k, 2), levels, residual RMS and the covariance (k, 2, 2) of (z_e, z_r)."""
    fit_sigma = G is None if fit_sigma is None else fit_sigma
    theta = np.column_stack([ze, zr] + ([np.log(sigma)] if fit_sigma else []))
    m = theta.shape[1]

    def solve(th):
        s = np.exp(th[:, 2:4]) if fit_sigma else sigma
        Se = _norm_cdf((z - th[:, :1]) / s[:, :1])
        Sr = _norm_cdf((th[:, 1:2] - z) / s[:, 1:2])
        mid = 1.0 - Se - Sr
        # plate and rail brightness may change linearly across the profile (light, rust)
        tilt_e, tilt_r = Se * (z - th[:, :1]), Sr * (z - th[:, 1:2])
        if G is None:
            B, target = np.stack([mid, Se, Sr, tilt_e, tilt_r], axis=2), I
        else:
            B, target = np.stack([Se, Sr, tilt_e, tilt_r], axis=2), I - G[:, None] * mid
        A = _gram(B) + 1e-6 * np.eye(B.shape[2])
        c = np.linalg.solve(A, _bt(B, target))[..., 0]
        return target - (B @ c[..., None])[..., 0], c

    def jac(th, r, cols):
        J = []
        for j in cols:
            h = 1e-4 if j < 2 else 1e-3
            t2 = th.copy()
            t2[:, j] += h
            J.append((solve(t2)[0] - r) / h)
        return np.stack(J, axis=2)  # (k, n, len(cols))

    eye = np.eye(m)
    for _ in range(iters):
        r, c = solve(theta)
        J = jac(theta, r, range(m))
        JtJ = _gram(J)
        damp = 1e-2 * np.trace(JtJ, axis1=1, axis2=2)[:, None, None] / m * eye + 1e-12 * eye
        step = -np.linalg.solve(JtJ + damp, _bt(J, r))[..., 0]
        theta = theta + np.clip(step, -0.5, 0.5)
        theta[:, 1] = np.minimum(theta[:, 1], theta[:, 0] + 0.5)  # the rail not far above the edge
        if fit_sigma:
            theta[:, 2:4] = np.clip(theta[:, 2:4], np.log(0.01), np.log(3.0))
    r, c = solve(theta)
    rms = np.sqrt(np.mean(r ** 2, axis=1))
    J = jac(theta, r, (0, 1))
    cov = np.linalg.pinv(_gram(J)) * (rms ** 2)[:, None, None]
    s = np.exp(theta[:, 2:4]) if fit_sigma else sigma
    return theta[:, 0], theta[:, 1], s, c, rms, cov


def _contact_fit(I, z, z0, sigma, iters=8):
    """The contact model per profile, plate on rail with no gap: one blurred step from
    P + P' (z - z0) above z0 to R + R' (z - z0) below, its place z0 and its blur fitted
    (damped Gauss-Newton on z0, log sigma; the levels by linear least squares).
    Returns z0, sigma (mm) and the levels (k, 4): P, R, P', R'."""

    def solve(th):
        s = np.exp(th[:, 1:2])
        S = _norm_cdf((z - th[:, :1]) / s)
        d = z - th[:, :1]
        B = np.stack([S, 1 - S, S * d, (1 - S) * d], axis=2)
        A = _gram(B) + 1e-6 * np.eye(4)
        c = np.linalg.solve(A, _bt(B, I))[..., 0]
        return I - (B @ c[..., None])[..., 0], c

    theta = np.column_stack([z0, np.log(sigma)])
    eye = np.eye(2)
    for _ in range(iters):
        r, _ = solve(theta)
        J = np.stack([(solve(theta + h * e)[0] - r) / h for h, e in ((1e-4, eye[0]), (1e-3, eye[1]))], axis=2)
        JtJ = _gram(J)
        damp = 1e-2 * np.trace(JtJ, axis1=1, axis2=2)[:, None, None] / 2 * eye + 1e-12 * eye
        theta = theta + np.clip(-np.linalg.solve(JtJ + damp, _bt(J, r))[..., 0], -0.5, 0.5)
        theta[:, 1] = np.clip(theta[:, 1], np.log(0.01), np.log(3.0))
    return theta[:, 0], np.exp(theta[:, 1]), solve(theta)[1]


def _parabola_min(x, f):
    """Per row of f (k, m) sampled at x (m,): where the parabola through the least sample
    and its neighbours is least (clipped to x's range)."""
    i = np.clip(np.argmin(f, axis=1), 1, len(x) - 2)
    rows = np.arange(len(f))
    x0, x1, x2 = x[i - 1], x[i], x[i + 1]
    f0, f1, f2 = f[rows, i - 1], f[rows, i], f[rows, i + 1]
    den = (x0 - x1) * (x0 - x2) * (x1 - x2)
    a = (x2 * (f1 - f0) + x1 * (f0 - f2) + x0 * (f2 - f1)) / np.where(den == 0, 1e-30, den)
    b = (x2 ** 2 * (f0 - f1) + x1 ** 2 * (f2 - f0) + x0 ** 2 * (f1 - f2)) / np.where(den == 0, 1e-30, den)
    xm = np.where(a > 0, -b / (2 * np.where(a == 0, 1e-30, a)), x1)
    return np.clip(xm, x[0], x[-1])


def _signed_root(q):
    return np.sign(q) * np.sqrt(np.abs(q))


def _signed_gap_rss(I, z, c0, sigma, G, kappa, qn, iters=3):
    """Residual sum of squares per profile (k, len(qn)) of the gap model at signed squared
    gaps q = qn sigma^2 (mm^2), its place c fitted for each (Gauss-Newton, started from the
    previous q's) and the levels by linear least squares. q >= 0: plate edge at
    c + sqrt(q)/2, rail at c - sqrt(q)/2, the lit gap (level G) between, both blurred by
    sigma; q < 0: one step at c (contact) blurred by sqrt(sigma^2 - kappa q), the width a
    gap of sqrt(-q) takes off the step (the second moment of the blurred two-edge profile
    is sigma^2 - kappa gap^2), so that the model is smooth through contact and noise about
    a contact reads as often below zero as above."""
    out = np.empty((len(I), len(qn)))
    c = c0.copy()
    for iq, t in enumerate(qn):
        q = t * sigma ** 2
        half = (0.5 * np.sqrt(np.clip(q, 0.0, None)))[:, None]
        s = np.sqrt(sigma ** 2 + kappa * np.clip(-q, 0.0, None))[:, None]

        def solve(c):
            Se = _norm_cdf((z - c[:, None] - half) / s)
            Sr = _norm_cdf((c[:, None] - half - z) / s)
            mid = 1.0 - Se - Sr
            B = np.stack([Se, Sr, Se * (z - c[:, None]), Sr * (z - c[:, None])], axis=2)
            A = _gram(B) + 1e-6 * np.eye(4)
            target = I - G[:, None] * mid
            cc = np.linalg.solve(A, _bt(B, target))[..., 0]
            return target - (B @ cc[..., None])[..., 0]

        for _ in range(iters):
            r = solve(c)
            J = (solve(c + 1e-4) - r) / 1e-4
            c = c - np.clip(np.sum(J * r, axis=1) / (np.sum(J * J, axis=1) + 1e-12), -0.3, 0.3)
        out[:, iq] = np.sum(solve(c) ** 2, axis=1)
    return out


def read_photo(path, manifest: dict, camera: Camera | None = None, options: ReadOptions | None = None) -> PhotoReading:
    """Read one photo against a template package's manifest (parsed manifest.json)."""
    opt = options or ReadOptions()
    p = Path(path)
    try:
        gray = read_grey(p)
    except CrossgaugeError as err:
        raise PhotoError(str(err)) from None
    if gray is None:
        raise PhotoError(f"{p.name}: not a readable image: give a JPEG or PNG photo")
    found = _detect(gray)
    if not found:
        raise PhotoError(f"{p.name}: no markers found: photograph the plate's measuring face "
                         "square on, the whole plate in the frame, in focus")
    numbers = sorted({template_of(i) for i in found})
    by_number = {t["number"]: t for t in manifest["templates"]}
    if len(numbers) > 1:
        names = ", ".join(f"T{n:02d}" for n in numbers)
        raise PhotoError(f"{p.name}: markers of several templates ({names}): photograph one "
                         "template at a time")
    n = numbers[0]
    if n not in by_number:
        raise PhotoError(f"{p.name}: wrong template: its markers are of T{n:02d}, which the "
                         f"package ({len(by_number)} templates) does not have: photograph a "
                         "template of this package")
    t = by_number[n]
    corners = {m["id"]: np.array(m["corners_mm"], dtype=float) for m in t["markers"]}
    ids = [i for i in sorted(found) if i in corners]
    if len(ids) < MIN_MARKERS:
        raise PhotoError(f"{p.name}: too few markers: {len(ids)} of T{n:02d}'s "
                         f"{MARKERS_PER_PLATE} found (need {MIN_MARKERS}): keep the whole plate "
                         "in the frame, free of glare and dirt")
    if camera is not None and (camera.width, camera.height) != (gray.shape[1], gray.shape[0]):
        raise PhotoError(f"{p.name}: {gray.shape[1]} x {gray.shape[0]} px but the calibration is "
                         f"for {camera.width} x {camera.height} px: calibrate this camera and size")
    plane = np.vstack([corners[i] for i in ids])
    pix = np.vstack([found[i] for i in ids])
    cam, H, rms = fit_plane(plane, pix, camera, gray.shape)
    unread_package = _package_of(p, gray, H, cam, manifest) if manifest.get("package") is not None else None
    tilt = tilt_deg(H)
    if tilt > opt.max_tilt_deg:
        raise PhotoError(f"{p.name}: too oblique: the plate is seen {tilt:.0f} degrees off square "
                         f"(at most {opt.max_tilt_deg:g}): take the photo more square to the plate")
    # profiles across the edge: pass 1 (blur, backlight) on every PASS1_EVERY-th column of
    # the plate, clear of its steps; pass 2 over the bands, once the blur sets their ends'
    # clearance
    edge = np.array(t["edge_mm"], dtype=float)
    y0, y1 = edge[0, 0], edge[-1, 0]
    bands = [tuple(b) for b in t["bands_mm"]]
    steps = edge[1:][np.isclose(np.diff(edge[:, 0]), 0.0), 0]
    grid = np.arange(np.ceil(y0 / COLUMN_MM) * COLUMN_MM + 1.0, y1 - 1.0, COLUMN_MM)
    grid = grid[np.all(np.abs(grid[:, None] - steps[None, :]) >= PASS1_CLEAR_MM, axis=1)]
    ys = grid[::PASS1_EVERY]
    ze_design, Z, I = _profiles(p, gray, H, cam, edge, ys)
    mm_per_px = _scale(H, cam, ys, ze_design)
    ze0, zr0 = _first_gap(I, Z, ze_design)
    ze1, zr1, s1, c1, _, _ = _fit(I, Z, ze0, zr0, np.full((len(ys), 2), 0.15))
    wide = (ze1 - zr1 > 3 * s1.sum(axis=1)) & (c1[:, 0] > c1[:, 1] + 20)  # lit, brighter than the plate
    lit = c1[:, 0] > c1[:, 1] + 20
    if wide.sum() < 5 and lit.sum() >= 5 and np.median(s1[lit, 0]) > opt.max_blur_mm:
        wide = lit  # a blur so wide that no gap reads as wide: refused as blurred below
    elif abs(offset := float(np.median(ze1 - ze_design))) > opt.max_edge_offset_mm:
        _wrong_plate(p, n, offset)
    if wide.sum() < 5:
        raise PhotoError(f"{p.name}: no lit gap under the plate: put a light behind the gap "
                         "(or use the flash with a light background behind the template)")
    # the photo's blur: of the plate edge where it is level (the bridges) or corrected for
    # its slope (an edge at slope s spreads sqrt(1 + s^2) times wider along a profile)
    spread = _spread_mm_per_px(H, cam, ys, ze_design, _slope(edge, ys))
    blur = _blur_px(ys[wide], s1[wide, 0] / spread[wide])
    grid_spread = _spread_mm_per_px(H, cam, grid, _edge_height(edge, grid), _slope(edge, grid))
    sigma = float(np.median(blur(grid) * grid_spread))
    if sigma > opt.max_blur_mm:
        raise PhotoError(f"{p.name}: too blurred: the edge is spread over {sigma:.2f} mm (sigma, "
                         f"at most {opt.max_blur_mm:g}): focus on the plate's edge, hold still")
    # (corners off one plane are checked after the blur: blur is the likelier cause)
    if rms > opt.max_marker_rms_px:
        raise PhotoError(f"{p.name}: the marker corners are {rms:.1f} px off one plane (at most "
                         f"{opt.max_marker_rms_px:g}): a bent plate or a wrong calibration; check both")
    yb = _band_columns(bands, max(END_CLEAR_MM, END_CLEAR_SIGMAS * sigma))
    zb_design, Zb, Ib = _profiles(p, gray, H, cam, edge, yb)
    G = np.interp(yb, ys[wide], _running_median(c1[wide, 0], 5))
    # pass 2: every band profile, the blur and G known. The blur of the wide gaps' edges
    # is scaled to that of the photo's contact steps (plate on rail, the commonest profile
    # in a band), measured by the contact model with its blur free over the profiles whose
    # gap reads below half the blur: a gap narrower than the blur shows only as a step
    # narrower than the blur, so the reference must be right to a few per cent
    sig_m = blur(yb) * _spread_mm_per_px(H, cam, yb, zb_design, _slope(edge, yb))
    ze0, zr0 = _first_gap(Ib, Zb, zb_design)
    ze, zr, *_ = _fit(Ib, Zb, ze0, zr0, np.column_stack([sig_m] * 2), G=G)
    _, sig_c, lev = _contact_fit(Ib, Zb, 0.5 * (ze + zr), sig_m)
    small = ze - zr < 0.5 * sig_m
    contact_blur = float(np.median(sig_c[small] / sig_m[small])) if small.sum() >= 10 else 1.0
    sig_m = sig_m * contact_blur
    ze, zr, _, _, rms_fit, cov = _fit(Ib, Zb, ze, zr, np.column_stack([sig_m] * 2), G=G, iters=6)
    var_gap = cov[:, 0, 0] + cov[:, 1, 1] - 2 * cov[:, 0, 1]
    gap = np.clip(ze - zr, 0.0, None)
    # gaps below UNRESOLVED blurs: the signed squared gap of least residual (_signed_gap_rss),
    # so that noise about contact reads as often below zero as above
    u = gap < UNRESOLVED * sig_m
    if u.any():
        P, R = lev[u, 0], lev[u, 1]
        kappa = np.clip((G[u] - P) * (G[u] - R) / np.maximum(P - R, 1.0) ** 2, 0.1, 10.0)
        tg = np.linspace(-UNRESOLVED, UNRESOLVED, 13)
        qn = np.sign(tg) * tg ** 2  # q / sigma^2
        rss = _signed_gap_rss(Ib[u], Zb[u], 0.5 * (ze[u] + zr[u]), sig_m[u], G[u], kappa, qn)
        gap[u] = _signed_root(_parabola_min(qn, rss)) * sig_m[u]
    offset = float(np.median(ze - zb_design))
    if abs(offset) > opt.max_edge_offset_mm:
        _wrong_plate(p, n, offset)
    if unread_package:
        raise PhotoError(unread_package)
    size_mm = float(np.mean([np.ptp(corners[i][:, 0]) for i in ids]))
    scale_rel = rms * float(np.median(mm_per_px)) / size_mm
    sd = np.sqrt(np.clip(var_gap, 0, None) + (gap * scale_rel) ** 2)
    info = {"photo": p.name, "template": t["id"], "markers": [int(i) for i in ids],
            "tilt_deg": round(tilt, 2), "marker_rms_px": round(rms, 3),
            "mm_per_px": round(float(np.median(mm_per_px)), 5), "blur_sigma_mm": round(sigma, 4),
            "camera": "calibration" if camera is not None else
            f"nominal phone camera (26 mm equivalent), k1 fitted = {cam.dist[0]:.4f}",
            "edge_offset_mm": round(offset, 4)}
    return PhotoReading(t, yb, gap, sd, ze, info, H, cam)


def _profiles(p: Path, gray, H, cam, edge: np.ndarray, ys: np.ndarray):
    """Grey levels across the edge at plate columns ys: (design edge height (k,), plate z
    (k, n) of the samples, grey levels (k, n)), every SAMPLE_MM from ABOVE_MM above the
    design edge to BELOW_MM below it, through the homography and the lens model."""
    import cv2

    ze_design = _edge_height(edge, ys)
    zoff = np.arange(ABOVE_MM, -BELOW_MM - 1e-9, -SAMPLE_MM)
    Z = ze_design[:, None] + zoff[None, :]
    Y = np.broadcast_to(ys[:, None], Z.shape)
    u, v = cam.distort(*_apply(H, np.column_stack([Y.ravel(), Z.ravel()])))
    if not (np.isfinite(u).all() and u.min() >= 0 and v.min() >= 0 and u.max() <= gray.shape[1] - 1
            and v.max() <= gray.shape[0] - 1):
        raise PhotoError(f"{p.name}: the plate's working edge runs out of the frame: keep the "
                         "whole plate and the rail under it in the photo")
    I = cv2.remap(gray.astype(np.float32), u.reshape(Z.shape).astype(np.float32),
                  v.reshape(Z.shape).astype(np.float32), cv2.INTER_LINEAR)
    return ze_design, Z, I.astype(np.float64)


def _band_columns(bands, clear: float) -> np.ndarray:
    """Profile columns (mm) over each band, from `clear` inside its start to `clear` inside
    its end, evenly at most COLUMN_MM apart (a band narrower than 2 clear: its middle)."""
    cols = []
    for a, b in bands:
        lo, hi = a + clear, b - clear
        if hi <= lo:
            cols.append(np.array([0.5 * (a + b)]))
            continue
        cols.append(np.linspace(lo, hi, int(np.ceil((hi - lo) / COLUMN_MM - 1e-9)) + 1))
    return np.concatenate(cols)


def _spread_mm_per_px(H, cam, ys, zs, slope) -> np.ndarray:
    """mm along z, at plate points (ys, zs), of a blur of one pixel (sigma) across an edge of
    slope dz/dy: an isotropic image blur of sigma_px is, in the plate plane, a Gaussian of
    covariance sigma_px^2 A^-1 A^-T (A = d(u, v)/d(y, z), px/mm, from the homography and
    the lens); an edge z = z0 + s y seen along z spreads by sqrt(n^T C n) with n = (-s, 1)."""
    h = 0.05
    def uv(dy, dz):
        return np.column_stack(cam.distort(*_apply(H, np.column_stack([ys + dy, zs + dz]))))
    dy = (uv(h, 0) - uv(-h, 0)) / (2 * h)
    dz = (uv(0, h) - uv(0, -h)) / (2 * h)
    A = np.stack([dy, dz], axis=2)  # (k, 2 [u, v], 2 [y, z])
    Ai = np.linalg.inv(A)
    C = Ai @ Ai.transpose(0, 2, 1)
    n = np.column_stack([-slope, np.ones_like(slope)])
    return np.sqrt(np.einsum("ki,kij,kj->k", n, C, n))


def _blur_px(y, s_px):
    """The blur (Gaussian sigma, px) along the plate: a straight line in y least-squares
    fitted to the wide gaps' edge blur s_px at y (a tilted plate's distance from the
    camera, hence its defocus, changes linearly along it); a constant (their median) when
    the wide gaps span less than BLUR_TREND_MM, too short a base for a slope."""
    s_px = np.asarray(s_px, float)
    ym = float(np.mean(y))
    slope, mean = np.polyfit(y - ym, s_px, 1) if np.ptp(y) > BLUR_TREND_MM else (0.0, float(np.median(s_px)))
    return lambda yy: mean + slope * (np.asarray(yy) - ym)


def _package_of(p: Path, gray, H, cam, manifest: dict):
    """Refuse (PhotoError) a plate whose package markers (markers.py) code another package
    number than the manifest's. Returns None when they code the manifest's, else the
    reason (str) they could not be read, which read_photo gives once the photo's other
    checks (tilt, blur) have passed: those name the likelier fault."""
    want = manifest["package"]["number"]
    design = manifest.get("design") or {}
    given = f"{design.get('name')} {design.get('hash')}, package {want}"
    found = _detect(gray, PACKAGE_DICTIONARY)
    if len(found) != 2:
        return (f"{p.name}: {len(found)} package markers seen (2 on every plate of {given}): "
                "a plate of another or an older package, or the markers covered: photograph a "
                "plate of this package with its markers free of glare and dirt")
    centres = np.array([c.mean(axis=0) for c in found.values()])
    q = np.linalg.solve(H, np.vstack([cam.undistort(centres).T, np.ones(2)]))
    left, right = (i for _, i in sorted(zip(q[0] / q[2], found)))
    got = left * PACKAGE_BASE + right
    if got != want:
        raise PhotoError(f"{p.name}: a plate of another package: its markers code package {got}, the "
                         f"templates given are {given}: give --templates the package the plate was made "
                         "with (its manifest.json's package number)")
    return None


def _wrong_plate(p: Path, n: int, offset: float):
    raise PhotoError(f"{p.name}: wrong template: the plate's edge is seen {offset:+.2f} mm from "
                     f"where T{n:02d}'s is: photograph T{n:02d} of this package's design")


def _edge_height(edge: np.ndarray, y: np.ndarray) -> np.ndarray:
    """z (mm) of an edge polyline (vertical steps repeat a y) at y: the lower side at a step."""
    return np.interp(y, edge[:, 0], edge[:, 1])


def _slope(edge: np.ndarray, y: np.ndarray) -> np.ndarray:
    """dz/dy of the edge polyline at y (0 on vertical steps' sides)."""
    h = 0.05
    return (_edge_height(edge, y + h) - _edge_height(edge, y - h)) / (2 * h)


def _scale(H, cam, ys, zs) -> np.ndarray:
    """mm per pixel along z at the edge."""
    a = np.column_stack([ys, zs])
    b = np.column_stack([ys, zs + 1.0])
    ua, va = cam.distort(*_apply(H, a))
    ub, vb = cam.distort(*_apply(H, b))
    return 1.0 / np.hypot(ub - ua, vb - va)


def _first_gap(I, Z, ze_design):
    """Starts for z_e and z_r per profile (rows from high z to low): the first z where the
    grey level rises above half way from the plate's (the profile's top) to the lit gap's
    (its brightest), and the first z below that where it falls below half way to the
    rail's (the profile's bottom). Profiles without a lit gap start at the design edge."""
    n = I.shape[1]
    top = np.median(I[:, : max(n // 10, 3)], axis=1)
    bottom = np.median(I[:, -max(n // 5, 3):], axis=1)
    hi = np.percentile(I, 98, axis=1)
    idx = np.arange(n)[None, :]
    rise = I > (0.5 * (top + hi))[:, None]
    lit = rise.any(axis=1) & (hi > top + 20)
    start = np.argmax(rise, axis=1)
    # no rail within the profile (a bridge over a flangeway): its bottom is lit as well
    below = (I < (0.5 * (hi + np.minimum(bottom, top)))[:, None]) & (idx > start[:, None])
    stop = np.where(below.any(axis=1), np.argmax(below, axis=1), n - 1)
    rows = np.arange(len(Z))
    ze0 = np.where(lit, Z[rows, start], ze_design)
    zr0 = np.where(lit, Z[rows, stop], ze_design)
    return ze0, np.minimum(zr0, ze0)


def _running_median(a, w):
    if len(a) < w:
        return np.full(len(a), np.median(a))
    from scipy.ndimage import median_filter

    return median_filter(a, size=w, mode="nearest")


def _centred_median(a: np.ndarray, w: int):
    """Running median over w samples (w odd), its window shrunk to stay centred within a's
    ends (1 sample at an end, 3 next to it, ...), so that a slope running to an end is not
    bent; and each sample's window size."""
    n, h = len(a), w // 2
    k = np.minimum(np.minimum(np.arange(n), np.arange(n)[::-1]), h)  # half window per sample
    pad = np.concatenate([np.full(h, np.nan), a, np.full(h, np.nan)])
    win = np.lib.stride_tricks.sliding_window_view(pad, w)  # (n, w): a[i-h .. i+h]
    offs = np.abs(np.arange(w) - h)[None, :]
    return np.nanmedian(np.where(offs <= k[:, None], win, np.nan), axis=1), 2 * k + 1


def reading_bands(reading: PhotoReading, void_k: float = VOID_K, void_floor_mm: float = VOID_FLOOR_MM) -> list[dict]:
    """Per band: void depth, its y (mm; render.band_voids on the gap smoothed by a running
    median of SMOOTH_PROFILES profiles), void width (mm, full width at half depth with each
    side fitted, `_half_depth_width`) and the depth's uncertainty (mm).

    The decision is made on the squared gap q = gap |gap| (signed), whose noise about
    contact is Gaussian (the gap's, its square root, is not): the band's scatter of q is
    1.4826 x the median absolute difference of neighbouring profiles over sqrt(2), and
    that of its running median 1.2533 / sqrt(SMOOTH_PROFILES) of it. A band has a void
    only where the smoothed q exceeds void_k times that and its depth reaches
    void_floor_mm; else it reports depth 0 and width 0 (no void). The uncertainty is the
    larger of the fit's 1 sigma at the deepest point and the scatter's."""
    out = []
    for a, c in reading.template["bands_mm"]:
        m = (reading.y >= a) & (reading.y <= c)
        if m.sum() < 3:
            b = band_voids(reading.y[m], reading.gap[m], [(a, c)], void_floor_mm)[0]
            out.append({**b, "uncertainty_mm": None})
            continue
        g = reading.gap[m]
        q = g * np.abs(g)
        smooth_q, n_win = _centred_median(q, SMOOTH_PROFILES)
        # each sample's scatter: one profile's, over the median's efficiency for its window
        sd_1 = 1.4826 * float(np.median(np.abs(np.diff(q)))) / np.sqrt(2)
        sd_q = sd_1 * np.where(n_win > 1, 1.2533 / np.sqrt(n_win), 1.0)
        # a void only where its smoothed q stands void_k of its own scatter clear of contact
        smooth = _signed_root(np.where(smooth_q > void_k * sd_q, smooth_q, np.minimum(smooth_q, 0.0)))
        b = band_voids(reading.y[m], smooth, [(a, c)], void_floor_mm)[0]
        i = int(np.argmax(smooth))
        depth = b["void_depth_mm"]
        b["uncertainty_mm"] = round(max(sd_q[i] / max(2 * depth, np.sqrt(sd_q[i])), float(reading.gap_sd[m][i])), 4)
        if depth < void_floor_mm:
            b["void_depth_mm"], b["void_width_mm"] = 0.0, 0.0
        else:
            b["void_width_mm"] = round(_half_depth_width(reading.y[m], g, _signed_root(smooth_q), depth, (a, c)), 3)
        out.append(b)
    return out


#: share of a void's depth between which its side is fitted by a line (`_half_depth_width`)
SIDE_FIT_RANGE = (0.2, 0.8)


def _half_depth_width(y: np.ndarray, gap: np.ndarray, smooth: np.ndarray, depth: float,
                      band: tuple) -> float:
    """Band length (mm) where the gap exceeds half the void's depth, each crossing of the
    half-depth level placed by a straight line fitted to the raw gap of that side. A run
    still above half depth at the band's first or last profile runs on to the band's end
    (`band`, mm): the strip the profiles keep clear of the step there is part of the band.

    Why: the width is where a side crosses half the depth, and there the side of a shallow
    void is gentle (a 0.14 mm dome 12 mm wide rises 0.03 mm per mm) while one profile's
    gap scatters by about 0.03 mm: the crossing of the smoothed curve moves by millimetres.
    A line through the profiles of the side between SIDE_FIT_RANGE of the depth, within
    SIDE_WINDOW of the smoothed crossing (the near-straight middle of a side) averages
    them. A side with fewer than 3 profiles there (a steep one), or whose line crosses
    outside half that window, keeps the smoothed crossing."""
    half = 0.5 * depth
    above = smooth > half
    if not above.any():
        return 0.0
    # runs [start, end) of samples above half depth
    edges = np.flatnonzero(np.diff(np.concatenate(([0], above.astype(np.int8), [0]))))
    starts, ends = edges[::2], edges[1::2]
    width, last = 0.0, band[0]
    for i0, i1 in zip(starts, ends):
        w = max(SIDE_WINDOW[0], SIDE_WINDOW[1] * (y[i1 - 1] - y[i0]))
        ya = band[0] if i0 == 0 else _side_crossing(y, gap, smooth, i0, i0 - 1, half, depth, w)
        yb = band[1] if i1 == len(above) else _side_crossing(y, gap, smooth, i1 - 1, i1, half, depth, w)
        ya, yb = max(ya, last), min(yb, band[1])  # fitted sides stay in the band, runs apart
        width += max(yb - ya, 0.0)
        last = max(last, yb)
    return float(width)


#: (mm, share of the void's width): a side is fitted within the larger of these of its
#: smoothed crossing (`_half_depth_width`)
SIDE_WINDOW = (1.5, 0.15)


def _side_crossing(y, gap, smooth, i_in, i_out, half, depth, window) -> float:
    """y where the side between samples i_in (above half depth) and i_out (below) crosses
    `half` (docstring of _half_depth_width)."""
    t = (smooth[i_in] - half) / (smooth[i_in] - smooth[i_out])
    ys = float(y[i_in] + t * (y[i_out] - y[i_in]))
    lo, hi = SIDE_FIT_RANGE[0] * depth, SIDE_FIT_RANGE[1] * depth
    sel = (np.abs(y - ys) <= window) & (smooth >= lo) & (smooth <= hi)
    if sel.sum() >= 3:
        slope, icpt = np.polyfit(y[sel], gap[sel], 1)
        if slope * (y[i_out] - y[i_in]) < 0:  # falls away from the void, as a side does
            yc = (half - icpt) / slope
            if abs(yc - ys) <= 0.5 * window:
                return float(yc)
    return ys


def _design_of(manifest: dict, manifest_path: Path, design):
    """The crossing the package was made for: `design` if given, else the manifest's input."""
    from ..geometry import load_crossing
    from ..shipped import shipped

    if design is None:
        rec = (manifest.get("inputs") or {}).get("design") or {}
        path = rec.get("path") if isinstance(rec, dict) else None
        if not path:
            raise PhotoError(f"{manifest_path}: the manifest names no design file: give --design")
        design = (shipped(*path.split(":", 1)[1].split("/")) if path.startswith("crossgauge:")
                  else manifest_path.parent / path)
        if not Path(design).is_file():
            raise PhotoError(f"{manifest_path}: its design {path} is not there: give --design")
    return load_crossing(design)


def annotate(photo: Path, reading: PhotoReading, H, cam, bands: list[dict], out: Path,
             width: int = 1600) -> None:
    """A reduced copy of the photo with the seen edge (green) and rail (red) drawn and the
    void per band written, as JPEG."""
    import cv2

    img = cv2.imread(str(photo))
    f = width / img.shape[1]
    small = cv2.resize(img, (width, int(round(img.shape[0] * f))), interpolation=cv2.INTER_AREA)
    for z, colour in ((reading.z_edge_seen, (60, 200, 60)), (reading.z_edge_seen - reading.gap, (40, 40, 230))):
        u, v = cam.distort(*_apply(H, np.column_stack([reading.y, z])))
        pts = np.round(np.column_stack([u, v]) * f * 16).astype(np.int32)
        # one polyline per band (no line across the bridges)
        for b in bands:
            m = (reading.y >= b["band_mm"][0]) & (reading.y <= b["band_mm"][1])
            if m.sum() > 1:
                cv2.polylines(small, [pts[m].reshape(-1, 1, 2)], False, colour, 2, cv2.LINE_AA, shift=4)
    lines = [f"{reading.info['template']}  tilt {reading.info['tilt_deg']:.0f} deg  "
             f"{reading.info['mm_per_px']:.3f} mm/px"]
    lines += [f"band {b['band_mm'][0]:.0f}..{b['band_mm'][1]:.0f} mm: void {b['void_depth_mm']:.2f} "
              f"+- {b['uncertainty_mm']:.2f} mm, {b['void_width_mm']:.0f} mm wide" for b in bands
              if b["void_depth_mm"] is not None]
    for i, text in enumerate(lines):
        cv2.putText(small, text, (12, 30 + 26 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(small, text, (12, 30 + 26 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (255, 255, 255), 1, cv2.LINE_AA)
    ok, buf = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, 85])
    from .._io import atomic_write_bytes

    atomic_write_bytes(out, buf.tobytes())


def read_photos(photos, manifest_path, out_dir, *, design=None, calibration=None,
                options: ReadOptions | None = None, compare_options=None, force: bool = False,
                progress=None) -> dict:
    """Read photos of seated templates (one per template) and write the report folder:
    `report/` (compare's report.json, stations.csv, report.html from the profile set),
    `profiles/` (the rail profile under each photographed template's edge, a profile set
    in the design frame), `Tnn_annotated.jpg` per photo and `photos.json` (per photo:
    markers, tilt, scale, blur, per band void depth, width and uncertainty). Raises
    PhotoError naming the photo and the reason; nothing is written then."""
    import json as _json

    from .. import _json as stable_json
    from .._io import atomic_write_text, check_output_dir, staged_dir
    from ..scan.compare import check_package, compare
    from .camera import load_calibration

    say = progress or (lambda m: None)
    out_dir = Path(out_dir)
    check_output_dir(out_dir, force)
    mp = Path(manifest_path)
    mp = mp / "manifest.json" if mp.is_dir() else mp
    try:
        manifest = _json.loads(mp.read_text(encoding="utf-8"))
        manifest["templates"][0]["markers"]
    except (OSError, ValueError, KeyError, IndexError, TypeError):
        raise PhotoError(f"{mp}: not a template manifest with markers: make the templates again "
                         "with make-templates (markers since crossgauge 0.1)") from None
    crossing = _design_of(manifest, mp, design)
    # before the photos are read (about 1 s each): compare checks it again on the profile set
    check_package(mp, manifest, bool(compare_options and compare_options.ignore_integrity))
    cam = load_calibration(calibration) if calibration is not None else None
    readings, seen = [], {}
    for ph in photos:
        say(f"reading {Path(ph).name}")
        r = read_photo(ph, manifest, cam, options)
        tid = r.template["id"]
        if tid in seen:
            raise PhotoError(f"{Path(ph).name}: a second photo of {tid} (the first: {seen[tid]}): "
                             "give one photo per template")
        seen[tid] = Path(ph).name
        readings.append((Path(ph), r))
    with staged_dir(out_dir, force) as stage:
        prof_dir = stage / "profiles"
        prof_dir.mkdir()
        rows, summary = ["file,x_mm,frame"], []
        for ph, r in sorted(readings, key=lambda pr: pr[1].template["number"]):
            t = r.template
            edge = np.array(t["edge_mm"], dtype=float)
            z = _edge_height(edge, r.y) - r.gap
            name = f"{t['id']}.csv"
            atomic_write_text(prof_dir / name, "y_mm,z_mm\n" + "".join(
                f"{a:.3f},{b:.4f}\n" for a, b in zip(r.y, z)))
            rows.append(f"{name},{t['x_mm']},design")
            bands = reading_bands(r, (options or ReadOptions()).void_k)
            annotate(ph, r, r.H, r.camera, bands, stage / f"{t['id']}_annotated.jpg")
            coarse = r.info["blur_sigma_mm"] > SHARP_SIGMA_MM
            summary.append({**r.info, "x_mm": t["x_mm"], "bands": bands,
                            "void_floor_mm": VOID_FLOOR_MM,
                            "warnings": [f"edge blur sigma {r.info['blur_sigma_mm']:.2f} mm over "
                                         f"{SHARP_SIGMA_MM} mm: voids under 0.25 mm may be false "
                                         "(README, limits of a photo)"] if coarse else []})
        atomic_write_text(prof_dir / "stations.csv", "\n".join(rows) + "\n")
        say("stations and report")
        report = compare(prof_dir, crossing, stage / "report", templates_manifest=mp,
                         options=compare_options, force=False)
        atomic_write_text(stage / "photos.json", stable_json.dumps(
            {"schema": "crossgauge.photos/1", "photos": summary,
             "note": "void depth: the largest gap between the seated plate's edge and the rail in "
                     "a band (0: no void, see README); width: the band length where the gap exceeds "
                     "half the depth (0 below void_floor_mm); "
                     "uncertainty: 1 sigma (profile fit, marker fit and the band's own scatter)"}))
    return {"report": report, "photos": summary}
