"""Synthetic impact recordings with truth: `crossgauge synth-impacts`.

Trains of wheels roll over a crossing (a design or a slice set, e.g. a measured crossing);
each wheel's passage is a `simulate` run (crossgauge.impacts.population.run_population:
wheel wear from new S1002 to the HIT stand-in, lateral position), and the recording is
what an ESAH-M-like system would write:

- **Trains.** `TRAINS` gives the axle layouts: "ICM" an intercity EMU of three cars of
  `ICM_CAR_M` m with bogie centres `ICM_BOGIE_CENTRES_M` m and bogie wheelbase
  `ICM_WHEELBASE_M` m (values CHOSEN typical of a Dutch intercity EMU; no drawing of the
  ICM is used), 12 axles a unit. One train runs at one speed (all its wheels' passages at
  that speed); "day" draws trains of one or two units, speeds from the population's
  passenger-speed normal (population.py: 130 ± 10 km/h within 100-140 km/h), gaps between trains, and writes one segment per train
  (a triggered DAQ: `PRE_S` s before the first wheel reaches sensor 1 to `POST_S` s after
  the last left the crossing).
- **Acceleration.** Each passage's crossing acceleration (50 kHz) is counted from
  `SEEN_FROM_MM` (2 m before TP, ramped in over 500 mm; before it the model's moving
  crossing body is the rail under a wheel still far from the nose) to the run's end
  (ramped out over 100 mm), low-pass filtered below 0.4 times the recording's sample rate (the DAQ's
  anti-alias filter) and added at the time its wheel is at TP. The wheels of a train
  add up (a linear track under several wheels: an approximation, the model carries one
  wheelset on its own crossing body).
- **Sensors.** A wheel over an inductive sensor gives a Gaussian pulse in space of
  `PULSE_SIGMA_MM` (a ~70 mm long field at half height) and `PULSE_V` V.
- **Interference.** White noise on every channel, 50 Hz mains, random one-sample spikes
  on the acceleration (EMI from the traction supply), and, with a probability each, a
  sensor pulse missing (`--missing`) or doubled by a bounce `BOUNCE_MM` mm behind it
  (`--doubled`).
- **Quantisation.** Acceleration to 0.1 m/s^2, sensors to 1 mV (a 16-bit DAQ over
  ±3000 m/s^2 and ±30 V): what the file keeps, and what keeps it small.

Truth (``FILE.truth.json`` beside the recording, schema ``crossgauge.impacts-truth/1``):
per wheel its train, axle, times at the sensors, TP and the impact, speed, the true
impact location (the passage's axle x at its largest |acceleration| within the window
the analysis searches, from the wheel's landing on the nose: population.py) and the
places of near-equal second peaks (`NEAR_EQUAL`: there the impact is either), the wheel's
profile and lateral offset; the
injected anomalies; the fatigue summary of the true locations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import CrossgaugeError
from .detect import DetectOptions
from .population import Population
from .recording import Recording, Segment

__all__ = ["SynthOptions", "synth_impacts", "TRAINS", "TRUTH_SCHEMA", "DECIMALS"]

TRUTH_SCHEMA = "crossgauge.impacts-truth/1"
TRAINS = ("ICM", "day")
ICM_CAR_M = 27.0             # m, car length over couplers
ICM_BOGIE_CENTRES_M = 19.0   # m, distance between a car's bogie pivots
ICM_WHEELBASE_M = 2.5        # m, axle spacing in a bogie
ICM_CARS = 3
#: mm from TP: the accelerometer on the nose feels a wheel from here on. The model's
#: crossing body moves with the wheel (population.py), so before the crossing its
#: acceleration is that of the rail under the wheel, which a sensor on the nose does not
#: see; 2 m before TP (CHOSEN: the cast crossing's front, before the wing rails' knuckle,
#: and before the wing-rail impact of worn wheels some 650 mm before TP) the ramp ends.
SEEN_FROM_MM = -2000.0
PULSE_SIGMA_MM = 30.0        # mm, Gaussian sigma of a wheel sensor's pulse in space
PULSE_V = 5.0                # V, pulse height
BOUNCE_MM = 150.0            # mm, a doubled pulse (a bounce) follows its wheel by this distance
SENSOR_MAINS_V = 0.05        # V, 50 Hz pickup on the sensor cables
PRE_S, POST_S = 0.5, 0.3     # s, a triggered segment before the first / after the last wheel
#: a local peak of |acceleration| at least this share of the impact's is a near-equal
#: second impact: the recording's band (anti-alias filter, the analysis' band-pass, noise)
#: changes peak heights by several per cent (on the worn crossing a second peak of
#: 251 m/s^2, 94.5 % of the 266 m/s^2 impact, read as the larger), so which of two such
#: peaks is the largest is not decided by the recording
NEAR_EQUAL = 0.9
#: digits after the point kept (module docstring, quantisation): 0.1 m/s^2, 1 mV
DECIMALS = {"accel_z_ms2": 1, "sensor1": 3, "sensor2": 3}


@dataclass(frozen=True)
class SynthOptions:
    """Parameters of a synthetic recording (module docstring). Lengths mm, rates Hz."""

    train: str = "ICM"
    wheels: int = 12
    sample_rate_hz: float = 10_000.0
    sensor_spacing_mm: float = 1000.0   # below the 2.5 m wheelbase: pulses alternate
    sensor_to_tp_mm: float = 3000.0     # sensor 2 a few metres before TP, as ESAH-M sets up
    # km/h, train speed (day: the mean, spread and range of the trains' speeds): the
    # population's passenger speeds (population.py, from the paper's 130 km/h)
    speed_kmh: float = Population.speed_kmh
    speed_sd_kmh: float = Population.speed_sd_kmh
    speed_range_kmh: tuple = Population.speed_range_kmh
    noise_ms2: float = 2.0              # m/s^2 rms, accelerometer and DAQ noise
    mains_ms2: float = 5.0              # m/s^2 amplitude of 50 Hz pickup on the acceleration
    sensor_noise_v: float = 0.005       # V rms (mV-level noise of a sensor amplifier and DAQ)
    spikes_per_s: float = 2.0           # one-sample spikes on the acceleration
    spike_ms2: float = 300.0            # their largest amplitude, m/s^2
    missing: float = 0.0                # probability a sensor pulse is missing
    doubled: float = 0.0                # probability a sensor pulse is doubled
    seed: int = 0
    # the wheels' profiles: a fleet of measured ones (Population.wheel_profiles, shares
    # wheel_weights) instead of the population's S1002 -> HIT stand-in wear levels
    wheel_profiles: tuple = ()
    wheel_weights: tuple | None = None


def _icm_axles(n: int) -> np.ndarray:
    """m behind the first axle, of n axles in ICM units (module docstring)."""
    car = []
    for b in (0.0, ICM_BOGIE_CENTRES_M):
        car += [b, b + ICM_WHEELBASE_M]
    unit = [c * ICM_CAR_M + a for c in range(ICM_CARS) for a in car]
    units = math.ceil(n / len(unit))
    gap = ICM_CAR_M * ICM_CARS  # coupled units
    axles = [u * gap + a for u in range(units) for a in unit]
    return np.asarray(axles[:n], dtype=float)


def _trains(opt: SynthOptions, rng) -> list[dict]:
    """Trains: speed (km/h), axle offsets (m), start gap (s)."""
    if opt.train == "ICM":
        return [{"speed_kmh": round(opt.speed_kmh, 3), "axles_m": _icm_axles(opt.wheels)}]
    trains, left = [], opt.wheels
    while left > 0:
        n = min(left, 12 * int(rng.integers(1, 3)))
        v = float(np.clip(rng.normal(opt.speed_kmh, opt.speed_sd_kmh), *opt.speed_range_kmh))
        trains.append({"speed_kmh": round(v, 3), "axles_m": _icm_axles(n)})
        left -= n
    return trains


def _taper(x_mm: np.ndarray) -> np.ndarray:
    """Weights of a passage's acceleration in the recording: from 0 at SEEN_FROM_MM - 500 mm
    to 1 at SEEN_FROM_MM (cosine ramp), down again over the run's last 100 mm."""
    up = np.clip((x_mm - (SEEN_FROM_MM - 500.0)) / 500.0, 0.0, 1.0)
    down = np.clip((x_mm[-1] - x_mm) / 100.0, 0.0, 1.0)
    return np.sin(0.5 * np.pi * up) ** 2 * np.sin(0.5 * np.pi * down) ** 2


