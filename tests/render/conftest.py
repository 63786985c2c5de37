"""Fixtures of the render tests: one short simulated mission, shared by the module's tests.

The GL backend is chosen by the environment (``MUJOCO_GL=osmesa
PYOPENGL_PLATFORM=osmesa`` on a machine without a display, the default that
``tests/conftest.py`` sets). Rendering is part of what tnmjx delivers and the
test command installs OSMesa, so a machine where no OpenGL context can be made
fails the render tests with the reason rather than skipping them.
"""

import pytest

T_END = 2.5


@pytest.fixture(scope="session")
def gl():
    import mujoco

    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
    try:
        renderer = mujoco.Renderer(model, 8, 8)
    except Exception as exc:  # noqa: BLE001 - any GL failure means no rendering here
        pytest.fail(f"no OpenGL context ({type(exc).__name__}: {exc}); install libosmesa6 and set "
                    "MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa", pytrace=False)
    renderer.close()


@pytest.fixture(scope="session")
def short_capture():
    """(design, scenario, mission, shape_model, model, outcomes) of a 2.5 s baseline mission at 20 frames/s."""
    from tnmjx import baseline
    from tnmjx.design import reference_scenario
    from tnmjx.model.fields import build_shape, design_model
    from tnmjx.sim import PRODUCTION, MissionConfig, SimConfig, simulate

    design, scenario = baseline(), reference_scenario()
    mission = MissionConfig().shortened(T_END)
    config = SimConfig(engine="mujoco", mission=mission, fidelity=PRODUCTION, frame_rate=20.0)
    sm = build_shape(design.shape, config.model)
    out = simulate(sm, [design], scenario, config)
    model, _ = design_model(sm, design, scenario)
    return design, scenario, mission, sm, model, out
