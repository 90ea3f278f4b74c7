"""Crossing optimisation problems (opt1, opt2) and the robustness check.

On the SHIPPED designs (optimisation/opt1.json, opt2.json), re-simulated here from the
design files (nothing is read back from the optimiser's own summaries):
* both lower the objective F0 = sum_i w_i S_bar_i / S_bar_i(ref) below ref's (= 1);
* each wheel's maximum-pressure location (crossgauge.damage) lies in the design's band;
* no nose contact in area A, no wing-rail contact in area C, no danger-zone contact
  (the damage module's own flags, not the optimiser's constraint functions);
* opt2 lies nowhere above opt1: exact section heights (ParametricCrossing.exact_height,
  the B-spline root-found per y) on a grid offset from the optimiser's own;
* robustness, the full table (both wheels, irr_1 and irr_2): lower maximum pressure
  than ref, zone in band.
Plus problem-file validation and resuming a history without repeating an evaluation.
"""

from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from crossgauge._io import MARKER
from crossgauge.errors import CrossgaugeError

REPO = Path(__file__).resolve().parents[1]
OPT = REPO / "optimisation"
BANDS = {"opt1": (250.0, 450.0), "opt2": (450.0, 650.0)}


# --------------------------------------------------------------------------- shipped designs
@pytest.fixture(scope="module")
def evaluated():
    """ref, then opt1 and opt2 against it (their KS aggregates with ref's peaks as S_ref,
    as the objective defines), for both wheels at 140 km/h on opt1's problem grid, in two
    processes."""
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=2) as ex:
        raw = {"ref": ex.submit(_evaluate, "ref").result()}
        futs = {n: ex.submit(_evaluate, n, raw["ref"]) for n in ("opt1", "opt2")}
        raw.update({n: f.result() for n, f in futs.items()})
    return raw


def _evaluate(name, reference=None):
    from crossgauge.geometry import load_design
    from crossgauge.optimise.crossing import load_problem, evaluate_design

    prob = load_problem(OPT / "opt1.toml")
    d = load_design(OPT / f"{name}.json")
    return evaluate_design(prob, d, reference)


def _objective(ev, ref):
    """F0 from the KS values of the nose pressure (the problems' [objective] pressure =
    "nose"), recomputed here: weights 0.25 S1002, 0.75 HIT-standin."""
    w = {"S1002@140": 0.25, "HIT-standin@140": 0.75}
    return sum(w[t] * ev["cases"][t]["ks_pressure_nose_mpa"] / ref["cases"][t]["ks_pressure_nose_mpa"] for t in w)


def test_shipped_designs_are_valid_design_files():
    from crossgauge.geometry import design_from_dict, load_design

    ref = load_design(OPT / "ref.json")
    for n in ("opt1", "opt2"):
        text = (OPT / f"{n}.json").read_text()
        d = load_design(OPT / f"{n}.json")
        assert d.name == n
        assert design_from_dict(json.loads(text)).to_json() == text  # canonical bytes
        # only the four design variables differ from the reference
        a, b = d.to_dict(), ref.to_dict()
        for k in ("crossing_number", "rail_profile", "tip_width", "flangeway_width", "knuckle_length"):
            assert a[k] == b[k]
        assert a["nose"]["section_heights"][0:2] == b["nose"]["section_heights"][0:2]
        assert a["nose"]["section_heights"][3] == b["nose"]["section_heights"][3]
        assert d.variables != ref.variables


@pytest.mark.parametrize("name", ["opt1", "opt2"])
def test_optimum_lowers_objective(evaluated, name):
    ref = evaluated["ref"]
    f = _objective(evaluated[name], ref)
    assert f < 1.0 - 1e-3, f"{name}: F0 = {f:.4f} is not below ref's 1"


@pytest.mark.parametrize("name", ["opt1", "opt2"])
def test_fatigue_zone_in_band_for_each_wheel(evaluated, name):
    from crossgauge.optimise.crossing import load_problem

    lo, hi = BANDS[name]
    for tag, c in evaluated[name]["cases"].items():
        # the paper's fatigue zone: the maximum nose pressure; the wing rail (the wheel's
        # outer rim before the nose takes over) no worse than the reference's
        x = c["max_nose_pressure_x_mm"]
        assert lo <= x <= hi, f"{name} {tag}: max nose pressure at {x:.1f} mm, band {lo}-{hi}"
        ref_wing = evaluated["ref"]["cases"][tag]["max_wing_pressure_mpa"]
        ratio = load_problem(OPT / f"{name}.toml").wing_max_ratio  # the problem's [wing] bound
        assert c["max_wing_pressure_mpa"] <= 1.001 * ratio * ref_wing, (name, tag)


