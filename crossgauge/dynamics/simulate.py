"""`simulate`: one wheelset passage over a crossing → time series (`SimulationResult`).

Boundary units: mm, N, MPa, s outside; SI inside the model (crossgauge.dynamics.model).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from crossgauge._io import cache_dir
from crossgauge.dynamics.irregularities import rail_offsets, resolve_irregularities
from crossgauge.dynamics.model import PATCH_NAMES, Model, PreparedTable
from crossgauge.dynamics.scenario import Scenario, load_scenario

__all__ = ["SimulationResult", "simulate", "crossing_tables", "CACHE_DIR"]

CACHE_DIR = cache_dir() / "tables"  # $CROSSGAUGE_CACHE/tables, see crossgauge._io.cache_dir


@dataclass
class SimulationResult:
    """Time series of one passage; T samples (every time step), 3 patch columns
    (`patch_names`: wing rail, nose, opposite stock rail).

    t : (T,) s.  x_mm : (T,) axle position from TP, mm.
    normal_force_n, fx_n, fy_n : (T, 3) N (creep forces on the wheel, contact frame).
    xi, eta : (T, 3) creepages (-).  phi_per_mm : (T, 3) spin creepage, 1/mm.
    a_mm, b_mm : (T, 3) Hertz semi-axes (rolling, lateral), mm (0 out of contact).
    pressure_mpa : (T, 3) S = 3N/(2πab), MPa.  wear_n : (T, 3) W = |Fx ξ| + |Fy η|, N.
    gamma_rad, y_rail_mm, x_contact_mm, s_wheel_mm : (T, 3) contact geometry.
    in_contact, hertz_valid : (T, 3) bool.
    wheel_z_mm : (T,) crossing-wheel axle height above r0 (the wheel's vertical path), mm.
    opposite_wheel_z_mm, rail_z_mm, sleeper_z_mm : (T,) mm.
    lateral_mm : (T,) wheelset lateral displacement (crossing frame +y), mm.
    yaw_rad, spin_rad_s : (T,).  lateral_force_n : (T,) total lateral contact force, N.
    meta : dict (scenario, speed_kmh, dt_s, table keys, run time, irregularities).
    """

    t: np.ndarray
    x_mm: np.ndarray
    normal_force_n: np.ndarray
    fx_n: np.ndarray
    fy_n: np.ndarray
    xi: np.ndarray
    eta: np.ndarray
    phi_per_mm: np.ndarray
    a_mm: np.ndarray
    b_mm: np.ndarray
    pressure_mpa: np.ndarray
    wear_n: np.ndarray
    gamma_rad: np.ndarray
    y_rail_mm: np.ndarray
    x_contact_mm: np.ndarray
    s_wheel_mm: np.ndarray
    in_contact: np.ndarray
    hertz_valid: np.ndarray
    wheel_z_mm: np.ndarray
    opposite_wheel_z_mm: np.ndarray
    rail_z_mm: np.ndarray
    sleeper_z_mm: np.ndarray
    lateral_mm: np.ndarray
    yaw_rad: np.ndarray
    spin_rad_s: np.ndarray
    lateral_force_n: np.ndarray
    patch_names: tuple = PATCH_NAMES
    meta: dict = field(default_factory=dict)


def _wheel_name(wheel) -> str:
    if isinstance(wheel, str):
        return wheel.strip()
    return str(getattr(wheel, "name", "") or "wheel")


def crossing_tables(crossing, wheel, sc: Scenario, cache_dir=CACHE_DIR, progress=None,
                    x_range_mm=None):
    """(crossing table, plain stock-rail table) for the wheel, cached as .npz in
    cache_dir keyed by crossing.hash + wheel + grids (x over crossing.x_extent). For
    a slice set the x grid is cut to x_range_mm = (lo, hi) if given: a measured set may
    span 125 m (the UK benchmark does) of which a passage needs a few metres. A design's
    extent is the crossing itself (a few metres) and is always kept whole, so its table
    (and cache key) does not depend on the run."""
    from crossgauge.contact.tables import (build_contact_table, cached_table, plain_rail_key, plain_rail_table,
                                           table_cache_key)

    sliced = crossing.kind != "parametric"  # geometry.Crossing
    x0, x1 = crossing.x_extent
    if x_range_mm is not None and sliced:
        x0, x1 = max(x0, float(x_range_mm[0])), min(x1, float(x_range_mm[1]))
        if x1 <= x0:
            from crossgauge.dynamics.scenario import ScenarioError
            raise ScenarioError(f"the run [{x_range_mm[0]:.0f}, {x_range_mm[1]:.0f}] mm does not overlap "
                                f"the crossing's extent {crossing.x_extent}: check start_x_mm/end_x_mm")
    xg = np.arange(math.ceil(x0), math.floor(x1) + 1e-9, sc.table_dx)
    yg = np.arange(sc.table_y_min, sc.table_y_max + 1e-9, sc.table_dy)
    r0 = sc.r0 * 1000.0
    wname = _wheel_name(wheel)
    cache = Path(cache_dir)
    # slice-set tables changed meaning (frame from the set's gauge line, nose slot by the
    # part at the gauge line): a version tag keeps older cached files from being reused;
    # design keys are unchanged (their tables are identical), so caches stay valid
    nm = sc.normal_contact
    own = None if isinstance(wheel, str) else wheel  # a Profile or file: keyed by its points
    key_c = table_cache_key(crossing.hash, wname, xg, yg, r0, 2, ("slices/2" if sliced else "") + nm, wheel=own)
    key_p = table_cache_key(plain_rail_key("54E1", 1 / 40), wname, np.array([0.0]), yg, r0, 1, nm, wheel=own)
    return (cached_table(cache, key_c, lambda: build_contact_table(crossing, wheel, xg, yg, r0=r0,
                                                                   progress=progress, normal=nm)),
            cached_table(cache, key_p, lambda: plain_rail_table("54E1", wheel, y_grid=yg, r0=r0, normal=nm)))


#: mm, the crossing table reaches this far beyond the run (the contact lies up to
#: xi_max = 60 mm ahead of the axle; the table is clamped at its ends).
_TABLE_MARGIN_MM = 200.0


def run_range_mm(sc: Scenario, irregularity=None, start_x_mm=None, end_x_mm=None):
    """(start, end) axle x (mm) of a run: the scenario's, started `lead_in` before the
    first irregularity."""
    irrs = resolve_irregularities(irregularity)
    start = sc.start_x * 1000.0 if start_x_mm is None else float(start_x_mm)
    if irrs and start_x_mm is None:
        start = min(start, min(i.x_start_mm for i in irrs) - sc.lead_in * 1000.0)
    end = sc.end_x * 1000.0 if end_x_mm is None else float(end_x_mm)
    return start, end


def run_model(sc: Scenario, table, opp_table, irregularity=None, start_x_mm=None,
              end_x_mm=None, progress=None, state0=None) -> SimulationResult:
    """Integrate the model over [start, end] with given tables (ContactTable-like);
    the lower-level entry used by `simulate` and the validation tests."""
    t_run = time.perf_counter()
    irrs = resolve_irregularities(irregularity)
    start, end = run_range_mm(sc, irrs, start_x_mm, end_x_mm)
    V = sc.speed
    n = max(1, int(round((end - start) / 1000.0 / V / sc.dt)))
    pc = table if isinstance(table, PreparedTable) else PreparedTable(table, sc.e_modulus, sc.poisson, sc.creep_patch)
    po = (opp_table if isinstance(opp_table, PreparedTable)
          else PreparedTable(opp_table, sc.e_modulus, sc.poisson, sc.creep_patch))
    model = Model(sc, pc, po)
    k = np.arange(2 * n + 1)
    x_stage = start + 1000.0 * V * sc.dt * 0.5 * k  # mm
    off = rail_offsets(irrs, x_stage)
    if state0 is None:
        state0 = model.static_state(start, off["dy_cross"][0], off["dy_stock"][0],
                                    off["dz_cross"][0], off["dz_stock"][0])
    S, R, f_lat = model.run(x_stage, off, state0, n, progress=progress)
    T = n + 1
    P = R.shape[1]
    if P < 3:  # analytic single-patch tables: pad to the three named columns
        pad = np.zeros((T, 3 - P, 15))
        R = np.concatenate([R[:, :P - 1], pad, R[:, P - 1:]], axis=1)
    N = R[:, :, 0]
    a_mm = R[:, :, 6] * 1e3
    b_mm = R[:, :, 7] * 1e3
    inc = N > 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        S_mpa = np.where(inc, 3.0 * N / (2.0 * np.pi * a_mm * b_mm), 0.0)
    wear = np.abs(R[:, :, 1] * R[:, :, 3]) + np.abs(R[:, :, 2] * R[:, :, 4])
    t = np.arange(T) * sc.dt
    res = SimulationResult(
        t=t, x_mm=start + 1000.0 * V * t,
        normal_force_n=N, fx_n=R[:, :, 1], fy_n=R[:, :, 2], xi=R[:, :, 3], eta=R[:, :, 4],
        phi_per_mm=R[:, :, 5] * 1e-3, a_mm=a_mm, b_mm=b_mm, pressure_mpa=S_mpa, wear_n=wear,
        gamma_rad=R[:, :, 8], y_rail_mm=R[:, :, 10], x_contact_mm=R[:, :, 11],
        s_wheel_mm=R[:, :, 12], in_contact=inc, hertz_valid=inc & (R[:, :, 14] >= 0.5),
        wheel_z_mm=S[:, 0] * 1e3, opposite_wheel_z_mm=S[:, 1] * 1e3, rail_z_mm=S[:, 4] * 1e3,
        sleeper_z_mm=S[:, 6] * 1e3, lateral_mm=S[:, 8] * 1e3, yaw_rad=S[:, 9],
        spin_rad_s=S[:, 20], lateral_force_n=f_lat,
        meta={"scenario": sc.name, "scenario_file": sc.source, "speed_kmh": sc.speed * 3.6,
              "dt_s": sc.dt, "n_steps": n, "start_x_mm": start, "end_x_mm": end,
              "creep_model": sc.creep_model, "creep_patch": sc.creep_patch, "friction": sc.mu,
              "irregularities": [i.name for i in irrs],
              "crossing_table": pc.meta.get("key", ""), "crossing": pc.meta.get("crossing", ""),
              "wheel": pc.meta.get("wheel", ""),
              "normal_contact": (pc.meta.get("normal") or {}).get("method", "hertz"),
              "run_s": round(time.perf_counter() - t_run, 3)},
    )
    return res


#: N, a contact carrying more than this counts for the profile-end check (as damage's
#: min_force_n default: numerical grazing is not a contact)
_END_CHECK_FORCE_N = 500.0


def _check_profile_ends(res, wheel) -> None:
    """A loaded contact at the end of the wheel profile's data is an error naming the
    profile (Profile.require_inside_data), not a force: the real wheel goes on beyond it.
    Checked on the passage (a table may hold such cells at lateral positions no run
    visits). Margin: one lateral search step plus one resampling step (Wheel.s_max can sit
    that far inside the data and contact S is clipped to it)."""
    from crossgauge.contact.search import as_wheel

    w = as_wheel(wheel) if not hasattr(wheel, "s_min") else wheel
    loaded = res.normal_force_n > _END_CHECK_FORCE_N
    if not loaded.any():
        return
    s = np.where(loaded, res.s_wheel_mm, np.nan)
    names = ("wing-rail", "nose", "stock-rail")
    for p in range(s.shape[1]):
        k = np.nonzero(np.isfinite(s[:, p]) & ((s[:, p] <= w.s_min + 0.3) | (s[:, p] >= w.s_max - 0.3)))[0]
        if k.size:
            w.profile.require_inside_data(s[k[0], p], margin_mm=0.3,
                                          what=f"{names[min(p, 2)]} contact at axle x = {res.x_mm[k[0]]:.0f} mm")


def simulate(crossing, wheel, speed_kmh: float = 140.0, scenario=None, irregularity=None,
             table=None, progress=None) -> SimulationResult:
    """Simulate one wheelset passage over `crossing` in the main facing direction.

    crossing : a crossing from crossgauge.geometry.load_crossing (needs .hash, .x_extent).
    wheel : wheel profile name ("S1002", "HIT-standin") or Profile.
    speed_kmh : km/h (overrides the scenario's speed).
    scenario : None (simulation/virm-140.toml), a TOML path, or a Scenario.
    irregularity : None, "irr_1", "irr_2", a CSV path, an Irregularity or a list.
    table : a ContactTable for the crossing wheel (built and cached if None), or a pair
        (crossing table, opposite stock-rail table).
    progress : optional callable(done, total) for the table build and the time steps.
    Returns a SimulationResult (units in its field names).
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if speed_kmh is not None:
        if not (isinstance(speed_kmh, (int, float)) and 0.0 < speed_kmh <= 400.0):
            from crossgauge.dynamics.scenario import ScenarioError
            raise ScenarioError(f"speed_kmh = {speed_kmh!r}: give a speed in (0, 400] km/h")
        sc = sc.with_(speed=float(speed_kmh) / 3.6)
    opp = None
    if isinstance(table, (tuple, list)):
        table, opp = table
    if table is None or opp is None:
        lo, hi = run_range_mm(sc, irregularity)
        tc, tp = crossing_tables(crossing, wheel, sc, progress=progress,
                                 x_range_mm=(lo - _TABLE_MARGIN_MM, hi + _TABLE_MARGIN_MM))
        table = table if table is not None else tc
        opp = opp if opp is not None else tp
    res = run_model(sc, table, opp, irregularity=irregularity, progress=progress)
    _check_profile_ends(res, wheel)
    res.meta["crossing_hash"] = getattr(crossing, "hash", "")
    res.meta["wheel"] = _wheel_name(wheel)
    return res
