"""Calibrating the laser plane and rail frame from images of a known target.

The target (TARGET.toml, see `laser/target-staircase.toml`) stands on the device's feet
where the rail would be, so its known profile is given in the rail frame: a staircase
gauge block (``kind = "staircase"``: tread edges ``edges_y_mm``, tread heights
``heights_z_mm`` and the flanks' angle ``flank_deg``, 90 for square steps) or any known
profile (``kind = "profile"``: ``profile`` names a ``y_mm,z_mm`` CSV beside the TOML, a
block measured on a coordinate measuring machine). The profile must fix both directions:
slopes and corners at several depths, as a staircase with flanks has (a smooth rail
crown alone may leave the lateral position and the plane's tilt weakly fixed).

The camera's intrinsics and lens distortion come from the starting device file (a
camera calibration, e.g. OpenCV's with a ChArUco board); its laser plane and rail frame
are the starting guess (the frame's drawing: within ~10 mm and ~5 degrees). For the
image points of the line (crossgauge.laser.line), undistorted to normalised rays, the
rail-to-camera pose (rotation vector, translation: 6 numbers) is fitted so that the rays'
intersections with the pose's plane x = 0 lie on the target's profile: robust least
squares (scipy, soft-L1) on the point-to-profile distance, first at a 1 mm scale, then,
without the points within 1.5 mm of a corner (where the lens blur rounds the line), at
0.05 mm. The plane pose is fully fixed by a profile with corners at several depths (a
planar homography from a known shape, Zhang 2000), which a staircase of unequal treads is.

Procedure: stand the target on the device's feet, square to the line, under the hood;
take three or more images; run ``crossgauge calibrate-laser T*.png --target TARGET.toml
--device START.toml -o LASER.toml``. The output is the starting device with the fitted
plane and frame and a [calibration] record (residual RMS, points).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal, Optional

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ..errors import CrossgaugeError


class CalibrationError(CrossgaugeError):
    """A target file is bad or the calibration cannot be trusted."""


class Target(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str = Field(min_length=1)
    description: str = ""
    kind: Literal["staircase", "profile"] = "staircase"
    edges_y_mm: tuple[float, ...] = ()
    heights_z_mm: tuple[float, ...] = ()
    flank_deg: float = Field(default=90.0, ge=20.0, le=90.0)
    profile: Optional[str] = None
    profile_yz: tuple[tuple[float, float], ...] = ()  # read from `profile`

    @model_validator(mode="after")
    def _shape(self):
        if self.kind == "staircase":
            e, z = np.asarray(self.edges_y_mm), np.asarray(self.heights_z_mm)
            if len(z) < 3 or len(e) != len(z) + 1:
                raise ValueError("a staircase needs 3 or more heights_z_mm and one more edges_y_mm")
            run = np.abs(np.diff(z)) / np.tan(np.radians(self.flank_deg))
            half = np.r_[0.0, run / 2, 0.0]  # each flank centred on its edge
            if np.any(np.diff(e) - half[:-1] - half[1:] < 5.0):
                raise ValueError("edges_y_mm must increase, treads 5 mm wide or more "
                                 "between the flanks")
            if len(set(np.round(z, 3))) < 3:
                raise ValueError("heights_z_mm need three different heights (else the plane's tilt is free)")
        elif len(self.profile_yz) < 10:
            raise ValueError("a profile target needs `profile`, a y_mm,z_mm CSV of 10 or more points")
        return self

    def polyline(self) -> np.ndarray:
        """The target's surface (n, 2) rail-frame (y, z) mm, left to right; a staircase
        with its end faces 20 mm down."""
        if self.kind == "profile":
            return np.asarray(self.profile_yz, dtype=float)
        e, z = self.edges_y_mm, self.heights_z_mm
        cot = 1.0 / np.tan(np.radians(self.flank_deg))
        low = min(z) - 20.0
        pts = [(e[0], low), (e[0], z[0])]
        for i in range(1, len(z)):
            half = 0.5 * abs(z[i] - z[i - 1]) * cot
            pts += [(e[i] - half, z[i - 1]), (e[i] + half, z[i])]
        pts += [(e[-1], z[-1]), (e[-1], low)]
        return np.asarray(pts, dtype=float)


def load_target(path) -> Target:
    from .device import read_toml

    p = Path(path)
    data = read_toml(p, "target file", "TARGET.toml (e.g. laser/target-staircase.toml)",
                     CalibrationError)
    t = dict(data.get("target", {}))
    if t.get("profile"):
        from ..profiles import read_profile

        prof = read_profile(p.parent / t["profile"], kind="rail")
        t["profile_yz"] = tuple(zip(prof.y.tolist(), prof.z.tolist()))
    try:
        return Target.model_validate(t)
    except ValidationError as err:
        e = err.errors()[0]
        loc = ".".join(str(v) for v in e["loc"]) or "target"
        raise CalibrationError(f"{p}: target.{loc}: {e['msg'].removeprefix('Value error, ')}") from None


def distance_to_polyline(pts: np.ndarray, poly: np.ndarray,
                         max_segment_mm: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(distance (k,) mm of points (k, 2) to the polyline (n, 2), the nearest segment's
    index (k,)). max_segment_mm: longer segments are gaps (a sampled truth profile's
    shadows), not part of the line."""
    a, b = poly[:-1], poly[1:]
    if max_segment_mm is not None:
        short = np.hypot(*(b - a).T) <= max_segment_mm
        a, b = a[short], b[short]
    ab = b - a
    L2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    t = np.clip(((pts[:, None, :] - a[None]) * ab[None]).sum(-1) / L2[None], 0.0, 1.0)
    d = np.linalg.norm(pts[:, None, :] - (a[None] + t[..., None] * ab[None]), axis=-1)
    k = np.argmin(d, axis=1)
    return d[np.arange(len(pts)), k], k