@pytest.mark.parametrize("name", ["ref", "opt1", "opt2"])
def test_no_forbidden_contact(evaluated, name):
    for tag, c in evaluated[name]["cases"].items():
        assert not c["area_a_nose_contact"], (name, tag)
        assert not c["area_c_wing_contact"], (name, tag)
        assert not c["danger_zone_contact"], (name, tag)
        # independent of the flags: the first nose contact lies behind area A (250 mm),
        # the last wing-rail contact before area C (650 mm)
        assert c["first_nose_contact_x_mm"] >= 250.0
        assert c["last_wing_contact_x_mm"] <= 650.0


def test_opt2_nowhere_above_opt1_exact_sections():
    """Exact heights (B-spline root per y, analytic wing-rail arcs) on x offset 3.7 mm
    from the optimiser's 10 mm grid and y every 0.7 mm across the whole section: opt2 is
    nowhere above opt1, wing rails from the start of their bend and the whole nose, and
    opt2 records opt1 (by hash) as the design it is ground from."""
    from crossgauge.geometry import ParametricCrossing, load_design

    d1, d2 = load_design(OPT / "opt1.json"), load_design(OPT / "opt2.json")
    assert d2.nose.ground_from is not None and d2.nose.ground_from.hash == d1.hash
    c1, c2 = ParametricCrossing(d1), ParametricCrossing(d2)
    xs = np.arange(-1225.0 + 3.7, d1.x_extent[1], 37.0)
    worst = math.inf
    for x in xs:
        g_minus, g_plus = (float(v) for v in c1.wing_gauge_y(x))
        ys = np.arange(g_minus - 75.0, g_plus + 75.0, 0.7)
        dz = c1.exact_height(x, ys) - c2.exact_height(x, ys)
        worst = min(worst, float(np.nanmin(dz)))
    # 0.01 mm: opt2.toml's grinding tolerance (10 um, a tenth of the 0.1 mm to which
    # profiles are checked; P3 reshapes the crown sideways by micrometres), plus the
    # optimiser's feasibility tolerance (1e-3 on g = 0.1 um)
    assert worst >= -0.0101, f"opt2 stands {-worst:.4f} mm above opt1 somewhere"
    # and grinding really removes material somewhere (opt2 is not opt1)
    assert d1.variables != d2.variables


# --------------------------------------------------------------------------- robustness
def test_robustness_table(tmp_path):
    """The paper's Figures 21-22 check on the shipped designs: ref, opt1 and opt2 under
    irr_1 and irr_2 for both wheels. Every optimised case keeps a lower maximum pressure
    than ref's under the same wheel and irregularity, and its location (from TP) inside
    the design's band; the written files are well-formed and not overwritten."""
    from crossgauge.optimise.robustness import robustness

    out = tmp_path / "rob"
    # the command's own grid (y -4..4 mm: irr_2 moves the wheelset laterally)
    data = robustness([OPT / "ref.json", OPT / "opt1.json", OPT / "opt2.json"], out,
                      wheels=("S1002", "HIT-standin"), irregularities=("irr_1", "irr_2"))
    rows = {(r["design"], r["wheel"], r["irregularity"]): r for r in data["rows"]}
    assert len(rows) == 12
    for (name, wheel, irr), r in rows.items():
        if name == "ref":
            continue
        assert r["max_pressure_mpa"] < rows[("ref", wheel, irr)]["max_pressure_mpa"], r
        lo, hi = BANDS[name]
        assert lo <= r["max_pressure_x_mm"] <= hi and r["in_band"] is True, r
    assert sorted(p.name for p in out.iterdir() if p.name != MARKER) == ["max_pressure.png", "max_pressure_location.png",
                                                      "robustness.csv", "robustness.json"]
    with open(out / "robustness.csv") as fh:
        r = list(csv.DictReader(fh))
    assert list(r[0]) == ["design", "wheel", "irregularity", "max_pressure_mpa", "max_pressure_x_mm", "in_band",
                          "max_wing_pressure_mpa"]
    assert len(r) == 12
    assert json.loads((out / "robustness.json").read_text())["rows"] == data["rows"]
    with pytest.raises(CrossgaugeError):  # not overwritten without force
        robustness([OPT / "ref.json"], out, wheels=("HIT-standin",), irregularities=("irr_1",))


