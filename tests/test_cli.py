"""The command line as a user meets it: exit codes, one-line errors, nothing lost."""

import json
import subprocess
import sys

import pytest

from conftest import REPO
from crossgauge._io import MARKER

REF = str(REPO / "optimisation" / "ref.json")


def run(*args, cwd=None):
    """The installed entry point, `python -m crossgauge`, in a subprocess."""
    return subprocess.run([sys.executable, "-m", "crossgauge", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_version_and_help_with_examples():
    r = run("--version")
    assert r.returncode == 0 and r.stdout.startswith("crossgauge ")
    for cmd in ("model", "make-templates", "contact", "simulate", "compare", "synth-scan",
                "optimise", "robustness", "warm-up"):
        r = run(cmd, "--help")
        assert r.returncode == 0 and "Example:" in r.stdout


def _one_line_error(r):
    assert r.returncode == 2
    # progress lines ("… step") may come before the error; the error itself is one line
    lines = [l for l in r.stderr.splitlines() if l.strip() and not l.startswith("…")]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


def test_existing_output_folder_is_kept_without_force(tmp_path, cli):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("crew notes")
    msg = _one_line_error(cli("make-templates", REF, "-o", str(out)))
    assert "--force" in msg
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    assert (out / "notes.txt").read_text() == "crew notes"


def test_force_replaces_only_a_crossgauge_output(tmp_path, cli):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("crew notes")
    (out / "sub").mkdir()
    msg = _one_line_error(cli("make-templates", REF, "-o", out, "--force"))
    assert "notes.txt" in msg and "did not write" in msg
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt", "sub"]
    (out / "notes.txt").unlink()
    (out / "sub").rmdir()
    # an existing empty folder is a valid output; a second run with --force replaces it
    assert cli("make-templates", REF, "-o", out).returncode == 0
    first = sorted(p.name for p in out.iterdir())
    assert MARKER in first and "manifest.json" in first
    r = cli("make-templates", REF, "-o", out, "--force")
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in out.iterdir()) == first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no staging left behind


def test_output_may_be_the_working_folder(tmp_path, cli, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for extra in ((), ("--force",)):
        r = cli("make-templates", REF, "-o", ".", *extra)
        assert r.returncode == 0, r.stderr
    assert (tmp_path / "manifest.json").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".cg-")]


def test_a_name_of_250_characters_works(tmp_path, cli):
    # the file system allows 255 bytes per name; staging adds nothing to the name
    out = tmp_path / ("t" * 250)
    r = cli("make-templates", REF, "-o", out)
    assert r.returncode == 0, r.stderr
    m = tmp_path / ("m" * 246 + ".stl")
    assert cli("model", REF, "-o", m, "--tolerance", "0.2").returncode == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([out.name, m.name])


def test_bad_design_field_names_the_field_and_writes_nothing(tmp_path, cli):
    data = json.loads((REPO / "optimisation" / "ref.json").read_text())
    data["flangeway_width"] = 5
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    out = tmp_path / "out"
    msg = _one_line_error(cli("make-templates", str(bad), "-o", str(out)))
    assert "flangeway_width" in msg and "5" in msg
    assert not out.exists()


def test_unreadable_slice_file_is_a_one_line_error(tmp_path, cli):
    bad = tmp_path / "broken.slcs"
    bad.write_text("% not a slice file\n 12 x y\n")
    _one_line_error(cli("model", str(bad), "-o", str(tmp_path / "m.stl")))
    _one_line_error(cli("model", str(tmp_path / "missing.json"), "-o", str(tmp_path / "m.stl")))
    _one_line_error(cli("model", REF, "-o", str(tmp_path / "m.obj")))
    assert not (tmp_path / "m.stl").exists()


@pytest.mark.parametrize("suffix", [".stl", ".ply"])
def test_model_writes_a_watertight_mesh(tmp_path, suffix, cli):
    import trimesh

    out = tmp_path / f"crossing{suffix}"
    r = cli("model", REF, "-o", str(out))
    assert r.returncode == 0, r.stderr
    mesh = trimesh.load(out)
    assert mesh.is_watertight and mesh.volume > 0
    assert mesh.bounds[0][0] == pytest.approx(-1325.0) and mesh.bounds[1][0] == pytest.approx(1350.0)
    _one_line_error(cli("model", REF, "-o", str(out)))  # exists: needs --force


def test_contact_command_reports_every_patch_as_json(cli):
    r = cli("contact", "--rail", "54E1", "--wheel", "S1002", "--x", "0", "--y", "0",
            "--load", "89000", "--json")
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["total_vertical_force_n"] == pytest.approx(89000.0, rel=1e-6)
    (patch,) = [p for p in rep["patches"] if p["in_contact"]]
    # Hertz: p0 = 3 N / (2 pi a b) for the reported patch.
    assert patch["p0_mpa"] == pytest.approx(3 * patch["normal_force_n"] / (2 * 3.141592653589793 * patch["a_mm"] * patch["b_mm"]), rel=1e-6)
    _one_line_error(cli("contact", "--rail", "49E1", "--load", "89000"))
    _one_line_error(cli("contact", "--rail", "54E1", "--load", "-5"))


