"""Commands for template photos: read-photos, synth-photos, calibration-board, calibrate-camera."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from ..cli import _input, _number, _output_dir, _output_file, _progress, app
from ..errors import CrossgaugeError


@app.command("read-photos")
def read_photos_cmd(
    photos: List[Path] = typer.Argument(..., help="Photos (JPEG/PNG) of seated templates, one per template."),
    templates: Path = typer.Option(..., "--templates", help="The template package folder or its manifest.json."),
    design: Optional[Path] = typer.Option(None, "--design", help="Design JSON [default: the manifest's design]."),
    calibration: Optional[Path] = typer.Option(None, "--calibration", help="Camera calibration JSON from calibrate-camera [default: the photo's own markers]."),
    output: Optional[Path] = typer.Option(None, "-o", "--output", help="Report folder [default: out/photos]."),
    max_tilt: float = typer.Option(40.0, "--max-tilt", help="Steepest view accepted (degrees off square)."),
    void_tol: float = typer.Option(0.5, "--void-tol", help="Largest void under a template within tolerance (mm)."),
    ignore_integrity: bool = typer.Option(False, "--ignore-integrity",
                                          help="Use a template package whose files differ from its manifest's SHA-256."),
    force: bool = typer.Option(False, "--force", help="Replace an earlier crossgauge output folder."),
):
    """Read photos of seated templates: the gap (void) under each working edge.

    Markers -> template, lens and plate plane, the lit gap between edge and rail measured
    along the edge; the same station records, stations.csv and report.html as compare
    (report/), the rail profiles (profiles/), an annotated photo per template and
    photos.json. Exit 0 within tolerance, 1 outside, 2 a photo refused (the reason named).

    Example: crossgauge read-photos samples/photos/T06.jpg --templates templates/opt1 -o out/photos
    """
    from ..scan import CompareOptions
    from .read import ReadOptions, read_photos

    _number(max_tilt, "--max-tilt", "degrees", lo=0.0, hi=80.0, lo_open=True)
    _number(void_tol, "--void-tol", "mm", lo=0.0, hi=50.0)
    photos = [_input(p, "photo") for p in photos]
    templates = _input(templates, "--templates", folder_ok=True)
    design = _input(design, "--design") if design is not None else None
    calibration = _input(calibration, "--calibration") if calibration is not None else None
    out = _output_dir(output or Path("out") / "photos", force)
    res = read_photos(photos, templates, out, design=design, calibration=calibration,
                      options=ReadOptions(max_tilt_deg=max_tilt),
                      compare_options=CompareOptions(void_tol_mm=void_tol, ignore_integrity=ignore_integrity),
                      force=force,
                      progress=_progress())
    for ph in res["photos"]:
        for w in ph["warnings"]:
            typer.echo(f"{ph['photo']}: warning: {w}", err=True)
        worst = max((b for b in ph["bands"] if b["void_depth_mm"] is not None),
                    key=lambda b: b["void_depth_mm"], default=None)
        if worst:
            typer.echo(f"{ph['photo']}: {ph['template']} x={ph['x_mm']:+.0f} mm, tilt {ph['tilt_deg']:.0f} deg, "
                       f"largest void {worst['void_depth_mm']:.2f} +- {worst['uncertainty_mm']:.2f} mm "
                       f"at y={worst['void_y_mm']:.0f} mm, {worst['void_width_mm']:.0f} mm wide")
    summary = res["report"]["summary"]
    typer.echo(f"{out}/report/report.html: {'within' if summary['within_tolerance'] else 'OUTSIDE'} tolerance")
    if not summary["within_tolerance"]:
        raise typer.Exit(1)


@app.command("synth-photos")
def synth_photos_cmd(
    design: Path = typer.Argument(..., help="Design JSON the templates were made for."),
    templates: Path = typer.Option(..., "--templates", help="The template package folder or its manifest.json."),
    wear: Optional[Path] = typer.Option(None, "--wear", help="Wear JSON: a list of patches (crossgauge.scan.wear) or a scan's truth file [default: as designed]."),
    output: Path = typer.Option(..., "-o", "--output", help="Output folder for Tnn.jpg and Tnn.jpg.truth.json."),
    only: Optional[str] = typer.Option(None, "--only", help="Comma-separated template ids, e.g. T05,T06 [default: all]."),
    tilt: float = typer.Option(15.0, "--tilt", help="Camera off square (degrees)."),
    size: str = typer.Option("4000x3000", "--size", help="Image size WIDTHxHEIGHT (px); 4000x3000 is a 12 MP phone."),
    blur: float = typer.Option(1.2, "--blur", help="Defocus blur sigma (px)."),
    seed: int = typer.Option(0, "--seed", help="Random seed (pose direction, noise, rust, glare)."),
    force: bool = typer.Option(False, "--force", help="Replace an earlier crossgauge output folder."),
):
    """Synthetic photos of seated templates on a worn crossing, with truth beside each.

    A 26 mm-equivalent phone camera with lens distortion, posed --tilt off square,
    blur, sensor noise, uneven light, rust, glare and JPEG.

    Example: crossgauge synth-photos optimisation/opt1.json --templates templates/opt1 --only T06 -o out/synth-photos
    """
    import json

    from ..geometry import load_crossing
    from .camera import phone_camera
    from .render import synth_photos

    _number(tilt, "--tilt", "degrees", lo=0.0, hi=60.0)
    _number(blur, "--blur", "px", lo=0.0, hi=20.0)
    try:
        w, h = (int(v) for v in size.lower().split("x"))
        assert 320 <= w <= 12000 and 240 <= h <= 9000
    except (ValueError, AssertionError):
        raise CrossgaugeError(f"--size {size}: give WIDTHxHEIGHT in px, e.g. 4000x3000 (320x240 .. 12000x9000)") from None
    design = _input(design, "design")
    templates = _input(templates, "--templates", folder_ok=True)
    wear_list = []
    if wear is not None:
        wear = _input(wear, "--wear")
        try:
            wear_list = json.loads(wear.read_text())
        except ValueError as err:
            raise CrossgaugeError(f"--wear {wear}: not readable JSON ({err}); give a list of patches") from None
        if isinstance(wear_list, dict) and "wear" in wear_list:
            wear_list = wear_list["wear"]
    out = _output_dir(output, force)
    ids = [t.strip().upper() for t in only.split(",")] if only else None
    cam = phone_camera(w, h, dist=(0.06, -0.12, 0.0005, -0.0003, 0.0))
    truths = synth_photos(load_crossing(design), templates, out, wear=wear_list, templates=ids,
                          camera=cam, tilt_deg=tilt, seed=seed, force=force, progress=_progress(),
                          blur_px=blur)
    for tid, t in truths.items():
        deep = max(t["bands"], key=lambda b: b["void_depth_mm"] or 0)
        typer.echo(f"{out}/{tid}.jpg: largest void {deep['void_depth_mm']:.2f} mm at y={deep['void_y_mm']:.0f} mm")


@app.command("calibration-board")
def calibration_board_cmd(
    output: Path = typer.Option(Path("board.pdf"), "-o", "--output", help="Output PDF."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing file."),
):
    """Write the ChArUco camera-calibration board as an A4 PDF at true scale.

    9 x 6 squares of 30 mm, DICT_5X5_100 markers of 22 mm. Print at 100 %.

    Example: crossgauge calibration-board -o board.pdf
    """
    from .board import write_board_pdf

    out = _output_file(output, force, (".pdf",))
    write_board_pdf(out)
    typer.echo(f"{out}: A4 landscape, print at 100 % (actual size) and check a 30 mm square")


@app.command("calibrate-camera")
def calibrate_camera_cmd(
    photos: List[Path] = typer.Argument(..., help="Photos of the printed board from several angles (3 or more)."),
    output: Path = typer.Option(..., "-o", "--output", help="Calibration JSON."),
    square: float = typer.Option(30.0, "--square-mm", help="Square size as printed (mm)."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing file."),
):
    """Calibrate a camera from photos of the ChArUco board: focal length, centre, distortion.

    Example: crossgauge calibrate-camera board1.jpg board2.jpg board3.jpg -o phone.json
    """
    from .._io import atomic_write_text
    from .board import calibrate

    _number(square, "--square-mm", "mm", lo=5.0, hi=200.0)
    photos = [_input(p, "photo") for p in photos]
    out = _output_file(output, force, (".json",))
    cam = calibrate(photos, square, progress=_progress())
    atomic_write_text(out, cam.to_json())
    typer.echo(f"{out}: fx {cam.fx:.1f} px, centre ({cam.cx:.1f}, {cam.cy:.1f}) px, "
               f"k1 {cam.dist[0]:+.4f}, RMS {cam.rms_px:.3f} px from {len(cam.photos)} photos")
