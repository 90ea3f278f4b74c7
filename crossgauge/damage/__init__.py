"""Damage indices of a passage: RCF (contact pressure) and wear, KS aggregation, flags.

Entry points: `evaluate(result, fatigue_band=None, s_ref=None)` → `DamageSummary`;
`write_outputs(result, summary, out_dir)` → list of written files.
"""

from crossgauge.damage.indices import KS_MU, DamageSummary, evaluate, ks
from crossgauge.damage.report import write_outputs

__all__ = ["evaluate", "DamageSummary", "ks", "KS_MU", "write_outputs"]
