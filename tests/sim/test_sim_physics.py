"""Analytic truths of the simulated physics: momentum, thread frequency, slack threads, thrust."""

import math

import mujoco
import numpy as np
import pytest

from tnmjx.design import Scenario, baseline
from tnmjx.model import build_shape, design_model, segment_mjcf
from tnmjx.model.params import NET, design_params
from tnmjx.sim import REFERENCE, stable_timestep
from tnmjx.sim.config import MissionConfig
from tnmjx.sim.mission import prepare_models


def net_constants():
    p = design_params(baseline())
    t = int(np.flatnonzero(p.thread_class == NET)[0])
    return p.thread_k[t], p.thread_c[t], p.thread_rest[t], float(p.knot_mass.max())


def test_free_flight_conserves_linear_momentum():
    """No thrust, no contact (debris far away): threads are internal forces."""
    sm = build_shape(baseline().shape)
    far = Scenario(r_D=(500.0, 500.0, -500.0))
    (model,), _, dt, _ = prepare_models(sm, [baseline()], far, REFERENCE, MissionConfig())
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    data.qvel[:] = 0
    movable = np.concatenate([sm.index.knot_dof.ravel(), sm.index.mu_dof.ravel()])
    data.qvel[movable] = rng.normal(0.0, 0.5, movable.size)
    data.ctrl[sm.index.thread_actuator] = 0
    closing = sm.index.thread_actuator[design_params(baseline()).thread_class == 2]
    data.ctrl[closing] = 1.0 / design_params(baseline()).thread_rest[design_params(baseline()).thread_class == 2]

    def momentum():
        mujoco.mj_forward(model, data)
        p = np.zeros(3)
        for b in range(1, model.nbody):
            if b == sm.index.debris_body:
                continue
            # linear momentum of each body: m * (velocity of its CoM)
            vel = np.zeros(6)
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, b, vel, 0)
            p += model.body_mass[b] * vel[3:]
        return p

    p0 = momentum()
    forces_seen = 0.0
    for _ in range(int(1.0 / dt)):
        mujoco.mj_step(model, data)
        forces_seen = max(forces_seen, -data.actuator_force[sm.index.thread_actuator].min())
    assert data.ncon == 0
    assert forces_seen > 1.0, "threads were loaded during the test"
    p1 = momentum()
    assert np.linalg.norm(p1 - p0) <= 1e-9 * max(np.linalg.norm(p0), 1e-3)


def test_taut_segment_oscillates_at_the_analytic_frequency():
    """Two equal knots on a stretched thread, released: the length returns to L0 after a quarter period."""
    k, _, L0, m = net_constants()
    omega = math.sqrt(2.0 * k / m)  # reduced mass m / 2
    dt = (math.pi / 2) / omega / 2000  # 2000 steps per quarter period
    model = mujoco.MjModel.from_xml_string(segment_mjcf(k, 0.0, L0, m, stretch=1.002, timestep=dt))
    data = mujoco.MjData(model)
    t = 0.0
    while True:
        mujoco.mj_step(model, data)
        t += dt
        if data.ten_length[0] <= L0:
            break
    quarter = (math.pi / 2) / omega
    assert t == pytest.approx(quarter, rel=0.02)


@pytest.mark.parametrize("engine", ["mujoco", "mjx"])
def test_slack_segment_carries_no_force(engine):
    k, c, L0, m = net_constants()
    model = mujoco.MjModel.from_xml_string(segment_mjcf(k, c, L0, m, stretch=0.9, timestep=1e-4))
    dof = model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "end2_x")]
    velocities = np.array([-2.0, -0.2, 0.0, 0.2, 2.0])
    if engine == "mujoco":
        data = mujoco.MjData(model)
        for v in velocities:
            data.qvel[:] = 0
            data.qvel[dof] = v
            mujoco.mj_forward(model, data)
            assert data.actuator_force[0] == 0.0
            assert data.qfrc_actuator[dof] == 0.0
    else:
        import jax
        from mujoco import mjx

        mx = mjx.put_model(model)
        d0 = mjx.make_data(mx)

        def force(v):
            d = mjx.forward(mx, d0.replace(qvel=d0.qvel.at[dof].set(v)))
            return d.actuator_force[0], d.qfrc_actuator[dof]

        f, q = jax.jit(jax.vmap(force))(velocities)
        np.testing.assert_array_equal(np.asarray(f), 0.0)
        np.testing.assert_array_equal(np.asarray(q), 0.0)


def test_mu_under_constant_thrust_follows_closed_form():
    """MU 1 thrusting towards its (slack) corner thread: x = F t^2 / (2 m); RK4 is exact for constant force."""
    sm = build_shape(baseline().shape)
    model, p = design_model(sm, baseline(), Scenario(r_D=(500.0, 500.0, -500.0)))
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.timestep = 1e-4  # inside the threads' stability bound
    data = mujoco.MjData(model)
    F = np.array([1.0, 1.0, 0.0]) * p.thrust_limit
    data.ctrl[sm.index.thrust_actuator[0]] = F
    corner = sm.index.thread_actuator[np.flatnonzero(p.thread_class == 1)[0]]
    T = 0.5
    for _ in range(int(round(T / model.opt.timestep))):
        mujoco.mj_step(model, data)
        assert data.actuator_force[corner] == 0.0, "the corner thread stays slack"
    x = data.qpos[sm.index.mu_qpos[0]]
    m = baseline()["m_MU"] + baseline().thruster.m_T
    np.testing.assert_allclose(x, F * T**2 / (2 * m), rtol=1e-6, atol=1e-12)


def test_stable_timestep_reacts_to_stiffness():
    sm = build_shape(baseline().shape)
    model, _ = design_model(sm, baseline())
    dt1 = stable_timestep(model, sm.index)
    dt10 = stable_timestep(model, sm.index, 0.1)
    assert dt10 == pytest.approx(dt1 * math.sqrt(10), rel=1e-9)
    assert 1e-4 < dt1 < 5e-4
