"""Wheels, speeds and impacts from an impact recording (the paper's ESAH-M method).

Each wheel passes sensor 1, then sensor 2 (``sensor_spacing_mm`` further), then TP
(``sensor_to_tp_mm`` beyond sensor 2), then rolls over the nose. Per wheel:

1. **Pulses.** A sensor channel is high while a wheel is over it. Its idle level is the
   channel's median and its pulse level the median height of the pulses (a few taller
   ones or spikes do not set it); a pulse starts above 60 % of that span and ends
   below 40 % (hysteresis: noise at the threshold does not chop a pulse), and its time is
   the midpoint of the two 50 % crossings (linearly interpolated between samples, so the
   time does not depend on the threshold for a symmetric pulse). Pulses shorter than
   ``min_pulse_ms`` are interference, not wheels.
2. **Pairs.** The sensors are closer together than any two axles of a train (the setup's
   condition: ``sensor_spacing_mm`` below the shortest axle spacing, about 1.8 m on
   passenger and freight bogies), so the pulses alternate 1, 2, 1, 2: a sensor-1 pulse and
   the next sensor-2 pulse before the next sensor-1 pulse are one wheel, if the lag gives a
   speed within ``speed_range_kmh``. Speed v = spacing / lag.
3. **Missing and doubled pulses.** A pair whose lag is far longer than its neighbours'
   (``cross_pair_ratio``) joins two wheels' pulses, each wheel missing one: both are
   unpaired. Two pulses of one sensor closer together than
   ``doubled_fraction`` of the local sensor-to-sensor lag cannot be two wheels (two wheels
   are at least an axle spacing apart, longer than the sensor spacing): the later is a
   doubled pulse (a bounce, a second flange peak) and is dropped. A pulse with no partner
   on the other sensor is a wheel the other sensor missed: its time there is taken from
   the lag of the neighbouring wheels (interpolated), and its speed with it. Both are
   reported with the time and sensor.
   The method is for facing traffic: a train in the trailing direction passes sensor 2
   first, its pairs come out with lags that change from axle to axle, and it is flagged
   as changing speed (step 4).
4. **Trains.** Consecutive wheels more than ``train_gap_m`` apart (time gap times speed)
   belong to different trains (the longest gap inside a train, between the bogies of one
   coach, is under 20 m); axles are numbered from 1 in each train. A train whose wheels'
   speeds span more than ``speed_change_tol`` of their median changed speed over the
   sensors (braking, accelerating); it is flagged. An axle with no other of its train
   within ``bogie_wheelbase_m`` is reported as without a bogie partner: a wheel both
   sensors missed leaves its bogie partner alone (or the train has two-axle wagons).
5. **Impact.** The vertical acceleration is band-pass filtered (``band_hz``, zero-phase
   Butterworth: no delay, so no shift of the located peak; the low edge removes gravity
   and drift, a notch the mains, the high edge the single-sample spikes of interference). In the
   window where the wheel is on the crossing (``window_mm`` from TP, at the wheel's speed)
   the largest |filtered acceleration| is the impact (sub-sample time by a parabola
   through the peak and its neighbours) and its location x = v (t_peak - t_sensor2) -
   sensor_to_tp, mm from TP.

Everything is vectorised over samples and wheels (numpy/scipy; the only Python loops are
over segments and over chunks of wheels).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from .recording import Recording, RecordingError, Segment

__all__ = ["DetectOptions", "Wheels", "detect_pulses", "detect_wheels"]


@dataclass(frozen=True)
class DetectOptions:
    """Parameters of the detection (see the module docstring for their use)."""

    #: Hz, band-pass of the impact channel: 20 Hz takes out the accelerometer's offset and
    #: drift but keeps the crossing's response to a wheel (the P2 resonance, 50-100 Hz: the
    #: simulated crossing rings at 65 Hz, and a high-pass at 80 Hz moved the peak of 2 of
    #: 24 wheels on a worn crossing to a second, lower-frequency impact 240 mm away);
    #: 2000 Hz keeps the P1 and rail resonances (up to ~1 kHz), is below the Nyquist
    #: frequency of the slowest DAQ (5 kHz sampling) and takes out single-sample spikes.
    band_hz: tuple = (20.0, 2000.0)
    #: Hz, mains frequency notched out (0: none; 60 in North America); Q 10: a 5 Hz wide notch.
    mains_hz: float = 50.0
    mains_q: float = 10.0
    #: Butterworth order of the band-pass (applied forward and backward: twice this).
    filter_order: int = 2
    #: mm from TP: the wheel is on the crossing (wing rail to nose transition and the first
    #: nose contact) from TP to 1.2 m past it for 1:9 to 1:15 crossings; 1.2 m is shorter than
    #: the shortest axle spacing, so two wheels' windows never overlap.
    window_mm: tuple = (0.0, 1200.0)
    #: a train whose wheel speeds span more than this share of their median changed speed
    #: (2 %: ten times the spread of the sensor-pair estimate at 10 kHz).
    speed_change_tol: float = 0.02
    #: km/h, speeds a sensor pair may give; a lag outside is not one wheel.
    speed_range_kmh: tuple = (2.0, 400.0)
    #: m, a gap between wheels longer than this separates trains.
    train_gap_m: float = 40.0
    #: m, the longest bogie wheelbase (passenger bogies 2.5-2.8 m, Y25 freight 1.8 m,
    #: locomotives 2.6-3.0 m; the nearest axles of two coupled cars are 5 m or more apart):
    #: an axle with no other within it is reported (its partner missed by both sensors,
    #: or a two-axle wagon). 0: not checked.
    bogie_wheelbase_m: float = 3.5
    #: same-sensor pulses closer than this share of the sensor-to-sensor lag are one wheel.
    doubled_fraction: float = 0.5
    #: a pair whose lag exceeds this many times its neighbours' is two wheels' pulses
    #: (`_cross_paired`): 1.8 sits between a train's axle-to-axle speed change (< 1 %) and
    #: the more than 2 times of a cross pairing.
    cross_pair_ratio: float = 1.8
    #: ms, shorter pulses are interference: a wheel at 400 km/h over the ~60 mm long field of
    #: an inductive wheel sensor gives 0.5 ms.
    min_pulse_ms: float = 0.3


@dataclass
class Wheels:
    """Per wheel arrays (n,), in time order. Times s (the recording's clock), speed km/h,
    location mm from TP, acceleration m/s^2. `x_mm` NaN where no impact was located.

    flag: "" or a ';'-joined list of: "missing at sensor 1", "missing at sensor 2"
    (the pulse on that sensor is missing: time and speed from the neighbouring wheels),
    "window outside recording" (the recording ends before the wheel left the crossing),
    "speed change" (its train changed speed)."""

    t_sensor1_s: np.ndarray
    t_sensor2_s: np.ndarray
    t_tp_s: np.ndarray
    t_impact_s: np.ndarray
    speed_kmh: np.ndarray
    x_mm: np.ndarray
    peak_ms2: np.ndarray
    train: np.ndarray
    axle: np.ndarray
    flag: list
    anomalies: list = field(default_factory=list)  # dicts: kind, sensor, t_s
    trains: list = field(default_factory=list)     # dicts per train
    pulses: dict = field(default_factory=dict)     # pulses counted per sensor: sensor1, sensor2

    def __len__(self) -> int:
        return len(self.t_tp_s)


# ----------------------------------------------------------------------------- pulses
def _high_runs(s: np.ndarray, on: float, off: float):
    """(starts, ends) of the runs where s is high with hysteresis: high from the first
    sample above `on` to the first below `off` (ends exclusive). Runs cut by the start or
    the end of s are dropped (not whole pulses)."""
    ev = np.where(s > on, 1, np.where(s < off, -1, 0)).astype(np.int8)
    ev[0] = 1 if s[0] > 0.5 * (on + off) else -1
    last = np.where(ev != 0, np.arange(len(s)), 0)
    np.maximum.accumulate(last, out=last)
    high = ev[last] == 1
    d = np.diff(high.astype(np.int8))
    starts = np.flatnonzero(d == 1) + 1
    ends = np.flatnonzero(d == -1) + 1
    if high[0]:
        ends = ends[1:]
    return starts[: len(ends)], ends


def detect_pulses(s: np.ndarray, fs: float, min_pulse_ms: float = DetectOptions.min_pulse_ms):
    """Pulse times of one sensor channel (module docstring, step 1).

    s : (n,) samples. fs : Hz. Returns (times (k,) s from the first sample, widths (k,) s).
    No pulses (a flat channel, noise only) gives empty arrays.

    The pulse level is the median height of the candidate pulses (runs above a quarter of
    the channel's span, at least 10 noise sigma above idle): a few taller pulses (two
    overlapping, a different wheel) or spikes do not move it."""
    s = np.asarray(s, dtype=np.float64)
    empty = np.zeros(0), np.zeros(0)
    if len(s) < 3:
        return empty
    idle = float(np.median(s))
    noise = 1.4826 * float(np.median(np.abs(s - idle)))
    # largest value held for 3 samples: a one- or two-sample spike does not count
    top = float(np.minimum(np.minimum(s[:-2], s[1:-1]), s[2:]).max()) - idle
    # a pulse stands out of the idle noise by far (an inductive sensor gives volts over mV)
    if not top > max(10.0 * noise, 1e-12):
        return empty
    low = max(0.25 * top, 10.0 * noise)
    a, b = _high_runs(s, idle + low, idle + 0.8 * low)
    if not len(a):
        return empty
    heights = np.maximum.reduceat(s, np.ravel(np.column_stack([a, b]))[:-1])[::2] - idle
    span = float(np.median(heights))
    on, off, mid = idle + 0.6 * span, idle + 0.4 * span, idle + 0.5 * span
    starts, ends = _high_runs(s, on, off)
    if not len(starts):
        return empty
    # 50 % crossings: the last up-crossing at or before a start, the last down-crossing
    # before an end
    up = np.flatnonzero((s[:-1] < mid) & (s[1:] >= mid))
    down = np.flatnonzero((s[:-1] >= mid) & (s[1:] < mid))
    iu = up[np.clip(np.searchsorted(up, starts, "right") - 1, 0, None)]
    idn = down[np.clip(np.searchsorted(down, ends, "left") - 1, 0, None)]
    tu = iu + (mid - s[iu]) / (s[iu + 1] - s[iu])
    td = idn + (s[idn] - mid) / (s[idn] - s[idn + 1])
    width = (td - tu) / fs
    keep = width >= min_pulse_ms * 1e-3
    return (0.5 * (tu + td) / fs)[keep], width[keep]


# ------------------------------------------------------------------------------ pairs
def _pair(t1: np.ndarray, t2: np.ndarray, lag_lo: float, lag_hi: float):
    """Indices (i1, i2) of alternating sensor-1 / sensor-2 pulses within the lag range."""
    if not len(t1) or not len(t2):
        return np.zeros(0, int), np.zeros(0, int)
    j = np.searchsorted(t2, t1, "right")
    ok = j < len(t2)
    jj = np.minimum(j, len(t2) - 1)
    lag = t2[jj] - t1
    nxt = np.append(t1[1:], np.inf)
    ok &= (lag >= lag_lo) & (lag <= lag_hi) & (t2[jj] < nxt)
    return np.flatnonzero(ok), jj[ok]


def _doubled(t: np.ndarray, lag_at) -> np.ndarray:
    """Boolean mask of pulses that follow the previous one of the same sensor by less than
    `lag_at(t)` (the doubled_fraction of the local lag)."""
    bad = np.zeros(len(t), bool)
    if len(t) > 1:
        bad[1:] = np.diff(t) < lag_at(t[1:])
    return bad


def _cross_paired(lags: np.ndarray, ratio: float) -> np.ndarray:
    """Boolean mask of pairs whose lag is more than `ratio` times the median lag of the
    (up to) two pairs on each side: one wheel's sensor-1 pulse taken with the next wheel's
    sensor-2 pulse, when the pulses between (its sensor 2, the next wheel's sensor 1) are
    both missing. Such a lag is longer by an axle spacing's travel, so more than twice a
    true lag (the setup's condition: the sensors closer together than the shortest axle
    spacing), while neighbouring axles' speeds differ by well under 1 %."""
    n = len(lags)
    bad = np.zeros(n, bool)
    if n < 3:
        return bad
    pad = np.concatenate([np.full(2, np.nan), lags, np.full(2, np.nan)])
    near = np.stack([pad[k:k + n] for k in (0, 1, 3, 4)], axis=1)  # two each side, not itself
    with np.errstate(all="ignore"):
        ref = np.nanmedian(near, axis=1)
    return lags > ratio * ref


def _wheel_times(t1, t2, spacing_mm, opt: DetectOptions, t_end: float):
    """(t_sensor1, t_sensor2, speed_kmh, flags, anomalies) over one segment (module
    docstring, steps 2-3). Times s."""
    v_lo, v_hi = (v / 3.6 * 1e3 for v in opt.speed_range_kmh)  # mm/s
    lag_lo, lag_hi = spacing_mm / v_hi, spacing_mm / v_lo
    i1, i2 = _pair(t1, t2, lag_lo, lag_hi)
    anomalies = []
    if not len(i1):
        return None
    mid = 0.5 * (t1[i1] + t2[i2])
    lags = t2[i2] - t1[i1]

    def lag_at(t):
        return np.interp(t, mid, lags)

    d1 = _doubled(t1, lambda t: opt.doubled_fraction * lag_at(t))
    d2 = _doubled(t2, lambda t: opt.doubled_fraction * lag_at(t))
    for sensor, t, d in ((1, t1, d1), (2, t2, d2)):
        anomalies += [{"kind": "doubled pulse", "sensor": sensor, "t_s": float(x)} for x in t[d]]
    t1, t2 = t1[~d1], t2[~d2]
    i1, i2 = _pair(t1, t2, lag_lo, lag_hi)
    cross = _cross_paired(t2[i2] - t1[i1], opt.cross_pair_ratio)
    i1, i2 = i1[~cross], i2[~cross]
    if not len(i1):
        return None
    mid = 0.5 * (t1[i1] + t2[i2])
    lags = t2[i2] - t1[i1]
    lone1 = np.setdiff1d(np.arange(len(t1)), i1)
    lone2 = np.setdiff1d(np.arange(len(t2)), i2)
    # a sensor-2 pulse before the first wheel reached sensor 1 in this segment (or a sensor-1
    # pulse whose sensor-2 time falls after the segment's end) is a wheel cut by the recording
    lone2 = lone2[t2[lone2] - lag_at(t2[lone2]) >= 0.0]
    lone1 = lone1[t1[lone1] + lag_at(t1[lone1]) <= t_end]
    ts1 = np.concatenate([t1[i1], t1[lone1], t2[lone2] - lag_at(t2[lone2])])
    ts2 = np.concatenate([t2[i2], t1[lone1] + lag_at(t1[lone1]), t2[lone2]])
    flags = [""] * len(i1) + ["missing at sensor 2"] * len(lone1) + ["missing at sensor 1"] * len(lone2)
    anomalies += [{"kind": "missing pulse", "sensor": 2, "t_s": float(x)} for x in ts2[len(i1):len(i1) + len(lone1)]]
    anomalies += [{"kind": "missing pulse", "sensor": 1, "t_s": float(x)} for x in ts1[len(i1) + len(lone1):]]
    order = np.argsort(ts2, kind="stable")
    speed = spacing_mm / (ts2 - ts1) * 3.6e-3
    return ts1[order], ts2[order], speed[order], [flags[k] for k in order], anomalies


# ----------------------------------------------------------------------------- impacts
def _bandpass(z: np.ndarray, fs: float, opt: DetectOptions) -> np.ndarray:
    from scipy.signal import butter, iirnotch, sosfiltfilt, tf2sos

    lo, hi = opt.band_hz
    hi = min(hi, 0.45 * fs)
    sos = butter(opt.filter_order, [lo, hi], btype="bandpass", fs=fs, output="sos")
    if opt.mains_hz:
        sos = np.vstack([sos, tf2sos(*iirnotch(opt.mains_hz, opt.mains_q, fs=fs))])
    if len(z) <= 3 * (2 * len(sos) + 1):  # too short for filtfilt's padding
        return z - z.mean()
    return sosfiltfilt(sos, z)


def _peaks(y: np.ndarray, i0: np.ndarray, i1: np.ndarray, chunk: int = 4096):
    """(index (float, sub-sample), |y| there) of the largest |y| in each [i0, i1). Windows
    are gathered in chunks of wheels with similar lengths (one 2-D argmax per chunk)."""
    n = len(i0)
    pos, val = np.full(n, np.nan), np.full(n, np.nan)
    a = np.abs(y)
    lengths = i1 - i0
    order = np.argsort(lengths, kind="stable")
    for c in range(0, n, chunk):
        k = order[c:c + chunk]
        k = k[lengths[k] >= 3]
        if not len(k):
            continue
        L = int(lengths[k].max())
        idx = i0[k, None] + np.arange(L)[None, :]
        inside = idx < i1[k, None]
        w = np.where(inside, a[np.minimum(idx, len(a) - 1)], -np.inf)
        m = np.argmax(w, axis=1)
        g = i0[k] + m
        # parabola through the peak and its neighbours (not past the window's ends)
        left, right = a[np.maximum(g - 1, 0)], a[np.minimum(g + 1, len(a) - 1)]
        centre = a[g]
        den = left - 2 * centre + right
        edge = (m == 0) | (m == lengths[k] - 1)
        delta = np.where(edge | (den >= 0), 0.0, 0.5 * (left - right) / np.where(den == 0, 1, den))
        pos[k] = g + np.clip(delta, -0.5, 0.5)
        val[k] = centre - 0.25 * (left - right) * np.where(edge, 0.0, delta)
    return pos, val


def _segment_wheels(seg: Segment, rec: Recording, opt: DetectOptions):
    fs = rec.sample_rate_hz
    t1, _ = detect_pulses(seg.sensor1, fs, opt.min_pulse_ms)
    t2, _ = detect_pulses(seg.sensor2, fs, opt.min_pulse_ms)
    t_end = len(seg) / fs
    got = _wheel_times(t1, t2, rec.sensor_spacing_mm, opt, t_end)
    counts = {"sensor1": len(t1), "sensor2": len(t2)}
    if got is None:
        return {"t_tp_s": np.zeros(0), "pulses": counts}
    ts1, ts2, speed, flags, anomalies = got
    v = speed / 3.6 * 1e3  # mm/s
    t_tp = ts2 + rec.sensor_to_tp_mm / v
    w0, w1 = opt.window_mm
    i0 = np.ceil((t_tp + w0 / v) * fs).astype(np.int64)
    i1 = np.floor((t_tp + w1 / v) * fs).astype(np.int64) + 1
    outside = (i0 < 0) | (i1 > len(seg))
    i0, i1 = np.clip(i0, 0, len(seg)), np.clip(i1, 0, len(seg))
    y = _bandpass(seg.accel_z_ms2, fs, opt)
    pos, peak = _peaks(y, i0, np.where(outside, i0, i1))
    t_imp = pos / fs
    x = v * (t_imp - ts2) - rec.sensor_to_tp_mm
    flags = [";".join(filter(None, (f, "window outside recording" if o else "")))
             for f, o in zip(flags, outside)]
    off = seg.t0_s
    for a in anomalies:
        a["t_s"] += off
    return dict(t_sensor1_s=ts1 + off, t_sensor2_s=ts2 + off, t_tp_s=t_tp + off,
                t_impact_s=t_imp + off, speed_kmh=speed, x_mm=x, peak_ms2=peak, flag=flags,
                anomalies=anomalies, pulses=counts)


def _trains(w: dict, segment_of: np.ndarray, opt: DetectOptions):
    """Train number and axle number per wheel, the per-train summaries, the flags of
    trains that changed speed and the axles without a bogie partner (module docstring,
    step 4)."""
    n = len(w["t_tp_s"])
    gap_m = np.diff(w["t_sensor2_s"]) * np.minimum(w["speed_kmh"][1:], w["speed_kmh"][:-1]) / 3.6
    new = np.ones(n, bool)
    new[1:] = (gap_m > opt.train_gap_m) | (np.diff(segment_of) != 0)
    train = np.cumsum(new)
    first = np.flatnonzero(new)
    axle = np.arange(n) - first[train - 1] + 1
    # an axle with no other of its train within a bogie's wheelbase: its partner's pulses
    # are likely missing at both sensors
    alone = np.zeros(n, bool)
    if opt.bogie_wheelbase_m > 0:
        near = np.zeros(n + 1, bool)  # near[i]: wheels i-1 and i are one bogie's
        near[1:-1] = ~new[1:] & (gap_m <= opt.bogie_wheelbase_m)
        alone = ~near[:-1] & ~near[1:]
    unpartnered = [{"kind": "axle without a bogie partner", "sensor": 0, "t_s": float(t)}
                   for t in w["t_sensor2_s"][alone]]
    trains = []
    for k, (a, b) in enumerate(zip(first, [*first[1:], n])):
        sp = w["speed_kmh"][a:b]
        med = float(np.median(sp))
        spread = float((sp.max() - sp.min()) / med)
        changed = spread > opt.speed_change_tol
        if changed:
            for i in range(a, b):
                w["flag"][i] = ";".join(filter(None, (w["flag"][i], "speed change")))
        x = w["x_mm"][a:b]
        trains.append({"train": k + 1, "t_start_s": float(w["t_sensor1_s"][a]), "wheels": int(b - a),
                       "speed_kmh": med, "speed_min_kmh": float(sp.min()),
                       "speed_max_kmh": float(sp.max()), "speed_first_kmh": float(sp[0]),
                       "speed_last_kmh": float(sp[-1]), "speed_spread": spread,
                       "speed_change": bool(changed),
                       "located": int(np.count_nonzero(np.isfinite(x)))})
    return train, axle, trains, unpartnered


def detect_wheels(rec: Recording, options: DetectOptions | None = None) -> Wheels:
    """Every wheel of a recording with its speed and impact (module docstring). Raises
    RecordingError when the recording holds no wheel."""
    opt = options or DetectOptions()
    parts, seg_ids = [], []
    pulses = {"sensor1": 0, "sensor2": 0}
    for k, seg in enumerate(rec.segments):
        got = _segment_wheels(seg, rec, opt)
        for name in pulses:
            pulses[name] += got["pulses"][name]
        if len(got["t_tp_s"]):
            parts.append(got)
            seg_ids.append(np.full(len(got["t_tp_s"]), k))
    if not parts:
        raise RecordingError(
            f"recording {rec.source}: no wheels: no pair of sensor-1 and sensor-2 pulses at "
            f"{opt.speed_range_kmh[0]:g}-{opt.speed_range_kmh[1]:g} km/h over "
            f"{rec.sensor_spacing_mm:g} mm; check the sensor channels and sensor_spacing_mm")
    w = {k: np.concatenate([p[k] for p in parts]) for k in parts[0] if k not in ("flag", "anomalies", "pulses")}
    w["flag"] = [f for p in parts for f in p["flag"]]
    anomalies = [a for p in parts for a in p["anomalies"]]
    train, axle, trains, unpartnered = _trains(w, np.concatenate(seg_ids), opt)
    anomalies = sorted(anomalies + unpartnered, key=lambda a: (a["t_s"], a["sensor"]))
    return Wheels(train=train, axle=axle, anomalies=anomalies, trains=trains, pulses=pulses, **w)


def options_dict(opt: DetectOptions) -> dict:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(opt).items()}
