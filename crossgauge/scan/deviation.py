"""Deviations of measured points from a design surface.

Sign convention (everywhere in crossgauge.scan): **negative = material missing** (the
measured surface lies below / inside the design), **positive = material above the design**
(to grind).

Two measures, both in mm, design frame:

- ``vertical``: dz = z_point - z_design(x, y), the design height field taken from the
  crossing's exact sections (`crossing.section(x)`), tabulated on a fine grid and
  interpolated bilinearly. Used for everything a template or a grinder sees: station
  profiles, voids, grinding depths, the maps and the volumes (a grinder removes material
  vertically, a template gap is read vertically).
- ``normal``: the true signed point-to-mesh distance to the watertight design solid
  (`crossing.solid()`), by Open3D's RaycastingScene on the mesh recentred to a local
  origin in float64 before the float32 step (REFERENCE.md section 4). Used for the
  registration, the cleaning (outlier gate) and the scalar written into the scan PLY;
  it is what CloudCompare's C2M computes, and is tested against it.
"""

from __future__ import annotations

import numpy as np

from ..geometry.solid import mesh_arrays


class DesignSurface:
    """The design of a crossing, ready for fast queries.

    Parameters
    ----------
    crossing : ParametricCrossing or SlicedCrossing.
    dx, dy : mm, spacing of the height-field grid (1.0 and 0.2 keep the interpolation
        error below 0.001 mm on the running surface; see module doc).
    """

    def __init__(self, crossing, dx: float = 1.0, dy: float = 0.2):
        self.crossing = crossing
        x0, x1 = crossing.x_extent
        nx = int(np.ceil((x1 - x0) / dx))
        self.gx = np.linspace(x0, x1, nx + 1)
        secs = [crossing.section(float(x), max_step=0.25) for x in self.gx]
        y_lo = min(s.y_range[0] for s in secs)
        y_hi = max(s.y_range[1] for s in secs)
        ny = int(np.ceil((y_hi - y_lo) / dy))
        self.gy = y_lo + dy * np.arange(ny + 1)
        self.dx = (x1 - x0) / nx
        self.dy = dy
        # Outside a section's lateral range the surface is unknown: NaN.
        self.gz = np.vstack([s.height(self.gy) for s in secs]).astype(np.float64)
        self.floor_z = float(crossing.floor_z)
        self.z_top = float(np.nanmax(self.gz))
        # slope magnitude of the design surface, used to keep vertical measures to the
        # running surface (steep faces are read by the normal distance only)
        gzx, gzy = np.gradient(np.nan_to_num(self.gz, nan=self.floor_z), self.dx, self.dy)
        self.slope = np.hypot(gzx, gzy)
        self._scene = None

    # --- height field ---
    def _cell(self, x, y):
        fx = (np.asarray(x, dtype=float) - self.gx[0]) / self.dx
        fy = (np.asarray(y, dtype=float) - self.gy[0]) / self.dy
        inside = (fx >= 0) & (fx <= len(self.gx) - 1) & (fy >= 0) & (fy <= len(self.gy) - 1)
        i = np.clip(np.floor(fx).astype(np.int64), 0, len(self.gx) - 2)
        j = np.clip(np.floor(fy).astype(np.int64), 0, len(self.gy) - 2)
        return i, j, fx - i, fy - j, inside

    def _bilinear(self, grid, x, y):
        i, j, tx, ty, inside = self._cell(x, y)
        g00, g01 = grid[i, j], grid[i, j + 1]
        g10, g11 = grid[i + 1, j], grid[i + 1, j + 1]
        v = (1 - tx) * ((1 - ty) * g00 + ty * g01) + tx * ((1 - ty) * g10 + ty * g11)
        return np.where(inside, v, np.nan)

    def height(self, x, y) -> np.ndarray:
        """Design z (mm) at points (x, y) (mm), (n,); NaN outside the design."""
        return self._bilinear(self.gz, x, y)

    def slope_at(self, x, y) -> np.ndarray:
        """|grad z_design| (dimensionless) at (x, y), (n,)."""
        return self._bilinear(self.slope, x, y)

    def vertical(self, pts: np.ndarray) -> np.ndarray:
        """dz (mm) of points (n, 3) mm in the design frame; NaN outside the design."""
        return pts[:, 2] - self.height(pts[:, 0], pts[:, 1])

    # --- mesh ---
    @property
    def scene(self):
        """(RaycastingScene, origin (3,) float64 mm) of the recentred float32 mesh."""
        if self._scene is None:
            import open3d as o3d

            # Long thin loft triangles (up to 50 mm by 0.25 mm) make Open3D's float32
            # closest-point query pick a wrong triangle for about 0.1 % of the points near
            # steep faces (errors up to 0.3 mm against CloudCompare); splitting the edges
            # to 10 mm keeps the surface identical and the disagreement under 0.001 mm.
            verts, faces = mesh_arrays(self.crossing.solid().refine_to_length(10.0))
            origin = np.round(verts.mean(axis=0), 0)
            scene = o3d.t.geometry.RaycastingScene()
            scene.add_triangles(
                o3d.core.Tensor((verts - origin).astype(np.float32)),
                o3d.core.Tensor(faces.astype(np.uint32)),
            )
            self._scene = (scene, origin)
            self.mesh = (verts, faces)
            v = verts - origin
            self._tri = (v[faces[:, 0]], v[faces[:, 1]], v[faces[:, 2]])
        return self._scene

    def closest(self, pts: np.ndarray, chunk: int = 2_000_000):
        """Closest points on the design mesh.

        pts : (n, 3) float64 mm, design frame. Returns (signed distance (n,) mm with the
        module's sign convention, closest points (n, 3) float64 mm, unit normals (n, 3) of
        the closest triangles, outward).
        """
        import open3d as o3d

        scene, origin = self.scene
        n = len(pts)
        d = np.empty(n)
        cp = np.empty((n, 3))
        nr = np.empty((n, 3))
        for a in range(0, n, chunk):
            q = (pts[a:a + chunk] - origin).astype(np.float32)
            r = scene.compute_closest_points(o3d.core.Tensor(q))
            tri = r["primitive_ids"].numpy().astype(np.int64)
            # Open3D's float32 closest point can slide by tenths of a mm along the long,
            # thin loft triangles; it does find the right triangle, so the point is
            # projected again onto that triangle exactly in float64.
            q64 = pts[a:a + chunk] - origin
            c, nn = _closest_on_triangles(q64, self._tri[0][tri], self._tri[1][tri],
                                          self._tri[2][tri])
            diff = q64 - c
            dist = np.linalg.norm(diff, axis=1)
            # Outward normals of a closed, consistently wound solid: a point on the side
            # the normal faces is outside (material above the design: positive).
            sgn = np.where(np.einsum("ij,ij->i", diff, nn) >= 0.0, 1.0, -1.0)
            d[a:a + chunk] = sgn * dist
            cp[a:a + chunk] = c + origin
            nr[a:a + chunk] = nn
        return d, cp, nr

    def signed_distance(self, pts: np.ndarray) -> np.ndarray:
        """Signed point-to-mesh distance (n,) mm of design-frame points (n, 3) mm."""
        return self.closest(pts)[0]


