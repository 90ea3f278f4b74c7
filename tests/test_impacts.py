"""Impact recordings: formats, wheels, speeds, impacts, the report and the synthetic recordings.

Outside truths: recordings written by the DAQ libraries' own writers (npTDMS TdmsWriter,
h5py) with NI-style channel names; analytic signals (Gaussian sensor pulses of known
times, damped-sine impacts at known locations, a train braking at a known rate) beside
noise, 50 Hz mains and spikes; and the shipped synthetic recordings, whose truth is each
simulated passage's acceleration peak (crossgauge.impacts.population), written before the
analysis looked at the recording.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from conftest import REPO
from crossgauge.impacts import fatigue
from crossgauge.impacts.detect import DetectOptions, detect_pulses, detect_wheels
from crossgauge.impacts.recording import (Recording, RecordingError, Segment, read_recording,
                                          write_recording)

SPACING, TO_TP = 1000.0, 3000.0  # mm
SAMPLES = REPO / "samples" / "impacts"


def analytic(fs=10_000.0, speeds_kmh=140.0, axles_m=(0, 2.5, 19, 21.5, 27, 29.5, 46, 48.5),
             x_mm=None, drop=(), bounce=(), seed=0, spikes=20, mains=5.0, noise=2.0):
    """A recording of one train: wheel k at speeds_kmh[k] (constant while it crosses the
    instrumented stretch), its impact a 450 Hz damped sine peaking at x_mm[k] from TP.
    drop: (sensor, wheel) pulses left out; bounce: (sensor, wheel) pulses doubled 150 mm
    behind. Returns (recording, true x_mm, true speeds)."""
    rng = np.random.default_rng(seed)
    n_w = len(axles_m)
    x_mm = rng.uniform(250.0, 650.0, n_w) if x_mm is None else np.asarray(x_mm, float)
    speeds_kmh = np.broadcast_to(np.asarray(speeds_kmh, float), n_w)
    v = speeds_kmh / 3.6 * 1e3  # mm/s
    # wheel k reaches sensor 1 at t1[k]: its axle offset over its own speed (a braking
    # train: each wheel is slower than the one before)
    t1 = 0.3 + np.asarray(axles_m) * 1e3 / v
    t2, t_tp = t1 + SPACING / v, t1 + (SPACING + TO_TP) / v
    dur = t_tp[-1] + 1500.0 / v[-1] + 0.2
    t = np.arange(int(dur * fs)) / fs
    z = noise * rng.normal(size=t.size) + mains * np.sin(2 * np.pi * 50 * t)
    f0, tau = 450.0, 0.004  # Hz, s: a ringing nose
    for k in range(n_w):
        tp = t_tp[k] + x_mm[k] / v[k]
        u = t - tp
        # cos burst symmetric in |u|: its largest |a| is at u = 0, the impact
        z += np.where(np.abs(u) < 0.05, -800.0 * np.exp(-np.abs(u) / tau) * np.cos(2 * np.pi * f0 * u), 0)
    z[rng.integers(0, t.size, spikes)] += rng.uniform(-300, 300, spikes)
    sens = []
    for s, times in ((1, t1), (2, t2)):
        sig = 0.02 * rng.normal(size=t.size)
        for k in range(n_w):
            for at, on in ((times[k], (s, k) not in drop), (times[k] + 150.0 / v[k], (s, k) in bounce)):
                if on:
                    sig += 5.0 * np.exp(-0.5 * ((t - at) * v[k] / 30.0) ** 2)
        sens.append(sig)
    rec = Recording(fs, SPACING, TO_TP, [Segment(0.0, z, sens[0], sens[1])], source="analytic")
    return rec, x_mm, speeds_kmh


# ---------------------------------------------------------------------------- formats
@pytest.fixture(scope="module")
def small():
    rec, x, v = analytic(fs=20_000.0, axles_m=(0, 2.5, 19, 21.5), seed=3)
    # also the lateral and longitudinal channels, so every column goes through every format
    s = rec.segments[0]
    s.accel_y_ms2 = 0.3 * s.accel_z_ms2
    s.accel_x_ms2 = -0.1 * s.accel_z_ms2
    return rec


def _same(a: Recording, b: Recording):
    assert a.sample_rate_hz == pytest.approx(b.sample_rate_hz, rel=1e-9)
    assert (a.sensor_spacing_mm, a.sensor_to_tp_mm) == (b.sensor_spacing_mm, b.sensor_to_tp_mm)
    assert len(a.segments) == len(b.segments)
    for sa, sb in zip(a.segments, b.segments):
        assert sa.t0_s == pytest.approx(sb.t0_s, abs=1e-7)
        for c in ("accel_z_ms2", "accel_y_ms2", "accel_x_ms2", "sensor1", "sensor2"):
            # CSV keeps 6 significant digits, float32 about 7
            np.testing.assert_allclose(sa.channel(c), sb.channel(c), rtol=2e-6, atol=1e-5 * np.abs(sb.channel(c)).max())


def test_daq_library_files_read_the_same_as_their_csv(tmp_path, small):
    """TDMS written by npTDMS's own TdmsWriter (NI channel names "Accel Z", "Sensor 1",
    wf_increment) and HDF5 written by h5py read as the CSV of the same samples."""
    import h5py
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    write_recording(small, tmp_path / "r.csv")
    csv_rec = read_recording(tmp_path / "r.csv")
    text = (tmp_path / "r.csv").read_text().splitlines()
    assert text[1] == "# sample_rate_hz=20000"
    assert "t_s,accel_z_ms2,accel_y_ms2,accel_x_ms2,sensor1,sensor2" in text
    s = small.segments[0]
    names = {"Accel Z": s.accel_z_ms2, "Accel Y": s.accel_y_ms2, "Accel X": s.accel_x_ms2,
             "Sensor 1": s.sensor1, "Sensor 2": s.sensor2}
    with TdmsWriter(str(tmp_path / "r.tdms")) as w:
        w.write_segment([RootObject(properties={"sensor_spacing_mm": SPACING, "sensor_to_tp_mm": TO_TP}),
                         GroupObject("Measurement")]
                        + [ChannelObject("Measurement", n, a, properties={"wf_increment": 1 / 20_000.0,
                                                                          "unit_string": "m/s^2"})
                           for n, a in names.items()])
    with h5py.File(tmp_path / "r.h5", "w") as f:
        f.attrs.update({"sample_rate_hz": 20_000.0, "sensor_spacing_mm": SPACING, "sensor_to_tp_mm": TO_TP})
        for n, a in names.items():
            f.create_dataset(n.lower().replace(" ", "_") + ("_ms2" if "accel" in n.lower() else ""),
                             data=a, compression="gzip")
    for other in ("r.tdms", "r.h5"):
        _same(read_recording(tmp_path / other), csv_rec)
    a, b = detect_wheels(csv_rec), detect_wheels(read_recording(tmp_path / "r.tdms"))
    np.testing.assert_allclose(a.x_mm, b.x_mm, atol=0.05)


def test_our_writers_round_trip_segments(tmp_path, small):
    two = Recording(small.sample_rate_hz, SPACING, TO_TP,
                    [small.segments[0], Segment(100.0, *(small.segments[0].channel(c)[:5000]
                                                          for c in ("accel_z_ms2", "sensor1", "sensor2")))])
    for name in ("r.csv.gz", "r.tdms", "r.h5"):
        write_recording(two, tmp_path / name)
        back = read_recording(tmp_path / name)
        assert [len(s) for s in back.segments] == [len(s) for s in two.segments]
        assert back.segments[1].t0_s == pytest.approx(100.0)
        np.testing.assert_allclose(back.segments[1].sensor1, two.segments[1].sensor1, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("body, word", [
    ("t_s,accel_z_ms2,sensor1\n0,1,2\n", "sensor2"),
    ("# sample_rate_hz=10000\n# sensor_spacing_mm=1000\nt_s,accel_z_ms2,sensor1,sensor2\n0,0,0,0\n", "sensor_to_tp_mm"),
    ("# sample_rate_hz=1000\n# sensor_spacing_mm=1000\n# sensor_to_tp_mm=1\naccel_z_ms2,sensor1,sensor2\n0,0,0\n", "5-50 kHz"),
    ("# sample_rate_hz=10000\n# sensor_spacing_mm=1000\n# sensor_to_tp_mm=1\naccel_z_ms2,sensor1,sensor2\n0,x,0\n", "numbers"),
    ("", "no column header"),
    ("# only a comment\n\n", "no column header"),
    ("# sample_rate_hz=10000\n# sensor_spacing_mm=1000\n# sensor_to_tp_mm=1\naccel_z_ms2,sensor1,sensor2\n", "no samples"),
    # 5 kHz steps under a 2 kHz header: the disagreement, not "steps back" at every row
    ("# sample_rate_hz=2000\n# sensor_spacing_mm=1000\n# sensor_to_tp_mm=1\nt_s,accel_z_ms2,sensor1,sensor2\n"
     + "".join(f"{k * 2e-4:.4f},0,0,0\n" for k in range(10)), "disagree with sample_rate_hz 2000"),
])
def test_bad_csv_names_the_problem(tmp_path, body, word):
    p = tmp_path / "bad.csv"
    p.write_text(body)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's own warnings are not the user's message
        with pytest.raises(RecordingError, match=word):
            read_recording(p)


def test_a_file_that_is_not_tdms_is_named_so(tmp_path):
    p = tmp_path / "r.tdms"
    p.write_bytes(b"not a tdms file")
    with pytest.raises(RecordingError, match="not a TDMS file"):
        read_recording(p)


# ----------------------------------------------------------------------- the analysis
@pytest.mark.parametrize("fs, mains", [(5_000.0, 5.0), (10_000.0, 200.0), (50_000.0, 5.0)])
def test_impacts_located_and_speeds_against_analytic_truth(fs, mains):
    """Also with 200 m/s^2 of 50 Hz mains (a quarter of the impacts): the notch takes it out
    (without it the largest error was 43 mm)."""
    rec, x, v = analytic(fs=fs, seed=int(fs), mains=mains)
    w = detect_wheels(rec)
    assert len(w) == 8 and not w.anomalies
    assert np.abs(w.speed_kmh / v - 1).max() < 0.01
    assert np.abs(w.x_mm - x).max() < 20.0
    assert list(w.axle) == list(range(1, 9)) and set(w.train) == {1}
    assert not w.trains[0]["speed_change"]


def test_braking_train_is_flagged_and_still_located():
    """Each wheel 2 km/h slower than the one before (14 km/h over the train): the train is
    flagged, every wheel's speed and impact still match."""
    speeds = 140.0 - 2.0 * np.arange(8)
    rec, x, v = analytic(speeds_kmh=speeds, seed=5)
    w = detect_wheels(rec)
    assert w.trains[0]["speed_change"] and all("speed change" in f for f in w.flag)
    assert w.trains[0]["speed_first_kmh"] == pytest.approx(140.0, rel=0.01)
    assert w.trains[0]["speed_last_kmh"] == pytest.approx(126.0, rel=0.01)
    assert np.abs(w.x_mm - x).max() < 20.0


