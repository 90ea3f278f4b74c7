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
- ``normal``: the signed distance to the design surface, outward positive (what
  CloudCompare's C2M computes against the design mesh, tested against it). Where the
  height field can answer it exactly (a smooth part of the running surface, no face or
  edge nearer than the point's own distance: `closest_heightfield`) it is the normal
  projection onto the exact height field, at a few million points per second; elsewhere
  (faces, edges, the nose tip, far points: about 7 % of a scan) the point-to-mesh
  distance to the watertight design solid (`crossing.solid()`), by Open3D's
  RaycastingScene on the mesh recentred to a local origin in float64 before the float32
  step (REFERENCE.md section 4), then projected again in float64 onto the triangle found.
  The two agree to the mesh's build tolerance (0.02 mm). Used for the registration, the
  cleaning (outlier gate) and the scalar written into the scan PLY.

The design's height grid is built vectorised from the parametric geometry (the rail
head arcs and the nose B-spline, as `ParametricCrossing.exact_height`), with a node at
the nose tip so that the step where the nose starts is not smeared over a cell.
"""

from __future__ import annotations

import numpy as np

from ..geometry.solid import mesh_arrays

SMOOTH_SLOPE = 2.0  # |grad z| up to which the height field answers normal distances (bilinear
# error on the R13 gauge corner at slope 2: 0.004 mm vertical, 0.002 mm normal)
CLEAR_MM = (1.0, 1.5, 2.0, 3.0, 5.0, 8.0)  # clearance levels (mm) of the height-field nodes


def _parametric_grid(crossing, gx: np.ndarray, dy: float):
    """(gy (ny,), gz (nx, ny), the row of gz at the nose tip without the nose) mm: the exact upper surface of a ParametricCrossing on the
    grid, vectorised: the wing rails are the rail head's arcs shifted to their gauge lines
    and raised (`ParametricCrossing.exact_height`), the nose its B-spline section sampled
    densely in its parameter (the curve is monotone in y: its control points are),
    the flangeway floor between them; NaN outside each x's lateral range (the feet of the
    outer flanks at the floor, as `crossing.section(x).y_range`)."""
    from scipy.interpolate import BSpline

    from ..geometry.parametric import KNOTS

    head, fz = crossing.head, float(crossing.floor_z)
    g_minus, g_plus = (np.asarray(v, dtype=float) for v in crossing.wing_gauge_y(gx))
    raise_ = np.asarray(crossing.wing_raise(gx), dtype=float)
    half = head.half_width_at(-14.0)  # gauge line 14 mm below the top, as the design
    yc_div, yc_main = g_minus - half, g_plus + half
    foot = np.array([head.half_width_at(fz - r) for r in raise_])
    y_lo, y_hi = yc_div - foot, yc_main + foot
    y0, y1 = float(y_lo.min()), float(y_hi.max())
    gy = y0 + dy * np.arange(int(np.ceil((y1 - y0) / dy)) + 1)
    Y = gy[None, :]
    gz = np.maximum(raise_[:, None] + head.height(Y - yc_div[:, None]),
                    raise_[:, None] + head.height(Y - yc_main[:, None]))
    gz = np.maximum(gz, fz)
    tip = np.flatnonzero(gx >= crossing.x_tip)
    tip_left = gz[tip[0]].copy() if len(tip) else None  # the tip section without the nose
    # the nose: dense in t near the side faces, where the curve turns fastest
    t = crossing._nose_params(4001)
    B = BSpline.design_matrix(t, KNOTS, 3).toarray()  # (nt, 6)
    for i in tip:
        P = crossing.nose_control_points(float(gx[i]))
        cy, cz = B @ P[:, 0], B @ P[:, 1]
        w = float(crossing.nose_width(gx[i]))
        m = (gy >= 0.0) & (gy <= w)
        gz[i, m] = np.maximum(gz[i, m], np.interp(gy[m], cy, cz))
    out = (Y < y_lo[:, None]) | (Y > y_hi[:, None])
    gz[out] = np.nan
    if tip_left is not None:
        tip_left[out[tip[0]]] = np.nan
    return gy, gz, tip_left


class DesignSurface:
    """The design of a crossing, ready for fast queries.

    Parameters
    ----------
    crossing : ParametricCrossing or SlicedCrossing.
    dx, dy : mm, spacing of the height-field grid (1.0 and 0.2 keep the interpolation
        error below 0.001 mm on the running surface; see module doc).
    """

    def __init__(self, crossing, dx: float = 1.0, dy: float = 0.2, *, stored: dict | None = None):
        self.crossing = crossing
        self._scene = None
        self.mesh = None
        if stored is not None:  # from the cache (`design_surface`): the grid and the mesh as built
            self.dx, self.dy = float(stored["dx"]), float(stored["dy"])
            self.gx, self.gy, self.gz = stored["gx"], stored["gy"], stored["gz"]
            self._tip_i = int(stored["tip_i"]) if int(stored["tip_i"]) >= 0 else None
            self._tip_left = stored["tip_left"] if self._tip_i is not None else None
            self.mesh = (stored["verts"], stored["faces"])
        else:
            self._build_grid(crossing, dx, dy)
        self._derive()

    def stored(self) -> dict:
        """The arrays `__init__(stored=...)` takes back: the grid and the mesh (built here
        if not yet), exactly; the rest is derived from them on load."""
        self.scene  # noqa: B018 -- builds the mesh
        return {"dx": self.dx, "dy": self.dy, "gx": self.gx, "gy": self.gy, "gz": self.gz,
                "tip_i": -1 if self._tip_i is None else self._tip_i,
                "tip_left": self._tip_left if self._tip_left is not None else np.zeros(0),
                "verts": self.mesh[0], "faces": self.mesh[1]}

    def _build_grid(self, crossing, dx: float, dy: float) -> None:
        x0, x1 = crossing.x_extent
        self.dy = dy
        self._tip_i, self._tip_left = None, None
        if hasattr(crossing, "wing_gauge_y") and hasattr(crossing, "nose_control_points"):
            # The nose starts with a step at its tip: a grid node sits exactly at x_tip,
            # and the cell before it is interpolated towards the tip section *without*
            # the nose (`_tip_left`), so no point before the tip reads a smeared nose.
            xt = float(crossing.x_tip)
            k = np.arange(np.ceil((x0 - xt) / dx - 1e-9), np.floor((x1 - xt) / dx + 1e-9) + 1)
            self.gx = xt + dx * k
            self.dx = float(dx)
            self.gy, self.gz, self._tip_left = _parametric_grid(crossing, self.gx, dy)
            self._tip_i = int(np.flatnonzero(np.isclose(self.gx, xt))[0])
        else:
            nx = int(np.ceil((x1 - x0) / dx))
            self.gx = np.linspace(x0, x1, nx + 1)
            self.dx = (x1 - x0) / nx
            secs = [crossing.section(float(x), max_step=0.25) for x in self.gx]
            y_lo = min(s.y_range[0] for s in secs)
            y_hi = max(s.y_range[1] for s in secs)
            ny = int(np.ceil((y_hi - y_lo) / dy))
            self.gy = y_lo + dy * np.arange(ny + 1)
            # Outside a section's lateral range the surface is unknown: NaN.
            self.gz = np.vstack([s.height(self.gy) for s in secs]).astype(np.float64)

    def _derive(self) -> None:
        self.floor_z = float(self.crossing.floor_z)
        self.z_top = float(np.nanmax(self.gz))
        # slope of the design surface, used to keep vertical measures to the running
        # surface (steep faces are read by the normal distance only)
        gzx, gzy = np.gradient(np.nan_to_num(self.gz, nan=self.floor_z), self.dx, self.dy)
        self.slope = np.hypot(gzx, gzy)
        self._gz_flat = np.ascontiguousarray(self.gz).ravel()  # for scalar gathers
        # Where the height field may answer the normal distance (see `closest`): nodes
        # whose box of half-width R mm holds only smooth nodes (defined, slope <=
        # SMOOTH_SLOPE: no face, edge or nose tip nearby), for R in CLEAR_MM; a node's
        # clearance is the largest such R (0: none). A box maximum filter of the bad nodes
        # per R (separable, O(n); the box ends at the grid's edge).
        from scipy import ndimage

        bad = ~np.isfinite(self.gz) | (self.slope > SMOOTH_SLOPE)
        self.clearance = np.zeros(bad.shape, dtype=np.float32)
        for R in CLEAR_MM:
            ri, rj = int(np.ceil(R / self.dx)), int(np.ceil(R / self.dy))
            near = ndimage.maximum_filter(bad, size=(2 * ri + 1, 2 * rj + 1), mode="constant", cval=False)
            self.clearance[~near] = R

    # --- height field ---
    def _cell(self, x, y):
        fx = np.nan_to_num((np.asarray(x, dtype=float) - self.gx[0]) / self.dx, nan=-1.0)
        fy = np.nan_to_num((np.asarray(y, dtype=float) - self.gy[0]) / self.dy, nan=-1.0)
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
        f, _, _, inside = self._interp_hg(np.ravel(x), np.ravel(y))
        return np.where(inside, f, np.nan).reshape(np.shape(x))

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
            if self.mesh is None:
                verts, faces = mesh_arrays(self.crossing.solid().refine_to_length(10.0))
                # refining leaves zero-area slivers (about 0.15 % of the triangles): they
                # add no surface, but a closest point on one has no normal and so no sign
                tri = verts[faces]
                area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
                faces = faces[area2 > 0.0]
            else:
                verts, faces = self.mesh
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

    def closest(self, pts: np.ndarray, chunk: int = 500_000):
        """Closest points on the design surface: the height field where it can answer
        exactly (`closest_heightfield`), the mesh (`closest_mesh`) for the rest.

        pts : (n, 3) float64 mm, design frame. Returns (signed distance (n,) mm, closest
        points (n, 3) mm, unit outward normals (n, 3)), the module's sign convention.
        Chunks run on a thread per core (numpy and Open3D release the GIL); each chunk
        writes its own rows, so the result does not depend on the threads.
        """
        n = len(pts)
        d = np.empty(n)
        cp = np.empty((n, 3))
        nr = np.empty((n, 3))
        import threading

        self.scene  # noqa: B018 -- build once, before the threads share it
        lock = threading.Lock()

        def run(a):
            P = pts[a:a + chunk]
            dd, cc, nn, ok = self.closest_heightfield(P)
            rest = np.flatnonzero(~ok)
            if len(rest):
                with lock:  # Open3D queries use all cores themselves; one at a time
                    dd[rest], cc[rest], nn[rest] = self.closest_mesh(P[rest])
            d[a:a + chunk], cp[a:a + chunk], nr[a:a + chunk] = dd, cc, nn
            return len(rest)

        starts = range(0, n, chunk)
        if n > chunk:
            import os
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(max_workers=min(os.cpu_count() or 1, 4)) as ex:
                n_mesh = sum(ex.map(run, starts))
        else:
            n_mesh = sum(run(a) for a in starts)
        self.last_mesh_fraction = n_mesh / max(n, 1)
        return d, cp, nr

    def closest_heightfield(self, pts: np.ndarray, iterations: int = 2):
        """Normal projection onto the height field z = h(x, y) (bilinear in the exact
        heights, gradients from central differences), by the fixed point
        q <- p_xy + d grad h / sqrt(1 + |grad h|^2), d = (p - s(q)) . n(q), which
        converges like (d x curvature)^k.

        Returns (d (n,), closest points (n, 3), normals (n, 3), ok (n,) bool). ok: the
        answer is the exact closest point: converged, on a smooth part of the surface,
        and every surface point nearer than |d| lies in the smooth part (the node's
        clearance is at least 2 |d| + 0.6 mm: a nearer point lies within 2 |d| of the
        foot laterally, and the foot within 0.51 mm of its node). Elsewhere (faces, edges,
        the nose tip, far points) the caller uses the mesh.
        """
        x, y, z = pts[:, 0], pts[:, 1], pts[:, 2]
        qx, qy = x.copy(), y.copy()
        for _ in range(iterations):
            f, fx, fy, inside = self._interp_hg(qx, qy)
            s = 1.0 / np.sqrt(1.0 + fx * fx + fy * fy)
            d = s * ((z - f) - fx * (x - qx) - fy * (y - qy))
            qx_new, qy_new = x + d * fx * s, y + d * fy * s
            step = np.abs(qx_new - qx) + np.abs(qy_new - qy)
            qx, qy = qx_new, qy_new
        f, fx, fy, inside = self._interp_hg(qx, qy)
        s = 1.0 / np.sqrt(1.0 + fx * fx + fy * fy)
        d = s * ((z - f) - fx * (x - qx) - fy * (y - qy))
        i = np.clip(np.rint(np.nan_to_num((qx - self.gx[0]) / self.dx)).astype(np.int64),
                    0, len(self.gx) - 1)
        j = np.clip(np.rint(np.nan_to_num((qy - self.gy[0]) / self.dy)).astype(np.int64),
                    0, len(self.gy) - 1)
        ok = (inside & np.isfinite(d) & (step < 1e-2)
              & (self.clearance[i, j] >= 2.0 * np.abs(d) + 0.6))
        cp = np.column_stack([qx, qy, f])
        nn = np.column_stack([-fx * s, -fy * s, s])
        return d, cp, nn, ok

    def _interp_hg(self, x, y):
        """Bilinear h and its exact gradient (dh/dx, dh/dy) at (x, y), and whether inside
        the grid. Scalar gathers from the flat grid: three times faster than 2-D fancy
        indexing of a stacked grid."""
        i, j, tx, ty, inside = self._cell(x, y)
        ny = len(self.gy)
        k = i * ny + j
        g = self._gz_flat
        g00, g01, g10, g11 = g.take(k), g.take(k + 1), g.take(k + ny), g.take(k + ny + 1)
        if self._tip_i is not None:
            m = np.flatnonzero(i == self._tip_i - 1)
            if len(m):
                g10[m], g11[m] = self._tip_left.take(j[m]), self._tip_left.take(j[m] + 1)
        a0 = g00 + ty * (g01 - g00)  # along y at i and i + 1
        a1 = g10 + ty * (g11 - g10)
        f = a0 + tx * (a1 - a0)
        fx = (a1 - a0) / self.dx
        fy = ((g01 - g00) + tx * ((g11 - g10) - (g01 - g00))) / self.dy
        return f, fx, fy, inside

    def closest_mesh(self, pts: np.ndarray, chunk: int = 1_000_000):
        """Closest points on the design mesh (Open3D BVH, then exact float64 projection).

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
            # Open3D answers INVALID_ID (2^32 - 1) for points it cannot place (non-finite
            # or beyond float32's range): they get an infinite distance and no normal
            lost = tri >= len(self._tri[0])
            tri[lost] = 0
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
            if lost.any():
                dist[lost], nn[lost] = np.inf, 0.0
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
#: version of what `DesignSurface.stored` holds and how it is built: change it with the
#: builder (the height grid, the mesh) so that no cached surface of older code is read
SURFACE_FORMAT = "crossgauge.design_surface/1"
SURFACES_KEPT = 12  # designs kept in the disk cache (about 0.7 GB); the least recently used go


