"""Impact recordings of an instrumented crossing (ESAH-M style): read and write.

An instrumented crossing carries a 3-D accelerometer on the side of the nose and two
inductive wheel sensors on the rail in front of it; a DAQ unit samples them together. One
recording is one or more *segments* (a triggered DAQ writes one per train; a continuous
one writes one), all at one sample rate, with:

- ``accel_z_ms2`` vertical acceleration of the nose (m/s^2, required; the impact channel),
  ``accel_y_ms2`` lateral and ``accel_x_ms2`` longitudinal (m/s^2, optional);
- ``sensor1``, ``sensor2``: the two wheel sensors, any unit (V, counts), high while a wheel
  is over the sensor. Sensor 1 is passed first, sensor 2 is the one nearer the crossing.

and the geometry (mm along the track): ``sensor_spacing_mm`` from sensor 1 to sensor 2 and
``sensor_to_tp_mm`` from sensor 2 to the crossing's theoretical point (TP, x = 0 of the
design frame; impacts are located in mm from TP, positive towards the nose as in the
design). Sample rates 5-50 kHz (`SAMPLE_RATE_RANGE_HZ`).

Three file formats carry the same content (``read_recording`` chooses by suffix):

CSV (``.csv``, or gzip-compressed ``.csv.gz``)::

    # crossgauge impact recording
    # sample_rate_hz=10000
    # sensor_spacing_mm=1000
    # sensor_to_tp_mm=2000
    # units: t s, accel m/s^2, sensors V
    t_s,accel_z_ms2,accel_y_ms2,accel_x_ms2,sensor1,sensor2
    0.0000,0.013,-0.002,0.001,0.02,0.01
    ...

  Comment lines ``# key=value`` before the column header hold the attributes (other
  comment lines are kept as notes). ``t_s`` is optional when ``sample_rate_hz`` is given;
  when both are given they must agree. A jump in ``t_s`` of more than 1.5 sample periods
  starts a new segment. Columns may come in any order; ``accel_y_ms2`` and ``accel_x_ms2``
  may be left out.

NI TDMS (``.tdms``, read with npTDMS): one group per segment, holding channels named as
  the CSV columns (matched ignoring case, spaces and underscores, so "Accel Z" and
  "Sensor 1" do). The sample period is the channels' ``wf_increment`` property (s, what NI
  waveforms carry) or a ``sample_rate_hz`` property of the channel, group or file; the
  segment start is ``wf_start_offset`` (s) or a group property ``t0_s``.
  ``sensor_spacing_mm`` and ``sensor_to_tp_mm`` are properties of the file (root) or group.

HDF5 (``.h5``, ``.hdf5``, read with h5py): the datasets named as the CSV columns (1-D,
  equal length), either at the file root (one segment) or in one group per segment (in
  name order); attributes ``sample_rate_hz``, ``sensor_spacing_mm``, ``sensor_to_tp_mm``
  on the root (or the group), ``t0_s`` on a group. Datasets may be compressed (gzip).

`write_recording` writes all three (through npTDMS's TdmsWriter and h5py for TDMS and
HDF5); a file written by those libraries directly reads the same as its CSV.
"""

from __future__ import annotations

import gzip
import io
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import CrossgaugeError

__all__ = ["Segment", "Recording", "RecordingError", "read_recording", "write_recording",
           "SAMPLE_RATE_RANGE_HZ", "CHANNELS", "SUFFIXES"]

#: Sample rates accepted, Hz: ESAH-M-like units sample at 5-50 kHz; below 5 kHz a wheel at
#: 200 km/h moves more than 11 mm between samples, above 50 kHz nothing new is seen.
SAMPLE_RATE_RANGE_HZ = (5_000.0, 50_000.0)
#: Channel names, in CSV column order (t_s first in a CSV).
CHANNELS = ("accel_z_ms2", "accel_y_ms2", "accel_x_ms2", "sensor1", "sensor2")
REQUIRED = ("accel_z_ms2", "sensor1", "sensor2")
SUFFIXES = (".csv", ".csv.gz", ".tdms", ".h5", ".hdf5")
GEOMETRY = ("sensor_spacing_mm", "sensor_to_tp_mm")


