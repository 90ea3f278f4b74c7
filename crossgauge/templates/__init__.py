"""Templates: the rigid-bar measuring device made from a crossing's 3-D shape.

Entry point: `make_templates(crossing, device, out_dir, inputs=...)`; the device comes
from a TOML in `templates/` via `load_device(path)`.
"""

from .device import Device, load_device
from .package import build_plates, make_templates

__all__ = ["Device", "load_device", "make_templates", "build_plates"]