def design_surface(crossing) -> DesignSurface:
    """The DesignSurface of a crossing, kept per process (the last few) and on disk in the
    cache folder (surfaces/, about 60 MB per design; see crossgauge._io.cache_dir):
    building one takes 3-4 s (grid and mesh), loading it well under a second, which every
    `compare` of a design after its first, and every worker of a network run, saves."""
    import hashlib

    from .._io import cache_dir, cached_file

    key = (getattr(crossing, "kind", ""), crossing.hash)
    if key not in _CACHE:
        if len(_CACHE) > 4:
            _CACHE.clear()
        name = hashlib.sha256(f"{key[0]}|{key[1]}|{SURFACE_FORMAT}".encode()).hexdigest()[:16]

        folder = cache_dir() / "surfaces"

        def load(f):
            with np.load(f, allow_pickle=False) as z:
                surf = DesignSurface(crossing, stored={k: z[k] for k in z.files})
            f.touch()  # recently used
            return surf

        def save(surf, f):
            np.savez(f, **surf.stored())
            kept = sorted((g for g in folder.glob("*.npz") if not g.name.startswith(".")),
                          key=lambda g: g.stat().st_mtime, reverse=True)  # not others' temporaries
            for old in kept[SURFACES_KEPT - 1:]:  # this one is not in there yet
                old.unlink(missing_ok=True)

        _CACHE[key] = cached_file(folder / f"{name}.npz", load, lambda: DesignSurface(crossing), save)
    return _CACHE[key]
