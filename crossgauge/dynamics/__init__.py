"""Vehicle-crossing dynamics: a wheelset on a moving track over a contact table.

Entry point: `simulate(crossing, wheel, speed_kmh, scenario, irregularity, table)` →
`SimulationResult` (time series, units in field names). Scenarios: `load_scenario`
(TOML in simulation/). Irregularities: `irr_1`, `irr_2`, `read_irregularity_csv`.
Model details: crossgauge.dynamics.model.
"""

from crossgauge.dynamics.irregularities import (Irregularity, IrregularityError, irr_1, irr_2,
                                                read_irregularity_csv)
from crossgauge.dynamics.scenario import Scenario, ScenarioError, load_scenario
from crossgauge.dynamics.simulate import SimulationResult, run_model, simulate

__all__ = ["simulate", "run_model", "SimulationResult", "Scenario", "ScenarioError",
           "load_scenario", "Irregularity", "IrregularityError", "irr_1", "irr_2",
           "read_irregularity_csv"]
