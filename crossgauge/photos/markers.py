"""The ArUco markers engraved on every template plate's measuring face (an interface).

Dictionary: OpenCV's predefined DICT_4X4_250 (4 x 4 data bits inside a one-cell black
border: 6 x 6 cells). 4 x 4 markers have the largest cells for a given marker size, so
they read from farther away and through more blur than 5 x 5 or 6 x 6 ones; 250 ids
cover the device's 60 templates at 4 markers each.

Ids: template n (1-based, T01 = 1) carries ids 4(n - 1) .. 4(n - 1) + 3, from left to
right as seen facing the measuring face (y increasing). A photo's markers name its
template: `template_of(id) = id // 4 + 1`.

Coordinates: plate coordinates are the design frame at the station, (y, z) in mm, the
same as the working edge, the plate DXF (X = y, Y = z) and the plate STL (X = y, Y = z).
Looking at the measuring face (the camera on the +x side), y points right and z up, so
the marker reads the right way round there. Corners are listed in OpenCV's order:
top-left, top-right, bottom-right, bottom-left as seen.

Layout: the markers sit in one row between the engraved labels and the plate's top
(the datum), centred in height there, with a quiet zone of one cell (OpenCV needs a
white margin of at least one cell around a marker) from the labels, the top, the plate
sides and the bar notch; four markers spread as widely over the plate as the notch
allows (a wide base makes the plate-plane homography stiff along the edge).
Black cells are engraved (DXF layer ENGRAVE, filled) and recessed into the STL by the
device's `marker_recess_mm`.

Package identity: two more markers, from another dictionary (DICT_5X5_1000, so that they
never read as a template's), in the middle of the same row (the template's four keep the
outer places), code which package the plate belongs to: its package number
N = int(sha256(design hash + the device's parameters as JSON)) mod 10^6, the left
marker's id N // 1000 and the right one's N % 1000 (ids 0..999). Two different packages
share a number with probability 10^-6 (the hash's digits are uniform), so a photo of a
plate read against the wrong package is refused but for one time in a million.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import GeometryError

DICTIONARY = "DICT_4X4_250"
MARKERS_PER_PLATE = 4
CELLS = 6  # 4 x 4 data bits and the one-cell black border on each side
PACKAGE_DICTIONARY = "DICT_5X5_1000"
PACKAGE_MARKERS = 2
PACKAGE_BASE = 1000  # ids per package marker: the pair codes PACKAGE_BASE^2 package numbers


def _cells(dictionary: str) -> int:
    """Cells across a marker of `dictionary` (DICT_4X4_..: 6, DICT_5X5_..: 7)."""
    return int(dictionary.split("_")[1][0]) + 2


def package_number(design_hash: str, device) -> int:
    """The package number (0 .. PACKAGE_BASE^2 - 1) of templates for the design of
    `design_hash` made with `device`: a plate with another design or another device is
    another package."""
    import hashlib
    import json

    text = design_hash + json.dumps(device.model_dump(mode="json"), sort_keys=True)
    return int(hashlib.sha256(text.encode()).hexdigest(), 16) % PACKAGE_BASE ** 2


def package_ids(number: int) -> list[int]:
    """The ids of the two package markers, left to right, of package `number`."""
    return [number // PACKAGE_BASE, number % PACKAGE_BASE]


def marker_ids(number: int) -> list[int]:
    """The ids template `number` (1-based) carries, left to right."""
    return [MARKERS_PER_PLATE * (number - 1) + k for k in range(MARKERS_PER_PLATE)]


def template_of(marker_id: int) -> int:
    """The template number (1-based) a marker id belongs to."""
    return int(marker_id) // MARKERS_PER_PLATE + 1


def aruco_dictionary(name: str = DICTIONARY):
    import cv2

    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


@lru_cache(maxsize=None)
def _bits(marker_id: int, dictionary: str) -> bytes:
    import cv2

    img = cv2.aruco.generateImageMarker(aruco_dictionary(dictionary), int(marker_id), _cells(dictionary))
    return (img == 0).tobytes()


def black_cells(marker_id: int, dictionary: str = DICTIONARY) -> np.ndarray:
    """(n, n) bool (n = 6 for 4 x 4 markers): True where the marker is black, row 0 at the
    top, column 0 at the left."""
    n = _cells(dictionary)
    return np.frombuffer(_bits(marker_id, dictionary), dtype=bool).reshape(n, n)


@dataclass(frozen=True)
class Marker:
    """One marker on a plate. corners : (4, 2) float (y, z) mm, TL, TR, BR, BL as seen."""

    id: int
    corners: np.ndarray
    dictionary: str = DICTIONARY

    @property
    def size(self) -> float:
        return float(self.corners[1, 0] - self.corners[0, 0])

    def cell_squares(self) -> list[np.ndarray]:
        """(4, 2) CCW squares (y, z) mm of the black cells."""
        c = self.size / _cells(self.dictionary)
        y0, z_top = self.corners[0]
        out = []
        for r, col in zip(*np.nonzero(black_cells(self.id, self.dictionary))):
            ya, zb = y0 + col * c, z_top - (r + 1) * c
            out.append(np.array([[ya, zb], [ya + c, zb], [ya + c, zb + c], [ya, zb + c]]))
        return out

    def black_polygons(self):
        """The black area as shapely polygons (cells merged; holes where white cells are
        enclosed). Merged once per marker: the plate's DXF and the cutting sheet both
        draw it."""
        if "_black" not in self.__dict__:
            from shapely.geometry import Polygon
            from shapely.ops import unary_union

            shape = unary_union([Polygon(s) for s in self.cell_squares()])
            self.__dict__["_black"] = list(getattr(shape, "geoms", [shape]))  # frozen: not via setattr
        return self.__dict__["_black"]


MIN_MARKER_MM = 8.0  # smallest marker a narrow plate falls back to: 1.3 mm cells, 10 px at 0.13 mm/px


def _spread(intervals, n: int, pitch: float):
    """Left sides of n markers (pitch = size + quiet zone apart at least) over the free
    intervals [(a, b)] of left-side positions, as far apart as they go; None if they do
    not fit."""
    caps = [int((b - a) // pitch) + 1 for a, b in intervals]
    if sum(caps) < n:
        return None
    counts = [0] * len(intervals)
    for _ in range(n):  # one at a time to the interval that leaves the widest spacing
        i = max((k for k in range(len(intervals)) if counts[k] < caps[k]),
                key=lambda k: ((intervals[k][1] - intervals[k][0]) / (counts[k] + 1), -k))
        counts[i] += 1
    lefts = []
    for k, ((a, b), c) in enumerate(zip(intervals, counts)):
        if c == 1:  # a lone marker goes to the plate's outer end of its interval
            lefts.append(a if k == 0 else b)
        elif c > 1:
            lefts += list(np.linspace(a, b, c))
    return sorted(lefts)


def marker_layout(outline: np.ndarray, labels_top_z: float, device, number: int,
                  package: int | None = None) -> tuple[Marker, ...]:
    """The markers of plate `number` (outline (n, 2) (y, z) mm, labels up to labels_top_z),
    and with `package` (package_number) the two package markers between them.

    The device's marker_size_mm where all fit beside the bar notch; on a narrower plate
    the largest whole-mm size that fits (down to MIN_MARKER_MM): corners_mm in the
    manifest give each marker's size."""
    count = MARKERS_PER_PLATE + (PACKAGE_MARKERS if package is not None else 0)
    yl, yr = float(outline[:, 0].min()), float(outline[:, 0].max())
    datum = device.datum_height_mm
    half = 0.5 * (device.bar_thickness_mm + device.slot_clearance_mm)
    notch_z = datum - 0.5 * device.bar_height_mm
    size = device.marker_size_mm
    while size >= MIN_MARKER_MM:
        quiet = size / CELLS
        z_lo, z_hi = labels_top_z + quiet, datum - quiet
        zb = z_lo + 0.5 * (z_hi - z_lo - size)
        lo, hi = yl + quiet, yr - quiet - size  # range of a marker's left side
        free = [(lo, hi)]
        if zb + size + quiet > notch_z:  # the row reaches the notch: keep clear of it
            b0, b1 = device.bar_y_mm - half - quiet - size, device.bar_y_mm + half + quiet
            free = [(lo, min(hi, b0)), (max(lo, b1), hi)]
        free = [(a, b) for a, b in free if b >= a]
        lefts = _spread(free, count, size + quiet) if z_hi - z_lo >= size else None
        if lefts is not None:
            break
        size = float(np.floor(size - 1e-9)) if size != np.floor(size) else size - 1.0
    else:
        raise GeometryError(
            f"template {number}: the plate ({yr - yl:.0f} mm wide, datum {datum:g} mm) has no room "
            f"for {count} markers of {MIN_MARKER_MM:g} mm or more beside the bar notch "
            "and above the labels: raise datum_height_mm or widen side_margin_mm")
    # the template's markers at the outer places (a wide base), the package's in the middle
    half = MARKERS_PER_PLATE // 2
    places = [(mid, DICTIONARY) for mid in marker_ids(number)]
    if package is not None:
        places = places[:half] + [(mid, PACKAGE_DICTIONARY) for mid in package_ids(package)] + places[half:]
    out = []
    for (mid, dictionary), y0 in zip(places, lefts):
        y0, zt, zb3 = round(float(y0), 3), round(zb + size, 3), round(zb, 3)
        corners = np.array([[y0, zt], [y0 + size, zt], [y0 + size, zb3], [y0, zb3]])
        out.append(Marker(mid, corners, dictionary))
    return tuple(out)


