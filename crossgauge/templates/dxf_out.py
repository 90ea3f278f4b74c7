"""DXF files for cutting: one per plate, a nested sheet, and the bar.

R2000 with $INSUNITS = 4 (mm), outlines as closed LWPOLYLINEs on layer CUT, engraving
text on ENGRAVE, reference marks on MARKS. `r12=True` writes R12 POLYLINEs for old
cutting controllers (R12 has no LWPOLYLINE and no $INSUNITS). Fixed metadata (dates,
GUIDs) so the same input gives the same bytes.
"""

from __future__ import annotations

import functools
import io
from pathlib import Path

import numpy as np

from .._io import atomic_write_bytes

def _deterministic(writer):
    """Run a DXF writer with ezdxf's fixed metadata (dates, GUIDs, version stamps), which
    ezdxf stamps both when a document is created and when it is written."""

    @functools.wraps(writer)
    def run(*args, **kwargs):
        import ezdxf

        prev = ezdxf.options.write_fixed_meta_data_for_testing
        ezdxf.options.write_fixed_meta_data_for_testing = True
        try:
            return writer(*args, **kwargs)
        finally:
            ezdxf.options.write_fixed_meta_data_for_testing = prev

    return run


LAYERS = {"CUT": 1, "ENGRAVE": 5, "MARKS": 3}  # ACI colours: red cut, blue engrave, green marks


def _new_doc(r12: bool):
    import ezdxf
    from ezdxf import units

    doc = ezdxf.new("R12" if r12 else "R2000", setup=False)
    if not r12:
        doc.units = units.MM
        doc.header["$MEASUREMENT"] = 1  # metric
    for name, colour in LAYERS.items():
        doc.layers.add(name, color=colour)
    return doc


def _add_closed(msp, pts: np.ndarray, layer: str, r12: bool) -> None:
    pts = [(round(float(a), 6), round(float(b), 6)) for a, b in pts]
    if r12:
        msp.add_polyline2d(pts, close=True, dxfattribs={"layer": layer})
    else:
        msp.add_lwpolyline(pts, close=True, dxfattribs={"layer": layer})


def _add_plate(msp, plate, outline: np.ndarray, offset=(0.0, 0.0), r12=False) -> None:
    off = np.asarray(offset, dtype=float)
    _add_closed(msp, outline + off, "CUT", r12)
    for text, y, z in plate.labels:
        msp.add_text(
            text, height=plate.text_height,
            dxfattribs={"layer": "ENGRAVE", "insert": (y + off[0], z + off[1])},
        )
    for marker in plate.markers:
        _add_marker(msp, marker, off, r12)
    # Mark the main running edge (y = 0) and the band ends at the top of the plate.
    datum = outline[:, 1].max()
    y_lo, y_hi = outline[:, 0].min(), outline[:, 0].max()
    ticks = [0.0] if y_lo < 0.0 < y_hi else []
    ticks += [float(v) for v in plate.edge.bands.ravel()]
    for i, y in enumerate(ticks):
        length = 8.0 if i == 0 and ticks[0] == 0.0 else 4.0
        msp.add_line((y + off[0], datum - length + off[1]), (y + off[0], datum - 1.0 + off[1]),
                     dxfattribs={"layer": "MARKS"})


