"""Reading and writing scans: point clouds and profile sets.

Point clouds: PLY (ascii or binary, float or double, with or without normals, colours
and intensity) and PCD are read with numpy (Open3D, imported lazily, for the layouts
numpy does not size: list properties, compressed PCD); XYZ, PTS (``x y z intensity r g
b``) and CSV (``x,y,z`` header or none, comma or whitespace separated, an ``intensity``
column kept, other extra columns ignored) with numpy; E57 (ASTM E2807, always metres)
with pye57, every scan of the file in the file's common frame; LAS and LAZ with laspy
(the lazrs backend for LAZ). Coordinates stay float64 from the file to the recentring
step; `Cloud.step` is the file's coordinate resolution at its largest coordinate (float32
far from the origin is too coarse to measure wear: compare refuses it).

Profile sets: a folder with ``stations.csv`` (header ``file,x_mm``, optionally a ``frame``
column: ``gauge`` (default) or ``design``, see ProfileSet) and one profile file
per line of it (CSV ``y_mm,z_mm`` or MiniProf ``.ban``, read by
`crossgauge.profiles.read_profile`); each profile is a cross-section measured at x_mm
from TP in the profile gauge's own (y, z) frame.

Writers (`write_points`, `write_ply`) are deterministic: same arrays, same bytes.
"""

from __future__ import annotations

import csv
import io as _io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import CrossgaugeError

SCAN_SUFFIXES = (".ply", ".pcd", ".xyz", ".pts", ".csv")  # read and written
READ_SUFFIXES = SCAN_SUFFIXES + (".e57", ".las", ".laz")  # read only
INTENSITY_NAMES = ("intensity", "scalar_intensity", "Intensity", "scalar_Intensity")


class ScanFormatError(CrossgaugeError):
    """A scan file is missing, empty, corrupt or of an unknown type."""


