"""crossgauge.scan.compare on the shipped samples against the truth written beside them
(applied pose and wear), the target-differs case against the analytic design difference,
the report folder (schema, files, same bytes twice) and bad input."""

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from crossgauge.errors import CrossgaugeError
from crossgauge.geometry import ParametricCrossing, load_crossing
from crossgauge.scan import (CompareOptions, CoverageError, RegistrationError, ScanFormatError,
                             TemplatesMismatchError, compare, synth_scan)
from crossgauge.scan.deviation import design_surface
from crossgauge.scan.io import read_scan, write_ply
from crossgauge.scan.register import pose_error
from crossgauge.scan.wear import wear_offset

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "samples" / "scans"
FAST = CompareOptions(plots=False)
NAMES = ("ref_as_designed.ply", "ref_worn.ply", "ref_repaired.pcd")


@pytest.fixture(scope="module")
def ref():
    return load_crossing(ROOT / "optimisation" / "ref.json")


@pytest.fixture(scope="module")
def results(compared_sample):
    return {name: compared_sample(name) for name in NAMES}


@pytest.mark.parametrize("name", NAMES)
def test_registration_within_bars(ref, results, name):
    """The recovered scan-to-design transform undoes the applied design-to-scan pose to
    0.1 mm anywhere on the crossing's footprint and 0.02 degrees."""
    rep, _, truth = results[name]
    T = np.array(rep["registration"]["transform_scan_to_design_mm"])
    disp, ang = pose_error(T, np.array(truth["pose_design_to_scan_mm"]), design_surface(ref))
    assert disp < 0.1 and ang < 0.02
    assert rep["registration"]["inlier_fraction"] > 0.8
    # the inlier RMSE is the scanner noise the truth applied, not more
    assert rep["registration"]["rmse_mm"] < 1.5 * truth["noise_mm"]


def test_as_designed_is_within_tolerance(results):
    rep = results["ref_as_designed.ply"][0]
    s = rep["summary"]
    assert s["within_tolerance"] and s["exit_code"] == 0 and s["reachable_by_grinding"]
    assert s["missing_max_mm"] < 0.05 and s["grind_max_mm"] < 0.05
    assert all(st["void_max_mm"] < 0.05 and st["grind_passes"] == 0 for st in rep["stations"])


def test_worn_voids_match_truth(results):
    rep, _, truth = results["ref_worn.ply"]
    e = truth["expected"]
    s = rep["summary"]
    assert abs(s["missing_max_mm"] - e["max_missing_mm"]) < 0.05
    # where: within a few mm of the truth's deepest point (a dome is flat at its top)
    assert abs(s["missing_max_at_mm"][0] - e["max_missing_at_mm"][0]) < 30
    assert abs(s["missing_max_at_mm"][1] - e["max_missing_at_mm"][1]) < 3
    assert abs(s["missing_volume_mm3"] / e["missing_volume_mm3"] - 1) < 0.05
    for st, t in zip(rep["stations"], e["stations"], strict=True):
        assert st["x_mm"] == t["x_mm"]
        assert abs(st["void_max_mm"] - t["void_max_mm"]) < 0.05
        if t["void_max_mm"] > 0.2:
            assert abs(st["void_max_y_mm"] - t["void_max_y_mm"]) < 3
    assert not s["within_tolerance"] and s["exit_code"] == 1
    # nose batter and wing wear cannot be ground away: the zones hold the deepest point
    assert not s["reachable_by_grinding"]
    x_deep = e["max_missing_at_mm"][0]
    assert any(z["x_from_mm"] <= x_deep <= z["x_to_mm"] for z in s["unreachable_zones"])


