"""Command line: parse arguments, call one entry function, print. Nothing imports this.

Every user-caused problem is a CrossgaugeError: one line on stderr, exit code 2.
Heavy libraries are imported inside the commands so `crossgauge --help` stays instant.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer

from . import __version__
from .errors import CrossgaugeError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="crossgauge: railway turnout crossings, from design to measuring templates.\n\n"
    "Example: crossgauge make-templates optimisation/ref.json -o out/ref-templates",
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version(value: bool):
    if value:
        typer.echo(f"crossgauge {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="Print the version and exit."),
):
    pass


def _progress():
    from rich.console import Console

    console = Console(stderr=True)
    return lambda msg: console.print(f"[dim]…[/dim] {msg}")


@app.command("model")
def model_cmd(
    design: Path = typer.Argument(..., help="Design JSON or slice set (.slcs, .csv)."),
    output: Path = typer.Option(..., "-o", "--output", help="Output mesh, .stl or .ply (mm)."),
    tolerance: float = typer.Option(0.02, help="Largest loft error between stations (mm)."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing output file."),
):
    """Write the 3-D running part (wing rails and nose) as a watertight solid.

    Example: crossgauge model optimisation/ref.json -o crossing.stl
    """
    from ._io import check_output_file
    from .geometry import load_crossing
    from .geometry.solid import write_mesh

    if output.suffix.lower() not in (".stl", ".ply"):
        raise CrossgaugeError(f"cannot write {output.name}: give an output ending in .stl or .ply")
    check_output_file(output, force)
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
    r12: bool = typer.Option(False, "--r12", help="DXF R12 POLYLINEs for old cutting controllers."),
    force: bool = typer.Option(False, "--force", help="Replace an output folder that has files."),
):
    """Make the measuring-device package: plate DXFs and STLs, cutting sheet, bar,
    assembly, drawing sheet and manifest.

    Example: crossgauge make-templates optimisation/ref.json -o out/ref-templates
    """
    from ._io import check_output_dir, sha256_file
    from .geometry import load_crossing
    from .templates import load_device, make_templates
    from .templates.device import default_device_path

    crossing = load_crossing(design)
    n = getattr(getattr(crossing, "design", None), "crossing_number", None)
    device_path = device or default_device_path(n)
    dev = load_device(device_path)
    out = output or Path("templates") / crossing.name
    check_output_dir(out, force)
    inputs = {
        "design": {"path": str(design), "sha256": sha256_file(design)},
        "device": {"path": str(device_path), "sha256": sha256_file(device_path)},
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
    as_json: bool = typer.Option(False, "--json", help="Print the full report as JSON."),
):
    """Quasi-static contact of one wheel on a rail profile or crossing: every patch with
    its contact point on rail and wheel, contact angle, normal force, a, b and p0.

    Example: crossgauge contact --rail optimisation/ref.json --wheel S1002 --x 400 --y 0 --load 89000
    """
    import json

    from .contact.quasistatic import contact_report, format_report

    report = contact_report(rail, wheel, x, y, load)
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
    force: bool = typer.Option(False, "--force", help="Replace an output folder that has files."),
):
    """Run a wheelset over the crossing in the main facing direction: contact forces,
    pressure S = 3Fn/(2 pi a b), wear index W, and where the wheel lands on the nose.

    Example: crossgauge simulate optimisation/ref.json --wheel S1002 --speed 140 -o out/ref-s1002
    """
    from ._io import check_output_dir, staged_dir
    from .damage import evaluate, write_outputs
    from .dynamics import simulate
    from .geometry import load_crossing

    crossing = load_crossing(design)
    out = output or Path("out") / f"{crossing.name}-{Path(wheel).stem}"
    check_output_dir(out, force)
    result = simulate(crossing, wheel, speed_kmh=speed, scenario=scenario,
                      irregularity=irregularity, progress=_bar("simulating"))
    summary = evaluate(result)
    with staged_dir(out, force) as stage:
        write_outputs(result, summary, stage)
    if as_json:
        typer.echo((out / "summary.json").read_text().rstrip())
        return
    d = summary.to_dict()
    typer.echo(
        f"{out}: max pressure {d['max_pressure_mpa']:.0f} MPa at x = {d['max_pressure_x_mm']:.0f} mm "
        f"({d['max_pressure_patch']}), max normal force {d['max_normal_force_n'] / 1e3:.1f} kN, "
        f"KS pressure {d['ks_pressure_mpa']:.0f} MPa, KS wear {d['ks_wear_n']:.1f} N, "
        f"transition at x = {d['transition_x_mm']:.0f} mm"
    )


def _bar(label: str):
    """A rich progress bar as a callable(done, total), shown on stderr."""
    from rich.console import Console
    from rich.progress import Progress

    state = {}

    def update(done, total):
        if "p" not in state:
            state["p"] = Progress(transient=True, console=Console(stderr=True))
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


def main() -> None:
    try:
        app(standalone_mode=False)
    except CrossgaugeError as err:
        typer.echo(f"crossgauge: error: {err}", err=True)
        sys.exit(2)
    except (typer.Exit, SystemExit) as ex:  # --help, --version
        code = getattr(ex, "exit_code", getattr(ex, "code", 0))
        sys.exit(code or 0)
    except Exception as err:  # click usage errors carry their own exit code
        import click

        if isinstance(err, click.ClickException):
            err.show()
            sys.exit(2)
        if isinstance(err, click.exceptions.Abort):
            sys.exit(130)
        raise


if __name__ == "__main__":
    main()