@pytest.mark.parametrize("args, names", [
    (["simulate", REF, "--wheel", "S1003"], "S1003"),
    (["simulate", REF, "--irregularity", "irr_9"], "irr_9"),
    (["contact", "--rail", "54E1", "--wheel", "nowheel.whl"], "nowheel.whl"),
    (["synth-scan", REF, "-o", "{tmp}/scan.ply", "--units", "inch"], "inch"),
    (["synth-scan", REF, "-o", "{tmp}/scan.obj"], "scan.obj"),
    (["compare", "{tmp}/empty.ply", "--design", REF, "-o", "{tmp}/rep"], "empty.ply"),
    (["compare", "{tmp}/empty.ply", "--design", REF, "--units", "yd"], "yd"),
    (["optimise", "{tmp}/problem.toml"], "problem.toml"),
    (["compare", "{tmp}/empty.ply", "--design", REF, "--templates", "{tmp}/problem.toml"], "problem.toml"),
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, args, names, cli, monkeypatch):
    (tmp_path / "empty.ply").write_bytes(b"")
    (tmp_path / "problem.toml").write_text("name = 'p'\nwheels = 3\n")
    before = sorted(p.name for p in tmp_path.iterdir())
    monkeypatch.chdir(tmp_path)
    r = cli(*[a.format(tmp=tmp_path) for a in args])
    msg = _one_line_error(r)
    assert names in msg, msg
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.parametrize("args, names", [
    (["simulate"], "Missing argument"),
    (["simulate", REF, "--speed", "fast"], "--speed"),
    (["frobnicate"], "frobnicate"),
])
def test_usage_errors_are_one_line_exit_2(args, names, cli):
    msg = _one_line_error(cli(*args))
    assert names in msg and "--help" in msg, msg


def test_shipped_files_are_found_from_any_folder_and_a_truth_file_is_wear(tmp_path, cli, monkeypatch):
    # a folder with nothing in it: optimisation/ref.json and the sample truth are the
    # installed copies (crossgauge/data)
    monkeypatch.chdir(tmp_path)
    r = cli("synth-scan", "optimisation/ref.json", "--wear", "samples/scans/ref_worn.ply.truth.json",
            "-o", "worn.ply", "--line-spacing", "25", "--point-spacing", "3")
    assert r.returncode == 0, r.stderr
    truth = json.loads((tmp_path / "worn.ply.truth.json").read_text())
    sample = json.loads((REPO / "samples" / "scans" / "ref_worn.ply.truth.json").read_text())
    assert truth["wear"] == sample["wear"] and truth["design"] == sample["design"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["worn.ply", "worn.ply.truth.json"]


def test_manifest_input_paths_do_not_depend_on_the_working_folder(tmp_path, cli, monkeypatch):
    design = tmp_path / "designs" / "ref.json"
    design.parent.mkdir()
    design.write_bytes((REPO / "optimisation" / "ref.json").read_bytes())
    (tmp_path / "a").mkdir()
    manifests = []
    for cwd, name in ((tmp_path, "p1"), (tmp_path / "a", "p2")):
        monkeypatch.chdir(cwd)
        out = tmp_path / "pkgs" / name
        r = cli("make-templates", design, "-o", out)
        assert r.returncode == 0, r.stderr
        manifests.append(json.loads((out / "manifest.json").read_text())["inputs"])
    assert manifests[0] == manifests[1]
    assert manifests[0]["design"]["path"] == "../../designs/ref.json"  # from the package folder
    assert manifests[0]["device"]["path"] == "crossgauge:templates/device-1in15.toml"


def test_package_data_patterns_ship_every_default_file():
    """pyproject's package-data patterns match the files the default commands read, and
    no module finds data by climbing out of the package (parents[2] of a source file)."""
    import tomllib

    from crossgauge.dynamics.scenario import DEFAULT_SCENARIO
    from crossgauge.shipped import shipped
    from crossgauge.templates.device import default_device_path

    patterns = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"]["crossgauge"]
    pkg = REPO / "crossgauge"
    shipped_files = {f.resolve() for pat in patterns for f in pkg.glob(pat) if f.is_file()}
    needed = [DEFAULT_SCENARIO, default_device_path(15), default_device_path(9),
              shipped("optimisation", "ref.json"), shipped("samples", "scans", "ref_worn.ply"),
              shipped("samples", "scans", "ref_worn.ply.truth.json"),
              shipped("simulation", "irregularities", "irr_1.csv"),
              shipped("samples", "network", "register.csv")]
    for f in needed:
        assert f.resolve() in shipped_files, f
    for src in pkg.rglob("*.py"):
        assert "parents[2]" not in src.read_text(), src


def test_simulate_writes_nothing_on_stderr_when_it_is_not_a_terminal(tmp_path, cli):
    # a progress bar is for a terminal: on a pipe or a log file rich drew none, only a
    # blank line when it stopped
    r = cli("simulate", REF, "-o", tmp_path / "sim")
    assert r.returncode == 0, r.stderr
    assert r.stderr == "" and "fatigue zone" in r.stdout
