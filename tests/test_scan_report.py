"""The compare report a crew acts on, against the truth of the shipped sample scans
(the applied wear, `<scan>.truth.json`), rendered in a real browser (headless Chromium),
and the template package integrity check (SHA-256 of the files in manifest.json)."""

import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from crossgauge.scan import CompareOptions, TemplatesIntegrityError, compare
from crossgauge.scan.report import station_verdicts, terminal_line

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "samples" / "scans"
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update",
                  "--disable-sync", "--hide-scrollbars"]


@pytest.fixture(scope="module")
def reports(compared_sample):
    """The worn and the weld-repaired sample and the worn profile set, compared with plots
    (report.html)."""
    return {name: compared_sample(name) for name in ("ref_worn.ply", "ref_repaired.pcd", "ref_worn_profiles")}


def _clear(value, limit, margin=0.05):
    """The truth is clearly on one side of the limit (not within the measuring margin)."""
    return abs(value - limit) > margin


def test_station_verdicts_follow_the_truth(reports):
    """Worn sample: the stations whose true void passes the 0.5 mm limit are outside and
    need weld repair (grinding cannot add steel), by the true excess; the others are
    within with the true margin. Repaired sample (weld build-up standing 1.0 and 0.8 mm
    proud): the stations above the 0.3 mm limit need ceil((h - 0.05) / 0.2) passes."""
    rep, _, truth = reports["ref_worn.ply"]
    o = rep["options"]
    for v, t in zip(station_verdicts(rep), truth["expected"]["stations"], strict=True):
        assert v["x_mm"] == t["x_mm"]
        void = max(t["void_max_mm"], 0.0)
        if not _clear(void, o["void_tol_mm"]):
            continue
        outside = void > o["void_tol_mm"]
        assert v["verdict"] == ("OUTSIDE tolerance" if outside else "within tolerance")
        assert v["weld"] == outside and v["passes"] == 0
        assert ("weld repair" in v["action"]) == outside
        if outside:
            assert v["limited_by"] == "void"
            assert abs(v["excess_mm"] - (void - o["void_tol_mm"])) < 0.05
    assert sum(v["weld"] for v in station_verdicts(rep)) == sum(
        max(t["void_max_mm"], 0) > o["void_tol_mm"] for t in truth["expected"]["stations"])

    rep, _, truth = reports["ref_repaired.pcd"]
    n_outside = 0
    for v, t in zip(station_verdicts(rep), truth["expected"]["stations"], strict=True):
        h = t["grind_max_mm"]
        if not _clear(h, o["grind_tol_mm"]):
            continue
        if h > o["grind_tol_mm"]:
            n_outside += 1
            assert v["verdict"] == "OUTSIDE tolerance" and not v["weld"]
            assert v["passes"] == math.ceil((h - o["grind_min_mm"]) / o["depth_per_pass_mm"])
            assert f"grind {v['passes']} passes of 0.20 mm" in v["action"]
            assert abs(v["excess_mm"] - (h - o["grind_tol_mm"])) < 0.05
        else:
            assert v["verdict"] == "within tolerance" and v["action"] == "none"
    assert n_outside >= 3


def test_terminal_line_names_the_page_and_the_worst_place(reports):
    """One line: the report.html path, the verdict, and the worst place within a few mm of
    the truth's deepest point (a dome is flat at its top: 30 mm along x, 3 mm across)."""
    rep, folder, truth = reports["ref_worn.ply"]
    line = terminal_line(rep, folder)
    assert "\n" not in line and line.startswith(f"{folder}/report.html: OUTSIDE tolerance")
    m = re.search(r"worst place: ([\d.]+) mm material missing at x = (-?\d+) mm, y = (-?[\d.]+) mm "
                  r"near template (T\d+)", line)
    assert m, line
    e = truth["expected"]
    assert abs(float(m[1]) - e["max_missing_mm"]) < 0.05
    assert abs(float(m[2]) - e["max_missing_at_mm"][0]) < 30
    assert abs(float(m[3]) - e["max_missing_at_mm"][1]) < 3
    x_near = {s["id"]: s["x_mm"] for s in rep["stations"]}[m[4]]
    assert abs(x_near - e["max_missing_at_mm"][0]) <= 100  # templates stand 200 mm apart


