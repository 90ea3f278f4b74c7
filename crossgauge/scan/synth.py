"""Synthetic scans of a crossing: what a line-laser or handheld scanner would give.

`synth_scan(crossing, out_path, wear=..., pose=..., ...)` samples the design's upper
surface (plus the wear patches of `crossgauge.scan.wear`) the way a scanner does:

- scan lines across the crossing (planes x = const) whose spacing changes smoothly along
  the crossing (the operator's speed changes), points along each line with jittered
  spacing;
- occlusion: the camera looks down at `camera_tilt_deg` from the vertical, towards +y,
  so a point hidden behind a higher part of the same line (the flangeway floors next to
  a gauge face) is not seen;
- Gaussian noise along z (`noise_mm`), a fraction of outliers, a rigid pose (`pose`: a
  4x4 design-to-scan transform in mm, or "random" for a seeded random rotation and a
  translation of up to `far_mm`), and metres or millimetres.

The truth is written beside the scan as `<scan>.truth.json`: the applied pose, wear and
noise, and what `compare` should find (largest void and its place, volumes, per station
voids and grinding heights at the default template stations). Deterministic: same inputs
and seed, same bytes.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from .._io import atomic_write_bytes, atomic_write_text, check_output_file
from ..errors import CrossgaugeError
from .io import SCAN_SUFFIXES, write_points
from .wear import validate_wear, wear_offset

TRUTH_SCHEMA = "crossgauge.scan-truth/1"


class SynthError(CrossgaugeError):
    """A synthetic scan cannot be made with these settings."""


def random_pose(seed: int, far_mm: float = 5000.0) -> np.ndarray:
    """A seeded 4x4 rigid transform (mm): uniform random rotation, translation up to far_mm."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed + 7919)
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    T[:3, 3] = rng.uniform(-far_mm, far_mm, 3)
    return T


def _lines(x0: float, x1: float, spacing: float, rng) -> np.ndarray:
    """x (mm) of the scan lines: spacing varying +-35 % along the crossing, jittered."""
    xs = [x0]
    phase = rng.uniform(0, 2 * np.pi)
    while True:
        s = spacing * (1.0 + 0.35 * np.sin(2 * np.pi * xs[-1] / 730.0 + phase))
        s *= rng.uniform(0.9, 1.1)
        if xs[-1] + s > x1:
            break
        xs.append(xs[-1] + s)
    return np.array(xs)


def _visible(y: np.ndarray, z: np.ndarray, tilt_deg: float) -> np.ndarray:
    """Points of one line (y increasing) seen by a camera tilted towards +y."""
    if tilt_deg <= 0:
        return np.ones(len(y), dtype=bool)
    c = 1.0 / np.tan(np.radians(tilt_deg))
    h = z - y * c  # the ray from (y_p, z_p) towards the camera climbs 1/c per mm of y
    # Hidden when some later point of the line rises above the ray: suffix max test.
    later = np.maximum.accumulate(h[::-1])[::-1]
    later = np.concatenate([later[1:], [-np.inf]])
    return h >= later - 1e-9


def _scan_line(crossing, wear, x: float, y: np.ndarray, *, tilt_deg: float, scene=None,
               seed: int = 0, rng=None):
    """One scan line at x: the crossing sampled at lateral positions y (mm) and, with a
    `scene`, the track around it at the scene's clutter spacing; the points the scanner
    sees. Returns (y, z, on_crossing, dz/dy), all for the seen points, y increasing."""
    sec = crossing.section(float(x), max_step=0.25)
    z = sec.height(y) + wear_offset(crossing, wear, np.full_like(y, x), y)
    on = np.ones(len(y), dtype=bool)
    if scene is not None:
        from .track import scene_height

        a, b = scene.scene_y_mm
        n = int((b - a) / scene.clutter_point_mm)
        yc = a + scene.clutter_point_mm * (np.arange(n) + rng.uniform(0.0, 1.0, n))
        ya, yb = sec.y_range
        yc = yc[(yc < ya) | (yc > yb)]  # under the crossing only the crossing is seen
        zc = scene_height(crossing, scene, np.full_like(yc, x), yc, seed)
        o = np.argsort(np.concatenate([y, yc]), kind="stable")
        y, z = np.concatenate([y, yc])[o], np.concatenate([z, zc])[o]
        on = np.concatenate([on, np.zeros(len(yc), dtype=bool)])[o]
    dzdy = np.gradient(z, y) if len(y) > 1 else np.zeros_like(y)
    if scene is not None:
        from .track import visible_from

        vis = visible_from(y, z, scene.scanner_y_mm, scene.scanner_z_mm)
    else:
        vis = _visible(y, z, tilt_deg)
    return y[vis], z[vis], on[vis], dzdy[vis]


