"""Command line: parse arguments, call one entry function, print. Nothing imports this.

Exit codes scripts can trust: 0 success (compare: within tolerance), 1 compare's "outside
tolerance" only, 2 a user error (one line on stderr: the problem and the fix, a
CrossgaugeError), 3 an internal error (one line naming the crash log that holds the
traceback; the traceback on the terminal only with --debug).
Every path and number is checked before the work starts.
Heavy libraries are imported inside the commands so `crossgauge --help` stays instant.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import List, Optional

import typer

from . import __version__
from .errors import CrossgaugeError

EXIT_USER_ERROR = 2
EXIT_INTERNAL_ERROR = 3
_DEBUG = {"on": False}

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    # plain click help: the rich help formatter alone costs ~0.15 s of start-up
    rich_markup_mode=None,
    help="crossgauge: railway turnout crossings, from design to measuring templates.\n\n"
    "Example: crossgauge make-templates optimisation/ref.json -o out/ref-templates",
    # 100 columns: command summaries and one-line examples stay whole (copy-paste)
    context_settings={"help_option_names": ["-h", "--help"], "terminal_width": 100,
                      "max_content_width": 100},
)


def _version(value: bool):
    if value:
        typer.echo(f"crossgauge {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
    debug: bool = typer.Option(False, "--debug", help="Show the traceback of an internal error."),
):
    _DEBUG["on"] = debug


# ----------------------------------------------------------------- checks before the work
def _input(path: Path, what: str, *, folder_ok: bool = False) -> Path:
    """An existing input file (a folder only where one is accepted).

    A relative path missing in the working folder but shipped with crossgauge
    (optimisation/ref.json, templates/device-1in9.toml, simulation/..., samples/...) is
    the installed copy, so the documented commands work from any folder."""
    from .shipped import FOLDERS, shipped

    p = Path(path)
    if not p.exists() and not p.is_absolute() and p.parts and p.parts[0] in FOLDERS:
        packaged = shipped(*p.parts)
        if packaged.exists():
            p = packaged
    if not p.exists():
        raise CrossgaugeError(f"{what} {path} not found: check the path")
    if p.is_dir() and not folder_ok:
        raise CrossgaugeError(f"{what} {path} is a folder: give a file")
    if not os.access(p, os.R_OK):
        raise CrossgaugeError(f"{what} {path} is not readable: check its permissions")
    return p


def _number(value: float, option: str, unit: str, *, lo: float | None = None,
            hi: float | None = None, lo_open: bool = False) -> None:
    """A finite number within [lo, hi] (lo excluded with lo_open), else a one-line error."""
    import math

    ok = math.isfinite(value) and (lo is None or (value > lo if lo_open else value >= lo)) \
        and (hi is None or value <= hi)
    if not ok:
        if lo is not None and hi is not None:
            want = f"{'more than' if lo_open else 'from'} {lo:g} {'and at most' if lo_open else 'to'} {hi:g}"
        elif lo is not None:
            want = f"{'more than' if lo_open else 'at least'} {lo:g}"
        elif hi is not None:
            want = f"at most {hi:g}"
        else:
            want = "(finite)"
        raise CrossgaugeError(f"{option} {value:g}: give a number {want} {unit}".rstrip())


def _wear_input(wear: Path | None) -> list:
    """The wear patches of a --wear JSON: a list of patches or a truth file holding one
    (`synth-scan`'s, `synth-photos`'), [] without --wear."""
    import json

    if wear is None:
        return []
    p = _input(wear, "--wear")
    try:
        data = json.loads(p.read_text())
    except (OSError, ValueError) as err:
        raise CrossgaugeError(f"--wear {wear}: not readable JSON ({err}); give a list of patches") from None
    return data["wear"] if isinstance(data, dict) and "wear" in data else data


def _say_if_compiling() -> None:
    """One line when numba's cache is empty: the first run compiles the kernels (~10 s)."""
    cache = Path(os.environ.get("NUMBA_CACHE_DIR", ""))
    if not cache.is_dir() or not any(cache.rglob("*.nbi")):
        _progress()("compiling the kernels once (about 10 s; see `crossgauge warm-up`)")


def _output_dir(out: Path, force: bool) -> Path:
    from ._io import check_output_dir

    check_output_dir(out, force)
    return out


def _output_file(out: Path, force: bool, suffixes: tuple[str, ...]) -> Path:
    from ._io import check_output_file

    if out.suffix.lower() not in suffixes:
        raise CrossgaugeError(f"cannot write {out.name}: give an output ending in {' or '.join(suffixes)}")
    check_output_file(out, force)
    return out


def _progress():
    from rich.console import Console

    console = Console(stderr=True)
    return lambda msg: console.print(f"[dim]…[/dim] {msg}")