def test_repaired_grind_volume_and_plan(results):
    rep, _, truth = results["ref_repaired.pcd"]
    e = truth["expected"]
    s = rep["summary"]
    assert rep["scan"]["scale_to_mm"] == 1000.0  # written in metres, detected
    assert abs(s["grind_volume_mm3"] / e["grind_volume_mm3"] - 1) < 0.05
    assert abs(s["grind_max_mm"] - e["max_above_mm"]) < 0.05
    assert s["reachable_by_grinding"] and not s["within_tolerance"]
    for st, t in zip(rep["stations"], e["stations"], strict=True):
        assert abs(st["grind_max_mm"] - t["grind_max_mm"]) < 0.05
        # passes of 0.2 mm that leave at most grind_min_mm (0.05) above the design
        assert st["grind_passes"] == int(np.ceil(max(t["grind_max_mm"] - 0.05, 0) / 0.2 - 1e-9))


def test_report_schema_and_files(ref, results):
    rep, folder, truth = results["ref_worn.ply"]
    on_disk = json.loads((folder / "report.json").read_text())
    assert on_disk == json.loads(json.dumps(rep))
    reg = on_disk["registration"]
    assert {"rmse_mm", "inlier_fraction", "transform_scan_to_design_mm"} <= set(reg)
    assert np.array(reg["transform_scan_to_design_mm"]).shape == (4, 4)
    for st in on_disk["stations"]:
        assert {"x_mm", "void_area_mm2", "void_max_mm", "void_max_y_mm", "grind_area_mm2",
                "grind_max_mm", "grind_passes"} <= set(st)
    assert {"grind_volume_mm3", "missing_volume_mm3", "reachable_by_grinding",
            "within_tolerance"} <= set(on_disk["summary"])
    hd = on_disk["height_difference"]
    assert len(hd["x_mm"]) == len(hd["design_mm"]) == len(hd["scan_mm"]) > 100
    rows = (folder / "stations.csv").read_text().splitlines()
    assert len(rows) == 1 + len(on_disk["stations"]) and rows[0].startswith("id,x_mm,")
    for f in ("deviation_map.png", "grinding_map.png", "height_difference.png"):
        assert (folder / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(list(folder.glob("station_*.png"))) == len(on_disk["stations"])
    page = (folder / "report.html").read_text()
    assert page.count("data:image/png;base64,") == len(list(folder.glob("*.png")))
    assert "http://" not in page and "https://" not in page  # self-contained
    # The PLY: the cleaned points in the design frame with the signed distance. Against
    # the truth: the applied wear offset at each point (vertical), to the noise.
    ply = folder / "scan_deviation.ply"
    head = ply.read_bytes()[:600].split(b"end_header")[0].decode()
    assert "property float scalar_signed_distance_mm" in head
    n = int(head.split("element vertex ")[1].split()[0])
    dt = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("d", "<f4"), ("dz", "<f4")])
    body = ply.read_bytes()[len(head) + len("end_header\n"):]
    rec = np.frombuffer(body, dtype=dt, count=n)
    assert len(body) == n * dt.itemsize
    w = wear_offset(ref, truth["wear"], rec["x"], rec["y"])
    flat = design_surface(ref).slope_at(rec["x"], rec["y"]) < 0.3
    err = rec["dz"][flat] - w[flat]
    assert np.median(np.abs(err)) < 0.03
    # open3d (what MeshLab and CloudCompare users also use) reads it as a cloud
    assert len(read_scan(ply).points) == n


def test_same_inputs_same_bytes(ref, results, tmp_path):
    _, folder, _ = results["ref_worn.ply"]
    compare(SAMPLES / "ref_worn.ply", ref, tmp_path / "again", options=CompareOptions())

    def digest(d):
        return {f.name: hashlib.sha256(f.read_bytes()).hexdigest() for f in sorted(d.iterdir())}

    a, b = digest(folder), digest(tmp_path / "again")
    assert a == b and len(a) > 10


