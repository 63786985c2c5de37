"""Initial positions, aiming points and final velocities (SPEC sections 2 and 4)."""

import numpy as np
import pytest

from tnmjx.control import aiming_points, final_velocities, mission_targets, mu_initial_positions
from tnmjx.design import Design, Timeline, baseline, reference_scenario
from tnmjx.errors import DesignError


def test_initial_positions_corners_and_distance():
    L_net, L_ct = 22.0, 2.0
    r0 = mu_initial_positions(L_net, L_ct)
    s = L_ct / np.sqrt(2)
    assert r0.shape == (4, 3)
    np.testing.assert_allclose(r0[0], [-s, -s, 0.0], atol=1e-15)
    np.testing.assert_allclose(r0[1], [L_net + s, -s, 0.0], atol=1e-15)
    np.testing.assert_allclose(r0[2], [-s, L_net + s, 0.0], atol=1e-15)
    np.testing.assert_allclose(r0[3], [L_net + s, L_net + s, 0.0], atol=1e-15)
    # L_ct from the corner knot (a L0, b L0, 0), away from the net's centre.
    corners = np.array([[0, 0, 0], [L_net, 0, 0], [0, L_net, 0], [L_net, L_net, 0]], dtype=float)
    np.testing.assert_allclose(np.linalg.norm(r0 - corners, axis=1), L_ct, rtol=1e-14)
    centre = np.array([L_net / 2, L_net / 2, 0.0])
    assert np.all(np.linalg.norm(r0 - centre, axis=1) > np.linalg.norm(corners - centre, axis=1))


def test_initial_positions_batched():
    L_net = np.array([19.0, 22.0, 25.0])
    L_ct = np.array([0.5, 1.0, 2.0])
    r0 = mu_initial_positions(L_net, L_ct)
    assert r0.shape == (3, 4, 3)
    for k in range(3):
        np.testing.assert_array_equal(r0[k], mu_initial_positions(L_net[k], L_ct[k]))


def test_aiming_points_signs_and_depth():
    r_D = np.array([9.0, 9.0, -60.0])
    rf = aiming_points(r_D, np.zeros(4), np.zeros(4))
    expected = np.array([[-3, -3, -65], [21, -3, -65], [-3, 21, -65], [21, 21, -65]], dtype=float)
    np.testing.assert_array_equal(rf, expected)
    dx = np.array([1.0, -2.0, 3.0, -4.0])
    dy = np.array([0.5, 0.25, -0.5, -1.0])
    rf2 = aiming_points(r_D, dx, dy)
    np.testing.assert_allclose(rf2 - rf, np.stack([dx, dy, np.zeros(4)], axis=1), atol=1e-15)


def test_final_velocity_formula():
    rng = np.random.default_rng(3)
    r0 = rng.normal(size=(5, 4, 3))
    rf = r0 + rng.normal(size=(5, 4, 3)) * 20
    v = rng.uniform(-1, 4, size=(5, 4))
    vf = final_velocities(r0, rf, v, 25.0)
    dist = np.linalg.norm(rf - r0, axis=-1)
    np.testing.assert_allclose(np.einsum("...j,...j->...", vf, (rf - r0) / dist[..., None]), dist / 25.0 + v)
    np.testing.assert_allclose(np.linalg.norm(np.cross(vf, rf - r0), axis=-1), 0.0, atol=1e-12)


def test_mission_targets_batched_over_designs():
    base = baseline()
    other = Design.from_parts(
        dx=(1.0, -1.0, 2.0, 0.0), dy=(0.0, 3.0, -2.0, 1.0), v=(0.5, 0.0, -0.5, 1.0), m_MU=2.5,
        r_thread=0.001, r_corner=0.001, L_net=20.0, L_ct=1.0, thruster=3, material=2, N_k=13, K_cls=0,
    )
    scen, tl = reference_scenario(), Timeline()
    batch = mission_targets([base, other], scen, tl)
    single = mission_targets(other, scen, tl)
    assert batch.r_0.shape == batch.v_final.shape == (2, 4, 3)
    for name in batch._fields:
        np.testing.assert_array_equal(getattr(batch, name)[1], getattr(single, name))
    np.testing.assert_allclose(batch.mass, [2.0 + 0.37, 2.5 + 0.6])
    np.testing.assert_allclose(batch.F_max, [8.9, 6.1])
    np.testing.assert_allclose(batch.I_sp, [60.0, 277.0])
    np.testing.assert_array_equal(batch.v_0, 0.0)
    np.testing.assert_allclose(batch.r_final[1], aiming_points(np.array(scen.r_D), other.dx, other.dy))


def test_bad_inputs():
    with pytest.raises(DesignError, match="L_ct") as err:
        mu_initial_positions(22.0, -1.0)
    assert err.value.field == "L_ct" and err.value.allowed == "> 0"
    with pytest.raises(DesignError, match="L_net"):
        mu_initial_positions(np.nan, 1.0)
    with pytest.raises(DesignError, match="dx"):
        aiming_points(np.zeros(3), np.zeros(3), np.zeros(4))
    with pytest.raises(DesignError, match="r_D"):
        aiming_points(np.zeros(2), np.zeros(4), np.zeros(4))
    with pytest.raises(DesignError, match="t_f"):
        final_velocities(np.zeros((4, 3)), np.ones((4, 3)), np.zeros(4), 0.0)
    with pytest.raises(DesignError, match="designs"):
        mission_targets([], reference_scenario(), Timeline())