def test_missing_and_doubled_pulses_are_reported_and_the_wheels_kept():
    drop, bounce = {(2, 0), (1, 5)}, {(1, 2), (2, 6)}
    rec, x, v = analytic(drop=drop, bounce=bounce, seed=7)
    w = detect_wheels(rec)
    assert len(w) == 8 and list(w.axle) == list(range(1, 9))
    kinds = sorted((a["kind"], a["sensor"]) for a in w.anomalies)
    assert kinds == [("doubled pulse", 1), ("doubled pulse", 2), ("missing pulse", 1), ("missing pulse", 2)]
    assert "missing at sensor 2" in w.flag[0] and "missing at sensor 1" in w.flag[5]
    assert w.pulses == {"sensor1": 8, "sensor2": 8}  # 8 wheels, one missing and one doubled each
    assert np.abs(w.x_mm - x).max() < 20.0
    assert np.abs(w.speed_kmh / v - 1).max() < 0.01


def test_pulses_missing_on_opposite_sensors_of_neighbours_are_two_wheels():
    """Wheel 4's sensor-2 pulse and wheel 5's sensor-1 pulse missing: wheel 4's sensor 1
    and wheel 5's sensor 2 are not one wheel (its lag would be an axle spacing longer, a
    speed of ~40 km/h in a 140 km/h train) but two, each missing a pulse."""
    rec, x, v = analytic(drop={(2, 4), (1, 5)}, seed=9)
    w = detect_wheels(rec)
    assert len(w) == 8 and list(w.axle) == list(range(1, 9))
    assert "missing at sensor 2" in w.flag[4] and "missing at sensor 1" in w.flag[5]
    assert sorted((a["kind"], a["sensor"]) for a in w.anomalies) == [("missing pulse", 1), ("missing pulse", 2)]
    assert not w.trains[0]["speed_change"]
    assert np.abs(w.x_mm - x).max() < 20.0
    assert np.abs(w.speed_kmh / v - 1).max() < 0.01


