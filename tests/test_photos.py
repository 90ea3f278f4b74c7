"""Template photos (issue 12): synthetic photos of worn crossings read back against the
wear that made them (the truth is the worn surface, not the reader), bad photos refused
with their reason, the calibration board at true scale (its PDF page and, rasterised by
pdftoppm, its squares measured by OpenCV), a camera recovered from board photos."""

import json
import subprocess

import numpy as np
import pytest

from conftest import REPO, require_tool

TPL = REPO / "templates" / "opt1"
# a nose batter and wing-rail wear as a crossing shows them after a few years
WEAR = [{"kind": "nose_batter", "x_mm": [0, 900], "y_mm": [2, 26], "dz_mm": -1.2, "shape": "dome"},
        {"kind": "wing_wear", "ref": "wing_main", "x_mm": [-700, 1300], "y_mm": [3, 35],
         "dz_mm": -0.7, "shape": "dome"}]


@pytest.fixture(scope="module")
def crossing():
    from crossgauge.geometry import load_crossing

    return load_crossing(REPO / "optimisation" / "opt1.json")


@pytest.fixture(scope="module")
def manifest():
    return json.loads((TPL / "manifest.json").read_text())


@pytest.fixture(scope="module")
def shots(tmp_path_factory, crossing):
    """Photos 25 degrees off square: T03 and T06 at 3 MP, T08 at 12 MP (rendered once)."""
    from crossgauge.photos.camera import phone_camera
    from crossgauge.photos.render import synth_photos

    root = tmp_path_factory.mktemp("photos")
    lens = (0.06, -0.12, 0.0005, -0.0003, 0.0)
    small = synth_photos(crossing, TPL, root / "small", wear=WEAR, templates=["T03", "T06"],
                         camera=phone_camera(2000, 1500, dist=lens), tilt_deg=25.0, seed=3, blur_px=0.8)
    big = synth_photos(crossing, TPL, root / "big", wear=WEAR, templates=["T08"],
                       camera=phone_camera(4000, 3000, dist=lens), tilt_deg=25.0, seed=4, blur_px=1.5)
    return root, {**{k: ("small", v) for k, v in small.items()}, **{k: ("big", v) for k, v in big.items()}}


def test_voids_per_station_within_0_1_mm_and_widths_within_1_mm(shots, tmp_path, manifest):
    from crossgauge.photos.read import read_photos

    root, truths = shots
    photos = [root / where / f"{tid}.jpg" for tid, (where, _) in truths.items()]
    res = read_photos(photos, TPL, tmp_path / "out")
    stations = {s["id"]: s for s in res["report"]["stations"]}
    for ph in res["photos"]:
        truth = truths[ph["template"]][1]
        assert abs(ph["tilt_deg"] - 25.0) < 2.0  # the pose is recovered from the markers
        deepest = max(b["void_depth_mm"] for b in truth["bands"])
        # the station record (compare's schema) against the true largest void
        assert abs(stations[ph["template"]]["void_max_mm"] - deepest) <= 0.1, ph["template"]
        for got, want in zip(ph["bands"], truth["bands"]):
            if want["void_depth_mm"] >= 0.3:  # a void a crew acts on: depth and place
                assert abs(got["void_depth_mm"] - want["void_depth_mm"]) <= 0.1, (ph["template"], got, want)
                assert 0 < got["uncertainty_mm"] < 0.1, (ph["template"], got, want)
            if want["void_depth_mm"] >= 0.5:  # width at half depth (shallower: see README)
                assert abs(got["void_width_mm"] - want["void_width_mm"]) <= 1.0, (ph["template"], got, want)
    out = tmp_path / "out"
    assert (out / "report" / "stations.csv").read_text().startswith("id,x_mm,void_area_mm2")
    assert (out / "report" / "report.html").exists()
    assert {p.name for p in out.glob("T*_annotated.jpg")} == {f"{t}_annotated.jpg" for t in truths}


