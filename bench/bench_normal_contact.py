"""Normal contact: the strip method (contact/normal.py) against Hertz side by side, on the
reference 1:15 crossing at 140 km/h: table build time per wheel at the default simulate
grid, passage time, and what each method gives (nose maximum and its place, the wing-rail
force peak near the end of the raise, the wing-rail maximum pressure).

Then one quasi-static contact (`crossgauge contact`) per method, strip, hertz and bem (boundary
elements), on ref at x = 400 mm and on CONTACT's two-patch case when its test bank is there:
time per contact and what each gives.

Run: python bench/bench_normal_contact.py   (tables are built fresh, not from the cache)
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from _machine import load, versions  # noqa: E402  (bench/ is the script's folder)

REPO = Path(__file__).resolve().parents[1]


def main():
    from crossgauge.damage import evaluate
    from crossgauge.dynamics import load_scenario, simulate
    from crossgauge.dynamics.simulate import crossing_tables
    from crossgauge.geometry import load_crossing

    print(f"{versions('scipy', 'numba')}; {load()}")
    crossing = load_crossing(REPO / "optimisation" / "ref.json")
    base = load_scenario()
    print("method  wheel         tables s  passage s  nose max MPa @ mm   wing max MPa @ mm  "
          "wing N peak kN @ mm (x<-400)")
    for wheel in ("S1002", "HIT-standin"):
        for method in ("hertz", "strip"):
            sc = base.with_(normal_contact=method)
            with tempfile.TemporaryDirectory() as cache:
                t0 = time.perf_counter()
                tabs = crossing_tables(crossing, wheel, sc, cache)
                t_tab = time.perf_counter() - t0
            simulate(crossing, wheel, scenario=sc, table=tabs)  # compile/warm
            t0 = time.perf_counter()
            r = simulate(crossing, wheel, scenario=sc, table=tabs)
            t_run = time.perf_counter() - t0
            s = evaluate(r)
            x = np.asarray(r.x_mm)
            wing = r.normal_force_n[:, 0]
            sel = x < -400.0
            i = int(np.argmax(np.where(sel, wing, 0.0)))
            xc = x[:, None] + r.x_contact_mm
            iw = int(np.argmax(r.pressure_mpa[:, 0]))
            print(f"{method:7s} {wheel:12s} {t_tab:8.2f}  {t_run:9.2f}  {s.max_nose_pressure_mpa:7.0f} @ "
                  f"{s.max_nose_pressure_x_mm:5.0f}   {s.max_wing_pressure_mpa:7.0f} @ {xc[iw, 0]:5.0f}   "
                  f"{wing[i] / 1e3:6.0f} @ {x[i]:5.0f}")
        _kinks(tabs[0], wheel)


def _kinks(table, wheel):
    """Where the wing-rail contact jumps across the rail head before TP (> 10 mm between
    two table nodes, centred wheelset): the rigid wheel path z_touch has a kink there, a
    vertical impact of the same kind as a dipped joint of that total angle (Jenkins)."""
    xg = table.x_grid
    j = int(np.argmin(np.abs(table.y_grid)))
    z, y = table.z_touch[:, j, 0], table.y_rail[:, j, 0]
    sel = np.nonzero((np.abs(np.diff(y)) > 10.0) & (xg[1:] < -100.0) & table.present[1:, j, 0])[0]
    for k in sel:
        before = (z[k] - z[k - 2]) / (xg[k] - xg[k - 2])
        after = (z[k + 3] - z[k + 1]) / (xg[k + 3] - xg[k + 1])
        print(f"        {wheel}: wing-rail contact jumps y {y[k]:.1f} -> {y[k + 1]:.1f} mm at x "
              f"{xg[k]:.0f}..{xg[k + 1]:.0f} mm; rigid path slope {before * 1e3:+.1f} -> {after * 1e3:+.1f} mrad "
              f"(a kink of {abs(after - before) * 1e3:.1f} mrad)")


def one_contacts():
    """Time and result of one quasi-static contact per normal method (median of 3 runs)."""
    import math
    import os

    from crossgauge.contact.quasistatic import METHODS, quasistatic_contact

    cases = [("ref x 400, S1002, 89 kN", dict(rail=str(REPO / "optimisation" / "ref.json"), wheel="S1002",
                                             x_mm=400.0, y_mm=0.0, load_n=89000.0))]
    tb = Path(os.environ.get("CROSSGAUGE_TESTBANK", REPO.parent / "shared" / "data" / "contact-testbank"))
    if (tb / "profiles" / "uk_interrupt_v2.slcs").is_file():
        from crossgauge.contact.search import Y_TAPING_CENTRED, rail_surface
        from crossgauge.geometry import load_crossing
        from crossgauge.profiles import read_profile

        surf = rail_surface(load_crossing(tb / "profiles" / "uk_interrupt_v2.slcs"))
        # CONTACT's two_patches: s = 160 mm, Y_WS = 3.52 mm, its normal forces' vertical sum
        cases.append(("CONTACT two_patches, 10.4 kN", dict(
            rail=surf, wheel=read_profile(tb / "profiles" / "MBench_S1002_v3.prw"), x_mm=160.0,
            y_mm=3.52 - surf.y_offset - Y_TAPING_CENTRED, e_modulus=2 * 82000.0 * 1.28, poisson=0.28,
            load_n=6171 * math.cos(0.05) + 4791 * math.cos(0.7644))))
    print("one contact   method  s/contact  patches in contact: N (N) and maximum pressure (MPa)")
    for name, kw in cases:
        for m in METHODS:
            ts = []
            for _ in range(3):
                t0 = time.perf_counter()
                q = quasistatic_contact(normal=m, **kw)
                ts.append(time.perf_counter() - t0)
            loaded = [f"{p.part} {n:.0f} N {p0:.0f} MPa" for p, n, p0 in zip(q.points, q.normal_force, q.p0) if n > 0]
            print(f"{name:30s} {m:6s} {sorted(ts)[1]:6.2f}  {'; '.join(loaded)}")


if __name__ == "__main__":
    main()
    one_contacts()
