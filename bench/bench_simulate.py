"""Benchmark: contact-table build (once, cached) and time per simulated passage.

Prints: table build/load time, run time per passage (ref.json, S1002, 140 km/h, the
default scenario), steps per second, and the same for irr_2 (run from -20 m) and for the
analytic flat-rail table (model cost without the crossing). Run:
    .venv/bin/python bench/bench_simulate.py
"""

import time
from pathlib import Path

from crossgauge.dynamics import load_scenario, run_model, simulate
from crossgauge.dynamics.model import PreparedTable, dipped_joint_table
from crossgauge.dynamics.simulate import crossing_tables
from crossgauge.geometry import load_crossing

REPO = Path(__file__).resolve().parents[1]


def main():
    sc = load_scenario()
    c = load_crossing(REPO / "optimisation" / "ref.json")
    t0 = time.perf_counter()
    tc, tp = crossing_tables(c, "S1002", sc)
    print(f"tables (build or cache load): {time.perf_counter() - t0:.2f} s, crossing {tc.z_touch.shape}")
    t0 = time.perf_counter()
    pc = PreparedTable(tc, sc.e_modulus, sc.poisson)
    pp = PreparedTable(tp, sc.e_modulus, sc.poisson)
    print(f"table preparation (Hertz, Kalker per node): {time.perf_counter() - t0:.2f} s")
    for label, irr in (("no irregularity", None), ("irr_1", "irr_1"), ("irr_2", "irr_2")):
        best = None
        for _ in range(3):
            t0 = time.perf_counter()
            r = run_model(sc, pc, pp, irregularity=irr)
            dt = time.perf_counter() - t0
            best = dt if best is None else min(best, dt)
        n = r.meta["n_steps"]
        print(f"ref/S1002/140 {label:16s}: {best:.2f} s per passage, {n} steps, {n / best:,.0f} steps/s")
    flat = PreparedTable(dipped_joint_table(0.0), sc.e_modulus, sc.poisson)
    t0 = time.perf_counter()
    r = run_model(sc, flat, flat, start_x_mm=-6000, end_x_mm=0)
    dt = time.perf_counter() - t0
    print(f"flat analytic rail: {dt:.2f} s, {r.meta['n_steps'] / dt:,.0f} steps/s")
    t0 = time.perf_counter()
    simulate(c, "S1002")
    print(f"simulate() end to end with cached tables: {time.perf_counter() - t0:.2f} s")


if __name__ == "__main__":
    main()
