"""A population of passing wheels and its passages over one crossing.

`Population` draws, from a seed, the wheels of a day of traffic: a wheel profile (wear),
a speed and a lateral position each. `run_population(crossing, population)` runs
`crossgauge.dynamics.simulate` for every wheel and returns one `Passage` per wheel: the
wheel's x and time, the crossing's vertical acceleration and the true impact location.

Wear: a worn wheel is F_w(S) = (1 − w) F_S1002(S) + w F_HIT(S), the wear fraction w in
[0, 1] on the path from a new S1002 (w = 0) to the HIT stand-in (w = 1: a 1.8 mm hollow
tread and a 2 mm thinner flange, crossgauge.profiles.wheels). The tread hollows and the
flange thins gradually as a wheel wears, so the intermediate profiles are what a fleet
between two reprofilings runs on. Each wear level is one profile and one contact table
(~2-6 s to build, cached per crossing and wheel), so the population uses a few levels.

Measured wheels: instead of the blend, a population can run over a fleet of wheel
profiles (`wheel_profiles`: MiniProf .whl, SIMPACK .prw or s_mm,f_mm CSV files, or the
names S1002 / HIT-standin; `measured_wheel`), each profile one wear class with its share
(`wheel_weights`, default equal) and its own contact table. A profile is refused (a
one-line CrossgaugeError) when it cannot be read or has no flange and tread to roll on;
a contact at the end of its data during a passage is refused by simulate
(ProfileEndError: the data stops where the real wheel goes on), never extended.

Lateral position: the wheelset's lateral offset from its centred position on the track,
made by shifting both rails by −offset over the whole run (a lateral Irregularity of
"both" rails, constant, so the run starts in equilibrium there): the primary lateral
spring (2 × 3.88 MN/m) holds the wheelset to the bogie and the rails move under it, so
relative to the crossing the wheelset sits at about +offset (the passage records where it
actually is: `lateral_mm`). This stands in for the spread of lateral positions a real
wheelset arrives with (hunting, track alignment, curving before the turnout); the model
has no lateral track flexibility (dynamics/model.py).

Track irregularities: each passage runs over its own random track (`track`, default
"german-low": the German low-disturbance spectra, crossgauge.dynamics.track_spectra),
vertical profile and cross level (so the crossing-side and the stock rail differ) and
alignment of both rails, wavelengths 1-70 m, seeded by the population's seed and the
wheel's index. The run then starts `track_run_in_mm` before TP, the irregularity faded
in over its first `track_fade_mm`, and goes on through the crossing (the crossing lies in
the same track). This is what makes the wheel arrive at the nose with the vertical and
lateral motion of a real passage rather than at rest on an ideal track. The model's
bogie frame stays on the nominal centre line (dynamics/model.py), so the long alignment
waves, which a real bogie follows, shift the wheelset against the rails nearly in full:
an upper bound of their part. track="none" gives the ideal track (the run from the
scenario's start_x_mm, as before).

Crossing acceleration: the model's crossing body (wing rails and nose as one mass, state
zr0 of dynamics/model.py; `SimulationResult.rail_z_mm`) is what an accelerometer on the
nose measures. Its vertical acceleration (m/s²) is the second central difference of the
recorded rail-body height over the time step (RK4 positions are fourth-order accurate, so
the difference's error is (2π f dt)²/12 of the signal: 0.13 % at 1 kHz, dt = 2e-5 s);
tests/test_impacts_population.py checks it against Newton's law on the rail body
(contact, pad and gravity forces). It moves with the wheel (the model's moving track),
i.e. it is the response of the crossing under the wheel, not at a fixed sensor point.

Impact: as ESAH-M locates it (the paper, section 2: speed and sensor position give each
wheel's place at every instant, and its maximum acceleration marks the impact), the true
impact location of a passage is the wheel's axle x (mm from TP) at the maximum |vertical
acceleration| of the crossing from the wheel's landing on the nose (the first instant
the nose carries more than 500 N, damage's contact threshold) to the end of `window_mm`
(default from TP − 500 mm to the end of the run). Starting at the landing keeps the
nose impact apart from an earlier wing-rail impact: worn (hollow) wheels hit the raised
wing rail some 600-700 mm before TP as hard as the nose (1000 m/s² on the reference
design), and on a battered nose the ringing of that impact can outlast the softer nose
impact. A wheel that never loads the nose in the window takes the window's maximum and
`nose_landing_x_mm` None. The nose contact point's x at the impact and the passage's
maximum nose pressure (as crossgauge.damage reports it) are kept beside it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from crossgauge.dynamics.track_spectra import TRACK_SPECTRA
from crossgauge.errors import CrossgaugeError

__all__ = ["Population", "WheelSpec", "Passage", "run_population", "wheel_for_wear",
           "measured_wheel", "wheel_profile_paths", "crossing_acceleration", "DEFAULT_WINDOW_MM"]

#: mm from TP, the axle range searched for a wheel's impact (module docstring): from
#: 500 mm before TP (no wheel lands on the nose before its tip at TP) to the end of the run.
DEFAULT_WINDOW_MM = (-500.0, math.inf)
#: mm, a random track goes on this far beyond the run's end (the crossing table's margin).
_TRACK_BEYOND_RUN_MM = 200.0
#: N, a nose contact carrying more than this counts as the landing (damage.evaluate's
#: min_force_n: numerical grazing is not a contact).
LANDING_FORCE_N = 500.0


@dataclass(frozen=True)
class WheelSpec:
    """One wheel of a population: index (its place in the population), label (profile
    name), wear (0 new S1002 … 1 HIT stand-in; None for a wheel_profiles wheel),
    speed_kmh (km/h), lateral_offset_mm (mm, crossing frame +y towards the main wing
    rail), traffic ("passenger" or "freight": which speed class it was drawn from),
    track_seed (the seed of its track irregularity, None on the ideal track), profile
    (the wheel_profiles entry it was drawn from, None for a wear level)."""

    index: int
    label: str
    wear: float
    speed_kmh: float
    lateral_offset_mm: float
    traffic: str = "passenger"
    track_seed: tuple | None = None
    profile: str | None = None


#: mm, the wheelset's lateral play from its centred position to flange contact: a new
#: S1002 wheelset (EN 13715, back-to-back 1360 mm) on 54E1 at the nominal 1435 mm gauge
#: touches the gauge face at +7 mm (crossgauge.contact.search: the flange sits 6.3 mm
#: from the gauge line when centred; the HIT stand-in's thinner flange has 2 mm more).
#: The lateral offsets are truncated here: beyond it the wheelset runs on its flange.
LATERAL_PLAY_MM = 7.0
#: the paper's wheel weights (section 4, eq. 10): "the HIT profile ... is more commonly
#: used than the s1002 profile", w = [0.25, 0.75]; read as the traffic's share of each.
PAPER_WEAR_WEIGHTS = (0.25, 0.75)


@dataclass(frozen=True)
class Population:
    """A seeded, deterministic population of passing wheels (same seed, same wheels):
    a day of traffic in the facing direction over the main route of the paper's Dutch
    1:15 crossing (README "Predicted fatigue area", the sources of each spread).

    n_wheels : number of wheel passages.
    wear_levels, wear_weights : wear fractions (0 = new S1002, 1 = HIT stand-in; module
        docstring) and the share of wheels at each (None: equal). Default: the paper's
        two wheels, 25 % new S1002 and 75 % HIT (PAPER_WEAR_WEIGHTS: HIT "more commonly
        used"; the paper gives no finer wear distribution). Intermediate levels (e.g.
        0, 0.5, 1) stand for wheels between reprofilings, one contact table each.
    speed_kmh, speed_sd_kmh, speed_range_kmh : km/h, the passenger trains' speeds, a
        normal truncated to the range. 130 km/h: the paper's instrumented 1:15 crossings
        were passed at 130 km/h (its Figures 8 and 9); the range's top is the 140 km/h line
        speed of the paper's simulations (Dutch main lines run at 130-140 km/h; VIRM, the
        paper's vehicle, rarely above 140 in service); its foot 100 km/h stands for trains
        braking for or leaving a station near the turnout. 10 km/h sd CHOSEN: the range is
        given, not its distribution; -3 to +1 sd of the mean.
    freight_share, freight_speed_kmh, freight_speed_sd_kmh, freight_speed_range_kmh :
        share of the wheels in freight trains (0-1) and their speeds (km/h): 80 ± 10 km/h
        in 60-100 km/h (CHOSEN: usual freight speeds on a mixed line, not sourced). Default
        share 0: the scenario's vehicle is the VIRM (89 kN wheel load, 907 kg unsprung), so
        a freight wheel would be a VIRM wheel at a freight speed; on a mixed line (e.g. two
        freight trains among 14 an hour in ProRail's 2010 ETMET test, Global Railway
        Review, 15 Feb 2011) give the share and a freight scenario's loads.
    lateral_sd_mm, lateral_max_mm : mm, normal spread of the lateral offset, truncated at
        ±lateral_max_mm. Default ±7 mm, LATERAL_PLAY_MM (flange contact bounds it), and
        sd 3.5 mm, half of it, CHOSEN: the lateral position at the nose varies with the
        wheelset's hunting and the track's alignment before the turnout (Liu & Markine
        2020, Sensors 20(8) 2278: hunting widens a Dutch crossing's impact area), by
        "several mm" in turnout simulations that sample it (Pålsson & Nielsen 2012,
        Vehicle System Dynamics 50(1) 43-58; Pålsson 2015, VSD 53(2) 274-301; not
        re-checked: their texts could not be opened here); the paper's own lateral
        robustness case is a 5 mm rail misalignment (irr_2). No measured distribution of
        the position at a crossing was found, so the sd fills the play (95 % inside).
    wheel_profiles, wheel_weights : instead of the wear levels, a fleet of wheel profiles
        (file paths as str, or S1002 / HIT-standin; module docstring), one class each,
        and their shares (None: equal). Given, wear_levels and wear_weights are unused
        (set to () and None). No default fleet: no survey of the paper's traffic's
        wheels is published, so which measured wheels stand for it is the user's choice.
    seed : the random seed (numpy default_rng).
    track : "german-low" (default), "german-high" or "none": the spectrum of each
        passage's random track irregularity (module docstring). Low disturbance: the
        spectra's level for well-kept main lines, as the paper's 140 km/h Dutch main
        line; it is the published level, not fitted to any fatigue area.
    track_wavelengths_m : (shortest, longest) m, the band realised. 1-70 m: the D1 to D3
        bands of EN 13848-1 (3-25, 25-70 m) and the short waves down to 1 m (P2
        excitation); shorter ones are the rail's own roughness, not the track's.
    track_run_in_mm, track_fade_mm : mm, the run starts run_in before TP with the
        irregularity faded in over fade (a raised cosine). 10 m with a 4 m fade: at 140
        km/h the 6 m after the fade are 0.15 s, 1.5 periods of the wheelset's lateral
        mode (~10 Hz) and 6 of its vertical motion on the track (60-100 Hz); CHOSEN for
        the cost (a run's cost grows with its length: 200 passages within a minute on
        two cores). Measured: 15 m with a 5 m fade gives the reference design's fatigue
        area within 1 mm of it (348.3-377.8 against 348.6-377.6 mm, seed 0).
    """

    n_wheels: int = 200
    wear_levels: tuple = (0.0, 1.0)
    wear_weights: tuple | None = PAPER_WEAR_WEIGHTS
    speed_kmh: float = 130.0
    speed_sd_kmh: float = 10.0
    speed_range_kmh: tuple = (100.0, 140.0)
    lateral_sd_mm: float = 3.5
    lateral_max_mm: float = LATERAL_PLAY_MM
    seed: int = 0
    freight_share: float = 0.0
    freight_speed_kmh: float = 80.0
    freight_speed_sd_kmh: float = 10.0
    freight_speed_range_kmh: tuple = (60.0, 100.0)
    track: str = "german-low"
    track_wavelengths_m: tuple = (1.0, 70.0)
    track_run_in_mm: float = 10000.0
    track_fade_mm: float = 4000.0
    wheel_profiles: tuple = ()
    wheel_weights: tuple | None = None

    def __post_init__(self):
        if self.wheel_profiles:  # a fleet replaces the wear levels
            object.__setattr__(self, "wheel_profiles", tuple(str(w) for w in self.wheel_profiles))
            object.__setattr__(self, "wear_levels", ())
            object.__setattr__(self, "wear_weights", None)
        # the fleet's problem is reported first
        bad = self._fleet_problem() if self.wheel_profiles or self.wheel_weights is not None else None
        bad = bad or self._spread_problem()
        if bad:
            raise CrossgaugeError(f"population: {bad}")

    def _spread_problem(self) -> str | None:
        """What is wrong with the counts, wear levels, speeds, spreads and track (None:
        nothing)."""
        bad = None
        if not (isinstance(self.n_wheels, int) and self.n_wheels >= 1):
            bad = f"n_wheels = {self.n_wheels!r}: give a positive whole number of wheels"
        elif not self.wheel_profiles and (not self.wear_levels
                                          or not all(0.0 <= float(w) <= 1.0 for w in self.wear_levels)):
            bad = f"wear_levels = {self.wear_levels!r}: give wear fractions from 0 (new S1002) to 1 (HIT stand-in)"
        elif self.wear_weights is not None and (len(self.wear_weights) != len(self.wear_levels)
                                                or min(self.wear_weights) < 0 or sum(self.wear_weights) <= 0):
            bad = (f"wear_weights {self.wear_weights!r} for wear_levels {self.wear_levels!r}: give one "
                   "non-negative weight per wear level, not all zero (None: equal)")
        elif not (0.0 < self.speed_range_kmh[0] <= self.speed_kmh <= self.speed_range_kmh[1] <= 400.0):
            bad = (f"speed {self.speed_kmh:g} km/h in range {self.speed_range_kmh}: give a mean speed "
                   f"inside a range within (0, 400] km/h")
        elif not 0.0 <= self.freight_share <= 1.0:
            bad = f"freight_share = {self.freight_share!r}: give a share of the wheels from 0 to 1"
        elif self.freight_share > 0 and not (0.0 < self.freight_speed_range_kmh[0] <= self.freight_speed_kmh
                                             <= self.freight_speed_range_kmh[1] <= 400.0):
            bad = (f"freight speed {self.freight_speed_kmh:g} km/h in range {self.freight_speed_range_kmh}: "
                   "give a mean speed inside a range within (0, 400] km/h")
        elif (self.speed_sd_kmh < 0 or self.freight_speed_sd_kmh < 0 or self.lateral_sd_mm < 0
              or not 0 <= self.lateral_max_mm <= 10.0):
            bad = "spreads: give non-negative standard deviations and a lateral limit of 0-10 mm"
        elif self.track != "none" and self.track not in TRACK_SPECTRA:
            bad = f"track = {self.track!r}: use one of {', '.join(TRACK_SPECTRA)} or none"
        elif self.track != "none" and not (0.0 < self.track_wavelengths_m[0] < self.track_wavelengths_m[1]):
            bad = f"track_wavelengths_m = {self.track_wavelengths_m!r}: give (shortest, longest) in m, 0 < shortest < longest"
        elif self.track != "none" and not 0.0 <= self.track_fade_mm < self.track_run_in_mm:
            bad = (f"track_run_in_mm {self.track_run_in_mm:g}, track_fade_mm {self.track_fade_mm:g}: give a "
                   "run-in longer than its fade-in")
        return bad

    def _fleet_problem(self) -> str | None:
        """What is wrong with wheel_profiles / wheel_weights (None: nothing); reads and
        checks every profile (measured_wheel) so that a bad one is refused before any
        passage."""
        if not self.wheel_profiles:
            return "wheel_weights without wheel_profiles: give the profiles they weigh"
        for w in self.wheel_profiles:
            measured_wheel(w)
        labels = [_profile_label(w) for w in self.wheel_profiles]
        dup = next((n for n in labels if labels.count(n) > 1), None)
        if dup is not None:
            return f"two wheel profiles are named {dup!r}: give each wheel profile once, under its own file name"
        w = self.wheel_weights
        if w is not None and (len(w) != len(self.wheel_profiles) or min(w) < 0 or sum(w) <= 0):
            return (f"wheel_weights {w!r} for {len(self.wheel_profiles)} wheel profiles: give one "
                    "non-negative weight per profile, not all zero (None: equal)")
        return None

    def wheels(self) -> list[WheelSpec]:
        """The population's wheels, in order (deterministic for the seed)."""
        rng = np.random.default_rng(self.seed)
        n = self.n_wheels
        if self.wheel_profiles:
            # equal shares given explicitly: choice then draws as with the paper's weights,
            # so the speeds and positions below are the default population's (same seed)
            w = np.ones(len(self.wheel_profiles)) if self.wheel_weights is None else np.asarray(self.wheel_weights, float)
            cls = rng.choice(len(self.wheel_profiles), size=n, p=w / w.sum())
            names = [_profile_label(f) for f in self.wheel_profiles]
            profile = [self.wheel_profiles[c] for c in cls]
            wear = [None] * n
            label = [names[c] for c in cls]
        else:
            levels = np.asarray(self.wear_levels, dtype=float)
            p = None if self.wear_weights is None else np.asarray(self.wear_weights, float) / sum(self.wear_weights)
            wear = [float(v) for v in levels[rng.choice(levels.size, size=n, p=p)]]
            profile = [None] * n
            label = [wear_label(v) for v in wear]
        lo, hi = self.speed_range_kmh
        speed = _truncated_normal(rng, self.speed_kmh, self.speed_sd_kmh, lo, hi, n)
        lat = _truncated_normal(rng, 0.0, self.lateral_sd_mm, -self.lateral_max_mm, self.lateral_max_mm, n)
        freight = np.zeros(n, dtype=bool)
        if self.freight_share > 0:  # drawn after the rest: share 0 leaves the draws above as they were
            freight = rng.random(n) < self.freight_share
            flo, fhi = self.freight_speed_range_kmh
            speed[freight] = _truncated_normal(rng, self.freight_speed_kmh, self.freight_speed_sd_kmh,
                                               flo, fhi, int(freight.sum()))
        # each wheel's track seed from (seed, index): the draws above stay as they were
        return [WheelSpec(k, label[k], wear[k], round(float(speed[k]), 3),
                          round(float(lat[k]), 3), "freight" if freight[k] else "passenger",
                          None if self.track == "none" else (int(self.seed), k), profile[k]) for k in range(n)]

    def track_irregularities(self, spec: WheelSpec, sc) -> list:
        """The wheel's random track over the run of scenario sc (module docstring)."""
        if spec.track_seed is None or self.track == "none":
            return []
        from crossgauge.dynamics.track_spectra import random_track

        # on beyond the run's end: the contact lies up to 60 mm ahead of the axle, and the
        # track must not end under it
        return random_track(self.track, spec.track_seed, -float(self.track_run_in_mm),
                            sc.end_x * 1000.0 + _TRACK_BEYOND_RUN_MM, self.track_wavelengths_m, self.track_fade_mm)

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


def _truncated_normal(rng, mean, sd, lo, hi, n):
    """n draws of a normal(mean, sd) truncated to [lo, hi] (redrawn outside it)."""
    if sd == 0.0:
        return np.full(n, float(np.clip(mean, lo, hi)))
    out = rng.normal(mean, sd, n)
    bad = (out < lo) | (out > hi)
    while bad.any():  # a few rounds: the limits are >= 1 sd from the mean by default
        out[bad] = rng.normal(mean, sd, int(bad.sum()))
        bad = (out < lo) | (out > hi)
    return out


def wear_label(wear: float) -> str:
    """The profile name of a wear fraction: S1002, HIT-standin, or S1002-wear0.25."""
    if wear == 0.0:
        return "S1002"
    if wear == 1.0:
        return "HIT-standin"
    return f"S1002-wear{wear:.2f}"


#: suffixes of wheel profile files a folder given in wheel_profiles is searched for
#: (crossgauge.profiles.readers: MiniProf wheel, SIMPACK wheel); a CSV is taken when named.
WHEEL_PROFILE_SUFFIXES = (".whl", ".prw")
#: mm, the flange height Sh (crossgauge.profiles.wheels.flange_parameters) a wheel profile
#: must show to be rolled over a crossing. New S1002 has 28 mm and worn wheels more (the
#: test bank's whl_left_iter795: 35 mm); 20 mm, CHOSEN well below any wheel in service,
#: refuses a shape without a flange (a circle, a plane, a tread-only scan) and nothing else.
MIN_FLANGE_HEIGHT_MM = 20.0


def wheel_profile_paths(entries) -> tuple:
    """The wheel_profiles of files, folders (their .whl and .prw files, sorted by name)
    and the names S1002 / HIT-standin (CLI --wheel-profiles), as str."""
    from pathlib import Path

    from crossgauge.profiles.wheels import _NAMES

    out = []
    for e in entries:
        p = Path(e)
        if str(e).strip().lower() in _NAMES:
            out.append(str(e).strip())
        elif p.is_dir():
            found = sorted(f for f in p.iterdir() if f.is_file() and f.suffix.lower() in WHEEL_PROFILE_SUFFIXES)
            if not found:
                raise CrossgaugeError(f"wheel profiles: folder {p} holds no {' or '.join(WHEEL_PROFILE_SUFFIXES)} "
                                      "file: give wheel profile files or a folder of them")
            out += [str(f) for f in found]
        else:
            out.append(str(p))
    return tuple(out)


def _profile_label(entry: str) -> str:
    from pathlib import Path

    from crossgauge.profiles.wheels import _NAMES

    return _NAMES[entry.lower()]().name if entry.lower() in _NAMES else Path(entry).stem


def measured_wheel(entry: str):
    """The wheel Profile of a wheel_profiles entry (a file, or S1002 / HIT-standin),
    checked: it spans the taping line (wheel_profile) and has a flange of
    MIN_FLANGE_HEIGHT_MM or more on its flange side (S < 0). A file's profile is named by its file name and the first
    12 hex digits of the SHA-256 of its points, so that simulate's contact-table cache
    (keyed by the wheel's name) never reuses the table of another or an edited file."""
    import hashlib
    from pathlib import Path

    from crossgauge.errors import ProfileFormatError
    from crossgauge.profiles.profile import Profile
    from crossgauge.profiles.wheels import _NAMES, flange_parameters, wheel_profile

    if entry.lower() in _NAMES:
        return _NAMES[entry.lower()]()
    path = Path(entry)
    if path.suffix.lower() not in (*WHEEL_PROFILE_SUFFIXES, ".csv"):
        raise CrossgaugeError(f"wheel profile {entry}: not a wheel profile file: give a MiniProf .whl, "
                              "a SIMPACK .prw, an s_mm,f_mm .csv, or S1002 / HIT-standin")
    try:
        p = wheel_profile(path)
        if path.suffix.lower() == ".prw":
            from crossgauge.profiles.readers import simpack_points

            rail = simpack_points(path)[2].get("type") == 0
    except ProfileFormatError as exc:
        raise CrossgaugeError(f"wheel profile {exc}") from None
    if path.suffix.lower() == ".prw" and rail:
        raise CrossgaugeError(f"wheel profile {entry}: a SIMPACK rail profile (header type = 0): "
                              "give a wheel profile (type = 1)")
    fp = flange_parameters(p)  # (wheel_profile checked that it spans the taping line)
    if fp is None or not fp["sh_mm"] >= MIN_FLANGE_HEIGHT_MM:
        have = "no flange" if fp is None else f"a flange {fp['sh_mm']:.1f} mm high"
        raise CrossgaugeError(f"wheel profile {entry}: {have} above the tread (a wheel has at least "
                              f"{MIN_FLANGE_HEIGHT_MM:g} mm): give a profile measured over the flange and the tread")
    digest = hashlib.sha256(np.ascontiguousarray(p.y).tobytes() + np.ascontiguousarray(p.z).tobytes()).hexdigest()
    return Profile(f"{path.stem}-{digest[:12]}", p.y, p.z, "wheel", p.source)


def _wheel_of(spec: WheelSpec):
    """The wheel Profile of a WheelSpec: its measured profile or its wear level's."""
    return measured_wheel(spec.profile) if spec.profile is not None else wheel_for_wear(spec.wear)


def wheel_for_wear(wear: float):
    """The wheel Profile of a wear fraction (module docstring): new S1002 at 0, the HIT
    stand-in at 1, the pointwise blend of the two between. The name holds the fraction to
    two decimals, and the contact-table cache is keyed by it."""
    from crossgauge.profiles.profile import Profile
    from crossgauge.profiles.wheels import hit_standin, s1002_profile

    w = round(float(wear), 2)
    if not 0.0 <= w <= 1.0:
        raise CrossgaugeError(f"wear {wear!r}: give a wear fraction from 0 (new S1002) to 1 (HIT stand-in)")
    new, hit = s1002_profile(), hit_standin()
    if w in (0.0, 1.0):
        return new if w == 0.0 else hit
    return Profile(wear_label(w), new.y, (1.0 - w) * new.z + w * hit.z, "wheel",
                   f"S1002 worn {w:.2f} of the way to the HIT stand-in (crossgauge.impacts.population)")


@dataclass
class Passage:
    """One wheel's passage over the crossing.

    index, wheel, wear, speed_kmh, lateral_offset_mm : the WheelSpec (wear None for a
        wheel_profiles wheel; wheel is then the profile's file name).
    speed_m_s : m/s.  lateral_mm : mm, the wheelset's position relative to the crossing
        at the impact (its lateral displacement minus the rails' shift: the offset's and
        the random track's alignment there).
    t_s, x_mm : (T,) time (s, from the run's start) and axle x (mm from TP).
    accel_m_s2 : (T,) the crossing's vertical acceleration, m/s² (+ up). These three are
        None when the run was asked for no signals.
    impact_x_mm, impact_t_s, peak_accel_m_s2 : the impact (module docstring): axle x (mm),
        time (s) and the acceleration there (m/s², signed).
    impact_nose_contact_x_mm : mm from TP, the nose contact at the impact (None if the
        wheel was not on the nose then).
    nose_landing_x_mm : mm from TP, axle x where the nose first carries LANDING_FORCE_N
        (None: the wheel never loaded the nose in the window).
    max_nose_pressure_mpa, max_nose_pressure_x_mm : as crossgauge.damage.evaluate (contact x).
    traffic : the WheelSpec's speed class.
    """

    index: int
    wheel: str
    wear: float | None
    speed_kmh: float
    lateral_offset_mm: float
    speed_m_s: float
    lateral_mm: float
    impact_x_mm: float
    impact_t_s: float
    peak_accel_m_s2: float
    impact_nose_contact_x_mm: float | None
    nose_landing_x_mm: float | None
    max_nose_pressure_mpa: float
    max_nose_pressure_x_mm: float
    traffic: str = "passenger"
    t_s: np.ndarray | None = field(default=None, repr=False)
    x_mm: np.ndarray | None = field(default=None, repr=False)
    accel_m_s2: np.ndarray | None = field(default=None, repr=False)

    def to_dict(self) -> dict:
        """The scalars (JSON-ready), without the signals."""
        return {k: v for k, v in asdict(self).items() if k not in ("t_s", "x_mm", "accel_m_s2")}


def crossing_acceleration(result) -> np.ndarray:
    """(T,) m/s², vertical acceleration of the crossing body of a SimulationResult: second
    central difference of rail_z_mm over dt (module docstring), the ends copied from
    their neighbours."""
    z = np.asarray(result.rail_z_mm, dtype=float) / 1000.0
    dt = float(result.meta["dt_s"])
    a = np.empty_like(z)
    if z.size < 3:
        a[:] = 0.0
        return a
    a[1:-1] = (z[2:] - 2.0 * z[1:-1] + z[:-2]) / (dt * dt)
    a[0], a[-1] = a[1], a[-2]
    return a


def _lateral_shift(offset_mm: float, sc):
    """The rails shifted by −offset over the whole run (module docstring)."""
    from crossgauge.dynamics.irregularities import Irregularity

    x = np.array([sc.start_x * 1000.0, sc.end_x * 1000.0 + 1.0])
    return Irregularity("lateral", x, np.full(2, -float(offset_mm)), "both", f"lateral {offset_mm:+.2f} mm")


def _population_scenario(scenario, population: Population | None = None):
    """The scenario with no lead-in (the lateral shift starts at the run's start, so the
    run is not lengthened by it), started track_run_in_mm before TP when the population
    has a random track."""
    from crossgauge.dynamics.scenario import Scenario, load_scenario

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    sc = sc.with_(lead_in=0.0)
    if population is not None and population.track != "none":
        sc = sc.with_(start_x=-float(population.track_run_in_mm) / 1000.0)
    return sc


def _tables(crossing, wheel, sc, progress=None):
    """The wheel's (crossing, stock-rail) contact tables over the run, as simulate builds
    and caches them."""
    from crossgauge.dynamics.simulate import _TABLE_MARGIN_MM, crossing_tables, run_range_mm

    lo, hi = run_range_mm(sc)
    return crossing_tables(crossing, wheel, sc, progress=progress,
                           x_range_mm=(lo - _TABLE_MARGIN_MM, hi + _TABLE_MARGIN_MM))


def _passage(res, spec: WheelSpec, window_mm, signals: bool, irrs=()) -> Passage:
    """The passage of result res; irrs: the run's irregularities (the rails' lateral shift
    at the impact comes off the wheelset's lateral position)."""
    from crossgauge.damage import evaluate
    from crossgauge.dynamics.irregularities import rail_offsets

    a = crossing_acceleration(res)
    x = res.x_mm
    inside = (x >= window_mm[0]) & (x <= window_mm[1])
    if not inside.any():
        raise CrossgaugeError(f"impact window {window_mm} mm lies outside the run "
                              f"[{x[0]:.0f}, {x[-1]:.0f}] mm: give a window on the crossing")
    nose = 1
    landed = np.flatnonzero(inside & (res.normal_force_n[:, nose] > LANDING_FORCE_N))
    if landed.size:
        inside &= np.arange(len(x)) >= landed[0]
    k = int(np.flatnonzero(inside)[np.argmax(np.abs(a[inside]))])
    on_nose = res.normal_force_n[k, nose] > 0.0
    dmg = evaluate(res)
    shift = float(rail_offsets(irrs, np.array([x[k]]))["dy_cross"][0])
    return Passage(
        index=spec.index, wheel=spec.label, wear=spec.wear, speed_kmh=spec.speed_kmh,
        lateral_offset_mm=spec.lateral_offset_mm, speed_m_s=spec.speed_kmh / 3.6,
        lateral_mm=round(float(res.lateral_mm[k] - shift), 3),
        impact_x_mm=round(float(x[k]), 2), impact_t_s=round(float(res.t[k]), 7),
        peak_accel_m_s2=round(float(a[k]), 2),
        impact_nose_contact_x_mm=round(float(x[k] + res.x_contact_mm[k, nose]), 2) if on_nose else None,
        nose_landing_x_mm=round(float(x[landed[0]]), 2) if landed.size else None,
        max_nose_pressure_mpa=round(dmg.max_nose_pressure_mpa, 1),
        max_nose_pressure_x_mm=round(dmg.max_nose_pressure_x_mm, 2), traffic=spec.traffic,
        t_s=res.t if signals else None, x_mm=res.x_mm if signals else None,
        accel_m_s2=a if signals else None)


def _run_chunk(crossing, specs: list[WheelSpec], scenario, window_mm, signals: bool,
               population: Population | None = None, wheel=None) -> list[Passage]:
    """Passages of wheels of one wear class: its tables prepared once (a worker's task).
    scenario is the population's (_population_scenario); wheel, the class's Profile
    (None: read from the first spec), so that remote workers need no profile files."""
    from crossgauge.dynamics.model import PreparedTable
    from crossgauge.dynamics.simulate import simulate

    sc = scenario
    wheel = wheel if wheel is not None else _wheel_of(specs[0])
    tc, tp = _tables(crossing, wheel, sc)
    tables = (PreparedTable(tc, sc.e_modulus, sc.poisson), PreparedTable(tp, sc.e_modulus, sc.poisson))
    out = []
    for spec in specs:
        irrs = [_lateral_shift(spec.lateral_offset_mm, sc)]
        irrs += population.track_irregularities(spec, sc) if population is not None else []
        res = simulate(crossing, wheel, speed_kmh=spec.speed_kmh, scenario=sc, irregularity=irrs, table=tables)
        out.append(_passage(res, spec, window_mm, signals, irrs))
    return out


def _class_key(spec: WheelSpec) -> tuple:
    """The wear class of a wheel, sortable: (0, wear) for a wear level, (1, profile)."""
    return (0, spec.wear, "") if spec.profile is None else (1, 0.0, spec.profile)


def _chunks(specs: list[WheelSpec], size: int) -> list[list[WheelSpec]]:
    """The wheels grouped by wear class, in chunks of at most `size`, in a fixed order."""
    by_class: dict[tuple, list[WheelSpec]] = {}
    for s in specs:
        by_class.setdefault(_class_key(s), []).append(s)
    out = []
    for k in sorted(by_class):
        group = by_class[k]
        out += [group[i:i + size] for i in range(0, len(group), size)]
    return out


def run_population(crossing_or_design, population: Population, scenario=None, workers=1,
                   scheduler=None, progress=None, signals: bool = True,
                   window_mm=DEFAULT_WINDOW_MM, chunk_size: int = 8) -> list[Passage]:
    """Every wheel of `population` over the crossing: a list of Passage in population order.

    crossing_or_design : a crossing (crossgauge.geometry.load_crossing) or a design / slice
        set path.
    scenario : None (simulation/virm-140.toml), a TOML path or a Scenario; the wheel's
        speed overrides its speed.
    workers : local processes (1: in this process). scheduler : a Dask scheduler address
        (tcp://host:8786): the passages run on its workers (crossgauge.optimise.executors).
    progress : callable(done, total) over the passages.
    signals : keep each passage's t, x and acceleration arrays (at 140 km/h 14500
        samples each over the random track's 10 m run-in, 8100 on the ideal track); False keeps the scalars only (smaller results from remote workers).
    window_mm : (lo, hi) mm from TP, the axle range searched for the impact.
    chunk_size : passages per task (one wear level each: its tables are prepared once per
        task, ~0.3 s, against ~0.15 s per passage).
    The contact tables are built (or read from the cache) here first, one per wear level,
    so that parallel workers only read them.
    """
    from concurrent.futures import as_completed

    from crossgauge.optimise.executors import SerialExecutor, make_executor

    crossing = crossing_or_design
    if not hasattr(crossing, "x_extent"):
        from crossgauge.geometry import load_crossing

        crossing = load_crossing(crossing_or_design)
    if not (isinstance(chunk_size, int) and chunk_size >= 1):
        raise CrossgaugeError(f"chunk_size = {chunk_size!r}: give a positive whole number of passages per task")
    window = (float(window_mm[0]), float(window_mm[1]))
    sc = _population_scenario(scenario, population)
    specs = population.wheels()
    wheels = {}
    for s in specs:  # build or read every table once, here
        if _class_key(s) not in wheels:
            wheels[_class_key(s)] = _wheel_of(s)
            _tables(crossing, wheels[_class_key(s)], sc)
    chunks = _chunks(specs, chunk_size)
    total = len(specs)
    done = 0
    result: list[Passage | None] = [None] * total

    def keep(passages):
        nonlocal done
        for p in passages:
            result[p.index] = p
        done += len(passages)
        if progress is not None:
            progress(done, total)

    with make_executor(workers, scheduler) as ex:
        if isinstance(ex, SerialExecutor):
            for ch in chunks:
                keep(_run_chunk(crossing, ch, sc, window, signals, population, wheels[_class_key(ch[0])]))
        else:
            futures = [ex.submit(_run_chunk, crossing, ch, sc, window, signals, population,
                                 wheels[_class_key(ch[0])]) for ch in chunks]
            for fut in as_completed(futures):
                keep(fut.result())
    return result  # type: ignore[return-value]
