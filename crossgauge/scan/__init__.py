"""Field measurement: compare a laser scan of a crossing with its design and templates.

Entry points: `compare(scan_path, crossing, out_dir, ...)` and `synth_scan(crossing,
out_path, ...)`. Sign convention everywhere: negative = material missing, positive =
material above the design (see deviation.py).
"""

from .synth import synth_scan

__all__ = ["synth_scan"]
