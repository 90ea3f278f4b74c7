"""The sheet-of-light device: device file, line centre, triangulation, calibration, and
laser profiles against the truth and against a scan of the same worn surface.

Outside truths: an analytic Gaussian line at known sub-pixel rows; the example device's
documented geometry (the camera aims at (y, z) = (45, -20) mm); OpenCV's projection as
the inverse of the triangulation; the rendered surface (the design section plus the
wear patches) as the truth of the profiles; the rendering device as the truth of a
calibration; and compare's reading of the shipped synthetic scan of the same worn
crossing (samples/scans/ref_worn.ply) for the station values.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import REPO

DEVICE = REPO / "laser" / "device-sol1280.toml"
TARGET = REPO / "laser" / "target-staircase.toml"
STATIONS = (0.0, 400.0, 1200.0)  # the nose batter's edge and peak, and the unworn end


@pytest.fixture(scope="module")
def device():
    from crossgauge.laser.device import load_laser_device

    return load_laser_device(DEVICE)


def _write(tmp_path, text):
    p = tmp_path / "LASER.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("edit, word", [
    (("plane_normal = [0.0, 0.7071067812, -0.7071067812]", "plane_normal = [0.0, 0.8, -0.8]"), "unit vector"),
    (("origin_mm = [-45.0, -14.1421356, 465.8578644]", "origin_mm = [-45.0, -14.1421356, 475.0]"), "off the laser plane"),
    (("up = [0.0, -0.7071067812, -0.7071067812]", "up = [0.0, 0.0, -1.0]"), "rail.up"),
    (("cx_px = 640.0", "cx_px = 2000.0"), "principal point"),
    (("width_px = 1280", "width_px = 'wide'"), "camera.width_px"),
    (("scan = \"columns\"", "scan = \"diagonal\""), "line.scan"),
    (("[rail]", "[rails]"), "rail"),
])
def test_a_bad_device_file_is_one_line_naming_the_field(tmp_path, edit, word):
    from crossgauge.laser.device import LaserDeviceError, load_laser_device

    text = DEVICE.read_text()
    assert edit[0] in text
    with pytest.raises(LaserDeviceError) as e:
        load_laser_device(_write(tmp_path, text.replace(edit[0], edit[1])))
    msg = str(e.value)
    assert word in msg and "\n" not in msg, msg


def test_device_geometry_matches_its_documented_set_up(device):
    """The camera sits 480 mm from the aim point (y, z) = (45, -20) mm, 45 degrees off
    the vertical along +x, and the aim point projects to the principal point."""
    from crossgauge.laser.triangulate import camera_centre, pixels_to_rail, rail_to_pixels

    R, t = device.rail_to_camera()
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-9)
    assert np.isclose(np.linalg.det(R), 1.0)
    C = camera_centre(device)
    s = np.sin(np.radians(45.0)) * 480.0
    assert np.allclose(C, [s, 45.0, s - 20.0], atol=1e-4)
    uv = rail_to_pixels(device, np.array([[0.0, 45.0, -20.0]]))
    assert np.allclose(uv, [[device.camera.cx_px, device.camera.cy_px]], atol=1e-4)
    # triangulation inverts OpenCV's projection (distortion included) over the view
    rng = np.random.default_rng(1)
    P = np.column_stack([np.zeros(200), rng.uniform(-120, 210, 200), rng.uniform(-50, 5, 200)])
    uv = rail_to_pixels(device, P)
    y, z = pixels_to_rail(device, uv[:, 0], uv[:, 1])
    assert np.max(np.hypot(y - P[:, 1], z - P[:, 2])) < 1e-6


def _gaussian_line_image(rows, amp=120.0, sigma=1.4, h=200, bg=20.0):
    """An image whose column j holds a Gaussian line centred at rows[j] (sub-pixel)."""
    r = np.arange(h)[:, None]
    return bg + amp * np.exp(-0.5 * ((r - rows[None, :]) / sigma) ** 2)


def test_line_centre_is_found_to_a_fraction_of_a_pixel(device):
    from crossgauge.laser.line import choose, find_candidates

    w = 400
    cols = np.arange(w)
    rows = 100.0 + 0.37 * np.sin(cols / 23.0) + 8.0 * (cols > 250)  # a step of 8 rows at 250
    rng = np.random.default_rng(3)
    img = _gaussian_line_image(rows, h=200)
    exact = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    c = find_candidates(exact, device.line)
    on = choose(c.col, c.pos, c.amp, device.line)
    assert on.sum() == w
    err = c.pos[on] - rows[c.col[on]]
    assert np.max(np.abs(err)) < 0.03  # 8-bit rounding alone
    # a line running down the image, scanned per row, is the same line
    c_rows = find_candidates(exact.T.copy(), device.line.model_copy(update={"scan": "rows"}))
    assert np.array_equal(c_rows.col, c.col) and np.allclose(c_rows.pos, c.pos, atol=1e-4)
    # sensor noise (2 dn), a weaker reflection 14 rows below over columns 50-200 and a
    # saturating glare spot: the line is still the one found, to a tenth of a pixel
    refl = _gaussian_line_image(rows + 14.0, amp=45.0, bg=0.0) * ((cols >= 50) & (cols < 200))
    yy, xx = np.mgrid[0:200, 0:w]
    glare = 400.0 * np.exp(-((xx - 320) ** 2 + (yy - 60) ** 2) / (2 * 15.0 ** 2))
    noisy = np.clip(np.rint(img + refl + glare + rng.normal(0, 2.0, img.shape)), 0, 255).astype(np.uint8)
    c = find_candidates(noisy, device.line)
    on = choose(c.col, c.pos, c.amp, device.line) & ~c.glare
    err = c.pos[on] - rows[c.col[on]]
    assert on.sum() > 0.9 * w
    assert np.max(np.abs(err)) < 0.25 and np.sqrt(np.mean(err ** 2)) < 0.06


@pytest.fixture(scope="module")
def laser_set(tmp_path_factory, device, ref_crossing):
    """Images of the worn reference crossing (the sample scan's wear) at three stations,
    and the profile set read from them."""
    from crossgauge.laser.read import read_profiles
    from crossgauge.laser.synth import synth_profiles

    wear = json.loads((REPO / "samples" / "scans" / "ref_worn.ply.truth.json").read_text())["wear"]
    root = tmp_path_factory.mktemp("laser")
    truth = synth_profiles(ref_crossing, root / "images", device=device, wear=wear,
                           stations=STATIONS, seed=5)
    images = sorted((root / "images").glob("*.png"))
    summary = read_profiles(images, device, root / "profiles")
    return root, truth, summary


def test_profiles_are_within_0_05_mm_rms_of_the_truth(laser_set):
    from crossgauge.laser.calibrate import distance_to_polyline

    root, truth, summary = laser_set
    for im in truth["images"]:
        t = np.loadtxt(root / "images" / im["truth"], delimiter=",", skiprows=1)
        stem = im["image"].rsplit(".", 1)[0]
        p = np.loadtxt(root / "profiles" / f"{stem}.csv", delimiter=",", skiprows=1)
        d = np.concatenate([distance_to_polyline(p[i:i + 300], t, 0.5)[0]
                            for i in range(0, len(p), 300)])
        assert len(p) > 500, im
        assert np.sqrt(np.mean(d ** 2)) < 0.05, (im["image"], np.sqrt(np.mean(d ** 2)))
        assert np.percentile(d, 99) < 0.2
    st = {s["x_mm"]: s for s in summary["images"]}
    assert set(st) == set(STATIONS)
    assert all(s["rejected"]["off_the_line"] > 0 for s in st.values())  # the reflections


def test_compare_reads_the_same_station_values_as_from_the_scan(laser_set, ref_crossing, tmp_path,
                                                               compared_sample):
    """Laser profiles and the shipped synthetic scan of the same worn surface give the
    same void and grinding heights per station within 0.1 mm (and the truth's)."""
    from crossgauge.scan import compare
    from crossgauge.scan.compare import CompareOptions

    root, truth, _ = laser_set
    opt = CompareOptions(plots=False)
    rep_l = compare(root / "profiles", ref_crossing, tmp_path / "laser", options=opt)
    rep_s = compared_sample("ref_worn.ply")[0]  # the same compare, plots aside
    scan = {s["x_mm"]: s for s in rep_s["stations"]}
    exp = {s["x_mm"]: s for s in truth["expected"]["stations"]}
    assert len(rep_l["stations"]) == len(STATIONS)
    for s in rep_l["stations"]:
        x = s["x_mm"]
        assert s["covered"]
        for key in ("void_max_mm", "grind_max_mm"):
            assert abs((s[key] or 0) - (scan[x][key] or 0)) <= 0.1, (x, key, s[key], scan[x][key])
            assert abs((s[key] or 0) - exp[x][key]) <= 0.1, (x, key, s[key], exp[x][key])
    assert max(s["void_max_mm"] for s in rep_l["stations"]) > 0.7  # the batter is seen


def test_calibration_recovers_the_rendering_device(tmp_path, device):
    """Images of the staircase rendered with the example device; calibrating from a
    start device 8 mm and 3 degrees off gives back the device: points triangulated over
    the field of view agree with the true device's within 0.03 mm."""
    from dataclasses import replace

    from scipy.spatial.transform import Rotation

    from crossgauge.laser.calibrate import CalibrationError, Target, calibrate, load_target
    from crossgauge.laser.device import LaserDevice, device_fields
    from crossgauge.laser.render import Scene, render
    from crossgauge.laser.triangulate import pixels_to_rail, rail_to_pixels

    tg = load_target(TARGET)
    scene = replace(Scene(), glare=False, reflection=False, rust=0.0)
    images = [render(device, tg.polyline(), seed=k, scene=scene)[0] for k in range(2)]
    R0, t0 = device.rail_to_camera()
    R1 = Rotation.from_rotvec(np.radians(3.0) * np.array([0.6, -0.48, 0.64])).as_matrix() @ R0
    f = device_fields(R1, t0 + [5.0, -4.0, 4.9])
    d = device.model_dump()
    d["laser"].update(plane_normal=f["plane_normal"], plane_distance_mm=f["plane_distance_mm"])
    d["rail"].update(origin_mm=f["origin_mm"], up=f["up"])
    start = LaserDevice.model_validate(d)
    cal, rec = calibrate(images, tg, start)
    assert rec["rms_mm"] < 0.05 and rec["points"] > 1000
    g = np.linspace(0, 1, 7)
    P = np.column_stack([np.zeros(49), np.repeat(-110 + 280 * g, 7), np.tile(-45 + 45 * g, 7)])
    uv = rail_to_pixels(device, P)
    y, z = pixels_to_rail(cal, uv[:, 0], uv[:, 1])
    assert np.max(np.hypot(y - P[:, 1], z - P[:, 2])) < 0.03
    # the wrong target (its treads 6 mm off) is refused, not fitted
    wrong = Target(**{**tg.model_dump(), "heights_z_mm": tuple(h - 6.0 * (i % 2) for i, h in
                                                               enumerate(tg.heights_z_mm))})
    with pytest.raises(CalibrationError, match="not trustworthy"):
        calibrate(images, wrong, start)


def test_target_files(tmp_path):
    """A staircase's profile follows its edges, heights and flanks; a profile target
    reads its CSV; a staircase of equal treads (its tilt free) is refused."""
    from crossgauge.laser.calibrate import CalibrationError, load_target

    tg = load_target(TARGET)
    poly = tg.polyline()
    assert np.allclose(poly[1], [-110.0, 0.0]) and np.allclose(poly[2], [-76.0, 0.0])
    assert np.allclose(poly[3], [-64.0, -12.0])  # a 12 mm step at 45 degrees spans 12 mm
    np.savetxt(tmp_path / "t.csv", poly, delimiter=",", header="y_mm,z_mm", comments="")
    (tmp_path / "p.toml").write_text('[target]\nname = "p"\nkind = "profile"\nprofile = "t.csv"\n')
    assert np.allclose(load_target(tmp_path / "p.toml").polyline(), poly)
    (tmp_path / "flat.toml").write_text('[target]\nname = "f"\nedges_y_mm = [0, 40, 80, 120]\n'
                                        'heights_z_mm = [0, 0, 0]\n')
    with pytest.raises(CalibrationError, match="three different heights"):
        load_target(tmp_path / "flat.toml")


def test_station_from_the_name_or_a_sidecar(tmp_path):
    from crossgauge.laser.line import LaserImageError
    from crossgauge.laser.read import station_of

    assert station_of(tmp_path / "P04_x+0400.png") == 400.0
    assert station_of(tmp_path / "shot_x-600.jpg") == -600.0
    (tmp_path / "shot7.png.json").write_text('{"x_mm": 812.5}')
    assert station_of(tmp_path / "shot7.png") == 812.5
    with pytest.raises(LaserImageError, match="no station"):
        station_of(tmp_path / "shot8.png")


def test_cli_round_trip_is_deterministic(cli, tmp_path):
    """synth-profiles twice gives the same bytes; read-profiles of them is a profile set
    compare reads (stations.csv, y_mm,z_mm files)."""
    from crossgauge.scan.io import read_profile_set

    ref = str(REPO / "optimisation" / "ref.json")
    for name in ("a", "b"):
        r = cli("synth-profiles", ref, "--device", str(DEVICE), "--stations", "400",
                "-o", str(tmp_path / name), "--seed", "2")
        assert r.returncode == 0, r.stderr
    for f in (tmp_path / "a").iterdir():
        assert f.read_bytes() == (tmp_path / "b" / f.name).read_bytes(), f.name
    r = cli("read-profiles", str(tmp_path / "a"), "--device", str(DEVICE), "-o", str(tmp_path / "p"))
    assert r.returncode == 0, r.stderr
    ps = read_profile_set(tmp_path / "p")
    assert list(ps.x_mm) == [400.0] and len(ps.profiles[0]) > 500
