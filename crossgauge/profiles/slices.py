"""Slice sets: a crossing as transverse cross-sections at increasing longitudinal x.

``SliceSet.x_mm`` (m,) slice positions in mm; ``slices`` m rail ``Profile``s in crossgauge
coordinates (y lateral mm, z UP mm).

CONTACT ``.slcs`` (CONTACT's slice-set format; '%' starts a comment)
    Header, one item per line, trailing text ignored::

        U_OFFSET  S_SCALE      (S_SCALE or U_SCALE: mm per user unit)
        NSLC
        NFEAT NKINK NACCEL
        U_INTPOL               (1 interpolate, 2 approximate)

    then NSLC lines ``U_SLC 'relative/file'`` (file relative to the .slcs folder), then
    NKINK part numbers on one line if NKINK > 0, NACCEL on one line if NACCEL > 0, and
    optionally NSLC feature rows ``U_SLC S_F(1..NFEAT)`` (S_F in mm, kept as given,
    including CONTACT's -1 "part absent" markers). Positions: x_mm = (U_SLC + U_OFFSET) *
    S_SCALE.

    Slice files are SIMPACK ``.prr`` (own units, ``units.len.f``; z down, converted as in
    ``readers.py``) or two-column text ``lateral vertical`` in the .slcs user unit
    (scaled by S_SCALE to mm).

    What the UK crossing data (``uk_crossing/Crossing_N.txt``, metres) shows:
    * vertical: z points DOWN. The rail top is at z ~ 0 and everything else is at z > 0
      (plain rail sides 7.5-19.5 mm, the flangeway floor clipped at 55 mm; the raised wing
      top at z = -3.35 mm). So z_up = -z.
    * lateral: the gauge side is at NEGATIVE y, the same sense as the wheel S. The plain
      rail (u = -75 m, +50 m) spans y = -35.3 ... +32.2 mm with the deep gauge face at
      y = -35.3 (down to 19.5 mm) and the shallow field-side corner at +32.2 (7.5 mm).
      Near the nose the nose rail is on the negative side (gauge face at y ~ -42) and
      the wing rail on the positive (field) side, moving outward with u: its top is at
      y ~ 86 mm (u = 0.014 m), 97 (0.2 m), 107 (0.5 m), 141 (1.0 m), with the flangeway
      between nose and wing. At u = 0.014 m only the wing rail exists (y from 7.4 mm).
    * every slice has strictly increasing y (no overhangs) but contains near-vertical
      faces (steps down to 0.024 mm in y for 0.5 mm along the curve), so treat the
      slices as curves; single-valued z(y) holds but is steep there.

CSV slice set (``.csv``, for crossings measured with other tools)
    Header line ``x_mm,y_mm,z_mm``; then one point per line. Points are grouped by x:
    all points of one cross-section share the same x and are consecutive, in lateral
    order along the section; groups appear in strictly increasing x. z is UP, mm. Lines
    starting with ``#`` are comments. ``write_slice_csv`` writes this layout.
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ProfileFormatError
from .profile import Profile
from .readers import simpack_points

__all__ = ["SliceSet", "read_slice_set", "read_slcs", "read_slice_csv", "write_slice_csv"]


def _fail(path, line, problem, fix) -> ProfileFormatError:
    where = f"{path}" if line is None else f"{path}, line {line}"
    return ProfileFormatError(f"{where}: {problem}; {fix}")


@dataclass(frozen=True)
class SliceSet:
    """Transverse slices of a crossing.

    Attributes:
        name: label (file stem).
        x_mm: (m,) strictly increasing longitudinal slice positions, mm.
        slices: m rail Profiles (y lateral mm, z up mm).
        features: optional (m, nfeat) feature positions along each slice, mm (or None).
        source_path: the file read.
    """

    name: str
    x_mm: np.ndarray
    slices: list
    features: np.ndarray | None = None
    source_path: str = ""

    def __post_init__(self) -> None:
        x = np.asarray(self.x_mm, dtype=float).reshape(-1)
        if x.size != len(self.slices):
            raise ValueError(f"SliceSet {self.name!r}: {x.size} positions but {len(self.slices)} slices")
        if x.size < 2:
            raise ValueError(f"SliceSet {self.name!r}: needs at least 2 slices, got {x.size}")
        if not np.all(np.diff(x) > 0):
            raise ValueError(f"SliceSet {self.name!r}: positions must be strictly increasing")
        x.setflags(write=False)
        object.__setattr__(self, "x_mm", x)
        object.__setattr__(self, "slices", list(self.slices))

    def __len__(self) -> int:
        return len(self.slices)


# ---------------------------------------------------------------- CONTACT .slcs

def _data_lines(lines):
    """(line number, text) of non-comment, non-blank lines; '%' starts a comment."""
    out = []
    for no, raw in enumerate(lines, 1):
        s = raw.split("%", 1)[0].strip()
        if s:
            out.append((no, s))
    return out


def _leading_numbers(s: str) -> list[float]:
    vals = []
    for t in s.split():
        try:
            vals.append(float(t))
        except ValueError:
            break
    return vals


def _read_text_slice(path: Path, scale: float) -> tuple[np.ndarray, np.ndarray]:
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as exc:
        raise _fail(path, None, f"cannot read slice file ({exc.strerror})", "check the file") from None
    rows = []
    for no, raw in enumerate(lines, 1):
        s = raw.split("%", 1)[0].strip()
        if not s:
            continue
        v = _leading_numbers(s.replace(",", " "))
        if len(v) < 2:
            raise _fail(path, no, f"expected two numbers 'lateral vertical', got {s[:40]!r}",
                        "one 'y z' pair per line")
        rows.append(v[:2])
    if len(rows) < 2:
        raise _fail(path, None, f"slice has {len(rows)} points", "a slice needs at least 2 points")
    a = np.asarray(rows, dtype=float) * scale
    return a[:, 0], a[:, 1]


def read_slcs(path) -> SliceSet:
    """Read a CONTACT ``.slcs`` slice set (see module doc). Returns a ``SliceSet`` in mm, z up."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as exc:
        raise _fail(path, None, f"cannot read file ({exc.strerror})", "check the path") from None
    dl = _data_lines(lines)

    def header_numbers(k, n, what):
        if k >= len(dl):
            raise _fail(path, len(lines), f"file ends before {what}", "the header looks truncated")
        no, s = dl[k]
        v = _leading_numbers(s)
        if len(v) < n:
            raise _fail(path, no, f"expected {what}, got {s[:40]!r}",
                        "see CONTACT's .slcs layout: U_OFFSET S_SCALE / NSLC / NFEAT NKINK NACCEL / U_INTPOL")
        return no, v[:n]

    _, (u_off, scale) = header_numbers(0, 2, "'U_OFFSET S_SCALE'")
    no_n, (nslc,) = header_numbers(1, 1, "'NSLC'")
    no_f, (nfeat, nkink, naccel) = header_numbers(2, 3, "'NFEAT NKINK NACCEL'")
    header_numbers(3, 1, "'U_INTPOL'")
    if not scale > 0:
        raise _fail(path, dl[0][0], f"S_SCALE = {scale} must be > 0 (mm per user unit)", "fix the header")
    nslc, nfeat, nkink, naccel = int(nslc), int(nfeat), int(nkink), int(naccel)
    if nslc < 2:
        raise _fail(path, no_n, f"NSLC = {nslc}", "a slice set needs at least 2 slices")

    k = 4
    u, files = [], []
    for i in range(nslc):
        if k >= len(dl):
            raise _fail(path, len(lines), f"only {i} of NSLC = {nslc} slice lines found",
                        "add the missing 'position 'file'' lines or fix NSLC")
        no, s = dl[k]
        try:
            tok = shlex.split(s)
            pos = float(tok[0])
            fname = tok[1]
        except (ValueError, IndexError):
            raise _fail(path, no, f"expected \"position 'file'\", got {s[:50]!r}",
                        "write one slice per line: position and quoted file name") from None
        u.append(pos)
        files.append((no, fname))
        k += 1
    u = np.asarray(u, dtype=float)
    x_mm = (u + u_off) * scale
    bad = np.nonzero(np.diff(x_mm) <= 0)[0]
    if bad.size:
        no = files[bad[0] + 1][0]
        raise _fail(path, no, f"slice position {u[bad[0] + 1]} is not above the previous {u[bad[0]]}",
                    "slice positions must be strictly increasing")

    # Optional part-number lines, then the optional feature table.
    k += (1 if nkink > 0 else 0) + (1 if naccel > 0 else 0)
    features = None
    rest = dl[k:]
    if nfeat > 0 and rest:
        if len(rest) < nslc:
            raise _fail(path, rest[-1][0], f"feature table has {len(rest)} rows, NSLC = {nslc}",
                        "give one 'U_SLC S_F(1..NFEAT)' row per slice or none")
        feats = []
        for i, (no, s) in enumerate(rest[:nslc]):
            v = _leading_numbers(s)
            if len(v) != nfeat + 1:
                raise _fail(path, no, f"feature row has {len(v)} numbers, expected 1 + NFEAT = {nfeat + 1}",
                            "write 'U_SLC' then NFEAT feature positions")
            if abs(v[0] - u[i]) > 1e-6 * max(1.0, abs(u[i])):
                raise _fail(path, no, f"feature row position {v[0]} differs from slice {i + 1} at {u[i]}",
                            "keep feature rows in slice order")
            feats.append(v[1:])
        features = np.asarray(feats, dtype=float)

    slices = []
    for (no, fname), ui in zip(files, u):
        fpath = (path.parent / fname)
        if not fpath.is_file():
            raise _fail(path, no, f"slice file {fname!r} not found (looked at {fpath})",
                        "fix the name or put the file next to the .slcs")
        if fpath.suffix.lower() in (".prr", ".prw"):
            y, z, _ = simpack_points(fpath)  # mm, z down
        else:
            y, z = _read_text_slice(fpath, scale)  # user unit -> mm, z down
        z = -z  # both slice file kinds have z pointing down (see module doc)
        if y[0] > y[-1]:
            y, z = y[::-1], z[::-1]
        slices.append(Profile(fpath.stem, y, z, "rail", str(fpath)))
    return SliceSet(path.stem, x_mm, slices, features, str(path))


