"""Crossing geometry: design files, exact cross-sections, watertight 3-D solids.

Entry points: `load_crossing(path)` (a design JSON or a slice set) returns a crossing
with `section(x)`; `crossing_solid(crossing)` returns its manifold3d solid.
"""

from .design import Design, design_from_dict, load_design
from .parametric import ParametricCrossing
from .section import Part, Section

__all__ = [
    "Design",
    "design_from_dict",
    "load_design",
    "ParametricCrossing",
    "Part",
    "Section",
]