def test_page_speaks_plain_words(reports):
    """report.html: the verdict, what to do, the tolerances used, a heading saying what
    each plot shows, and no Python values (True/False/None, [8.0, 67.6])."""
    rep, folder, _ = reports["ref_worn.ply"]
    page = (folder / "report.html").read_text()
    text = re.sub(r"<[^>]+>", " ", re.sub(r'src="data:[^"]+"', "", page))
    for word in ("True", "False", "None", "nan", "[", "]", "{'"):
        assert word not in text, word
    assert "OUTSIDE TOLERANCE at 2 of 10 templates" in text
    assert "Weld repair from x = " in text and "What to do" in text
    for lim in ("0.50 mm", "0.30 mm", "0.20 mm"):
        assert lim in text.split("Tolerances used")[1]
    # every image comes under a heading that says what it shows
    assert len(re.findall(r"</h2><img ", page)) == page.count("<img ") == len(list(folder.glob("*.png")))
    for v in station_verdicts(rep):
        assert f"Template {v['id']} at x = {v['x_mm']:.0f} mm ({v['verdict']})" in page
    assert "<h2>Plan view: vertical deviation from the design" in page
    # a profile set (no maps) has its stations in plan instead
    prof = (reports["ref_worn_profiles"][1] / "report.html").read_text()
    assert "<h2>Plan view: the template stations of the profile set" in prof
    rows = (folder / "stations.csv").read_text().splitlines()
    assert rows[0].endswith(",verdict,excess_mm,action") and len(rows) == 11


def _chromium(url: str, user_dir: Path, *args, timeout=120) -> subprocess.CompletedProcess:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    return subprocess.run([exe, *CHROMIUM_FLAGS, f"--user-data-dir={user_dir}", *args, url],
                          capture_output=True, text=True, timeout=timeout)


# Run in the page once it has loaded: every image decoded, nothing wider than the window.
CHECK_JS = """<script>window.addEventListener('load', () => {
  const imgs = Array.from(document.images);
  const wide = Array.from(document.querySelectorAll('body *')).filter(
    el => el.getBoundingClientRect().right > window.innerWidth + 0.5).map(el => el.tagName);
  document.body.setAttribute('data-check', JSON.stringify({
    images: imgs.length,
    broken: imgs.filter(i => !i.complete || i.naturalWidth === 0).map(i => i.alt),
    scrollWidth: document.documentElement.scrollWidth, innerWidth: window.innerWidth,
    wide: wide}));
});</script></body>"""


@pytest.mark.parametrize("name", ["ref_worn.ply", "ref_repaired.pcd", "ref_worn_profiles"])
def test_report_renders_in_chromium(reports, tmp_path, name):
    """Headless Chromium loads report.html at a desktop and a tablet width: every image
    decodes, no element reaches past the window (nothing cut off), and the screenshot
    shows the verdict banner at the top."""
    if not (shutil.which("chromium") or shutil.which("chromium-browser")):
        pytest.skip("chromium is not installed (Debian package chromium; run `make setup`)")
    rep, folder, _ = reports[name]
    page = (folder / "report.html").read_text()
    probe = tmp_path / "probe.html"
    probe.write_text(page.replace("</body>", CHECK_JS))
    for width in (1280, 768):
        r = _chromium(probe.as_uri(), tmp_path / f"ud{width}", f"--window-size={width},900",
                      "--virtual-time-budget=10000", "--dump-dom")
        m = re.search(r"data-check=\"([^\"]+)\"", r.stdout)
        assert m, r.stderr[-2000:]
        check = json.loads(m[1].replace("&quot;", '"'))
        assert check["images"] == page.count("<img ") >= 4
        assert check["broken"] == []
        assert check["scrollWidth"] <= check["innerWidth"] == width
        assert check["wide"] == []
    shot = tmp_path / "shot.png"
    r = _chromium((folder / "report.html").as_uri(), tmp_path / "ud_shot", "--window-size=1024,800",
                  f"--screenshot={shot}")
    assert shot.is_file(), r.stderr[-2000:]
    import matplotlib.image as mpimg

    img = mpimg.imread(shot)
    assert img.shape[:2] == (800, 1024)
    # the verdict banner (#f6d0d0 outside tolerance) is in the first screen
    banner = np.all(np.abs(img[:, :, :3] - np.array([0xf6, 0xd0, 0xd0]) / 255) < 0.02, axis=2)
    assert banner[:300].sum() > 1000
    assert img[:, :, :3].std() > 0.05  # a rendered page, not a blank one


def _package_copy(ref_package, tmp_path) -> Path:
    src, _ = ref_package
    dst = tmp_path / "pkg"
    shutil.copytree(src, dst)
    return dst


