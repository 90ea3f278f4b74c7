"""Pinhole camera with Brown-Conrady lens distortion, and its calibration from ChArUco photos.

Pixels: u right, v down, the centre of the top-left pixel at (0, 0). Normalised image
coordinates (x, y) = ((u - cx) / fx, (v - cy) / fy) of the undistorted ray; distortion
(OpenCV's model, the coefficients OpenCV's calibrateCamera gives):
    r^2 = x^2 + y^2,  radial = 1 + k1 r^2 + k2 r^4 + k3 r^6
    x_d = x radial + 2 p1 x y + p2 (r^2 + 2 x^2),  y_d = y radial + p1 (r^2 + 2 y^2) + 2 p2 x y
A calibration file (`calibrate-camera`) is JSON: width, height (px), fx, fy, cx, cy (px),
dist [k1, k2, p1, p2, k3], the reprojection RMS (px) and the photos used.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..errors import CrossgaugeError

CALIBRATION_SCHEMA = "crossgauge.camera/1"
FULL_FRAME_DIAGONAL_MM = 43.27  # 36 x 24 mm: "35 mm-equivalent" focal lengths refer to it


class CalibrationError(CrossgaugeError):
    """A camera calibration cannot be made or read."""


@dataclass(frozen=True)
class Camera:
    width: int  # px
    height: int  # px
    fx: float  # px
    fy: float  # px
    cx: float  # px
    cy: float  # px
    dist: tuple = (0.0, 0.0, 0.0, 0.0, 0.0)  # k1, k2, p1, p2, k3
    rms_px: float | None = None
    photos: tuple = field(default=())

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def distort(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel (u, v) of normalised undistorted coordinates (x, y) (any shape)."""
        k1, k2, p1, p2, k3 = (list(self.dist) + [0.0] * 5)[:5]
        r2 = x * x + y * y
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
        yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
        return self.fx * xd + self.cx, self.fy * yd + self.cy

    def undistort(self, uv: np.ndarray) -> np.ndarray:
        """(n, 2) normalised undistorted coordinates of pixels uv (n, 2) (OpenCV's iteration)."""
        import cv2

        pts = np.ascontiguousarray(uv, dtype=np.float64).reshape(-1, 1, 2)
        crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10)
        return cv2.undistortPoints(pts, self.K, np.array(self.dist, dtype=float), None, None, None,
                                   crit).reshape(-1, 2)

    def to_json(self) -> str:
        d = asdict(self)
        d = {"schema": CALIBRATION_SCHEMA, **d, "dist": list(self.dist), "photos": list(self.photos)}
        from .. import _json as stable_json

        return stable_json.dumps(d)


def phone_camera(width: int = 4000, height: int = 3000, focal_35mm: float = 26.0,
                 dist=(0.0, 0.0, 0.0, 0.0, 0.0)) -> Camera:
    """A phone's main camera: 12 MP 4:3, the focal length as its 35 mm equivalent (26 mm
    is the usual wide main camera), square pixels, the principal point at the centre."""
    f = focal_35mm / FULL_FRAME_DIAGONAL_MM * float(np.hypot(width, height))
    return Camera(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0, tuple(float(v) for v in dist))


def read_grey(path) -> np.ndarray | None:
    """A photo as 8-bit grey levels (cv2.imread), None when OpenCV cannot decode it.
    Raises CrossgaugeError for a JPEG whose data end early (a truncated or half-copied
    file): libjpeg then says so on the process's stderr and OpenCV returns the image
    padded grey; its message is caught here (the file descriptor, as libjpeg writes to it
    from C) and turned into the reason, so that nothing precedes the one-line error."""
    import os
    import sys
    import tempfile

    import cv2

    with tempfile.TemporaryFile() as said:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(said.fileno(), 2)
        try:
            grey = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        said.seek(0)
        text = said.read().decode("utf-8", errors="replace")
    if "Premature end" in text or "Corrupt JPEG" in text:
        raise CrossgaugeError(f"{Path(path).name}: the JPEG data end early or are corrupt (a truncated "
                              "or partly copied file): copy the photo from the camera again")
    return grey


def load_calibration(path) -> Camera:
    p = Path(path)
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
        if d.get("schema") != CALIBRATION_SCHEMA:
            raise ValueError("schema")
        return Camera(int(d["width"]), int(d["height"]), float(d["fx"]), float(d["fy"]),
                      float(d["cx"]), float(d["cy"]), tuple(float(v) for v in d["dist"]),
                      d.get("rms_px"), tuple(d.get("photos", ())))
    except FileNotFoundError:
        raise CalibrationError(f"calibration {p} not found: make one with crossgauge calibrate-camera") from None
    except (OSError, ValueError, KeyError, TypeError):
        raise CalibrationError(f"{p}: not a crossgauge camera calibration ({CALIBRATION_SCHEMA}): "
                               "make one with crossgauge calibrate-camera") from None


def look_at(camera_pos: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """World-to-camera rotation (3, 3) of a camera at camera_pos looking at target, image
    up along `up` (camera axes: x right, y down, z forward)."""
    fwd = np.asarray(target, float) - np.asarray(camera_pos, float)
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    return np.vstack([right, down, fwd])