def manifest_entry(markers, dictionary: str = DICTIONARY) -> list[dict]:
    """The markers of `dictionary` (the template's, or PACKAGE_DICTIONARY: the package's)."""
    return [{"id": m.id, "corners_mm": [[round(float(a), 4), round(float(b), 4)] for a, b in m.corners]}
            for m in markers if m.dictionary == dictionary]


def package_info(design_hash: str, device) -> dict:
    """The package identity written into manifest.json."""
    number = package_number(design_hash, device)
    return {"number": number, "marker_ids": package_ids(number),
            "dictionary": f"OpenCV aruco {PACKAGE_DICTIONARY}",
            "coding": f"number = int(sha256(design hash + device parameters as sorted JSON), 16) "
                      f"mod {PACKAGE_BASE}^2; every plate carries two package markers (package_markers, "
                      f"between its template markers): left id number // {PACKAGE_BASE}, right id "
                      f"number % {PACKAGE_BASE}",
            "collision": f"two different packages share a number with probability 1 in {PACKAGE_BASE ** 2}"}


def manifest_info(device) -> dict:
    """The package-wide marker description written into manifest.json."""
    return {
        "dictionary": f"OpenCV aruco {DICTIONARY}",
        "size_mm": device.marker_size_mm,
        "size_note": "smaller on a plate too narrow for four: each marker's corners_mm give its size",
        "cells": f"{CELLS} x {CELLS} (4 x 4 bits, one-cell black border); black cells engraved",
        "ids": f"template n carries ids 4(n-1) .. 4(n-1)+3, left to right (y increasing)",
        "corners": "plate coordinates (y, z) mm = design frame at the station, as the edge; "
                   "order top-left, top-right, bottom-right, bottom-left as seen facing the "
                   "measuring face (y right, z up)",
        "recess_mm": device.marker_recess_mm,
    }