def test_intact_package_is_verified(ref_crossing, ref_package, tmp_path):
    pkg = _package_copy(ref_package, tmp_path)
    rep = compare(SAMPLES / "ref_worn.ply", ref_crossing, tmp_path / "rep", templates_manifest=pkg,
                  options=CompareOptions(plots=False))
    n = len(json.loads((pkg / "manifest.json").read_text())["sha256"])
    assert rep["templates"]["integrity"] == f"verified: all {n} files match the manifest's SHA-256"


@pytest.mark.parametrize("damage", ["edit_dxf", "delete_stl"])
def test_damaged_package_is_refused(ref_crossing, ref_package, tmp_path, damage):
    """An edited DXF (one coordinate changed, as in a CAD program) or a deleted STL is
    refused in one line naming the file, nothing is written; --ignore-integrity goes on
    and says so in the report, naming the file."""
    import hashlib

    pkg = _package_copy(ref_package, tmp_path)
    man = json.loads((pkg / "manifest.json").read_text())
    if damage == "edit_dxf":
        f = pkg / man["templates"][2]["files"]["dxf"]
        text = f.read_text()
        num = re.search(r"\n(-?\d+\.\d+)\n", text)[1]
        f.write_text(text.replace(f"\n{num}\n", f"\n{float(num) + 0.5:.4f}\n", 1))
        # the outside truth: the file no longer has the hash the manifest holds
        assert hashlib.sha256(f.read_bytes()).hexdigest() != man["sha256"][f.name]
    else:
        f = pkg / man["templates"][4]["files"]["stl"]
        f.unlink()
    with pytest.raises(TemplatesIntegrityError) as e:
        compare(SAMPLES / "ref_worn.ply", ref_crossing, tmp_path / "rep", templates_manifest=pkg)
    msg = str(e.value)
    assert "\n" not in msg and f.name in msg and "--ignore-integrity" in msg
    assert ("missing" if damage == "delete_stl" else "edited") in msg
    assert not (tmp_path / "rep").exists() and not list(tmp_path.glob(".rep*"))
    rep = compare(SAMPLES / "ref_worn.ply", ref_crossing, tmp_path / "rep", templates_manifest=pkg,
                  options=CompareOptions(plots=False, ignore_integrity=True))
    assert rep["templates"]["integrity"].startswith("IGNORED (--ignore-integrity)")
    assert f.name in rep["templates"]["integrity"] and rep["options"]["ignore_integrity"]


def test_cli_refuses_damaged_package_with_exit_2(ref_package, tmp_path):
    import os
    import sys

    pkg = _package_copy(ref_package, tmp_path)
    (pkg / "bar.dxf").write_text("0\nEOF\n")
    cmd = [sys.executable, "-m", "crossgauge", "compare", str(SAMPLES / "ref_worn.ply"), "--design",
           str(REPO / "optimisation" / "ref.json"), "--templates", str(pkg), "-o", str(tmp_path / "o"),
           "--no-plots"]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 2 and "bar.dxf edited" in r.stderr and len(r.stderr.splitlines()) == 1
    r = subprocess.run(cmd + ["--ignore-integrity"], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 1, r.stderr  # the worn sample is outside tolerance
    assert r.stdout.startswith(f"{tmp_path / 'o'}/report.json: OUTSIDE tolerance")
    assert "bar.dxf edited" in json.loads((tmp_path / "o" / "report.json").read_text())["templates"]["integrity"]


def test_uncovered_station_is_said_so(reports):
    """A station the scan does not cover (no value, as a partial scan in track gives) is
    "not covered" with "scan again", never a deviation or zero, in the verdicts, the
    terminal line and the page."""
    import copy

    from crossgauge.scan.report import _page

    rep = copy.deepcopy(reports["ref_worn.ply"][0])
    st = rep["stations"][0]
    st.update(band_coverage=0.0, void_max_mm=None, void_max_y_mm=None, grind_max_mm=None,
              grind_max_y_mm=None)
    v = station_verdicts(rep)[0]
    assert v["verdict"] == "not covered" and v["excess_mm"] is None and "scan" in v["action"]
    assert ", 1 not covered;" in terminal_line(rep, "out")
    page = _page(rep, station_verdicts(rep), [])
    row = page.split(f"<td>{st['id']}</td>")[1].split("</tr>")[0]
    assert "not covered" in row and "not measured" in row and "0.00" not in row
    assert "None" not in re.sub(r"<[^>]+>", " ", page)