def sample_surface(crossing, wear: list[dict], *, line_mm: float, point_mm: float,
                   tilt_deg: float, seed: int, x_range=None, scene=None):
    """Scanner samples of the (worn) surface, design frame, before noise and pose; with a
    `scene` (track.TrackScene) the track around the crossing too, seen from its scanner.

    Returns (pts (n, 3) float64 mm, normals (n, 3), line index (n,) int64, on the
    crossing (n,) bool).
    """
    rng = np.random.default_rng(seed)
    x0, x1 = x_range or crossing.x_extent
    xs = _lines(x0 + 5.0, x1 - 5.0, line_mm, rng)
    out, nor, idx, onc = [], [], [], []
    for k, x in enumerate(xs):
        sec = crossing.section(float(x), max_step=0.25)
        ya, yb = sec.y_range
        n = int((yb - ya) / point_mm)
        y = ya + point_mm * (np.arange(n) + rng.uniform(0.0, 1.0, n))
        y = y[y < yb]
        y, z, on, dzdy = _scan_line(crossing, wear, x, y, tilt_deg=tilt_deg, scene=scene,
                                    seed=seed, rng=rng)
        p = np.column_stack([np.full_like(y, x), y, z])
        nn = np.column_stack([np.zeros_like(y), -dzdy, np.ones_like(y)])
        nn /= np.linalg.norm(nn, axis=1, keepdims=True)
        out.append(p)
        nor.append(nn)
        idx.append(np.full(len(y), k))
        onc.append(on)
    return np.vstack(out), np.vstack(nor), np.concatenate(idx), np.concatenate(onc)


def truth_metrics(crossing, wear: list[dict], device=None, max_slope: float = 1.0,
                  step: float = 0.5, view: dict | None = None) -> dict:
    """What compare should find for this wear (vertical offsets, mm / mm^3).

    Volumes: the integral of the positive (grind) and negative (missing) offsets over the
    running surface (design slope <= max_slope), on a `step` mm grid.
    view: how the scan saw the crossing ({"tilt_deg", "scene", "seed", "x_range"}); each
    station then also gets `seen`: the fraction of its bands the scanner sees (0 outside
    the scan's x range) and the void and grinding heights over the seen part alone.
    """
    from .deviation import design_surface

    surf = design_surface(crossing)
    res: dict = {"max_missing_mm": 0.0, "max_missing_at_mm": None, "max_above_mm": 0.0,
                 "grind_volume_mm3": 0.0, "missing_volume_mm3": 0.0}
    if wear:
        xa = min(p["x_mm"][0] for p in wear)
        xb = max(p["x_mm"][1] for p in wear)
        gx = np.arange(np.floor(xa), np.ceil(xb) + step, step)
        gy = np.arange(surf.gy[0], surf.gy[-1], step)
        X, Y = np.meshgrid(gx, gy, indexing="ij")
        dz = wear_offset(crossing, wear, X.ravel(), Y.ravel())
        ok = np.nan_to_num(surf.slope_at(X.ravel(), Y.ravel()), nan=9.0) <= max_slope
        dz = np.where(ok, dz, 0.0)
        i = int(np.argmin(dz))
        res["max_missing_mm"] = round(float(max(-dz[i], 0.0)), 5)
        res["max_missing_at_mm"] = [round(float(X.ravel()[i]), 2), round(float(Y.ravel()[i]), 2)]
        res["max_above_mm"] = round(float(max(dz.max(), 0.0)), 5)
        res["grind_volume_mm3"] = round(float(np.clip(dz, 0, None).sum() * step * step), 2)
        res["missing_volume_mm3"] = round(float(np.clip(-dz, 0, None).sum() * step * step), 2)
    if device is not None:
        from ..templates import build_plates

        st = []
        for p in build_plates(crossing, device):
            ys = [np.arange(a, b + 1e-9, 0.05) for a, b in p.edge.bands]
            y = np.concatenate(ys) if ys else np.zeros(0)
            dz = wear_offset(crossing, wear, np.full_like(y, p.x), y)
            vmax = float(max(0.0, -dz.min())) if len(y) else 0.0  # 0.0, never -0.0
            st.append({"x_mm": round(float(p.x), 3),
                       "void_max_mm": round(vmax, 5),
                       "void_max_y_mm": round(float(y[np.argmin(dz)]), 2) if vmax > 0 else None,
                       "grind_max_mm": round(float(max(dz.max(), 0.0)), 5) if len(y) else 0.0})
            if view is not None:
                st[-1]["seen"] = _seen_at(crossing, wear, float(p.x), y, view)
        res["stations"] = st
    return res