def _loadtxt(src, **kw) -> np.ndarray:
    """np.loadtxt without its warning for a file of no rows: an empty scan is refused
    afterwards in one line, and the warning would come before it."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return np.loadtxt(src, **kw)


@dataclass(frozen=True)
class Cloud:
    """A point cloud as read. points : (n, 3) float64 in the file's units; intensity :
    (n,) float64 or None; stored : how the file stores coordinates ("float32",
    "float64", "text (6 decimals)", "int32 x 1e-05"); step : the coordinate resolution
    (file units) at the largest coordinate (0 when finer than float64's)."""

    points: np.ndarray
    source: str
    has_normals: bool = False
    has_colours: bool = False
    intensity: np.ndarray | None = None
    stored: str = "float64"
    step: float = 0.0
    units_hint: str | None = None  # units fixed by the format (E57: metres)


@dataclass(frozen=True)
class ProfileSet:
    """Profiles at stations: x_mm (k,) float; profiles : k arrays (n_i, 2) (y, z) mm."""

    x_mm: np.ndarray
    profiles: tuple
    names: tuple
    source: str
    # per profile: "gauge" (the profile gauge's own frame: compare aligns it to the design)
    # or "design" (already in the design frame at its station, e.g. measured from a seated
    # template's edge by read-photos: compare takes it as it is)
    frames: tuple = ()


def _read_text_points(path: Path, suf: str):
    """(points (n, 3), intensity (n,) or None, decimals) of an XYZ, PTS or CSV file.

    Lines of fewer than three numbers (a CSV header, the point counts of PTS) are
    skipped; intensity is a CSV column named like INTENSITY_NAMES, PTS's 4th column, or
    the 4th of an XYZ of exactly 4 columns."""
    text = path.read_text(encoding="utf-8", errors="replace")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise ScanFormatError(f"{path}: empty {suf[1:].upper()} scan: write one 'x y z' row per point")
    first = lines[0].replace(",", " ").split()
    icol = None
    if suf == ".csv":
        try:
            [float(v) for v in first[:3]]
        except ValueError:  # a header row
            names = [t.strip().strip('"') for t in lines[0].split(",")]
            icol = next((k for k, nm in enumerate(names) if nm in INTENSITY_NAMES), None)
            lines = lines[1:]
    rows = [ln for ln in lines if len(ln.replace(",", " ").split()) >= 3]
    if not rows:
        raise ScanFormatError(f"{path}: no rows of at least 3 numbers x y z: check the file")
    sep = "," if "," in rows[0] else None
    ncol = len(rows[0].split(sep))
    if suf == ".pts" and ncol >= 4 or suf == ".xyz" and ncol == 4:
        icol = 3
    cols = (0, 1, 2) + ((icol,) if icol is not None else ())
    try:
        arr = _loadtxt(_io.StringIO("\n".join(rows)), delimiter=sep, ndmin=2, usecols=cols)
    except (ValueError, IndexError):
        raise ScanFormatError(
            f"{path}: rows must hold at least 3 numbers x,y,z: check the file"
        ) from None
    # the coarsest fixed-point text of the first rows sets the resolution (None: all in
    # exponent notation, read as float64)
    dec = [len(t.split(".")[1]) if "." in t else 0
           for ln in rows[:50] for t in ln.split(sep)[:3] if "e" not in t.lower()]
    decimals = min(dec) if dec else None
    return arr[:, :3].astype(np.float64), (arr[:, 3] if icol is not None else None), decimals


def _ulp(points: np.ndarray, dtype) -> float:
    """Spacing of `dtype` numbers at the cloud's largest |coordinate| (file units)."""
    big = float(np.max(np.abs(points))) if len(points) else 0.0
    return float(np.spacing(np.asarray(big, dtype=dtype)))


def read_scan(path) -> Cloud:
    """Read a point-cloud scan; raises ScanFormatError naming the problem and the fix."""
    p = Path(path)
    suf = p.suffix.lower()
    if suf not in READ_SUFFIXES:
        raise ScanFormatError(
            f"{p.name}: unknown scan type {p.suffix!r}: use one of {' '.join(READ_SUFFIXES)}"
            " or a profile-set folder with stations.csv"
        )
    if not p.is_file():
        raise ScanFormatError(f"scan file {p} not found: check the path")
    if p.stat().st_size == 0:
        raise ScanFormatError(f"{p}: the file is empty: export the scan again")
    if suf == ".e57":
        return _read_e57(p)
    if suf in (".las", ".laz"):
        return _read_las(p)
    normals = colours = False
    inten, stored, step = None, "float64", None
    if suf == ".ply":
        with open(p, "rb") as fh:
            if fh.read(3) != b"ply":  # every PLY file's first line (Turk's format)
                raise ScanFormatError(f"{p}: not a PLY file (it does not start with 'ply'): export "
                                      "the scan again as PLY, or name the file after its format")
    declared = _declared_points(p, suf)
    table = _read_ply(p) if suf == ".ply" else _read_pcd(p) if suf == ".pcd" else None
    if suf in (".csv", ".xyz", ".pts"):
        pts, inten, decimals = _read_text_points(p, suf)
        stored = f"text ({decimals} decimals)" if decimals is not None else "text"
        step = 10.0 ** -decimals if decimals is not None else None
    elif table is not None:
        pts, normals, colours, inten, coord_dtype = table
        stored = np.dtype(coord_dtype).name
    else:
        import open3d as o3d

        # Open3D prints a warning and returns an empty cloud on a corrupt file.
        with _quiet(o3d):
            pc = o3d.io.read_point_cloud(str(p), format="auto", remove_nan_points=False,
                                         remove_infinite_points=False)
        pts = np.asarray(pc.points, dtype=np.float64)
        normals, colours = pc.has_normals(), pc.has_colors()
    if pts.ndim != 2 or len(pts) == 0:
        raise ScanFormatError(f"{p}: no points could be read (empty or corrupt file): "
                              "export the scan again as PLY, PCD, XYZ, PTS or CSV")
    if declared is not None and declared != len(pts):
        raise ScanFormatError(f"{p}: the header declares {declared} points but {len(pts)} "
                              "could be read (truncated or corrupt file): export the scan again")
    _check_finite(p, pts)
    if step is None:
        step = _ulp(pts, np.float32 if stored == "float32" else np.float64)
    return Cloud(points=pts, source=str(p), has_normals=normals, has_colours=colours,
                 intensity=None if inten is None else np.asarray(inten, dtype=np.float64),
                 stored=stored, step=max(step, _ulp(pts, np.float64)))


def _check_finite(p: Path, pts: np.ndarray) -> None:
    if not np.all(np.isfinite(pts)):
        bad = int((~np.isfinite(pts)).any(axis=1).sum())
        raise ScanFormatError(f"{p}: {bad} points have non-finite coordinates: "
                              "remove them or export without invalid points")


def _read_e57(p: Path) -> Cloud:
    """Every scan of an E57 file, in the file's common frame (each scan's pose applied
    in float64 by pye57), with intensity where every scan has it. E57 is in metres."""
    try:
        import pye57
    except ImportError:  # pragma: no cover - a dependency
        raise ScanFormatError("reading E57 needs pye57: pip install pye57") from None
    try:
        e = pye57.E57(str(p))
        parts, intens, kinds = [], [], []
        for i in range(e.scan_count):
            d = e.read_scan(i, intensity=True, ignore_missing_fields=True, transform=True)
            parts.append(np.column_stack([d["cartesianX"], d["cartesianY"], d["cartesianZ"]]))
            intens.append(d.get("intensity"))
            kinds.append(_e57_storage(pye57.libe57, e.get_header(i)))
    except Exception as err:  # noqa: BLE001 - libE57 raises its own classes
        raise ScanFormatError(f"{p}: not a readable E57 file ({str(err).splitlines()[0][:120]}): "
                              "export the scan again") from None
    if not parts or sum(len(q) for q in parts) == 0:
        raise ScanFormatError(f"{p}: the E57 file holds no points: export the scan again")
    pts = np.vstack(parts).astype(np.float64)
    _check_finite(p, pts)
    inten = (np.concatenate(intens).astype(np.float64)
             if all(v is not None for v in intens) else None)
    # the coarsest scan decides: (name, float dtype or None, integer scale)
    steps = [(_ulp(pts, dt) if dt is not None else scale, name) for name, dt, scale in kinds]
    step, stored = max(steps)
    return Cloud(points=pts, source=str(p), intensity=inten, units_hint="m", stored=stored,
                 step=max(step, _ulp(pts, np.float64)))


def _e57_storage(lib, header):
    """How an E57 scan stores cartesianX: ("float32", float32, 0), ("float64", float64,
    0) or ("int x SCALE", None, SCALE). pye57 itself writes single precision."""
    node = lib.StructureNode(header.points.prototype()).get("cartesianX")
    if node.type() == lib.NodeType.E57_SCALED_INTEGER:
        scale = float(lib.ScaledIntegerNode(node).scale())
        return f"int x {scale:g}", None, scale
    if node.type() == lib.NodeType.E57_FLOAT:
        single = lib.FloatNode(node).precision() == lib.FloatPrecision.E57_SINGLE
        return ("float32", np.float32, 0.0) if single else ("float64", np.float64, 0.0)
    return "integer", None, 1.0


def _read_las(p: Path) -> Cloud:
    """A LAS or LAZ file (laspy; LAZ through its lazrs backend): coordinates are
    integers times the header's scale plus its offset, applied in float64."""
    try:
        import laspy
    except ImportError:  # pragma: no cover - a dependency
        raise ScanFormatError("reading LAS/LAZ needs laspy and lazrs: pip install laspy lazrs") from None
    try:
        las = laspy.read(str(p))
    except Exception as err:  # noqa: BLE001 - laspy and lazrs raise their own classes
        raise ScanFormatError(f"{p}: not a readable LAS/LAZ file ({str(err).splitlines()[0][:120]}): "
                              "export the scan again") from None
    pts = np.column_stack([np.asarray(las.x, dtype=np.float64), np.asarray(las.y, dtype=np.float64),
                           np.asarray(las.z, dtype=np.float64)])
    if len(pts) == 0:
        raise ScanFormatError(f"{p}: the LAS file holds no points: export the scan again")
    _check_finite(p, pts)
    scale = float(np.max(las.header.scales))
    inten = None
    if "intensity" in las.point_format.dimension_names:
        inten = np.asarray(las.intensity, dtype=np.float64)
    return Cloud(points=pts, source=str(p), intensity=inten, stored=f"int32 x {scale:g}",
                 step=max(scale, _ulp(pts, np.float64)))


def _header(path: Path, end: bytes) -> list[str] | None:
    """Header lines of a PLY or PCD file up to the line starting with `end`, or None."""
    with open(path, "rb") as f:
        head = f.read(65536)
    lines = []
    for raw in head.split(b"\n"):
        ln = raw.decode("ascii", errors="replace").strip()
        lines.append(ln)
        if ln.startswith(end.decode()):
            return lines
    return None


def _declared_points(path: Path, suf: str) -> int | None:
    """Point count a PLY (`element vertex N`) or PCD (`POINTS N`) header declares."""
    if suf not in (".ply", ".pcd"):
        return None
    lines = _header(path, b"end_header" if suf == ".ply" else b"DATA")
    if lines is None:
        return None
    if suf == ".ply":
        _check_ply_size(path, lines)
    key = "element vertex " if suf == ".ply" else "POINTS "
    for ln in lines:
        if ln.startswith(key):
            try:
                return int(ln.split()[-1])
            except ValueError:
                return None
    return None


_PLY_SIZES = {"char": 1, "uchar": 1, "int8": 1, "uint8": 1, "short": 2, "ushort": 2,
              "int16": 2, "uint16": 2, "int": 4, "uint": 4, "int32": 4, "uint32": 4,
              "float": 4, "float32": 4, "double": 8, "float64": 8}


def _check_ply_size(path: Path, lines: list[str]) -> None:
    """A binary PLY must hold at least its vertex records (Open3D fills a cut-short file
    with zeros and reads on)."""
    if not any(ln.startswith("format binary") for ln in lines):
        return
    n, rec, in_vertex = None, 0, False
    for ln in lines:
        t = ln.split()
        if t[:1] == ["element"]:
            in_vertex = len(t) >= 3 and t[1] == "vertex"
            if in_vertex:
                n = int(t[2]) if t[2].isdigit() else None
        elif t[:1] == ["property"] and in_vertex:
            if len(t) < 3 or t[1] == "list" or t[1] not in _PLY_SIZES:
                return  # a layout we do not size: leave it to Open3D
            rec += _PLY_SIZES[t[1]]
    if n is None:
        return
    head = len("\n".join(lines)) + 1
    if path.stat().st_size < head + n * rec:
        raise ScanFormatError(f"{path}: the header declares {n} points but the data is "
                              "shorter (truncated file): export the scan again")


_PCD_TYPES = {("F", "4"): "<f4", ("F", "8"): "<f8", ("I", "1"): "i1", ("I", "2"): "<i2",
              ("I", "4"): "<i4", ("U", "1"): "u1", ("U", "2"): "<u2", ("U", "4"): "<u4"}


def _read_pcd(path: Path):
    """(points (n, 3) float64, has normals) of an ascii or binary PCD, read with numpy
    (Open3D 0.20 reads double-precision binary PCD as zeros); None for other layouts
    (binary_compressed), which Open3D reads."""
    lines = _header(path, b"DATA")
    if lines is None:
        return None
    h = {ln.split()[0].upper(): ln.split()[1:] for ln in lines if ln and not ln.startswith("#")}
    try:
        fields, sizes, types = h["FIELDS"], h["SIZE"], h["TYPE"]
        counts = h.get("COUNT", ["1"] * len(fields))
        n, mode = int(h["POINTS"][0]), h["DATA"][0].lower()
        dt = np.dtype([(f if c == "1" else f"{f}_{k}", _PCD_TYPES[(t, sz)])
                       for f, sz, t, c in zip(fields, sizes, types, counts)
                       for k in range(int(c))])
    except (KeyError, IndexError, ValueError):
        raise ScanFormatError(f"{path}: PCD header is incomplete or has unknown types: "
                              "export the scan again") from None
    if not {"x", "y", "z"} <= set(dt.names) or mode not in ("ascii", "binary"):
        return None
    raw = path.read_bytes()
    start = raw.index(b"\n", raw.index(b"DATA")) + 1
    inten_name = next((f for f in INTENSITY_NAMES if f in dt.names), None)
    inten = None
    if mode == "binary":
        body = raw[start:start + n * dt.itemsize]
        if len(body) < n * dt.itemsize:
            raise ScanFormatError(f"{path}: the header declares {n} points but the data is "
                                  "shorter (truncated file): export the scan again")
        rec = np.frombuffer(body, dtype=dt, count=n)
        cols = [rec[c].astype(np.float64) for c in ("x", "y", "z")]
        if inten_name:
            inten = rec[inten_name].astype(np.float64)
    else:
        try:
            a = _loadtxt(_io.StringIO(raw[start:].decode("ascii", errors="replace")), ndmin=2)
        except ValueError:
            raise ScanFormatError(f"{path}: PCD rows are not numbers: export the scan again") from None
        idx = {name: i for i, name in enumerate(dt.names)}
        cols = [a[:, idx[c]] for c in ("x", "y", "z")] if a.shape[1] == len(dt.names) else None
        if cols is None:
            raise ScanFormatError(f"{path}: PCD rows have {a.shape[1]} values, the header "
                                  f"{len(dt.names)}: export the scan again")
        if inten_name:
            inten = a[:, idx[inten_name]]
    return (np.column_stack(cols), "normal_x" in dt.names, "rgb" in dt.names, inten,
            dt["x"].base)


_PLY_TYPES = {"char": "i1", "uchar": "u1", "int8": "i1", "uint8": "u1", "short": "i2",
              "ushort": "u2", "int16": "i2", "uint16": "u2", "int": "i4", "uint": "u4",
              "int32": "i4", "uint32": "u4", "float": "f4", "float32": "f4", "double": "f8",
              "float64": "f8"}


def _read_ply(path: Path):
    """(points, has normals, has colours, intensity or None, coordinate dtype) of a PLY
    whose first element is `vertex` with scalar properties, read with numpy; None for
    other layouts (left to Open3D)."""
    lines = _header(path, b"end_header")
    if lines is None or not lines or lines[0] != "ply":
        return None
    fmt = next((ln.split()[1] for ln in lines if ln.startswith("format ")), None)
    props, n, first = [], None, None
    for ln in lines:
        t = ln.split()
        if t[:1] == ["element"]:
            if first is None:
                first = t[1] if len(t) > 1 else ""
                n = int(t[2]) if len(t) > 2 and t[2].isdigit() else None
            elif first == "vertex":
                break
        elif t[:1] == ["property"] and first == "vertex":
            if len(t) != 3 or t[1] not in _PLY_TYPES:
                return None  # list properties: Open3D
            props.append((t[2], t[1]))
    names = [nm for nm, _ in props]
    if first != "vertex" or n is None or not {"x", "y", "z"} <= set(names) or len(set(names)) < len(names):
        return None
    order = {"binary_little_endian": "<", "binary_big_endian": ">", "ascii": "="}.get(fmt)
    if order is None:
        return None
    raw = path.read_bytes()
    start = raw.index(b"end_header") + len(b"end_header")
    start = raw.index(b"\n", start) + 1
    if fmt == "ascii":
        try:
            a = _loadtxt(_io.StringIO(raw[start:].decode("ascii", errors="replace")), ndmin=2,
                           max_rows=n, usecols=range(len(props)))
        except ValueError:
            raise ScanFormatError(f"{path}: PLY rows are not numbers: export the scan again") from None
        rec = {nm: a[:, k] for k, nm in enumerate(names)} if len(a) else {nm: np.zeros(0) for nm in names}
    else:
        dt = np.dtype([(nm, order + _PLY_TYPES[ty]) for nm, ty in props])
        rec = np.frombuffer(raw, dtype=dt, count=n, offset=start)
    pts = np.column_stack([np.asarray(rec[c], dtype=np.float64) for c in ("x", "y", "z")])
    inten_name = next((f for f in INTENSITY_NAMES if f in names), None)
    inten = np.asarray(rec[inten_name], dtype=np.float64) if inten_name else None
    coord = np.dtype(_PLY_TYPES[dict(props)["x"]])
    return pts, "nx" in names, "red" in names, inten, coord


class _quiet:
    def __init__(self, o3d):
        self.o3d = o3d

    def __enter__(self):
        self.o3d.utility.set_verbosity_level(self.o3d.utility.VerbosityLevel.Error)

    def __exit__(self, *exc):
        # Open3D has no getter for the level: restore its default
        self.o3d.utility.set_verbosity_level(self.o3d.utility.VerbosityLevel.Warning)


UNIT_SCALES = {"mm": 1.0, "m": 1000.0, "in": 25.4, "ft": 304.8}  # to mm, exact
UNIT_NAMES = {"mm": "millimetres", "m": "metres", "in": "inches", "ft": "feet"}


def unit_scale(units: str) -> float:
    """mm per unit of "mm", "m", "in" or "ft"; ScanFormatError otherwise."""
    if units not in UNIT_SCALES:
        raise ScanFormatError(f"units {units!r}: use one of {', '.join(UNIT_SCALES)} or auto")
    return UNIT_SCALES[units]


def column_median(points: np.ndarray) -> np.ndarray:
    """np.median(points, axis=0) of (n, k) points, column by column: numpy's axis-0
    reductions of a C-ordered (n, 3) array step k values at a time (a median of 5 M
    points 0.4 s, by columns 0.19 s; a minimum of (n, 2) 30 times slower)."""
    return np.array([np.median(points[:, k]) for k in range(points.shape[1])])


def plausible_units(points: np.ndarray, min_mm: float = 150.0, max_mm: float = 20_000.0) -> list:
    """Units under which the cloud's largest extent lies between min_mm (a part of a
    crossing: one template station's width) and max_mm (a crossing of 2-5 m with the
    track around it; a larger scene is given --units), nearest to a crossing's few
    metres first."""
    ext = max(float(np.ptp(points[:, k])) for k in range(points.shape[1]))  # column by column: see column_median
    ok = [u for u, k in UNIT_SCALES.items() if min_mm <= ext * k <= max_mm]
    return sorted(ok, key=lambda u: abs(np.log(ext * UNIT_SCALES[u] / 3000.0))), ext


def read_profile_set(path) -> ProfileSet:
    """Read a profile-set folder (or its stations.csv)."""
    from ..profiles import read_profile

    p = Path(path)
    index = p / "stations.csv" if p.is_dir() else p
    if not index.is_file():
        raise ScanFormatError(f"{p}: a profile set needs a stations.csv (header file,x_mm)")
    with open(index, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    if not rows or not {"file", "x_mm"} <= set(rows[0]):
        raise ScanFormatError(f"{index}: header must be 'file,x_mm' with one row per profile")
    xs, profs, names, frames = [], [], [], []
    for r in rows:
        frame = (r.get("frame") or "gauge").strip()
        if frame not in ("gauge", "design"):
            raise ScanFormatError(f"{index}: frame {frame!r}: give 'gauge' or 'design' (or no frame column)")
        frames.append(frame)
        try:
            x = float(r["x_mm"])
        except (TypeError, ValueError):
            raise ScanFormatError(f"{index}: x_mm {r['x_mm']!r} is not a number") from None
        prof = read_profile(index.parent / r["file"], kind="rail")
        xs.append(x)
        profs.append(np.column_stack([prof.y, prof.z]))
        names.append(r["file"])
    return ProfileSet(np.array(xs), tuple(profs), tuple(names), str(p), tuple(frames))


def is_profile_set(path) -> bool:
    p = Path(path)
    return (p.is_dir() and (p / "stations.csv").is_file()) or p.name == "stations.csv"


# --- writers ---
def write_ply(points: np.ndarray, *, normals=None, colours=None, scalars: dict | None = None,
              binary: bool = True, double: bool = True, units: str = "mm") -> bytes:
    """PLY bytes of points (n, 3); normals (n, 3); colours (n, 3) uint8; scalars: name ->
    (n,) float32 (CloudCompare shows `scalar_*` properties as scalar fields); units: the
    points' unit (UNIT_NAMES), named in the header's comment."""
    n = len(points)
    ft = "double" if double else "float"
    dt = "<f8" if double else "<f4"
    fields = [("x", dt), ("y", dt), ("z", dt)]
    if normals is not None:
        fields += [("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")]
    if colours is not None:
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    for name in scalars or {}:
        fields.append((name, "<f4"))
    rec = np.empty(n, dtype=fields)
    rec["x"], rec["y"], rec["z"] = points[:, 0], points[:, 1], points[:, 2]
    if normals is not None:
        rec["nx"], rec["ny"], rec["nz"] = normals[:, 0], normals[:, 1], normals[:, 2]
    if colours is not None:
        rec["red"], rec["green"], rec["blue"] = colours[:, 0], colours[:, 1], colours[:, 2]
    for name, v in (scalars or {}).items():
        rec[name] = v
    names = {"<f8": "double", "<f4": "float", "u1": "uchar"}
    head = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
            f"comment crossgauge scan, coordinates in {UNIT_NAMES[units]}", f"element vertex {n}"]
    head += [f"property {names[t] if t != dt else ft} {nm}" for nm, t in fields]
    head.append("end_header")
    hb = ("\n".join(head) + "\n").encode("ascii")
    if binary:
        return hb + rec.tobytes()
    fmt = []
    for nm, t in fields:
        fmt.append("%d" if t == "u1" else ("%.6f" if t == "<f8" else "%.6g"))
    buf = _io.StringIO()
    np.savetxt(buf, rec, fmt=" ".join(fmt))  # structured rows, one format per field
    return hb + buf.getvalue().encode("ascii")


def _write_pcd(points, normals, colours, binary: bool, double: bool, intensity=None) -> bytes:
    n = len(points)
    size, typ = ("8", "F") if double else ("4", "F")
    fields, sizes, types = ["x", "y", "z"], [size] * 3, [typ] * 3
    dt = [("x", "<f8" if double else "<f4"), ("y", "<f8" if double else "<f4"),
          ("z", "<f8" if double else "<f4")]
    if normals is not None:
        fields += ["normal_x", "normal_y", "normal_z"]
        sizes += ["4"] * 3
        types += ["F"] * 3
        dt += [("normal_x", "<f4"), ("normal_y", "<f4"), ("normal_z", "<f4")]
    if intensity is not None:
        fields.append("intensity")
        sizes.append("4")
        types.append("F")
        dt.append(("intensity", "<f4"))
    rec = np.empty(n, dtype=dt)
    rec["x"], rec["y"], rec["z"] = points[:, 0], points[:, 1], points[:, 2]
    if normals is not None:
        rec["normal_x"], rec["normal_y"], rec["normal_z"] = normals.T
    if intensity is not None:
        rec["intensity"] = intensity
    head = ("# .PCD v0.7 - crossgauge scan\nVERSION 0.7\n"
            f"FIELDS {' '.join(fields)}\nSIZE {' '.join(sizes)}\nTYPE {' '.join(types)}\n"
            f"COUNT {' '.join('1' for _ in fields)}\nWIDTH {n}\nHEIGHT 1\n"
            f"VIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA {'binary' if binary else 'ascii'}\n")
    if binary:
        return head.encode("ascii") + rec.tobytes()
    cols = [rec[f] for f in rec.dtype.names]
    buf = _io.StringIO()
    np.savetxt(buf, np.column_stack(cols), fmt="%.6f")
    return head.encode("ascii") + buf.getvalue().encode("ascii")


def write_points(suffix: str, points: np.ndarray, *, normals=None, colours=None,
                 binary: bool = True, double: bool = True, intensity=None, units: str = "mm") -> bytes:
    """Bytes of a scan file of type `suffix` (.ply .pcd .xyz .pts .csv); intensity (n,)
    float32 or None (a PLY/PCD property, or the 4th column of the text formats); units:
    the points' unit, named in a PLY's header (the other formats have no place for it)."""
    if suffix == ".ply":
        return write_ply(points, normals=normals, colours=colours, binary=binary, double=double,
                         scalars={"intensity": intensity} if intensity is not None else None, units=units)
    if suffix == ".pcd":
        return _write_pcd(points, normals, colours, binary, double, intensity)
    buf = _io.StringIO()
    if suffix == ".pts":
        buf.write(f"{len(points)}\n")
    if suffix == ".csv":
        buf.write("x,y,z,intensity\n" if intensity is not None else "x,y,z\n")
    cols = points if intensity is None else np.column_stack([points, intensity])
    np.savetxt(buf, cols, fmt="%.6f", delimiter="," if suffix == ".csv" else " ")
    return buf.getvalue().encode("ascii")
