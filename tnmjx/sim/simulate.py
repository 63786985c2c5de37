"""One simulation API over two engines: ``simulate(shape, designs, scenario, config)``."""

from __future__ import annotations

import dataclasses
from functools import partial

import numpy as np

from tnmjx.design import Design, NetShape, Scenario, reference_scenario
from tnmjx.errors import DesignError
from tnmjx.model.config import ModelConfig
from tnmjx.model.fields import ShapeModel, build_shape
from tnmjx.sim.config import REFERENCE, Fidelity, MissionConfig
from tnmjx.sim.mission import Outcomes, concatenate, design_steps, run_mission

ENGINES = ("auto", "mujoco", "mjx")


@dataclasses.dataclass(frozen=True, kw_only=True)
class SimConfig:
    """Everything that decides a simulated outcome besides the design and scenario.

    Attributes:
        engine: ``"auto"`` (default: the faster engine for the device: the C
            engine on a CPU, MJX with the capsule debris where JAX has a GPU
            or TPU), ``"mujoco"`` (the C engine) or ``"mjx"``.
            MJX needs ``model.debris_geom = "capsule"``: its sphere-cylinder
            collision is inexact near the cylinder's ends (about 1 cm in
            distance, 12 degrees in the normal, where the C engine is exact),
            while its sphere-capsule collision is closed-form and agrees with C.
        mission: the :class:`MissionConfig`.
        fidelity: the :class:`Fidelity`.
        model: the :class:`~tnmjx.model.config.ModelConfig`.
        nthread: C-engine worker threads (None: all cores).
        frame_rate: record a trajectory at this rate, Hz (None: none).
    """

    engine: str = "auto"
    mission: MissionConfig = dataclasses.field(default_factory=MissionConfig)
    fidelity: Fidelity = REFERENCE
    model: ModelConfig = dataclasses.field(default_factory=ModelConfig)
    nthread: int | None = None
    frame_rate: float | None = None

    def __post_init__(self):
        if self.engine not in ENGINES:
            raise DesignError("engine", f"unknown engine {self.engine!r}", " or ".join(map(repr, ENGINES)))
        if self.engine == "mjx" and self.model.debris_geom != "capsule":
            raise DesignError(
                "model.debris_geom",
                f"{self.model.debris_geom!r} with engine 'mjx': MJX's sphere-cylinder contact is inexact near the "
                "cylinder's ends; use ModelConfig(debris_geom='capsule')",
                "'capsule' with engine 'mjx'",
            )

    def resolved(self) -> SimConfig:
        """This config with ``engine="auto"`` replaced by the engine it picks on this machine."""
        if self.engine != "auto":
            return self
        import jax

        if jax.default_backend() in ("gpu", "tpu", "cuda", "rocm"):
            return dataclasses.replace(self, engine="mjx", model=self.model.replace(debris_geom="capsule"))
        return dataclasses.replace(self, engine="mujoco")

    @classmethod
    def mjx(cls, **kw) -> SimConfig:
        """An MJX config with the capsule debris it needs."""
        model = kw.pop("model", ModelConfig()).replace(debris_geom="capsule")
        return cls(engine="mjx", model=model, **kw)


def simulate(
    shape: NetShape | ShapeModel,
    designs: list[Design],
    scenario: Scenario | None = None,
    config: SimConfig | None = None,
    *,
    progress: bool = False,
) -> Outcomes:
    """Simulate the capture mission for a batch of designs of one net shape.

    Args:
        shape: the net shape, or an already built :class:`ShapeModel`.
        designs: B designs, all of that shape.
        scenario: the debris scenario (default: the reference scenario).
        config: a :class:`SimConfig` (default: C engine, reference fidelity).
        progress: show a progress bar over control ticks.

    Returns:
        :class:`~tnmjx.sim.mission.Outcomes` in the order of ``designs``.
    """
    config = (SimConfig() if config is None else config).resolved()
    scenario = reference_scenario() if scenario is None else scenario
    sm = shape if isinstance(shape, ShapeModel) else build_shape(shape, config.model)
    if config.engine == "mjx" and sm.config.debris_geom != "capsule":
        raise DesignError("shape_model.config.debris_geom", "MJX needs a shape model built with the capsule debris",
                          "'capsule' with engine 'mjx'")
    designs = list(designs)
    if not designs:
        raise DesignError("designs", "empty batch", "at least one design")
    for i, d in enumerate(designs):
        if not isinstance(d, Design):
            raise DesignError(f"designs[{i}]", f"not a Design: {type(d).__name__}")
        if d.shape != sm.shape:
            raise DesignError(f"designs[{i}]", f"shape {d.shape.name} in a batch of shape {sm.shape.name}",
                              sm.shape.name)
    if config.engine == "mujoco":
        from tnmjx.sim.engine_c import CEngine

        factory = partial(CEngine, nthread=config.nthread)
    else:
        from tnmjx.sim.engine_mjx import MJXEngine

        factory = MJXEngine
    # Each design steps at its own stability bound, so a design's outcome does not depend on its batch.
    steps = np.array([design_steps(sm, d, scenario, config.fidelity, config.mission) for d in designs])
    parts = []
    for n_sub in np.unique(steps):
        ids = np.flatnonzero(steps == n_sub)
        out = run_mission(factory, sm, [designs[i] for i in ids], scenario, config.mission, config.fidelity,
                          frame_rate=config.frame_rate, progress=progress)
        parts.append((ids, out))
    return concatenate(parts, len(designs))