def test_a_wheel_missed_by_both_sensors_leaves_its_bogie_partner_reported():
    """Wheel 4 (0-based 3, 21.5 m) loses both pulses: 7 wheels, and wheel 3 (19 m), the
    other axle of its bogie, is reported as without a partner; no other axle is."""
    rec, x, v = analytic(drop={(1, 3), (2, 3)}, seed=10)
    w = detect_wheels(rec)
    assert len(w) == 7
    alone = [a for a in w.anomalies if a["kind"] == "axle without a bogie partner"]
    assert len(alone) == 1 and alone[0]["t_s"] == pytest.approx(w.t_sensor2_s[2])
    assert len(w.anomalies) == 1
    assert not detect_wheels(rec, DetectOptions(bogie_wheelbase_m=0.0)).anomalies


def test_train_in_the_trailing_direction_is_flagged():
    """Sensor 2 passed first (the sensors swapped): the pairs' lags change with the axle
    spacing, and the train is flagged, not reported as a steady one."""
    rec, _, _ = analytic(seed=2)
    s = rec.segments[0]
    s.sensor1, s.sensor2 = s.sensor2, s.sensor1
    w = detect_wheels(rec)
    assert all(t["speed_change"] for t in w.trains)


def test_pulse_times_and_width_of_a_gaussian():
    fs, sigma_s = 10_000.0, 0.001
    t = np.arange(2000) / fs
    s = 3.0 * np.exp(-0.5 * ((t - 0.07123) / sigma_s) ** 2) + 0.5
    times, widths = detect_pulses(s, fs)
    assert times == pytest.approx([0.07123], abs=2e-6)
    assert widths == pytest.approx([2 * np.sqrt(2 * np.log(2)) * sigma_s], rel=0.01)  # FWHM
    assert detect_pulses(np.zeros(100) + 0.01 * np.sin(np.arange(100)), fs)[0].size == 0


