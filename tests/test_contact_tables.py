"""ContactTable: slots, bilinear query, deterministic files, plain-rail tables."""

import numpy as np
import pytest

from crossgauge.contact.search import ContactSearch, rail_surface
from crossgauge.contact.tables import (
    BOOL_FIELDS,
    FIELDS,
    Z_ABSENT,
    ContactTable,
    build_contact_table,
    plain_rail_table,
)
from crossgauge.errors import CrossgaugeError
from crossgauge.geometry import load_crossing

REF = "optimisation/ref.json"
XG = np.array([-400.0, -100.0, 0.0, 150.0, 300.0, 450.0, 700.0, 1200.0])
YG = np.array([-3.0, 0.0, 3.0])


@pytest.fixture(scope="module")
def ref():
    return load_crossing(REF)


@pytest.fixture(scope="module")
def table(ref):
    return build_contact_table(ref, "S1002", XG, YG)


def test_shapes_and_meta(table, ref):
    for n in FIELDS + BOOL_FIELDS:
        assert getattr(table, n).shape == (len(XG), len(YG), 2)
    assert table.patch_names == ("wing_main", "nose")
    assert table.meta["crossing_hash"] == ref.hash and table.meta["wheel"] == "S1002"
    assert np.all(np.isfinite(np.stack([getattr(table, n) for n in FIELDS])))
    assert np.all(table.curv_A > 0) and np.all(table.curv_B > 0)


def test_slots_wing_then_nose(table, ref):
    pr = table.present
    assert pr[0, :, 0].all() and not pr[0, :, 1].any()  # -400: wing only
    assert pr[-1, :, 1].all() and not pr[-1, :, 0].any()  # 1200: nose only
    assert pr[4, 1].all()  # 300, centred: both potential patches
    # slot 0 lies on the main wing rail, slot 1 on the nose
    for i, x in enumerate(XG):
        for j in range(len(YG)):
            if pr[i, j, 0]:
                xc = x + table.x_contact[i, j, 0]
                assert table.y_rail[i, j, 0] >= float(ref.wing_gauge_y(xc)[1]) - 1.0
            if pr[i, j, 1]:
                xc = x + table.x_contact[i, j, 1]
                assert -1.0 <= table.y_rail[i, j, 1] <= float(ref.nose_width(xc)) + 1.0
    assert np.all(table.z_touch[~pr] == Z_ABSENT)


def test_table_matches_direct_search(table, ref):
    surf = rail_surface(ref)
    cs = ContactSearch(surf, "S1002", x_range=(300, 300))
    pts = surf.label(cs.search(300.0, 0.0))
    by = {p.part: p for p in pts}
    assert table.z_touch[4, 1, 0] == pytest.approx(by["wing_main"].z_touch, abs=1e-9)
    assert table.z_touch[4, 1, 1] == pytest.approx(by["nose"].z_touch, abs=1e-9)


def test_query_bilinear_and_vectorised(table):
    q = table.query(XG[4], YG[1])
    assert q["z_touch"].shape == (2,)
    assert q["z_touch"] == pytest.approx(table.z_touch[4, 1])
    xm, ym = 0.5 * (XG[4] + XG[5]), 0.5 * (YG[1] + YG[2])
    q = table.query(xm, ym)
    expect = table.gamma[4:6, 1:3].mean(axis=(0, 1))
    assert q["gamma"] == pytest.approx(expect)
    xs = np.linspace(-500, 1300, 37).reshape(37, 1)
    ys = np.linspace(-4, 4, 5).reshape(1, 5)
    q = table.query(xs, ys)
    assert q["z_touch"].shape == (37, 5, 2) and q["valid"].dtype == bool
    assert q["z_touch"][0, 0] == pytest.approx(table.z_touch[0, 0])  # clamped at the edge


def test_save_load_deterministic(table, tmp_path):
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    table.save(a)
    t2 = ContactTable.load(a)
    t2.save(b)
    assert a.read_bytes() == b.read_bytes()
    for n in ("x_grid", "y_grid") + FIELDS + BOOL_FIELDS:
        assert np.array_equal(getattr(t2, n), getattr(table, n))
    assert t2.meta == table.meta and t2.key == table.key