class RecordingError(CrossgaugeError, ValueError):
    """An impact recording cannot be read or lacks what the analysis needs."""


@dataclass
class Segment:
    """One continuous stretch of samples. Arrays (n,) float64; y, x may be None."""

    t0_s: float
    accel_z_ms2: np.ndarray
    sensor1: np.ndarray
    sensor2: np.ndarray
    accel_y_ms2: np.ndarray | None = None
    accel_x_ms2: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.accel_z_ms2)

    def channel(self, name: str):
        return getattr(self, name)


@dataclass
class Recording:
    """segments in time order; lengths mm, rate Hz; `notes` free text attributes."""

    sample_rate_hz: float
    sensor_spacing_mm: float
    sensor_to_tp_mm: float
    segments: list[Segment]
    source: str = ""
    notes: dict = field(default_factory=dict)

    @property
    def samples(self) -> int:
        return sum(len(s) for s in self.segments)

    @property
    def duration_s(self) -> float:
        return self.samples / self.sample_rate_hz


def _key(name: str) -> str:
    """A channel or attribute name compared ignoring case, spaces, underscores and units."""
    k = re.sub(r"[^a-z0-9]", "", str(name).lower())
    for unit in ("ms2", "mps2"):
        if k.startswith("accel") and k.endswith(unit):
            k = k[: -len(unit)]
    return k


_KEYS = {_key(c): c for c in CHANNELS}


def _number_attr(attrs: dict, name: str, where: str) -> float | None:
    for k, v in attrs.items():
        if _key(k) == _key(name):
            try:
                value = float(np.asarray(v).reshape(-1)[0])
            except (TypeError, ValueError, IndexError):
                raise RecordingError(f"{where}: attribute {name} = {v!r} is not a number: "
                                     f"give it in {name.rsplit('_', 1)[-1]}") from None
            return value
    return None


def _finish(source: str, attrs: dict, segments: list[Segment], rate: float | None) -> Recording:
    """Check the attributes and segments (one error naming what is wrong and the fix)."""
    where = f"recording {source}"
    if rate is None:
        rate = _number_attr(attrs, "sample_rate_hz", where)
    if rate is None:
        raise RecordingError(f"{where}: no sample rate: add sample_rate_hz (or t_s, wf_increment)")
    lo, hi = SAMPLE_RATE_RANGE_HZ
    if not (np.isfinite(rate) and lo * 0.999 <= rate <= hi * 1.001):
        raise RecordingError(f"{where}: sample rate {rate:g} Hz: give a recording sampled at "
                             f"{lo / 1e3:g}-{hi / 1e3:g} kHz")
    geo = {}
    for name in GEOMETRY:
        v = _number_attr(attrs, name, where)
        if v is None:
            raise RecordingError(f"{where}: no {name}: add it to the header (mm along the track, "
                                 f"see `crossgauge impacts --help`)")
        geo[name] = v
    if not (np.isfinite(geo["sensor_spacing_mm"]) and 10.0 <= geo["sensor_spacing_mm"] <= 50_000.0):
        raise RecordingError(f"{where}: sensor_spacing_mm {geo['sensor_spacing_mm']:g}: give the "
                             f"distance from sensor 1 to sensor 2, 10 to 50000 mm")
    if not (np.isfinite(geo["sensor_to_tp_mm"]) and -50_000.0 <= geo["sensor_to_tp_mm"] <= 200_000.0):
        raise RecordingError(f"{where}: sensor_to_tp_mm {geo['sensor_to_tp_mm']:g}: give the "
                             f"distance from sensor 2 to TP in mm")
    segments = [s for s in segments if len(s)]
    if not segments:
        raise RecordingError(f"{where}: no samples: record the crossing's channels")
    for s in segments:
        for name in CHANNELS:
            a = s.channel(name)
            if a is not None and not np.all(np.isfinite(a)):
                raise RecordingError(f"{where}: {name} holds NaN or infinite samples at "
                                     f"t = {s.t0_s + np.flatnonzero(~np.isfinite(a))[0] / rate:.4f} s: "
                                     f"drop or repair those samples")
    segments.sort(key=lambda s: s.t0_s)
    notes = {k: (v if isinstance(v, (str, int, float)) else str(v)) for k, v in attrs.items()
             if _key(k) not in {_key(n) for n in (*GEOMETRY, "sample_rate_hz", "t0_s")}}
    return Recording(float(rate), geo["sensor_spacing_mm"], geo["sensor_to_tp_mm"], segments,
                     source=source, notes=notes)


