"""Point-to-design distances against analytic offsets and CloudCompare's C2M."""

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import require_tool

from crossgauge.geometry import load_crossing
from crossgauge.scan.deviation import design_surface

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def ref():
    return load_crossing(ROOT / "optimisation" / "ref.json")


def _exact_points(ref, xs, step=0.5):
    """Points (n, 3) on the exact surface (`exact_height`: the rail arcs and the nose
    B-spline, independent of the height grid and the mesh) and their unit normals from
    central differences of it."""
    pts, nrm = [], []
    h = 1e-3
    for x in xs:
        sec = ref.section(float(x))
        y = np.arange(sec.y_range[0] + 2, sec.y_range[1] - 2, step)
        z = ref.exact_height(float(x), y)
        zy = (ref.exact_height(float(x), y + h) - ref.exact_height(float(x), y - h)) / (2 * h)
        zx = (ref.exact_height(float(x) + h, y) - ref.exact_height(float(x) - h, y)) / (2 * h)
        n = np.column_stack([-zx, -zy, np.ones_like(y)])
        keep = np.hypot(zx, zy) < 1.0  # the running surface (a template's bands)
        pts.append(np.column_stack([np.full_like(y, x), y, z])[keep])
        nrm.append((n / np.linalg.norm(n, axis=1, keepdims=True))[keep])
    return np.vstack(pts), np.vstack(nrm)


def test_known_offsets_along_the_normal(ref):
    """A point put at distance d along the exact surface normal is at signed distance d
    (d < 0 inside: material missing); a point raised by dz is at vertical deviation dz."""
    surf = design_surface(ref)
    rng = np.random.default_rng(4)
    xs = [-1000.0, -150.0, 250.0, 900.0]  # closure rails, throat, nose rising, nose at V
    p, n = _exact_points(ref, xs, step=1.0)
    d = rng.uniform(-1.0, 1.0, len(p))
    q = p + d[:, None] * n
    got = surf.signed_distance(q)
    hf = surf.closest_heightfield(q)[3]
    assert hf.mean() > 0.7  # most answered by the height field ...
    assert np.abs(got - d)[hf].max() < 0.003  # ... exactly
    # the rest by the mesh (within its 0.02 mm tolerance of the exact surface). Near a
    # face another part of the surface may be nearer than the foot: |d| is a bound.
    assert (np.abs(got) <= np.abs(d) + 0.025).all()
    assert np.median(np.abs(got - d)[~hf]) < 0.01
    dz = rng.uniform(-1.0, 1.0, len(p))
    # vertical: bilinear in the exact heights (0.2 mm laterally), away from the faces
    flat = surf.slope_at(p[:, 0], p[:, 1]) < 1.0
    up = p + np.column_stack([0 * dz, 0 * dz, dz])
    assert np.abs(surf.vertical(up) - dz)[flat].max() < 0.003


def test_flat_floor_is_a_plane(ref):
    """Above the flat flangeway floor, far from any face, the distance is the height
    above the plane z = floor_z."""
    surf = design_surface(ref)
    x = np.linspace(-1300, -800, 200)
    g_div, g_main = ref.wing_gauge_y(x)
    # the floor between the main wing rail's gauge line and the diverging closure rail
    y = 0.5 * (np.asarray(g_div) + np.asarray(g_main)) + 0 * x
    h = np.linspace(0.05, 2.0, len(x))
    q = np.column_stack([x, y, ref.floor_z + h])
    assert np.allclose(surf.height(x, y), ref.floor_z, atol=1e-9)
    assert np.abs(surf.signed_distance(q) - h).max() < 1e-6


def _c2m(tmp_path, pts, verts, faces):
    """CloudCompare's signed C2M distances of pts to the mesh (headless)."""
    import trimesh

    cc = require_tool("CloudCompare")
    np.savetxt(tmp_path / "scan.xyz", pts, fmt="%.6f")
    (tmp_path / "mesh.ply").write_bytes(
        trimesh.Trimesh(verts, faces, process=False).export(file_type="ply", encoding="binary"))
    subprocess.run([cc, "-SILENT", "-AUTO_SAVE", "OFF", "-O", "scan.xyz", "-O", "mesh.ply",
                    "-C2M_DIST", "-C_EXPORT_FMT", "ASC", "-SAVE_CLOUDS", "FILE", "out.asc"],
                   cwd=tmp_path, check=True, capture_output=True, timeout=300,
                   env={**os.environ, "QT_QPA_PLATFORM": "offscreen"})
    out = np.loadtxt(tmp_path / "out.asc")
    assert np.abs(out[:, :3] - pts).max() < 2e-4  # same points (CC keeps float32), same order
    return out[:, 3]


