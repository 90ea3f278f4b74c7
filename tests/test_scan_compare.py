"""crossgauge.scan: samples against their truth, accuracy bars, CloudCompare agreement."""

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from crossgauge.geometry import ParametricCrossing, load_crossing
from crossgauge.scan import CompareOptions, RegistrationError, ScanFormatError, compare, synth_scan
from crossgauge.scan.deviation import design_surface
from crossgauge.scan.io import read_scan
from crossgauge.scan.register import pose_error

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "samples" / "scans"
FAST = CompareOptions(plots=False)


@pytest.fixture(scope="module")
def ref():
    return load_crossing(ROOT / "optimisation" / "ref.json")


@pytest.fixture(scope="module")
def results(ref, tmp_path_factory):
    out = {}
    for name in ("ref_as_designed.ply", "ref_worn.ply", "ref_repaired.pcd"):
        d = tmp_path_factory.mktemp(name.split(".")[0])
        opts = CompareOptions(plots=(name == "ref_worn.ply"))
        out[name] = (compare(SAMPLES / name, ref, d / "rep", options=opts), d / "rep",
                     json.loads((SAMPLES / (name + ".truth.json")).read_text()))
    return out


@pytest.mark.parametrize("name", ["ref_as_designed.ply", "ref_worn.ply", "ref_repaired.pcd"])
def test_registration_accuracy(ref, results, name):
    rep, _, truth = results[name]
    T = np.array(rep["registration"]["transform_scan_to_design_mm"])
    disp, ang = pose_error(T, np.array(truth["pose_design_to_scan_mm"]), design_surface(ref))
    assert disp < 0.1 and ang < 0.02
    assert rep["registration"]["inlier_fraction"] > 0.8


def test_worn_voids_and_verdict(results):
    rep, folder, truth = results["ref_worn.ply"]
    e = truth["expected"]
    assert abs(rep["summary"]["missing_max_mm"] - e["max_missing_mm"]) < 0.05
    for s, t in zip(rep["stations"], e["stations"]):
        assert s["x_mm"] == t["x_mm"]
        assert abs(s["void_max_mm"] - t["void_max_mm"]) < 0.05
    assert not rep["summary"]["reachable_by_grinding"]
    assert not rep["summary"]["within_tolerance"] and rep["summary"]["exit_code"] == 1
    for f in ("report.json", "stations.csv", "scan_deviation.ply", "report.html",
              "deviation_map.png", "grinding_map.png"):
        assert (folder / f).is_file()
    assert "data:image/png;base64," in (folder / "report.html").read_text()


def test_repaired_grind_volume(results):
    rep, _, truth = results["ref_repaired.pcd"]
    e = truth["expected"]
    assert abs(rep["summary"]["grind_volume_mm3"] / e["grind_volume_mm3"] - 1) < 0.05
    assert abs(rep["summary"]["grind_max_mm"] - e["max_above_mm"]) < 0.05
    assert rep["summary"]["reachable_by_grinding"]
    assert max(s["grind_passes"] for s in rep["stations"]) == 5  # 1.0 mm at 0.2 per pass


def test_as_designed_within_tolerance(results):
    rep = results["ref_as_designed.ply"][0]
    assert rep["summary"]["within_tolerance"] and rep["summary"]["reachable_by_grinding"]
    assert rep["summary"]["grind_volume_mm3"] < 50


def test_profile_set(ref, tmp_path):
    rep = compare(SAMPLES / "ref_worn_profiles", ref, tmp_path / "p", options=FAST)
    truth = json.loads((SAMPLES / "ref_worn_profiles" / "truth.json").read_text())
    for s, t in zip(rep["stations"], truth["expected"]["stations"]):
        assert abs(s["void_max_mm"] - t["void_max_mm"]) < 0.05


def test_reachability_of_other_targets(ref, tmp_path):
    d = ref.design
    x1, x2, x3, x4 = d.variables
    lower = ParametricCrossing(d.with_variables(x1 - 0.4, x2, x3, x4, name="lower"))
    higher = ParametricCrossing(d.with_variables(x1 + 0.4, x2, x3, x4, name="higher"))
    scan = SAMPLES / "ref_as_designed.ply"
    r_lo = compare(scan, lower, tmp_path / "lo", options=FAST)
    r_hi = compare(scan, higher, tmp_path / "hi", options=FAST)
    assert r_lo["summary"]["reachable_by_grinding"] and r_lo["summary"]["grind_volume_mm3"] > 100
    assert not r_hi["summary"]["reachable_by_grinding"]
    assert r_hi["summary"]["unreachable_zones"]