def line_rays(images, device) -> list[np.ndarray]:
    """The normalised rays (k, 2) of the line points of each image."""
    import cv2

    from .line import choose, find_candidates

    out = []
    for img in images:
        c = find_candidates(img, device.line)
        on = choose(c.col, c.pos, c.amp, device.line) & ~c.glare
        u, v = (c.col[on].astype(float), c.pos[on]) if device.line.scan == "columns" else \
            (c.pos[on], c.col[on].astype(float))
        if len(u) == 0:
            out.append(np.zeros((0, 2)))
            continue
        m = cv2.undistortPoints(np.column_stack([u, v]).reshape(-1, 1, 2), device.K, device.dist)
        out.append(m.reshape(-1, 2))
    return out


def fit_pose(rays: np.ndarray, target: Target, R0: np.ndarray, t0: np.ndarray):
    """(R, t, residuals of the points used (mm), used mask) of the rail-to-camera pose
    that puts the rays' plane points on the target (module docstring)."""
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    from .triangulate import normalised_to_rail

    poly = target.polyline()
    corners = poly[1:-1]

    def pose(q):
        return Rotation.from_rotvec(q[:3]).as_matrix() @ R0, t0 + q[3:]

    def res(q, m):
        y, z = normalised_to_rail(m, *pose(q))
        p = np.column_stack([y, z])
        d = distance_to_polyline(np.nan_to_num(p, nan=1e6), poly)[0]
        return d

    # translations in mm and rotations in rad differ by ~500 (the stand-off): scale
    x_scale = np.r_[np.full(3, 1e-3), np.full(3, 0.5)]
    coarse = rays[::max(1, len(rays) // 400)]  # 400 points find the basin
    q = least_squares(res, np.zeros(6), args=(coarse,), loss="soft_l1", f_scale=1.0,
                      x_scale=x_scale).x
    y, z = normalised_to_rail(rays, *pose(q))
    near = np.min(np.hypot(y[:, None] - corners[None, :, 0], z[:, None] - corners[None, :, 1]), axis=1)
    use = near > 1.5
    q = least_squares(res, q, args=(rays[use],), loss="soft_l1", f_scale=0.05, x_scale=x_scale,
                      xtol=1e-12, ftol=1e-12).x
    R, t = pose(q)
    return R, t, res(q, rays[use]), use


def calibrate(images, target: Target, device, *, max_rms_mm: float = 0.1,
              min_points: int = 300):
    """(calibrated LaserDevice, record) from images (arrays) of `target` on `device`.

    Refuses (CalibrationError) a fit whose RMS residual exceeds max_rms_mm (the target
    is not where the start device says, or not the target named) or that rests on fewer
    than min_points points."""
    from .device import LaserDevice, device_fields

    rays = np.vstack(line_rays(images, device))
    if len(rays) < min_points:
        raise CalibrationError(f"only {len(rays)} line points in {len(images)} images (need "
                               f"{min_points}): check the exposure and that the target is in view")
    R0, t0 = device.rail_to_camera()
    # 1500 points spread over the images fix 6 numbers to a few micrometres; more only
    # cost time
    R, t, r, use = fit_pose(rays[::max(1, len(rays) // 1500)], target, R0, t0)
    inl = r < 0.5  # soft-L1 leaves outliers in the residuals: the RMS is of the inliers
    rms = float(np.sqrt(np.mean(r[inl] ** 2))) if inl.any() else np.inf
    share = float(inl.mean()) if len(inl) else 0.0  # no point off the target's corners: none fits
    if not np.isfinite(rms) or rms > max_rms_mm or share < 0.8:
        raise CalibrationError(
            f"calibration not trustworthy: {100 * share:.0f} % of the points within 0.5 mm "
            f"of the target, RMS {rms:.3f} mm (need {max_rms_mm} mm; inf: no point fits): check the --target file, "
            "that the target stands on the device's feet, and that --device is close (10 mm, 5 deg)")
    f = device_fields(R, t)
    rec = {"target": target.name, "images": len(images), "points": int(inl.sum()),
           "rms_mm": round(rms, 5),
           "moved_mm": round(float(np.linalg.norm(t - t0)), 4),
           "turned_deg": round(float(np.degrees(np.arccos(np.clip((np.trace(R0.T @ R) - 1) / 2, -1, 1)))), 5),
           "method": "point-to-profile robust least squares (soft-L1), corners excluded"}
    data = device.model_dump()
    data["laser"].update(plane_normal=f["plane_normal"], plane_distance_mm=f["plane_distance_mm"])
    data["rail"].update(origin_mm=f["origin_mm"], up=f["up"])
    data["calibration"] = rec
    return LaserDevice.model_validate(data), rec