def test_no_wheels_is_an_error():
    rng = np.random.default_rng(0)
    rec = Recording(10_000.0, SPACING, TO_TP, [Segment(0.0, rng.normal(size=5000), rng.normal(size=5000) * 0.01,
                                                        rng.normal(size=5000) * 0.01)], source="quiet.csv")
    with pytest.raises(RecordingError, match="no wheels"):
        detect_wheels(rec)


# -------------------------------------------------------------------- shipped samples
@pytest.mark.parametrize("name", ["train_icm.csv.gz", "day.h5", "worn_icm.csv.gz"])
def test_shipped_synthetic_recordings_against_their_truth(name):
    """Every wheel's impact within 20 mm of the simulated truth (or, where the passage has
    a second peak within 10 % of its impact's height, of that peak: the truth's
    near_equal_peaks_x_mm), the fatigue area's ends within 30 mm, speeds within 1 %, the
    injected missing and doubled pulses found."""
    rec = read_recording(SAMPLES / name)
    truth = json.loads((SAMPLES / (name + ".truth.json")).read_text())
    w = detect_wheels(rec, DetectOptions(window_mm=tuple(truth["window_mm"])))
    tw = sorted(truth["wheels"], key=lambda t: t["t_sensor2_s"])
    assert len(w) == len(tw)
    x_true = np.array([t["x_mm"] for t in tw])
    v_true = np.array([t["speed_kmh"] for t in tw])
    err = np.array([min(abs(x - c) for c in [t["x_mm"], *t["near_equal_peaks_x_mm"]])
                    for x, t in zip(w.x_mm, tw)])
    assert err.max() < 20.0, f"largest error {err.max():.1f} mm"
    clear = np.array([not t["near_equal_peaks_x_mm"] for t in tw])
    assert clear.mean() > 0.9  # near-equal double impacts are the exception
    assert np.abs(w.speed_kmh / v_true - 1).max() < 0.01
    lo, hi = fatigue.fatigue_area(w.x_mm)
    tlo, thi = fatigue.fatigue_area(x_true)
    assert abs(lo - tlo) < 30.0 and abs(hi - thi) < 30.0
    got = sorted((a["kind"], a["sensor"], a["t_s"]) for a in w.anomalies)
    want = sorted((a["kind"], a["sensor"], a["t_s"]) for a in truth["anomalies"])
    assert [g[:2] for g in got] == [t[:2] for t in want]
    # a doubled pulse is reported at the dropped pulse (150 mm behind: ~4 ms), a missing one
    # at the time the other sensor and the neighbours' lag give
    assert max(abs(g[2] - t[2]) for g, t in zip(got, want)) < 0.01
    assert len(w.trains) == len(truth["trains"])