def test_profile_set_csv(ref, tmp_path):
    folder = SAMPLES / "ref_worn_profiles"
    rep = compare(folder, ref, tmp_path / "p", options=FAST)
    truth = json.loads((folder / "truth.json").read_text())
    for s, t in zip(rep["stations"], truth["expected"]["stations"], strict=True):
        assert abs(s["void_max_mm"] - t["void_max_mm"]) < 0.05
    assert rep["summary"]["exit_code"] == 1  # 0.9 mm void at x = 400 > 0.5 mm
    assert (tmp_path / "p" / "report.json").is_file()
    # between stations 200 mm apart the volume is the trapezoidal rule of the areas: the
    # truth's missing volume (integrated on a 0.5 mm grid) to the rule's accuracy
    e = truth["expected"]
    assert abs(rep["summary"]["missing_volume_mm3"] / e["missing_volume_mm3"] - 1) < 0.3
    # the templates manifest as the CLI passes it (the parsed manifest.json): same stations
    from crossgauge.templates import build_plates, load_device
    from crossgauge.templates.device import default_device_path

    plates = build_plates(ref, load_device(default_device_path(ref.n)))
    man = {"design": {"name": ref.name, "hash": ref.hash},
           "templates": [{"id": pl.id, "x_mm": pl.x, "bands_mm": [list(b) for b in pl.edge.bands]}
                         for pl in plates]}
    rep2 = compare(folder, ref, tmp_path / "p2", templates_manifest=man, options=FAST)
    assert rep2["stations"] == rep["stations"]


def _write_ban(path: Path, header: list[str], y, z):
    rows = "\n".join(f"{a:.4f} {b:.4f}" for a, b in zip(y, z))
    path.write_text("\n".join(header) + "\n\n" + rows + "\n", encoding="latin-1")


def test_profile_set_miniprof_ban(ref, tmp_path, testbank):
    """The same worn profiles as MiniProf rail files (header of a real MiniProf export
    from the test bank), 10 mm lower in the gauge's frame: same voids. A real MiniProf
    profile of one plain rail at a crossing station is refused: it does not cover the
    template's bands."""
    src = SAMPLES / "ref_worn_profiles"
    real = testbank / "profiles" / "avg_HR.BAN"
    lines = real.read_text(encoding="latin-1").splitlines()
    header = lines[:next(i for i, ln in enumerate(lines) if not ln.strip())]
    rows = ["file,x_mm"]
    for r in (src / "stations.csv").read_text().splitlines()[1:]:
        f, x = r.split(",")
        a = np.loadtxt(src / f, delimiter=",", skiprows=1)
        _write_ban(tmp_path / f.replace(".csv", ".ban"), header, a[:, 0], a[:, 1] - 10.0)
        rows.append(f"{f.replace('.csv', '.ban')},{x}")
    (tmp_path / "stations.csv").write_text("\n".join(rows) + "\n")
    rep = compare(tmp_path, ref, tmp_path / "out", options=FAST)
    truth = json.loads((src / "truth.json").read_text())
    for s, t in zip(rep["stations"], truth["expected"]["stations"], strict=True):
        assert abs(s["void_max_mm"] - t["void_max_mm"]) < 0.05
    one = tmp_path / "one"
    one.mkdir()
    (one / "avg_HR.BAN").write_bytes(real.read_bytes())
    (one / "stations.csv").write_text("file,x_mm\navg_HR.BAN,400\n")
    with pytest.raises(CoverageError) as e:
        compare(one, ref, one / "out", options=FAST)
    assert "\n" not in str(e.value) and not (one / "out").exists()


