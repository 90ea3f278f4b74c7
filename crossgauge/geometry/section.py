"""A cross-section of a crossing at one x: its parts and its upper surface."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Part:
    """One running part of a section (a wing rail or the nose).

    outline : (n, 2) float, mm. Its top from the foot of one side face at the flangeway
    floor, over the running surface, to the foot of the other side face; y increasing
    (vertical faces repeat a y).
    """

    name: str
    outline: np.ndarray


@dataclass(frozen=True)
class Section:
    """Cross-section of a crossing at x (mm) in the design frame.

    parts : the running parts in lateral order (empty for measured slice sets).
    surface : (n, 2) float, mm. The upper surface across the whole width, y
        non-decreasing: parts joined by the flangeway floors. This is what a template
        edge follows and a wheel can touch.
    floor_z : z (mm) of the flangeway floor (lowest point for measured sections).
    """

    x: float
    surface: np.ndarray
    floor_z: float
    parts: tuple[Part, ...] = field(default=())

    def height(self, y) -> np.ndarray:
        """Upper surface z (mm) at lateral positions y (mm); NaN outside the section.

        Where the surface has a vertical face (a repeated y) the higher value is used.
        """
        y = np.asarray(y, dtype=float)
        sy, sz = self.surface[:, 0], self.surface[:, 1]
        # Interpolating on the reversed arrays returns the last (rightmost) value at a
        # repeated y; taking the max of both orders gives the top of a vertical face.
        left = np.interp(y, sy, sz)
        right = np.interp(-y, -sy[::-1], sz[::-1])
        z = np.maximum(left, right)
        out = (y < sy[0]) | (y > sy[-1])
        return np.where(out, np.nan, z)

    @property
    def y_range(self) -> tuple[float, float]:
        return float(self.surface[0, 0]), float(self.surface[-1, 0])
