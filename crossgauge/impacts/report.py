"""`crossgauge impacts`: analyse impact recordings and write the report folder.

Files (lengths mm from TP, + towards the nose; speeds km/h; accelerations m/s^2; times s
on each recording's clock):

- ``report.json`` (schema ``crossgauge.impacts/1``, keys sorted): ``options`` (the
  detection parameters, ``share``, ``range_mm``, ``bin_mm``) and ``recordings``, one per
  recording in the order given: ``file``, ``sha256``, ``sample_rate_hz``, ``duration_s``,
  ``segments``, ``sensor_spacing_mm``, ``sensor_to_tp_mm``, ``wheels``, ``located``
  (wheels with an impact), ``pulses`` (counted per sensor), ``trains`` (per train: wheels, median/min/max/first/last speed,
  ``speed_spread`` (max - min over median), ``speed_change``), ``anomalies`` (doubled and
  missing sensor pulses: kind, sensor, time), ``speed_change_trains`` and
  ``summary`` (crossgauge.impacts.fatigue.summary: fatigue area = the shortest range
  holding ``share`` of the impacts, its length, mode, mean, std, histogram on bins common
  to all recordings, ``share_within`` the given range); from the second recording on also
  ``share_in_first_fatigue_area`` (the paper's Figure 9: after grinding only 30 % of the
  impacts fell in the old fatigue area).
- ``wheels.csv``: one row per wheel, columns `CSV_COLS` (x_mm and peak_ms2 empty where no
  impact was located).
- ``report.html``: one self-contained page (plots embedded as data URIs): the comparison
  table, the histograms side by side (as Figure 9: percentage of wheels against location,
  the fatigue area shaded, the mode marked), speeds per train, the anomalies; and
  ``histograms.png``, ``speeds.png``.

Same inputs, same bytes: PNGs carry no date, JSON floats at 12 significant digits.
"""

from __future__ import annotations

import base64
import csv
import html
import io
from pathlib import Path

import numpy as np

from .._io import atomic_write_bytes, atomic_write_text, sha256_file
from .._json import dumps
from . import fatigue
from .detect import DetectOptions, Wheels, detect_wheels, options_dict
from .recording import Recording, read_recording

__all__ = ["analyse", "write_report", "CSV_COLS", "SCHEMA"]

SCHEMA = "crossgauge.impacts/1"
CSV_COLS = ["recording", "train", "axle", "t_sensor1_s", "t_sensor2_s", "t_tp_s", "t_impact_s",
            "speed_kmh", "x_mm", "peak_ms2", "flag"]


def _recording_meta(path: Path, rec: Recording) -> dict:
    return {"file": path.name, "sha256": sha256_file(path), "sample_rate_hz": rec.sample_rate_hz,
            "duration_s": rec.duration_s, "segments": len(rec.segments),
            "sensor_spacing_mm": rec.sensor_spacing_mm, "sensor_to_tp_mm": rec.sensor_to_tp_mm}


def _recording_entry(meta: dict, w: Wheels, share, bin_mm, range_mm, hist_range):
    x = w.x_mm[np.isfinite(w.x_mm)]
    return {
        **meta, "wheels": len(w), "located": int(x.size), "trains": w.trains, "pulses": w.pulses,
        "anomalies": w.anomalies,
        "speed_change_trains": [t["train"] for t in w.trains if t["speed_change"]],
        "summary": fatigue.summary(x, share, bin_mm, hist_range, range_mm) if x.size else None,
    }


def analyse(paths, options: DetectOptions | None = None, share: float = fatigue.DEFAULT_SHARE,
            range_mm=None, bin_mm: float = fatigue.DEFAULT_BIN_MM, progress=None):
    """Read and analyse every recording (all of them before anything is written: a bad one
    raises RecordingError). Returns (report dict, [Wheels] in the order of paths)."""
    opt = options or DetectOptions()
    say = progress or (lambda msg: None)
    found = []
    for p in map(Path, paths):
        say(f"reading {p.name}")
        rec = read_recording(p)
        say(f"{p.name}: {rec.duration_s:.1f} s at {rec.sample_rate_hz / 1e3:g} kHz, "
            f"{len(rec.segments)} segment(s): detecting wheels")
        # only the wheels are kept: a day of recordings need not fit in memory at once
        found.append((_recording_meta(p, rec), detect_wheels(rec, opt)))
        del rec
    every = np.concatenate([w.x_mm for _, w in found])
    every = every[np.isfinite(every)]
    # one set of bins for every recording, so their histograms line up bin for bin
    hist_range = (float(every.min()), float(every.max())) if every.size else None
    entries = [_recording_entry(m, w, share, bin_mm, range_mm, hist_range) for m, w in found]
    first = entries[0]["summary"]
    if first is not None:
        for e, (_, w) in zip(entries[1:], found[1:]):
            if e["summary"] is not None:
                e["share_in_first_fatigue_area"] = fatigue.share_within(w.x_mm, *first["fatigue_area_mm"])
    report = {
        "schema": SCHEMA,
        "units": "lengths mm from TP (+ towards the nose), speeds km/h, accelerations m/s^2, "
                 "times s on the recording's clock",
        "options": {**options_dict(opt), "share": share, "bin_mm": bin_mm,
                    "range_mm": list(range_mm) if range_mm is not None else None},
        "recordings": entries,
    }
    return report, [w for _, w in found]


