"""crossgauge: railway turnout crossings from design to field measurement.

Pipeline (one subpackage per stage):
design JSON -> geometry -> contact -> dynamics -> damage -> optimise -> design JSON
                  |-> templates (DXF/STL measuring device)
                  '-> scan (field scans against the design)
Coordinates everywhere: x along the main line from the tip point (positive in the facing
direction of travel), y lateral, z up with 0 at the nominal running surface, millimetres.
"""

__version__ = "0.1.0"
