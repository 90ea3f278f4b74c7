"""Command `predict` (registered on crossgauge.cli's app): the fatigue area of a measured
crossing, beside the design's and after a grinding plan."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from ..cli import _bar, _input, _number, _output_dir, _progress, app
from ..errors import CrossgaugeError


def _numbers(text: str) -> tuple:
    """The comma-separated numbers of an option's text; () if one is not a number."""
    try:
        return tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        return ()


def _shares_ok(w: tuple, n: int) -> bool:
    """One non-negative share per class, not all zero."""
    return len(w) == n and min(w, default=-1.0) >= 0 and sum(w) > 0


def _wear_levels(text: str) -> tuple:
    levels = _numbers(text)
    if not levels or not all(0.0 <= w <= 1.0 for w in levels):
        raise CrossgaugeError(f"--wear-levels {text}: give comma-separated wear fractions from 0 "
                              "(new S1002) to 1 (HIT stand-in), e.g. 0,0.5,1")
    return levels


def _wear_weights(text, levels: tuple):
    """The shares of the wear levels: given, or the paper's 0.25/0.75 for levels 0,1, else
    None (equal)."""
    from .population import PAPER_WEAR_WEIGHTS

    if text is None:
        return PAPER_WEAR_WEIGHTS if levels == (0.0, 1.0) else None
    w = _numbers(text)
    if not _shares_ok(w, len(levels)):
        raise CrossgaugeError(f"--wear-weights {text}: give one non-negative share per wear level "
                              f"({len(levels)} for --wear-levels), not all zero, e.g. 0.25,0.75")
    return w


def _wheel_fleet(entries: list, weights_text, wear_levels, wear_weights) -> tuple:
    """(wheel_profiles, wheel_weights) of --wheel-profiles / --wheel-weights."""
    from .population import wheel_profile_paths

    if not entries:
        if weights_text is not None:
            raise CrossgaugeError("--wheel-weights without --wheel-profiles: give the wheel profiles they weigh")
        return (), None
    if wear_levels is not None or wear_weights is not None:
        raise CrossgaugeError("--wheel-profiles with --wear-levels/--wear-weights: give either measured "
                              "wheel profiles or wear levels of the S1002 -> HIT stand-in blend, not both")
    paths = wheel_profile_paths(entries)
    if weights_text is None:
        return paths, None
    w = _numbers(weights_text)
    if not _shares_ok(w, len(paths)):
        raise CrossgaugeError(f"--wheel-weights {weights_text}: give one non-negative share per wheel profile "
                              f"({len(paths)}: {', '.join(Path(x).stem for x in paths)}), not all zero")
    return paths, w