# ------------------------------------------------------------------------------ files
def _csv_text(report, wheels) -> str:
    out = io.StringIO()
    wr = csv.writer(out, lineterminator="\n")
    wr.writerow(CSV_COLS)

    def num(v, fmt):
        return "" if not np.isfinite(v) else format(v, fmt)

    for e, w in zip(report["recordings"], wheels):
        for i in range(len(w)):
            wr.writerow([e["file"], int(w.train[i]), int(w.axle[i]), num(w.t_sensor1_s[i], ".6f"),
                         num(w.t_sensor2_s[i], ".6f"), num(w.t_tp_s[i], ".6f"),
                         num(w.t_impact_s[i], ".6f"), num(w.speed_kmh[i], ".3f"),
                         num(w.x_mm[i], ".1f"), num(w.peak_ms2[i], ".2f"), w.flag[i]])
    return out.getvalue()


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": None})  # no date: same bytes
    plt.close(fig)
    return buf.getvalue()


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _histograms_png(report) -> bytes | None:
    """The histograms side by side (Figure 9), one panel per recording, shared axes."""
    entries = [e for e in report["recordings"] if e["summary"] is not None]
    if not entries:
        return None
    plt = _plt()
    n = len(entries)
    fig, axes = plt.subplots(1, n, figsize=(min(4.2 * n, 16), 4.0), sharex=True, sharey=True,
                             squeeze=False)
    fig.subplots_adjust(left=0.07 if n > 1 else 0.12, right=0.98, bottom=0.3, top=0.87, wspace=0.08)
    rng = report["options"]["range_mm"]
    for ax, e in zip(axes[0], entries):
        s = e["summary"]
        edges = np.array(s["histogram"]["edges_mm"])
        counts = np.array(s["histogram"]["counts"])
        pct = 100.0 * counts / max(s["n_impacts"], 1)
        lo, hi = s["fatigue_area_mm"]
        ax.axvspan(lo, hi, color="#f4c26b", alpha=0.45, lw=0,
                   label=f"fatigue area {lo:.0f}-{hi:.0f} mm ({100 * s['fatigue_area_share']:.0f} %)")
        if rng is not None:
            ax.axvspan(*rng, fill=False, hatch="//", ec="#777", lw=0.6,
                       label=f"range {rng[0]:.0f}-{rng[1]:.0f} mm: "
                             f"{100 * s['share_within']['share']:.0f} %")
        ax.bar(edges[:-1], pct, width=np.diff(edges), align="edge", color="#3b6ea8", ec="white", lw=0.4)
        ax.axvline(s["mode_mm"], color="#b22", lw=1.2, label=f"mode {s['mode_mm']:.0f} mm")
        ax.set_title(f"{e['file']}\n{s['n_impacts']} wheels", fontsize=9)
        ax.set_xlabel("impact location from TP (mm)", fontsize=8)
        ax.tick_params(labelsize=8)
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, frameon=False)
    axes[0][0].set_ylabel("wheels (%)", fontsize=8)
    return _png(fig)


def _speeds_png(report, wheels) -> bytes:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 3.2))
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.16, top=0.9)
    for e, w in zip(report["recordings"], wheels):
        ax.plot(np.arange(1, len(w) + 1), w.speed_kmh, ".", ms=3, label=e["file"])
    ax.set_xlabel("wheel (in time order)", fontsize=8)
    ax.set_ylabel("speed (km/h)", fontsize=8)
    ax.set_title("speed of each wheel from the sensor pair", fontsize=9)
    ax.tick_params(labelsize=8)
    ax.legend(fontsize=7)
    return _png(fig)