def _segment(where: str, t0: float, arrays: dict) -> Segment:
    missing = [c for c in REQUIRED if c not in arrays]
    if missing:
        raise RecordingError(f"{where}: no channel {', '.join(missing)}: name the channels "
                             f"{', '.join(REQUIRED)} (optional accel_y_ms2, accel_x_ms2)")
    lengths = {len(a) for a in arrays.values()}
    if len(lengths) > 1:
        raise RecordingError(f"{where}: channels of different lengths {sorted(lengths)}: give "
                             f"every channel the same samples")
    return Segment(float(t0), **{k: np.asarray(v, dtype=np.float64) for k, v in arrays.items()})


# --------------------------------------------------------------------------------- CSV
def _read_csv(path: Path) -> Recording:
    opener = gzip.open if path.name.lower().endswith(".gz") else open
    attrs, notes = {}, []
    try:
        with opener(path, "rt", encoding="utf-8", newline="") as f:
            header = None
            for line in f:
                s = line.strip()
                if not s:
                    continue
                if s.startswith("#"):
                    m = re.match(r"#\s*([A-Za-z_][\w]*)\s*=\s*(.*)$", s)
                    if m:
                        attrs[m.group(1)] = m.group(2).strip()
                    else:
                        notes.append(s.lstrip("# "))
                    continue
                header = [h.strip() for h in s.split(",")]
                break
            if header is None:
                raise RecordingError(f"recording {path}: no column header: start the data with "
                                     f"t_s,{','.join(CHANNELS)}")
            with warnings.catch_warnings():  # a header without rows is refused below, in one line
                warnings.simplefilter("ignore", UserWarning)
                data = np.loadtxt(f, delimiter=",", ndmin=2, dtype=np.float64, comments="#")
    except RecordingError:  # ours (a ValueError too): not to be re-worded as a bad row below
        raise
    except (OSError, EOFError, UnicodeDecodeError, gzip.BadGzipFile) as err:
        raise RecordingError(f"recording {path}: cannot read ({err}): give a CSV impact "
                             f"recording") from None
    except ValueError as err:
        # numpy's own advice after ';' (usecols) is not the user's fix
        why = str(err).splitlines()[0].split(";")[0]
        raise RecordingError(f"recording {path}: a data row is not {len(header)} numbers "
                             f"({why}): check the file") from None
    if data.size == 0:
        data = np.zeros((0, len(header)))
    if data.shape[1] != len(header):
        raise RecordingError(f"recording {path}: {data.shape[1]} values a row under {len(header)} "
                             f"column names: check the header")
    cols = {}
    for i, name in enumerate(header):
        k = _key(name)
        if k in ("ts", "t", "time", "times"):
            cols["t_s"] = data[:, i]
        elif k in _KEYS:
            cols[_KEYS[k]] = data[:, i]
    where = f"recording {path}"
    rate = _number_attr(attrs, "sample_rate_hz", where)
    t = cols.pop("t_s", None)
    if t is not None and len(t) > 1:
        dt = np.diff(t)
        step = float(np.median(dt))
        if not step > 0:
            raise RecordingError(f"{where}: t_s does not increase: give times in seconds, in order")
        if rate is None:
            rate = 1.0 / step
        if abs(step * rate - 1.0) > 0.01:  # checked first: every step would read as a repeat
            raise RecordingError(f"{where}: t_s steps of {step * 1e6:.2f} µs disagree with "
                                 f"sample_rate_hz {rate:g}: correct one of them")
        # a jump of more than 1.5 periods starts a segment (a triggered DAQ's next train)
        breaks = np.flatnonzero(dt > 1.5 / rate) + 1
        bad = np.flatnonzero(dt < 0.5 / rate)
        if len(bad):
            raise RecordingError(f"{where}: t_s steps back or repeats at t = {t[bad[0]]:.6f} s: "
                                 f"give one row per sample, in time order")
    else:
        breaks = np.zeros(0, dtype=int)
    bounds = [0, *breaks.tolist(), len(data)]
    segs = []
    for a, b in zip(bounds[:-1], bounds[1:]):
        t0 = float(t[a]) if t is not None and len(t) else 0.0
        segs.append(_segment(where, t0, {k: v[a:b] for k, v in cols.items()}))
    if not cols:
        segs = [_segment(where, 0.0, {})]
    rec = _finish(str(path), attrs, segs, rate)
    if notes:
        rec.notes["comments"] = " | ".join(notes)
    return rec