def _seen_at(crossing, wear, x: float, y_band: np.ndarray, view: dict) -> dict:
    """The part of a station's bands (lateral samples y_band, mm) the scanner sees."""
    x0, x1 = view.get("x_range") or crossing.x_extent
    none = {"fraction": 0.0, "void_max_mm": None, "grind_max_mm": None}
    if not len(y_band) or not (x0 + 5.0 <= x <= x1 - 5.0):
        return none
    sec = crossing.section(x, max_step=0.25)
    y = np.arange(sec.y_range[0], sec.y_range[1], 0.05)
    rng = np.random.default_rng(0)  # the clutter's lateral jitter only
    ys, _, on, _ = _scan_line(crossing, wear, x, y, tilt_deg=view["tilt_deg"],
                              scene=view.get("scene"), seed=view["seed"], rng=rng)
    ys = ys[on]
    # a band sample is seen when a seen crossing sample lies within 0.5 mm of it
    k = np.searchsorted(ys, y_band)
    near = np.minimum(np.abs(y_band - ys[np.clip(k, 0, len(ys) - 1)]),
                      np.abs(y_band - ys[np.clip(k - 1, 0, len(ys) - 1)])) <= 0.5
    if not near.any():
        return none
    dz = wear_offset(crossing, wear, np.full(near.sum(), x), y_band[near])
    return {"fraction": round(float(near.mean()), 4),
            "void_max_mm": round(float(max(0.0, -dz.min())), 5),
            "grind_max_mm": round(float(max(0.0, dz.max())), 5)}


