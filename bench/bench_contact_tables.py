"""Bench: build time of a 1:15 contact table for S1002 on the reference design, query rate.

Run: .venv/bin/python bench/bench_contact_tables.py
Grid: axle x −800..0 every 10 mm, 0..800 every 5 mm, 800..1500 every 10 mm; wheelset
y −10..+10 every 1 mm; 2 patch slots (wing rail, nose).
"""

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from crossgauge.contact.tables import ContactTable, build_contact_table, plain_rail_table
from crossgauge.geometry import load_crossing

ROOT = Path(__file__).resolve().parents[1]


def main():
    c = load_crossing(ROOT / "optimisation" / "ref.json")
    xg = np.unique(np.concatenate([np.arange(-800.0, 0.0, 10.0), np.arange(0.0, 800.0, 5.0),
                                   np.arange(800.0, 1500.01, 10.0)]))
    yg = np.arange(-10.0, 10.01, 1.0)
    build_contact_table(c, "S1002", xg[:3], yg[:2])  # warm-up (imports, caches)
    t0 = time.perf_counter()
    tab = build_contact_table(c, "S1002", xg, yg)
    dt = time.perf_counter() - t0
    n = len(xg) * len(yg)
    print(f"table {len(xg)} x {len(yg)} x {tab.n_patches} = {n} cells: build {dt:.2f} s "
          f"({dt / n * 1e3:.2f} ms per cell), present per slot {tab.present.sum(axis=(0, 1)).tolist()}, "
          f"valid {tab.valid.sum(axis=(0, 1)).tolist()}")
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
        xq = rng.uniform(-800, 1500, m)
        yq = rng.uniform(-10, 10, m)
        reps = max(1, 200000 // m)
        t0 = time.perf_counter()
        for _ in range(reps):
            tab.query(xq, yq)
        dt = (time.perf_counter() - t0) / reps
        print(f"query batch {m:6d}: {dt * 1e6:9.1f} us per call, {m / dt:12.0f} points/s")
    t0 = time.perf_counter()
    plain_rail_table("54E1", "S1002", y_grid=yg, inclination=1 / 40)
    print(f"plain 54E1 table ({len(yg)} y): {time.perf_counter() - t0:.3f} s")
    # centred transition summary
    j = int(np.argmin(np.abs(yg)))
    both = xg[tab.present[:, j].all(axis=1)]
    cross = xg[(tab.z_touch[:, j, 1] >= tab.z_touch[:, j, 0]) & tab.present[:, j, 1]]
    print(f"centred: both patches present x = {both.min():.0f}..{both.max():.0f} mm; "
          f"nose higher than wing from x = {cross.min():.0f} mm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