def _csv_text(rec: Recording) -> str:
    # one header for all segments: the channels every segment has
    names = [c for c in CHANNELS if all(s.channel(c) is not None for s in rec.segments)]
    out = io.StringIO()
    out.write("# crossgauge impact recording\n")
    out.write(f"# sample_rate_hz={rec.sample_rate_hz:.10g}\n")
    out.write(f"# sensor_spacing_mm={rec.sensor_spacing_mm:.10g}\n")
    out.write(f"# sensor_to_tp_mm={rec.sensor_to_tp_mm:.10g}\n")
    for k in sorted(rec.notes):
        if k != "comments" and re.fullmatch(r"[A-Za-z_]\w*", k):
            out.write(f"# {k}={str(rec.notes[k]).splitlines()[0] if str(rec.notes[k]) else ''}\n")
    out.write("# units: t s, accel m/s^2, sensors V\n")
    out.write(",".join(["t_s", *names]) + "\n")
    for s in rec.segments:
        t = s.t0_s + np.arange(len(s)) / rec.sample_rate_hz
        block = np.column_stack([t, *[s.channel(c) for c in names]])
        # t to 0.1 µs, signals to 6 significant digits (a 24-bit DAQ's resolution)
        np.savetxt(out, block, delimiter=",", fmt=["%.7f"] + ["%.6g"] * len(names))
    return out.getvalue()


