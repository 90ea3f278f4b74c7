"""Bench: contact-table build time per wheel on the reference design, query rate.

Run: .venv/bin/python bench/bench_contact_tables.py [--quick]

Grids (2 patch slots: wing rail, nose):
* simulate: the default `crossgauge simulate` grid (crossgauge.dynamics.crossing_tables),
  axle x every 5 mm over the design's extent (-1325..1350 mm), wheelset y -12..12 mm
  every 0.5 mm: 536 x 49 cells;
* optimiser: the [grid] of optimisation/opt1.toml (crossgauge.optimise.crossing.TableGrid,
  rebuilt here from the same numbers so this bench does not depend on that module):
  x every 5 mm over -400..800 mm, every 20 mm elsewhere, y -3..3 every 0.5 mm.
The bar of issue 4 is 2 s per design and wheel. The machine is shared (2 cores, other
CPU-heavy jobs): the load average is printed with the timings; compare versions back to
back, not against numbers from another time.
The search kernels are numba functions cached on disk (crossgauge/contact/_kernels.py):
the one-off compile and the per-process imports show on the "first build" line.
"""

import math
import os
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

from crossgauge.contact.tables import ContactTable, build_contact_table, plain_rail_table
from crossgauge.dynamics import load_scenario
from crossgauge.geometry import load_crossing

ROOT = Path(__file__).resolve().parents[1]
BAR_TABLE_S = 2.0


def simulate_grid(crossing):
    sc = load_scenario()
    x0, x1 = crossing.x_extent
    xg = np.arange(math.ceil(x0), math.floor(x1) + 1e-9, sc.table_dx)
    yg = np.arange(sc.table_y_min, sc.table_y_max + 1e-9, sc.table_dy)
    return xg, yg


def optimiser_grid(crossing):
    """TableGrid.x_grid / y_grid of crossgauge.optimise.crossing with opt1.toml's numbers."""
    g = tomllib.loads((ROOT / "optimisation" / "opt1.toml").read_text())["grid"]
    x0, x1 = math.ceil(crossing.x_extent[0]), math.floor(crossing.x_extent[1])
    a, b = max(x0, g["x_fine_from_mm"]), min(x1, g["x_fine_to_mm"])
    parts = [np.arange(x0, a, g["dx_coarse_mm"]), np.arange(a, b + 1e-9, g["dx_fine_mm"]),
             np.arange(b, x1 + 1e-9, g["dx_coarse_mm"]), [float(x1)]]
    xg = np.unique(np.round(np.concatenate(parts), 9))
    yg = np.round(np.arange(g["y_min_mm"], g["y_max_mm"] + 1e-9, g["dy_mm"]), 9)
    return xg, yg


def timed_build(c, wheel, xg, yg, reps):
    best, tab = None, None
    for _ in range(reps):
        t0 = time.perf_counter()
        tab = build_contact_table(c, wheel, xg, yg)
        dt = time.perf_counter() - t0
        best = dt if best is None else min(best, dt)
    return best, tab


def main(argv):
    quick = "--quick" in argv
    reps = 1 if quick else 2
    c = load_crossing(ROOT / "optimisation" / "ref.json")
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} "
          "(shared with other jobs: timings are under that load)")
    t0 = time.perf_counter()
    build_contact_table(c, "S1002", np.array([0.0, 5.0]), np.array([0.0]))  # imports, caches
    print(f"first build in this process (2 cells): {time.perf_counter() - t0:.2f} s: imports "
          "(scipy.signal ~1 s), numba kernels loaded from their cache or, the first time, "
          "compiled (NUMBA_CACHE_DIR=<empty dir> to time a compile); not in the timings below")
    tab = None
    for label, grid in (("optimiser", optimiser_grid), ("simulate", simulate_grid)):
        xg, yg = grid(c)
        for wheel in ("S1002", "HIT-standin"):
            dt, t = timed_build(c, wheel, xg, yg, reps)
            n = len(xg) * len(yg)
            print(f"table {label:9s} {wheel:11s} {len(xg)} x {len(yg)} x {t.n_patches} = {n:5d} cells: "
                  f"build {dt:.2f} s per wheel ({dt / n * 1e6:.0f} us per cell), "
                  f"{dt / BAR_TABLE_S:.2f} x the {BAR_TABLE_S:g} s bar")
            if label == "simulate" and wheel == "S1002":
                tab, xs, ys = t, xg, yg
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "t.npz"
        t0 = time.perf_counter()
        tab.save(p)
        t1 = time.perf_counter()
        ContactTable.load(p)
        t2 = time.perf_counter()
        print(f"save {1e3 * (t1 - t0):.1f} ms, load {1e3 * (t2 - t1):.1f} ms, {p.stat().st_size / 1e6:.2f} MB")
    rng = np.random.default_rng(0)
    for m in (1, 1000, 100000):
        xq = rng.uniform(xs[0], xs[-1], m)
        yq = rng.uniform(ys[0], ys[-1], m)
        reps_q = max(1, 200000 // m)
        t0 = time.perf_counter()
        for _ in range(reps_q):
            tab.query(xq, yq)
        dt = (time.perf_counter() - t0) / reps_q
        print(f"query batch {m:6d}: {dt * 1e6:9.1f} us per call, {m / dt:12.0f} points/s")
    t0 = time.perf_counter()
    plain_rail_table("54E1", "S1002", y_grid=ys, inclination=1 / 40)
    print(f"plain 54E1 table ({len(ys)} y): {time.perf_counter() - t0:.3f} s (once per wheel, "
          "independent of the design)")
    j = int(np.argmin(np.abs(ys)))
    both = xs[tab.present[:, j].all(axis=1)]
    cross = xs[(tab.z_touch[:, j, 1] >= tab.z_touch[:, j, 0]) & tab.present[:, j, 1]]
    print(f"centred: both patches present x = {both.min():.0f}..{both.max():.0f} mm; "
          f"nose higher than wing from x = {cross.min():.0f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
