"""The predicted fatigue area over a fleet of measured wheel profiles (the CONTACT test bank's
MiniProf wheels) beside the default population, and the issue's bar on it.

    python bench/bench_fleet.py [--fleet all|in-service] [--wheels 200] [--workers 2]
                                [--seed 0] [--crossing optimisation/ref.json] [--no-default]

The test bank is read from ../shared/data/contact-testbank (or $CROSSGAUGE_TESTBANK); the
bench says so and stops when it is absent (its files are not part of the project).
Fleets: "all", every test-bank wheel that has a flange and a tread (Car7216/7358/7422/
7813_0001r, avg_wheel, left-/right-wheel-v1-pre-dry, whl_left_iter288/795; the bank's
README calls them "measured and wear-simulated"); "in-service", the first seven
(whl_left_iter288/795 left out: their names read as iterations of a wear simulation).
Equal shares: no survey says how common each is. Prints, and asserts nothing:
- per wheel: its flange (Sd/Sh/qR, mm) and its own `simulate` case (centred, 140 km/h,
  ideal track, as `crossgauge simulate`): nose landing, impact (the nose contact at the
  acceleration peak) and the maximum nose pressure with its contact x, mm from TP;
- the fleet's population (the default spreads of speed, lateral position and random track,
  seed --seed): fatigue area (50 %), its length, 80 % range, each wheel's impacts, the
  population's maximum nose pressure, and whether the area holds the reference design's
  simulated maximum nose pressure (new S1002, centred, 140 km/h);
- the same for the default population (25 % S1002, 75 % HIT stand-in) unless --no-default.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from _machine import load, versions  # noqa: E402  (bench/ is the script's folder)

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

FLEETS = {"in-service": ["Car7216_0001r", "Car7358_0001r", "Car7422_0001r", "Car7813_0001r", "avg_wheel",
                         "left-wheel-v1-pre-dry", "right-wheel-v1-pre-dry"]}
FLEETS["all"] = FLEETS["in-service"] + ["whl_left_iter288", "whl_left_iter795"]


def _report(title, crossing, pop, workers, ref_x):
    import numpy as np

    from crossgauge.impacts import fatigue
    from crossgauge.impacts.population import run_population
    from crossgauge.impacts.predict import impact_locations

    t = time.perf_counter()
    ps = run_population(crossing, pop, workers=workers, signals=False)
    dt = time.perf_counter() - t
    x = impact_locations(ps)
    lo, hi = fatigue.fatigue_area(x, 0.5)
    l8, h8 = fatigue.fatigue_area(x, 0.8)
    k = int(np.argmax([p.max_nose_pressure_mpa for p in ps]))
    print(f"{title}: {len(ps)} passages in {dt:.1f} s; fatigue area (50 %) {lo:.0f}-{hi:.0f} mm ({hi - lo:.0f} mm), "
          f"80 % {l8:.0f}-{h8:.0f} mm; highest nose pressure {ps[k].max_nose_pressure_mpa:.0f} MPa at "
          f"{ps[k].max_nose_pressure_x_mm:.0f} mm ({ps[k].wheel}); the reference's {ref_x:.0f} mm "
          f"{'INSIDE' if lo <= ref_x <= hi else 'outside'} the area")
    for name in sorted({p.wheel for p in ps}):
        sel = [i for i, p in enumerate(ps) if p.wheel == name]
        xi = x[sel]
        mx = np.array([ps[i].max_nose_pressure_x_mm for i in sel])
        print(f"    {name:24s} {len(sel):3d} wheels: impacts median {np.median(xi):.0f} mm "
              f"({xi.min():.0f}-{xi.max():.0f}), their maximum nose pressure median at {np.median(mx):.0f} mm")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fleet", choices=sorted(FLEETS), default="all")
    ap.add_argument("--wheels", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--crossing", default=str(ROOT / "optimisation" / "ref.json"))
    ap.add_argument("--no-default", action="store_true", help="skip the default population")
    a = ap.parse_args()
    env = os.environ.get("CROSSGAUGE_TESTBANK")
    bank = (Path(env) if env else ROOT.parent / "shared" / "data" / "contact-testbank") / "profiles"
    if not bank.is_dir():
        print(f"CONTACT test bank not found at {bank} (set CROSSGAUGE_TESTBANK): nothing to measure")
        return

    from crossgauge.geometry import load_crossing
    from crossgauge.impacts.population import Population, measured_wheel, run_population
    from crossgauge.impacts.predict import impact_locations
    from crossgauge.profiles.wheels import flange_parameters

    print(versions("numba", "scipy"))
    print(load())
    crossing = load_crossing(a.crossing)
    files = [str(bank / f"{n}.whl") for n in FLEETS[a.fleet]]
    print(f"crossing {crossing.name}; fleet {a.fleet}: {len(files)} test-bank wheels, equal shares")
    ref_x = None
    for entry in ["S1002", "HIT-standin", *files]:
        one = Population(n_wheels=1, wheel_profiles=(entry,), speed_kmh=140.0, speed_sd_kmh=0.0,
                         speed_range_kmh=(140.0, 140.0), lateral_sd_mm=0.0, lateral_max_mm=0.0, track="none")
        p = run_population(crossing, one, signals=False)[0]
        fp = flange_parameters(measured_wheel(entry))
        ref_x = p.max_nose_pressure_x_mm if entry == "S1002" else ref_x
        print(f"    {p.wheel:24s} Sd/Sh/qR {fp['sd_mm']:.1f}/{fp['sh_mm']:.1f}/{fp['qr_mm']:.1f} mm; alone at 140 km/h: "
              f"lands {p.nose_landing_x_mm:.0f} mm, impact {impact_locations([p])[0]:.0f} mm, maximum nose pressure "
              f"{p.max_nose_pressure_mpa:.0f} MPa at {p.max_nose_pressure_x_mm:.0f} mm")
    _report(f"fleet {a.fleet} (seed {a.seed})", crossing, Population(n_wheels=a.wheels, seed=a.seed, wheel_profiles=tuple(files)),
            a.workers, ref_x)
    if not a.no_default:
        _report(f"default population (seed {a.seed})", crossing, Population(n_wheels=a.wheels, seed=a.seed), a.workers, ref_x)
    print(load())


if __name__ == "__main__":
    main()