def _closest_on_triangles(p, a, b, c):
    """Closest points (n, 3) on triangles (a, b, c) (each (n, 3)) to points p (n, 3), and
    the unit normals (n, 3) of the triangles; float64 (Ericson, Real-Time Collision
    Detection, 5.1.5, by Voronoi regions)."""
    ab, ac, ap = b - a, c - a, p - a
    dot = lambda u, v: np.einsum("ij,ij->i", u, v)  # noqa: E731
    d1, d2 = dot(ab, ap), dot(ac, ap)
    bp = p - b
    d3, d4 = dot(ab, bp), dot(ac, bp)
    cp = p - c
    d5, d6 = dot(ab, cp), dot(ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = 1.0 / (va + vb + vc)
        v = vb * denom
        w = vc * denom
        out = a + ab * v[:, None] + ac * w[:, None]  # inside the face
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    # Edge and vertex regions, later assignments win only where their test holds; the
    # tests are mutually exclusive, so the order does not matter.
    m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
    out[m] = a[m] + ab[m] * t_ab[m, None]
    m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
    out[m] = a[m] + ac[m] * t_ac[m, None]
    m = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
    out[m] = b[m] + (c[m] - b[m]) * t_bc[m, None]
    m = (d1 <= 0) & (d2 <= 0)
    out[m] = a[m]
    m = (d3 >= 0) & (d4 <= d3)
    out[m] = b[m]
    m = (d6 >= 0) & (d5 <= d6)
    out[m] = c[m]
    nrm = np.cross(ab, ac)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    return out, nrm


_CACHE: dict = {}


def design_surface(crossing) -> DesignSurface:
    """A cached DesignSurface per crossing hash (building one takes about a second)."""
    key = (getattr(crossing, "kind", ""), crossing.hash)
    if key not in _CACHE:
        if len(_CACHE) > 4:
            _CACHE.clear()
        _CACHE[key] = DesignSurface(crossing)
    return _CACHE[key]
