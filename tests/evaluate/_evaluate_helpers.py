"""Shared helpers of the evaluation tests: a counting fake simulator and small design sets."""

from __future__ import annotations

import numpy as np

from tnmjx.design import baseline
from tnmjx.sim import PRODUCTION, MissionConfig, SimConfig
from tnmjx.sim.mission import Outcomes

#: the shortened mission every real-simulator test of this folder uses (one JIT batch size: 4)
SHORT = SimConfig(mission=MissionConfig().shortened(0.1), fidelity=PRODUCTION, nthread=1)


def aiming_variants(n: int, start: int = 0):
    """n distinct baseline-shape designs that differ only in aiming offsets and speeds: one physics step for all."""
    b = baseline()
    out = []
    for i in range(start, start + n):
        out.append(b.replace(dx_1=-4.0 + 0.2 * (i % 40), dy_2=-2.0 + 0.1 * (i % 37), v_3=0.05 * (i % 23)))
    return out


def fake_outcomes(designs, timestep: float = 1e-3) -> Outcomes:
    """Deterministic Outcomes computed from the designs alone (no physics)."""
    x = np.array([d.x for d in designs])
    B = len(designs)
    fuel = 0.01 + 0.001 * np.abs(x[:, :12]).sum(axis=1)
    cqi = 0.1 * x[:, 15]  # L_net / 10: 1.9 .. 2.5
    n_locked = np.full(B, 12)
    failure = np.array(["none"] * B)
    return Outcomes(
        fuel=fuel, cqi=cqi, n_locked=n_locked, success=(cqi <= 2.5) & (n_locked == 12), failure=failure,
        failure_time=np.full(B, np.nan), failed_thread=np.full(B, -1), peak_tension=np.ones((B, 4)),
        V_n=np.full(B, 100.0), S_n=np.full(B, 150.0), q_n=np.full(B, 0.5), inside=np.ones(B, bool),
        first_contact=np.full(B, np.nan), locked=np.ones((B, 12), bool), closing_tension=np.zeros((B, 12)),
        wall_time=0.0, timestep=timestep, dt_bound=np.full(B, 2e-3),
    )


class CountingSimulator:
    """A fake simulate_fn that records every design it is asked to simulate."""

    def __init__(self):
        self.calls: list[list] = []

    def __call__(self, shape_model, designs, scenario, sim_config):
        assert all(d.shape == shape_model.shape for d in designs)
        self.calls.append(list(designs))
        return fake_outcomes(designs)

    @property
    def designs(self):
        return [d for call in self.calls for d in call]


class LoggingSimulator:
    """A fake simulate_fn for worker processes: appends one line per batch it starts to ``log`` (a file),
    then takes ``seconds`` before it answers."""

    def __init__(self, log, seconds: float = 1.0):
        self.log, self.seconds = str(log), seconds

    def __call__(self, shape_model, designs, scenario, sim_config):
        import time

        with open(self.log, "a") as f:
            f.write(f"{len(designs)}\n")
        time.sleep(self.seconds)
        return fake_outcomes(designs)