def _table(header, rows) -> str:
    e = html.escape
    head = "".join(f"<th>{e(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _page(report, images) -> str:
    e = html.escape
    recs = report["recordings"]
    o = report["options"]
    rows = []
    for r in recs:
        s = r["summary"]
        if s is None:
            rows.append([r["file"], r["wheels"], 0, "-", "-", "-", "-", "-"])
            continue
        within = f"{100 * s['share_within']['share']:.1f} %" if "share_within" in s else "-"
        first = (f"{100 * r['share_in_first_fatigue_area']:.1f} %"
                 if "share_in_first_fatigue_area" in r else "-")
        rows.append([r["file"], r["wheels"], r["located"],
                     f"{s['fatigue_area_mm'][0]:.0f}-{s['fatigue_area_mm'][1]:.0f} mm "
                     f"({s['fatigue_area_length_mm']:.0f} mm)", f"{s['mode_mm']:.0f} mm",
                     f"{s['mean_mm']:.0f} ± {s['std_mm']:.0f} mm", within, first])
    rng = o["range_mm"]
    header = ["recording", "wheels", "impacts located",
              f"fatigue area ({100 * o['share']:.0f} % of impacts)", "mode", "mean ± std",
              f"share in {rng[0]:.0f}-{rng[1]:.0f} mm" if rng else "share in range (no --range)",
              "share in the first recording's fatigue area"]
    trains, anomalies = [], []
    for r in recs:
        for t in r["trains"]:
            trains.append([r["file"], t["train"], f"{t['t_start_s']:.3f}", t["wheels"],
                           f"{t['speed_kmh']:.2f}", f"{t['speed_min_kmh']:.2f}-{t['speed_max_kmh']:.2f}",
                           f"{100 * t['speed_spread']:.2f} %",
                           "CHANGED SPEED" if t["speed_change"] else "steady"])
        for a in r["anomalies"]:
            anomalies.append([r["file"], f"{a['t_s']:.4f}", a["kind"], a["sensor"] or "-"])
    imgs = "".join(f'<h2>{e(h)}</h2><img alt="{e(n)}" src="data:image/png;base64,'
                   f'{base64.b64encode(d).decode()}">' for n, h, d in images)
    anom = (_table(["recording", "t (s)", "kind", "sensor"], anomalies) if anomalies else
            "<p>None: every wheel gave one pulse on each sensor.</p>")
    names = ", ".join(r["file"] for r in recs)
    return f"""<!doctype html><html><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>crossgauge impacts: {e(names)}</title>
<style>body{{font-family:sans-serif;margin:1em auto;max-width:1250px;padding:0 1em;overflow-wrap:break-word}}
td,th{{border:1px solid #ccc;padding:2px 6px;text-align:left;vertical-align:top}}
table{{border-collapse:collapse;font-size:90%;width:100%}}img{{max-width:100%;height:auto;display:block}}
h2{{font-size:110%;margin-top:1.4em}}</style></head><body>
<h1>Wheel impacts on the crossing nose: {e(names)}</h1>
<p>Each wheel's impact is its largest band-passed ({o['band_hz'][0]:g}-{o['band_hz'][1]:g} Hz)
vertical acceleration while on the crossing ({o['window_mm'][0]:g} to {o['window_mm'][1]:g} mm
from TP), located from its speed over the wheel sensors. The fatigue area is the shortest range
holding {100 * o['share']:.0f} % of the impacts.</p>
<h2>Fatigue area</h2>{_table(header, rows)}
{imgs}
<h2>Trains</h2>{_table(["recording", "train", "start (s)", "wheels", "median speed (km/h)",
                        "speed range (km/h)", "spread", "speed"], trains)}
<p>A train is flagged when its wheels' speeds span more than {100 * o['speed_change_tol']:.1f} %
of their median (it braked or accelerated over the sensors).</p>
<h2>Missing and doubled sensor pulses</h2>{anom}
<p>Lengths in mm from TP (+ towards the nose), speeds in km/h; wheels.csv lists every wheel.</p>
</body></html>
"""


def write_report(stage: Path, report: dict, wheels: list[Wheels], plots: bool = True) -> None:
    """report.json, wheels.csv and (plots) histograms.png, speeds.png, report.html into
    `stage` (a staging folder; see crossgauge._io.staged_dir)."""
    stage = Path(stage)
    atomic_write_text(stage / "report.json", dumps(report))
    atomic_write_text(stage / "wheels.csv", _csv_text(report, wheels))
    if not plots:
        return
    images = []
    hist = _histograms_png(report)
    if hist is not None:
        atomic_write_bytes(stage / "histograms.png", hist)
        images.append(("histograms.png", "Impact locations (percentage of wheels)", hist))
    speeds = _speeds_png(report, wheels)
    atomic_write_bytes(stage / "speeds.png", speeds)
    images.append(("speeds.png", "Speeds", speeds))
    atomic_write_text(stage / "report.html", _page(report, images))
