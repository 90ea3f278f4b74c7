"""Benchmark: contact tables, one passage, and the evaluations per minute of the optimiser.

Run: .venv/bin/python bench/bench_simulate.py

Prints, on the reference design (optimisation/ref.json) at 140 km/h with the default
scenario (simulation/virm-140.toml):
* table build time per wheel (s) at the optimiser's grid (optimisation/opt1.toml [grid],
  built fresh for every design) and at the default simulate grid;
* passage time after the tables (s), steps and steps/s, per wheel (S1002, HIT-standin),
  plus irr_1 / irr_2 and the analytic flat rail (model cost without the crossing);
* the evaluations per minute the optimiser gets: one evaluation = for each of the two
  wheels, the crossing table of the new design plus one passage (the plain stock-rail
  table does not depend on the design and comes from the cache);
* each figure as a ratio to the bars of issue 4 (table 2 s, passage 0.5 s).
The machine is shared (2 cores, other CPU-heavy jobs): the load average is printed; the
before/after comparison of a change is only meaningful back to back.
"""

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from crossgauge.contact.tables import build_contact_table, plain_rail_table
from crossgauge.dynamics import load_scenario, run_model, simulate
from crossgauge.dynamics.model import PreparedTable, dipped_joint_table
from crossgauge.geometry import load_crossing

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "bench"))
from bench_contact_tables import optimiser_grid, simulate_grid  # noqa: E402

BAR_TABLE_S, BAR_PASSAGE_S = 2.0, 0.5
WHEELS = ("S1002", "HIT-standin")


def best_of(fn, reps):
    best, out = None, None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t0
        best = dt if best is None else min(best, dt)
    return best, out


_FIRST_RUN = """
import time
from crossgauge.dynamics import load_scenario, run_model
from crossgauge.dynamics.model import dipped_joint_table
t0 = time.perf_counter()
run_model(load_scenario(), dipped_joint_table(0.0), dipped_joint_table(0.0), start_x_mm=-100.0, end_x_mm=0.0)
print(time.perf_counter() - t0)
"""


def first_run_s(cold: bool) -> float:
    """Seconds of the first passage in a new process: numba compiles the time loop
    (cold: an empty cache directory) or loads its cached machine code."""
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as d:
        if cold:
            env["NUMBA_CACHE_DIR"] = d
        out = subprocess.run([sys.executable, "-c", _FIRST_RUN], env=env, check=True,
                             capture_output=True, text=True).stdout
    return float(out.split()[-1])


def main():
    sc = load_scenario()
    c = load_crossing(REPO / "optimisation" / "ref.json")
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} "
          "(shared with other jobs: timings are under that load)")
    print(f"compiled time loop (numba), first passage of a process: {first_run_s(True):.2f} s "
          f"with an empty cache (compiles, once per checkout), {first_run_s(False):.2f} s with "
          "the cache (loads)")
    build_contact_table(c, "S1002", [0.0, 5.0], [0.0])  # imports and caches
    per_eval = 0.0
    rows = []
    for w in WHEELS:
        xo, yo = optimiser_grid(c)
        t_opt, tab_o = best_of(lambda: build_contact_table(c, w, xo, yo), 2)
        xs, ys = simulate_grid(c)
        t_sim, tab_s = best_of(lambda: build_contact_table(c, w, xs, ys), 1)
        plain_o = plain_rail_table("54E1", w, y_grid=yo)
        plain_s = plain_rail_table("54E1", w, y_grid=ys)
        t_pass_o, r = best_of(lambda: run_model(sc, tab_o, plain_o), 3)
        t_pass_s, r = best_of(lambda: run_model(sc, tab_s, plain_s), 3)
        t_prep, _ = best_of(lambda: PreparedTable(tab_s, sc.e_modulus, sc.poisson), 1)
        n = r.meta["n_steps"]
        per_eval += t_opt + t_pass_o
        rows.append((w, t_opt, t_sim, t_pass_o, t_pass_s, t_prep, n))
        print(f"{w:11s}: table {t_opt:.2f} s per wheel at the optimiser grid {tab_o.z_touch.shape[:2]} "
              f"({t_opt / BAR_TABLE_S:.2f} x bar), {t_sim:.2f} s at the simulate grid {tab_s.z_touch.shape[:2]} "
              f"({t_sim / BAR_TABLE_S:.2f} x bar)")
        print(f"{'':11s}  passage after the tables {t_pass_o:.3f} s (optimiser grid; "
              f"{t_pass_o / BAR_PASSAGE_S:.2f} x bar), {t_pass_s:.3f} s (simulate grid), {n} steps, "
              f"{n / t_pass_s:,.0f} steps/s; of it the table preparation (Hertz, Kalker per "
              f"node) {t_prep:.3f} s at the simulate grid")
    print(f"optimiser: one evaluation (2 wheels, tables built per design) {per_eval:.2f} s "
          f"-> {60.0 / per_eval:.1f} evaluations per minute on one core "
          f"(bars: 2 x (2 + 0.5) s = 5 s -> 12 per minute; ratio {per_eval / 5.0:.2f} x)")
    tc = build_contact_table(c, "S1002", *simulate_grid(c))
    tp = plain_rail_table("54E1", "S1002", y_grid=simulate_grid(c)[1])
    pc, pp = PreparedTable(tc, sc.e_modulus, sc.poisson), PreparedTable(tp, sc.e_modulus, sc.poisson)
    for label, irr in (("irr_1", "irr_1"), ("irr_2", "irr_2")):
        dt, r = best_of(lambda: run_model(sc, pc, pp, irregularity=irr), 2)
        n = r.meta["n_steps"]
        print(f"ref/S1002/140 {label:6s}: {dt:.2f} s per passage, {n} steps, {n / dt:,.0f} steps/s")
    flat = PreparedTable(dipped_joint_table(0.0), sc.e_modulus, sc.poisson)
    dt, r = best_of(lambda: run_model(sc, flat, flat, start_x_mm=-6000, end_x_mm=0), 2)
    print(f"flat analytic rail: {dt:.2f} s, {r.meta['n_steps'] / dt:,.0f} steps/s")
    t0 = time.perf_counter()
    simulate(c, "S1002")
    print(f"simulate() end to end (tables from the cache once built): {time.perf_counter() - t0:.2f} s")


if __name__ == "__main__":
    main()
