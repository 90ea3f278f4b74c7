"""Every command with bad paths and values: one line on stderr, exit code 2, every file that
was there untouched and nothing new behind. And every command's internal error: exit 3,
one line naming a crash log that holds the traceback.

The commands run in-process (the `cli` fixture: crossgauge.cli.main, as the console script
calls it) so the table stays quick; test_cli.py also runs it as a subprocess.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest

from conftest import REPO

REF = str(REPO / "optimisation" / "ref.json")
LASER = str(REPO / "laser" / "device-sol1280.toml")
LASER_TARGET = str(REPO / "laser" / "target-staircase.toml")
LASER_IMG = str(REPO / "samples" / "laser" / "P03_x+0400.jpg")
ICM = str(REPO / "samples" / "impacts" / "train_icm.csv.gz")
OPT1 = str(REPO / "optimisation" / "opt1.json")
TPL = str(REPO / "templates" / "opt1")
LONG = "n" * 256  # one byte over NAME_MAX (255) of ext4, xfs, btrfs, tmpfs

# (arguments, a word the message must contain). In the working folder: afile (a file),
# adir/ (an empty folder), existing/ (a folder holding a user's notes.txt), existing.stl,
# mine.json and plots/other_convergence.png (a user's files), empty.ply (an empty scan),
# binary.toml/.csv/.ply (not text), nan_init.json and scaled_init.json (no rigid transforms), half.jpg (a photo cut short), points.csv and point_wheel.csv (degenerate profiles).
CASES = [
    # model
    (["model", REF, "-o", "/proc/crossing.stl"], "/proc"),
    (["model", REF, "-o", "afile/crossing.stl"], "is a file"),
    (["model", REF, "-o", LONG + ".stl"], "255"),
    (["model", REF, "-o", "adir"], ".stl"),
    (["model", REF, "-o", "existing.stl"], "--force"),
    (["model", REF, "-o", "m.stl", "--tolerance", "0"], "--tolerance"),
    (["model", REF, "-o", "m.stl", "--tolerance", "-1"], "--tolerance"),
    (["model", REF, "-o", "m.stl", "--tolerance", "nan"], "--tolerance"),
    (["model", REF, "-o", "m.stl", "--tolerance", "zero"], "--tolerance"),
    (["model", "adir", "-o", "m.stl"], "folder"),
    (["model", "missing.json", "-o", "m.stl"], "missing.json"),
    # make-templates
    (["make-templates", REF, "-o", "/proc/tpl"], "/proc"),
    (["make-templates", REF, "-o", "afile/tpl"], "is a file"),
    (["make-templates", REF, "-o", "afile"], "not a folder"),
    (["make-templates", REF, "-o", LONG], "255"),
    (["make-templates", REF, "-o", "existing"], "--force"),
    (["make-templates", REF, "-o", "existing", "--force"], "notes.txt"),
    (["make-templates", "adir", "-o", "tpl"], "folder"),
    (["make-templates", REF, "--device", "adir", "-o", "tpl"], "--device"),
    (["make-templates", REF, "--device", "missing.toml", "-o", "tpl"], "missing.toml"),
    # contact
    (["contact", "--rail", REF, "--x", "1e7"], "--x"),
    (["contact", "--rail", REF, "--x", "-1e7"], "--x"),
    (["contact", "--rail", "54E1", "--x", "inf"], "--x"),
    (["contact", "--rail", "54E1", "--y", "1000"], "--y"),
    (["contact", "--rail", "54E1", "--load", "0"], "--load"),
    (["contact", "--rail", "54E1", "--load", "nan"], "--load"),
    (["contact", "--rail", "54E1", "--load", "1e12"], "wheel load in N"),
    (["contact", "--rail", "54E1", "--normal", "kalker"], "--normal"),
    (["contact", "--rail", "adir"], "folder"),
    (["contact", "--rail", "missing.json"], "missing.json"),
    # simulate
    (["simulate", REF, "--speed", "0", "-o", "sim"], "--speed"),
    (["simulate", REF, "--speed", "-140", "-o", "sim"], "--speed"),
    (["simulate", REF, "--speed", "1e4", "-o", "sim"], "--speed"),
    (["simulate", "adir", "-o", "sim"], "folder"),
    (["simulate", REF, "--scenario", "adir", "-o", "sim"], "--scenario"),
    (["simulate", REF, "--scenario", "missing.toml", "-o", "sim"], "missing.toml"),
    (["simulate", REF, "--irregularity", "missing.csv", "-o", "sim"], "missing.csv"),
    (["simulate", REF, "-o", "/proc/sim"], "/proc"),
    (["simulate", REF, "-o", "afile/sim"], "is a file"),
    (["simulate", REF, "-o", LONG], "255"),
    (["simulate", REF, "-o", "existing", "--force"], "notes.txt"),
    # compare
    (["compare", "empty.ply", "--design", REF, "--depth-per-pass", "0", "-o", "rep"], "--depth-per-pass"),
    (["compare", "empty.ply", "--design", REF, "--void-tol", "-1", "-o", "rep"], "--void-tol"),
    (["compare", "empty.ply", "--design", REF, "--grind-tol", "-0.1", "-o", "rep"], "--grind-tol"),
    (["compare", "adir", "--design", REF, "-o", "rep"], "no scans"),  # an empty folder: neither profiles nor scans
    (["compare", "missing.ply", "--design", REF, "-o", "rep"], "missing.ply"),
    (["compare", "empty.ply", "--design", "adir", "-o", "rep"], "--design"),
    (["compare", "empty.ply", "--design", REF, "--templates", "missing", "-o", "rep"], "--templates"),
    (["compare", "empty.ply", "--design", REF, "--init", "adir", "-o", "rep"], "--init"),
    (["compare", "empty.ply", "--design", REF, "--init", "nan_init.json", "-o", "rep"], "NaN"),
    (["compare", "empty.ply", "--design", REF, "--init", "scaled_init.json", "-o", "rep"], "rigid"),
    (["compare", "empty.ply", "--design", REF, "--landmarks", "missing.csv", "-o", "rep"], "--landmarks"),
    (["compare", "empty.ply", "--design", REF, "-o", "/proc/rep"], "/proc"),
    (["compare", "empty.ply", "--design", REF, "-o", "afile/rep"], "is a file"),
    (["compare", "empty.ply", "--design", REF, "-o", "existing", "--force"], "notes.txt"),
    (["compare", "empty.ply", "--design", REF, "-o", "rep"], "empty.ply"),
    (["compare", "empty.ply", "--design", REF, "--workers", "2", "-o", "rep"], "--workers"),
    (["compare", "adir", "--design", REF, "--workers", "0", "-o", "rep"], "--workers"),
    # synth-scan
    (["synth-scan", REF, "-o", "s.ply", "--noise", "-1"], "--noise"),
    (["synth-scan", REF, "-o", "s.ply", "--outliers", "2"], "--outliers"),
    (["synth-scan", REF, "-o", "s.ply", "--line-spacing", "0"], "--line-spacing"),
    (["synth-scan", REF, "-o", "s.ply", "--point-spacing", "-0.3"], "--point-spacing"),
    (["synth-scan", REF, "-o", "s.ply", "--units", "ft"], "--units"),
    (["synth-scan", REF, "-o", "/proc/s.ply"], "/proc"),
    (["synth-scan", REF, "-o", "afile/s.ply"], "is a file"),
    (["synth-scan", REF, "-o", LONG + ".ply"], "255"),
    (["synth-scan", REF, "-o", "s.obj"], "s.obj"),
    (["synth-scan", REF, "-o", "s.ply", "--wear", "adir"], "--wear"),
    (["synth-scan", REF, "-o", "s.ply", "--wear", "missing.json"], "missing.json"),
    (["synth-scan", REF, "-o", "s.ply", "--pose", "missing.txt"], "missing.txt"),
    (["synth-scan", "adir", "-o", "s.ply"], "folder"),
    # read-profiles, calibrate-laser, synth-profiles (the sheet-of-light device)
    (["read-profiles", "missing.png", "--device", LASER, "-o", "p"], "missing.png"),
    (["read-profiles", "afile", "--device", LASER, "-o", "p"], "not an image"),
    (["read-profiles", "adir", "--device", LASER, "-o", "p"], "no images"),
    (["read-profiles", LASER_IMG, "--device", "afile", "-o", "p"], "not valid TOML"),
    (["read-profiles", LASER_IMG, "--device", "missing.toml", "-o", "p"], "missing.toml"),
    (["read-profiles", LASER_IMG, "--device", LASER, "--min-points", "0", "-o", "p"], "--min-points"),
    (["read-profiles", LASER_IMG, "--device", LASER, "-o", "/proc/p"], "/proc"),
    (["read-profiles", LASER_IMG, "--device", LASER, "-o", "existing", "--force"], "notes.txt"),
    (["read-profiles", LASER_IMG, "--device", REF, "-o", "p"], "TOML"),
    (["calibrate-laser", LASER_IMG, "--target", "missing.toml", "-o", "L.toml"], "missing.toml"),
    (["calibrate-laser", LASER_IMG, "--target", "afile", "-o", "L.toml"], "not valid TOML"),
    (["calibrate-laser", LASER_IMG, "--target", LASER_TARGET, "-o", "L.txt"], ".toml"),
    (["calibrate-laser", LASER_IMG, "--target", LASER_TARGET, "-o", "L.toml"], "not trustworthy"),
    (["synth-profiles", REF, "-o", "s", "--speckle", "2"], "--speckle"),
    (["synth-profiles", REF, "-o", "s", "--jpeg", "10"], "--jpeg"),
    (["synth-profiles", REF, "-o", "s", "--stations", "a,b"], "--stations"),
    (["synth-profiles", REF, "-o", "s", "--count", "0"], "--count"),
    (["synth-profiles", REF, "-o", "s", "--device", "missing.toml"], "missing.toml"),
    (["synth-profiles", REF, "-o", "s", "--wear", "missing.json"], "missing.json"),
    (["synth-profiles", REF, "-o", "/proc/s"], "/proc"),
    (["synth-profiles", "adir", "-o", "s"], "folder"),
    # read-photos, synth-photos, calibration-board, calibrate-camera
    (["read-photos", "afile", "--templates", TPL], "readable image"),
    (["read-photos", "missing.jpg", "--templates", TPL], "missing.jpg"),
    (["read-photos", "afile", "--templates", "adir"], "manifest"),
    (["read-photos", "afile", "--templates", TPL, "--max-tilt", "0"], "--max-tilt"),
    # a photo of an opt1 plate read against opt2's package: refused, naming both packages
    (["read-photos", str(REPO / "samples" / "photos" / "T06.jpg"), "--templates",
      str(REPO / "templates" / "opt2")], "another package"),
    (["synth-photos", OPT1, "--templates", TPL, "-o", "s", "--tilt", "90"], "--tilt"),
    (["synth-photos", OPT1, "--templates", TPL, "-o", "s", "--size", "10x10"], "--size"),
    (["synth-photos", OPT1, "--templates", TPL, "-o", "s", "--only", "T99"], "T99"),
    (["synth-photos", REF, "--templates", TPL, "-o", "s"], "templates are for design"),
    (["calibration-board", "-o", "board.txt"], ".pdf"),
    (["calibrate-camera", "afile", "-o", "cal.json"], "readable image"),
    (["calibrate-camera", "afile", "-o", "existing.stl"], ".json"),
    # optimise
    (["optimise", "adir"], "folder"),
    (["optimise", "missing.toml"], "missing.toml"),
    (["optimise", "missing.toml", "--workers", "0"], "--workers"),
    (["optimise", str(REPO / "optimisation" / "opt1.toml"), "--resume", "--force"], "--resume"),
    (["optimise", str(REPO / "optimisation" / "opt1.toml"), "--scheduler", "localhost"], "--scheduler"),
    (["optimise", str(REPO / "optimisation" / "opt1.toml"), "--method", "newton"], "newton"),
    (["optimise", str(REPO / "optimisation" / "opt1.toml"), "-o", "/proc/opt.json"], "/proc"),
    (["optimise", str(REPO / "optimisation" / "opt1.toml"), "-o", "opt.txt"], ".json"),
    (["optimise", str(REPO / "optimisation" / "opt1.toml"), "-o", "afile/opt.json"], "is a file"),
    # a --problem that did not produce the design (its band would be silently ignored)
    (["robustness", REF, "--problem", str(REPO / "optimisation" / "opt1.toml"), "-o", "r"], "does not write"),
    # not text, degenerate geometry
    (["make-templates", REF, "--device", "binary.toml", "-o", "t"], "UTF-8"),
    (["simulate", REF, "--irregularity", "binary.csv", "-o", "s"], "UTF-8"),
    (["compare", "binary.ply", "--design", REF, "-o", "c"], "not a PLY file"),
    (["read-photos", "half.jpg", "--templates", str(REPO / "templates" / "opt1"), "-o", "r"], "end early"),
    (["model", "points.csv", "-o", "p.stl"], "spans 0 mm"),
    (["simulate", "points.csv", "-o", "s"], "spans 0 mm"),
    (["simulate", REF, "--wheel", "point_wheel.csv", "-o", "s"], "taping line"),
    (["contact", "--rail", REF, "--wheel", "point_wheel.csv"], "taping line"),
    # a user's file where the optimum or a plot would go: refused before any evaluation
    (["optimise", str(REPO / "optimisation" / "opt1.toml"), "-o", "mine.json"], "--force"),
    (["optimise", str(REPO / "optimisation" / "opt1.toml"), "-o", "other.json"], "other_convergence.png"),
    # a fresh clone: the shipped optimum's history exists; the CLI says how to go on
    (["optimise", str(REPO / "optimisation" / "opt1.toml")], "--force"),
    # robustness
    (["robustness", REF, "--speed", "0", "-o", "rob"], "--speed"),
    (["robustness", "adir", "-o", "rob"], "folder"),
    (["robustness", REF, "--irregularity", "missing.csv", "-o", "rob"], "missing.csv"),
    (["robustness", REF, "-o", "/proc/rob"], "/proc"),
    (["robustness", REF, "-o", "existing", "--force"], "notes.txt"),
    # impacts
    (["impacts", "missing.h5"], "missing.h5"),
    (["impacts", "adir"], "folder"),
    (["impacts", "afile"], "format"),
    (["impacts", "empty.ply"], ".ply"),
    (["impacts", ICM, "-o", "existing"], "--force"),
    (["impacts", ICM, "--share", "0"], "--share"),
    (["impacts", ICM, "--share", "1.5"], "--share"),
    (["impacts", ICM, "--window", "500", "100"], "--window"),
    (["impacts", ICM, "--range", "600", "nan"], "--range"),
    (["impacts", ICM, "--band", "0", "100"], "--band"),
    (["impacts", ICM, "--bin", "0"], "--bin"),
    (["impacts", ICM, "--mains", "-50"], "--mains"),
    # synth-impacts
    (["synth-impacts", REF, "-o", "r.txt"], ".csv"),
    (["synth-impacts", REF, "--train", "tram", "-o", "r.csv"], "--train"),
    (["synth-impacts", REF, "--wheels", "0", "-o", "r.csv"], "--wheels"),
    (["synth-impacts", REF, "--rate", "1000", "-o", "r.csv"], "--rate"),
    (["synth-impacts", REF, "--missing", "0.9", "-o", "r.csv"], "--missing"),
    (["synth-impacts", "missing.json", "-o", "r.csv"], "missing.json"),
    (["synth-impacts", REF, "-o", "afile/r.h5"], "is a file"),
    (["synth-impacts", REF, "--wheel-profiles", "nowhere.whl", "-o", "r.csv"], "nowhere.whl"),
    (["synth-impacts", REF, "--wheel-weights", "0.5,0.5", "-o", "r.csv"], "--wheel-weights"),
    # predict
    (["predict", "adir", "--design", REF, "-o", "p"], "report.json"),
    (["predict", "missing.ply", "--design", REF, "-o", "p"], "missing.ply"),
    (["predict", "afile", "--design", "adir", "-o", "p"], "folder"),
    (["predict", "afile", "--design", REF, "--wheels", "0", "-o", "p"], "--wheels"),
    (["predict", "afile", "--design", REF, "--share", "0", "-o", "p"], "--share"),
    (["predict", "afile", "--design", REF, "--wear-levels", "0,2", "-o", "p"], "--wear-levels"),
    (["predict", "afile", "--design", REF, "--wear-levels", "0,0.5,1", "--wear-weights", "1,3", "-o", "p"], "--wear-weights"),
    (["predict", "afile", "--design", REF, "--speed", "150", "-o", "p"], "--speed-max"),
    (["predict", "afile", "--design", REF, "--freight-share", "2", "-o", "p"], "--freight-share"),
    (["predict", "afile", "--design", REF, "--track", "fra-6", "-o", "p"], "--track"),
    (["predict", "afile", "--design", REF, "--grinding-plan", "missing", "-o", "p"], "missing"),
    (["predict", "afile", "--design", REF, "--recording", "afile", "-o", "p"], "--recording"),
    (["predict", "afile", "--design", REF, "-o", "existing"], "--force"),
    (["predict", "afile", "--design", REF, "--wheel-profiles", "missing.whl", "-o", "p"], "missing.whl"),
    (["predict", "afile", "--design", REF, "--wheel-profiles", "afile", "-o", "p"], "not a wheel profile"),
    (["predict", "afile", "--design", REF, "--wheel-profiles", "adir", "-o", "p"], "holds no"),
    (["predict", "afile", "--design", REF, "--wheel-profiles", "S1002", "--wheel-weights", "1,2", "-o", "p"], "--wheel-weights"),
    (["predict", "afile", "--design", REF, "--wheel-weights", "1", "-o", "p"], "--wheel-profiles"),
    (["predict", "afile", "--design", REF, "--wheel-profiles", "S1002", "--wear-levels", "0,1", "-o", "p"], "not both"),
]


def _snapshot(folder: Path) -> dict:
    """Every entry below folder with its size, modification time and content hash."""
    out = {}
    for root, dirs, files in os.walk(folder):
        for d in dirs:
            out[os.path.relpath(os.path.join(root, d), folder) + "/"] = None
        for f in files:
            p = os.path.join(root, f)
            st = os.stat(p)
            out[os.path.relpath(p, folder)] = (st.st_size, st.st_mtime_ns,
                                               hashlib.sha256(Path(p).read_bytes()).hexdigest())
    return out


@pytest.fixture
def workspace(tmp_path, monkeypatch):
    (tmp_path / "afile").write_text("a file, not a folder\n")
    (tmp_path / "adir").mkdir()
    (tmp_path / "existing").mkdir()
    (tmp_path / "existing" / "notes.txt").write_text("crew notes\n")
    (tmp_path / "existing.stl").write_text("solid user\nendsolid user\n")
    (tmp_path / "mine.json").write_text('{"my": "notes"}\n')  # a user's file named like an output
    (tmp_path / "binary.toml").write_bytes(bytes(range(128, 256)))  # not text at all
    (tmp_path / "binary.csv").write_bytes(bytes(range(128, 256)))
    (tmp_path / "binary.ply").write_bytes(bytes(range(128, 256)))
    photo = REPO / "samples" / "photos" / "T06.jpg"
    (tmp_path / "half.jpg").write_bytes(photo.read_bytes()[: photo.stat().st_size // 2])  # a copy cut short
    (tmp_path / "nan_init.json").write_text("[[1,0,0,NaN],[0,1,0,0],[0,0,1,0],[0,0,0,1]]")
    (tmp_path / "scaled_init.json").write_text("[[1000,0,0,0],[0,1000,0,0],[0,0,1000,0],[0,0,0,1]]")
    # a slice set whose slices are points, and a "wheel" that is one point
    (tmp_path / "points.csv").write_text("x_mm,y_mm,z_mm\n0,0,0\n0,0,0\n0,0,0\n10,0,0\n10,0,0\n10,0,0\n")
    (tmp_path / "point_wheel.csv").write_text("s_mm,f_mm\n0,0\n0,0\n0,0\n")
    (tmp_path / "plots").mkdir()
    (tmp_path / "plots" / "other_convergence.png").write_bytes(b"a user's picture")
    (tmp_path / "empty.ply").write_bytes(b"")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("CROSSGAUGE_CACHE", str(tmp_path / "cache"))
    return tmp_path


@pytest.mark.parametrize("args, word", CASES, ids=[" ".join(a)[:70] for a, _ in CASES])
def test_bad_input_is_one_line_exit_2_and_nothing_changes(workspace, cli, args, word):
    before = _snapshot(workspace)
    r = cli(*args)
    code, err = r.returncode, r.stderr
    lines = [l for l in err.splitlines() if l.strip() and not l.startswith("…")]
    assert code == 2, err
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("crossgauge: error: ") and word in lines[0], lines[0]
    assert _snapshot(workspace) == before


def _boom(*args, **kwargs):
    raise ZeroDivisionError("forced internal error")


# (command line, module and function replaced by one that raises): each command's work
INTERNAL = [
    (["model", REF, "-o", "m.stl"], "crossgauge.geometry.solid", "write_mesh"),
    (["make-templates", REF, "-o", "tpl"], "crossgauge.templates", "make_templates"),
    (["contact", "--rail", "54E1"], "crossgauge.contact.quasistatic", "contact_report"),
    (["simulate", REF, "-o", "sim"], "crossgauge.dynamics", "simulate"),
    (["compare", str(REPO / "samples" / "scans" / "ref_worn.ply"), "--design", REF, "-o", "rep"],
     "crossgauge.scan", "compare"),
    (["synth-scan", REF, "-o", "s.ply"], "crossgauge.scan", "synth_scan"),
    (["optimise", str(REPO / "optimisation" / "opt1.toml"), "-o", "opt.json"],
     "crossgauge.optimise.crossing", "optimise_problem"),
    (["robustness", REF, "-o", "rob"], "crossgauge.optimise.robustness", "robustness"),
    (["read-profiles", LASER_IMG, "--device", LASER, "-o", "p"], "crossgauge.laser.read", "read_profiles"),
    (["calibrate-laser", LASER_IMG, "--target", LASER_TARGET, "-o", "L.toml"],
     "crossgauge.laser.calibrate", "calibrate"),
    (["synth-profiles", REF, "-o", "s", "--stations", "400"], "crossgauge.laser.synth", "synth_profiles"),
    (["impacts", ICM, "-o", "imp"], "crossgauge.impacts.report", "write_report"),
]


@pytest.mark.parametrize("args, module, name", INTERNAL, ids=[a[0] for a, _, _ in INTERNAL])
def test_internal_error_is_exit_3_with_a_crash_log(workspace, monkeypatch, cli, args, module, name):
    import importlib

    monkeypatch.setattr(importlib.import_module(module), name, _boom)
    before = _snapshot(workspace / "adir")
    r = cli(*args)
    code, err = r.returncode, r.stderr
    assert code == 3, err
    lines = err.strip().splitlines()
    assert "Traceback" not in err and len([l for l in lines if not l.startswith("…")]) == 1, err
    assert "ZeroDivisionError" in lines[-1]
    log = Path(lines[-1].split("the traceback is in ")[1].split(":")[0])
    assert log.parent == workspace / "cache" / "crash"
    text = log.read_text()
    assert "Traceback" in text and "forced internal error" in text and name in text
    assert _snapshot(workspace / "adir") == before
    # --debug shows the traceback as well
    r = cli("--debug", *args)
    code, err = r.returncode, r.stderr
    assert code == 3 and "Traceback" in err and "forced internal error" in err


# An internal error half-way through writing: the staging folder and the parent folders
# made for the output go, an existing folder (here the empty adir, given as `.`) stays as it was.
MIDWAY = [
    (["make-templates", REF, "-o", "new/deeper/tpl"], ".", "crossgauge.templates.package", "write_drawing"),
    (["make-templates", REF, "-o", "."], "adir", "crossgauge.templates.package", "write_drawing"),
    (["simulate", REF, "-o", "new/sim"], ".", "crossgauge.damage", "write_outputs"),
    (["read-profiles", LASER_IMG, "--device", LASER, "-o", "new/deeper/p"], ".",
     "crossgauge.laser.read", "image_profile"),
]


@pytest.mark.parametrize("args, cwd, module, name", MIDWAY, ids=[f"{a[0]} -o {a[-1]}" for a, *_ in MIDWAY])
def test_an_error_while_writing_leaves_nothing_behind(workspace, monkeypatch, cli, args, cwd, module, name):
    import importlib

    monkeypatch.setattr(importlib.import_module(module), name, _boom)
    before = _snapshot(workspace)
    monkeypatch.chdir(workspace / cwd)
    r = cli(*args)
    assert r.returncode == 3 and "ZeroDivisionError" in r.stderr, r.stderr
    after = {k: v for k, v in _snapshot(workspace).items() if not k.startswith("cache")}
    assert after == {k: v for k, v in before.items() if not k.startswith("cache")}