def test_load_errors(tmp_path):
    with pytest.raises(CrossgaugeError):
        ContactTable.load(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(CrossgaugeError):
        ContactTable.load(bad)


def test_cache_key_depends_on_wheel_and_grid(ref, table):
    t_hit = build_contact_table(ref, "HIT-standin", XG[:2], YG[:2])
    t_s = build_contact_table(ref, "S1002", XG[:2], YG[:2])
    assert len({table.key, t_hit.key, t_s.key}) == 3


def test_cache_key_of_a_profile_follows_its_points(ref):
    """A wheel Profile (what simulate passes for a profile file) under the same name with
    other points (an edited measured profile) gets another key; a named wheel keeps its."""
    from crossgauge.contact.tables import table_cache_key
    from crossgauge.profiles.profile import Profile
    from crossgauge.profiles.wheels import s1002_profile

    w = s1002_profile()
    a = Profile("fleet-wheel", w.y, w.z, "wheel", "test")
    b = Profile("fleet-wheel", w.y, w.z - 0.001 * w.y, "wheel", "test")  # 0.06 mm tilt at the rim
    keys = {table_cache_key(ref.hash, "fleet-wheel", XG, YG, 460.0, 2, wheel=p) for p in (a, b)}
    assert len(keys) == 2
    assert table_cache_key(ref.hash, "S1002", XG, YG, 460.0, 2) == table_cache_key(
        ref.hash, "S1002", XG, YG, 460.0, 2, wheel="S1002")


def test_plain_rail_table():
    t = plain_rail_table("54E1", "S1002", y_grid=np.arange(-4.0, 8.01, 1.0), inclination=1 / 40)
    assert t.z_touch.shape == (1, 13, 1) and t.present.all()
    g = t.gamma[0, :, 0]
    assert np.degrees(g[4]) < 6.0  # centred: tread contact
    assert np.degrees(g[-1]) > 60.0  # y_w = +8: flange contact
    q = t.query([-1000.0, 0.0, 5000.0], 0.0)  # uniform along x
    assert np.allclose(q["z_touch"], t.z_touch[0, 4, 0])
    t2 = plain_rail_table("54E1", "S1002", y_grid=np.arange(-4.0, 8.01, 1.0), inclination=1 / 40,
                          max_patches=2)
    assert t2.patch_names == ("crown_side", "gauge_corner")
    with pytest.raises(CrossgaugeError):
        plain_rail_table("99E9", "S1002")


# --------------------------------------------------------------------------- vectorised build
def test_fast_heights_equal_sections(ref):
    """The vectorised surface sampler (surface_fast) gives the heights of the sections
    themselves (crossing.section(x).height(y)) on the ref design."""
    from crossgauge.contact.surface_fast import ParametricHeights

    y = np.arange(-60.0, 130.0, 0.25)
    xs = np.linspace(ref.x_extent[0], ref.x_extent[1], 97)
    slow = np.array([ref.section(float(x), max_step=0.5).height(y) for x in xs])
    slow = np.where(np.isfinite(slow), slow, -1000.0)
    assert np.abs(ParametricHeights(ref).heights(xs, y) - slow).max() < 1e-9


def test_fast_heights_equal_slices(testbank):
    from crossgauge.contact.surface_fast import sliced_heights

    uk = load_crossing(testbank / "profiles" / "uk_crossing.slcs")
    xs = np.linspace(-3000.0, 3000.0, 61)
    y = np.arange(-120.0, 100.0, 0.25)
    slow = np.array([uk.section(float(x)).height(y) for x in xs])
    slow = np.where(np.isfinite(slow), slow, -1000.0)
    assert np.abs(sliced_heights(uk, xs, y) - slow).max() < 1e-9


@pytest.mark.parametrize("wheel", ["S1002", "HIT-standin"])
@pytest.mark.parametrize("x_shift", [0.0, 0.37])
def test_vectorised_build_equals_per_cell_search(ref, wheel, x_shift):
    """build_contact_table (all cells at once, with the ξ pruning) agrees with the
    per-cell search (every ξ, one ContactPoint at a time) on every field and cell,
    over the wing-rail bend, the throat, the transfer and the full nose; axles on the
    1 mm rail sampling (tables) and between its rows (interpolated, x_shift mm)."""
    xg = np.array([-1200.0, -700.0, -250.0, -40.0, 0.0, 95.0, 240.0, 385.0, 520.0, 900.0, 1300.0]) + x_shift
    yg = np.array([-11.5, -4.0, -0.5, 0.0, 2.5, 7.0, 11.0])
    tab = build_contact_table(ref, wheel, xg, yg)
    surf = rail_surface(ref)
    cs = ContactSearch(surf, wheel, y_w_range=(yg[0], yg[-1]), x_range=(xg[0], xg[-1]))
    n_cmp = 0
    for i, x in enumerate(xg):
        for j, pts in enumerate(cs.search_row(float(x), yg)):
            slots, _ = surf.assign_slots(pts, 2)
            got = {s for s in range(2) if tab.present[i, j, s]}
            assert got == {s for s, _ in slots}, (x, yg[j])
            for s, p in slots:
                for n in FIELDS:
                    assert getattr(tab, n)[i, j, s] == pytest.approx(getattr(p, n), abs=1e-9), (n, x, yg[j])
                assert tab.valid[i, j, s] == p.valid
                n_cmp += 1
    assert n_cmp > 100


def test_window_max_kernel():
    """_kernels.window_max (the ξ-range bound of the search) equals the brute-force
    sliding maximum, for windows shorter than, equal to and longer than a block."""
    from crossgauge.contact._kernels import window_max

    rng = np.random.default_rng(1)
    a = rng.normal(size=(3, 47))
    for w in (1, 2, 5, 46, 47):
        ref_max = np.array([[a[j, i:i + w].max() for i in range(47 - w + 1)] for j in range(3)])
        assert np.array_equal(window_max(a, w), ref_max)


def _fill_absent_per_row(arr, present):
    """Reference fill, in place and row by row: each absent cell of a slot takes the
    nearest present cell's value along y (ties: lower y); rows with nothing copy the
    nearest row that has something (ties: lower x); slots never present are zero."""
    nx, ny, P = arr.shape
    for p in range(P):
        a, m = arr[:, :, p], present[:, :, p]
        if not m.any():
            a[:] = 0.0
            continue
        # along y within each x row
        rows_with = m.any(axis=1)
        jj = np.arange(ny)
        for i in np.nonzero(rows_with)[0]:
            idx = np.nonzero(m[i])[0]
            nearest = idx[np.clip(np.searchsorted(idx, jj), 0, len(idx) - 1)]
            left = idx[np.clip(np.searchsorted(idx, jj) - 1, 0, len(idx) - 1)]
            pick = np.where(np.abs(left - jj) <= np.abs(nearest - jj), left, nearest)
            a[i] = a[i, pick]
        # rows with nothing: copy the nearest row that has something
        idx = np.nonzero(rows_with)[0]
        for i in np.nonzero(~rows_with)[0]:
            k = idx[np.argmin(np.abs(idx - i))]
            a[i] = a[k]


def test_vectorised_fill_equals_per_row_fill():
    """_fill_absent_all (one index map for all fields) fills exactly as the plain
    per-row nearest-cell search, on random presence patterns with empty rows and empty
    slots."""
    from crossgauge.contact.tables import _fill_absent_all

    rng = np.random.default_rng(0)
    for trial in range(300):
        nx, ny = rng.integers(1, 9, 2)
        pr = rng.random((nx, ny, 2)) < rng.random()
        if trial % 5 == 0:
            pr[rng.integers(0, nx)] = False
        a = rng.random((nx, ny, 2))
        d = {"f": a.copy()}
        _fill_absent_per_row(a, pr)
        _fill_absent_all(d, pr, ["f"])
        assert np.array_equal(a, d["f"])