def level_pose(seed: int, far_mm: float = 5000.0, tilt_deg: float = 1.0) -> np.ndarray:
    """A seeded 4x4 transform (mm) of a scanner levelled on site: any heading about z, a
    tilt of up to tilt_deg (cant and gradient), a horizontal shift of up to far_mm."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed + 7919)
    heading = rng.uniform(-np.pi, np.pi)
    tilt = np.radians(tilt_deg) * rng.uniform(-1.0, 1.0, 2)
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("zxy", [heading, tilt[0], tilt[1]]).as_matrix()
    T[:3, 3] = [*rng.uniform(-far_mm, far_mm, 2), rng.uniform(-0.1, 0.1) * far_mm]
    return T


def synth_scan(crossing, out_path, *, wear=None, pose="random", units: str = "mm",
               noise_mm: float = 0.02, outlier_fraction: float = 0.001,
               line_mm: float = 1.0, point_mm: float = 0.3, camera_tilt_deg: float = 20.0,
               seed: int = 0, far_mm: float = 5000.0, normals: bool = False,
               colours: bool = False, binary: bool = True, double: bool = True,
               x_range=None, device=None, force: bool = False, scene=None,
               offset_mm=None, intensity: bool = False) -> dict:
    """Write a synthetic scan of `crossing` to `out_path` and its truth beside it.

    out_path : .ply, .pcd, .xyz, .pts or .csv. wear : list of patches (see wear.py).
    pose : 4x4 design-to-scan transform (mm), "random" (seeded 3-D rotation), "level"
    (seeded heading, tilt up to 1 degree: a levelled scanner on site) or "identity".
    units : "mm" or "m" for the written coordinates. line_mm, point_mm : scan line and
    point spacing (mm). double : float64 coordinates (float32 is too coarse far from the
    origin, which compare refuses). x_range : (x0, x1) mm, the part of the crossing the
    scan covers. scene : a track.TrackScene for a scan in track (bearers, ballast,
    fastenings, other and check rails, seen from one side). offset_mm : (3,) mm added
    after the pose (a national-grid or UTM origin, e.g. (155e6, 463e6, 3e4)).
    intensity : write the laser return intensity as a point property.
    device : a templates Device for the per-station truth (default: the crossing's).
    Returns the truth dict (also written to `<out_path>.truth.json`).
    """
    want_intensity = intensity
    out_path = Path(out_path)
    if out_path.suffix.lower() not in SCAN_SUFFIXES:
        raise SynthError(f"{out_path.name}: use one of {' '.join(SCAN_SUFFIXES)} for the scan")
    if units not in ("mm", "m"):
        raise SynthError(f"units {units!r}: use 'mm' or 'm'")
    truth_path = out_path.with_name(out_path.name + ".truth.json")
    check_output_file(out_path, force)
    check_output_file(truth_path, force)
    wear = validate_wear(wear)
    if any(p["ref"] != "design" for p in wear) and not hasattr(crossing, "wing_gauge_y"):
        raise SynthError("wing-rail-relative wear needs a parametric design (.json)")
    if isinstance(pose, str):
        if pose == "random":
            T = random_pose(seed, far_mm)
        elif pose == "level":
            T = level_pose(seed, far_mm)
        elif pose == "identity":
            T = np.eye(4)
        else:
            raise SynthError(f"pose {pose!r}: give 'random', 'level', 'identity' or a 4x4 matrix")
    else:
        T = np.asarray(pose, dtype=float)
        if T.shape != (4, 4) or not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9):
            raise SynthError("pose must be a 4x4 rigid transform (orthonormal rotation)")
    if offset_mm is not None:
        off = np.asarray(offset_mm, dtype=float)
        if off.shape != (3,) or not np.all(np.isfinite(off)):
            raise SynthError(f"offset {offset_mm!r}: give three numbers (mm)")
        T = T.copy()
        T[:3, 3] += off
    if device is None:
        from ..templates.device import default_device_path
        from ..templates import load_device

        device = load_device(default_device_path(getattr(crossing, "n", None)))
    rng = np.random.default_rng(seed + 1)
    pts, nor, _, on = sample_surface(crossing, wear, line_mm=line_mm, point_mm=point_mm,
                                     tilt_deg=camera_tilt_deg, seed=seed, x_range=x_range,
                                     scene=scene)
    n = len(pts)
    pts[:, 2] += rng.normal(0.0, noise_mm, n)
    n_out = int(round(outlier_fraction * n))
    if n_out:
        k = rng.choice(n, n_out, replace=False)
        # Spurious returns: reflections off the wet steel (a few mm off the surface) and
        # stray points anywhere above the crossing.
        pts[k, 2] += rng.choice([-1.0, 1.0], n_out) * rng.uniform(1.0, 25.0, n_out)
    # intensity: brighter where the surface faces the scanner, as a laser return is
    intensity = np.clip(120 + 100 * np.abs(nor[:, 2]) + rng.normal(0, 8, n), 0, 255)
    scan = pts @ T[:3, :3].T + T[:3, 3]
    nor = nor @ T[:3, :3].T
    if units == "m":
        scan = scan / 1000.0
    rgb = np.repeat(intensity.astype(np.uint8)[:, None], 3, axis=1) if colours else None
    data = write_points(out_path.suffix.lower(), scan, normals=nor if normals else None,
                        colours=rgb, binary=binary, double=double,
                        intensity=intensity.astype(np.float32) if want_intensity else None, units=units)
    view = ({"tilt_deg": camera_tilt_deg, "scene": scene, "seed": seed, "x_range": x_range}
            if scene is not None or x_range is not None else None)
    truth = {
        "schema": TRUTH_SCHEMA,
        "design": {"name": crossing.name, "hash": crossing.hash},
        "scan_file": out_path.name,
        "points": int(n),
        "outliers": int(n_out),
        "units": units,
        "pose_design_to_scan_mm": [[round(float(v), 12) for v in row] for row in T],
        "noise_mm": noise_mm,
        "line_mm": line_mm,
        "point_mm": point_mm,
        "camera_tilt_deg": camera_tilt_deg,
        "seed": seed,
        "x_range_mm": list(x_range) if x_range is not None else None,
        "points_on_crossing": int(on.sum()),
        "track_scene": asdict(scene) if scene is not None else None,
        "wear": wear,
        "sign_convention": "dz < 0: material missing; dz > 0: material above the design",
        "expected": truth_metrics(crossing, wear, device, view=view),
    }
    atomic_write_bytes(out_path, data)
    atomic_write_text(truth_path, json.dumps(truth, indent=2, sort_keys=True) + "\n")
    return truth