def _pulses(t, times, v_mm_s, amp, sigma_mm):
    """Sum of Gaussian pulses (in space) of wheels passing a sensor at `times`."""
    s = np.zeros_like(t)
    for tc, v in zip(times, v_mm_s):
        half = 6 * sigma_mm / v  # s, each pulse is added over +-6 sigma only
        a, b = np.searchsorted(t, [tc - half, tc + half])
        s[a:b] += amp * np.exp(-0.5 * ((t[a:b] - tc) * v / sigma_mm) ** 2)
    return s


def _near_equal_peaks(p, window) -> list[float]:
    """x (mm) of the local peaks of |a| other than the impact, within the impact's search
    range (from the nose landing in the window) and at least NEAR_EQUAL of its height,
    more than 20 mm from it."""
    a, x = np.abs(p.accel_m_s2), p.x_mm
    lo = max(window[0], p.nose_landing_x_mm if p.nose_landing_x_mm is not None else -np.inf)
    inside = (x >= lo) & (x <= window[1])
    peak = np.zeros_like(inside)
    peak[1:-1] = (a[1:-1] >= a[:-2]) & (a[1:-1] >= a[2:])
    k = np.flatnonzero(inside & peak & (a >= NEAR_EQUAL * abs(p.peak_accel_m_s2))
                       & (np.abs(x - p.impact_x_mm) > 20.0))
    return [round(float(v), 1) for v in x[k]]