def test_a_blurred_photo_is_read_with_a_warning(shots, tmp_path, crossing):
    """Edge blur past photos.read.SHARP_SIGMA_MM (here 1.6 px on a 3 MP photo, about 0.3 mm
    on the plate, under the 0.35 mm refusal) is read, with a warning in photos.json; the
    sharper photos are not warned about."""
    from crossgauge.photos.camera import phone_camera
    from crossgauge.photos.read import SHARP_SIGMA_MM, read_photos
    from crossgauge.photos.render import synth_photos

    synth_photos(crossing, TPL, tmp_path / "soft", wear=WEAR, templates=["T06"],
                 camera=phone_camera(2000, 1500), tilt_deg=10.0, seed=8, blur_px=1.6)
    res = read_photos([tmp_path / "soft" / "T06.jpg"], TPL, tmp_path / "out")
    ph = res["photos"][0]
    assert ph["blur_sigma_mm"] > SHARP_SIGMA_MM and "may be false" in ph["warnings"][0]
    root, truths = shots
    sharp = read_photos([root / "small" / "T03.jpg"], TPL, tmp_path / "out2")["photos"][0]
    assert sharp["blur_sigma_mm"] < SHARP_SIGMA_MM and sharp["warnings"] == []


def _refused(photo, manifest, word, **opt):
    from crossgauge.photos.read import PhotoError, ReadOptions, read_photo

    with pytest.raises(PhotoError) as err:
        read_photo(photo, manifest, None, ReadOptions(**opt) if opt else None)
    assert word in str(err.value), str(err.value)
    assert photo.name in str(err.value)


def test_bad_photos_are_refused_with_the_reason(shots, tmp_path, crossing, manifest):
    import cv2

    from crossgauge.photos.camera import phone_camera
    from crossgauge.photos.render import synth_photos

    root, truths = shots
    good = root / "small" / "T06.jpg"
    cam = phone_camera(1600, 1200)
    blurred = synth_photos(crossing, TPL, tmp_path / "blur", wear=WEAR, templates=["T06"], camera=cam,
                           tilt_deg=10.0, blur_px=6.0)
    _refused(tmp_path / "blur" / "T06.jpg", manifest, "too blurred")
    synth_photos(crossing, TPL, tmp_path / "steep", wear=WEAR, templates=["T06"], camera=cam, tilt_deg=45.0)
    _refused(tmp_path / "steep" / "T06.jpg", manifest, "too oblique")
    # two of the four markers covered (a hand, dirt)
    img = cv2.imread(str(good))
    found = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_250)).detectMarkers(img)
    for c in found[0][:2]:
        x0, y0 = c.reshape(4, 2).min(axis=0).astype(int) - 10
        x1, y1 = c.reshape(4, 2).max(axis=0).astype(int) + 10
        img[y0:y1, x0:x1] = 170
    covered = tmp_path / "covered.jpg"
    cv2.imwrite(str(covered), img)
    _refused(covered, manifest, "too few markers")
    # a package without this template
    other = {**manifest, "templates": [t for t in manifest["templates"] if t["id"] != "T06"]}
    _refused(good, other, "wrong template")
    # another plate's edge under T06's markers (a plate of another design, same number)
    moved = json.loads(json.dumps(manifest))
    t6 = next(t for t in moved["templates"] if t["id"] == "T06")
    t6["edge_mm"] = [[y, z + 1.5] for y, z in t6["edge_mm"]]
    _refused(good, moved, "wrong template")
    text = tmp_path / "notes.jpg"
    text.write_text("not a photo")
    _refused(text, manifest, "not a readable image")
    del blurred


