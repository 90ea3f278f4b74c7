"""Synthetic photos of a template seated on a (worn) crossing, with their truth.

The scene is what a crew photographs: the plate's measuring face (bare steel with its
engraved markers), below its working edge the gap, lit from behind (a lamp or the sky
behind the device), and the rail below the gap. It is rendered in the plane of the
measuring face (x = station): the rail's outline there is its section at the station
plus the wear (crossgauge.scan.wear), the plate's its outline, seated on the rail
(lifted by a build-up if one stands above its edge). A camera above the rail top sees
the front rail's far boundary at the section's outline (the rail top falls away from the
plate towards the camera), so drawing the scene in that plane is exact for the
boundaries measured; the parallax of surfaces in front of the plane is not rendered.

The camera is a pinhole with Brown-Conrady distortion (camera.py), posed `tilt_deg` off
the plate's normal towards `azimuth_deg` (90: from above), at the distance where the
plate fills `fill` of the frame's width. Then: defocus blur (Gaussian, px), uneven light
(a smooth multiplicative field), rust on the rail, a specular glare on the plate, sensor
noise (Poisson-Gaussian, in grey levels) and JPEG compression. Deterministic: same
inputs and seed, same bytes.

Truth per band (`<photo>.truth.json`): the gap between the seated plate's edge and the
rail at 0.05 mm steps in y; void depth = its largest value, void width = the length of
band where it exceeds half the depth (0 for a void shallower than `VOID_FLOOR_MM`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import CrossgaugeError
from .camera import Camera, look_at, phone_camera

TRUTH_SCHEMA = "crossgauge.photo-truth/1"
VOID_FLOOR_MM = 0.1  # a gap a crew reads with a 0.1 mm feeler gauge: no void width below it
TEXEL_MM = 0.05  # plate texture resolution: half a pixel of a 12 MP photo at 0.1 mm/px
TRUTH_STEP_MM = 0.05


class PhotoSynthError(CrossgaugeError):
    """A synthetic photo cannot be made with these settings."""


def rail_height(crossing, wear, x: float, y: np.ndarray) -> np.ndarray:
    """z (mm) of the worn rail surface at station x, lateral positions y (mm)."""
    from ..scan.wear import wear_offset

    z = crossing.section(float(x), max_step=0.25).height(y)
    return z + wear_offset(crossing, wear, np.full_like(y, float(x)), y)


def band_voids(y: np.ndarray, gap: np.ndarray, bands, floor_mm: float = VOID_FLOOR_MM) -> list[dict]:
    """Per band: void depth (largest gap, mm), where (y, mm) and width (mm: the length of
    band where the gap exceeds half the depth, the full width at half depth as a peak's
    width is given; 0 for a void shallower than floor_mm, which a crew does not read),
    from a gap sampled at y (evenly spaced, mm). Half depth, not a fixed level: a void's
    soft sides put a fixed 0.1 mm level where 0.01 mm of error moves it by millimetres."""
    out = []
    step = float(np.median(np.diff(y))) if len(y) > 1 else 0.0
    for a, b in bands:
        m = (y >= a) & (y <= b) & np.isfinite(gap)
        if not m.any():
            out.append({"band_mm": [round(a, 3), round(b, 3)], "void_depth_mm": None,
                        "void_y_mm": None, "void_width_mm": None})
            continue
        g = np.where(m, gap, -np.inf)
        i = int(np.argmax(g))
        # the width on a fine grid (linear between the samples): not quantised by their step
        yf = np.arange(y[m][0], y[m][-1] + 1e-9, min(step, TRUTH_STEP_MM))
        gf = np.interp(yf, y[m], gap[m])
        width = (np.sum(gf > 0.5 * g[i]) * (yf[1] - yf[0] if len(yf) > 1 else 0.0)) if g[i] >= floor_mm else 0.0
        out.append({"band_mm": [round(float(a), 3), round(float(b), 3)],
                    "void_depth_mm": round(max(float(g[i]), 0.0), 4),
                    "void_y_mm": round(float(y[i]), 2),
                    "void_width_mm": round(float(width), 3)})
    return out


def plate_truth(crossing, wear, plate) -> dict:
    """The seated plate: its lift (mm) and the true gap per band."""
    y0, y1 = plate.edge.y_range
    y = np.arange(y0, y1, TRUTH_STEP_MM)
    edge = np.interp(y, plate.edge.edge[:, 0], plate.edge.edge[:, 1])
    rail = rail_height(crossing, wear, plate.x, y)
    inb = np.zeros(len(y), dtype=bool)
    for a, b in plate.edge.bands:
        inb |= (y >= a) & (y <= b)
    lift = max(0.0, float(np.max((rail - edge)[inb])))
    gap = edge + lift - rail
    return {"lift_mm": round(lift, 4), "bands": band_voids(y, np.where(inb, gap, np.nan), plate.edge.bands)}


def _plate_texture(plate, rng, lo, shape):
    """(plate grey levels float32, plate coverage 0..1) on the texel grid from lo (y, z) mm."""
    import cv2

    h, w = shape
    alpha = np.zeros((h, w), np.uint8)
    pts = np.round((plate.outline - lo) / TEXEL_MM * 16).astype(np.int32)
    pts[:, 1] = h * 16 - pts[:, 1]  # texture row 0 at the top (high z)
    cv2.fillPoly(alpha, [pts.reshape(-1, 1, 2)], 255, lineType=cv2.LINE_8, shift=4)
    # below the outline down to the texture's bottom: the working edge is drawn exactly,
    # as a coverage per pixel (render_photo), not by the texels
    e_top = int(np.ceil((plate.edge.edge[:, 1].max() + 0.5 - lo[1]) / TEXEL_MM))
    alpha[h - e_top:, :][:, int((plate.edge.y_range[0] - lo[0]) / TEXEL_MM):
                         int(np.ceil((plate.edge.y_range[1] - lo[0]) / TEXEL_MM))] = 255
    # brushed stainless: streaks along y, fine grain
    streak = cv2.resize(rng.normal(0, 1, (max(h // 40, 2), 8)).astype(np.float32), (w, h))
    grain = cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 2.0)
    grey = 168.0 + 6.0 * streak + 3.0 * grain
    for m in plate.markers:
        for sq in m.cell_squares():
            c0 = np.round((sq.min(axis=0) - lo) / TEXEL_MM).astype(int)
            c1 = np.round((sq.max(axis=0) - lo) / TEXEL_MM).astype(int)
            grey[h - c1[1]:h - c0[1], c0[0]:c1[0]] = 38.0  # laser-engraved: dark oxide
    return grey, alpha.astype(np.float32) / 255.0


def render_photo(crossing, plate, wear, camera: Camera, *, tilt_deg: float = 0.0,
                 azimuth_deg: float = 90.0, fill: float = 0.75, blur_px: float = 1.2,
                 noise: float = 2.0, light: float = 0.25, glare: float = 0.6, rust: float = 0.5,
                 jpeg_quality: int = 85, seed: int = 0, lift_mm: float = 0.0) -> tuple[bytes, dict]:
    """JPEG bytes of one photo of `plate` seated on the crossing, and the camera truth.

    tilt_deg: angle between the optical axis and the plate's normal; azimuth_deg: its
    direction (90: camera above, looking down; 0: from the +y side). fill: plate width
    over the frame width. blur_px: defocus (Gaussian sigma, px). noise: sensor noise
    (grey levels at mid-grey). light: depth of the uneven light (0..1). glare, rust:
    strengths 0..1. lift_mm: the plate's seat above its design height."""
    import cv2

    rng = np.random.default_rng(seed)
    yl, yr = float(plate.outline[:, 0].min()), float(plate.outline[:, 0].max())
    zb, zt = float(plate.outline[:, 1].min()), float(plate.outline[:, 1].max())
    # the camera: aim at the plate's middle, at the distance where it fills `fill` of the width
    target = np.array([0.5 * (yl + yr), 0.5 * (zb + zt)])
    dist = (yr - yl) / fill * camera.fx / camera.width
    Hn = plane_pose(target, dist, tilt_deg, azimuth_deg)
    step = 8
    Y, Z, py, pz = plane_maps(camera, Hn, step)
    mm_per_px = float(np.median(np.hypot(np.diff(py, axis=1), np.diff(pz, axis=1)))) / step
    # plate: texture remapped (texture row 0 at z = top)
    lo = np.array([yl - 2.0, zb - 2.0])
    hi = np.array([yr + 2.0, zt + 2.0])
    shape = tuple(int(v) for v in np.ceil((hi - lo)[::-1] / TEXEL_MM))
    grey, alpha = _plate_texture(plate, rng, lo, shape)
    tex = np.dstack([grey, alpha * 255.0]).astype(np.float32)
    tex = cv2.GaussianBlur(tex, (0, 0), max(0.5 * mm_per_px / TEXEL_MM, 0.5))  # anti-alias
    mx = ((Y - lo[0]) / TEXEL_MM - 0.5).astype(np.float32)
    my = (shape[0] - (Z - lift_mm - lo[1]) / TEXEL_MM - 0.5).astype(np.float32)
    s = cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0))
    p_grey = s[..., 0]
    ze = np.interp(Y, plate.edge.edge[:, 0], plate.edge.edge[:, 1]).astype(np.float32) + lift_mm
    t_alpha = s[..., 1] / 255.0  # the plate's outline but for its working edge
    # rail: analytic coverage of its outline at the station (exact boundary, no texels)
    ys = np.arange(yl - 5.0, yr + 5.0, 0.05)
    sec = crossing.section(float(plate.x), max_step=0.25)
    rail = np.where((ys >= sec.y_range[0]) & (ys <= sec.y_range[1]),
                    rail_height(crossing, wear, plate.x, np.clip(ys, *sec.y_range)), -1e3)
    zr = np.interp(Y, ys, rail).astype(np.float32)
    # each pixel's share of plate, gap and rail along z (its footprint [Z - h/2, Z + h/2]):
    # where the plate touches the rail no light passes (the plate stands in front of it)
    h = float(np.median(np.abs(np.diff(pz, axis=0)))) / step
    lo_z, hi_z = Z - 0.5 * h, Z + 0.5 * h
    f_p = np.clip((hi_z - np.maximum(lo_z, ze)) / h, 0.0, 1.0)
    f_r = np.clip((np.minimum(hi_z, np.minimum(zr, ze)) - lo_z) / h, 0.0, 1.0)
    f_g = np.clip(1.0 - f_p - f_r, 0.0, 1.0)
    r_out = np.clip((np.minimum(hi_z, zr) - lo_z) / h, 0.0, 1.0)  # beside the plate
    p_alpha = t_alpha * f_p
    r_cov = t_alpha * f_r + (1 - t_alpha) * r_out
    # appearances (grey levels before light): backlight, rail steel with rust, plate
    noise_lo = lambda n, k: cv2.resize(rng.normal(0, 1, (n, int(n * camera.width / camera.height))).astype(np.float32),  # noqa: E731
                                       (camera.width, camera.height), interpolation=cv2.INTER_CUBIC)
    back = 238.0 + 8.0 * noise_lo(4, 0)
    rust_field = np.clip(noise_lo(24, 1) * 0.8 + 0.2, 0, None) * rust
    rail_grey = 92.0 - 25.0 * rust_field + 6.0 * noise_lo(60, 2)
    img = p_alpha * p_grey + r_cov * rail_grey + (t_alpha * f_g + (1 - t_alpha) * (1 - r_out)) * back
    # colour: steel neutral, rust brown, backlight warm white
    warm = np.clip(rust_field, 0, 1) * r_cov
    bgr = np.dstack([img * (1 - 0.35 * warm), img * (1 - 0.15 * warm), img * (1 + 0.15 * warm)])
    # uneven light over the frame, and a glare on the plate
    vv2, uu2 = np.mgrid[0:camera.height, 0:camera.width].astype(np.float32)
    cu, cv_ = rng.uniform(0.2, 0.8) * camera.width, rng.uniform(0.2, 0.8) * camera.height
    field = 1.0 - light * (((uu2 - cu) / camera.width) ** 2 + ((vv2 - cv_) / camera.height) ** 2)
    if glare > 0:
        gy = rng.uniform(yl + 0.2 * (yr - yl), yr - 0.2 * (yr - yl))
        g_uv = _project(Hn, camera, np.array([[gy, 0.5 * (zt + zb) + 0.15 * (zt - zb)]]))[0]
        rad = 0.08 * camera.width
        field = field + glare * 0.5 * p_alpha * np.exp(-((uu2 - g_uv[0]) ** 2 + (vv2 - g_uv[1]) ** 2)
                                                       / (2 * rad ** 2))
    bgr = bgr * field[..., None]
    if blur_px > 0:
        bgr = cv2.GaussianBlur(bgr.astype(np.float32), (0, 0), blur_px)
    sd = np.sqrt(noise ** 2 * np.clip(bgr, 0, 255) / 128.0 + 0.5)
    bgr = bgr + sd * rng.standard_normal(bgr.shape, dtype=np.float32)
    out = np.clip(np.round(bgr), 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality),
                                         cv2.IMWRITE_JPEG_OPTIMIZE, 1])
    if not ok:  # pragma: no cover - OpenCV's JPEG writer
        raise PhotoSynthError("OpenCV could not encode the JPEG")
    view = {"tilt_deg": tilt_deg, "azimuth_deg": azimuth_deg, "distance_mm": round(float(dist), 2),
            "mm_per_px": round(mm_per_px, 5), "blur_px": blur_px, "noise": noise, "light": light,
            "glare": glare, "rust": rust, "jpeg_quality": jpeg_quality, "seed": seed,
            "camera": {"width": camera.width, "height": camera.height, "fx": camera.fx,
                       "fy": camera.fy, "cx": camera.cx, "cy": camera.cy, "dist": list(camera.dist)}}
    return buf.tobytes(), view