def test_target_differs_reachability(ref, tmp_path):
    """A crossing built to `ref` measured against a target whose nose is 0.4 mm higher
    at section 3 (x1 + 0.4): the target is not reachable by grinding, and the zone where
    it is not lies around that section, missing about 0.4 mm (the design difference)."""
    d = ref.design
    x1, x2, x3, x4 = d.variables
    higher = ParametricCrossing(d.with_variables(x1 + 0.4, x2, x3, x4, name="higher"))
    rep = compare(SAMPLES / "ref_as_designed.ply", higher, tmp_path / "hi", options=FAST)
    s = rep["summary"]
    assert not s["reachable_by_grinding"]
    x_s3 = d.section_x[2]
    # the truth: the nose crown difference of the two designs along x (the whole nose
    # section moves with its crown height)
    x = np.arange(ref.x_tip + 5, d.section_x[-1], 0.5)
    diff = higher.nose_height(x) - ref.nose_height(x)
    zone = next(z for z in s["unreachable_zones"] if z["x_from_mm"] <= x_s3 <= z["x_to_mm"])
    assert abs(zone["missing_max_mm"] - diff.max()) < 0.05
    # PCHIP: raising section 3 steepens the crown's slope at section 2, so the higher
    # target dips below the built nose before it: there the scan stands above it
    assert abs(s["grind_max_mm"] - max(-diff.min(), 0.0)) < 0.05
    x_grind = s["grind_max_at_mm"][0]
    assert higher.nose_height(x_grind) < ref.nose_height(x_grind)


def test_a_scan_well_above_its_design_is_warned_of(ref, results, tmp_path):
    """Wear only removes material: the as-built ref crossing against a target whose nose is
    2 mm lower at sections 3 (x1 - 2) stands over 1 mm above it on more than 2 % of the
    running surface, and the report warns to check --design; against ref itself, as
    designed or worn, it does not."""
    d = ref.design
    x1, x2, x3, x4 = d.variables
    lower = ParametricCrossing(d.with_variables(x1 - 2.0, x2, x3, x4, name="lower"))
    rep = compare(SAMPLES / "ref_as_designed.ply", lower, tmp_path / "lo", options=FAST)
    assert len(rep["warnings"]) == 1 and "check --design" in rep["warnings"][0], rep["warnings"]
    for name in ("ref_as_designed.ply", "ref_worn.ply"):
        assert results[name][0]["warnings"] == [], name


def _no_leftovers(tmp_path, names):
    left = [p.name for p in tmp_path.iterdir() if any(n in p.name for n in names)]
    assert not left, left


def _one_line(exc):
    msg = str(exc.value)
    assert isinstance(exc.value, CrossgaugeError) and msg and "\n" not in msg
    return msg


def test_bad_inputs_raise_and_write_nothing(ref, tmp_path):
    empty = tmp_path / "empty.ply"
    empty.write_bytes(b"")
    with pytest.raises(ScanFormatError) as e:
        compare(empty, ref, tmp_path / "o_empty")
    assert "empty" in _one_line(e)
    junk = tmp_path / "junk.ply"
    junk.write_bytes(b"ply\nformat nonsense\n")
    with pytest.raises(ScanFormatError) as e:
        compare(junk, ref, tmp_path / "o_junk")
    _one_line(e)
    # a binary PLY cut short in its data
    cut = tmp_path / "cut.ply"
    data = write_ply(np.random.default_rng(0).uniform(0, 100, (1000, 3)))
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(ScanFormatError) as e:
        compare(cut, ref, tmp_path / "o_cut")
    _one_line(e)
    nan = tmp_path / "nan.csv"
    nan.write_text("x,y,z\n1,2,3\nnan,2,3\n")
    with pytest.raises(ScanFormatError) as e:
        compare(nan, ref, tmp_path / "o_nan")
    _one_line(e)
    # a templates manifest of another design
    man = tmp_path / "manifest.json"
    man.write_text(json.dumps({"design": {"name": "other 1:9", "hash": "0123456789ab"},
                               "templates": []}))
    with pytest.raises(TemplatesMismatchError) as e:
        compare(SAMPLES / "ref_worn.ply", ref, tmp_path / "o_man", templates_manifest=man)
    assert "make templates" in _one_line(e)
    _no_leftovers(tmp_path, ["o_"])