def synth_impacts(crossing, opt: SynthOptions, progress=None, bar=None) -> tuple[Recording, dict]:
    """(recording, truth dict) for a crossing (module docstring). progress(msg), bar(done,
    total) over the passages."""
    from scipy.signal import butter, sosfiltfilt

    from .population import run_population

    if opt.train not in TRAINS:
        raise CrossgaugeError(f"--train {opt.train}: give one of {', '.join(TRAINS)}")
    rng = np.random.default_rng(opt.seed)
    trains = _trains(opt, rng)
    window = DetectOptions().window_mm
    fs = float(opt.sample_rate_hz)
    say = progress or (lambda m: None)
    total = sum(len(tr["axles_m"]) for tr in trains)
    done = 0
    passages = []
    for k, tr in enumerate(trains):
        v = tr["speed_kmh"]
        pop = Population(n_wheels=len(tr["axles_m"]), speed_kmh=v, speed_sd_kmh=0.0,
                         speed_range_kmh=(v, v), seed=opt.seed * 1000 + k,
                         wheel_profiles=opt.wheel_profiles, wheel_weights=opt.wheel_weights)
        say(f"train {k + 1} of {len(trains)}: {len(tr['axles_m'])} wheels at {v:g} km/h")
        inner = (lambda d, n, base=done: bar(base + d, total)) if bar else None
        tr["passages"] = run_population(crossing, pop, progress=inner, window_mm=window)
        tr["population"] = pop.to_dict()
        done += len(tr["axles_m"])
        passages += tr["passages"]
    # anti-alias filter of the DAQ, applied to the 50 kHz passages before sampling
    dt_p = float(passages[0].t_s[1] - passages[0].t_s[0])
    sos = butter(4, 0.4 * fs, btype="lowpass", fs=1.0 / dt_p, output="sos")
    segments, wheels, anomalies = [], [], []
    t_clock = 10.0  # s, the first train's segment starts here (day: gaps between trains)
    for k, tr in enumerate(trains):
        v = tr["speed_kmh"] / 3.6 * 1e3  # mm/s
        axles = tr["axles_m"] * 1e3
        t1 = PRE_S + axles / v
        t2 = t1 + opt.sensor_spacing_mm / v
        t_tp = t2 + opt.sensor_to_tp_mm / v
        dur = float(t_tp[-1] + window[1] / v + POST_S)
        n = int(math.ceil(dur * fs))
        t = np.arange(n) / fs
        z = np.zeros(n)
        for i, p in enumerate(tr["passages"]):
            t0 = float(np.interp(0.0, p.x_mm, p.t_s))
            a = sosfiltfilt(sos, p.accel_m_s2 * _taper(p.x_mm))
            tt = t - (t_tp[i] - t0)
            lo, hi = np.searchsorted(tt, [p.t_s[0], p.t_s[-1]])
            z[lo:hi] += np.interp(tt[lo:hi], p.t_s, a)
            wheels.append({"train": k + 1, "axle": i + 1, "t_sensor1_s": t_clock + t1[i],
                           "t_sensor2_s": t_clock + t2[i], "t_tp_s": t_clock + t_tp[i],
                           "t_impact_s": t_clock + t_tp[i] + p.impact_t_s - t0,
                           "speed_kmh": tr["speed_kmh"], "x_mm": p.impact_x_mm,
                           "peak_accel_ms2": p.peak_accel_m_s2, "wheel": p.wheel, "wear": p.wear,
                           "lateral_offset_mm": p.lateral_offset_mm,
                           "nose_landing_x_mm": p.nose_landing_x_mm,
                           "near_equal_peaks_x_mm": _near_equal_peaks(p, window),
                           "max_nose_pressure_x_mm": p.max_nose_pressure_x_mm})
        sensors = []
        for sensor, times in ((1, t1), (2, t2)):
            keep = rng.random(len(times)) >= opt.missing
            double = rng.random(len(times)) < opt.doubled
            for i in np.flatnonzero(~keep):
                anomalies.append({"kind": "missing pulse", "sensor": sensor, "train": k + 1,
                                  "axle": int(i + 1), "t_s": t_clock + float(times[i])})
            for i in np.flatnonzero(double & keep):
                anomalies.append({"kind": "doubled pulse", "sensor": sensor, "train": k + 1,
                                  "axle": int(i + 1), "t_s": t_clock + float(times[i])})
            at = np.concatenate([times[keep], times[double & keep] + BOUNCE_MM / v])
            sensors.append(_pulses(t, at, np.full(len(at), v), PULSE_V, PULSE_SIGMA_MM)
                           + SENSOR_MAINS_V * np.sin(2 * np.pi * 50.0 * (t + t_clock))
                           + rng.normal(0.0, opt.sensor_noise_v, n))
        z += opt.noise_ms2 * rng.normal(0.0, 1.0, n)
        z += opt.mains_ms2 * np.sin(2 * np.pi * 50.0 * (t + t_clock))
        n_spikes = rng.poisson(opt.spikes_per_s * dur)
        where = rng.integers(0, n, n_spikes)
        z[where] += rng.uniform(-opt.spike_ms2, opt.spike_ms2, n_spikes)
        segments.append(Segment(t_clock, np.round(z, DECIMALS["accel_z_ms2"]),
                                np.round(sensors[0], DECIMALS["sensor1"]),
                                np.round(sensors[1], DECIMALS["sensor2"])))
        t_clock += dur + float(rng.uniform(60.0, 900.0)) if opt.train == "day" else dur
    rec = Recording(fs, opt.sensor_spacing_mm, opt.sensor_to_tp_mm, segments,
                    notes={"generator": "crossgauge synth-impacts", "crossing": str(getattr(crossing, "name", ""))})
    from . import fatigue

    xs = [w["x_mm"] for w in wheels]
    truth = {"schema": TRUTH_SCHEMA, "options": {**opt.__dict__},
             "crossing": {"name": str(getattr(crossing, "name", "")),
                          "hash": str(getattr(crossing, "hash", ""))},
             "window_mm": list(window),
             "trains": [{"train": k + 1, "speed_kmh": tr["speed_kmh"], "wheels": len(tr["axles_m"]),
                         "axles_m": [round(float(a), 3) for a in tr["axles_m"]],
                         "population": tr["population"]} for k, tr in enumerate(trains)],
             "wheels": wheels, "anomalies": sorted(anomalies, key=lambda a: a["t_s"]),
             "summary": fatigue.summary(xs)}
    return rec, truth