def test_bad_inputs_write_nothing(ref, tmp_path):
    empty = tmp_path / "empty.ply"
    empty.write_bytes(b"")
    with pytest.raises(ScanFormatError):
        compare(empty, ref, tmp_path / "o1")
    junk = tmp_path / "junk.ply"
    junk.write_bytes(b"ply\nformat nonsense\n")
    with pytest.raises(ScanFormatError):
        compare(junk, ref, tmp_path / "o2")
    # a flat plate is not this crossing
    rng = np.random.default_rng(0)
    plate = np.column_stack([rng.uniform(0, 2000, 20000), rng.uniform(0, 300, 20000),
                             rng.normal(0, 0.02, 20000)])
    np.savetxt(tmp_path / "plate.xyz", plate)
    with pytest.raises(RegistrationError):
        compare(tmp_path / "plate.xyz", ref, tmp_path / "o3")
    assert not any(p.name.startswith(("o1", "o2", "o3", ".o")) for p in tmp_path.iterdir())


def test_readers_formats_and_far_origin(ref, tmp_path):
    kw = dict(wear=[], line_mm=4.0, point_mm=1.0, x_range=(-700, 1300), seed=3)
    base = None
    for name, extra in (("a.ply", dict(binary=False, normals=True)), ("b.xyz", {}),
                        ("c.csv", {}), ("d.pts", {}), ("e.pcd", dict(binary=False))):
        synth_scan(ref, tmp_path / name, pose="identity", **kw, **extra)
        p = read_scan(tmp_path / name).points
        base = p if base is None else base
        assert p.shape == base.shape and np.abs(p - base).max() < 1e-5
    # 400 km from the origin, in metres, double precision: the pose must still be found
    T = np.eye(4)
    T[:3, 3] = [4.0e8, -3.0e8, 1.2e5]
    truth = synth_scan(ref, tmp_path / "far.ply", pose=T, units="m", **kw)
    rep = compare(tmp_path / "far.ply", ref, tmp_path / "far", options=FAST)
    disp, ang = pose_error(np.array(rep["registration"]["transform_scan_to_design_mm"]),
                           np.array(truth["pose_design_to_scan_mm"]), design_surface(ref))
    assert disp < 0.1 and ang < 0.02


def test_synth_deterministic(ref, tmp_path):
    kw = dict(wear=[], line_mm=8.0, point_mm=2.0, seed=5)
    synth_scan(ref, tmp_path / "a.ply", **kw)
    synth_scan(ref, tmp_path / "b.ply", **kw)
    assert (tmp_path / "a.ply").read_bytes() == (tmp_path / "b.ply").read_bytes()


def test_signed_distance_against_cloudcompare(ref, tmp_path):
    cc = shutil.which("CloudCompare")
    if cc is None:
        if os.environ.get("CI") == "true":
            pytest.fail("CloudCompare is required in CI: apt-get install cloudcompare")
        pytest.skip("CloudCompare not installed (apt-get install cloudcompare)")
    import trimesh

    from crossgauge.geometry.solid import mesh_arrays
    from crossgauge.scan.synth import sample_surface

    from crossgauge.scan.wear import validate_wear

    pts, _, _ = sample_surface(ref, validate_wear([{"x_mm": [300, 600], "y_mm": [3, 27], "dz_mm": -1.0}]),
                               line_mm=10.0, point_mm=1.0, tilt_deg=20.0, seed=0)
    pts[:, 2] += np.random.default_rng(1).normal(0, 0.05, len(pts))
    np.savetxt(tmp_path / "scan.xyz", pts, fmt="%.6f")
    v, f = mesh_arrays(ref.solid())
    (tmp_path / "mesh.ply").write_bytes(
        trimesh.Trimesh(v, f, process=False).export(file_type="ply", encoding="binary"))
    subprocess.run([cc, "-SILENT", "-AUTO_SAVE", "OFF", "-O", "scan.xyz", "-O", "mesh.ply",
                    "-C2M_DIST", "-C_EXPORT_FMT", "ASC", "-SAVE_CLOUDS", "FILE", "out.asc"],
                   cwd=tmp_path, check=True, capture_output=True, timeout=120,
                   env={**os.environ, "QT_QPA_PLATFORM": "offscreen"})
    ref_d = np.loadtxt(tmp_path / "out.asc")[:, 3]
    ours = design_surface(ref).signed_distance(pts)
    # sign: the batter points lie inside (negative) for both
    assert np.abs(ours - ref_d).max() < 0.002
    assert np.median(ours[(pts[:, 0] > 420) & (pts[:, 0] < 480) & (pts[:, 1] > 12) & (pts[:, 1] < 18)]) < -0.9
