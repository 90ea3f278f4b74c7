"""A population over measured wheel profiles (Population.wheel_profiles, predict
--wheel-profiles) with the CONTACT test bank's MiniProf wheels (skipped without it): the
profiles as read agree with the flange dimensions MiniProf wrote into their headers, and
each wheel of a fleet runs on its own profile (its passage is the plain `simulate` of that
file). A few passages on the ideal track: ~0.2 s each once the tables are cached."""

import re

import numpy as np
import pytest

from conftest import REPO
from crossgauge.damage import evaluate
from crossgauge.dynamics import simulate
from crossgauge.errors import CrossgaugeError
from crossgauge.impacts.population import Population, _population_scenario, measured_wheel, run_population
from crossgauge.profiles import read_profile, s1002_profile
from crossgauge.profiles.wheels import flange_parameters

#: test-bank wheels whose MiniProf header gives their own Sd/Sh/qR (key=value lines). The
#: Car7*_0001r.whl and avg_wheel.whl headers all carry one and the same old-format line
#: "32.58 37.11 14.71 (Sd/Sh/qR)" (a flange height of 37 mm on wheels whose flange tips
#: stand 27-28.6 mm above the tread): a template's values, not these wheels'.
HEADER_WHEELS = ["left-wheel-v1-pre-dry.whl", "right-wheel-v1-pre-dry.whl", "whl_left_iter288.whl",
                 "whl_left_iter795.whl"]


def _header_flange(path) -> dict:
    text = path.read_text(encoding="utf-8", errors="replace")
    return {k: float(re.search(rf"^{k}=([-\d.]+)", text, re.M).group(1)) for k in ("Sd", "Sh", "qR")}


def test_flange_parameters_match_the_miniprof_headers(testbank):
    # new S1002: its nominal flange (EN 13715 / EN 15313): Sd 32.5, Sh 28, qR 10.8 mm
    new = flange_parameters(s1002_profile())
    assert (new["sd_mm"], new["sh_mm"], new["qr_mm"]) == pytest.approx((32.5, 28.0, 10.8), abs=0.01)
    # MiniProf computed its header values from its own points; ours come from the
    # profile as read (S = X - 70, F = Y) with the tread height interpolated at S = 0:
    # agreement within 0.2 mm checks the reader's axes and origin on measured wheels
    # (right-wheel's Sh differs most, 0.17 mm)
    for name in HEADER_WHEELS:
        f = testbank / "profiles" / name
        head, got = _header_flange(f), flange_parameters(read_profile(f, kind="wheel"))
        assert got["sd_mm"] == pytest.approx(head["Sd"], abs=0.2), name
        assert got["sh_mm"] == pytest.approx(head["Sh"], abs=0.2), name
        assert got["qr_mm"] == pytest.approx(head["qR"], abs=0.2), name


def test_each_wheel_of_a_fleet_runs_on_its_own_profile(testbank, ref_crossing):
    files = [testbank / "profiles" / n for n in ("Car7216_0001r.whl", "whl_left_iter795.whl")]
    pop = Population(n_wheels=4, wheel_profiles=tuple(map(str, files)), speed_kmh=140.0, speed_sd_kmh=0.0,
                     speed_range_kmh=(140.0, 140.0), lateral_sd_mm=0.0, lateral_max_mm=0.0, track="none", seed=1)
    passages = run_population(ref_crossing, pop, signals=False)
    assert {p.wheel for p in passages} == {"Car7216_0001r", "whl_left_iter795"}
    assert all(p.wear is None for p in passages)
    sc = _population_scenario(None, pop)
    for f in files:
        # the independent path: the file read by the profile reader, one plain simulate
        res = simulate(ref_crossing, read_profile(f, kind="wheel"), speed_kmh=140.0, scenario=sc)
        dmg = evaluate(res)
        landed = np.flatnonzero((res.normal_force_n[:, 1] > 500.0) & (res.x_mm >= -500.0))
        for p in (p for p in passages if p.wheel == f.stem):
            assert p.nose_landing_x_mm == pytest.approx(res.x_mm[landed[0]], abs=1.0)
            assert p.max_nose_pressure_x_mm == pytest.approx(dmg.max_nose_pressure_x_mm, abs=1.0)
            assert p.max_nose_pressure_mpa == pytest.approx(dmg.max_nose_pressure_mpa, rel=0.01)
    # the two wheels differ (a flange 35 mm high, i.e. a tread worn ~7 mm, against 27.7
    # mm): had one profile served both, their landings would coincide
    land = {p.wheel: p.nose_landing_x_mm for p in passages}
    assert abs(land["whl_left_iter795"] - land["Car7216_0001r"]) > 50.0


def test_unusable_wheel_profiles_are_refused(testbank, tmp_path, cli):
    flat = tmp_path / "tread_only.csv"
    flat.write_text("s_mm,f_mm\n-60,0\n0,0\n60,0\n")
    bank = testbank / "profiles"
    for entry, word in ((flat, "flange"), (bank / "circ_r10.prw", "flange"), (bank / "final_clean.prw", "taping line"),
                        (bank / "uic60_true.prr", "not a wheel profile"), (tmp_path / "none.whl", "not found")):
        with pytest.raises(CrossgaugeError, match=word):
            measured_wheel(str(entry))
    twin = tmp_path / "Car7216_0001r.whl"
    twin.write_bytes((bank / "Car7216_0001r.whl").read_bytes())
    with pytest.raises(CrossgaugeError, match="named 'Car7216_0001r'"):
        Population(wheel_profiles=(str(bank / "Car7216_0001r.whl"), str(twin)))
    # the command: one line, exit 2, before anything is simulated or written
    r = cli("predict", str(tmp_path), "--design", str(REPO / "optimisation" / "ref.json"), "--wheel-profiles", str(bank),
            "-o", str(tmp_path / "out"))
    assert r.returncode == 2 and "circ_r10.prw" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_synth_impacts_over_a_fleet_is_located_by_impacts(testbank, tmp_path, cli):
    """synth-impacts --wheel-profiles: every wheel of the recording rolls on a fleet
    profile (the truth names it), and `impacts` finds each wheel's impact within the
    issue's 20 mm of the simulated one."""
    import json

    rec = tmp_path / "fleet.csv.gz"
    r = cli("synth-impacts", str(REPO / "optimisation" / "ref.json"), "--wheels", "4", "--wheel-profiles", "S1002",
            "--wheel-profiles", str(testbank / "profiles" / "Car7216_0001r.whl"), "--seed", "3", "-o", str(rec))
    assert r.returncode == 0, r.stderr
    truth = json.loads((tmp_path / "fleet.csv.gz.truth.json").read_text())
    assert {w["wheel"] for w in truth["wheels"]} <= {"S1002", "Car7216_0001r"} and len(truth["wheels"]) == 4
    r = cli("impacts", str(rec), "-o", str(tmp_path / "an"))
    assert r.returncode == 0, r.stderr
    rows = [ln.split(",") for ln in (tmp_path / "an" / "wheels.csv").read_text().splitlines()]
    col = rows[0].index("x_mm")
    got = sorted(float(row[col]) for row in rows[1:] if row[col])
    want = sorted(w["x_mm"] for w in truth["wheels"])
    assert len(got) == 4 and max(abs(a - b) for a, b in zip(got, want)) <= 20.0, (got, want)
