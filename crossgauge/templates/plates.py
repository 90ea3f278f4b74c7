"""Plate outlines (2-D, in the y-z plane of their station) and the bar (x-z side view).

Plate: the working edge at the bottom, vertical sides, the mounting edge at the common
datum height on top with a halving notch for the bar (half the bar height deep). Bar: a
flat bar on edge whose top is at the datum, with halving slots from below at every
station, so bar and plates interlock flush at the datum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import GeometryError
from .edge import WorkingEdge, simplify_edge


@dataclass(frozen=True)
class Plate:
    number: int  # 1-based, from the first station
    x: float  # mm, measuring face
    edge: WorkingEdge
    outline: np.ndarray  # (n, 2) float (y, z) mm, closed implicitly, CCW
    labels: tuple[tuple[str, float, float], ...]  # (text, y, z) of engravings, mm
    text_height: float
    markers: tuple = ()  # crossgauge.photos.markers.Marker, engraved on the measuring face

    @property
    def id(self) -> str:
        return f"T{self.number:02d}"

    @property
    def stem(self) -> str:
        return f"{self.id}_x{self.x:+05.0f}"

    @property
    def size(self) -> tuple[float, float]:
        """(width, height) in mm of the plate's bounding box."""
        lo, hi = self.outline.min(axis=0), self.outline.max(axis=0)
        return float(hi[0] - lo[0]), float(hi[1] - lo[1])


def plate_outline(edge: WorkingEdge, device) -> np.ndarray:
    """(n, 2) mm CCW outline of a plate: edge, right side, top with notch, left side."""
    e = simplify_edge(edge.edge)
    datum = device.datum_height_mm
    half = 0.5 * (device.bar_thickness_mm + device.slot_clearance_mm)
    notch_z = datum - 0.5 * device.bar_height_mm
    yl, yr = e[0, 0], e[-1, 0]
    yb = device.bar_y_mm
    if not (yl + 5 < yb - half and yb + half < yr - 5):
        raise GeometryError(
            f"the bar at y = {yb} mm misses the plate at x = {edge.x:.0f} mm "
            f"(plate from {yl:.0f} to {yr:.0f} mm): set bar_y_mm in the device"
        )
    if notch_z - edge.edge[:, 1].max() < 10.0:
        raise GeometryError(
            f"datum_height_mm {datum} leaves less than 10 mm of plate under the bar notch at "
            f"x = {edge.x:.0f} mm: raise datum_height_mm"
        )
    top = np.array([
        [yr, datum], [yb + half, datum], [yb + half, notch_z],
        [yb - half, notch_z], [yb - half, datum], [yl, datum],
    ])
    return np.vstack([e, top])


def make_plate(number: int, edge: WorkingEdge, device, design_label: str,
               package: int | None = None) -> Plate:
    """Plate `number` for `edge`; with `package` (photos.markers.package_number) it
    carries the package markers beside its template markers."""
    outline = plate_outline(edge, device)
    text_h = 5.0
    z_text = edge.edge[:, 1].max() + 4.0
    y0 = edge.edge[0, 0] + 4.0
    labels = (
        (f"{design_label}", y0, z_text + 1.6 * text_h),
        (f"T{number:02d}  x={edge.x:+.0f} mm", y0, z_text),
    )
    from ..photos.markers import marker_layout

    markers = marker_layout(outline, z_text + 2.6 * text_h, device, number, package)
    return Plate(number, edge.x, edge, outline, labels, text_h, markers)


def kerf_offset(outline: np.ndarray, kerf: float) -> np.ndarray:
    """Cutter path: the outline offset outward by kerf/2 (mm), sharp corners kept."""
    from shapely.geometry import Polygon

    poly = Polygon(outline).buffer(kerf / 2.0, join_style="mitre", mitre_limit=3.0)
    coords = np.asarray(poly.exterior.coords)[:-1]
    if not Polygon(coords).exterior.is_ccw:
        coords = coords[::-1]
    return coords


def bar_outline(stations: np.ndarray, device) -> np.ndarray:
    """(n, 2) mm CCW side view (x, z) of the bar with halving slots from below."""
    x0, x1 = device.bar_x_range
    datum = device.datum_height_mm
    bottom = datum - device.bar_height_mm
    slot_top = datum - 0.5 * device.bar_height_mm
    c = 0.5 * device.slot_clearance_mm
    t = device.plate_thickness_mm
    pts = [[x0, bottom]]
    for xs in stations:
        a, b = xs - t - c, xs + c
        pts += [[a, bottom], [a, slot_top], [b, slot_top], [b, bottom]]
    pts += [[x1, bottom], [x1, datum], [x0, datum]]
    return np.array(pts, dtype=float)
