"""54E1 / 60E1 heads against EN 13674-1 figures (REFERENCE.md section 2)."""

import numpy as np
import pytest

from crossgauge.errors import ProfileFormatError
from crossgauge.profiles.rails import rail_head


@pytest.mark.parametrize("y, z", [(5, -0.0417), (15, -0.4899), (20, -1.1303), (30, -4.4896)])
def test_54e1_crown_heights(y, z):
    head = rail_head("54E1")
    assert head.height(np.array([y]))[0] == pytest.approx(z, abs=1e-3)
    assert head.height(np.array([-y]))[0] == pytest.approx(z, abs=1e-3)  # symmetric


@pytest.mark.parametrize("name, width", [("54E1", 70.0), ("60E1", 72.0)])
def test_joints_are_tangent_and_width_is_standard(name, width):
    head = rail_head(name)
    joints = [head.y_crown_end, head.y_mid_end, head.half_width]
    eps = 1e-6
    for yj in joints:
        left, right = head.height(np.array([yj - eps, yj + eps]))
        assert abs(right - left) < 2e-4  # continuous, to the rounding of the published centres
        s_l = (head.height(np.array([yj - eps]))[0] - head.height(np.array([yj - 2 * eps]))[0]) / eps
        s_r = (head.height(np.array([yj + 2 * eps]))[0] - head.height(np.array([yj + eps]))[0]) / eps
        assert s_r == pytest.approx(s_l, rel=2e-2, abs=2e-3)  # tangent (to the table's rounding)
    assert 2 * head.half_width == pytest.approx(width)


def test_outline_is_on_the_arcs():
    head = rail_head("54E1")
    o = head.outline(z_bottom=-45.0, max_step=0.5)
    top = o[1:-1]
    assert np.abs(head.height(top[:, 0]) - top[:, 1]).max() < 1e-9
    assert np.all(np.diff(o[:, 0]) >= 0)


def test_unknown_rail_is_a_one_line_error():
    with pytest.raises(ProfileFormatError, match="54E1"):
        rail_head("49E9")
