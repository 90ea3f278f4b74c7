"""The measuring device: a rigid bar carrying evenly spaced template plates.

Defined in a TOML file under `templates/` (see `templates/device-1in15.toml`, whose
comments give the reason for each default). Every length in mm.
"""

from __future__ import annotations

import hashlib
import tomllib
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from ..errors import DesignError


class Device(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.\-]+$")
    description: str = ""
    bar_length_mm: float = Field(default=2000.0, ge=300.0, le=6000.0)
    bar_height_mm: float = Field(default=40.0, ge=10.0, le=200.0)
    bar_thickness_mm: float = Field(default=10.0, ge=3.0, le=50.0)
    bar_y_mm: float = Field(default=20.0, ge=-200.0, le=200.0)
    templates: int = Field(default=10, ge=2, le=60)
    first_station_mm: float = -600.0
    last_station_mm: float = 1200.0
    plate_thickness_mm: float = Field(default=4.0, ge=0.5, le=20.0)
    material: str = "stainless steel 1.4301 (AISI 304), 4 mm"
    kerf_mm: float = Field(default=0.2, ge=0.0, le=3.0)
    slot_clearance_mm: float = Field(default=0.2, ge=0.0, le=2.0)
    flangeway_clearance_mm: float = Field(default=2.0, ge=0.2, le=20.0)
    datum_height_mm: float = Field(default=60.0, ge=20.0, le=300.0)
    side_margin_mm: float = Field(default=15.0, ge=2.0, le=200.0)
    band_max_slope: float = Field(default=1.0, gt=0.0, le=5.0)
    band_depth_mm: float = Field(default=25.0, gt=0.0, le=80.0)
    edge_tolerance_mm: float = Field(default=0.01, gt=0.0, le=0.1)
    edge_land_mm: float = Field(default=0.5, gt=0.0, le=20.0)
    edge_relief_mm: float = Field(default=2.0, ge=0.5, le=10.0)
    # ArUco markers on the measuring face (crossgauge/photos/markers.py): 20 mm gives
    # 3.3 mm cells, 25 px each in a 12 MP phone photo of a 330 mm plate from 0.4 m, and
    # fits four in a row between the labels and the datum of a 60 mm plate.
    marker_size_mm: float = Field(default=20.0, ge=6.0, le=60.0)
    # 0.3 mm deep: a fibre laser's deep engraving, and deep enough to print as a recess
    # at 0.1-0.2 mm layers; far less than the 4 mm plate, so the plate stays stiff.
    marker_recess_mm: float = Field(default=0.3, ge=0.05, le=2.0)

    @model_validator(mode="after")
    def _fits(self):
        if self.marker_recess_mm >= self.plate_thickness_mm:
            raise ValueError("marker_recess_mm must be less than plate_thickness_mm")
        if self.edge_land_mm > self.plate_thickness_mm:
            raise ValueError("edge_land_mm must not exceed plate_thickness_mm")
        if self.last_station_mm <= self.first_station_mm:
            raise ValueError("last_station_mm must be greater than first_station_mm")
        span = self.last_station_mm - self.first_station_mm + self.plate_thickness_mm
        if span > self.bar_length_mm - 2 * self.bar_height_mm:
            raise ValueError(
                f"stations span {span:.0f} mm but the bar is {self.bar_length_mm:.0f} mm: "
                f"lengthen the bar or bring first/last station closer"
            )
        pitch = (self.last_station_mm - self.first_station_mm) / (self.templates - 1)
        if pitch < 3 * self.plate_thickness_mm:
            raise ValueError(f"templates {pitch:.1f} mm apart are too close for the plates")
        return self

    @property
    def stations(self) -> np.ndarray:
        """x (mm) of every template's measuring face, evenly spaced."""
        return np.linspace(self.first_station_mm, self.last_station_mm, self.templates)

    @property
    def bar_x_range(self) -> tuple[float, float]:
        """Bar ends (mm), centred on the plates."""
        mid = 0.5 * (self.first_station_mm + self.last_station_mm - self.plate_thickness_mm)
        return mid - self.bar_length_mm / 2, mid + self.bar_length_mm / 2

    @property
    def hash(self) -> str:
        text = self.model_dump_json()
        return hashlib.sha256(text.encode()).hexdigest()[:12]


def load_device(path: str | Path) -> Device:
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DesignError(f"device file {p} not found: give a device TOML from templates/") from None
    except tomllib.TOMLDecodeError as err:
        raise DesignError(f"{p}: not valid TOML: {err}") from None
    except (UnicodeDecodeError, IsADirectoryError, OSError) as err:
        why = "not UTF-8 text" if isinstance(err, UnicodeDecodeError) else (err.strerror or str(err))
        raise DesignError(f"{p}: cannot read the device file ({why}): give a device TOML from "
                          "templates/") from None
    try:
        return Device.model_validate(data.get("device", data))
    except ValidationError as err:
        e = err.errors()[0]
        loc = ".".join(str(v) for v in e["loc"]) or "device"
        msg = e["msg"].removeprefix("Value error, ")
        raise DesignError(f"{p}: field {loc}: {msg} (got {e.get('input')!r})") from None


def default_device_path(crossing_number: float | None) -> Path:
    """The shipped device for a crossing number: 1:9 device up to 1:10.5, else 1:15."""
    from ..shipped import shipped

    root = shipped("templates")
    if crossing_number is not None and crossing_number <= 10.5:
        return root / "device-1in9.toml"
    return root / "device-1in15.toml"