def test_fatigue_band_comes_from_the_problem_not_the_design_name(tmp_path):
    import shutil

    from crossgauge.optimise.robustness import design_band

    # opt1.toml beside opt1.json names it as its output: the paper's band 1, whatever the name
    assert design_band(OPT / "opt1.json", "renamed") == (250.0, 450.0)
    assert design_band(OPT / "opt2.json", "opt2") == (450.0, 650.0)
    assert design_band(OPT / "ref.json", "ref") is None  # no problem produced it
    # a copy without its problem has no band, even named opt1 (the name decides nothing)
    shutil.copy(OPT / "opt1.json", tmp_path / "copy.json")
    assert design_band(tmp_path / "copy.json", "opt1") is None
    # ... and the band of a problem given for it (output "out.json"), renamed or not
    prob = _write_problem(tmp_path, edit=[("from_mm = 250.0", "from_mm = 260.0")])
    shutil.copy(OPT / "opt1.json", tmp_path / "out.json")
    assert design_band(tmp_path / "out.json", "anything", problems=[prob]) == (260.0, 450.0)
    assert design_band(tmp_path / "out.json", "x", band_mm={"x": (1, 2)}) == (1.0, 2.0)


# --------------------------------------------------------------------------- problem files
def _write_problem(tmp_path, edit=None, text=None):
    src = (OPT / "opt1.toml").read_text() if text is None else text
    src = src.replace('"ref.json"', json.dumps(str(OPT / "ref.json")))
    src = src.replace('"opt1.json"', '"out.json"').replace('"opt2.json"', '"out2.json"')
    if edit:
        for a, b in edit:
            assert a in src, a
            src = src.replace(a, b, 1)
    p = tmp_path / "p.toml"
    p.write_text(src)
    return p


@pytest.mark.parametrize("edit, words", [
    ([("x1 = [-6.0, -1.5]", "x1 = [-1.5, -6.0]")], "x1"),
    ([("x4 = [0.0, 6.0]", 'x4 = "wide"')], "x4"),
    ([("x2 = [-0.8, 0.5]", "x2 = [0.1, 0.5]")], "x2"),  # start design outside the limits
    ([('wheels = ["S1002", "HIT-standin"]', 'wheels = ["S1002", "NOPE"]')], "NOPE"),
    ([("S1002 = 0.25", "S1002 = 2.5")], "S1002"),
    ([("from_mm = 250.0", "from_mm = 460.0")], "band"),
    ([("margin_mm = 10.0", "margin_mm = 10.0\nwidth = 3")], "width"),
    ([("speeds_kmh = [140.0]", "speeds_kmh = [-5]")], "speeds_kmh"),
    ([("\nmax_evals = 60", "\nmax_evalz = 60")], "max_evalz"),
    ([("dy_mm = 0.5", "dy_mm = 0.0")], "grid"),
    ([('start_design = ' + json.dumps(str(OPT / "ref.json")), 'start_design = "missing.json"')], "start_design"),
    ([("[weights]", "[weights\n")], "TOML"),
    ([("peak_margin = 0.03", "peak_margin = 0.9")], "peak_margin"),
    ([('pressure = "nose"', 'pressure = "wing"')], "pressure"),
    ([("max_pressure_ratio = 1.0", "max_pressure_ratio = -1.0")], "max_pressure_ratio"),
    ([('method = "mam"', 'method = "newton"')], "method"),
    ([('noise_margin = 0.0', 'noise_margin = "wide"')], "noise_margin"),
    # in range, not only of the right type: refused when the file is read, before any evaluation
    ([('noise_margin = 0.0', 'noise_margin = -1.0')], "noise_margin"),
    ([('noise_margin = 0.0', 'noise_margin = 0.0\nfit_grow = 0.5')], "fit_grow"),
    ([('method = "mam"', 'method = "cobyla"'), ('noise_margin = 0.0', 'noise_margin = -1.0')],
     "noise_margin"),  # `optimise --method mam` would run this [mam] table
])
def test_problem_file_errors_are_one_line(tmp_path, edit, words):
    from crossgauge.optimise.crossing import load_problem

    p = _write_problem(tmp_path)
    text = p.read_text()
    for a, b in edit:
        assert a in text, a
        text = text.replace(a, b, 1)
    p.write_text(text)
    with pytest.raises(CrossgaugeError) as e:
        load_problem(p)
    msg = str(e.value)
    assert "\n" not in msg and words in msg, msg