# ---------------------------------------------------------------- CSV

_CSV_HEADER = "x_mm,y_mm,z_mm"


def read_slice_csv(path) -> SliceSet:
    """Read the CSV slice layout (header ``x_mm,y_mm,z_mm``, groups by x, z up, mm)."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as exc:
        raise _fail(path, None, f"cannot read file ({exc.strerror})", "check the path") from None
    body = [(no, t) for no, s in enumerate(lines, 1) if (t := s.strip()) and t[0] != "#"]
    if not body or re.sub(r"\s", "", body[0][1]).lower() != _CSV_HEADER:
        no = body[0][0] if body else None
        raise _fail(path, no, "missing header 'x_mm,y_mm,z_mm'",
                    "start the file with the header line x_mm,y_mm,z_mm")
    rows = body[1:]
    if not rows:
        raise _fail(path, None, "no data rows", "add 'x_mm,y_mm,z_mm' rows")
    nos = [no for no, _ in rows]
    bad = next(((no, s) for no, s in rows if s.count(",") != 2), None)
    if bad is not None:
        raise _fail(path, bad[0], f"expected 3 comma-separated values, got {bad[1].count(',') + 1}",
                    "write 'x_mm,y_mm,z_mm' rows")
    try:  # one conversion of every token (Python's float syntax): a measured set has 10^6 rows
        a = np.array(",".join(s for _, s in rows).split(","), dtype=float).reshape(-1, 3)
    except ValueError:
        no, s = next((no, s) for no, s in rows if not _floats(s))
        raise _fail(path, no, f"not a number in {s[:40]!r}", "fix the value") from None
    if not np.all(np.isfinite(a)):
        raise _fail(path, None, "non-finite values", "remove nan/inf rows")
    # Group boundaries where x changes; x must only increase between groups.
    change = np.nonzero(np.diff(a[:, 0]) != 0)[0] + 1
    starts = np.concatenate(([0], change))
    ends = np.concatenate((change, [len(a)]))
    xs = a[starts, 0]
    bad = np.nonzero(np.diff(xs) <= 0)[0]
    if bad.size:
        raise _fail(path, nos[starts[bad[0] + 1]], f"x = {xs[bad[0] + 1]} after x = {xs[bad[0]]}",
                    "group the points by x with x strictly increasing")
    if xs.size < 2:
        raise _fail(path, None, f"{xs.size} slice(s) found", "a slice set needs at least 2 distinct x")
    slices = []
    for i0, i1 in zip(starts, ends):
        if i1 - i0 < 2:
            raise _fail(path, nos[i0], f"slice at x = {a[i0, 0]} has one point", "give each slice >= 2 points")
        slices.append(Profile(f"{path.stem}@{a[i0, 0]:g}", a[i0:i1, 1], a[i0:i1, 2], "rail", str(path)))
    return SliceSet(path.stem, xs, slices, None, str(path))


def _floats(row: str) -> bool:
    """Whether every comma-separated token of row is a number (Python's float syntax)."""
    try:
        [float(t) for t in row.split(",")]
    except ValueError:
        return False
    return True


def write_slice_csv(sliceset: SliceSet, path) -> Path:
    """Write ``sliceset`` in the CSV slice layout (x_mm,y_mm,z_mm; z up). Returns the path.

    Uses repr-exact ``%.17g`` so a round trip reproduces the arrays bit for bit.
    """
    path = Path(path)
    parts = []
    for x, p in zip(sliceset.x_mm, sliceset.slices):
        blk = np.column_stack((np.full(p.n, x), p.y, p.z))
        parts.append(blk)
    a = np.vstack(parts)
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(_CSV_HEADER + "\n")
        np.savetxt(fh, a, fmt="%.17g", delimiter=",")
    return path


def read_slice_set(path) -> SliceSet:
    """Read a slice set, dispatching on the suffix: ``.slcs`` (CONTACT) or ``.csv``."""
    path = Path(path)
    suf = path.suffix.lower()
    if suf == ".slcs":
        return read_slcs(path)
    if suf == ".csv":
        return read_slice_csv(path)
    raise _fail(path, None, f"unknown slice set suffix {path.suffix!r}", "use .slcs or .csv")