def plane_pose(target, dist: float, tilt_deg: float, azimuth_deg: float) -> np.ndarray:
    """(3, 3) homography plane (y, z) mm -> normalised image of a camera `dist` mm from the
    plane point `target` (y, z), tilt_deg off the plane's normal (+x) towards azimuth_deg
    (90: from +z, above), looking at target with z up."""
    t, a = np.radians(tilt_deg), np.radians(azimuth_deg)
    tgt = np.array([0.0, float(target[0]), float(target[1])])  # (w = x - plane, y, z)
    pos = tgt + dist * np.array([np.cos(t), np.sin(t) * np.cos(a), np.sin(t) * np.sin(a)])
    R = look_at(pos, tgt)
    # plane (y, z) -> normalised image: columns of R for y and z, translation -R pos
    return np.column_stack([R[:, 1], R[:, 2], -R @ pos])


def plane_maps(camera: Camera, Hn: np.ndarray, step: int = 8):
    """Plane coordinates (y, z) mm seen at every pixel (float32 (height, width) each),
    and on the coarse grid every `step` px they are computed on (undistorted rays, exact
    there; bilinear between: the maps are smooth)."""
    gu = np.arange(0, camera.width + step, step, dtype=np.float64)
    gv = np.arange(0, camera.height + step, step, dtype=np.float64)
    uu, vv = np.meshgrid(gu, gv)
    xn = camera.undistort(np.column_stack([uu.ravel(), vv.ravel()]))
    q = np.linalg.solve(Hn, np.vstack([xn.T, np.ones(len(xn))]))
    py = (q[0] / q[2]).reshape(uu.shape).astype(np.float32)
    pz = (q[1] / q[2]).reshape(uu.shape).astype(np.float32)
    return (_upsample(py, step, camera.width, camera.height),
            _upsample(pz, step, camera.width, camera.height), py, pz)