def test_calibration_board_pdf_is_a4_at_true_scale(tmp_path):
    """The page is A4 (MediaBox in points), and pdftoppm's raster at 300 dpi measured by
    OpenCV's ChArUco detector gives 30 mm squares."""
    import re

    import cv2

    from crossgauge.photos.board import SQUARE_MM, charuco_board, write_board_pdf

    pdftoppm = require_tool("pdftoppm")
    pdf = tmp_path / "board.pdf"
    write_board_pdf(pdf)
    box = [float(v) for v in re.search(rb"/MediaBox \[ ?([\d. ]+)\]", pdf.read_bytes()).group(1).split()]
    assert box[2] * 25.4 / 72 == pytest.approx(297.0, abs=0.01)
    assert box[3] * 25.4 / 72 == pytest.approx(210.0, abs=0.01)
    subprocess.run([pdftoppm, "-r", "300", "-gray", "-png", str(pdf), str(tmp_path / "b")], check=True)
    gray = cv2.imread(str(next(tmp_path.glob("b*.png"))), cv2.IMREAD_GRAYSCALE)
    corners, ids, _, _ = cv2.aruco.CharucoDetector(charuco_board()).detectBoard(gray)
    assert ids is not None and len(ids) == 8 * 5  # every inner corner of 9 x 6 squares
    obj = charuco_board().getChessboardCorners()[ids.ravel()][:, :2]
    img = corners.reshape(-1, 2)
    M, _ = cv2.estimateAffinePartial2D(obj.astype(np.float32), img.astype(np.float32))
    mm_per_px = 25.4 / 300
    assert np.hypot(*M[:, 0]) * mm_per_px == pytest.approx(1.0, abs=0.002)  # 0.06 mm over 30 mm
    del SQUARE_MM


def test_read_photos_command_reports_like_compare(shots, tmp_path, cli):
    root, truths = shots
    r = cli("read-photos", root / "small" / "T06.jpg", "--templates", TPL, "-o", tmp_path / "o")
    assert r.returncode == 1, r.stderr  # the 1.2 mm nose batter is outside the 0.5 mm tolerance
    assert "T06" in r.stdout and "OUTSIDE" in r.stdout
    r = cli("read-photos", root / "small" / "T03.jpg", "--templates", TPL, "-o", tmp_path / "o3",
            "--void-tol", "1.0")
    assert r.returncode == 0, r.stderr
    # with the camera's calibration instead of the photo's own corners: the same voids
    from crossgauge.photos.camera import phone_camera

    cal = tmp_path / "cal.json"
    cal.write_text(phone_camera(2000, 1500, dist=(0.06, -0.12, 0.0005, -0.0003, 0.0)).to_json())
    r = cli("read-photos", root / "small" / "T06.jpg", "--templates", TPL, "-o", tmp_path / "oc",
            "--calibration", cal)
    assert r.returncode == 1, r.stderr
    got = json.loads((tmp_path / "oc" / "photos.json").read_text())["photos"][0]
    want = truths["T06"][1]
    assert got["camera"] == "calibration"
    assert abs(max(b["void_depth_mm"] for b in got["bands"]) - max(b["void_depth_mm"] for b in want["bands"])) <= 0.1


