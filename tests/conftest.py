"""Shared pytest fixtures. Keep small; others add fixtures below."""

import os
from pathlib import Path

# One BLAS / OpenMP thread per test process, set before numpy loads: `make test` runs one
# process per core (pytest-xdist), and the libraries' own threads on top of those wait
# for each other on the small solves most tests make (spinning, so it costs CPU): the
# MAM tests took twice the CPU time with OpenBLAS's default threads on two cores. The
# tests' subprocesses inherit it; a value set outside is kept.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import pytest  # noqa: E402


@pytest.fixture(scope="session")
def testbank() -> Path:
    """The CONTACT profile test bank folder (contains ``profiles/``), or skip.

    ``$CROSSGAUGE_TESTBANK`` wins; else ``<repo>/../shared/data/contact-testbank``.
    """
    env = os.environ.get("CROSSGAUGE_TESTBANK")
    root = Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared" / "data" / "contact-testbank"
    if not (root / "profiles").is_dir():
        pytest.skip(f"CONTACT test bank not found at {root} (set CROSSGAUGE_TESTBANK)")
    return root


REPO = Path(__file__).resolve().parents[1]


def require_tool(name: str) -> str:
    """Path of an external program, or skip; in CI (CI=true) a missing tool fails.

    The set-up (`make setup`) installs every tool the tests use, so in CI a missing one
    is a broken set-up, not a reason to skip.
    """
    import shutil

    path = shutil.which(name)
    if path is None:
        msg = f"{name} is not installed (run `make setup`)"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    return path


@pytest.fixture(scope="session")
def ref_crossing():
    from crossgauge.geometry import load_crossing

    return load_crossing(REPO / "optimisation" / "ref.json")


@pytest.fixture(scope="session")
def default_device():
    from crossgauge.templates import load_device

    return load_device(REPO / "templates" / "device-1in15.toml")


@pytest.fixture(scope="session")
def ref_package(tmp_path_factory, ref_crossing, default_device):
    """The reference design's template package, with kerf files, built once."""
    from crossgauge.templates import make_templates

    out = tmp_path_factory.mktemp("pkg") / "ref"
    manifest = make_templates(ref_crossing, default_device, out, inputs={"design": "ref.json"},
                              kerf=True)
    return out, manifest


@pytest.fixture(scope="session")
def compared_sample(tmp_path_factory, ref_crossing):
    """compare(samples/scans/NAME, ref.json) with plots, run once per test session and
    shared by the files that read it (one xdist group, SHARED_GROUPS): (report dict,
    its folder, the sample's truth dict)."""
    import json

    from crossgauge.scan import compare

    samples = REPO / "samples" / "scans"
    done = {}

    def get(name):
        if name not in done:
            d = tmp_path_factory.mktemp(name.split(".")[0]) / "rep"
            truth = samples / name / "truth.json" if (samples / name).is_dir() else samples / f"{name}.truth.json"
            done[name] = (compare(samples / name, ref_crossing, d), d, json.loads(truth.read_text()))
        return done[name]

    return get


@pytest.fixture
def cli(monkeypatch, capsys):
    """Run the command line in-process as the console script does: cli("model", ...) ->
    an object with returncode, stdout, stderr (as subprocess.run gives). Quicker than a
    subprocess: no interpreter start and imports per call."""
    import sys
    from types import SimpleNamespace

    from crossgauge.cli import main

    def run(*args):
        capsys.readouterr()
        monkeypatch.setattr(sys, "argv", ["crossgauge", *map(str, args)])
        try:
            main()
            code = 0
        except SystemExit as ex:
            code = ex.code or 0
        out = capsys.readouterr()
        return SimpleNamespace(returncode=code, stdout=out.out, stderr=out.err)

    return run


# Test distribution over pytest-xdist workers (`make test` runs `--dist loadgroup`): a file
# whose module fixtures are costly (a compare of every sample, a whole network, contact
# tables) keeps all its tests on one worker, so they are built once; the files below hold
# independent heavy tests with cheap fixtures, spread test by test so that no worker
# waits for one long file.
SPREAD_FILES = {"test_scan_track.py", "test_templates_property.py", "test_bad_inputs.py",
                "test_mam.py", "test_cli.py", "test_geometry.py", "test_templates.py"}
# files sharing a session fixture's costly result run on one worker, so it is built once
# (compared_sample: the shipped samples' compares)
SHARED_GROUPS = {"test_scan_compare.py": "compared-samples", "test_scan_report.py": "compared-samples",
                 "test_laser.py": "compared-samples"}


# the files with the longest tests (`--durations`), handed out first, so that the short
# tests fill both workers' ends instead of one worker finishing a long test alone
LONG_FIRST = ("test_network.py", "test_scan_track.py", "test_templates_property.py", "test_mam.py",
              "test_scan_compare.py", "test_scan_report.py", "test_photos.py")


def pytest_collection_modifyitems(config, items):
    items.sort(key=lambda it: LONG_FIRST.index(it.path.name) if it.path.name in LONG_FIRST else len(LONG_FIRST))
    for item in items:
        name = item.path.name
        if name not in SPREAD_FILES:
            item.add_marker(pytest.mark.xdist_group(SHARED_GROUPS.get(name, name)))
