"""The net-shape model family: it compiles, converts to MJX, and its physics bookkeeping holds."""

import math

import mujoco
import numpy as np
import pytest

from tnmjx.design import LOWER, SHAPES, UPPER, Design, Scenario, baseline, combination_index, perimeter_points
from tnmjx.model import ModelConfig, build_shape, design_model, mjcf, names
from tnmjx.model.params import CLOSING, CORNER, NET, TETHER, design_params, knot_index

CONFIG = ModelConfig()


@pytest.fixture(scope="module")
def shape_models():
    return {s: build_shape(s, CONFIG) for s in SHAPES}


def random_design(rng, shape) -> Design:
    x = LOWER + rng.random(17) * (UPPER - LOWER)
    return Design(tuple(x), combination_index(int(rng.integers(1, 6)), int(rng.integers(1, 4)), shape.n_k, shape.k_cls))


# Compiling an MJX step costs 20-40 s a shape on a 2-core machine. The default run compiles the smallest and the
# largest model (N_k = 9 and 13, the two ends of the closing-thread range); the other ten shapes, which differ only
# in their size or in which knots the closing thread runs through, are compiled in the slow run.
MJX_STEP_DEFAULT = (SHAPES[0], SHAPES[-1])


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.name)
def test_compiles_steps_and_converts_to_mjx(shape_models, shape):
    from mujoco import mjx

    sm = shape_models[shape]
    m = sm.model
    n = shape.n_k**2
    n_threads = 2 * shape.n_k * (shape.n_k - 1) + 4 + 12 + CONFIG.tether_masses + 1
    assert m.nbody == 1 + n + 4 + CONFIG.tether_masses + 2
    assert m.ntendon == n_threads and m.nu == 12 + n_threads
    assert m.nq == 3 * (n + 4 + CONFIG.tether_masses) + 14
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
    # MJX takes the model (an unsupported feature raises here) and lays out its data with the same sizes
    mx = mjx.put_model(m)
    dx = mjx.make_data(mx)
    assert (mx.nq, mx.nv, mx.nu, mx.ntendon) == (m.nq, m.nv, m.nu, m.ntendon)
    assert dx.qpos.shape == (m.nq,) and dx.ten_length.shape == (m.ntendon,)


@pytest.mark.parametrize(
    "shape", [s if s in MJX_STEP_DEFAULT else pytest.param(s, marks=pytest.mark.slow) for s in SHAPES],
    ids=lambda s: s.name,
)
def test_mjx_step_compiles_and_agrees_with_c(shape_models, shape):
    """One step from rest: the C engine moves nothing; MJX moves no more than its float32 rounding explains.

    The model starts at rest with no gravity and every thread at its rest length. In the C engine the float64
    rounding of the thread lengths leaves a force of ~1e-10 N, so a wrong rest length shows up there. MJX steps the
    same MjModel in float32 (JAX's default): rounding the knot positions to float32 makes a strain of up to about
    2 eps |x| / L0, which pulls a knot with up to 4 E A times that. One step of that force on the lightest knot
    bounds MJX's velocities (measured on the two default shapes: 0.005-0.012 m/s, 1/26-1/5 of the bound).
    """
    import jax
    from mujoco import mjx

    rng = np.random.default_rng(shape.n_k * 10 + shape.k_cls)
    m, p = design_model(shape_models[shape], random_design(rng, shape))
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d)
    np.testing.assert_allclose(d.qpos, m.qpos0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d.qvel, 0.0, atol=1e-9)

    mx = mjx.put_model(m)
    dx = jax.jit(mjx.step)(mx, mjx.make_data(mx))
    qpos, qvel = np.asarray(dx.qpos), np.asarray(dx.qvel)
    assert np.all(np.isfinite(qpos)) and np.all(np.isfinite(qvel))
    eps = np.finfo(qpos.dtype).eps
    np.testing.assert_allclose(qpos, m.qpos0, rtol=0, atol=4 * eps * np.abs(m.qpos0).max())
    strain = 2 * eps * np.abs(p.knot_pos).max() / p.L0
    v_bound = m.opt.timestep * 4 * p.thread_ea[p.thread_class == NET].max() * strain / p.knot_mass.min()
    assert np.abs(qvel).max() <= v_bound, (np.abs(qvel).max(), v_bound)


@pytest.mark.parametrize("shape", [SHAPES[0], SHAPES[5], SHAPES[11]], ids=lambda s: s.name)
def test_masses_and_grid(shape_models, shape):
    rng = np.random.default_rng(shape.n_k * 10 + shape.k_cls)
    sm = shape_models[shape]
    idx = sm.index
    for _ in range(3):
        d = random_design(rng, shape)
        m, p = design_model(sm, d)
        mat = d.material
        L0 = d["L_net"] / (shape.n_k - 1)
        n_segments = 2 * shape.n_k * (shape.n_k - 1)
        thread_mass = n_segments * mat.rho * math.pi * d["r_thread"] ** 2 * L0
        assert math.isclose(m.body_mass[idx.knot_body].sum(), thread_mass, rel_tol=1e-9)
        np.testing.assert_allclose(m.body_mass[idx.mu_body], d["m_MU"] + d.thruster.m_T, rtol=1e-12)
        pos = m.body_pos[idx.knot_body]
        np.testing.assert_allclose(pos.max(axis=0)[:2] - pos.min(axis=0)[:2], d["L_net"], rtol=1e-12)
        np.testing.assert_allclose(pos[:, 2], 0.0)
        np.testing.assert_allclose(pos[knot_index(shape.n_k, 0, 0)], 0.0, atol=1e-12)
        # knot spheres follow the mesh: 0.45 L0
        np.testing.assert_allclose(m.geom_size[idx.knot_geom, 0], CONFIG.knot_radius_ratio * L0)
        # MUs: L_ct beyond their corner along the outward diagonal
        corners = pos[[knot_index(shape.n_k, a, b) for a, b in ((0, 0), (shape.n_k - 1, 0), (0, shape.n_k - 1),
                                                            (shape.n_k - 1, shape.n_k - 1))]]
        mu = m.body_pos[idx.mu_body]
        np.testing.assert_allclose(np.linalg.norm(mu - corners, axis=1), d["L_ct"], rtol=1e-12)
        centre = np.array([d["L_net"] / 2, d["L_net"] / 2, 0])
        assert np.all(np.linalg.norm(mu - centre, axis=1) > np.linalg.norm(corners - centre, axis=1))
        # tether mass: 80 m of net thread on the intermediate masses
        np.testing.assert_allclose(
            m.body_mass[idx.tether_body].sum(), mat.rho * math.pi * d["r_thread"] ** 2 * CONFIG.tether_length,
            rtol=1e-12,
        )