# -------------------------------------------------------------------------------- TDMS
def _read_tdms(path: Path) -> Recording:
    from nptdms import TdmsFile

    where = f"recording {path}"
    try:
        with open(path, "rb") as fh:
            lead = fh.read(4)
    except OSError as err:
        raise RecordingError(f"{where}: cannot read ({err}): give an NI TDMS file") from None
    if lead != b"TDSm":  # every TDMS segment starts with this tag (NI's file format)
        raise RecordingError(f"{where}: not a TDMS file (it does not start with NI's TDSm "
                             f"tag): give an NI TDMS file, or name the file after its format")
    try:
        f = TdmsFile.read(str(path))
    except Exception as err:  # npTDMS raises ValueError, KeyError, struct.error, ...
        raise RecordingError(f"{where}: cannot read as TDMS ({type(err).__name__}: "
                             f"{str(err)[:80]}): give an NI TDMS file") from None
    attrs = dict(f.properties)
    segs, rate = [], None
    for g in f.groups():
        arrays, props = {}, dict(g.properties)
        for ch in g.channels():
            k = _key(ch.name)
            if k in _KEYS:
                arrays[_KEYS[k]] = ch[:]
                p = dict(ch.properties)
                inc = _number_attr(p, "wf_increment", where)
                r = 1.0 / inc if inc else _number_attr(p, "sample_rate_hz", where)
                if r is not None:
                    if rate is not None and abs(r / rate - 1.0) > 1e-6:
                        raise RecordingError(f"{where}: channels sampled at {rate:g} and {r:g} Hz: "
                                             f"give one sample rate for all channels")
                    rate = r
                start = _number_attr(p, "wf_start_offset", where)
                if start is not None:
                    props.setdefault("t0_s", start)
        if not arrays:
            continue
        r = _number_attr(props, "sample_rate_hz", where)
        rate = rate if rate is not None else r
        for name in GEOMETRY:
            v = _number_attr(props, name, where)
            if v is not None:
                attrs.setdefault(name, v)
        segs.append(_segment(f"{where}, group {g.name}", _number_attr(props, "t0_s", where) or 0.0,
                             arrays))
    if not segs:
        raise RecordingError(f"{where}: no group holds the channels {', '.join(REQUIRED)}: name "
                             f"the TDMS channels so")
    return _finish(str(path), attrs, segs, rate)


def _write_tdms(rec: Recording, path: Path) -> None:
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    root = RootObject(properties={"sample_rate_hz": rec.sample_rate_hz,
                                  "sensor_spacing_mm": rec.sensor_spacing_mm,
                                  "sensor_to_tp_mm": rec.sensor_to_tp_mm,
                                  **{k: str(v) for k, v in rec.notes.items()}})
    with TdmsWriter(str(path)) as w:
        for i, s in enumerate(rec.segments):
            name = f"segment_{i + 1:04d}"
            objs = [root, GroupObject(name, properties={"t0_s": s.t0_s})]
            for c in CHANNELS:
                a = s.channel(c)
                if a is not None:
                    objs.append(ChannelObject(name, c, np.asarray(a, dtype=np.float64), properties={
                        "wf_increment": 1.0 / rec.sample_rate_hz, "wf_start_offset": s.t0_s,
                        "unit_string": "m/s^2" if c.startswith("accel") else "V"}))
            w.write_segment(objs)


# -------------------------------------------------------------------------------- HDF5
def _read_hdf5(path: Path) -> Recording:
    import h5py

    where = f"recording {path}"
    try:
        f = h5py.File(path, "r")
    except Exception as err:  # OSError for a non-HDF5 file; h5py raises others on damage
        raise RecordingError(f"{where}: cannot read as HDF5 ({type(err).__name__}: "
                             f"{str(err)[:80]}): give an HDF5 file") from None
    with f:
        attrs = dict(f.attrs)

        def arrays_of(g):
            return {_KEYS[_key(n)]: g[n][()] for n in g if isinstance(g[n], h5py.Dataset)
                    and _key(n) in _KEYS}

        segs = []
        top = arrays_of(f)
        groups = [f] if top else [f[n] for n in sorted(f) if isinstance(f[n], h5py.Group)]
        rate = _number_attr(attrs, "sample_rate_hz", where)
        for g in groups:
            arrays = top if g is f else arrays_of(g)
            if not arrays:
                continue
            ga = dict(g.attrs)
            r = _number_attr(ga, "sample_rate_hz", where)
            if r is not None:
                if rate is not None and abs(r / rate - 1.0) > 1e-6:
                    raise RecordingError(f"{where}: groups sampled at {rate:g} and {r:g} Hz: give "
                                         f"one sample rate for all")
                rate = r
            for name in GEOMETRY:
                v = _number_attr(ga, name, where)
                if v is not None:
                    attrs.setdefault(name, v)
            if any(np.ndim(a) != 1 for a in arrays.values()):
                raise RecordingError(f"{where}: datasets must be 1-D (one value a sample)")
            segs.append(_segment(f"{where}, {g.name}", _number_attr(ga, "t0_s", where) or 0.0, arrays))
    if not segs:
        raise RecordingError(f"{where}: no datasets named {', '.join(REQUIRED)} at the root or in "
                             f"a group: name them so")
    attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in attrs.items()}
    return _finish(str(path), attrs, segs, rate)