@app.command("model")
def model_cmd(
    design: Path = typer.Argument(..., help="Design JSON or slice set (.slcs, .csv)."),
    output: Path = typer.Option(..., "-o", "--output", help="Output mesh, .stl or .ply (mm)."),
    tolerance: float = typer.Option(0.02, help="Largest loft error between stations (mm), 0.001 to 1."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing output file."),
):
    """Write the 3-D running part (wing rails and nose) as a watertight solid.

    Example: crossgauge model optimisation/ref.json -o crossing.stl
    """
    from .geometry import load_crossing
    from .geometry.solid import write_mesh

    # below 1 µm the loft has millions of triangles for no measurable gain; above 1 mm
    # the solid no longer follows the design within what a template checks
    _number(tolerance, "--tolerance", "mm", lo=0.001, hi=1.0)
    design = _input(design, "design")
    _output_file(output, force, (".stl", ".ply"))
    crossing = load_crossing(design)
    solid = crossing.solid(tolerance=tolerance)
    write_mesh(solid, output)
    lo, hi = solid.bounding_box()[:3], solid.bounding_box()[3:]
    typer.echo(
        f"{output}: {solid.num_tri()} triangles, volume {solid.volume() / 1e6:.3f} dm³, "
        f"x {lo[0]:.0f}..{hi[0]:.0f} mm, watertight manifold (mm, design frame)"
    )


@app.command("make-templates")
def make_templates_cmd(
    design: Path = typer.Argument(..., help="Design JSON or slice set (.slcs, .csv)."),
    output: Optional[Path] = typer.Option(None, "-o", "--output",
                                          help="Output folder [default: templates/<name>]."),
    device: Optional[Path] = typer.Option(None, "--device",
                                          help="Device TOML [default: by crossing number]."),
    kerf: bool = typer.Option(False, "--kerf", help="Also write kerf-compensated DXFs (_kerf in the name)."),
    r12: bool = typer.Option(False, "--r12", help="Also write DXF R12 POLYLINE copies for old cutting "
                                                  "controllers (_r12 in the name), beside the R2000 files."),
    force: bool = typer.Option(False, "--force", help="Replace an earlier crossgauge output folder."),
):
    """Make the measuring device: template plates (DXF, STL), sheet, bar, assembly.

    Writes plate DXFs and STLs, the nested cutting sheet, the bar, assembly.stl, a
    drawing sheet and manifest.json.

    Example: crossgauge make-templates optimisation/ref.json -o out/ref-templates
    """
    from ._io import sha256_file
    from .geometry import load_crossing
    from .templates import load_device, make_templates
    from .templates.device import default_device_path

    design = _input(design, "design")
    device = _input(device, "--device") if device is not None else None
    if output is not None:
        _output_dir(output, force)
    crossing = load_crossing(design)
    n = getattr(getattr(crossing, "design", None), "crossing_number", None)
    device_path = device or default_device_path(n)
    dev = load_device(device_path)
    out = _output_dir(output or Path("templates") / crossing.name, force)
    inputs = {
        "design": {"path": _shown(design, out), "sha256": sha256_file(design)},
        "device": {"path": _shown(device_path, out), "sha256": sha256_file(device_path)},
    }
    manifest = make_templates(crossing, dev, out, inputs=inputs, force=force, kerf=kerf,
                              r12=r12, progress=_progress())
    _print_table(manifest, out)


@app.command("contact")
def contact_cmd(
    rail: str = typer.Option(..., "--rail", help="54E1, 60E1, a rail profile file, a design JSON or a slice set."),
    wheel: str = typer.Option("S1002", "--wheel", help="S1002, HIT-standin, or a wheel profile file."),
    x: float = typer.Option(0.0, "--x", help="Axle position x (mm from TP; any value on a plain rail)."),
    y: float = typer.Option(0.0, "--y", help="Lateral wheelset displacement (mm, + towards the field side)."),
    load: float = typer.Option(89000.0, "--load", help="Vertical wheel load (N)."),
    normal: str = typer.Option("strip", "--normal",
                               help="Normal contact: strip (from the actual gap, as simulate), hertz, or bem "
                                    "(boundary elements over the same gap: the accurate reference, ~0.3 s)."),
    as_json: bool = typer.Option(False, "--json", help="Print the full report as JSON."),
):
    """Quasi-static contact of one wheel on a rail profile or crossing.

    Every patch with its contact point on rail and wheel, contact angle, normal force,
    a, b and p0 (the strip method's; Hertz's with --normal hertz; with --normal bem the
    boundary-element maximum pressure, a and b not given).

    Example: crossgauge contact --rail optimisation/ref.json --wheel S1002 --x 400 --y 0 --load 89000
    """
    import json

    from .contact.quasistatic import METHODS, contact_report, format_report

    # beyond ±50 mm the wheel (tread 135 mm) has left the 70 mm rail head
    _number(y, "--y", "mm (lateral wheelset displacement)", lo=-50.0, hi=50.0)
    _number(load, "--load", "N", lo=0.0, lo_open=True)
    if normal not in METHODS:
        raise CrossgaugeError(f"--normal {normal!r}: use {', '.join(METHODS[:-1])} or {METHODS[-1]}")
    rail_arg = rail
    if Path(rail).suffix.lower() in (".json", ".slcs") or Path(rail).exists():
        path = _input(Path(rail), "--rail")
        rail_arg = str(path)
        if path.suffix.lower() in (".json", ".slcs"):
            from .geometry import load_crossing

            rail_arg = load_crossing(path)
            lo, hi = rail_arg.x_extent
            _number(x, "--x", f"mm from TP on {rail_arg.name} (its modelled length)", lo=lo, hi=hi)
    else:
        _number(x, "--x", "mm")
    report = contact_report(rail_arg, wheel, x, y, load, normal=normal)
    typer.echo(json.dumps(report, indent=2, sort_keys=True) if as_json else format_report(report))


@app.command("simulate")
def simulate_cmd(
    design: Path = typer.Argument(..., help="Design JSON or slice set (.slcs, .csv)."),
    wheel: str = typer.Option("S1002", "--wheel", help="S1002, HIT-standin, or a profile file."),
    speed: float = typer.Option(140.0, "--speed", help="Speed in km/h."),
    scenario: Optional[Path] = typer.Option(None, "--scenario",
                                            help="Scenario TOML [default: simulation/virm-140.toml]."),
    irregularity: Optional[str] = typer.Option(None, "--irregularity",
                                               help="irr_1, irr_2, or a CSV (x_mm,dz_mm or x_mm,dy_mm)."),
    output: Optional[Path] = typer.Option(None, "-o", "--output",
                                          help="Output folder [default: out/<design>-<wheel>]."),
    as_json: bool = typer.Option(False, "--json", help="Print summary.json to stdout."),
    force: bool = typer.Option(False, "--force", help="Replace an earlier crossgauge output folder."),
):
    """Run a wheelset over the crossing: forces, pressure, wear, fatigue zone.

    Main facing direction: contact forces, pressure S = 3Fn/(2 pi a b), wear index W,
    and where the wheel lands on the nose.

    Example: crossgauge simulate optimisation/ref.json --wheel S1002 --speed 140 -o out/ref-s1002
    """
    from ._io import staged_dir
    from .damage import evaluate, write_outputs
    from .dynamics import simulate
    from .geometry import load_crossing

    # the scenario's model (rigid wheelset on a moving track) is for line speeds
    _number(speed, "--speed", "km/h", lo=0.0, hi=400.0, lo_open=True)
    design = _input(design, "design")
    scenario = _input(scenario, "--scenario") if scenario is not None else None
    if irregularity is not None and Path(irregularity).suffix.lower() == ".csv":
        irregularity = str(_input(Path(irregularity), "--irregularity"))
    if output is not None:
        _output_dir(output, force)
    crossing = load_crossing(design)
    out = _output_dir(output or Path("out") / f"{crossing.name}-{Path(wheel).stem}", force)
    _say_if_compiling()
    result = simulate(crossing, wheel, speed_kmh=speed, scenario=scenario,
                      irregularity=irregularity, progress=_bar("simulating"))
    summary = evaluate(result)
    with staged_dir(out, force) as stage:
        write_outputs(result, summary, stage)
    if as_json:
        typer.echo((out / "summary.json").read_text().rstrip())
        return
    d = summary.to_dict()
    wing = (f"; wing-rail maximum {d['max_wing_pressure_mpa']:.0f} MPa at x = "
            f"{d['max_wing_pressure_x_mm']:.0f} mm EXCEEDS it" if d.get("wing_exceeds_nose") else "")
    transition = "none" if d["transition_x_mm"] is None else f"x = {d['transition_x_mm']:.0f} mm"
    typer.echo(
        f"{out}: fatigue zone (nose maximum) {d['max_nose_pressure_mpa']:.0f} MPa at x = "
        f"{d['max_nose_pressure_x_mm']:.0f} mm{wing}; max normal force "
        f"{d['max_normal_force_n'] / 1e3:.1f} kN, KS pressure {d['ks_pressure_mpa']:.0f} MPa, KS wear "
        f"{d['ks_wear_n']:.1f} N, transition at {transition} ({d['normal_contact']} normal contact)"
    )


@app.command("warm-up")
def warm_up_cmd():
    """Compile the contact and dynamics kernels once (about 10 s) and build the reference
    crossing's contact tables, so that later commands start at full speed.

    numba keeps the compiled kernels in the cache folder ($CROSSGAUGE_CACHE, default
    ~/.cache/crossgauge: numba/ and tables/); `make setup` runs this after installing.
    Run it again after installing another version.

    Example: crossgauge warm-up
    """
    import time

    from ._io import cache_dir
    from .dynamics import simulate
    from .geometry import load_crossing
    from .shipped import shipped

    t0 = time.perf_counter()
    simulate(load_crossing(shipped("optimisation", "ref.json")), "S1002", progress=_bar("warming up"))
    typer.echo(f"kernels compiled and cached in {os.environ.get('NUMBA_CACHE_DIR')}, reference tables "
               f"in {cache_dir() / 'tables'} ({time.perf_counter() - t0:.0f} s)")


def _read_matrix(path: Path, what: str):
    """A 4x4 rigid transform from JSON ([[...]] or {"matrix": [[...]]}) or whitespace text."""
    import json

    import numpy as np

    try:
        text = path.read_text()
        data = json.loads(text) if path.suffix.lower() == ".json" else None
        if isinstance(data, dict):
            data = data.get("matrix", data.get("transform"))
        m = np.asarray(data if data is not None else np.loadtxt(path, ndmin=2), dtype=float)
    except (OSError, ValueError, TypeError) as err:
        raise CrossgaugeError(f"{what} {path}: cannot read a 4x4 matrix ({err}); "
                              f"give JSON [[r11,r12,r13,tx],...] or 4 lines of 4 numbers") from None
    if m.shape != (4, 4):
        raise CrossgaugeError(f"{what} {path}: has shape {m.shape}, give a 4x4 transform (mm)")
    if not np.isfinite(m).all():
        raise CrossgaugeError(f"{what} {path}: holds NaN or infinite numbers: give a finite 4x4 transform (mm)")
    R = m[:3, :3]
    if (np.abs(m[3] - [0, 0, 0, 1]).max() > 1e-9 or np.abs(R.T @ R - np.eye(3)).max() > 1e-3
            or np.linalg.det(R) < 0):
        raise CrossgaugeError(f"{what} {path}: not a rigid transform (its 3x3 part must be a rotation, "
                              f"its last row 0 0 0 1): give a rotation and a shift (mm), no scaling")
    return m


@app.command("compare")
def compare_cmd(
    scans: List[Path] = typer.Argument(..., help="Point cloud (.ply .pcd .xyz .pts .csv .e57 .las .laz) or a folder of profiles (.csv, .ban); several point clouds of one crossing (scanner positions) are merged; or many scans: a register CSV (id,design,templates,scans,date) or a folder of scans."),
    design: Optional[Path] = typer.Option(None, "--design", help="Target design JSON or slice set (a register names one per crossing)."),
    templates: Optional[Path] = typer.Option(None, "--templates",
                                             help="A template package folder or its manifest.json [default: the crossing's default device]."),
    output: Optional[Path] = typer.Option(None, "-o", "--output",
                                          help="Report folder [default: out/compare-<scan>]."),
    units: str = typer.Option("auto", "--units", help="Scan units mm, m, in, ft or auto (from the scan's size and shape; the evidence goes into the report)."),
    init: Optional[Path] = typer.Option(None, "--init", help="Initial scan-to-design transform, 4x4 (JSON or text, mm)."),
    landmarks: Optional[Path] = typer.Option(None, "--landmarks",
                                             help="CSV of point pairs: scan x,y,z then design x,y,z (mm), three or more."),
    void_tol: float = typer.Option(0.5, "--void-tol", help="Largest void under a template within tolerance (mm)."),
    grind_tol: float = typer.Option(0.3, "--grind-tol", help="Largest material above the template edge within tolerance (mm)."),
    depth_per_pass: float = typer.Option(0.2, "--depth-per-pass", help="Grinding depth per pass for the plan (mm)."),
    plots: bool = typer.Option(True, "--plots/--no-plots", help="Write PNG maps, profile plots and report.html."),
    ignore_integrity: bool = typer.Option(False, "--ignore-integrity",
                                          help="Use a template package whose files differ from its manifest's SHA-256 (the report says so)."),
    workers: Optional[int] = typer.Option(None, "--workers", help="Many scans: local worker processes [default: 1]."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Many scans: Dask scheduler address tcp://host:port."),
    force: bool = typer.Option(False, "--force", help="Replace an earlier crossgauge output folder."),
):
    """Compare a laser scan with the design and templates: voids, grinding plan.

    Registration, signed deviations (negative: material missing, positive: above the
    design), voids and grinding targets per template station, grinding plan.
    Exit 0 within tolerance, 1 outside, 2 bad input. Many scans (a register or a folder):
    summary.csv and summary.html rank the crossings by urgency, wear rate and forecast;
    exit 1 if any is outside tolerance, 2 if a scan could not be measured.

    Example: crossgauge compare samples/scans/ref_worn.ply --design optimisation/ref.json -o out/worn
    """
    import numpy as np

    from .geometry import load_crossing
    from .scan import CompareOptions, compare
    from .scan.network import is_register, is_scan_folder

    if units not in ("auto", "mm", "m", "in", "ft"):
        raise CrossgaugeError(f"--units {units}: give mm, m, in, ft or auto")
    # a tolerance of 0 is legitimate (any deviation fails), a negative one is not; 50 mm is
    # more than a whole rail head can lose
    _number(void_tol, "--void-tol", "mm", lo=0.0, hi=50.0)
    _number(grind_tol, "--grind-tol", "mm", lo=0.0, hi=50.0)
    # a grinding pass takes off a few tenths of a millimetre; 0 would need infinite passes
    _number(depth_per_pass, "--depth-per-pass", "mm", lo=0.0, hi=5.0, lo_open=True)
    scans = [_input(s, "scan", folder_ok=True) for s in scans]
    scan = scans[0]
    if len(scans) > 1:  # several scanner positions of one crossing: point-cloud files only
        for s in scans:
            if s.is_dir() or is_register(s):
                raise CrossgaugeError(f"scan {s}: a {'folder' if s.is_dir() else 'register'} is "
                                      "compared on its own: give it alone, or only point-cloud "
                                      "files together")
    network = len(scans) == 1 and (is_register(scan) or is_scan_folder(scan))
    if scan.is_dir() and not network and not (scan / "stations.csv").is_file():
        raise CrossgaugeError(f"scan {scan} is a folder without stations.csv or scans: give a point cloud "
                              f"file, a folder of profiles with their stations.csv, or a folder of scans")
    if design is not None or not network:
        if design is None:
            raise CrossgaugeError("compare needs --design: the target design JSON or slice set")
        design = _input(design, "--design")
    templates = _input(templates, "--templates", folder_ok=True) if templates is not None else None
    init = _input(init, "--init") if init is not None else None
    landmarks = _input(landmarks, "--landmarks") if landmarks is not None else None
    if workers is not None or scheduler is not None:
        if not network:
            raise CrossgaugeError("--workers and --scheduler are for many scans: give a register "
                                  "CSV or a folder of scans")
    out = None if network else _output_dir(output or Path("out") / f"compare-{scan.stem}", force)
    lm = None
    if landmarks is not None:
        try:
            lm = np.loadtxt(landmarks, delimiter=",", ndmin=2, comments="#")
        except (OSError, ValueError) as err:
            raise CrossgaugeError(f"--landmarks {landmarks}: cannot read ({err}); give CSV rows "
                                  f"sx,sy,sz,dx,dy,dz in mm") from None
        if lm.shape[1] != 6 or len(lm) < 3:
            raise CrossgaugeError(f"--landmarks {landmarks}: give three or more rows of 6 numbers "
                                  f"(scan x,y,z, design x,y,z)")
        lm = tuple(map(tuple, lm))
    T0 = tuple(map(tuple, _read_matrix(init, "--init"))) if init is not None else None
    opt = CompareOptions(void_tol_mm=void_tol, grind_tol_mm=grind_tol, depth_per_pass_mm=depth_per_pass,
                         units=None if units == "auto" else units, init=T0, landmarks=lm,
                         plots=plots, ignore_integrity=ignore_integrity)
    if network:
        return _compare_network(scan, design, templates, output, opt, workers, scheduler, force)
    crossing = load_crossing(design)
    report = compare(scans if len(scans) > 1 else scan, crossing, out, templates_manifest=templates,
                     options=opt, force=force, progress=_progress())
    from .scan.report import terminal_line

    typer.echo(terminal_line(report, out))
    for w in report.get("warnings", []):
        typer.echo(f"warning: {w}", err=True)
    if not report["summary"]["within_tolerance"]:
        raise typer.Exit(1)


def _compare_network(scan, design, templates, output, opt, workers, scheduler, force):
    """compare over a register or a folder of scans: the summary line, then the exit code
    (1: a crossing outside tolerance; 2: a scan could not be measured)."""
    from .scan.network import folder_jobs, is_register, read_register, run_network

    if workers is not None and workers < 1:
        raise CrossgaugeError(f"--workers {workers}: give 1 or more")
    if is_register(scan):
        if design is not None or templates is not None:
            raise CrossgaugeError("a register names each crossing's design and templates: "
                                  "drop --design and --templates")
        jobs = read_register(scan)
    else:
        jobs = folder_jobs(scan, design, templates)
    out = output or Path("out") / f"network-{scan.stem}"
    res = run_network(jobs, out, opt, workers=workers, scheduler=scheduler, force=force,
                      progress=_progress())
    rows = res["rows"]
    n_out = sum(r["status"] == "OUTSIDE tolerance" for r in rows)
    top = rows[0]
    typer.echo(f"{out}/summary.html: {len(rows)} crossings, {len(jobs)} scans; {n_out} outside "
               f"tolerance, {res['failed']} scans failed; most urgent: {top['id']} "
               f"({top['status']}{', ' + top['worst_template'] if top['worst_template'] else ''})")
    if res["internal"]:
        first = next(r for r in res["results"] if r["internal"])
        raise RuntimeError(f"{res['internal']} scans hit an internal error (first: "
                           f"{first['job'].folder}: {first['error']}); tracebacks in their "
                           f"error.txt under {out}")
    if res["failed"]:
        first = next(r for r in res["results"] if r["error"])
        raise CrossgaugeError(f"{res['failed']} of {len(jobs)} scans could not be measured "
                              f"(first: {first['job'].folder}: {first['error']}); the others "
                              f"are in {out}/summary.html")
    if n_out:
        raise typer.Exit(1)


@app.command("synth-scan")
def synth_scan_cmd(
    design: Path = typer.Argument(..., help="Design JSON or slice set to scan."),
    output: Path = typer.Option(..., "-o", "--output", help="Scan file: .ply .pcd .xyz .pts or .csv."),
    wear: Optional[Path] = typer.Option(None, "--wear", help="Wear JSON: a list of patches (crossgauge.scan.wear) or a scan's truth file [default: as designed]."),
    pose: str = typer.Option("random", "--pose", help="random (seeded), level (a levelled scanner: any heading, tilt up to 1 deg), identity, or a 4x4 design-to-scan transform file."),
    units: str = typer.Option("mm", "--units", help="Units written: mm or m."),
    track: bool = typer.Option(False, "--track", help="Scan in track: bearers, ballast, fastenings, other rails and a check rail around the crossing, seen from one scanner position (crossgauge.scan.track)."),
    bearers: bool = typer.Option(True, "--bearers/--no-bearers", help="With --track: bearers under the crossing."),
    ballast: bool = typer.Option(True, "--ballast/--no-ballast", help="With --track: crib ballast between the bearers."),
    fastenings: bool = typer.Option(True, "--fastenings/--no-fastenings", help="With --track: fastening clips on the rail feet."),
    check_rail: bool = typer.Option(True, "--check-rail/--no-check-rail", help="With --track: the check rail opposite the crossing."),
    other_rails: bool = typer.Option(True, "--other-rails/--no-other-rails", help="With --track: the turnout's other rails."),
    scanner_y: float = typer.Option(-2200.0, "--scanner-y", help="With --track: lateral position of the scanner (mm, design frame; negative: the main route's side)."),
    scanner_z: float = typer.Option(1300.0, "--scanner-z", help="With --track: height of the scanner above the running surface (mm)."),
    x_range: Optional[str] = typer.Option(None, "--x-range", help="Part of the crossing scanned: X0,X1 (mm from TP) [default: all of it]."),
    offset_m: Optional[str] = typer.Option(None, "--offset-m", help="National-grid or UTM origin added to the coordinates: E,N,H in metres (e.g. 155000,463000,30)."),
    intensity: bool = typer.Option(False, "--intensity", help="Write the laser return intensity."),
    float32: bool = typer.Option(False, "--float32", help="Single-precision coordinates (too coarse far from the origin: compare refuses them)."),
    noise: float = typer.Option(0.02, "--noise", help="Gaussian noise, standard deviation (mm)."),
    outliers: float = typer.Option(0.001, "--outliers", help="Fraction of outlier points."),
    line_spacing: float = typer.Option(1.0, "--line-spacing", help="Scan line spacing along the crossing (mm)."),
    point_spacing: float = typer.Option(0.3, "--point-spacing", help="Point spacing along a scan line (mm)."),
    seed: int = typer.Option(0, "--seed", help="Random seed (same seed, same bytes)."),
    normals: bool = typer.Option(False, "--normals", help="Write normals."),
    colours: bool = typer.Option(False, "--colours", help="Write colours."),
    ascii_: bool = typer.Option(False, "--ascii", help="ASCII PLY/PCD instead of binary."),
    force: bool = typer.Option(False, "--force", help="Overwrite existing scan and truth files."),
):
    """Make a realistic synthetic scan of a design, with its truth beside it.

    Scan lines, occlusion, noise, outliers, a rigid pose, wear or weld build-up; the
    applied pose and wear go to <scan>.truth.json.

    Example: crossgauge synth-scan optimisation/ref.json --wear samples/scans/ref_worn.ply.truth.json -o worn.ply
    """

    from .geometry import load_crossing
    from .scan import synth_scan
    from .scan.io import SCAN_SUFFIXES

    if units not in ("mm", "m"):
        raise CrossgaugeError(f"--units {units}: give mm or m")
    # upper limits: 10 mm of noise swamps any wear a scan is for (a few mm); beyond half
    # outliers a scan is not a scan; lines 100 mm or points 10 mm apart miss the nose and
    # the template stations altogether
    _number(noise, "--noise", "mm (standard deviation)", lo=0.0, hi=10.0)
    _number(outliers, "--outliers", "(a fraction of the points)", lo=0.0, hi=0.5)
    _number(line_spacing, "--line-spacing", "mm", lo=0.0, hi=100.0, lo_open=True)
    _number(point_spacing, "--point-spacing", "mm", lo=0.0, hi=10.0, lo_open=True)
    design = _input(design, "design")
    _output_file(output, force, SCAN_SUFFIXES)
    _output_file(output.with_name(output.name + ".truth.json"), force, (".json",))
    wear_list = _wear_input(wear)
    if pose in ("random", "level", "identity"):
        pose_arg = pose
    else:
        pose_arg = _read_matrix(_input(Path(pose), "--pose"), "--pose")
    def numbers(text, n, what):
        try:
            v = [float(t) for t in text.split(",")]
        except ValueError:
            v = []
        if len(v) != n:
            raise CrossgaugeError(f"{what} {text!r}: give {n} numbers separated by commas")
        return v

    scene = None
    if track:
        from .scan.track import TrackScene

        scene = TrackScene(bearers=bearers, ballast=ballast, fastenings=fastenings,
                           check_rail=check_rail, other_rails=other_rails,
                           scanner_y_mm=scanner_y, scanner_z_mm=scanner_z)
    xr = tuple(numbers(x_range, 2, "--x-range")) if x_range is not None else None
    if xr is not None and not xr[0] < xr[1]:
        raise CrossgaugeError(f"--x-range {x_range}: give X0,X1 with X0 < X1 (mm)")
    off = [1000.0 * v for v in numbers(offset_m, 3, "--offset-m")] if offset_m is not None else None
    crossing = load_crossing(design)
    truth = synth_scan(crossing, output, wear=wear_list, pose=pose_arg, units=units, noise_mm=noise,
                       outlier_fraction=outliers, line_mm=line_spacing, point_mm=point_spacing,
                       seed=seed, normals=normals, colours=colours, binary=not ascii_, force=force,
                       scene=scene, x_range=xr, offset_mm=off, intensity=intensity,
                       double=not float32)
    typer.echo(f"{output}: {truth['points']} points ({units}); truth in {output.name}.truth.json")


@app.command("optimise")
def optimise_cmd(
    problem: Path = typer.Argument(..., help="Problem TOML (optimisation/opt1.toml)."),
    output: Optional[Path] = typer.Option(None, "-o", "--output",
                                          help="Optimum design JSON [default: the problem's output]."),
    workers: Optional[int] = typer.Option(None, "--workers", help="Local worker processes [default: cores]."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address tcp://host:port."),
    resume: bool = typer.Option(False, "--resume", help="Continue an interrupted run from its history file."),
    force: bool = typer.Option(False, "--force", help="Start afresh, replacing an earlier run's history and optimum."),
    method: Optional[str] = typer.Option(None, "--method",
                                         help="mam, cobyqa, cobyla, slsqp, nelder-mead, powell or "
                                              "differential-evolution [default: the problem file's, else cobyla]."),
):
    """Optimise a crossing geometry (Multipoint Approximation Method or a scipy method).

    Writes the optimum design, its history (JSONL, appended as evaluations finish) and
    plots.

    Example: crossgauge optimise optimisation/opt1.toml -o out/opt1.json
    """
    from .optimise.crossing import optimise_problem

    if workers is not None and workers < 1:
        raise CrossgaugeError(f"--workers {workers}: give 1 or more")
    if resume and force:
        raise CrossgaugeError("--resume continues the earlier run, --force replaces it: give one of them")
    if scheduler is not None and not scheduler.startswith(("tcp://", "tls://", "inproc://")):
        raise CrossgaugeError(f"--scheduler {scheduler}: give a Dask scheduler address tcp://host:port")
    given, problem = problem, _input(problem, "problem")
    if output is None and problem != given:  # the installed copy: write here, not into the package
        from .optimise.crossing import load_problem

        output = given.with_name(Path(load_problem(problem).output).name)
    if output is not None:
        _output_file(output, True, (".json",))  # the history decides below (--force/--resume)
    if method is not None:
        from .optimise.methods import _check_method

        method = _check_method(method)  # before the reference simulations
    s = optimise_problem(problem, output, workers=workers, scheduler=scheduler, resume=resume,
                         force=force, progress=_progress(), method=method)
    typer.echo(f"{s['files'][0]}: objective {s['objective']:.4f} (ref = 1), max g {s['max_g']:.3f}, "
               f"{s['nfev']} evaluations, {s['wall_s']:.0f} s; {s['message']}")


@app.command("robustness")
def robustness_cmd(
    designs: list[Path] = typer.Argument(..., help="Design JSONs (ref, opt1, opt2, ...)."),
    output: Path = typer.Option(Path("out/robustness"), "-o", "--output", help="Output folder."),
    wheel: Optional[list[str]] = typer.Option(None, "--wheel", help="Wheel (repeat) [default: S1002 and HIT-standin]."),
    irregularity: Optional[list[str]] = typer.Option(None, "--irregularity",
                                                     help="irr_1, irr_2 or CSV (repeat) [default: irr_1 and irr_2]."),
    speed: float = typer.Option(140.0, "--speed", help="Speed in km/h."),
    force: bool = typer.Option(False, "--force", help="Replace an earlier crossgauge output folder."),
    problem: Optional[list[Path]] = typer.Option(None, "--problem",
                                                 help="Problem TOML that produced a design (repeat): its fatigue "
                                                      "band [default: a problem beside the design naming it]."),
):
    """Designs under track irregularities: maximum pressure and its location.

    For each wheel and irregularity (the paper's Figures 21-22): a table, CSV, JSON and
    plots.

    Example: crossgauge robustness optimisation/ref.json optimisation/opt1.json optimisation/opt2.json
    """
    from .optimise.robustness import robustness

    _number(speed, "--speed", "km/h", lo=0.0, hi=400.0, lo_open=True)
    designs = [_input(d, "design") for d in designs]
    irregularity = [str(_input(Path(i), "--irregularity")) if Path(i).suffix.lower() == ".csv" else i
                    for i in irregularity or ()]
    _output_dir(output, force)
    _say_if_compiling()
    res = robustness(designs, output, wheels=tuple(wheel or ("S1002", "HIT-standin")),
                     irregularities=tuple(irregularity or ("irr_1", "irr_2")), speed_kmh=speed,
                     force=force, progress=_progress(),
                     problems=tuple(str(_input(p, "--problem")) for p in problem or ()))
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{output}: maximum pressure under irregularities, {speed:g} km/h")
    for col in ("design", "wheel", "irregularity", "max p MPa", "at x mm", "in band"):
        table.add_column(col)
    for r in res["rows"]:
        table.add_row(r["design"], r["wheel"], r["irregularity"], f"{r['max_pressure_mpa']:.0f}",
                      f"{r['max_pressure_x_mm']:.0f}", {True: "yes", False: "NO"}.get(r.get("in_band"), "-"))
    Console().print(table)


def _shown(path: Path, out: Path) -> str:
    """An input path as a manifest in `out` records it: relative to the output folder, so
    it is the same whichever folder the command ran in; a shipped file by its name in the
    package (crossgauge:templates/device-1in15.toml)."""
    from .shipped import FOLDERS, shipped

    p = Path(path).resolve()
    for folder in FOLDERS:
        root = shipped(folder).resolve()
        if p.is_relative_to(root):
            return f"crossgauge:{folder}/{p.relative_to(root).as_posix()}"
    return Path(os.path.relpath(p, Path(out).resolve())).as_posix()


def _bar(label: str):
    """A rich progress bar as a callable(done, total), shown on stderr when it is a
    terminal (elsewhere rich draws no bar, only a blank line when it stops)."""
    from rich.console import Console
    from rich.progress import Progress

    state = {}
    console = Console(stderr=True)

    def update(done, total):
        if not console.is_terminal:
            return
        if "p" not in state:
            state["p"] = Progress(transient=True, console=console)
            state["p"].start()
            state["task"] = state["p"].add_task(label, total=total)
        p = state["p"]
        p.update(state["task"], completed=done, total=total)
        if done >= total:
            p.stop()
            del state["p"]

    return update


def _print_table(manifest: dict, out: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{out}: {len(manifest['templates'])} templates for "
                        f"{manifest['design']['name']} ({manifest['design']['hash']})")
    for col in ("template", "x mm", "plate w x h mm", "measured bands y mm"):
        table.add_column(col)
    for t in manifest["templates"]:
        bands = ", ".join(f"{a:.1f}..{b:.1f}" for a, b in t["bands_mm"])
        table.add_row(t["id"], f"{t['x_mm']:+.0f}",
                      f"{t['plate_width_mm']:.1f} x {t['plate_height_mm']:.1f}", bands)
    Console().print(table)


def _crash_log() -> Path:
    """Write the current exception's traceback to a new file under the cache folder
    (crash/, see crossgauge._io.cache_dir), or the system temp folder if that fails."""
    import tempfile
    import time
    import traceback

    from ._io import cache_dir

    text = (f"crossgauge {__version__}, Python {sys.version.split()[0]}\n"
            f"command: {' '.join(sys.argv)}\nworking folder: {os.getcwd()}\n\n"
            + traceback.format_exc())
    stamp = time.strftime("%Y%m%d-%H%M%S")
    for folder in (cache_dir() / "crash", Path(tempfile.gettempdir())):
        try:
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / f"crossgauge-crash-{stamp}-{os.getpid()}.log"
            path.write_text(text, encoding="utf-8")
            return path
        except OSError:
            continue
    return Path("(no writable folder for the crash log)")


from .laser import cli as _laser_cli  # noqa: F401,E402  (read-profiles, calibrate-laser, synth-profiles)
from .impacts import cli as _impacts_cli  # noqa: F401,E402  (impacts, synth-impacts)
from .impacts import predict_cli as _predict_cli  # noqa: F401,E402  (predict)
from .photos import cli as _photos_cli  # noqa: F401,E402  (read-photos, synth-photos, calibration-board, calibrate-camera)


def main() -> None:
    try:
        # standalone_mode=False returns the code of a typer.Exit (compare's exit 1)
        rc = app(standalone_mode=False)
        if isinstance(rc, int) and rc:
            sys.exit(rc)
    except CrossgaugeError as err:
        typer.echo(f"crossgauge: error: {err}", err=True)
        sys.exit(EXIT_USER_ERROR)
    except KeyboardInterrupt:
        typer.echo("crossgauge: interrupted", err=True)
        sys.exit(130)
    except (typer.Exit, SystemExit) as ex:  # --help, --version
        code = getattr(ex, "exit_code", getattr(ex, "code", 0))
        sys.exit(code or 0)
    except Exception as err:
        # Usage errors (missing argument, bad number, unknown command). Recognised by their
        # interface, not their class: typer 0.29 ships its own copy of click, older typer
        # raises click's own classes.
        if type(err).__name__ == "NoArgsIsHelpError":  # bare `crossgauge`: the help itself
            typer.echo(err.format_message())
            sys.exit(2)
        if callable(getattr(err, "format_message", None)) and hasattr(err, "exit_code"):
            ctx = getattr(err, "ctx", None)
            where = f" (see: {ctx.command_path} --help)" if ctx is not None else ""
            typer.echo(f"crossgauge: error: {err.format_message()}{where}", err=True)
            sys.exit(2)
        if type(err).__name__ == "Abort":  # Ctrl-C at a prompt
            sys.exit(130)
        if _DEBUG["on"]:
            import traceback

            traceback.print_exc()
        log = _crash_log()
        typer.echo(f"crossgauge: internal error ({type(err).__name__}: {str(err)[:120]}); "
                   f"the traceback is in {log}: please report it with that file", err=True)
        sys.exit(EXIT_INTERNAL_ERROR)


if __name__ == "__main__":
    main()
