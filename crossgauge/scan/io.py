"""Reading and writing scans: point clouds and profile sets.

Point clouds: PLY (ascii or binary, float or double, with or without normals and
colours), PCD, XYZ and PTS are read with Open3D (imported here, lazily); CSV (``x,y,z``
header or none, comma or whitespace separated, extra columns ignored) with numpy.
Coordinates stay float64 from the file to the recentring step.

Profile sets: a folder with ``stations.csv`` (header ``file,x_mm``) and one profile file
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

SCAN_SUFFIXES = (".ply", ".pcd", ".xyz", ".pts", ".csv")


class ScanFormatError(CrossgaugeError):
    """A scan file is missing, empty, corrupt or of an unknown type."""


@dataclass(frozen=True)
class Cloud:
    """A point cloud as read. points : (n, 3) float64 in the file's units."""

    points: np.ndarray
    source: str
    has_normals: bool = False
    has_colours: bool = False


@dataclass(frozen=True)
class ProfileSet:
    """Profiles at stations: x_mm (k,) float; profiles : k arrays (n_i, 2) (y, z) mm."""

    x_mm: np.ndarray
    profiles: tuple
    names: tuple
    source: str


def _read_csv_points(path: Path) -> np.ndarray:
    text = path.read_text(encoding="utf-8", errors="replace")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise ScanFormatError(f"{path}: empty CSV scan: write one 'x,y,z' row per point")
    first = lines[0].replace(",", " ").split()
    try:
        [float(v) for v in first[:3]]
        start = 0
    except ValueError:
        start = 1  # a header row
    sep = "," if "," in lines[start if start < len(lines) else 0] else None
    try:
        arr = np.loadtxt(_io.StringIO("\n".join(lines[start:])), delimiter=sep, ndmin=2,
                         usecols=(0, 1, 2))
    except (ValueError, IndexError):
        raise ScanFormatError(
            f"{path}: rows must hold at least 3 numbers x,y,z: check the file"
        ) from None
    return arr.astype(np.float64)


def read_scan(path) -> Cloud:
    """Read a point-cloud scan; raises ScanFormatError naming the problem and the fix."""
    p = Path(path)
    suf = p.suffix.lower()
    if suf not in SCAN_SUFFIXES:
        raise ScanFormatError(
            f"{p.name}: unknown scan type {p.suffix!r}: use one of {' '.join(SCAN_SUFFIXES)}"
            " or a profile-set folder with stations.csv"
        )
    if not p.is_file():
        raise ScanFormatError(f"scan file {p} not found: check the path")
    if p.stat().st_size == 0:
        raise ScanFormatError(f"{p}: the file is empty: export the scan again")
    normals = colours = False
    declared = _declared_points(p, suf)
    pcd = _read_pcd(p) if suf == ".pcd" else None
    if suf == ".csv":
        pts = _read_csv_points(p)
    elif pcd is not None:
        pts, normals = pcd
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
    if not np.all(np.isfinite(pts)):
        bad = int((~np.isfinite(pts)).any(axis=1).sum())
        raise ScanFormatError(f"{p}: {bad} points have non-finite coordinates: "
                              "remove them or export without invalid points")
    return Cloud(points=pts, source=str(p), has_normals=normals, has_colours=colours)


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
    if mode == "binary":
        body = raw[start:start + n * dt.itemsize]
        if len(body) < n * dt.itemsize:
            raise ScanFormatError(f"{path}: the header declares {n} points but the data is "
                                  "shorter (truncated file): export the scan again")
        rec = np.frombuffer(body, dtype=dt, count=n)
        cols = [rec[c].astype(np.float64) for c in ("x", "y", "z")]
    else:
        try:
            a = np.loadtxt(_io.StringIO(raw[start:].decode("ascii", errors="replace")), ndmin=2)
        except ValueError:
            raise ScanFormatError(f"{path}: PCD rows are not numbers: export the scan again") from None
        idx = {name: i for i, name in enumerate(dt.names)}
        cols = [a[:, idx[c]] for c in ("x", "y", "z")] if a.shape[1] == len(dt.names) else None
        if cols is None:
            raise ScanFormatError(f"{path}: PCD rows have {a.shape[1]} values, the header "
                                  f"{len(dt.names)}: export the scan again")
    return np.column_stack(cols), "normal_x" in dt.names


class _quiet:
    def __init__(self, o3d):
        self.o3d = o3d

    def __enter__(self):
        self.o3d.utility.set_verbosity_level(self.o3d.utility.VerbosityLevel.Error)

    def __exit__(self, *exc):
        # Open3D has no getter for the level: restore its default
        self.o3d.utility.set_verbosity_level(self.o3d.utility.VerbosityLevel.Warning)


def detect_units(points: np.ndarray, override: str | None = None) -> tuple[float, str]:
    """(scale to mm, reason). A crossing is metres long: a cloud whose largest extent is
    under 20 units is in metres. `override` "mm" or "m" wins."""
    if override is not None:
        if override not in ("mm", "m"):
            raise ScanFormatError(f"units {override!r}: use 'mm' or 'm'")
        return (1.0 if override == "mm" else 1000.0), f"given ({override})"
    ext = float(np.max(points.max(axis=0) - points.min(axis=0)))
    if ext < 20.0:
        return 1000.0, f"detected metres (largest extent {ext:.3f})"
    return 1.0, f"detected millimetres (largest extent {ext:.0f})"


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
    xs, profs, names = [], [], []
    for r in rows:
        try:
            x = float(r["x_mm"])
        except (TypeError, ValueError):
            raise ScanFormatError(f"{index}: x_mm {r['x_mm']!r} is not a number") from None
        prof = read_profile(index.parent / r["file"], kind="rail")
        xs.append(x)
        profs.append(np.column_stack([prof.y, prof.z]))
        names.append(r["file"])
    return ProfileSet(np.array(xs), tuple(profs), tuple(names), str(p))


def is_profile_set(path) -> bool:
    p = Path(path)
    return (p.is_dir() and (p / "stations.csv").is_file()) or p.name == "stations.csv"


# --- writers ---
def write_ply(points: np.ndarray, *, normals=None, colours=None, scalars: dict | None = None,
              binary: bool = True, double: bool = True) -> bytes:
    """PLY bytes of points (n, 3); normals (n, 3); colours (n, 3) uint8; scalars: name ->
    (n,) float32 (CloudCompare shows `scalar_*` properties as scalar fields)."""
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
            "comment crossgauge scan, millimetres unless stated", f"element vertex {n}"]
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


def _write_pcd(points, normals, colours, binary: bool, double: bool) -> bytes:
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
    rec = np.empty(n, dtype=dt)
    rec["x"], rec["y"], rec["z"] = points[:, 0], points[:, 1], points[:, 2]
    if normals is not None:
        rec["normal_x"], rec["normal_y"], rec["normal_z"] = normals.T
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
                 binary: bool = True, double: bool = True) -> bytes:
    """Bytes of a scan file of type `suffix` (.ply .pcd .xyz .pts .csv)."""
    if suffix == ".ply":
        return write_ply(points, normals=normals, colours=colours, binary=binary, double=double)
    if suffix == ".pcd":
        return _write_pcd(points, normals, colours, binary, double)
    buf = _io.StringIO()
    if suffix == ".pts":
        buf.write(f"{len(points)}\n")
    if suffix == ".csv":
        buf.write("x,y,z\n")
    np.savetxt(buf, points, fmt="%.6f", delimiter="," if suffix == ".csv" else " ")
    return buf.getvalue().encode("ascii")
