"""Template photos (issue 12): no void read where the plate sits on unworn rail, a shallow
void's depth and width against the worn surface that made it (the truth is the wear, not
the reader), a plate of another package refused, and the package identity engraved in the
plate DXF as the manifest and its documented coding say."""

import hashlib
import json

import numpy as np
import pytest

from conftest import REPO

OPT1 = REPO / "optimisation" / "opt1.json"
TPL = REPO / "templates" / "opt1"
# one shallow dome on the main wing rail: 0.2 mm deep; the nose and the diverging wing unworn
WEAR = [{"kind": "wing_wear", "ref": "wing_main", "x_mm": [-600, 1400], "y_mm": [4, 30],
         "dz_mm": -0.2, "shape": "dome"}]


@pytest.fixture(scope="module")
def shot(tmp_path_factory):
    """T05 photographed 20 degrees off square with a 12 MP phone (seed 31: no other test's)."""
    from crossgauge.geometry import load_crossing
    from crossgauge.photos.camera import phone_camera
    from crossgauge.photos.render import synth_photos

    root = tmp_path_factory.mktemp("pkg")
    crossing = load_crossing(OPT1)
    truth = synth_photos(crossing, TPL, root / "p", wear=WEAR, templates=["T05"],
                         camera=phone_camera(4000, 3000, dist=(0.06, -0.12, 0.0005, -0.0003, 0.0)),
                         tilt_deg=20.0, seed=31)["T05"]
    return root / "p" / "T05.jpg", truth, crossing


def _true_gap(crossing, wear, y):
    """The gap under T05 seated on the worn rail, from the surface (not from the renderer)."""
    from crossgauge.photos.render import rail_height
    from crossgauge.templates import build_plates
    from crossgauge.templates.device import Device

    manifest = json.loads((TPL / "manifest.json").read_text())
    plate = next(p for p in build_plates(crossing, Device.model_validate(manifest["device"])) if p.id == "T05")
    edge = np.interp(y, plate.edge.edge[:, 0], plate.edge.edge[:, 1])
    from crossgauge.scan.wear import validate_wear

    gap = edge - rail_height(crossing, validate_wear(wear), plate.x, y)
    return gap - min(0.0, gap.min()), plate  # lifted by any build-up above its edge


def test_unworn_bands_read_no_void_and_a_shallow_void_its_depth_and_width(shot):
    from crossgauge.photos.read import read_photo, reading_bands

    photo, _, crossing = shot
    r = read_photo(photo, json.loads((TPL / "manifest.json").read_text()))
    bands = reading_bands(r)
    voids = 0
    for b in bands:
        a, c = b["band_mm"]
        y = np.arange(a + 0.025, c, 0.05)  # off the steps up to the bridges at a and c
        gap, _ = _true_gap(crossing, WEAR, y)
        depth = float(gap.max())
        if depth < 0.02:  # unworn: the plate sits on the rail
            assert b["void_depth_mm"] == 0.0 and b["void_width_mm"] == 0.0, b
            continue
        voids += 1
        width = float(np.sum(gap > 0.5 * depth) * 0.05)  # full width at half depth
        assert abs(b["void_depth_mm"] - depth) <= 0.1, (b, depth)
        assert abs(b["void_width_mm"] - width) <= 1.0, (b, width)
    assert voids == 1 and len(bands) - voids >= 1


def test_a_plate_of_another_package_is_refused_with_both_packages(shot, tmp_path, cli):
    photo, _, _ = shot
    other = json.loads((REPO / "templates" / "opt2" / "manifest.json").read_text())
    mine = json.loads((TPL / "manifest.json").read_text())
    r = cli("read-photos", photo, "--templates", REPO / "templates" / "opt2", "-o", tmp_path / "o")
    assert r.returncode == 2
    line = r.stderr.strip().splitlines()[-1]  # after the progress lines
    assert line.startswith("crossgauge: error: T05.jpg") and "another package" in line
    assert str(mine["package"]["number"]) in line and str(other["package"]["number"]) in line
    assert not (tmp_path / "o").exists()


def test_an_edited_package_is_refused_unless_ignore_integrity(shot, tmp_path, cli):
    # the package's files checked against the SHA-256 its manifest lists, as compare does
    import shutil

    photo, _, _ = shot
    pkg = tmp_path / "pkg"
    shutil.copytree(TPL, pkg)
    with open(pkg / "T05_x+0200.dxf", "a") as f:
        f.write("999\nedited by hand\n")
    r = cli("read-photos", photo, "--templates", pkg, "-o", tmp_path / "o")
    line = r.stderr.strip().splitlines()[-1]
    assert r.returncode == 2 and "T05_x+0200.dxf edited" in line and "--ignore-integrity" in line, r.stderr
    assert not (tmp_path / "o").exists() and "reading" not in r.stderr  # refused before any photo is read
    r = cli("read-photos", photo, "--templates", pkg, "-o", tmp_path / "o", "--ignore-integrity")
    assert r.returncode in (0, 1), r.stderr
    report = json.loads((tmp_path / "o" / "report" / "report.json").read_text())
    assert "IGNORED" in json.dumps(report) and "T05_x+0200.dxf edited" in json.dumps(report)
    # synth-photos draws its plates from the manifest: an edited package would not be them
    r = cli("synth-photos", OPT1, "--templates", pkg, "--only", "T05", "-o", tmp_path / "s")
    assert r.returncode == 2 and "T05_x+0200.dxf edited" in r.stderr, r.stderr
    assert not (tmp_path / "s").exists()


def test_package_markers_in_the_dxf_code_the_manifest_package(tmp_path):
    """The ENGRAVE hatches of a plate DXF (read by ezdxf), rasterised and read by
    cv2.aruco's DICT_5X5_1000: the two package markers, whose ids give the manifest's
    package number by the documented coding, which is sha256(design hash + device JSON)."""
    import cv2
    from test_templates import _engraved

    manifest = json.loads((TPL / "manifest.json").read_text())
    t = manifest["templates"][4]
    shape = _engraved(TPL / t["files"]["dxf"])
    px = 8.0  # px per mm
    y0, z0, y1, z1 = shape.bounds
    img = np.full((int((z1 - z0 + 20) * px), int((y1 - y0 + 20) * px)), 255, np.uint8)

    def pix(coords):
        c = np.asarray(coords)[:, :2]
        return np.round(np.column_stack([(c[:, 0] - y0 + 10) * px, (z1 + 10 - c[:, 1]) * px])).astype(np.int32)

    for poly in getattr(shape, "geoms", [shape]):
        cv2.fillPoly(img, [pix(poly.exterior.coords)], 0)
        for hole in poly.interiors:
            cv2.fillPoly(img, [pix(hole.coords)], 255)
    det = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_5X5_1000))
    corners, ids, _ = det.detectMarkers(img)
    assert ids is not None and len(ids) == 2
    left, right = (int(i) for _, i in sorted(zip([c.reshape(4, 2)[:, 0].mean() for c in corners], ids.ravel())))
    number = manifest["package"]["number"]
    assert [left, right] == manifest["package"]["marker_ids"] == [number // 1000, number % 1000]
    assert [m["id"] for m in t["package_markers"]] == [left, right]
    text = manifest["design"]["hash"] + json.dumps(manifest["device"], sort_keys=True)
    assert number == int(hashlib.sha256(text.encode()).hexdigest(), 16) % 1000 ** 2
    # opt2's package is another number
    other = json.loads((REPO / "templates" / "opt2" / "manifest.json").read_text())
    assert other["package"]["number"] != number