# ---------------------------------------------------------------------------- command
def test_impacts_command_compares_recordings_and_is_repeatable(tmp_path, cli):
    before, x1, _ = analytic(x_mm=np.full(8, 550.0) + np.arange(8), seed=11)
    after, x2, _ = analytic(x_mm=np.linspace(400, 700, 8), seed=12)
    write_recording(before, tmp_path / "before.csv")
    write_recording(after, tmp_path / "after.h5")
    args = ["impacts", tmp_path / "before.csv", tmp_path / "after.h5", "--range", "500", "600"]
    r = cli(*args, "-o", tmp_path / "a")
    assert r.returncode == 0, r.stderr
    assert cli(*args, "-o", tmp_path / "b").returncode == 0
    for f in ("report.json", "wheels.csv", "report.html", "histograms.png"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    rep = json.loads((tmp_path / "a" / "report.json").read_text())
    b, a = rep["recordings"]
    assert b["summary"]["share_within"]["share"] == 1.0
    # after: the impacts 400..700 mm, 43 mm apart; the nearest to before's area (550-557 mm)
    # are 529 and 571 mm: none inside it (the paper's Figure 9: 30 % of 496 wheels)
    assert a["share_in_first_fatigue_area"] == 0.0
    rows = (tmp_path / "a" / "wheels.csv").read_text().splitlines()
    assert rows[0].startswith("recording,train,axle") and len(rows) == 17
    page = (tmp_path / "a" / "report.html").read_text()
    assert "data:image/png;base64," in page and "before.csv" in page and "after.h5" in page


def test_impacts_command_exit_2_for_unreadable_or_empty(tmp_path, cli):
    (tmp_path / "junk.h5").write_bytes(b"not hdf5")
    r = cli("impacts", tmp_path / "junk.h5", "-o", tmp_path / "o")
    assert r.returncode == 2 and "HDF5" in r.stderr and not (tmp_path / "o").exists()
    rng = np.random.default_rng(1)
    quiet = Recording(10_000.0, SPACING, TO_TP, [Segment(0.0, rng.normal(size=3000), np.zeros(3000),
                                                          np.zeros(3000))])
    write_recording(quiet, tmp_path / "quiet.csv")
    r = cli("impacts", tmp_path / "quiet.csv", "-o", tmp_path / "o")
    assert r.returncode == 2 and "no wheels" in r.stderr and not (tmp_path / "o").exists()


def test_synth_two_wheels_match_their_simulated_truth_and_repeat(tmp_path, ref_crossing):
    """Two simulated passages (an ICM bogie) with missing and doubled pulses: it reads back,
    its impacts sit within 20 mm of the passages' acceleration peaks, same seed same bytes."""
    from crossgauge.impacts.synth import DECIMALS, SynthOptions, _icm_axles, synth_impacts

    # the ICM layout: bogie wheelbase 2.5 m, bogie centres 19 m, cars 27 m
    assert list(_icm_axles(6)) == [0.0, 2.5, 19.0, 21.5, 27.0, 29.5]
    opt = SynthOptions(wheels=2, missing=0.5, doubled=0.5, seed=4)
    rec, truth = synth_impacts(ref_crossing, opt)
    assert truth["anomalies"] and len(truth["wheels"]) == 2
    write_recording(rec, tmp_path / "a.h5", DECIMALS)
    write_recording(synth_impacts(ref_crossing, opt)[0], tmp_path / "b.h5", DECIMALS)
    assert (tmp_path / "a.h5").read_bytes() == (tmp_path / "b.h5").read_bytes()
    w = detect_wheels(read_recording(tmp_path / "a.h5"))
    x_true = [t["x_mm"] for t in sorted(truth["wheels"], key=lambda t: t["t_sensor2_s"])]
    assert np.abs(w.x_mm - x_true).max() < 20.0
    assert len(w.anomalies) == len(truth["anomalies"])