def test_not_this_crossing_or_not_covering(ref, tmp_path):
    # a flat plate is not this crossing
    rng = np.random.default_rng(0)
    plate = np.column_stack([rng.uniform(0, 2000, 20000), rng.uniform(0, 300, 20000),
                             rng.normal(0, 0.02, 20000)])
    np.savetxt(tmp_path / "plate.xyz", plate)
    with pytest.raises(RegistrationError) as e:
        compare(tmp_path / "plate.xyz", ref, tmp_path / "o_plate")
    assert "--init" in _one_line(e)
    # the worn scan cut after x = 300 mm (design frame): registers; the templates at
    # 400 .. 1200 mm are reported as not covered (no values, no verdict), the others
    # are measured as in the whole scan
    truth = json.loads((SAMPLES / "ref_worn.ply.truth.json").read_text())
    T = np.array(truth["pose_design_to_scan_mm"])
    p = read_scan(SAMPLES / "ref_worn.ply").points
    x_design = (p - T[:3, 3]) @ T[:3, :3][:, 0]
    (tmp_path / "half.ply").write_bytes(write_ply(p[x_design < 300.0]))
    rep = compare(tmp_path / "half.ply", ref, tmp_path / "o_half", options=FAST)
    for s, t in zip(rep["stations"], truth["expected"]["stations"], strict=True):
        if s["x_mm"] > 310.0:
            assert not s["covered"] and s["void_max_mm"] is None and s["grind_passes"] is None
            assert s["id"] in rep["coverage"]["stations_not_covered"]
        elif s["x_mm"] < 290.0:
            assert s["covered"] and abs(s["void_max_mm"] - t["void_max_mm"]) < 0.1
    # a scan that covers no template station at all is refused
    (tmp_path / "stub.ply").write_bytes(write_ply(p[(x_design > -1300.0) & (x_design < -650.0)]))
    with pytest.raises((CoverageError, RegistrationError)) as e:
        compare(tmp_path / "stub.ply", ref, tmp_path / "o_stub", options=FAST)
    _one_line(e)
    _no_leftovers(tmp_path, ["o_stub"])


def test_readers_formats_and_far_origin(ref, tmp_path):
    small = dict(wear=[], line_mm=10.0, point_mm=2.0, x_range=(0, 200), seed=3)
    base = None
    for name, extra in (("a.ply", dict(binary=False, normals=True)), ("b.xyz", {}),
                        ("c.csv", {}), ("d.pts", {}), ("e.pcd", dict(binary=False)),
                        ("f.ply", dict(colours=True, double=False)), ("g.pcd", {})):
        synth_scan(ref, tmp_path / name, pose="identity", **small, **extra)
        p = read_scan(tmp_path / name).points
        base = p if base is None else base
        assert p.shape == base.shape and np.abs(p - base).max() < 1e-3
    # 400 km from the origin, in metres, double precision: the pose must still be found
    T = np.eye(4)
    T[:3, 3] = [4.0e8, -3.0e8, 1.2e5]
    kw = dict(wear=[], line_mm=4.0, point_mm=1.0, x_range=(-700, 1300), seed=3)
    truth = synth_scan(ref, tmp_path / "far.ply", pose=T, units="m", **kw)
    # a user opening the file sees its unit in the header (it said millimetres before)
    head = (tmp_path / "far.ply").read_bytes().split(b"end_header")[0].decode()
    assert "comment crossgauge scan, coordinates in metres" in head
    rep = compare(tmp_path / "far.ply", ref, tmp_path / "far", options=FAST)
    disp, ang = pose_error(np.array(rep["registration"]["transform_scan_to_design_mm"]),
                           np.array(truth["pose_design_to_scan_mm"]), design_surface(ref))
    assert disp < 0.1 and ang < 0.02


def test_synth_deterministic(ref, tmp_path):
    kw = dict(wear=[], line_mm=8.0, point_mm=2.0, seed=5, x_range=(-300, 300))
    synth_scan(ref, tmp_path / "a.ply", **kw)
    synth_scan(ref, tmp_path / "b.ply", **kw)
    assert (tmp_path / "a.ply").read_bytes() == (tmp_path / "b.ply").read_bytes()
