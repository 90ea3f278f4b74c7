"""Watertight 3-D solids of a crossing's running part, built with manifold3d.

Parametric designs: each part (both wing rails, the nose, and the base block under the
flangeways) is lofted through cross-sections of fixed vertex correspondence, then the
parts are united by manifold3d, which guarantees a closed, manifold result. Stations
along x are refined by bisection until the straight loft between two stations is within
`tolerance` mm of the exact section at their midpoint, so the mesh is fine where the nose
changes fast and coarse where nothing changes.

Measured slice sets: the upper surface is a height field z(x, y) on the slices' x
positions and a lateral grid; the solid is that surface closed down to a flat bottom.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import GeometryError


def _loft_mesh(polys: list[np.ndarray], xs: np.ndarray):
    """Closed triangle mesh through polygons (m, 2) (y, z) at stations xs (mm).

    Every polygon has the same vertex count m and vertex j corresponds along x.
    Returns (verts (k, 3) float64, tris (t, 3) int64) with outward normals.
    """
    import manifold3d as mf

    n, m = len(polys), len(polys[0])
    verts = np.empty((n, m, 3))
    for i, (x, p) in enumerate(zip(xs, polys)):
        verts[i, :, 0] = x
        verts[i, :, 1:] = p
    verts = verts.reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n - 1), np.arange(m), indexing="ij")
    a = i * m + j
    b = i * m + (j + 1) % m
    c = a + m
    d = b + m
    side = np.concatenate(
        [np.stack([a, b, d], -1).reshape(-1, 3), np.stack([a, d, c], -1).reshape(-1, 3)]
    )
    p0 = polys[0]
    ccw = 0.5 * np.sum(p0[:, 0] * np.roll(p0[:, 1], -1) - np.roll(p0[:, 0], -1) * p0[:, 1]) > 0
    order = slice(None) if ccw else slice(None, None, -1)
    idx = np.arange(m)[order]
    cap = np.asarray(mf.triangulate([polys[0][order]]), dtype=np.int64)
    # The side quads run along edges j -> j+1 at the first station, so its cap must run
    # the other way; the triangulation follows the polygon's CCW order.
    cap = idx[cap]
    cap0, cap_last = (cap[:, ::-1], cap) if ccw else (cap, cap[:, ::-1])
    cap_last = cap_last + (n - 1) * m
    tris = np.concatenate([side, cap0, cap_last])
    # Orientation from the signed volume: flip all if inward.
    v0, v1, v2 = verts[tris[:, 0]], verts[tris[:, 1]], verts[tris[:, 2]]
    vol = np.einsum("ij,ij->i", v0, np.cross(v1, v2)).sum() / 6.0
    if vol < 0:
        tris = tris[:, ::-1]
    return verts, tris


def _manifold(verts: np.ndarray, tris: np.ndarray, what: str):
    import manifold3d as mf

    mesh = mf.Mesh64(
        vert_properties=np.ascontiguousarray(verts, dtype=np.float64),
        tri_verts=np.ascontiguousarray(tris, dtype=np.uint32),
    )
    man = mf.Manifold(mesh)
    if man.status() != mf.Error.NoError:
        raise GeometryError(f"{what} is not a closed manifold ({man.status().name})")
    return man


def _stations(polys_at, key_x: list[float], x0: float, x1: float, tolerance: float,
              max_spacing: float, min_spacing: float) -> np.ndarray:
    """x stations (mm) so that linear lofting is within `tolerance` of every part."""
    xs = sorted({float(x) for x in key_x if x0 <= x <= x1} | {x0, x1})
    dense = [xs[0]]
    for a, b in zip(xs[:-1], xs[1:]):
        k = max(1, int(np.ceil((b - a) / max_spacing)))
        dense.extend(np.linspace(a, b, k + 1)[1:].tolist())
    cache = {x: polys_at(x) for x in dense}
    out = [dense[0]]
    stack = list(reversed(list(zip(dense[:-1], dense[1:]))))
    while stack:
        a, b = stack.pop()
        mid = 0.5 * (a + b)
        if b - a > 2 * min_spacing:
            pm = cache.setdefault(mid, polys_at(mid))
            err = max(
                float(np.abs(pm[k] - 0.5 * (cache[a][k] + cache[b][k])).max())
                for k in range(len(pm))
            )
            if err > tolerance:
                stack.append((mid, b))
                stack.append((a, mid))
                continue
        out.append(b)
    return np.array(out)


def parametric_solid(crossing, tolerance: float = 0.02, max_spacing: float = 50.0):
    """manifold3d.Manifold of the running part of a ParametricCrossing.

    tolerance : mm, largest gap allowed between the loft and the exact midpoint section.
    """
    import manifold3d as mf

    d = crossing.design
    fz = crossing.floor_z
    z_in = fz - 5.0  # part bottoms reach into the base block so the union is clean
    zb = -d.base_depth
    x0, x1 = crossing.x_extent
    key = [*d.section_x, d.x_throat, d.x_throat - d.knuckle_length / 2,
           d.x_throat + d.knuckle_length / 2, -d.wing_rail.bend_start_before_tp,
           -d.wing_rail.bend_end_before_tp, crossing.x_tip]

    def wing_polys(x):
        return [crossing.wing_outline(x, s, z_in) for s in (-1, 1)]

    def nose_poly(x):
        return [crossing.nose_outline(x, z_in, n=121)]

    def base_poly(x):
        left = crossing.wing_outline(x, -1, fz)[0, 0]
        right = crossing.wing_outline(x, +1, fz)[-1, 0]
        return [np.array([[left, zb], [right, zb], [right, fz], [left, fz]])]

    parts = []
    xs_w = _stations(lambda x: wing_polys(x) + base_poly(x), key, x0, x1, tolerance,
                     max_spacing, 1.0)
    wing = [wing_polys(x) for x in xs_w]
    for k, name in enumerate(("diverging wing rail", "main wing rail")):
        parts.append(_manifold(*_loft_mesh([w[k] for w in wing], xs_w), name))
    parts.append(_manifold(*_loft_mesh([base_poly(x)[0] for x in xs_w], xs_w), "base block"))
    xs_n = _stations(nose_poly, key, crossing.x_tip, x1, tolerance, max_spacing, 0.5)
    parts.append(_manifold(*_loft_mesh([nose_poly(x)[0] for x in xs_n], xs_n), "nose"))
    solid = mf.Manifold.batch_boolean(parts, mf.OpType.Add)
    if solid.status() != mf.Error.NoError or solid.genus() != 0:
        raise GeometryError(
            f"the crossing solid of {d.name!r} is not one closed body "
            f"(status {solid.status().name}, genus {solid.genus()}): check the design's widths"
        )
    return solid


def heightfield_solid(x: np.ndarray, y: np.ndarray, z: np.ndarray, z_bottom: float):
    """Closed solid under a height field z[i, j] at (x[i], y[j]) (mm) down to z_bottom."""
    nx, ny = len(x), len(y)
    X, Y = np.meshgrid(x, y, indexing="ij")
    top = np.column_stack([X.ravel(), Y.ravel(), z.ravel()])
    bot = top.copy()
    bot[:, 2] = z_bottom
    verts = np.vstack([top, bot])
    nt = nx * ny
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="ij")
    a = (i * ny + j).ravel()
    b, c, d = a + ny, a + ny + 1, a + 1
    top_t = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    bot_t = top_t[:, ::-1] + nt
    # Side walls around the boundary loop, top ring to bottom ring.
    ring = np.concatenate([
        np.arange(ny),  # x = x0 edge
        np.arange(1, nx) * ny + ny - 1,  # y = y_max edge
        (nx - 1) * ny + np.arange(ny - 2, -1, -1),  # x = x_max edge
        np.arange(nx - 2, 0, -1) * ny,  # y = y_min edge
    ])
    r0, r1 = ring, np.roll(ring, -1)
    # The ring runs against the top's boundary edges, so the walls use r0 -> r1 on top.
    walls = np.concatenate([np.stack([r0, r1, r1 + nt], 1), np.stack([r0, r1 + nt, r0 + nt], 1)])
    tris = np.concatenate([top_t, bot_t, walls])
    v0, v1, v2 = verts[tris[:, 0]], verts[tris[:, 1]], verts[tris[:, 2]]
    if np.einsum("ij,ij->i", v0, np.cross(v1, v2)).sum() < 0:
        tris = tris[:, ::-1]
    return _manifold(verts, tris, "measured crossing solid")


def mesh_arrays(solid) -> tuple[np.ndarray, np.ndarray]:
    """(verts (n, 3) float64 mm, faces (m, 3) int64) of a manifold."""
    mesh = solid.to_mesh64()
    return np.asarray(mesh.vert_properties)[:, :3].copy(), np.asarray(mesh.tri_verts).astype(np.int64)


def write_mesh(solid, path: Path) -> None:
    """Write a manifold as binary STL or PLY (by suffix), millimetres, atomically."""
    import trimesh

    from .._io import atomic_write_bytes

    verts, faces = mesh_arrays(solid)
    # process=False: merging vertices could break the manifold result (REFERENCE.md §4).
    tm = trimesh.Trimesh(verts, faces, process=False)
    suffix = path.suffix.lower()
    if suffix == ".stl":
        data = tm.export(file_type="stl")
    elif suffix == ".ply":
        data = tm.export(file_type="ply", encoding="binary")
    else:
        raise GeometryError(f"cannot write {path.name}: use a .stl or .ply file name")
    atomic_write_bytes(path, data)
