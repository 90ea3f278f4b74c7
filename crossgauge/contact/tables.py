"""Contact tables: precomputed rigid wheel-rail contact geometry over (axle x, lateral y).

A `ContactTable` holds, for a grid of axle positions x (mm, crossing frame) and lateral
wheelset displacements y (mm), up to P potential contact patches found by
`crossgauge.contact.search` with the wheel's roundness taken into account. The dynamics
looks the table up with `query(x, y)` (bilinear in x and y, vectorised) and computes the
normal force per patch from the penetration z_touch − z_wheel (Hertz, c_h from curv_A,
curv_B).

Conventions (all lengths mm, angles rad, curvatures 1/mm)
---------------------------------------------------------
* Frame: the crossing's (x along the main line from TP, y lateral with 0 at the nose's
  main gauge line and + towards the main-route wing rail, z up, 0 at the nominal running
  surface). For a plain rail (`plain_rail_table`) the same wheel-local frame: y = 0 at
  the rail's gauge point (14 mm below its top), + towards the field side, z = 0 at the
  rail top.
* Table y = lateral wheelset displacement y_w, positive towards the wheel's FIELD side
  (the crossing's +y; this brings the flange against the gauge face: flange contact
  at y_w ≈ +7 mm for S1002 on a plain 54E1). The wheel's taping line then lies at
  y = Y_TAPING_CENTRED + y_w = 32.5 + y_w (see search.py for the derivation). The
  dynamics must pass +y_w for the crossing-side wheel and the sign-flipped track
  displacement for the opposite wheel if its field side points the other way.
* z_touch: the wheel height at which the patch just touches, given as axle height minus
  r0 (a wheel whose taping-line circle stands on z = 0 has z_touch 0 on a flat rail at
  z = 0). Rigid penetration for a wheel whose axle is at r0 + z_w: z_touch − z_w (> 0 in
  contact), normal approach δ ≈ (z_touch − z_w)·cos(gamma).
* gamma: contact angle, atan of the common tangent's slope dz/dy; positive when the
  surface rises towards the field side (tread cone, flange root, flange flank ≈ +70°).
* rolling_radius = r0 + F(s_wheel); x_contact = contact x minus axle x (> 0 ahead of the
  axle, i.e. in the direction of travel +x); y_rail, z_rail: contact point on the rail;
  s_wheel: S of the contact point on the wheel profile.
* curv_A, curv_B: Hertz gap coefficients A (rolling) and B (lateral) of REFERENCE
  section 3, clamped to >= CURV_MIN (search.CURV_MIN) so they stay usable.
* valid: False where Hertz is outside its validity (conformal A or B <= 0 before the
  clamp, curvature changing strongly within the patch, edge contact).
* present: False where that patch slot has no contact; there z_touch = Z_ABSENT (far
  below any wheel) and the other fields copy the nearest present cell of the same slot
  (so an interpolation across the boundary stays finite). A patch that appears between
  two grid nodes is seen by `query` with a z_touch pulled down towards Z_ABSENT: keep
  the grid fine where patches appear near contact.

Patch slots (consistent over the whole table, decided by where the contact lies):
* ParametricCrossing: slot 0 = main-route wing rail (y_rail >= its gauge line − 1 mm,
  before the nose exists: every rail contact), slot 1 = nose (x_c >= x_tip and
  −1 <= y_rail <= w(x_c) + 1). Contacts on the diverging wing rail or the flangeway floor
  are dropped (counted in meta["n_dropped"]).
* SlicedCrossing (no parts): the frame y is the slice y minus the set's main gauge line
  (search.slice_gauge_offset, meta["y_frame_offset_mm"]). A contact is on the nose
  (slot 1) if it lies at or after the tip (x_c >= crossing.x_tip) on the part that
  starts at the main gauge line: no flangeway (a point more than 20 mm below the
  contact) between y = 1 mm and the contact. Any other contact is on the wing rail
  (slot 0): before the tip the straight wing rail owns the gauge line, after it the
  wing rail lies beyond the flangeway. Per slot the highest contact is kept.
* Plain rail: slot 0 = the highest contact (the one nearest to touching). With
  max_patches = 2, slot 0 = contacts on the crown side (y_rail > y_corner, the R80/R13
  joint, about 10 mm from the gauge line), slot 1 = gauge corner / flange contacts.
* With max_patches = 1 a crossing table keeps only the highest contact in slot 0.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import CrossgaugeError

__all__ = [
    "ContactTable",
    "FIELDS",
    "BOOL_FIELDS",
    "Z_ABSENT",
    "build_contact_table",
    "plain_rail_table",
    "plain_rail_key",
    "table_cache_key",
    "ContactTableError",
]

#: Float fields of a table, each (nx, ny, P), in this fixed order (also the file order).
FIELDS = (
    "z_touch",  # mm, axle height above r0 at first touch
    "gamma",  # rad, contact angle
    "rolling_radius",  # mm
    "x_contact",  # mm, contact x − axle x
    "y_rail",  # mm, contact y on the rail
    "z_rail",  # mm, contact z on the rail
    "s_wheel",  # mm, contact S on the wheel profile
    "curv_A",  # 1/mm, Hertz A (rolling)
    "curv_B",  # 1/mm, Hertz B (lateral)
)
#: Boolean fields, each (nx, ny, P).
BOOL_FIELDS = ("valid", "present")
#: Normal-contact fields, each (nx, ny, P, len(normal.LEVELS_MM)): the patch's normal force
#: (N) and equivalent semi-axes a (rolling), b (mm) at the normal approaches LEVELS_MM
#: (`crossgauge.contact.normal`); the maximum pressure is 3N/(2πab); and the creep shape
#: factors k2, k3 (dimensionless) of the real patch: its linear-theory creep forces are
#: Kalker's of the ellipse a, b with C11, C22 times k2 and C23 times k3 (1 for Hertz;
#: normal.py "Tangential contact on the strip patch").
LEVEL_FIELDS = ("level_n", "level_a", "level_b", "level_k2", "level_k3")
#: Normal-contact methods a table can hold: "strip" (from the gap over the patch,
#: normal.strip_normal) or "hertz" (from curv_A, curv_B at the first-touch point).
NORMAL_METHODS = ("strip", "hertz")
#: mm, a lateral column belongs to a patch while the touch height between it and the
#: patch's first-touch point never drops more than this: a flangeway (>= 20 mm deep)
#: separates rail bodies, the dip between two humps of one crown (< 1 mm) does not.
BODY_DROP_MM = 3.0
#: mm, half-width of the lateral window over which a patch is integrated (a wheel-rail
#: patch is at most ~25 mm wide; the two humps of a bridged crown lie ~17 mm apart).
PATCH_HALF_WINDOW_MM = 15.0

#: z_touch (mm) written where a patch slot is empty: far below any wheel.
Z_ABSENT = -50.0

#: file format of a saved table (2: normal-contact levels added; 3: creep shape factors)
TABLE_FORMAT = "crossgauge.contact_table/3"

_ZIP_DATE = (1980, 1, 1, 0, 0, 0)  # fixed zip entry time: identical bytes for identical tables


class ContactTableError(CrossgaugeError):
    """A contact table file is missing, unreadable or of another format version."""


def cached_table(cache_dir, key: str, build) -> "ContactTable":
    """The table `key` from the .npz cache in `cache_dir`, or `build()` it and store it
    (crossgauge._io.cached_file: parallel workers never read half a file, a damaged file
    is rebuilt)."""
    from .._io import cached_file

    return cached_file(Path(cache_dir) / f"{key}.npz", ContactTable.load, build,
                       lambda tab, f: tab.save(f))


def _wheel_digest(wheel) -> str:
    """The samples' digest of a wheel profile, a name or a Profile ('' if a name does not
    resolve): a changed profile under the same name gets new tables."""
    from .search import as_wheel

    try:
        return as_wheel(wheel).digest
    except Exception:
        return ""


def table_cache_key(crossing_hash: str, wheel_name: str, x_grid, y_grid, r0: float,
                    max_patches: int, extra: str = "", wheel=None) -> str:
    """16 hex digits identifying a table: crossing hash + wheel + grids + r0 + slots.
    wheel: the wheel Profile when it is not a named one (its points decide the digest, so
    an edited profile file under the same name gets a new table)."""
    h = hashlib.sha256()
    h.update(f"{crossing_hash}|{wheel_name}|{_wheel_digest(wheel_name if wheel is None else wheel)}|{float(r0)!r}|{int(max_patches)}|"
             f"{extra}|{TABLE_FORMAT}".encode())
    h.update(np.ascontiguousarray(x_grid, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(y_grid, dtype="<f8").tobytes())
    return h.hexdigest()[:16]


@dataclass
class ContactTable:
    """Rigid contact geometry on a grid, P patch slots.

    x_grid : (nx,) float, mm, axle x, strictly increasing.
    y_grid : (ny,) float, mm, lateral wheelset displacement y_w, strictly increasing.
    z_touch, gamma, rolling_radius, x_contact, y_rail, z_rail, s_wheel, curv_A, curv_B :
        (nx, ny, P) float64 (units in the module docstring).
    valid, present : (nx, ny, P) bool.
    meta : JSON-able dict: "crossing", "crossing_hash", "wheel", "r0", "patch_names",
        "y_taping_centred", "key", search parameters, "n_dropped", "build_s".
    """

    x_grid: np.ndarray
    y_grid: np.ndarray
    z_touch: np.ndarray
    gamma: np.ndarray
    rolling_radius: np.ndarray
    x_contact: np.ndarray
    y_rail: np.ndarray
    z_rail: np.ndarray
    s_wheel: np.ndarray
    curv_A: np.ndarray
    curv_B: np.ndarray
    valid: np.ndarray
    present: np.ndarray
    level_n: np.ndarray = None
    level_a: np.ndarray = None
    level_b: np.ndarray = None
    level_k2: np.ndarray = None
    level_k3: np.ndarray = None
    meta: dict = field(default_factory=dict)

    @property
    def n_patches(self) -> int:
        return int(self.z_touch.shape[2])

    @property
    def patch_names(self) -> tuple[str, ...]:
        return tuple(self.meta.get("patch_names", [f"patch{i}" for i in range(self.n_patches)]))

    @property
    def key(self) -> str:
        return str(self.meta.get("key", ""))

    # --- lookup ---
    def _weights(self, grid, q):
        """Index i and weight t of the bracketing cell, clamped to the grid ends."""
        if len(grid) == 1:
            z = np.zeros(np.shape(q), dtype=int)
            return z, np.zeros(np.shape(q))
        qc = np.clip(q, grid[0], grid[-1])
        i = np.clip(np.searchsorted(grid, qc, side="right") - 1, 0, len(grid) - 2)
        t = (qc - grid[i]) / (grid[i + 1] - grid[i])
        return i, t

    def query(self, x, y) -> dict:
        """Per-patch values at axle x (mm) and wheelset lateral y (mm), bilinear.

        x, y : float or array_like (broadcast together), shape Q. Outside the grid the
        values at the nearest grid edge are returned (no extrapolation).
        The fields are stacked once on the first call (edit the arrays before querying).
        Returns a dict: every name in FIELDS -> array Q + (P,) (float); "valid" and
        "present" -> bool arrays Q + (P,), True where the bilinear weight of the valid
        (present) corners is at least 1/2. Scalar x, y give arrays of shape (P,).
        """
        xq, yq = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        i, tx = self._weights(self.x_grid, xq)
        j, ty = self._weights(self.y_grid, yq)
        i1 = np.minimum(i + 1, len(self.x_grid) - 1)
        j1 = np.minimum(j + 1, len(self.y_grid) - 1)
        st = self._stacked()  # (nx, ny, P, F): one gather per corner for all fields
        w00 = ((1 - tx) * (1 - ty))[..., None, None]
        w10 = (tx * (1 - ty))[..., None, None]
        w01 = ((1 - tx) * ty)[..., None, None]
        w11 = (tx * ty)[..., None, None]
        v = w00 * st[i, j] + w10 * st[i1, j] + w01 * st[i, j1] + w11 * st[i1, j1]
        out = {name: v[..., k] for k, name in enumerate(FIELDS)}
        for k, name in enumerate(BOOL_FIELDS):
            out[name] = v[..., len(FIELDS) + k] >= 0.5
        return out

    def _stacked(self) -> np.ndarray:
        """(nx, ny, P, len(FIELDS) + len(BOOL_FIELDS)) float copy of all fields, cached."""
        st = getattr(self, "_stack_cache", None)
        if st is None:
            st = np.stack([getattr(self, n) for n in FIELDS]
                          + [getattr(self, n).astype(float) for n in BOOL_FIELDS], axis=-1)
            st = np.ascontiguousarray(st)
            object.__setattr__(self, "_stack_cache", st)
        return st

    # --- files ---
    def save(self, path) -> Path:
        """Write an .npz (zip of .npy) with deterministic bytes: fixed entry order, fixed
        zip timestamps, meta as sorted-key JSON. Returns the path."""
        path = Path(path)
        entries = [("x_grid", self.x_grid), ("y_grid", self.y_grid)]
        entries += [(n, getattr(self, n)) for n in FIELDS + BOOL_FIELDS + LEVEL_FIELDS]
        meta = json.dumps(self.meta, sort_keys=True, default=_json_default)
        entries.append(("meta", np.array(meta)))
        entries.append(("format", np.array(TABLE_FORMAT)))
        with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_STORED) as zf:
            for name, arr in entries:
                buf = io.BytesIO()
                # np.ascontiguousarray would turn the 0-d meta string into 1-d
                arr = np.asarray(arr)
                arr = arr.copy(order="C") if arr.ndim else arr
                np.lib.format.write_array(buf, arr, allow_pickle=False)
                info = zipfile.ZipInfo(f"{name}.npy", date_time=_ZIP_DATE)
                info.external_attr = 0o644 << 16
                zf.writestr(info, buf.getvalue())
        return path

    @classmethod
    def load(cls, path) -> "ContactTable":
        """Read a table written by `save`. Raises ContactTableError on a bad file."""
        path = Path(path)
        if not path.exists():
            raise ContactTableError(f"contact table {path} not found: build it with build_contact_table")
        try:
            with np.load(path, allow_pickle=False) as f:
                fmt = str(f["format"])
                if fmt != TABLE_FORMAT:
                    raise ContactTableError(
                        f"{path}: format {fmt!r} is not {TABLE_FORMAT}: rebuild the table")
                kw = {n: np.array(f[n]) for n in ("x_grid", "y_grid") + FIELDS + BOOL_FIELDS + LEVEL_FIELDS}
                meta = json.loads(str(f["meta"]))
        except ContactTableError:
            raise
        except Exception as exc:  # zip/npy errors of a damaged or foreign file
            raise ContactTableError(f"{path}: not a readable contact table ({exc}): delete it and rebuild") from exc
        return cls(meta=meta, **kw)


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON-serialisable: {type(o)}")


def _nearest_index(mask: np.ndarray) -> np.ndarray:
    """For a 2-D boolean mask (rows, n): per row and position j the index an absent cell
    copies from, the nearest True position (ties: the lower one); j itself where True.
    Rows without any True get −1."""
    rows, n = mask.shape
    j = np.broadcast_to(np.arange(n), mask.shape)
    prev = np.maximum.accumulate(np.where(mask, j, -1), axis=1)  # last True <= j
    nxt = np.minimum.accumulate(np.where(mask, j, n)[:, ::-1], axis=1)[:, ::-1]  # first True >= j
    first = np.where(mask.any(axis=1), np.argmax(mask, axis=1), -1)[:, None]
    last = np.where(mask.any(axis=1), n - 1 - np.argmax(mask[:, ::-1], axis=1), -1)[:, None]
    left = np.where(prev >= 0, prev, first)
    right = np.where(nxt < n, nxt, last)
    pick = np.where(np.abs(left - j) <= np.abs(right - j), left, right)
    return np.where(mask.any(axis=1)[:, None], pick, -1)


def _fill_absent_all(arrs: dict, present: np.ndarray, names) -> None:
    """In place: copy into absent cells of each slot the nearest present cell's value
    (along y first, then along x), so interpolation next to a boundary stays finite; for
    several fields of the same slots at once: the source cell of every absent cell
    depends on `present` only, so it is found once (the nearest present cell along y in
    the row, ties to the lower y; rows with nothing take the nearest row that has
    something, ties to the lower x). Slots never present are zero."""
    nx, ny, P = present.shape
    for p in range(P):
        m = present[:, :, p]
        if not m.any():
            for n in names:
                arrs[n][:, :, p] = 0.0
            continue
        jy = _nearest_index(m)  # (nx, ny)
        rows_with = m.any(axis=1)
        ix = _nearest_index(rows_with[None, :])[0]  # (nx,)
        src_i = np.broadcast_to(ix[:, None], (nx, ny))
        src_j = jy[ix]  # the chosen row's own y fill
        for n in names:
            a = arrs[n][:, :, p]
            a[:] = a[src_i, src_j]


def _check_grid(name, g):
    g = np.asarray(g, dtype=float).reshape(-1)
    if g.size < 1 or not np.all(np.isfinite(g)) or np.any(np.diff(g) <= 0):
        raise ValueError(f"{name} must be a non-empty, strictly increasing finite grid (mm)")
    return g


def build_contact_table(crossing, wheel, x_grid_mm, y_grid_mm, r0=460.0, max_patches=2,
                        progress=None, normal="strip", e_modulus=210000.0, poisson=0.3,
                        **search_kw) -> ContactTable:
    """Contact table of `wheel` on `crossing` (see the module docstring for conventions).

    crossing : ParametricCrossing or SlicedCrossing (crossgauge.geometry.load_crossing),
        or anything `search.rail_surface` accepts.
    wheel : wheel Profile (kind "wheel"), a wheel name ("S1002", "HIT-standin") or a
        prepared `search.Wheel`.
    x_grid_mm : (nx,) axle positions (mm), increasing.  y_grid_mm : (ny,) lateral wheelset
        displacements (mm), increasing.
    r0 : nominal rolling radius (mm) at the taping line.
    max_patches : P, number of patch slots (2: wing rail and nose).
    progress : optional callable(i_done, nx) called after every x row.
    normal : "strip" (normal.strip_normal over the patch's gap, default) or "hertz" (the
        Hertz limit from the first-touch curvatures): fills the LEVEL_FIELDS.
    e_modulus (MPa), poisson : elastic constants of both bodies (steel by default).
    search_kw : passed to `search.ContactSearch` (ds, dxi, xi_max, smooth_mm, merge_mm).
    Returns a ContactTable with arrays (nx, ny, P).
    """
    from .search import ContactSearch, rail_surface

    if normal not in NORMAL_METHODS:
        raise ContactTableError(f"normal method {normal!r}: use one of {', '.join(NORMAL_METHODS)}")
    t0 = time.perf_counter()
    xg = _check_grid("x_grid_mm", x_grid_mm)
    yg = _check_grid("y_grid_mm", y_grid_mm)
    surf = rail_surface(crossing)
    cs = ContactSearch(surf, wheel, r0=r0, y_w_range=(yg[0], yg[-1]),
                       x_range=(xg[0], xg[-1]), **search_kw)
    nx, ny, P = len(xg), len(yg), int(max_patches)
    n_dropped = 0
    # whole rows of cells at once (ContactSearch.search_cells); chunks of x rows keep the
    # patch arrays small and let `progress` report
    arrs = {n: np.zeros((nx, ny, P)) for n in FIELDS}
    valid = np.zeros((nx, ny, P), dtype=bool)
    present = np.zeros((nx, ny, P), dtype=bool)
    from .normal import LEVELS_MM

    levels = {n: np.zeros((nx, ny, P, len(LEVELS_MM))) for n in LEVEL_FIELDS}
    e_star = e_modulus / (2.0 * (1.0 - poisson**2))
    chunk = max(1, min(nx, 32))
    for i0 in range(0, nx, chunk):
        i1 = min(nx, i0 + chunk)
        pts, U, on = cs.search_cells(xg[i0:i1], yg, profiles=True)
        slot, dropped = surf.assign_slots_arrays(pts, P)
        n_dropped += dropped
        sel = slot >= 0
        I, J, K = pts["ix"][sel] + i0, pts["iy"][sel], slot[sel]
        present[I, J, K] = True
        valid[I, J, K] = pts["flags"][sel] == 0
        for n in FIELDS:
            arrs[n][I, J, K] = pts[n][sel]
        sub = {k: v[sel] for k, v in pts.items()}
        res = (_strip_levels(cs, sub, U, on, yg, e_star) if normal == "strip"
               else _hertz_levels(sub, e_modulus, poisson))
        for n in LEVEL_FIELDS:
            levels[n][I, J, K] = res[n]
        if progress is not None:
            progress(i1, nx)
    wname = cs.wheel.name
    meta = {
        "crossing": getattr(surf, "name", ""),
        "crossing_hash": surf.hash,
        "wheel": wname,
        "r0": float(r0),
        "patch_names": list(surf.patch_names(max_patches)),
        "y_taping_centred": cs.y_taping,
        "search": cs.params(),
        "y_frame_offset_mm": float(getattr(surf, "y_offset", 0.0)),
        "n_dropped": int(n_dropped),
    }
    meta["normal"] = {"method": normal, "e_modulus_mpa": float(e_modulus), "poisson": float(poisson),
                      "levels_mm": [float(v) for v in LEVELS_MM]}
    meta["key"] = table_cache_key(surf.hash, wname, xg, yg, r0, max_patches,
                                  json.dumps([cs.params(), meta["normal"], cs.wheel.digest], sort_keys=True))
    _fill_absent_all(arrs, present, [n for n in FIELDS if n != "z_touch"])
    for n in LEVEL_FIELDS:  # per level, as the other fields
        for li in range(len(LEVELS_MM)):
            a = np.ascontiguousarray(levels[n][..., li])
            _fill_absent_all({n: a}, present, [n])
            levels[n][..., li] = a
    arrs["z_touch"][~present] = Z_ABSENT
    table = ContactTable(x_grid=xg, y_grid=yg, valid=valid, present=present, meta=meta, **arrs, **levels)
    table.meta["build_s"] = round(time.perf_counter() - t0, 3)
    return table


def _hertz_levels(pts, e_modulus, poisson) -> dict:
    """LEVEL_FIELDS (n, L) of patches `pts` by Hertz from curv_A, curv_B (elliptic: k2 = k3 = 1)."""
    from .hertz import hertz
    from .normal import LEVELS_MM

    A = np.maximum(pts["curv_A"], 1e-7)[:, None]
    B = np.clip(np.maximum(pts["curv_B"], 1e-7)[:, None], A * 1e-4, A * 1e4)
    hp1 = hertz(A.ravel(), B.ravel(), 1.0, e_modulus=e_modulus, poisson=poisson)
    c_h = np.asarray(hp1.c_h, float).reshape(-1, 1)  # N/mm^1.5
    N = c_h * LEVELS_MM[None, :] ** 1.5
    cr = N ** (1.0 / 3.0)
    return {"level_n": N, "level_a": np.asarray(hp1.a, float).reshape(-1, 1) * cr,
            "level_b": np.asarray(hp1.b, float).reshape(-1, 1) * cr,
            "level_k2": np.ones_like(N), "level_k3": np.ones_like(N)}


def _wheel_columns(cs, y_ws):
    """(R, cos γ) of the wheel over every frame column for every y_w: (m, ny) each
    (radius r0 + F and the wheel's own slope angle at that column; ends clamped)."""
    from .search import SLOPE_HALF_MM

    key = (y_ws.tobytes(), len(cs.y))
    if getattr(cs, "_wheel_cols", (None,))[0] != key:
        w = cs.wheel
        S = np.clip(cs.y[None, :] - cs.y_taping - y_ws[:, None], w.s_min, w.s_max)
        Fv, F1, _ = w.derivatives_many(S.ravel(), SLOPE_HALF_MM)
        cs._wheel_cols = (key, (cs.r0 + Fv).reshape(S.shape), np.cos(np.arctan(-F1)).reshape(S.shape))
    return cs._wheel_cols[1], cs._wheel_cols[2]


def _strip_levels(cs, pts, U, on, y_ws, e_star) -> dict:
    """LEVEL_FIELDS (n, L) of patches `pts` (flat arrays of search_cells, one row per
    kept patch) by the strip method over the touch heights U of their cells (the gaps of
    `_patch_gaps`)."""
    from .normal import LEVELS_MM, strip_normal

    if len(pts["j"]) == 0:
        return {k: np.zeros((0, len(LEVELS_MM))) for k in LEVEL_FIELDS}
    f, Aj, dy, jc = _patch_gaps(cs, pts, U, on, y_ws)
    res = strip_normal(f, Aj, dy, jc, pts["curv_A"], pts["curv_B"], LEVELS_MM, e_star)
    return {"level_n": res["N"], "level_a": res["a"], "level_b": res["b"],
            "level_k2": res["k2"], "level_k3": res["k3"]}


def _patch_gaps(cs, pts, U, on, y_ws):
    """The normal problem's input of patches `pts` (n >= 1): the lateral gap f (n, m)
    normal to each patch's contact plane (mm, 0 at its first-touch column, +inf off the
    patch), the rolling-direction gap coefficient A (n, m) per column (1/mm), the column
    width dy (n,) in the contact plane (mm) and the first-touch column jc (n,).

    The lateral columns of a patch: within ±PATCH_HALF_WINDOW_MM of its first-touch column,
    on the wheel, connected to it without a drop of more than BODY_DROP_MM (same rail
    body), and on its side of the lowest column between it and another kept patch of the
    same cell (two slots never share a column). Gaps and widths are taken normal to and in
    the plane of the patch's contact angle γ; the rolling-direction coefficient per column
    A_j = ½(cos γ_j / R_j + κ_rx) with the wheel's own slope γ_j and radius R_j there."""
    m = len(y_ws)
    n = len(pts["j"])
    ds = cs.ds
    W = int(round(PATCH_HALF_WINDOW_MM / ds))
    off = np.arange(-W, W + 1)
    row = pts["ix"].astype(np.int64) * m + pts["iy"]
    jp = pts["j"].astype(np.int64)
    cols = jp[:, None] + off[None, :]
    inside = (cols >= 0) & (cols < U.shape[1])
    colc = np.clip(cols, 0, U.shape[1] - 1)
    u = U[row[:, None], colc]
    ok = inside & on[pts["iy"][:, None], colc] & (u > -500.0)
    u = np.where(ok, u, -np.inf)
    # connected to the first-touch column without a deep drop, outwards from it
    uc = u[:, W]
    right = np.minimum.accumulate(u[:, W:], axis=1)
    left = np.minimum.accumulate(u[:, W::-1], axis=1)[:, ::-1]
    low = np.concatenate([left[:, :-1], right], axis=1)
    conn = ok & (low >= uc[:, None] - BODY_DROP_MM)
    # another kept patch of the same cell: cut at the lowest column between the two
    order = np.lexsort((jp, row))
    same = row[order][1:] == row[order][:-1]
    for a_, b_ in ((order[:-1][same], order[1:][same]), (order[1:][same], order[:-1][same])):
        d = jp[b_] - jp[a_]  # partner's offset (window columns)
        between = (np.sign(off)[None, :] == np.sign(d)[:, None]) & (np.abs(off)[None, :] <= np.abs(d)[:, None])
        ub = np.where(between & ok[a_], u[a_], np.inf)
        valley = off[np.argmin(ub, axis=1)]
        beyond = np.sign(d)[:, None] * (off[None, :] - valley[:, None]) >= 0
        conn[a_] &= ~beyond
    u = np.where(conn, u, -np.inf)
    jc = np.argmax(u, axis=1)
    umax = u[np.arange(n), jc]
    gam = pts["gamma"]
    cg = np.cos(gam)
    f = np.where(conn, (umax[:, None] - u) * cg[:, None], np.inf)
    # rolling-direction gap coefficient per column from the wheel at that column
    Rcol, cgcol = _wheel_columns(cs, np.asarray(y_ws, dtype=float))
    Rj = Rcol[pts["iy"][:, None], colc]
    cgj = cgcol[pts["iy"][:, None], colc]
    Aj = 0.5 * (cgj / Rj + pts["k_rail_x"][:, None])
    Aj = np.maximum(Aj, 0.1 * np.maximum(pts["curv_A"], 1e-7)[:, None])
    return f, Aj, ds / cg, jc


def patch_gaps(crossing, wheel, x_mm: float, y_mm: float, r0=460.0, max_patches=2, **search_kw) -> list[dict]:
    """The gap of every patch slot of one cell (axle x, wheelset y_w, mm), as a contact
    table's strip method sees it: per slot a dict with "name", "y_rail" (mm), the
    first-touch curvatures "curv_A", "curv_B" (1/mm) and "f", "A", "dy", "jc"
    (`_patch_gaps`): the input of normal.strip_normal and normal.bem_patch for one contact
    (quasistatic's "strip" and "bem")."""
    from .search import ContactSearch, rail_surface

    surf = rail_surface(crossing)
    x, y = float(x_mm), float(y_mm)
    cs = ContactSearch(surf, wheel, r0=r0, y_w_range=(y, y), x_range=(x, x), **search_kw)
    pts, U, on = cs.search_cells(np.array([x]), np.array([y]), profiles=True)
    slot, _ = surf.assign_slots_arrays(pts, max_patches)
    sel = np.flatnonzero(slot >= 0)
    if len(sel) == 0:
        return []
    sub = {k: v[sel] for k, v in pts.items()}
    f, A, dy, jc = _patch_gaps(cs, sub, U, on, np.array([y]))
    names = surf.patch_names(max_patches)
    return [{"name": names[int(slot[i])], "y_rail": float(sub["y_rail"][k]), "curv_A": float(sub["curv_A"][k]),
             "curv_B": float(sub["curv_B"][k]), "f": f[k], "A": A[k], "dy": float(dy[k]), "jc": int(jc[k])}
            for k, i in enumerate(sel)]


def plain_rail_key(rail_name="54E1", inclination=1 / 40) -> str:
    """Cache-key stem of a plain rail: its outline as the search samples it (so a change
    of the rail's frame or head, not only of its name, gets new tables)."""
    from .surfaces import PlainRailSurface

    return f"plain-{rail_name}-{inclination:.6g}-{PlainRailSurface(rail_name, inclination=inclination).hash}"


def plain_rail_table(rail_name="54E1", wheel="S1002", y_grid=None, inclination=1 / 40,
                     r0=460.0, max_patches=1, **search_kw) -> ContactTable:
    """Contact table of a wheel on a plain rail (uniform along x), e.g. the opposite wheel
    on its stock rail. The x grid is the single point x = 0 (query clamps any x to it).

    rail_name : "54E1", "60E1", a rail Profile or a rail profile file.
    y_grid : (ny,) lateral wheelset displacements (mm); default −10..10 every 0.5 mm.
    inclination : rail cant (dimensionless, e.g. 1/40; 0 for an upright rail).
    max_patches : 1 (the highest contact) or 2 (crown side, gauge corner side).
    """
    from .search import PlainRailSurface

    surf = PlainRailSurface(rail_name, inclination=inclination)
    if y_grid is None:
        y_grid = np.arange(-10.0, 10.0 + 1e-9, 0.5)
    return build_contact_table(surf, wheel, np.array([0.0]), y_grid, r0=r0,
                               max_patches=max_patches, **search_kw)
