"""Design files: the reference design, validation, and the paper's station layout."""

import json

import pytest

from crossgauge.errors import DesignError
from crossgauge.geometry import design_from_dict, load_design
from conftest import REPO

REF = REPO / "optimisation" / "ref.json"


def _ref_dict():
    return json.loads(REF.read_text())


def test_reference_design_loads_with_the_papers_layout():
    d = load_design(REF)
    assert d.crossing_number == 15
    # Sections at 0, 10N, 20N, 40N, 70N mm from TP: 0, 150, 300, 600, 1050 for 1:15 (paper §4.1).
    assert d.section_x == (0.0, 150.0, 300.0, 600.0, 1050.0)
    # Wing rail bent between L1 = 1225 and L2 = 225 mm before TP, d = 3 mm (paper §4.1).
    assert (d.wing_rail.bend_start_before_tp, d.wing_rail.bend_end_before_tp) == (1225.0, 225.0)
    assert d.variables == (-3.0, 0.0, 40.0, 3.0)
    # Nose lowered well below the wing rails at the tip, full height by section V.
    h = d.nose.section_heights
    assert h[0] < -10 and h[-1] == 0.0
    # Every field's choice is documented with the design.
    for key in ("tip_width", "flangeway_width", "flangeway_depth", "nose.section_heights"):
        assert key in d.notes


def test_theoretical_point_lies_tip_width_times_n_before_the_blunt_tip():
    d = load_design(REF)
    # A 1:N nose is s/N wide at s behind the theoretical point (REFERENCE §1).
    assert d.nose_width(d.x_tip) == pytest.approx(d.tip_width)
    assert d.nose_width(d.section_x[4]) == pytest.approx(d.tip_width + 70.0)
    data = _ref_dict()
    data["x_origin"] = "theoretical_point"
    t = design_from_dict(data)
    assert t.nose_width(0.0) == 0.0 and t.nose_width(t.section_x[2]) == pytest.approx(20.0)


@pytest.mark.parametrize(
    "path, value, field",
    [
        (("crossing_number",), 3, "crossing_number"),
        (("flangeway_width",), 10, "flangeway_width"),
        (("nose", "section_heights"), [-14, -7, -8, -0.8, 0], "section_heights"),
        (("nose", "p3_lateral"), 500.0, "p3_lateral"),
        (("wing_rail", "raise_mm"), -1.0, "raise_mm"),
        (("rail_profile",), "49E1", "rail_profile"),
        (("unknown_field",), 1, "unknown_field"),
    ],
)
def test_bad_fields_are_named(path, value, field):
    data = _ref_dict()
    target = data
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    with pytest.raises(DesignError) as err:
        design_from_dict(data, source="x.json")
    msg = str(err.value)
    assert field in msg and "\n" not in msg


def test_missing_field_and_bad_json(tmp_path):
    data = _ref_dict()
    del data["tip_width"]
    with pytest.raises(DesignError, match="tip_width"):
        design_from_dict(data)
    p = tmp_path / "bad.json"
    p.write_text("{ not json")
    with pytest.raises(DesignError, match="line 1"):
        load_design(p)
    with pytest.raises(DesignError, match="not found"):
        load_design(tmp_path / "missing.json")


def test_with_variables_maps_x1_to_x4():
    d = load_design(REF).with_variables(-2.5, 0.5, 35.0, 2.0)
    assert d.nose.section_heights[2] == -2.5 and d.nose.section_heights[4] == 0.5
    assert d.nose.p3_lateral == 35.0 and d.wing_rail.raise_mm == 2.0
