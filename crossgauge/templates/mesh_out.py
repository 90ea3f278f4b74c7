"""3-D plates and the assembly as manifold3d solids, written as binary STL (mm).

STL carries no units: every file is in millimetres, as the manifest says.
"""

from __future__ import annotations

import numpy as np


def plate_solid(outline: np.ndarray, thickness: float):
    """Plate in its printable frame: X = y (mm), Y = z (mm), Z = 0..thickness."""
    import manifold3d as mf

    cs = mf.CrossSection([np.ascontiguousarray(outline, dtype=np.float64)], mf.FillRule.Positive)
    return mf.Manifold.extrude(cs, thickness)


def plate_in_place(outline: np.ndarray, thickness: float, x_face: float):
    """Plate in the design frame: body over x in [x_face - t, x_face]."""
    solid = plate_solid(outline, thickness)
    # (X, Y, Z) -> (x, y, z) = (Z + x_face - t, X, Y)
    m = [[0.0, 0.0, 1.0, x_face - thickness], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]
    return solid.transform(m)


def bar_in_place(outline_xz: np.ndarray, device):
    """Bar in the design frame: its side-view outline extruded across y."""
    import manifold3d as mf

    cs = mf.CrossSection([np.ascontiguousarray(outline_xz, dtype=np.float64)], mf.FillRule.Positive)
    solid = mf.Manifold.extrude(cs, device.bar_thickness_mm)
    y0 = device.bar_y_mm - 0.5 * device.bar_thickness_mm
    # (X, Y, Z) -> (x, y, z) = (X, Z + y0, Y)
    return solid.transform([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, y0], [0.0, 1.0, 0.0, 0.0]])