def test_missing_problem_file(tmp_path):
    from crossgauge.optimise.crossing import load_problem

    with pytest.raises(CrossgaugeError, match="not found"):
        load_problem(tmp_path / "nope.toml")


def test_shipped_problems_load():
    from crossgauge.optimise.crossing import constraint_names, load_problem

    p1, p2 = load_problem(OPT / "opt1.toml"), load_problem(OPT / "opt2.toml")
    assert p1.band == (250.0, 450.0) and p2.band == (450.0, 650.0)
    assert p1.weights == {"S1002": 0.25, "HIT-standin": 0.75}
    assert p2.grind_parent == str((OPT / "opt1.json").resolve())
    assert "grind" in constraint_names(p2) and "grind" not in constraint_names(p1)


# --------------------------------------------------------------------------- resume
class _FakeEval:
    """A cheap stand-in for evaluate_design (monkeypatched): smooth analytic objective and
    constraints of x; counts calls and can interrupt (KeyboardInterrupt) on call `stop`."""

    def __init__(self, stop=None):
        self.calls, self.stop = 0, stop

    def __call__(self, problem, design, reference=None, keep_results=False):
        from crossgauge.optimise.crossing import constraint_names

        self.calls += 1
        if self.stop is not None and self.calls == self.stop:
            raise KeyboardInterrupt
        x = np.array(design.variables)
        f = 1.0 + 0.05 * (x[0] + 4.0) ** 2 + 0.2 * (x[1] - 0.1) ** 2 + 1e-4 * (x[2] - 35) ** 2 + 0.01 * (x[3] - 2) ** 2
        m = len(constraint_names(problem))
        g = [0.5 + 0.01 * j + 0.05 * x[0] for j in range(m)]
        cases = {f"{w}@{v:g}": {"ks_pressure_mpa": 4000 * f} for w, v in problem.cases}
        out = {"design": design.name, "x": list(x), "objective": f, "wear_ratio": 1.0, "cases": cases, "g": g,
               "constraint_names": constraint_names(problem), "feasible": max(g) <= 1}
        if keep_results:
            T = 50
            xm = np.linspace(-500, 1300, T)
            res = SimpleNamespace(x_mm=xm, normal_force_n=np.full((T, 3), 1e4), x_contact_mm=np.zeros((T, 3)),
                                  pressure_mpa=np.full((T, 3), 1e3 * f), wear_n=np.ones((T, 3)))
            out["_results"] = {t: res for t in cases}
        return out


def _use(monkeypatch, fake):
    """Evaluate designs with `fake` where the run and the objective look the function up."""
    import crossgauge.optimise.crossing as oc
    import crossgauge.optimise.evaluation as ev

    for mod in (oc, ev):
        monkeypatch.setattr(mod, "evaluate_design", fake)


def test_resume_does_not_repeat_evaluations(tmp_path, monkeypatch):
    import crossgauge.optimise.crossing as oc

    p = _write_problem(tmp_path, edit=[("\nmax_evals = 60", "\nmax_evals = 12")])
    # uninterrupted run
    full = _FakeEval()
    _use(monkeypatch, full)
    oc._MEMO.clear()  # the per-process memo would hide repeats
    s_full = oc.optimise_problem(p, tmp_path / "a" / "opt.json", workers=None)
    n = s_full["nfev"]
    assert n == 12 and full.calls == n + 2  # + ref + the optimum re-simulated
    # interrupted after 5 history records (call 1 is the reference)
    cut = _FakeEval(stop=7)
    _use(monkeypatch, cut)
    oc._MEMO.clear()
    with pytest.raises(KeyboardInterrupt):
        oc.optimise_problem(p, tmp_path / "b" / "opt.json", workers=None)
    hist = tmp_path / "b" / "opt.history.jsonl"
    assert len(hist.read_text().splitlines()) == 5
    with pytest.raises(CrossgaugeError, match="resume"):
        oc.optimise_problem(p, tmp_path / "b" / "opt.json", workers=None)
    again = _FakeEval()
    _use(monkeypatch, again)
    oc._MEMO.clear()
    s2 = oc.optimise_problem(p, tmp_path / "b" / "opt.json", workers=None, resume=True)
    assert again.calls == (n - 5) + 2  # nothing in the history is evaluated again
    assert s2["x"] == s_full["x"] and s2["objective"] == s_full["objective"]
    assert hist.read_bytes() == (tmp_path / "a" / "opt.history.jsonl").read_bytes()
    assert (tmp_path / "b" / "opt.json").read_bytes() == (tmp_path / "a" / "opt.json").read_bytes()