def render_board(camera: Camera, *, tilt_deg: float, azimuth_deg: float, fill: float = 0.8,
                 blur_px: float = 1.0, noise: float = 2.0, seed: int = 0) -> bytes:
    """JPEG bytes of a photo of the printed ChArUco board (board.py) on a grey table, for
    testing calibrate-camera against the camera that took it."""
    import cv2

    from .board import PX_PER_MM, SQUARE_MM, SQUARES, charuco_board

    rng = np.random.default_rng(seed)
    w, h = SQUARES[0] * SQUARE_MM, SQUARES[1] * SQUARE_MM
    tex = charuco_board().generateImage((int(w * PX_PER_MM), int(h * PX_PER_MM)), marginSize=0,
                                        borderBits=1).astype(np.float32)
    tex = cv2.copyMakeBorder(tex, 100, 100, 100, 100, cv2.BORDER_CONSTANT, value=255)  # white paper
    Hn = plane_pose((0.5 * w, 0.5 * h), w / fill * camera.fx / camera.width, tilt_deg, azimuth_deg)
    Y, Z, _, _ = plane_maps(camera, Hn)
    mx = (Y * PX_PER_MM + 100 - 0.5).astype(np.float32)
    my = ((h - Z) * PX_PER_MM + 100 - 0.5).astype(np.float32)
    img = cv2.remap(cv2.GaussianBlur(tex, (0, 0), 1.0), mx, my, cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_CONSTANT, borderValue=110)
    img = 30 + 0.8 * img
    if blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_px)
    img = img + noise * rng.standard_normal(img.shape).astype(np.float32)
    ok, buf = cv2.imencode(".jpg", np.clip(np.round(img), 0, 255).astype(np.uint8),
                           [cv2.IMWRITE_JPEG_QUALITY, 90])
    return buf.tobytes()