def test_signed_distance_against_cloudcompare(ref, tmp_path):
    """The same scan-like points and the same design mesh: CloudCompare's C2M (positive
    on the side the triangle normals face, i.e. outside) against ours."""
    from crossgauge.scan.synth import sample_surface
    from crossgauge.scan.wear import validate_wear

    wear = validate_wear([{"x_mm": [300, 600], "y_mm": [3, 27], "dz_mm": -1.0}])
    pts, *_ = sample_surface(ref, wear, line_mm=10.0, point_mm=1.0, tilt_deg=20.0, seed=0)
    pts[:, 2] += np.random.default_rng(1).normal(0, 0.05, len(pts))
    surf = design_surface(ref)
    surf.scene  # noqa: B018 -- builds surf.mesh, the exact triangles queried
    verts, faces = surf.mesh
    cc = _c2m(tmp_path, pts, verts, faces)
    mesh_d = surf.closest_mesh(pts)[0]
    assert np.abs(mesh_d - cc).max() < 0.002  # the mesh path: the same distance
    ours = surf.signed_distance(pts)
    err = np.abs(ours - cc)
    # the height-field path measures to the exact surface, which the mesh follows to its
    # 0.02 mm build tolerance
    assert err.max() < 0.025 and np.percentile(err, 99) < 0.01
    far = np.abs(cc) > 0.03
    assert np.mean(np.sign(ours[far]) == np.sign(cc[far])) == 1.0
    # sign convention: the batter (material missing) is negative for both
    m = (pts[:, 0] > 420) & (pts[:, 0] < 480) & (pts[:, 1] > 12) & (pts[:, 1] < 18)
    assert np.median(ours[m]) < -0.9 and np.median(cc[m]) < -0.9


def test_surface_from_the_disk_cache_answers_as_the_built_one(ref, tmp_path, monkeypatch):
    """A design surface loaded from the cache folder gives the same distances, closest
    points and normals, bit for bit, as one built from the design (the analytic checks
    above hold for whichever compare gets); a damaged cache file is rebuilt."""
    from crossgauge.scan import deviation

    monkeypatch.setenv("CROSSGAUGE_CACHE", str(tmp_path))
    monkeypatch.setattr(deviation, "_CACHE", {})
    built = design_surface(ref)
    (f,) = (tmp_path / "surfaces").glob("*.npz")
    deviation._CACHE.clear()
    loaded = design_surface(ref)
    assert loaded is not built
    rng = np.random.default_rng(3)
    P = np.column_stack([rng.uniform(-700, 1300, 5000), rng.uniform(-90, 90, 5000),
                         rng.uniform(-45, 5, 5000)])
    for a, b in zip(built.closest(P), loaded.closest(P)):
        assert np.array_equal(a, b, equal_nan=True)
    assert np.array_equal(built.height(P[:, 0], P[:, 1]), loaded.height(P[:, 0], P[:, 1]),
                          equal_nan=True)
    f.write_bytes(b"not a zip")
    deviation._CACHE.clear()
    again = design_surface(ref)
    assert np.array_equal(again.closest(P[:100])[0], built.closest(P[:100])[0])
    assert f.stat().st_size > 1_000_000  # rewritten


def test_node_clearance_is_the_largest_box_free_of_rough_nodes():
    """Each height-field node's clearance, checked by brute force on a small grid with
    undefined nodes and a steep step: the largest R of CLEAR_MM whose box of half-width R
    (cut at the grid's edge) holds no undefined or steep node, 0 if none."""
    from types import SimpleNamespace

    from crossgauge.scan.deviation import CLEAR_MM, SMOOTH_SLOPE, DesignSurface

    rng = np.random.default_rng(3)
    gz = np.cumsum(rng.normal(0, 0.05, (40, 90)), axis=1)
    gz[:, 60:] += 5.0  # a step: steep between columns 59 and 60
    gz[rng.integers(0, 40, 6), rng.integers(0, 90, 6)] = np.nan
    s = DesignSurface.__new__(DesignSurface)
    s.crossing, s.gz, s.dx, s.dy = SimpleNamespace(floor_z=-40.0), gz, 1.0, 0.2
    s._derive()
    bad = ~np.isfinite(gz) | (s.slope > SMOOTH_SLOPE)
    for i in range(0, 40, 3):
        for j in range(0, 90, 4):
            want = 0.0
            for R in CLEAR_MM:
                ri, rj = int(np.ceil(R / s.dx)), int(np.ceil(R / s.dy))
                if not bad[max(i - ri, 0):i + ri + 1, max(j - rj, 0):j + rj + 1].any():
                    want = R
            assert s.clearance[i, j] == want, (i, j)