def _write_hdf5(rec: Recording, path: Path, decimals: dict | None = None) -> None:
    import h5py

    # track_order off and no time stamps: same recording, same bytes
    with h5py.File(path, "w", track_order=False) as f:
        f.attrs["sample_rate_hz"] = rec.sample_rate_hz
        f.attrs["sensor_spacing_mm"] = rec.sensor_spacing_mm
        f.attrs["sensor_to_tp_mm"] = rec.sensor_to_tp_mm
        for k in sorted(rec.notes):
            f.attrs[k] = str(rec.notes[k])
        for i, s in enumerate(rec.segments):
            g = f.create_group(f"segment_{i + 1:04d}")
            g.attrs["t0_s"] = s.t0_s
            for c in CHANNELS:
                a = s.channel(c)
                if a is not None:
                    # float32: 24 bits of mantissa hold a 24-bit DAQ's samples; gzip + shuffle
                    # shrink the idle stretches; HDF5's scale-offset filter (any reader
                    # decodes it) keeps `decimals` digits where the samples carry no more
                    d = (decimals or {}).get(c)
                    g.create_dataset(c, data=np.asarray(a, dtype=np.float32), compression="gzip",
                                     compression_opts=6, shuffle=d is None, scaleoffset=d,
                                     track_times=False)


# ------------------------------------------------------------------------------ entry
def _suffix(path: Path) -> str:
    name = path.name.lower()
    return ".csv.gz" if name.endswith(".csv.gz") else path.suffix.lower()


def read_recording(path) -> Recording:
    """Read a CSV (.csv, .csv.gz), TDMS or HDF5 impact recording (see the module docstring)."""
    path = Path(path)
    kind = _suffix(path)
    if kind in (".csv", ".csv.gz"):
        return _read_csv(path)
    if kind == ".tdms":
        return _read_tdms(path)
    if kind in (".h5", ".hdf5"):
        return _read_hdf5(path)
    raise RecordingError(f"recording {path}: unknown format {kind or '(no suffix)'}: give "
                         f"{', '.join(SUFFIXES)}")


def write_recording(rec: Recording, path, decimals: dict | None = None) -> None:
    """Write `rec` as CSV (.csv, .csv.gz), TDMS or HDF5 by suffix, to a temporary name first.

    decimals : {channel: digits after the point the samples carry} (HDF5: stored with the
        scale-offset filter, much smaller for quantised samples; other formats ignore it)."""
    import os
    import tempfile

    from .._io import TEMP_PREFIX, _umask, atomic_write_bytes

    path = Path(path)
    kind = _suffix(path)
    if kind == ".csv":
        atomic_write_bytes(path, _csv_text(rec).encode())
    elif kind == ".csv.gz":
        # mtime 0 and no file name in the gzip header: same recording, same bytes
        buf = io.BytesIO()
        with gzip.GzipFile(filename="", mode="wb", fileobj=buf, mtime=0) as gz:
            gz.write(_csv_text(rec).encode())
        atomic_write_bytes(path, buf.getvalue())
    elif kind in (".tdms", ".h5", ".hdf5"):
        fd, tmp = tempfile.mkstemp(prefix=TEMP_PREFIX, suffix=kind, dir=path.parent)
        os.close(fd)
        try:
            if kind == ".tdms":
                _write_tdms(rec, Path(tmp))
            else:
                _write_hdf5(rec, Path(tmp), decimals)
            os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    else:
        raise RecordingError(f"cannot write {path.name}: give an output ending in "
                             f"{' or '.join(SUFFIXES)}")