def _upsample(grid: np.ndarray, step: int, width: int, height: int) -> np.ndarray:
    """Bilinear values at every pixel (width x height) of a map sampled every `step` px."""
    import cv2

    u = (np.arange(width, dtype=np.float32) / step)[None, :].repeat(height, 0)
    v = (np.arange(height, dtype=np.float32) / step)[:, None].repeat(width, 1)
    return cv2.remap(grid, u, v, cv2.INTER_LINEAR)


def _project(Hn: np.ndarray, camera: Camera, yz: np.ndarray) -> np.ndarray:
    """(n, 2) pixels of plane points yz (n, 2) mm."""
    q = Hn @ np.vstack([yz.T, np.ones(len(yz))])
    u, v = camera.distort(q[0] / q[2], q[1] / q[2])
    return np.column_stack([u, v])


def synth_photos(crossing, manifest_path, out_dir, *, wear=None, templates=None,
                 camera: Camera | None = None, tilt_deg: float = 15.0, seed: int = 0,
                 force: bool = False, progress=None, **look) -> dict:
    """Photos of the templates of a package (all, or the ids in `templates`) seated on
    `crossing` worn by `wear`, into out_dir: `Tnn.jpg` and `Tnn.jpg.truth.json` each.
    The view of each photo: tilt_deg off square towards a seeded direction above the
    rail (azimuth 30..150 degrees); `look` passes blur_px, noise, light, glare, rust,
    jpeg_quality, fill on to render_photo. Returns the truths by template id."""
    import json as _json

    from .. import _json as stable_json
    from .._io import atomic_write_bytes, atomic_write_text, staged_dir
    from ..scan.compare import check_package
    from ..scan.wear import validate_wear
    from ..templates import build_plates
    from ..templates.device import Device

    say = progress or (lambda m: None)
    mp = Path(manifest_path)
    mp = mp / "manifest.json" if mp.is_dir() else mp
    try:
        manifest = _json.loads(mp.read_text(encoding="utf-8"))
        device = Device.model_validate(manifest["device"])
    except (OSError, ValueError, KeyError, TypeError):
        raise PhotoSynthError(f"{mp}: not a readable template manifest: give the manifest.json "
                              "of a make-templates folder") from None
    if manifest.get("design", {}).get("hash") not in (None, crossing.hash):
        raise PhotoSynthError(f"{mp}: the templates are for design {manifest['design'].get('name')!r}, "
                              f"not {crossing.name!r}: give that design's package")
    # the plates are drawn from the manifest's device: files edited since would not be
    # what the photos show (read-photos and compare refuse such a package too)
    check_package(mp, manifest, advice="make the templates again with make-templates")
    wear = validate_wear(wear)
    plates = build_plates(crossing, device)
    if templates:
        known = {p.id for p in plates}
        bad = [t for t in templates if t not in known]
        if bad:
            raise PhotoSynthError(f"template {bad[0]} is not in the package (T01..T{len(plates):02d})")
        plates = [p for p in plates if p.id in templates]
    cam = camera or phone_camera(dist=(0.06, -0.12, 0.0005, -0.0003, 0.0))
    rng = np.random.default_rng(seed)
    truths = {}
    with staged_dir(Path(out_dir), force) as stage:
        for p in plates:
            az = float(rng.uniform(30.0, 150.0))
            s = int(rng.integers(0, 2 ** 31))
            say(f"photo of {p.id} ({tilt_deg:g} deg off square)")
            truth = plate_truth(crossing, wear, p)
            jpg, view = render_photo(crossing, p, wear, cam, tilt_deg=tilt_deg, azimuth_deg=az,
                                     seed=s, lift_mm=truth["lift_mm"], **look)
            atomic_write_bytes(stage / f"{p.id}.jpg", jpg)
            truth = {"schema": TRUTH_SCHEMA, "template": p.id, "x_mm": float(p.x),
                     "design": {"name": crossing.name, "hash": crossing.hash},
                     "void_floor_mm": VOID_FLOOR_MM, **truth, "view": view, "wear": wear}
            atomic_write_text(stage / f"{p.id}.jpg.truth.json", stable_json.dumps(truth))
            truths[p.id] = truth
    return truths
