"""Readers for measured wheel and rail profiles; each returns a crossgauge ``Profile``.

Every reader converts to crossgauge coordinates once, here (see ``profile.py``):
rails ``y`` lateral mm, ``z`` up mm; wheels ``y`` = S mm (0 at the taping line, flange
toward negative S), ``z`` = F mm (positive toward the flange tip). Points are oriented
so that ``y[0] <= y[-1]``. A file that cannot be read raises
``crossgauge.errors.ProfileFormatError`` with one line naming the file, line and fix.

Formats and the conventions found in the CONTACT test bank files:

SIMPACK ``.prr`` (rail) / ``.prw`` (wheel)
    ``header.begin ... header.end`` (``type = 0`` rail, ``1`` wheel), ``spline.begin``
    with ``key = value`` settings, then ``point.begin`` / point pairs ``y z [weight]`` /
    ``point.end``. Comments start with ``!`` (also ``%`` in some files) and may comment out
    a point. ``units.len.f`` is user units per metre (1000 -> mm). The optional
    processing keys are applied in SIMPACK's numbered order: ``shift.y/z``, ``rotate``,
    ``bound.y/z.min/max`` (only when min < max), ``mirror.y/z``, ``inversion``.
    The z axis points DOWN in both: every rail file has its top at z ~ 0 with the rest at
    z > 0 (UIC60 head top 0, foot side 31-38 mm), so rails get ``z_up = -z``; wheel files
    have the flange at large positive z (MBench S1002 reaches z = 28 = flange height), so
    F = z. Lateral: after ``mirror.y`` the wheel flange lies at negative y, as for S
    (MBench_S1002_v3 stores S mirrored with ``mirror.y = 1``; worn_high_mileage has its
    flange at small y without mirroring), so S = y. The wheel origin is kept as in the
    file (MBench S1002 is at the taping line already; worn_high_mileage is not).

MiniProf wheel ``.whl``, rail ``.ban``
    A header (``key=value`` lines, or old free-text lines such as ``Stock.......:`` and
    ``32.58 37.11 14.71 (Sd/Sh/qR)``), usually an empty line, then data rows named by
    ``ColumnDef`` (default ``X,Y``); only X and Y are used, text after the numbers on a
    row is a comment, and a double quote ``"`` starts a comment (commented-out rows and
    header lines occur, e.g. in guard_rail_test.ban and avg_HR.BAN). The data block is the longest run of numeric rows (a lone numeric
    header row such as Sd/Sh/qR is not data).
    Wheels: X from the back of the flange (X ~ 0) to the field side (X ~ 131-147), Y up
    with the flange tip at Y ~ 28 and the tread at Y ~ 0 near X = 70. So S = X - 70
    (taping line 70 mm from the flange back, EN 13715; the files' header
    ``WheelDiameterTaperline=70`` agrees) and F = Y; F is not re-zeroed (Y(70) is
    0.0-0.35 mm in the test bank files).
    Rails: X lateral (kept), Y up with the rail top at Y ~ 0 and the head below
    (negative Y). Exception found in the data: the twin-disc ``*-roller-*.ban`` files have
    the head top at Y ~ 0 and the sides at Y > 0, i.e. Y down. The reader decides from the
    data: if the median Y is positive (material below the top lies at positive Y) it
    flips Y. Pass ``z_up=True/False`` to override.

MiniProf multi-part ``.mpt``
    ``[FileInfo]``, then per part ``[ProfileNInfo]`` (``key=value``, ``ColumnDef``) and
    ``[ProfileNPoints]`` (rows). Read the first part or a named one (``part="Profile2"``
    or ``part=2``). Parts are treated as rail parts (SNX00500: Y up, top at 0).

CSV ``.csv``
    One header line, then one point per line in order along the curve, comma separated:
    ``y_mm,z_mm`` (or ``y_m,z_m`` in metres), lateral and vertical with z UP. For a wheel
    (``kind="wheel"``) the same layout is in track coordinates, z up, so F = -z; or use
    the header ``s_mm,f_mm`` to give S and F directly. Lines starting with ``#`` are
    comments. A file whose first line is already two numbers has no header and is read
    as ``y_mm,z_mm`` (the test bank's fr_ol.csv / os_l.csv: flat tops at z = 0, edges at
    negative z, so z up, mm).
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from ..errors import ProfileFormatError
from .profile import Profile

__all__ = [
    "read_profile",
    "read_simpack",
    "read_miniprof",
    "read_mpt",
    "read_profile_csv",
    "simpack_points",
]

_TAPING_LINE_FROM_FLANGE_BACK_MM = 70.0


def _fail(path, line, problem, fix) -> ProfileFormatError:
    where = f"{path}" if line is None else f"{path}, line {line}"
    return ProfileFormatError(f"{where}: {problem}; {fix}")


def _read_lines(path: Path) -> list[str]:
    try:
        return path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError as exc:
        raise _fail(path, None, f"cannot read file ({exc.strerror})", "check the path") from None


def _oriented(y: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # One orientation for every reader, so consumers can rely on y[0] <= y[-1].
    if y[0] > y[-1]:
        return y[::-1].copy(), z[::-1].copy()
    return y, z


def _check_points(path, y, z, first_line, min_points=2):
    if y.size < min_points:
        raise _fail(path, first_line, f"only {y.size} profile points found",
                    f"a profile needs at least {min_points} points")
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(z))):
        raise _fail(path, first_line, "non-finite coordinate values", "remove nan/inf rows")


# ---------------------------------------------------------------- SIMPACK .prr / .prw

_KV = re.compile(r"^\s*([A-Za-z][\w.]*)\s*=\s*(.*?)\s*$")


def simpack_points(path) -> tuple[np.ndarray, np.ndarray, dict]:
    """Parse a SIMPACK profile file.

    Returns ``(y_mm, z_mm, meta)``: (n,) arrays in mm in the FILE's axes (z down) after
    SIMPACK's processing keys, in file order; ``meta`` holds the header/spline keys
    (strings) plus ``"type"`` as int (0 rail, 1 wheel, -1 unknown).
    """
    path = Path(path)
    lines = _read_lines(path)
    meta: dict = {}
    pts: list[tuple[float, float]] = []
    in_points = False
    first_pt_line = None
    saw_end = False
    for no, raw in enumerate(lines, 1):
        s = re.split(r"[!%]", raw, maxsplit=1)[0].strip()
        if not s:
            continue
        low = s.lower()
        if low.startswith("point.begin"):
            in_points = True
            continue
        if low.startswith("point.end"):
            in_points = False
            saw_end = True
            continue
        if in_points:
            tok = s.replace(",", " ").split()
            try:
                vals = [float(t) for t in tok]
            except ValueError:
                raise _fail(path, no, f"expected 'y z [weight]' numbers, got {s[:40]!r}",
                            "fix or comment out the line with '!'") from None
            if len(vals) < 2:
                raise _fail(path, no, "a point needs two numbers 'y z'",
                            "fix or comment out the line with '!'")
            if first_pt_line is None:
                first_pt_line = no
            pts.append((vals[0], vals[1]))
            continue
        m = _KV.match(s)
        if m:
            # Several blocks reuse 'type'; the header one (first) is the profile type.
            meta.setdefault(m.group(1).lower(), m.group(2).strip().strip("'\""))
    if not pts:
        raise _fail(path, None, "no points between 'point.begin' and 'point.end'",
                    "is this a SIMPACK .prr/.prw profile file?")
    if in_points and not saw_end:
        raise _fail(path, len(lines), "file ends inside the point block (no 'point.end')",
                    "the file looks truncated; re-export it")

    def num(key, default):
        if key not in meta:
            return default
        try:
            return float(meta[key])
        except ValueError:
            raise _fail(path, None, f"setting {key} = {meta[key]!r} is not a number",
                        "fix the header value") from None

    a = np.asarray(pts, dtype=float)
    lenf = num("units.len.f", 1000.0)
    angf = num("units.ang.f", 1.0)
    if not lenf > 0 or not angf > 0:
        raise _fail(path, None, "units.len.f / units.ang.f must be > 0", "fix the header value")
    y, z = a[:, 0], a[:, 1]
    # SIMPACK's processing order (numbered 1..7 in its own file comments).
    y = y + num("shift.y", 0.0)
    z = z + num("shift.z", 0.0)
    ang = num("rotate", 0.0) / angf
    if ang != 0.0:
        c, s_ = math.cos(ang), math.sin(ang)
        y, z = c * y - s_ * z, s_ * y + c * z
    for ax, arr_name in (("y", "y"), ("z", "z")):
        lo, hi = num(f"bound.{ax}.min", 1.0), num(f"bound.{ax}.max", 0.0)
        if lo < hi:  # min > max is SIMPACK's "no bound"
            arr = y if arr_name == "y" else z
            keep = (arr >= lo) & (arr <= hi)
            y, z = y[keep], z[keep]
    if num("mirror.y", 0.0) >= 1:
        y = -y
    if num("mirror.z", 0.0) >= 1:
        z = -z
    if num("inversion", 0.0) >= 1:
        y, z = y[::-1], z[::-1]
    scale = 1000.0 / lenf  # file user units -> mm
    y, z = y * scale, z * scale
    _check_points(path, y, z, first_pt_line)
    try:
        meta["type"] = int(float(meta.get("type", -1)))
    except ValueError:
        meta["type"] = -1
    return y, z, meta


def read_simpack(path, kind: str | None = None) -> Profile:
    """Read a SIMPACK ``.prr`` (rail) or ``.prw`` (wheel) file into a ``Profile``.

    ``kind`` defaults to the header ``type`` (0 rail, 1 wheel), else to the suffix.
    Rails: y as in the file, z_up = -z_file. Wheels: S = y, F = z_file (see module doc).
    """
    path = Path(path)
    y, z, meta = simpack_points(path)
    if kind is None:
        t = meta.get("type", -1)
        kind = "wheel" if t == 1 else "rail" if t == 0 else (
            "wheel" if path.suffix.lower() == ".prw" else "rail")
    if kind == "rail":
        z = -z  # SIMPACK z points down
    y, z = _oriented(y, z)
    return Profile(path.stem, y, z, kind, str(path))


# ---------------------------------------------------------------- MiniProf .whl / .ban

def _numeric_row(s: str) -> list[float] | None:
    """Leading numbers of a data row ('x y [more] [free text]'), or None if not a row."""
    tok = s.replace(",", " ").split()
    vals = []
    for t in tok:
        try:
            vals.append(float(t))
        except ValueError:
            break
    return vals if len(vals) >= 2 else None


def _strip_quote_comment(s: str) -> str:
    # MiniProf: a double quote starts a comment (whole commented-out rows and header
    # lines such as '" -5.1994 -4.6104 ... % too close' or '"ColumnDef=X,Y,A"').
    return s.split('"', 1)[0]


def _longest_numeric_block(path, lines, start=0, stop=None):
    """The longest run of numeric rows in lines[start:stop].

    A blank line ends a run; a comment-only line (starting with '"') is skipped without
    ending it. Returns ((n, 2) X,Y array, 1-based line number of its first row).
    """
    stop = len(lines) if stop is None else stop
    runs, cur = [], []  # cur: list of (line index, values)
    for i in range(start, stop):
        raw = lines[i]
        s = _strip_quote_comment(raw)
        if not s.strip():
            if not raw.strip() and cur:  # a truly blank line separates blocks
                runs.append(cur)
                cur = []
            continue
        v = None if "=" in s else _numeric_row(s)
        if v is None:
            if cur:
                runs.append(cur)
                cur = []
        else:
            cur.append((i, v))
    if cur:
        runs.append(cur)
    best = max(runs, key=len) if runs else []
    if len(best) < 2:
        raise _fail(path, None, "no block of numeric 'X Y' data rows found",
                    "a MiniProf file needs a header, then one 'X Y ...' row per point")
    last = best[-1][0]
    # Non-blank text after the data block means a broken or truncated file.
    for k in range(last + 1, stop):
        s = _strip_quote_comment(lines[k]).strip()
        if s and not s.startswith(("[", "#")):
            raise _fail(path, k + 1, f"unexpected text after the data rows: {s[:40]!r}",
                        "keep one 'X Y ...' row per line with nothing after the data")
    a = np.array([v[:2] for _, v in best], dtype=float)
    return a, best[0][0] + 1


def _columns(header: list[str]) -> list[str]:
    for s in header:
        s = _strip_quote_comment(s)
        m = re.search(r"ColumnDef\s*=\s*([A-Za-z,\s]+)", s)
        if m:
            return [c.strip().upper() for c in m.group(1).split(",") if c.strip()]
    return ["X", "Y"]


def _xy_from_block(path, header, a, first):
    cols = _columns(header)
    if len(cols) < 2 or cols[0] != "X" or cols[1] != "Y":
        raise _fail(path, first, f"ColumnDef is {','.join(cols)}, expected X,Y first",
                    "export the profile with columns X,Y[,...]")
    return a[:, 0], a[:, 1]


def read_miniprof(path, kind: str | None = None, z_up: bool | None = None) -> Profile:
    """Read a MiniProf wheel ``.whl`` or rail ``.ban`` file (see module doc for axes).

    ``kind`` defaults from the suffix (.whl wheel, else rail). ``z_up`` (rails only):
    None = decide from the data (flip when the median Y is positive), True/False force it.
    """
    path = Path(path)
    lines = _read_lines(path)
    a, first = _longest_numeric_block(path, lines)
    x, yv = _xy_from_block(path, lines[: first - 1], a, first)
    _check_points(path, x, yv, first, min_points=3)
    if kind is None:
        kind = "wheel" if path.suffix.lower() == ".whl" else "rail"
    if kind == "wheel":
        # X from the flange back; the taping line is 70 mm from it. Y up = toward flange.
        s, f = x - _TAPING_LINE_FROM_FLANGE_BACK_MM, yv
        s, f = _oriented(s, f)
        return Profile(path.stem, s, f, "wheel", str(path))
    if z_up is None:
        # Rail top is at Y ~ 0; the head lies below it. Mostly-positive Y means Y down.
        z_up = bool(np.median(yv) <= 0.0)
    z = yv if z_up else -yv
    y, z = _oriented(x, z)
    return Profile(path.stem, y, z, "rail", str(path))


def read_mpt(path, part: str | int | None = None, z_up: bool | None = None) -> Profile:
    """Read one part of a MiniProf multi-part ``.mpt`` file as a rail ``Profile``.

    ``part``: None = first part, an int N or a name "ProfileN" (case-insensitive).
    """
    path = Path(path)
    lines = _read_lines(path)
    sect = []  # (name, line index of the section header)
    for i, s in enumerate(lines):
        m = re.match(r"^\s*\[(\w+)\]\s*$", s)
        if m:
            sect.append((m.group(1), i))
    pts = [(n[: -len("Points")], i) for n, i in sect if n.lower().endswith("points")]
    if not pts:
        raise _fail(path, None, "no [ProfileNPoints] section found",
                    "an .mpt needs [ProfileNInfo] and [ProfileNPoints] sections")
    names = [n for n, _ in pts]
    if part is None:
        k = 0
    else:
        want = f"profile{part}" if isinstance(part, int) else str(part).lower()
        matches = [j for j, n in enumerate(names) if n.lower() == want]
        if not matches:
            raise _fail(path, None, f"no profile part {part!r}", f"use one of {', '.join(names)}")
        k = matches[0]
    name, i0 = pts[k]
    ends = [i for _, i in sect if i > i0]
    i1 = min(ends) if ends else len(lines)
    info = [i for n, i in sect if n.lower() == (name + "info").lower()]
    header = lines[info[0]: i0] if info else []
    a, first = _longest_numeric_block(path, lines, i0 + 1, i1)
    x, yv = _xy_from_block(path, header, a, first)
    _check_points(path, x, yv, first, min_points=3)
    if z_up is None:
        z_up = bool(np.median(yv) <= 0.0)
    z = yv if z_up else -yv
    y, z = _oriented(x, z)
    return Profile(f"{path.stem}:{name}", y, z, "rail", str(path))


# ---------------------------------------------------------------- CSV

_CSV_HEADERS = {
    ("y_mm", "z_mm"): (1.0, "yz"),
    ("y_m", "z_m"): (1000.0, "yz"),
    ("s_mm", "f_mm"): (1.0, "sf"),
}


def read_profile_csv(path, kind: str = "rail") -> Profile:
    """Read a CSV profile: header ``y_mm,z_mm`` | ``y_m,z_m`` (z up) | ``s_mm,f_mm`` (wheel S, F).

    Returns (n,) mm arrays; for ``kind="wheel"`` with a y,z header, F = -z (z up).
    """
    path = Path(path)
    lines = _read_lines(path)
    body = [(no, s.strip()) for no, s in enumerate(lines, 1)
            if s.strip() and not s.lstrip().startswith("#")]
    if not body:
        raise _fail(path, None, "empty CSV file", "write a header 'y_mm,z_mm' and one point per line")
    hno, h = body[0]
    cols = tuple(c.strip().lower() for c in h.split(","))
    if len(cols) == 2 and _numeric_row(h.replace(",", " ")) is not None:
        # Headerless two-column file (numpy.savetxt style, as fr_ol.csv / os_l.csv in the
        # CONTACT test bank): read as y_mm,z_mm. Their flat tops sit at z = 0 with the
        # edges dropping to negative z, i.e. z up, mm.
        cols = ("y_mm", "z_mm")
        body = [(hno - 1, "y_mm,z_mm")] + body
        hno -= 1
    if cols not in _CSV_HEADERS:
        raise _fail(path, hno, f"header {h[:40]!r} not recognised",
                    "use 'y_mm,z_mm', 'y_m,z_m' or 's_mm,f_mm'")
    scale, mode = _CSV_HEADERS[cols]
    rows = []
    for no, s in body[1:]:
        tok = s.split(",")
        if len(tok) != 2:
            raise _fail(path, no, f"expected 2 comma-separated values, got {len(tok)}",
                        f"write '{cols[0]},{cols[1]}' rows")
        try:
            rows.append((float(tok[0]), float(tok[1])))
        except ValueError:
            raise _fail(path, no, f"not a number in {s[:40]!r}", "fix the value") from None
    a = np.asarray(rows, dtype=float).reshape(-1, 2) * scale
    y, z = a[:, 0], a[:, 1]
    _check_points(path, y, z, hno + 1)
    if mode == "sf":
        kind = "wheel"
    elif kind == "wheel":
        z = -z  # track frame z up -> F positive toward the flange (downward)
    y, z = _oriented(y, z)
    return Profile(path.stem, y, z, kind, str(path))


# ---------------------------------------------------------------- dispatch

_READERS = {
    ".prr": read_simpack,
    ".prw": read_simpack,
    ".whl": read_miniprof,
    ".ban": read_miniprof,
    ".mpt": read_mpt,
    ".csv": read_profile_csv,
}


def read_profile(path, kind: str | None = None) -> Profile:
    """Read any supported profile file, dispatching on the suffix (case-insensitive).

    Suffixes: .prr .prw (SIMPACK), .whl .ban (MiniProf), .mpt (MiniProf multi-part,
    first part), .csv. ``kind`` ("wheel"/"rail") overrides the format's default.
    """
    path = Path(path)
    suf = path.suffix.lower()
    if suf not in _READERS:
        raise _fail(path, None, f"unknown profile suffix {path.suffix!r}",
                    f"use one of {' '.join(sorted(_READERS))}")
    if not path.is_file():
        raise _fail(path, None, "file not found", "check the path")
    if suf == ".mpt":
        return read_mpt(path)
    if suf == ".csv":
        return read_profile_csv(path, kind or "rail")
    return _READERS[suf](path, kind)