def test_lumped_closing_mass_option():
    cfg = ModelConfig(lump_closing_mass=True)
    d = baseline()
    p0, p1 = design_params(d, None, CONFIG), design_params(d, None, cfg)
    closing = p1.thread_class == CLOSING
    m_close = d.material.rho * math.pi * cfg.closing_radius**2 * p1.thread_rest[closing].sum()
    assert math.isclose(p1.net_mass - p0.net_mass, m_close, rel_tol=1e-12)


def test_threads_connect_the_right_elements_and_start_unloaded(shape_models):
    shape = baseline().shape
    sm = shape_models[shape]
    m, p = design_model(sm, baseline())
    data = mujoco.MjData(m)
    mujoco.mj_forward(m, data)
    idx = sm.index
    lengths = data.ten_length[idx.thread_tendon]
    cls = p.thread_class
    # flat net at rest: net threads exactly at L0, corner threads at L_ct, closing at the perimeter distance
    np.testing.assert_allclose(lengths[cls == NET], p.L0, rtol=1e-12)
    np.testing.assert_allclose(lengths[cls == CORNER], baseline()["L_ct"], rtol=1e-12)
    np.testing.assert_allclose(lengths[cls == CLOSING], p.thread_rest[cls == CLOSING], rtol=1e-12)
    assert np.all(lengths[cls == TETHER] < p.thread_rest[cls == TETHER]), "main tether starts slack"
    assert np.isclose(lengths[cls == CLOSING].sum(), 4 * baseline()["L_net"])
    # no thread force at the start (closing segments need their winch control 1 / L_init)
    closing_act = idx.thread_actuator[cls == CLOSING]
    data.ctrl[closing_act] = 1.0 / p.thread_rest[cls == CLOSING]
    mujoco.mj_forward(m, data)
    np.testing.assert_allclose(data.actuator_force[idx.thread_actuator], 0.0, atol=1e-6)
    # closing segments run between consecutive perimeter points
    perim = perimeter_points(shape.n_k, shape.k_cls)
    for s in range(12):
        tid = idx.thread_tendon[np.flatnonzero(cls == CLOSING)[s]]
        adr = m.tendon_adr[tid]
        sites = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, m.wrap_objid[adr + j]) for j in range(2)]
        assert sites == [names.knot(*perim[s]), names.knot(*perim[(s + 1) % 12])]


def test_closing_winch_stiffness_follows_rest_length(shape_models):
    """Closing segment: F = EA (l / L_rest - 1) + c dl/dt with ctrl = 1 / L_rest, tension only."""
    sm = shape_models[baseline().shape]
    m, p = design_model(sm, baseline())
    data = mujoco.MjData(m)
    cls = p.thread_class
    t = np.flatnonzero(cls == CLOSING)[1]
    act = sm.index.thread_actuator[t]
    mujoco.mj_forward(m, data)
    length = data.ten_length[sm.index.thread_tendon[t]]
    for L_rest in (0.5 * length, 0.9 * length, 1.1 * length):
        data.ctrl[act] = 1.0 / L_rest
        mujoco.mj_forward(m, data)
        k = p.thread_ea[t] / L_rest
        expected = max(0.0, k * (length - L_rest))
        assert math.isclose(-data.actuator_force[act], expected, rel_tol=1e-9, abs_tol=1e-9)


def test_contacts_only_between_net_side_and_debris(shape_models):
    shape = baseline().shape
    sm = shape_models[shape]
    # debris lying across the net's middle: many knot spheres overlap it
    scen = Scenario(r_D=(11.0, 11.0, 0.5), euler_deg=(0.0, 90.0, 0.0))
    m, _ = design_model(sm, baseline(), scen)
    data = mujoco.MjData(m)
    mujoco.mj_forward(m, data)
    assert data.ncon > 0
    net_side = set(sm.index.knot_geom.tolist()) | {
        mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, names.mu_geom(i)) for i in range(1, 5)}
    for c in data.contact[: data.ncon]:
        pair = {int(c.geom1), int(c.geom2)}
        assert sm.index.debris_geom in pair
        assert (pair - {sm.index.debris_geom}) <= net_side


def test_debris_inertia_is_solid_cylinder():
    for geom in ("cylinder", "capsule"):
        cfg = ModelConfig(debris_geom=geom)
        m = mujoco.MjModel.from_xml_string(mjcf(baseline(), None, cfg))
        bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, names.DEBRIS)
        r, L, M = 1.95, 11.0, 9000.0
        np.testing.assert_allclose(m.body_inertia[bid], [M * (3 * r * r + L * L) / 12] * 2 + [M * r * r / 2])
        assert m.body_mass[bid] == M
