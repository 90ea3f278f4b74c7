"""Make the whole template package for a crossing: the entry point of this subpackage."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

import numpy as np

from .. import __version__
from .._io import atomic_write_text, sha256_file, staged_dir
from .. import _json as stable_json
from ..geometry.solid import write_mesh
from .dxf_out import write_bar_dxf, write_plate_dxf, write_sheet_dxf
from .drawing import write_drawing
from ..photos.markers import PACKAGE_DICTIONARY, manifest_entry, manifest_info, package_info, package_number
from .edge import simplify_edge, working_edge
from .mesh_out import bar_in_place, plate_in_place, plate_solid
from .plates import bar_outline, kerf_offset, make_plate

MANIFEST_SCHEMA = "crossgauge.templates/1"


def _r(v, nd=4):
    return [round(float(a), nd) for a in np.ravel(v)] if np.ndim(v) else round(float(v), nd)


def build_plates(crossing, device):
    """Working edges and plate outlines for every station (no files)."""
    label = f"{crossing.name} {crossing.hash}"
    package = package_number(crossing.hash, device)
    plates = [
        make_plate(i + 1, working_edge(crossing, float(x), device), device, label, package)
        for i, x in enumerate(device.stations)
    ]
    return plates


def make_templates(crossing, device, out_dir: Path, *, inputs: dict, force: bool = False,
                   kerf: bool = False, r12: bool = False,
                   progress: Callable[[str], None] | None = None) -> dict:
    """Write the template package for `crossing` with `device` into `out_dir`.

    Files (all mm): per template `Tnn_x+XXXX.dxf` (and `..._kerfK.KK.dxf` with kerf; with r12 also
    `..._r12.dxf` R12 copies of every DXF),
    `Tnn_x+XXXX.stl`; `sheet.dxf` (nested cutting sheet), `bar.dxf`, `assembly.stl`
    (bar and plates in place, design frame), `drawing.pdf`, `drawing.png`,
    `manifest.json`. Built in a staging folder and moved into place when complete.
    Returns the manifest.
    """
    say = progress or (lambda msg: None)
    stations = device.stations
    # R2000 always; --r12 adds R12 copies beside them (_r12 in the name), never instead
    versions = [("", False)] + ([("_r12", True)] if r12 else [])
    kerf_tag = f"_kerf{device.kerf_mm:.2f}"
    with staged_dir(out_dir, force) as stage:
        plates = []
        package = package_number(crossing.hash, device)
        for i, x in enumerate(stations):
            say(f"template {i + 1}/{len(stations)} at x = {x:+.0f} mm")
            edge = working_edge(crossing, float(x), device)
            plates.append(make_plate(i + 1, edge, device, f"{crossing.name} {crossing.hash}", package))
        outlines = [p.outline for p in plates]
        entries, solids = [], []
        for p in plates:
            files = {"stl": f"{p.stem}.stl"}
            for ext, old in versions:
                files[f"dxf{ext}"] = f"{p.stem}{ext}.dxf"
                write_plate_dxf(p, p.outline, stage / files[f"dxf{ext}"], r12=old)
                if kerf:
                    files[f"dxf_kerf{ext}"] = f"{p.stem}{kerf_tag}{ext}.dxf"
                    write_plate_dxf(p, kerf_offset(p.outline, device.kerf_mm), stage / files[f"dxf_kerf{ext}"],
                                    r12=old)
            solids.append(plate_solid(p.outline, device, p.markers))
            write_mesh(solids[-1], stage / files["stl"])
            w, h = p.size
            entries.append({
                "id": p.id,
                "number": p.number,
                "x_mm": _r(p.x),
                "measuring_face": "the plate face towards +x at the station; body over [x - t, x], "
                                  "knife edge: land and relief as in the device",
                "bands_mm": [_r(b) for b in p.edge.bands],
                "bridges_z_mm": _r(p.edge.bridges),
                "plate_width_mm": _r(w, 2),
                "plate_height_mm": _r(h, 2),
                "y_range_mm": _r(p.edge.y_range),
                # the working edge as cut (plate coordinates = design frame at the
                # station, (y, z) mm, left to right) and the markers in the same coordinates
                "edge_mm": [_r(v) for v in simplify_edge(p.edge.edge)],
                "markers": manifest_entry(p.markers),
                "package_markers": manifest_entry(p.markers, PACKAGE_DICTIONARY),
                "files": files,
            })
        say("cutting sheet, bar and assembly")
        extra = {"assembly_stl": "assembly.stl", "drawing_pdf": "drawing.pdf", "drawing_png": "drawing.png"}
        bar = bar_outline(stations, device)
        for ext, old in versions:
            extra[f"sheet_dxf{ext}"] = f"sheet{ext}.dxf"
            write_sheet_dxf(plates, outlines, stage / extra[f"sheet_dxf{ext}"], r12=old)
            if kerf:
                extra[f"sheet_dxf_kerf{ext}"] = f"sheet{kerf_tag}{ext}.dxf"
                write_sheet_dxf(plates, [kerf_offset(o, device.kerf_mm) for o in outlines],
                                stage / extra[f"sheet_dxf_kerf{ext}"], r12=old)
            extra[f"bar_dxf{ext}"] = f"bar{ext}.dxf"
            write_bar_dxf(bar, stations, plates, stage / extra[f"bar_dxf{ext}"], r12=old)
        import manifold3d as mf

        bodies = [bar_in_place(bar, device)] + [
            plate_in_place(p.outline, device, p.x, s) for p, s in zip(plates, solids)
        ]
        write_mesh(mf.Manifold.batch_boolean(bodies, mf.OpType.Add), stage / "assembly.stl")
        manifest = {
            "schema": MANIFEST_SCHEMA,
            "tool": {"name": "crossgauge", "version": __version__},
            "units": "mm; STL files carry no units and are in mm",
            "frame": "design frame: x from TP along the main line (facing direction +), "
                     "y lateral (0 at the nose's main running edge), z up (0 at the running "
                     "surface). Plate DXF: X = y, Y = z at the station. Bar DXF: X = x, Y = z. "
                     "Plate STL: X = y, Y = z, Z = thickness.",
            "design": {"name": crossing.name, "hash": crossing.hash, "kind": crossing.kind},
            "inputs": inputs,
            "device": device.model_dump(mode="json"),
            "options": {"kerf_compensated_files": kerf, "dxf_version": "R2000",
                        "dxf_r12_copies": r12},
            "markers": manifest_info(device),
            "package": package_info(crossing.hash, device),
            "templates": entries,
            "files": extra,
        }
        say("drawing sheet")
        write_drawing(crossing, device, plates, outlines, manifest,
                      stage / extra["drawing_pdf"], stage / extra["drawing_png"])
        hashes = {f.name: sha256_file(f) for f in sorted(stage.iterdir())}
        manifest["sha256"] = hashes
        atomic_write_text(stage / "manifest.json", stable_json.dumps(manifest))
    return manifest
