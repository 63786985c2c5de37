"""tnmjx: physics-backed design studies of active tether-net systems for debris capture."""

from tnmjx.design import (
    Design,
    Scenario,
    Timeline,
    baseline,
    combination,
    combinations,
    reference_scenario,
)
from tnmjx.errors import DesignError, TnmjxError

__version__ = "0.1.0"

__all__ = [
    "Design", "DesignError", "Scenario", "Timeline", "TnmjxError", "__version__", "baseline",
    "combination", "combinations", "reference_scenario",
]