def test_peak_margin_adds_one_constraint_per_case(tmp_path):
    from crossgauge.optimise.crossing import constraint_names, load_problem

    plain = load_problem(_write_problem(tmp_path, [("\npeak_margin = 0.03", "")]))
    prob = load_problem(_write_problem(tmp_path))  # opt1.toml: 3 %
    extra = [n for n in constraint_names(prob) if n not in constraint_names(plain)]
    assert prob.peak_margin == 0.03 and plain.peak_margin is None
    assert extra == [f"{w}@140:peak_outside" for w in ("S1002", "HIT-standin")]


def test_progress_line_per_evaluation_and_force_replaces_the_history(tmp_path, monkeypatch):
    import crossgauge.optimise.crossing as oc

    p = _write_problem(tmp_path, edit=[("\nmax_evals = 60", "\nmax_evals = 8")])
    _use(monkeypatch, _FakeEval())
    oc._MEMO.clear()
    lines = []
    s = oc.optimise_problem(p, tmp_path / "opt.json", workers=None, progress=lines.append)
    each = [l for l in lines if re.search(r": evaluation \d+/8: ", l)]
    assert len(each) == s["nfev"] == 8
    assert each[0].startswith("opt1: evaluation 1/8: F0 ") and "best" in each[-1]
    assert all(("feasible" in l) for l in each)
    first = (tmp_path / "opt.history.jsonl").read_bytes()
    with pytest.raises(CrossgaugeError, match="--force"):
        oc.optimise_problem(p, tmp_path / "opt.json", workers=None)
    oc._MEMO.clear()
    oc.optimise_problem(p, tmp_path / "opt.json", workers=None, force=True)
    assert (tmp_path / "opt.history.jsonl").read_bytes() == first


def test_peer_method_resume_gives_the_same_files(tmp_path, monkeypatch):
    # --method cobyqa on the problem file: the same history file, resume without repeats,
    # the same optimum bytes as an uninterrupted run
    import crossgauge.optimise.crossing as oc

    p = _write_problem(tmp_path, edit=[("\nmax_evals = 60", "\nmax_evals = 12")])
    full = _FakeEval()
    _use(monkeypatch, full)
    oc._MEMO.clear()
    s_full = oc.optimise_problem(p, tmp_path / "a" / "opt.json", method="cobyqa")
    assert s_full["nfev"] == 12 and s_full["method"] == "cobyqa" and full.calls == 12 + 2
    hist_a = (tmp_path / "a" / "opt.history.jsonl").read_text().splitlines()
    assert [json.loads(h)["kind"] for h in hist_a[:2]] == ["start", "step"]
    _use(monkeypatch, _FakeEval(stop=7))
    oc._MEMO.clear()
    with pytest.raises(KeyboardInterrupt):
        oc.optimise_problem(p, tmp_path / "b" / "opt.json", method="cobyqa")
    again = _FakeEval()
    _use(monkeypatch, again)
    oc._MEMO.clear()
    oc.optimise_problem(p, tmp_path / "b" / "opt.json", method="cobyqa", resume=True)
    assert again.calls == (12 - 5) + 2
    for f in ("opt.history.jsonl", "opt.json"):
        assert (tmp_path / "b" / f).read_bytes() == (tmp_path / "a" / f).read_bytes()
    # the quadratic fake objective's minimum in x1 is at -4 (inside the side limits):
    # COBYQA moves x1 towards it from ref's -3
    assert abs(s_full["x"][0] + 4.0) < abs(-3.0 + 4.0)


def test_problem_without_method_gets_the_default(tmp_path):
    from crossgauge.optimise.crossing import load_problem
    from crossgauge.optimise.methods import DEFAULT_METHOD

    p = _write_problem(tmp_path, edit=[('method = "mam"', "")])
    assert load_problem(p).method == DEFAULT_METHOD == "cobyla"
    assert load_problem(OPT / "opt1.toml").method == "mam"  # the shipped files keep their path
