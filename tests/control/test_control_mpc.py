"""The batched JAX MPC against osqp, in closed loop, and its input checks (SPEC section 4)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from tnmjx.control import (
    MPCConfig,
    horizon_reference,
    init,
    minimum_energy_path,
    mpc_qp,
    osqp_ref,
    reference_state,
    step,
    step_jit,
    zoh_double_integrator,
)
from tnmjx.design import THRUSTERS
from tnmjx.errors import DesignError, TnmjxError

T_F = 25.0
DT = 0.05


def _random_problem(seed, B):
    """Random masses, thrusters, reference paths, times and measured states, many heavily saturated."""
    rng = np.random.default_rng(seed)
    thr = rng.integers(0, len(THRUSTERS), B)
    mass = rng.uniform(2.0, 3.0, B) + np.array([THRUSTERS[k].m_T for k in thr])
    F_max = np.array([THRUSTERS[k].F_max for k in thr])
    r0 = rng.normal(size=(B, 4, 3)) * 10
    rf = r0 + rng.normal(size=(B, 4, 3)) * 40
    vf = rng.normal(size=(B, 4, 3)) * 2
    path = minimum_energy_path(r0, np.zeros_like(r0), rf, vf, T_F)
    t = rng.uniform(0.0, 27.0, B)  # some horizons reach past t_f
    r, v, _ = reference_state(path, t[:, None])
    scale = rng.choice([0.0, 0.01, 0.1, 1.0, 10.0, 50.0], size=(B, 1, 1))
    x = np.concatenate([r, v], axis=-1)
    x = x + scale * rng.normal(size=(B, 4, 6)) * np.array([1, 1, 1, 0.2, 0.2, 0.2])
    return mass, F_max, path, t, x


def _osqp_plans(mass, F_max, state, t, x):
    config = state.config
    xr = np.asarray(horizon_reference(state.path, t, config))
    B = mass.shape[0]
    plans = np.zeros((B, 4, config.horizon, 3))
    costs = np.zeros((B, 4))
    for b in range(B):
        A, Bm = zoh_double_integrator(mass[b], DT)
        for i in range(4):
            plans[b, i], costs[b, i] = osqp_ref.solve_mpc_osqp(A, Bm, x[b, i], xr[b, i], F_max[b] / np.sqrt(3), config)
    return plans, costs, xr


def _plan_per_mu(plan):
    B, N, _ = plan.shape
    return np.moveaxis(np.asarray(plan).reshape(B, N, 4, 3), 2, 1)  # (B, 4, N, 3)


def test_matches_osqp_on_1000_random_states():
    B = 250  # x 4 MUs = 1000 QPs
    mass, F_max, path, t, x = _random_problem(0, B)
    state = init(mass, F_max, path)
    step_j = step_jit
    force, cold = step_j(x, t, state)
    # Warm start from a random feasible plan takes the other branch of the solver.
    rng = np.random.default_rng(1)
    u_max = F_max / np.sqrt(3)
    random_plan = rng.uniform(-1, 1, size=cold.plan.shape) * u_max[:, None, None]
    _, warm = step_j(x, t, state.replace(plan=jnp.asarray(random_plan)))
    plans_osqp, _, xr = _osqp_plans(mass, F_max, state, t, x)

    saturated = 0
    for result in (cold, warm):
        assert bool(jnp.all(result.residual <= 1e-9 * u_max[:, None, None]))
        plans = _plan_per_mu(result.plan)
        # Bounds are never violated, not even by round-off.
        assert np.all(np.abs(plans) <= u_max[:, None, None, None])
        err = np.abs(plans - plans_osqp).max(axis=(1, 2, 3))
        assert np.all(err <= 1e-3 * F_max), err.max()
        for b in range(B):
            A, Bm = zoh_double_integrator(mass[b], DT)
            for i in range(4):
                J = osqp_ref.mpc_cost(A, Bm, x[b, i], xr[b, i], plans[b, i], state.config)
                J_ref = osqp_ref.mpc_cost(A, Bm, x[b, i], xr[b, i], plans_osqp[b, i], state.config)
                # Relative 1e-4; the 1e-12 floor only matters where both are ~0 (state on the reference).
                assert abs(J - J_ref) <= 1e-4 * J_ref + 1e-12, (b, i, J, J_ref)
        saturated = np.sum(np.abs(plans[:, :, 0]) == u_max[:, None, None])
    on = t < T_F
    np.testing.assert_array_equal(np.asarray(force)[on], _plan_per_mu(cold.plan)[on, :, 0])
    np.testing.assert_array_equal(np.asarray(force)[~on], 0.0)
    assert saturated > 500, "the sample must include heavily saturated cases"


def test_condensed_objective_equals_spec_cost():
    B = 6
    mass, F_max, path, t, x = _random_problem(2, B)
    state = init(mass, F_max, path)
    H, g, c, _ = mpc_qp(x, t, state)
    rng = np.random.default_rng(3)
    U = rng.normal(size=g.shape)
    J = np.asarray(0.5 * jnp.sum(U * (H @ U), axis=1) + jnp.sum(g * U, axis=1) + c).reshape(B, 4, 3).sum(-1)
    xr = np.asarray(horizon_reference(state.path, t, state.config))
    Umu = _plan_per_mu(U)
    for b in range(B):
        A, Bm = zoh_double_integrator(mass[b], DT)
        for i in range(4):
            J_ref = osqp_ref.mpc_cost(A, Bm, x[b, i], xr[b, i], Umu[b, i], state.config)
            np.testing.assert_allclose(J[b, i], J_ref, rtol=1e-10)


def test_osqp_backend_matches():
    B = 4
    mass, F_max, path, t, x = _random_problem(4, B)
    f_jax, s_jax = step_jit(x, t, init(mass, F_max, path))
    f_osqp, s_osqp = step(x, t, init(mass, F_max, path, MPCConfig(backend="osqp")))
    np.testing.assert_allclose(f_jax, f_osqp, atol=1e-3 * F_max.min())
    np.testing.assert_allclose(s_jax.plan, s_osqp.plan, atol=1e-3 * F_max.min())
    with pytest.raises(TnmjxError, match="osqp"):
        step_jit(x, t, init(mass, F_max, path, MPCConfig(backend="osqp")))
    # The set-up-once solver of the benchmark loop gives the same plans, tick after tick.
    state = init(mass, F_max, path)
    xr = np.asarray(horizon_reference(state.path, t, state.config))
    A, Bm = zoh_double_integrator(mass[0], DT)
    solver = osqp_ref.OsqpMPC(A, Bm, F_max[0] / np.sqrt(3), state.config)
    for i in range(4):
        u = solver.solve(x[0, i], xr[0, i])
        np.testing.assert_allclose(u, _plan_per_mu(s_osqp.plan)[0, i], atol=1e-6)


def _closed_loop(mass, F_max, path, x0, n_ticks):
    """Ideal double integrator (exact ZOH, no net) under the MPC; returns states and forces per tick."""
    state = init(mass, F_max, path)
    A, Bm = zoh_double_integrator(jnp.asarray(mass), DT)

    def tick(carry, k):
        x, state = carry
        force, state = step(x, k * DT, state)
        x_next = jnp.einsum("bij,bmj->bmi", A, x) + jnp.einsum("bij,bmj->bmi", Bm, force)
        return (x_next, state), (x, force, state.iterations)

    (x_end, _), (xs, forces, iters) = jax.jit(lambda x, s: jax.lax.scan(tick, (x, s), jnp.arange(n_ticks)))(
        jnp.asarray(x0), state
    )
    return np.asarray(x_end), np.asarray(xs), np.asarray(forces), np.asarray(iters)


def _targets(L_net=22.0, L_ct=2.0):
    from tnmjx.control import aiming_points, final_velocities, mu_initial_positions

    r0 = mu_initial_positions(L_net, L_ct)
    rf = aiming_points(np.array([9.0, 9.0, -60.0]), np.zeros(4), np.zeros(4))
    vf = final_velocities(r0, rf, np.zeros(4), T_F)
    return r0, rf, vf


def test_closed_loop_unsaturated_reaches_target():
    """The reference mission (baseline net, no offsets) flown by the baseline and the heaviest MU."""
    r0, rf, vf = _targets()
    mass = np.array([2.0 + THRUSTERS[0].m_T, 3.0 + THRUSTERS[2].m_T])
    F_max = np.array([THRUSTERS[0].F_max, THRUSTERS[2].F_max])
    path = minimum_energy_path(
        np.broadcast_to(r0, (2, 4, 3)), np.zeros((2, 4, 3)), np.broadcast_to(rf, (2, 4, 3)), vf, T_F
    )
    x0 = np.concatenate([np.broadcast_to(r0, (2, 4, 3)), np.zeros((2, 4, 3))], axis=-1)
    n_ticks = int(round(T_F / DT))
    x_end, _, forces, _ = _closed_loop(mass, F_max, path, x0, n_ticks)
    assert np.all(np.abs(forces) < F_max[:, None, None] / np.sqrt(3) * 0.9), "must stay unsaturated"
    pos_err = np.linalg.norm(x_end[..., :3] - rf, axis=-1)
    vel_err = np.linalg.norm(x_end[..., 3:] - vf, axis=-1)
    assert pos_err.max() <= 0.01, pos_err
    assert vel_err.max() <= 0.01, vel_err


def test_closed_loop_saturated_applies_exact_bound():
    r0, rf, vf = _targets()
    mass = np.array([2.0 + THRUSTERS[1].m_T])
    F_max = np.array([THRUSTERS[1].F_max])
    u_max = F_max[0] / np.sqrt(3)
    path = minimum_energy_path(r0[None], np.zeros((1, 4, 3)), rf[None], vf[None], T_F)
    # Start 30 m off the path along each axis and 2 m/s off: the MPC saturates for seconds.
    x0 = np.concatenate([r0[None] + 30.0, np.full((1, 4, 3), 2.0)], axis=-1)
    x_end, xs, forces, iters = _closed_loop(mass, F_max, path, x0, 200)
    mag = np.abs(forces)
    assert np.all(mag <= u_max)
    at_bound = mag == u_max
    near_bound = mag >= u_max * (1 - 1e-9)
    np.testing.assert_array_equal(at_bound, near_bound)  # saturated means exactly +-F_max/sqrt(3)
    assert np.all(at_bound[:20]), "the first second is saturated on every axis of every MU"
    assert at_bound.sum() > 20 * 12
    assert np.any(~at_bound[150:]), "tracking resumes once the offset is taken out"
    assert iters.max() <= 30


def test_thrust_off_after_t_f():
    mass, F_max, path, _, x = _random_problem(5, 4)
    force, _ = step_jit(x, np.full(4, T_F), init(mass, F_max, path))
    np.testing.assert_array_equal(force, 0.0)
    force, _ = step_jit(x, np.array([T_F - DT, T_F + DT, T_F - 2 * DT, 30.0]), init(mass, F_max, path))
    force = np.asarray(force)
    assert np.all(np.any(force[[0, 2]] != 0, axis=(1, 2))) and np.all(force[[1, 3]] == 0)


def test_vmap_over_groups_matches_batch():
    mass, F_max, path, t, x = _random_problem(6, 4)
    f_all, _ = step_jit(x, t, init(mass, F_max, path))
    split = lambda a: a.reshape((2, 2) + a.shape[1:])
    path2 = type(path)(*(split(np.asarray(a)) for a in path))
    f_groups = jax.jit(jax.vmap(lambda m, F, p, x, t: step(x, t, init(m, F, p))[0]))(
        split(mass), split(F_max), path2, split(x), split(t)
    )
    np.testing.assert_allclose(f_groups.reshape(f_all.shape), f_all, atol=1e-12)


def test_float32_runs():
    mass, F_max, path, t, x = _random_problem(7, 4)
    with jax.enable_x64(False) if hasattr(jax, "enable_x64") else jax.experimental.enable_x64(False):
        state = init(jnp.asarray(mass, jnp.float32), F_max, path)
        f32, s32 = step_jit(jnp.asarray(x, jnp.float32), jnp.asarray(t, jnp.float32), state)
    f64, _ = step_jit(x, t, init(mass, F_max, path))
    assert f32.dtype == jnp.float32
    np.testing.assert_allclose(f32, f64, atol=1e-3 * F_max.min())


def test_bad_inputs():
    mass, F_max, path, t, x = _random_problem(8, 2)
    for bad in (np.array([2.5, 0.0]), np.array([2.5, -1.0]), np.array([2.5, np.nan])):
        with pytest.raises(DesignError, match="mass") as err:
            init(bad, F_max, path)
        assert err.value.allowed
    with pytest.raises(DesignError, match="F_max"):
        init(mass, np.array([5.0, 0.0]), path)
    with pytest.raises(DesignError, match="F_max"):
        init(mass, np.array([5.0]), path)
    with pytest.raises(DesignError, match="mass"):
        init(mass[:, None], F_max, path)
    with pytest.raises(DesignError, match="path"):
        init(mass, F_max, type(path)(*(np.asarray(a)[:, :3] for a in path)))
    state = init(mass, F_max, path)
    with pytest.raises(DesignError, match="measured_state"):
        step(x[..., :3], t, state)
    with pytest.raises(DesignError, match="measured_state"):
        step(x[:1], t, state)
    bad_x = x.copy()
    bad_x[1, 2, 4] = np.nan
    with pytest.raises(DesignError, match="measured_state") as err:
        step(bad_x, t, state)
    assert "finite" in str(err.value)
    with pytest.raises(DesignError, match="horizon"):
        MPCConfig(horizon=0)
    with pytest.raises(DesignError, match="backend"):
        MPCConfig(backend="cvxpy")
