"""Wheel-rail contact mechanics: Hertz normal contact, Kalker creep coefficients, FASTSIM."""

from crossgauge.contact.fastsim import FastsimResult, LinearCreepForces, fastsim, linear_theory
from crossgauge.contact.hertz import (
    HertzPatch,
    approach_from_normal_force,
    hertz,
    normal_force_from_approach,
    shape_factors,
)
from crossgauge.contact.kalker import kalker_coefficients

__all__ = [
    "FastsimResult",
    "HertzPatch",
    "LinearCreepForces",
    "approach_from_normal_force",
    "fastsim",
    "hertz",
    "kalker_coefficients",
    "linear_theory",
    "normal_force_from_approach",
    "shape_factors",
]
