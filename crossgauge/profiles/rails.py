"""Rail head profiles 54E1 and 60E1 (EN 13674-1), from their arcs.

Coordinates: y lateral from the rail-top centre (mm), z up with 0 at the rail top (mm).
The head is symmetric: crown R300, then a tangent R80, then the R13 gauge corner, which
meets the 1:20 flank at (±half_width, flank_z). Below that the flank widens by 1 mm per
20 mm of depth. Figures from REFERENCE.md section 2; `tests/test_rails.py` checks the
published crown heights and the tangency of every joint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ProfileFormatError


@dataclass(frozen=True)
class RailHead:
    """Arc definition of one half of a symmetric rail head (y >= 0 side), mm."""

    name: str
    r_crown: float  # mm, centred on (0, -r_crown)
    y_crown_end: float  # mm, end of the crown arc
    r_mid: float  # mm
    c_mid: tuple[float, float]  # (y, z) mm, centre of the R80 arc on the y > 0 side
    y_mid_end: float  # mm
    r_corner: float  # mm
    c_corner: tuple[float, float]  # (y, z) mm, centre of the R13 corner on the y > 0 side
    half_width: float  # mm, where the corner meets the 1:20 flank
    flank_slope: float = 1.0 / 20.0  # lateral widening per mm of depth

    @property
    def flank_z(self) -> float:
        """z (mm) where the R13 corner meets the flank."""
        cy, cz = self.c_corner
        return cz + np.sqrt(self.r_corner**2 - (self.half_width - cy) ** 2)

    def height(self, y: np.ndarray) -> np.ndarray:
        """Top surface z (mm) at lateral positions y (mm), any shape.

        Beyond the corner the flank is returned as the steep line z(|y|) of the 1:20
        flank, so the function stays single-valued and continuous.
        """
        a = np.abs(np.asarray(y, dtype=float))
        z = np.empty_like(a)
        crown = a <= self.y_crown_end
        z[crown] = -self.r_crown + np.sqrt(self.r_crown**2 - a[crown] ** 2)
        mid = (a > self.y_crown_end) & (a <= self.y_mid_end)
        cy, cz = self.c_mid
        z[mid] = cz + np.sqrt(self.r_mid**2 - (a[mid] - cy) ** 2)
        corner = (a > self.y_mid_end) & (a <= self.half_width)
        cy, cz = self.c_corner
        z[corner] = cz + np.sqrt(np.maximum(self.r_corner**2 - (a[corner] - cy) ** 2, 0.0))
        flank = a > self.half_width
        z[flank] = self.flank_z - (a[flank] - self.half_width) / self.flank_slope
        return z

    def half_width_at(self, z: float) -> float:
        """Half width (mm) of the head at depth z (mm, z < flank_z), on the flank."""
        return self.half_width + (self.flank_z - z) * self.flank_slope

    def outline(self, z_bottom: float, max_step: float = 0.5) -> np.ndarray:
        """Top outline from the left flank at z_bottom over the crown to the right flank.

        Returns (n, 2) float (y, z) mm, y increasing. Points are spaced at most
        `max_step` mm along the arcs (chord error below 0.003 mm on the R13 corner at
        0.5 mm) and each arc joint is a vertex, so the polyline is exact at the joints.
        """
        # Crown and R80 are flat enough to step in y; the corner is stepped by angle
        # because near the flank dz/dy grows without bound.
        n1 = int(np.ceil(self.y_crown_end / max_step))
        n2 = int(np.ceil((self.y_mid_end - self.y_crown_end) / max_step))
        y1 = np.linspace(0.0, self.y_crown_end, n1 + 1)
        y2 = np.linspace(self.y_crown_end, self.y_mid_end, n2 + 1)[1:]
        cy, cz = self.c_corner
        a0 = np.arctan2(self.height(self.y_mid_end) - cz, self.y_mid_end - cy)
        a1 = np.arctan2(self.flank_z - cz, self.half_width - cy)
        n3 = int(np.ceil(abs(a0 - a1) * self.r_corner / max_step))
        ang = np.linspace(a0, a1, n3 + 1)[1:]
        y3 = cy + self.r_corner * np.cos(ang)
        yr = np.concatenate([y1, y2, y3])
        zr = np.concatenate([self.height(y1), self.height(y2), cz + self.r_corner * np.sin(ang)])
        yr[-1], zr[-1] = self.half_width, self.flank_z
        yr = np.append(yr, self.half_width_at(z_bottom))
        zr = np.append(zr, z_bottom)
        y = np.concatenate([-yr[::-1], yr[1:]])
        z = np.concatenate([zr[::-1], zr[1:]])
        return np.column_stack([y, z])


RAIL_HEADS: dict[str, RailHead] = {
    "54E1": RailHead(
        name="54E1",
        r_crown=300.0,
        y_crown_end=10.012,
        r_mid=80.0,
        c_mid=(7.3421, -80.1225),
        y_mid_end=24.8635,
        r_corner=13.0,
        c_corner=(22.0163, -14.7492),
        half_width=35.0,
    ),
    "60E1": RailHead(
        name="60E1",
        r_crown=300.0,
        y_crown_end=10.228,
        r_mid=80.0,
        c_mid=(7.5005, -80.1279),
        y_mid_end=26.0265,
        r_corner=13.0,
        c_corner=(23.016, -14.949),
        half_width=36.0,
    ),
}


def rail_head(name: str) -> RailHead:
    """The head definition of a rail by its EN 13674-1 name ("54E1", "60E1")."""
    key = name.upper().replace(" ", "")
    aliases = {"UIC54": "54E1", "UIC60": "60E1"}
    key = aliases.get(key, key)
    if key not in RAIL_HEADS:
        raise ProfileFormatError(
            f"unknown rail profile {name!r}: use one of {', '.join(sorted(RAIL_HEADS))}"
        )
    return RAIL_HEADS[key]
