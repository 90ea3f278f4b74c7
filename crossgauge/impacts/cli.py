"""Commands `impacts` and `synth-impacts` (registered on crossgauge.cli's app)."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional, Tuple

import typer

from ..cli import _bar, _input, _number, _output_dir, _progress, app
from ..errors import CrossgaugeError


@app.command("impacts")
def impacts_cmd(
    recordings: List[Path] = typer.Argument(..., help="Impact recordings (.csv, .csv.gz, .tdms, .h5); several are compared side by side (dates, before/after grinding)."),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Report folder [default: out/impacts-<first recording>]."),
    share: float = typer.Option(0.5, "--share", help="Share of the impacts the fatigue area holds (0-1)."),
    range_mm: Optional[Tuple[float, float]] = typer.Option(None, "--range", help="A B: report the share of impacts from A to B mm from TP."),
    window: Optional[Tuple[float, float]] = typer.Option(None, "--window", help="A B: mm from TP where a wheel is on the crossing (its impact is searched there) [default: 0 1200]."),
    band: Optional[Tuple[float, float]] = typer.Option(None, "--band", help="LO HI: band-pass of the acceleration (Hz) [default: 20 2000; 50 Hz mains notched out]."),
    mains: Optional[float] = typer.Option(None, "--mains", help="Mains frequency notched out of the acceleration (Hz; 0: none) [default: 50]."),
    speed_tol: Optional[float] = typer.Option(None, "--speed-tol", help="Flag a train whose wheel speeds span more than this (% of its median) [default: 2]."),
    bin_mm: float = typer.Option(25.0, "--bin", help="Histogram bin width (mm)."),
    plots: bool = typer.Option(True, "--plots/--no-plots", help="Write the histogram PNGs and report.html."),
    force: bool = typer.Option(False, "--force", help="Replace an earlier crossgauge output folder."),
):
    """Wheel impacts on the crossing nose from accelerometer and wheel-sensor recordings.

    Per wheel: time, train and axle, speed (sensor pair), impact location (mm from TP)
    and peak acceleration; over all wheels: histogram, fatigue area (the shortest range
    holding --share of the impacts), mode, share within --range. Missing and doubled
    sensor pulses and trains that changed speed are reported. Writes report.json,
    wheels.csv, report.html. Exit 2 for a recording that cannot be read or has no wheels.

    Example: crossgauge impacts samples/impacts/train_icm.csv.gz -o out/impacts
    """
    from .._io import staged_dir
    from .detect import DetectOptions
    from .report import analyse, write_report

    default = DetectOptions()  # the defaults live in one place, crossgauge.impacts.detect
    window = window or default.window_mm
    band = band or default.band_hz
    mains = default.mains_hz if mains is None else mains
    speed_tol = 100.0 * default.speed_change_tol if speed_tol is None else speed_tol
    _number(share, "--share", "(a fraction of the impacts)", lo=0.0, hi=1.0, lo_open=True)
    _number(speed_tol, "--speed-tol", "%", lo=0.0, hi=100.0, lo_open=True)
    # a bin under 1 mm is below what a located impact resolves; over 500 mm it is the whole nose
    _number(bin_mm, "--bin", "mm", lo=1.0, hi=500.0)
    for v in (*window, *(range_mm or ())):
        _number(v, "--window/--range", "mm from TP", lo=-10_000.0, hi=10_000.0)
    if not window[0] < window[1]:
        raise CrossgaugeError(f"--window {window[0]:g} {window[1]:g}: give A < B (mm from TP)")
    if range_mm is not None and not range_mm[0] <= range_mm[1]:
        raise CrossgaugeError(f"--range {range_mm[0]:g} {range_mm[1]:g}: give A <= B (mm from TP)")
    # 10 Hz: below it gravity and track settlement leak in; the top is capped at 0.45 fs
    _number(band[0], "--band", "Hz (low edge)", lo=10.0, hi=20_000.0)
    _number(band[1], "--band", "Hz (high edge)", lo=10.0, hi=25_000.0)
    if not band[0] < band[1]:
        raise CrossgaugeError(f"--band {band[0]:g} {band[1]:g}: give LO < HI (Hz)")
    # mains is 50 or 60 Hz; 16.7 Hz for some railway traction supplies, 400 Hz on board
    _number(mains, "--mains", "Hz (0: no notch)", lo=0.0, hi=1000.0)
    paths = [_input(r, "recording") for r in recordings]
    out = _output_dir(output or Path("out") / f"impacts-{paths[0].name.split('.')[0]}", force)
    opt = DetectOptions(band_hz=tuple(band), window_mm=tuple(window), mains_hz=mains,
                        speed_change_tol=speed_tol / 100.0)
    report, wheels = analyse(paths, opt, share=share, range_mm=range_mm, bin_mm=bin_mm,
                             progress=_progress())
    with staged_dir(out, force) as stage:
        write_report(stage, report, wheels, plots=plots)
    for r in report["recordings"]:
        s = r["summary"]
        area = (f"fatigue area {s['fatigue_area_mm'][0]:.0f}-{s['fatigue_area_mm'][1]:.0f} mm "
                f"({100 * share:.0f} %), mode {s['mode_mm']:.0f} mm" if s else "no impact located")
        extra = [f"{len(r['anomalies'])} sensor anomalies" if r["anomalies"] else "",
                 f"{len(r['speed_change_trains'])} trains changed speed" if r["speed_change_trains"] else ""]
        trains = f"{len(r['trains'])} train{'s' if len(r['trains']) > 1 else ''}"
        typer.echo(f"{r['file']}: {r['wheels']} wheels in {trains}, {area}"
                   + "".join(f"; {e}" for e in extra if e))
    typer.echo(f"{out}: {'report.html, ' if plots else ''}report.json, wheels.csv")


@app.command("synth-impacts")
def synth_impacts_cmd(
    design: Path = typer.Argument(..., help="Design JSON or slice set the wheels roll over, or a compare folder of a scan (the measured crossing; give --design)."),
    target: Optional[Path] = typer.Option(None, "--design", help="With a compare folder: the design it was compared with."),
    output: Path = typer.Option(..., "-o", "--output", help="Recording: .csv, .csv.gz, .tdms, .h5."),
    wheels: Optional[int] = typer.Option(None, "--wheels", help="Number of wheels [default: 12 for ICM, 240 for day]."),
    train: str = typer.Option("ICM", "--train", help="ICM (one intercity EMU, 12 axles a unit) or day (trains of one or two units, one segment each)."),
    rate: float = typer.Option(10_000.0, "--rate", help="Sample rate (Hz), 5000 to 50000."),
    speed: float = typer.Option(130.0, "--speed", help="Train speed (km/h); day: the mean of the trains' speeds (sd 10 km/h, within 100-140 km/h)."),
    missing: float = typer.Option(0.01, "--missing", help="Probability that a sensor pulse is missing."),
    doubled: float = typer.Option(0.01, "--doubled", help="Probability that a sensor pulse is doubled."),
    noise: float = typer.Option(2.0, "--noise", help="Acceleration noise (m/s^2 rms)."),
    seed: int = typer.Option(0, "--seed", help="Random seed (same seed, same bytes)."),
    wheel_profiles: Optional[List[str]] = typer.Option(None, "--wheel-profiles", help="The wheels' measured profiles (MiniProf .whl, SIMPACK .prw, s_mm,f_mm .csv), a folder of .whl/.prw files, or S1002 / HIT-standin; repeat for a fleet [default: 25 % new S1002, 75 % HIT stand-in]."),
    wheel_weights: Optional[str] = typer.Option(None, "--wheel-weights", help="Share of the wheels on each --wheel-profiles profile, comma-separated [default: equal]."),
    force: bool = typer.Option(False, "--force", help="Overwrite existing recording and truth files."),
):
    """Synthetic impact recording of trains over a crossing, with each wheel's true impact.

    Every wheel is a simulated passage (worn S1002 to HIT stand-in profiles, lateral
    positions); sensor pulses, noise, 50 Hz mains, spikes, missing and doubled pulses are
    added. The truth goes to <recording>.truth.json.

    Example: crossgauge synth-impacts optimisation/ref.json --train ICM -o icm.csv.gz
    """
    from .._io import atomic_write_text, check_output_file
    from .._json import dumps
    from ..geometry import load_crossing
    from .recording import SAMPLE_RATE_RANGE_HZ, SUFFIXES, write_recording
    from .synth import DECIMALS, TRAINS, SynthOptions, synth_impacts

    if train not in TRAINS:
        raise CrossgaugeError(f"--train {train}: give ICM or day")
    n = wheels if wheels is not None else (12 if train == "ICM" else 240)
    # 10000 wheels take about half an hour of simulation: more is a job for a cluster
    _number(n, "--wheels", "wheels", lo=1, hi=10_000)
    _number(rate, "--rate", "Hz", lo=SAMPLE_RATE_RANGE_HZ[0], hi=SAMPLE_RATE_RANGE_HZ[1])
    # the population's passenger speeds: 100-140 km/h (crossgauge.impacts.population)
    _number(speed, "--speed", "km/h", lo=100.0, hi=140.0)
    _number(missing, "--missing", "(a probability)", lo=0.0, hi=0.2)
    _number(doubled, "--doubled", "(a probability)", lo=0.0, hi=0.2)
    _number(noise, "--noise", "m/s^2", lo=0.0, hi=200.0)
    from .predict_cli import _wheel_fleet

    fleet, fleet_weights = _wheel_fleet(wheel_profiles or [], wheel_weights, None, None)
    if fleet:  # read and checked now: a bad profile is refused before anything is written
        from .population import Population

        Population(n_wheels=1, wheel_profiles=fleet, wheel_weights=fleet_weights)
    design = _input(design, "design", folder_ok=True)
    if design.is_dir() and not (design / "report.json").is_file():
        raise CrossgaugeError(f"{design} is a folder without report.json: give a design, a slice "
                              f"set or the folder `crossgauge compare` wrote")
    if design.is_dir() and target is None:
        raise CrossgaugeError(f"{design} is a compare folder: give --design, the design it was "
                              f"compared with")
    target = _input(target, "--design") if target is not None else None
    if not output.name.lower().endswith(SUFFIXES):
        raise CrossgaugeError(f"cannot write {output.name}: give an output ending in "
                              f"{' or '.join(SUFFIXES)}")
    check_output_file(output, force)
    truth_path = output.with_name(output.name + ".truth.json")
    check_output_file(truth_path, force)
    if design.is_dir():  # a scanned crossing: the design plus the measured deviations
        from .measured import deviation_from_compare, measured_crossing

        base = load_crossing(target)
        dev, _ = deviation_from_compare(design, base)
        crossing = measured_crossing(base, dev, f"{base.name}-measured")
    else:
        crossing = load_crossing(design)
    opt = SynthOptions(train=train, wheels=int(n), sample_rate_hz=rate, speed_kmh=speed,
                       missing=missing, doubled=doubled, noise_ms2=noise, seed=seed,
                       wheel_profiles=fleet, wheel_weights=fleet_weights)
    rec, truth = synth_impacts(crossing, opt, progress=_progress(), bar=_bar("passages"))
    write_recording(rec, output, DECIMALS)
    atomic_write_text(truth_path, dumps(truth))
    typer.echo(f"{output}: {len(truth['wheels'])} wheels in {len(truth['trains'])} train(s), "
               f"{rec.duration_s:.1f} s at {rate / 1e3:g} kHz; truth in {truth_path.name}")