def _add_marker(msp, marker, off: np.ndarray, r12: bool) -> None:
    """A marker's black cells, filled, on ENGRAVE: one solid HATCH of the merged cells
    (R2000), or a SOLID per cell (R12 has no HATCH)."""
    if r12:
        for sq in marker.cell_squares():
            q = [(round(float(a), 6), round(float(b), 6)) for a, b in sq + off]
            # SOLID vertex order is Z-shaped: 1, 2, 4, 3 of the square
            msp.add_solid([q[0], q[1], q[3], q[2]], dxfattribs={"layer": "ENGRAVE"})
        return
    from ezdxf import const

    hatch = msp.add_hatch(dxfattribs={"layer": "ENGRAVE"})
    hatch.set_solid_fill(color=LAYERS["ENGRAVE"], style=0)  # style 0: odd parity (islands filled)
    for poly in marker.black_polygons():
        # odd-parity fill (hatch style 0): the outer ring external, enclosed white cells holes
        rings = [(poly.exterior, const.BOUNDARY_PATH_EXTERNAL)] + [(r, const.BOUNDARY_PATH_DEFAULT) for r in poly.interiors]
        for ring, flag in rings:
            # numpy's rounding, as round() of a numpy float gives (one call, not one per value)
            pts = [tuple(p) for p in np.round(np.asarray(ring.coords)[:-1] + off[:2], 6).tolist()]
            hatch.paths.add_polyline_path(pts, is_closed=True, flags=flag)


def _save(doc, path: Path) -> None:
    auditor = doc.audit()
    if auditor.has_errors:
        raise RuntimeError(f"DXF audit failed for {path.name}: {auditor.errors}")
    stream = io.StringIO()
    doc.write(stream)
    atomic_write_bytes(path, stream.getvalue().encode(doc.output_encoding))


@_deterministic
def write_plate_dxf(plate, outline: np.ndarray, path: Path, r12: bool = False) -> None:
    """One plate in its station's design frame: DXF X = y (mm), DXF Y = z (mm)."""
    doc = _new_doc(r12)
    _add_plate(doc.modelspace(), plate, outline, r12=r12)
    _save(doc, path)


def nest(sizes: list[tuple[float, float]], sheet_width: float, gap: float) -> list[tuple[float, float]]:
    """Shelf packing: lower-left offsets (mm) for boxes, rows of at most sheet_width."""
    offsets, x, y, row_h = [], gap, gap, 0.0
    for w, h in sizes:
        if x + w + gap > sheet_width and x > gap:
            x, y, row_h = gap, y + row_h + gap, 0.0
        offsets.append((x, y))
        x += w + gap
        row_h = max(row_h, h)
    return offsets


@_deterministic
def write_sheet_dxf(plates, outlines, path: Path, sheet_width: float = 1500.0,
                    gap: float = 10.0, r12: bool = False) -> list[tuple[float, float]]:
    """All plates nested on one sheet (width mm), the sheet border on MARKS."""
    doc = _new_doc(r12)
    msp = doc.modelspace()
    lows = [o.min(axis=0) for o in outlines]
    sizes = [tuple(o.max(axis=0) - lo) for o, lo in zip(outlines, lows)]
    offs = nest(sizes, sheet_width, gap)
    for plate, outline, lo, off in zip(plates, outlines, lows, offs):
        _add_plate(msp, plate, outline, offset=(off[0] - lo[0], off[1] - lo[1]), r12=r12)
    height = max(off[1] + s[1] for off, s in zip(offs, sizes)) + gap
    border = np.array([[0, 0], [sheet_width, 0], [sheet_width, height], [0, height]])
    _add_closed(msp, border, "MARKS", r12)
    _save(doc, path)
    return offs


@_deterministic
def write_bar_dxf(outline: np.ndarray, stations, plates, path: Path, r12: bool = False) -> None:
    """The bar in side view: DXF X = x along the crossing (mm), DXF Y = z (mm)."""
    doc = _new_doc(r12)
    msp = doc.modelspace()
    _add_closed(msp, outline, "CUT", r12)
    bottom = outline[:, 1].min()
    for xs, plate in zip(stations, plates):
        msp.add_text(plate.id, height=4.0,
                     dxfattribs={"layer": "ENGRAVE", "insert": (float(xs) + 3.0, bottom + 3.0)})
    msp.add_line((0.0, bottom - 5.0), (0.0, bottom - 1.0), dxfattribs={"layer": "MARKS"})
    msp.add_text("TP", height=4.0, dxfattribs={"layer": "MARKS", "insert": (-3.0, bottom - 10.0)})
    _save(doc, path)
