"""Template photos read back against their truth: void depth and width per band, false voids,
and a photo of another package's plate (crossgauge.photos.read).

    python bench/check_photos.py [--cache DIR] [--cases NAME,...]

Each case renders every plate of templates/opt1 (12 MP, 26 mm-equivalent phone camera with
lens distortion, blur 1.2 px, noise, uneven light, rust, glare, JPEG q 85; as
`crossgauge synth-photos`) on opt1 worn by a wear file, at one tilt and seed, and reads each
photo back with read_photo. Cases (seeds no test uses):
  a25  samples/photos/wear.json (nose batter 1.2 mm, wing wear 0.7 mm), seed 11, 25 deg
  a0   the same wear, seed 12, 0 deg (square on)
  b25  bench/photos_wear_b.json (a 1.5 mm dome on the diverging wing, a 0.25 mm plateau on
       the nose, a 0.45 mm x 5 mm plateau and a 0.12 mm dome on the main wing), seed 21, 25 deg
  b12  the same wear, seed 22, 12 deg
  c25  bench/photos_wear_c.json (a 0.8 mm dome on the nose at y 16-42 mm, a 0.15 mm dome and
       a 0.5 mm plateau on the wings, voids that run into band ends; written by a check of
       unseen cases, not tuned on), seed 33, 25 deg
Prints per band truth against reading (depth, width, mm) and per void class the largest
errors; then reads one opt1 photo with templates/opt2 (another package: must be refused).
With --cache the photos are kept there and reused (delete the folder after changing the
renderer). Asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from _machine import load, versions  # noqa: E402  (bench/ is the script's folder)

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CASES = {"a25": ("samples/photos/wear.json", 11, 25.0), "a0": ("samples/photos/wear.json", 12, 0.0),
         "b25": ("bench/photos_wear_b.json", 21, 25.0), "b12": ("bench/photos_wear_b.json", 22, 12.0),
         "c25": ("bench/photos_wear_c.json", 33, 25.0)}
# void classes by true depth (mm): the bars hold for all; the shallow ones are hardest
CLASSES = [("unworn (< 0.05)", 0.0, 0.05), ("0.05-0.10", 0.05, 0.1), ("0.10-0.30", 0.1, 0.3),
           ("0.30-0.70", 0.3, 0.7), ("0.70-1.60", 0.7, 1.6)]


def photos_of(case: str, cache: Path) -> Path:
    from crossgauge.geometry import load_crossing
    from crossgauge.photos.camera import phone_camera
    from crossgauge.photos.render import synth_photos

    wear_file, seed, tilt = CASES[case]
    d = cache / case
    if not (d / "T10.jpg.truth.json").exists():
        crossing = load_crossing(ROOT / "optimisation" / "opt1.json")
        wear = json.loads((ROOT / wear_file).read_text())
        cam = phone_camera(4000, 3000, dist=(0.06, -0.12, 0.0005, -0.0003, 0.0))
        synth_photos(crossing, ROOT / "templates" / "opt1", d, wear=wear, camera=cam, tilt_deg=tilt,
                     seed=seed, force=True, progress=lambda m: print(f"  {case}: {m}", flush=True))
    return d


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", type=Path, default=None)
    ap.add_argument("--cases", default=",".join(CASES))
    a = ap.parse_args()

    from crossgauge.geometry import load_crossing
    from crossgauge.photos.read import PhotoError, read_photo, reading_bands
    from crossgauge.photos.render import plate_truth
    from crossgauge.templates import build_plates
    from crossgauge.templates.device import Device

    print(f"{versions('cv2', 'scipy')}; {load()}")
    tmp = tempfile.TemporaryDirectory()
    cache = a.cache or Path(tmp.name)
    manifest = json.loads((ROOT / "templates" / "opt1" / "manifest.json").read_text())
    crossing = load_crossing(ROOT / "optimisation" / "opt1.json")
    plates = {p.id: p for p in build_plates(crossing, Device.model_validate(manifest["device"]))}
    worst = {c[0]: [0.0, 0.0, 0, 0] for c in CLASSES}  # depth err, width err, bands, voids read
    for case in a.cases.split(","):
        d = photos_of(case, cache)
        wear_file, seed, tilt = CASES[case]
        print(f"case {case}: {wear_file}, seed {seed}, tilt {tilt:g} deg")
        for ph in sorted(d.glob("T*.jpg")):
            # the truth from the worn surface itself (render.plate_truth), not the file beside
            wear = json.loads((d / f"{ph.name}.truth.json").read_text())["wear"]
            truth = plate_truth(crossing, wear, plates[ph.stem])
            r = read_photo(ph, manifest)
            for got, want in zip(reading_bands(r), truth["bands"]):
                td, tw = want["void_depth_mm"], want["void_width_mm"]
                gd, gw = got["void_depth_mm"] or 0.0, got["void_width_mm"] or 0.0
                name = next(c[0] for c in CLASSES if c[1] <= td < c[2])
                w = worst[name]
                w[0] = max(w[0], abs(gd - td))
                if td >= 0.1:
                    w[1] = max(w[1], abs(gw - tw))
                w[2] += 1
                w[3] += gd > 0
                print(f"  {ph.stem} band {got['band_mm'][0]:7.1f}..{got['band_mm'][1]:6.1f} mm: depth "
                      f"{gd:.3f} +- {got['uncertainty_mm'] or 0:.3f} (truth {td:.3f}), width {gw:5.2f} "
                      f"(truth {tw:5.2f}) mm")
    print("per void class (true depth, mm): largest |depth error|, largest |width error| "
          "(true depth >= 0.1 mm), bands, bands read as a void")
    for name, (de, we, n, nv) in worst.items():
        if n:
            print(f"  {name:16s} depth {de:.3f} mm, width {we:.2f} mm, {n} bands, {nv} voids read")
    # another package's plate: opt1's T06 against opt2's manifest
    other = json.loads((ROOT / "templates" / "opt2" / "manifest.json").read_text())
    photo = photos_of(a.cases.split(",")[0], cache) / "T06.jpg"
    try:
        r = read_photo(photo, other)
        print(f"opt1's T06 read with templates/opt2: NOT refused (largest void "
              f"{max(b['void_depth_mm'] or 0 for b in reading_bands(r)):.2f} mm)")
    except PhotoError as err:
        print(f"opt1's T06 read with templates/opt2: refused: {err}")


if __name__ == "__main__":
    main()
