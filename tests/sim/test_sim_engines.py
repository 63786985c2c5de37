"""MJX against MuJoCo's C engine on the same models.

Tolerances (float32 MJX vs float64 C, 0.5 s of which 0.4 s with net-debris
contact, N_k = 9, threads at a tenth of their stiffness, 1 ms step): knot
positions within 1 cm (the difference grows after contact: 0.1 mm before,
about 4 mm after 0.4 s of contact), debris CoM within 1 mm and its
orientation within 0.1 degree, fuel within 0.1 %, first contact on the same
physics step.
"""

import mujoco
import numpy as np
import pytest

from tnmjx.design import SHAPES, Scenario, baseline, combination_index, reference_scenario
from tnmjx.errors import DesignError
from tnmjx.model import ModelConfig, build_shape, design_model
from tnmjx.sim import Fidelity, MissionConfig, SimConfig, simulate

FAST = Fidelity(name="test", stiffness_scale=0.1, timestep=1e-3)
CAPSULE = ModelConfig(debris_geom="capsule")


def test_mjx_needs_a_capsule():
    with pytest.raises(DesignError, match="capsule"):
        SimConfig(engine="mjx")
    assert SimConfig.mjx().model.debris_geom == "capsule"


@pytest.fixture(scope="module")
def contact_runs():
    shape = SHAPES[1]  # N_k = 9
    sm = build_shape(shape, CAPSULE)
    designs = [baseline().replace(combination=combination_index(3, 2, shape.n_k, shape.k_cls))]
    # the debris lies across the net's middle, 0.3 m below the knot spheres, rising at 3 m/s
    L0 = 22.0 / (shape.n_k - 1)
    z = -(1.95 + 0.45 * L0 + 0.3)
    scen = Scenario(r_D=(10.0, 11.0, z), euler_deg=(0.0, 90.0, 20.0), omega_deg=(2.0, 5.0, 10.0), v_D=(0.0, 0.0, 3.0))
    mission = MissionConfig().shortened(0.5)
    runs = {}
    for engine in ("mujoco", "mjx"):
        cfg = SimConfig(engine=engine, fidelity=FAST, mission=mission, model=CAPSULE, frame_rate=20.0)
        runs[engine] = simulate(sm, designs, scen, cfg)
    return sm, designs, runs


def test_mjx_agrees_with_c_under_contact(contact_runs):
    sm, designs, runs = contact_runs
    c, x = runs["mujoco"], runs["mjx"]
    assert np.all(np.isfinite(c.first_contact)), "the net touched the debris"
    np.testing.assert_array_equal(x.first_contact, c.first_contact)
    np.testing.assert_allclose(x.fuel, c.fuel, rtol=1e-3)
    assert x.failure.tolist() == c.failure.tolist() == ["none"]
    idx = sm.index
    for b, d in enumerate(designs):
        model, _ = design_model(sm, d)
        qc, qx = c.trajectory.qpos[b, -1], x.trajectory.qpos[b, -1]
        kc = model.body_pos[idx.knot_body] + qc[idx.knot_qpos]
        kx = model.body_pos[idx.knot_body] + qx[idx.knot_qpos]
        assert np.abs(kx - kc).max() < 0.01
        a = idx.debris_qpos
        assert np.abs(qx[a : a + 3] - qc[a : a + 3]).max() < 1e-3
        err = np.zeros(3)
        mujoco.mju_subQuat(err, qx[a + 3 : a + 7] / np.linalg.norm(qx[a + 3 : a + 7]), qc[a + 3 : a + 7])
        assert np.degrees(np.linalg.norm(err)) < 0.1
    # the debris was pushed by the net in both engines alike (momentum went into the net)
    assert np.abs(c.trajectory.qpos[0, -1, idx.knot_qpos][:, 2]).max() > 0.1


def test_baseline_runs_on_mjx():
    """The baseline in the reference scenario, shortened to 0.5 s, on MJX: finite, close to C."""
    sm = build_shape(baseline().shape, CAPSULE)
    mission = MissionConfig().shortened(0.5)
    outs = [simulate(sm, [baseline()], reference_scenario(), SimConfig(engine=e, fidelity=FAST, mission=mission,
                                                                          model=CAPSULE)) for e in ("mujoco", "mjx")]
    c, x = outs
    assert x.failure[0] == "none" and np.isfinite(x.cqi[0])
    np.testing.assert_allclose(x.fuel, c.fuel, rtol=1e-3)
    np.testing.assert_allclose(x.q_n, c.q_n, rtol=1e-4)


def test_auto_engine_is_the_c_engine_on_a_cpu():
    import jax

    cfg = SimConfig().resolved()
    if jax.default_backend() == "cpu":
        assert cfg.engine == "mujoco" and cfg.model.debris_geom == "cylinder"
    else:
        assert cfg.engine == "mjx" and cfg.model.debris_geom == "capsule"
    with pytest.raises(DesignError, match="capsule"):
        simulate(build_shape(baseline().shape), [baseline()], None, SimConfig.mjx())
