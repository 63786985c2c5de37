"""Design space: variables and bounds, catalogues, combinations, the Design type (SPEC 6)."""

from tnmjx.design import catalogue, variables
from tnmjx.design.catalogue import (
    FEATURE_NAMES,
    MATERIALS,
    N_COMBINATIONS,
    SHAPES,
    THRUSTERS,
    Combination,
    Material,
    NetShape,
    Thruster,
    closing_knots,
    combination,
    combination_index,
    combinations,
    feature_matrix,
    normalize_features,
    perimeter_points,
)
from tnmjx.design.design import Design, baseline
from tnmjx.design.scenario import Scenario, Timeline, reference_scenario
from tnmjx.design.variables import CONTINUOUS, LOWER, N_CONTINUOUS, NAMES, UPPER, Real

__all__ = [
    "CONTINUOUS", "FEATURE_NAMES", "LOWER", "MATERIALS", "N_COMBINATIONS", "N_CONTINUOUS", "NAMES",
    "SHAPES", "THRUSTERS", "UPPER", "Combination", "Design", "Material", "NetShape", "Real",
    "Scenario", "Thruster", "Timeline", "baseline", "catalogue", "closing_knots", "combination",
    "combination_index", "combinations", "feature_matrix", "normalize_features", "perimeter_points",
    "reference_scenario", "variables",
]
