"""Simulation: mission timeline, C engine, MJX engine, metrics (SPEC 3, 5)."""

from tnmjx.sim.config import FIDELITIES, PRODUCTION, REFERENCE, Fidelity, MissionConfig, load_config
from tnmjx.sim.metrics import capture_quality, hull_volume_area
from tnmjx.sim.mission import Outcomes, Trajectory, run_mission, stable_timestep, winch_plan
from tnmjx.sim.simulate import ENGINES, SimConfig, simulate

__all__ = [
    "ENGINES", "FIDELITIES", "PRODUCTION", "REFERENCE", "Fidelity", "MissionConfig", "Outcomes", "SimConfig",
    "Trajectory", "capture_quality", "hull_volume_area", "load_config", "run_mission", "simulate",
    "stable_timestep", "winch_plan",
]