@app.command("predict")
def predict_cmd(
    source: Path = typer.Argument(..., help="A compare output folder (report.json, scan_deviation.ply) or a scan file (compared here first)."),
    design: Path = typer.Option(..., "--design", help="The design JSON the crossing was compared with."),
    grinding_plan: Optional[Path] = typer.Option(None, "--grinding-plan", help="A compare folder or its report.json: its stations' grinding passes are the plan."),
    recording: Optional[Path] = typer.Option(None, "--recording", help="Report of `crossgauge impacts` (report.json or its folder) for the same crossing: measured histograms beside the predicted ones."),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Report folder [default: out/predict-<source>]."),
    wheels: int = typer.Option(200, "--wheels", help="Wheel passages per crossing."),
    seed: int = typer.Option(0, "--seed", help="Seed of the wheel population."),
    wear_levels: Optional[str] = typer.Option(None, "--wear-levels", help="Wear fractions of the wheels, 0 new S1002 to 1 HIT stand-in (one contact table each) [default: 0,1]."),
    wear_weights: Optional[str] = typer.Option(None, "--wear-weights", help="Share of the wheels at each wear level, comma-separated [default: the paper's 0.25,0.75 for levels 0,1; else equal]."),
    wheel_profiles: Optional[List[str]] = typer.Option(None, "--wheel-profiles", help="Instead of the wear levels: a measured wheel profile (MiniProf .whl, SIMPACK .prw, s_mm,f_mm .csv), a folder of .whl/.prw files, or S1002 / HIT-standin; repeat for a fleet, one wear class (and contact table) each."),
    wheel_weights: Optional[str] = typer.Option(None, "--wheel-weights", help="Share of the wheels on each --wheel-profiles profile, comma-separated in their order (a folder's files sorted by name) [default: equal]."),
    speed: float = typer.Option(130.0, "--speed", help="Mean speed of the passenger trains (km/h)."),
    speed_sd: float = typer.Option(10.0, "--speed-sd", help="Standard deviation of the speeds (km/h)."),
    speed_max: float = typer.Option(140.0, "--speed-max", help="Line speed: no train is faster (km/h)."),
    freight_share: float = typer.Option(0.0, "--freight-share", help="Share of the wheels in freight trains, 80 +- 10 km/h in 60-100 km/h (0-1)."),
    lateral_sd: float = typer.Option(3.5, "--lateral-sd", help="Standard deviation of the lateral offsets (mm), truncated at the 7 mm flange play."),
    track: str = typer.Option("german-low", "--track", help="Spectrum of each passage's random track irregularity: german-low, german-high or none (ideal track)."),
    share: float = typer.Option(0.5, "--share", help="Share of the impacts the fatigue area holds (0-1)."),
    bin_mm: float = typer.Option(25.0, "--bin", help="Histogram bin width (mm)."),
    scenario: Optional[Path] = typer.Option(None, "--scenario", help="Scenario TOML [default: simulation/virm-140.toml]."),
    workers: int = typer.Option(1, "--workers", help="Local worker processes."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address tcp://host:port."),
    force: bool = typer.Option(False, "--force", help="Replace an earlier crossgauge output folder."),
):
    """Predicted fatigue area of a measured crossing from a population of passing wheels.

    The measured crossing (design sections plus compare's deviation), the design and,
    with --grinding-plan, the crossing after grinding each take the same wheels; their
    impact histograms and fatigue areas (the shortest range holding --share of the
    impacts) go side by side, with a recording's where given. Writes report.json,
    passages.csv, report.html.

    Example: crossgauge predict out/worn --design optimisation/ref.json --grinding-plan out/worn -o out/predict-worn
    """
    from ..geometry import load_crossing
    from .population import LATERAL_PLAY_MM, Population
    from .predict import predict

    if not 1 <= wheels <= 100_000:
        raise CrossgaugeError(f"--wheels {wheels}: give 1 to 100000 wheel passages")
    if workers < 1:
        raise CrossgaugeError(f"--workers {workers}: give 1 or more")
    if scheduler is not None and not scheduler.startswith(("tcp://", "tls://", "inproc://")):
        raise CrossgaugeError(f"--scheduler {scheduler}: give a Dask scheduler address tcp://host:port")
    _number(share, "--share", "(a fraction of the impacts)", lo=0.0, hi=1.0, lo_open=True)
    # a bin under 1 mm is below what a located impact resolves; over 500 mm it is the whole nose
    _number(bin_mm, "--bin", "mm", lo=1.0, hi=500.0)
    _number(speed, "--speed", "km/h", lo=0.0, hi=400.0, lo_open=True)
    _number(speed_sd, "--speed-sd", "km/h", lo=0.0, hi=50.0)
    _number(lateral_sd, "--lateral-sd", "mm", lo=0.0, hi=5.0)
    fleet, fleet_weights = _wheel_fleet(wheel_profiles or [], wheel_weights, wear_levels, wear_weights)
    levels = _wear_levels(wear_levels or "0,1")
    weights = _wear_weights(wear_weights, levels)
    _number(speed_max, "--speed-max", "km/h", lo=0.0, hi=400.0, lo_open=True)
    _number(freight_share, "--freight-share", "(a share of the wheels)", lo=0.0, hi=1.0)
    if speed > speed_max:
        raise CrossgaugeError(f"--speed {speed:g} km/h is above --speed-max {speed_max:g} km/h: give a mean "
                              "speed at or below the line speed")
    from ..dynamics.track_spectra import TRACK_SPECTRA

    if track != "none" and track not in TRACK_SPECTRA:
        raise CrossgaugeError(f"--track {track}: use one of {', '.join(TRACK_SPECTRA)} or none")
    # the population first: a bad wheel profile is refused before anything is read or written
    # speeds from the line speed down to 30 km/h below the mean (3 sd by default), no lower
    lo = max(1.0, min(speed, speed_max - 40.0, speed - 3 * speed_sd))
    pop = Population(n_wheels=wheels, wear_levels=levels, wear_weights=weights, speed_kmh=speed,
                     speed_sd_kmh=speed_sd, speed_range_kmh=(lo, speed_max), lateral_sd_mm=lateral_sd,
                     lateral_max_mm=min(LATERAL_PLAY_MM, 2.5 * lateral_sd), seed=seed,
                     freight_share=freight_share, track=track, wheel_profiles=fleet, wheel_weights=fleet_weights)
    src = _input(source, "source", folder_ok=True)
    if src.is_dir() and not (src / "report.json").is_file():
        raise CrossgaugeError(f"source {source} is a folder without report.json: give a compare "
                              "output folder or a scan file")
    design_path = _input(design, "--design")
    if design_path.suffix.lower() != ".json":
        raise CrossgaugeError(f"--design {design}: give the design JSON the crossing was compared with")
    plan = _input(grinding_plan, "--grinding-plan", folder_ok=True) if grinding_plan is not None else None
    rec = _input(recording, "--recording", folder_ok=True) if recording is not None else None
    sc = _input(scenario, "--scenario") if scenario is not None else None
    if sc is not None:
        from ..dynamics.scenario import load_scenario

        load_scenario(sc)
    out = _output_dir(output or Path("out") / f"predict-{src.name.split('.')[0]}", force)
    crossing = load_crossing(design_path)
    rep = predict(src, crossing, out, plan=plan, recording=rec, population=pop, scenario=sc,
                  workers=workers, scheduler=scheduler, share=share, bin_mm=bin_mm, force=force,
                  progress=_progress(), bar=lambda key: _bar(f"passages ({key.replace('_', ' ')})"))
    m, d = rep["crossings"]["measured"]["summary"], rep["crossings"]["design"]["summary"]
    typer.echo(f"{out}/report.html: measured crossing's fatigue area {m['fatigue_area_mm'][0]:.0f}-"
               f"{m['fatigue_area_mm'][1]:.0f} mm from TP (mode {m['mode_mm']:.0f} mm), design's "
               f"{d['fatigue_area_mm'][0]:.0f}-{d['fatigue_area_mm'][1]:.0f} mm; "
               + "; ".join(v["text"] for v in rep["moves"].values()))
