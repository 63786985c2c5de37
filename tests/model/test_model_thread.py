"""The thread law: tension-only spring-damper, realised by a tendon-driven general actuator.

Construct: a two-site spatial tendon driven by a ``general`` actuator with
``gainprm = 0``, ``biastype = affine``, ``biasprm = (k L0, -k, -c)`` and
``forcerange = (-cap, 0)``: actuator force = -max(0, k (l - L0) + c dl/dt).
Damping when slack: none as long as the slack k (L0 - l) exceeds c dl/dt
(a slack thread that is pulled taut fast enough carries c dl/dt - k (L0 - l)
just before it is taut); MuJoCo's tendon damping, which has no dead band,
is not used.
"""

import math

import mujoco
import numpy as np
import pytest

from tnmjx.design import baseline
from tnmjx.model import segment_mjcf
from tnmjx.model.params import NET, design_params


def net_thread_constants():
    p = design_params(baseline())
    t = int(np.flatnonzero(p.thread_class == NET)[0])
    return p.thread_k[t], p.thread_c[t], p.thread_rest[t], float(p.knot_mass.min())


def test_stiffness_is_EA_over_L0():
    d = baseline()
    p = design_params(d)
    net = p.thread_class == NET
    np.testing.assert_allclose(p.thread_k[net], d.material.E * math.pi * d["r_thread"] ** 2 / p.L0, rtol=1e-12)
    m_seg = d.material.rho * math.pi * d["r_thread"] ** 2 * p.L0
    np.testing.assert_allclose(p.thread_c[net], 2 * 0.106 * np.sqrt(p.thread_k[net] * m_seg), rtol=1e-12)


def test_slow_stretch_carries_k_strain_and_no_compression():
    k, c, L0, m = net_thread_constants()
    model = mujoco.MjModel.from_xml_string(segment_mjcf(k, c, L0, m, stretch=0.9, timestep=1e-5))
    data = mujoco.MjData(model)
    speed = 1e-3  # m/s: slow, c * speed << k * stretch over the range measured
    x2 = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "end2_x")]
    steps = int(0.25 * L0 / speed / model.opt.timestep)  # length from 0.8 L0 to 1.05 L0
    checked_taut = checked_slack = 0
    for i in range(0, steps, 500):
        # end 1 held at the origin, end 2 (body at 0.9 L0) moved along +x at constant speed
        data.qpos[:] = 0
        data.qvel[:] = 0
        data.qpos[x2] = i * model.opt.timestep * speed - 0.1 * L0
        data.qvel[model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "end2_x")]] = speed
        mujoco.mj_forward(model, data)
        length = data.ten_length[0]
        tension = -data.actuator_force[0]
        if length > L0 * 1.001:
            assert tension == pytest.approx(k * (length - L0), rel=0.05)
            checked_taut += 1
        elif length < L0:
            assert tension == 0.0, "a slack thread carries no force"
            checked_slack += 1
    assert checked_taut > 10 and checked_slack > 10


def test_dynamic_stretch_then_compression():
    """Two free knots: a taut thread pulls them together; once slack, they coast at constant speed."""
    k, c, L0, m = net_thread_constants()
    model = mujoco.MjModel.from_xml_string(segment_mjcf(k, 0.0, L0, m, stretch=1.001, timestep=1e-6))
    data = mujoco.MjData(model)
    # quarter period until the thread is slack: then neither spring nor damping acts
    period = 2 * math.pi / math.sqrt(2 * k / m)
    for _ in range(int(0.6 * period / model.opt.timestep)):
        mujoco.mj_step(model, data)
    assert data.ten_length[0] < L0
    v_before = data.qvel.copy()
    for _ in range(200):
        mujoco.mj_step(model, data)
        assert -data.actuator_force[0] == 0.0
    np.testing.assert_allclose(data.qvel, v_before, atol=1e-12)


def test_slack_thread_approaching_and_separating_has_no_force():
    k, c, L0, m = net_thread_constants()
    model = mujoco.MjModel.from_xml_string(segment_mjcf(k, c, L0, m, stretch=0.95))
    data = mujoco.MjData(model)
    dof = model.jnt_dofadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "end2_x")]
    for v in (-3.0, -0.1, 0.1, 3.0):
        data.qvel[:] = 0
        data.qvel[dof] = v
        mujoco.mj_forward(model, data)
        assert data.actuator_force[0] == 0.0
