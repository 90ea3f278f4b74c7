"""Wheel, rail and crossing-slice profiles in crossgauge coordinates (mm; rails z up)."""

from .profile import Profile
from .wheels import s1002
from .wheels import s1002_profile
from .wheels import hit_standin
from .wheels import wheel_profile
from .readers import read_profile
from .slices import SliceSet
from .slices import read_slice_set
from .rails import rail_head

__all__ = (
    "Profile",
    "s1002",
    "s1002_profile",
    "hit_standin",
    "wheel_profile",
    "read_profile",
    "read_slice_set",
    "SliceSet",
    "rail_head",
)