def test_calibrate_camera_recovers_the_camera_that_took_the_board_photos(tmp_path, cli):
    """Eight synthetic photos of the printed board by a known camera (focal length,
    centre, radial distortion): calibrate-camera gives that camera back."""
    from crossgauge.photos.camera import load_calibration, phone_camera
    from crossgauge.photos.render import render_board

    cam = phone_camera(1600, 1200, dist=(0.08, -0.1, 0.0, 0.0, 0.0))
    views = [(0, 90), (25, 0), (25, 90), (25, 180), (25, 270), (35, 45), (35, 135), (30, 225)]
    photos = []
    for i, (tilt, az) in enumerate(views):
        photos.append(tmp_path / f"board{i}.jpg")
        photos[-1].write_bytes(render_board(cam, tilt_deg=tilt, azimuth_deg=az, seed=i))
    r = cli("calibrate-camera", *photos, "-o", tmp_path / "cal.json")
    assert r.returncode == 0, r.stderr
    got = load_calibration(tmp_path / "cal.json")
    assert got.fx == pytest.approx(cam.fx, rel=0.005) and got.fy == pytest.approx(cam.fy, rel=0.005)
    assert abs(got.cx - cam.cx) < 3 and abs(got.cy - cam.cy) < 3
    assert got.dist[0] == pytest.approx(0.08, abs=0.01)
    assert got.rms_px < 0.3
    # the lens as a whole: the same pixel for the same ray within a pixel, over the part of
    # the frame the board covered (beyond, k3 extrapolates)
    uv = np.array([[a, b] for a in np.linspace(200, 1400, 7) for b in np.linspace(150, 1050, 5)])
    xn = cam.undistort(uv)
    assert np.abs(np.column_stack(got.distort(xn[:, 0], xn[:, 1])) - uv).max() < 1.0


@pytest.mark.parametrize("shape", ["cos2", "trapezoid", "narrow", "two"])
def test_void_width_is_the_full_width_at_half_depth(shape):
    # analytic gaps sampled every 0.5 mm (the reader's profile spacing): a cos^2 dome of
    # half-length h (half depth at |y| = h/2: width h), a trapezoid with 2 mm ramps, a
    # 2.5 mm wide void with 0.5 mm ramps, two domes; each side fitted, the width is the
    # analytic one within 0.05 mm
    from crossgauge.photos.read import _half_depth_width

    y = np.arange(-30.0, 30.01, 0.5)
    dome = lambda c, h, a: np.where(np.abs(y - c) < h, a * np.cos(np.pi * (y - c) / (2 * h)) ** 2, 0.0)
    gap, width = {"cos2": (dome(0.0, 12.0, 0.14), 12.0),
                  "trapezoid": (0.3 * np.clip((8.0 - np.abs(y)) / 2.0, 0.0, 1.0), 14.0),
                  "narrow": (0.25 * np.clip((1.5 - np.abs(y)) / 0.5, 0.0, 1.0), 2.5),
                  "two": (dome(-12.0, 8.0, 0.2) + dome(12.0, 6.0, 0.2), 14.0)}[shape]
    assert _half_depth_width(y, gap, gap, float(gap.max()), (-30.25, 30.25)) == pytest.approx(width, abs=0.05)


def test_a_void_running_to_a_band_end_is_as_wide_as_it_runs():
    """A void still above half depth at the band's last profile (the profiles keep clear of
    the step at the band's end) runs on to the band's end; a plate lifted off the whole band
    is a void as wide as the band."""
    from crossgauge.photos.read import _half_depth_width

    y = np.linspace(1.5, 8.5, 15)  # a band 1.2..8.8 mm read from 0.3 mm inside its ends
    ramp = 0.25 * np.clip((y - 6.0) / 3.0, 0.0, 1.0)  # half depth (of 0.25) at 7.5 mm
    depth = float(ramp.max())
    assert _half_depth_width(y, ramp, ramp, depth, (1.2, 8.8)) == pytest.approx(8.8 - (6.0 + 1.5 * depth / 0.25), abs=0.05)
    lifted = np.full(len(y), 0.2)
    assert _half_depth_width(y, lifted, lifted, 0.2, (1.2, 8.8)) == pytest.approx(7.6)


def test_the_centred_median_keeps_a_slope_to_the_ends_and_counts_its_window():
    from crossgauge.photos.read import _centred_median

    a = np.linspace(0.0, 1.0, 9)
    med, n = _centred_median(a, 5)
    np.testing.assert_allclose(med, a)  # a line stays a line, ends included
    assert list(n) == [1, 3, 5, 5, 5, 5, 5, 3, 1]
    spike = np.zeros(9)
    spike[4] = 1.0
    assert _centred_median(spike, 5)[0].max() == 0.0  # one profile's outlier is taken out
