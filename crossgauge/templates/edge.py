"""The working edge of one template: where it follows the crossing and where it bridges.

A plate stands with its measuring face at the station x_s and its body over
[x_s - t, x_s]. Its working edge is a knife edge: full depth only over a land of
`edge_land_mm` at the measuring face, relieved `edge_relief_mm` higher behind it. The
land must not cut into the crossing anywhere under it, so the edge follows the upper
envelope of the sections over the land (a wing rail runs at 1:N to the plate, so under a
thick plate its gauge side would stand higher than at the face). Where that envelope
equals the section at the measuring face (within `edge_tolerance_mm`), the
surface is gentle (no steeper than `band_max_slope`) and not deep in a flangeway, the
edge follows the design exactly: that is the measured band, where a crew reads voids.
Everywhere else (flangeways, steep gauge faces, the outer sides) the edge bridges
horizontally at `flangeway_clearance_mm` above the highest point of the crossing under
it, with vertical steps at the band ends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DY = 0.1  # mm, lateral sampling of the edge: chord error on an R13 corner < 0.0001 mm
THICKNESS_SAMPLES = 5  # sections across the plate thickness for the envelope
MIN_BAND_MM = 1.0  # narrower slivers of band are bridged: a plate cannot rest on them


@dataclass(frozen=True)
class WorkingEdge:
    """The edge of one plate, in the design frame of its station.

    edge : (n, 2) float (y, z) mm, y non-decreasing (vertical steps repeat a y); from the
        plate's left end to its right end.
    bands : (k, 2) float, mm: [y_start, y_end] of each measured band.
    bridges : (k + 1,) float, mm: z of each bridge (left end, between bands, right end).
    """

    x: float
    edge: np.ndarray
    bands: np.ndarray
    bridges: np.ndarray

    @property
    def y_range(self) -> tuple[float, float]:
        return float(self.edge[0, 0]), float(self.edge[-1, 0])

    @property
    def z_min(self) -> float:
        return float(self.edge[:, 1].min())


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index pairs of the True runs of a boolean array."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def working_edge(crossing, x: float, device) -> WorkingEdge:
    """Compute the working edge of the template at station x (mm)."""
    t = device.edge_land_mm
    face = crossing.section(x, max_step=0.25)
    y0, y1 = face.y_range
    n = int(np.floor((y1 - y0) / DY))
    y = y0 + DY * np.arange(n + 1)
    z_face = face.height(y)
    xs = np.linspace(x - t, x, THICKNESS_SAMPLES)
    z_env = np.max([crossing.section(xi, max_step=0.25).height(y) for xi in xs[:-1]] + [z_face], axis=0)
    slope = np.abs(np.gradient(z_face, y))
    band = (
        (slope <= device.band_max_slope)
        & (z_face >= np.nanmax(z_face) - device.band_depth_mm)
        & (z_env - z_face <= device.edge_tolerance_mm)
        & (z_face > face.floor_z + 1.0)
    )
    runs = [(a, b) for a, b in _runs(band) if y[b - 1] - y[a] >= MIN_BAND_MM]
    if not runs:
        from ..errors import GeometryError

        raise GeometryError(f"no measured band at x = {x:.1f} mm: the template would touch nothing")
    clearance = device.flangeway_clearance_mm
    margin = device.side_margin_mm
    pts: list[np.ndarray] = []
    bridges = []
    bands = []
    # Gaps: before the first band, between bands, after the last band.
    gap_bounds = [(0, runs[0][0])] + [(runs[i][1], runs[i + 1][0]) for i in range(len(runs) - 1)]
    gap_bounds.append((runs[-1][1], len(y)))
    for k, (ga, gb) in enumerate(gap_bounds):
        # Highest point under the gap, including the band end points beside it.
        lo, hi = max(ga - 1, 0), min(gb + 1, len(y))
        zb = float(np.nanmax(z_env[lo:hi])) + clearance
        bridges.append(zb)
        if k == 0:
            y_left = y[runs[0][0]] - margin
            pts.append(np.array([[y_left, zb]]))
        if k < len(runs):
            a, b = runs[k]
            pts.append(np.array([[y[a], zb]]))
            pts.append(np.column_stack([y[a:b], z_face[a:b]]))
            bands.append((y[a], y[b - 1]))
            # the step up on the far side uses the next bridge, appended next round
            pts.append(np.array([[y[b - 1], np.nan]]))
        else:
            pts.append(np.array([[y[runs[-1][1] - 1] + margin, zb]]))
    edge = np.vstack(pts)
    # Fill the step tops: each NaN takes the bridge that follows it.
    nan_rows = np.flatnonzero(np.isnan(edge[:, 1]))
    for i, r in enumerate(nan_rows):
        edge[r, 1] = bridges[i + 1]
    return WorkingEdge(x=float(x), edge=edge, bands=np.array(bands), bridges=np.array(bridges))


def simplify_edge(edge: np.ndarray, tolerance: float = 0.002) -> np.ndarray:
    """Drop vertices of a polyline that lie within `tolerance` mm of the simplified line."""
    from shapely.geometry import LineString

    line = LineString(edge).simplify(tolerance, preserve_topology=False)
    return np.asarray(line.coords)
