"""Crossing geometry: design files, exact cross-sections, watertight 3-D solids.

Entry point: `load_crossing(path)` takes a design JSON or a slice set (CONTACT `.slcs`
or the crossgauge slice CSV) and returns a crossing with `name`, `hash`, `x_extent`,
`section(x)`, `exact_height(x, y)` and `solid()`.
"""

from pathlib import Path

from ..errors import DesignError
from .design import Design, design_from_dict, load_design
from .parametric import ParametricCrossing
from .section import Part, Section
from .sliced import SlicedCrossing

SLICE_SUFFIXES = (".slcs", ".csv")


def load_crossing(path, x_range: tuple[float, float] | None = None):
    """A ParametricCrossing (design .json) or a SlicedCrossing (.slcs, .csv slice set)."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix == ".json":
        return ParametricCrossing(load_design(p))
    if suffix in SLICE_SUFFIXES:
        from ..profiles.slices import read_slice_set

        if not p.exists():
            raise DesignError(f"slice set {p} not found: give the path of a .slcs or .csv file")
        return SlicedCrossing(read_slice_set(p), x_range=x_range)
    raise DesignError(
        f"{p}: unknown crossing file type {suffix!r}: give a design .json or a slice set "
        f"({', '.join(SLICE_SUFFIXES)})"
    )


__all__ = [
    "Design",
    "design_from_dict",
    "load_design",
    "load_crossing",
    "ParametricCrossing",
    "SlicedCrossing",
    "Part",
    "Section",
]
