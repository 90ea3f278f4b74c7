"""The ChArUco camera-calibration board, written as a PDF at true scale (A4 landscape).

A chessboard of 9 x 6 squares of 30 mm with ArUco markers of 22 mm in the white squares
(OpenCV's CharucoBoard, dictionary DICT_5X5_100: another dictionary than the templates'
DICT_4X4_250, so a board is never taken for a template). 270 x 180 mm fits A4 (297 x 210)
with the 13.5 / 15 mm margins a printer leaves. Print at 100 % ("actual size"), then
measure one square: calibrate-camera takes the square size as printed (--square-mm).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

SQUARES = (9, 6)  # columns, rows
SQUARE_MM = 30.0
MARKER_MM = 22.0
DICTIONARY = "DICT_5X5_100"
PAGE_MM = (297.0, 210.0)  # A4 landscape
PX_PER_MM = 10  # raster of the board inside the PDF: 0.1 mm, a quarter of a printer dot at 600 dpi


def charuco_board(square_mm: float = SQUARE_MM, marker_mm: float = MARKER_MM):
    import cv2

    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, DICTIONARY))
    return cv2.aruco.CharucoBoard(SQUARES, square_mm, marker_mm * square_mm / SQUARE_MM, d)


def write_board_pdf(path: Path) -> None:
    """The board, centred on an A4 landscape page, as a PDF (same bytes every time)."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .._io import atomic_write_bytes

    w, h = SQUARES[0] * SQUARE_MM, SQUARES[1] * SQUARE_MM
    img = charuco_board().generateImage((int(w * PX_PER_MM), int(h * PX_PER_MM)), marginSize=0, borderBits=1)
    fig = plt.figure(figsize=(PAGE_MM[0] / 25.4, PAGE_MM[1] / 25.4))
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, PAGE_MM[0])
    ax.set_ylim(0, PAGE_MM[1])
    ax.axis("off")
    x0, y0 = (PAGE_MM[0] - w) / 2, (PAGE_MM[1] - h) / 2
    ax.imshow(img, cmap="gray", vmin=0, vmax=255, extent=(x0, x0 + w, y0, y0 + h),
              interpolation="nearest")
    ax.text(x0, y0 - 6, f"crossgauge ChArUco board: {SQUARES[0]} x {SQUARES[1]} squares of "
            f"{SQUARE_MM:g} mm, markers {MARKER_MM:g} mm, {DICTIONARY}. Print at 100 %; "
            "check a square with a rule.", fontsize=7)
    buf = io.BytesIO()
    fig.savefig(buf, format="pdf", metadata={"CreationDate": None, "Creator": "crossgauge",
                                             "Producer": "crossgauge"})
    plt.close(fig)
    atomic_write_bytes(Path(path), buf.getvalue())


def calibrate(photos, square_mm: float = SQUARE_MM, progress=None):
    """A Camera calibrated from photos of the printed board (OpenCV calibrateCamera on the
    ChArUco corners; k1, k2, p1, p2, k3)."""
    import cv2

    from ..errors import CrossgaugeError
    from .camera import Camera, CalibrationError, read_grey

    say = progress or (lambda m: None)
    board = charuco_board(square_mm, MARKER_MM * square_mm / SQUARE_MM)
    det = cv2.aruco.CharucoDetector(board)
    objs, imgs, used, size = [], [], [], None
    for ph in photos:
        try:
            gray = read_grey(ph)
        except CrossgaugeError as err:
            raise CalibrationError(str(err)) from None
        if gray is None:
            raise CalibrationError(f"{Path(ph).name}: not a readable image: give JPEG or PNG photos")
        if size is not None and gray.shape[::-1] != size:
            raise CalibrationError(f"{Path(ph).name}: {gray.shape[1]} x {gray.shape[0]} px, the others "
                                   f"{size[0]} x {size[1]}: use photos of one camera at one size")
        size = gray.shape[::-1]
        corners, ids, _, _ = det.detectBoard(gray)
        say(f"{Path(ph).name}: {0 if ids is None else len(ids)} board corners")
        if ids is None or len(ids) < 8:
            continue
        obj, img = board.matchImagePoints(corners, ids)
        objs.append(obj.astype(np.float32))
        imgs.append(img.astype(np.float32))
        used.append(Path(ph).name)
    if len(objs) < 3:
        raise CalibrationError(f"the board was found in {len(objs)} of {len(list(photos))} photos (need 3, "
                               "each with 8 or more corners): photograph the whole printed board from "
                               "several angles, in focus")
    rms, K, dist, _, _ = cv2.calibrateCamera(objs, imgs, size, None, None)
    d = [float(v) for v in np.ravel(dist)[:5]]
    return Camera(int(size[0]), int(size[1]), float(K[0, 0]), float(K[1, 1]), float(K[0, 2]),
                  float(K[1, 2]), tuple(d), round(float(rms), 4), tuple(used))
