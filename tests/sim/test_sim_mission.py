"""The mission: closing and locking, the winch stall, tension failures, the baseline capture.

Production-like fidelity (threads at a tenth of their stiffness, stability-bound step)
keeps these whole-mission tests short; the fidelity contract
(benchmarks/fidelity.py) is what relates it to the reference.
"""

import dataclasses

import mujoco
import numpy as np
import pytest

from tnmjx.design import Scenario, Timeline, baseline, reference_scenario
from tnmjx.model import build_shape
from tnmjx.model.params import CLOSING, design_params
from tnmjx.sim import Fidelity, MissionConfig, SimConfig, simulate
from tnmjx.sim.engine_c import CEngine
from tnmjx.sim.mission import THREAD_CLASS_CODES, run_mission

FAST = Fidelity(name="test", stiffness_scale=0.1)  # step: 0.9 x the stability bound
FAR = Scenario(r_D=(400.0, 400.0, -400.0))
#: thrust for one tick only, closing from 0.1 s, 10 s of reel-in: a free net in empty space
FREE_CLOSING = MissionConfig(timeline=Timeline(t_f=0.05, t_close=0.1, t_end=10.1))


@pytest.fixture(scope="module")
def baseline_shape():
    return build_shape(baseline().shape)


#: the baseline with corner threads of 0.1 mm: limit 94 N, 47 N with a safety factor of 2; they
#: carry about 86 N in this capture (the baseline's own, 1 mm, carry about 400 N of their 4.7 kN)
THIN = baseline().replace(r_corner=1e-4)
SAFETY_2 = MissionConfig(tension_safety_factor=2.0)


@pytest.fixture(scope="module")
def capture_batch(baseline_shape):
    """The baseline and THIN in the reference scenario, whole mission, one C-engine batch, frames at 20 Hz."""
    config = SimConfig(fidelity=FAST, frame_rate=20.0, mission=SAFETY_2)
    return simulate(baseline_shape, [baseline(), THIN], reference_scenario(), config)


@pytest.fixture(scope="module")
def baseline_capture(capture_batch):
    return capture_batch


def test_free_net_locks_all_twelve(baseline_shape):
    out = simulate(baseline_shape, [baseline()], FAR, SimConfig(fidelity=FAST, mission=FREE_CLOSING))
    assert out.failure[0] == "none"
    assert out.n_locked[0] == 12 and out.locked[0].all()
    assert out.peak_tension[0, CLOSING] <= 200.0 + 1e-9, "the winch caps closing tension at T_stall"
    assert np.isnan(out.first_contact[0])


def test_a_thread_never_pulled_peaks_at_plus_zero(baseline_shape):
    """In the first 0.3 s the main tether never goes taut: its peak is +0.0, not -0.0 (the net, corner and
    closing threads are pulled, so every class's peak is non-negative with its sign bit clear)."""
    mission = MissionConfig().shortened(0.3)
    out = simulate(baseline_shape, [baseline()], reference_scenario(), SimConfig(fidelity=FAST, mission=mission))
    peak = out.peak_tension[0]
    assert peak[THREAD_CLASS_CODES["tether"]] == 0.0, peak
    assert not np.signbit(peak).any(), peak


def test_a_pending_stop_ends_the_mission_loop(baseline_shape, monkeypatch):
    """The mission loop checks for a SIGTERM whose raise was lost (tnmjx.command.check_stop)."""
    import signal

    from tnmjx import command

    monkeypatch.setattr(command, "_pending", [signal.SIGTERM])
    with pytest.raises(command.Terminated):
        run_mission(CEngine, baseline_shape, [baseline()], FAR, FREE_CLOSING, FAST)


def test_segment_held_open_stalls_and_does_not_lock(baseline_shape):
    d = baseline()
    p = design_params(d)
    idx = baseline_shape.index
    closing = np.flatnonzero(p.thread_class == CLOSING)
    held = 1  # the middle segment of edge b = 0: between perimeter points (c, 0) and (N_k-1-c, 0)
    ends = idx.thread_bodies[closing[held]]

    def pin(_, model):
        model.body_mass[ends] = 1e7  # its two anchor knots cannot be moved by the threads
        mujoco.mj_setConst(model, mujoco.MjData(model))

    mission = FREE_CLOSING
    out = run_mission(CEngine, baseline_shape, [d], FAR, mission, FAST, model_hook=pin)
    assert out.failure[0] == "none"
    assert not out.locked[0, held]
    assert out.n_locked[0] == 11
    assert out.closing_tension[0, held] == pytest.approx(mission.T_stall, rel=0.02)
    assert out.peak_tension[0, CLOSING] <= mission.T_stall + 1e-9
    # no closing thread anywhere near its 9.4 kN limit under the force-limited winch
    assert out.peak_tension[0, CLOSING] < 0.05 * design_params(d).thread_tmax[closing].min()


def test_overloaded_thread_fails_only_its_rollout(capture_batch):
    out = capture_batch
    assert out.failure.tolist() == ["none", "tension"]
    p = design_params(THIN)
    assert p.thread_class[out.failed_thread[1]] == 1, "a corner thread"
    assert 0 < out.failure_time[1] <= 35.0
    assert out.cqi[1] == SAFETY_2.failed_cqi and out.n_locked[1] == 0 and not out.success[1]
    assert out.peak_tension[1, 1] > 94.25 / 2
    assert np.all(out.timestep <= out.dt_bound), "a physical failure, not an unstable step"
    # the failed rollout is frozen from its failure on; the other ran to the end
    assert np.isnan(out.failure_time[0]) and out.success[0]


def test_non_finite_state_is_a_numerical_failure(baseline_shape):
    """A step far past the stability bound diverges; with no tension limit to hit first, it is numerical."""
    mission = dataclasses.replace(MissionConfig().shortened(1.0), tension_safety_factor=1e-30)
    unstable = Fidelity(name="unstable", timestep=2.5e-3)
    out = simulate(baseline_shape, [baseline()], reference_scenario(), SimConfig(fidelity=unstable, mission=mission))
    assert out.timestep > out.dt_bound[0]
    assert out.failure[0] == "numerical"
    assert out.cqi[0] == mission.failed_cqi and not out.success[0] and out.n_locked[0] == 0


def test_baseline_capture_succeeds(baseline_capture):
    out = baseline_capture
    assert out.failure[0] == "none"
    assert out.success[0], out.row(0)
    assert out.n_locked[0] == 12
    assert out.cqi[0] < 2.5 and out.inside[0]
    assert 20.0 < out.first_contact[0] < 25.0
    assert 0.05 < out.fuel[0] < 0.5
    # tether slack in a nominal capture: far below its limit
    assert out.peak_tension[0, 3] < 0.1 * design_params(baseline()).thread_tmax[-1]
    traj = out.trajectory
    assert traj.qpos.shape[1] == len(traj.t) and traj.t[-1] == pytest.approx(35.0)


def _cylinder_distance(points, centre, axis, radius, half):
    """Signed distance from points (K, 3) to a solid cylinder."""
    rel = points - centre
    h = rel @ axis
    radial = np.linalg.norm(rel - np.outer(h, axis), axis=1)
    dr, dh = radial - radius, np.abs(h) - half
    outside = np.hypot(np.maximum(dr, 0), np.maximum(dh, 0))
    inside = np.minimum(np.maximum(dr, dh), 0)
    return outside + inside


def _segment_hits_triangle(p0, p1, a, b, c):
    """Whether the segment p0-p1 crosses triangle abc (Moller-Trumbore)."""
    d = p1 - p0
    e1, e2 = b - a, c - a
    h = np.cross(d, e2)
    det = e1 @ h
    if abs(det) < 1e-12:
        return False
    s = p0 - a
    u = (s @ h) / det
    q = np.cross(s, e1)
    v = (d @ q) / det
    t = (e2 @ q) / det
    return 0 <= u <= 1 and 0 <= v <= 1 and u + v <= 1 and 0 <= t <= 1


def test_draped_net_is_not_pierced(baseline_capture, baseline_shape):
    """No knot sphere penetrates the debris by more than 2 cm, and no mesh cell is cut by its axis."""
    out, sm = baseline_capture, baseline_shape
    idx = sm.index
    model, p = __import__("tnmjx.model", fromlist=["design_model"]).design_model(sm, baseline())
    cfg = sm.config
    n = sm.shape.n_k
    worst = -np.inf
    for f, t in enumerate(out.trajectory.t):
        if t < out.first_contact[0]:
            continue
        q = out.trajectory.qpos[0, f]
        knots = model.body_pos[idx.knot_body] + q[idx.knot_qpos]
        centre = q[idx.debris_qpos : idx.debris_qpos + 3]
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, q[idx.debris_qpos + 3 : idx.debris_qpos + 7])
        axis = R.reshape(3, 3)[:, 2]
        dist = _cylinder_distance(knots, centre, axis, cfg.debris_radius, cfg.debris_length / 2)
        worst = max(worst, float((p.knot_radius - dist).max()))
        # the debris' axis (its solid core) must not pass through any mesh cell
        p0, p1 = centre - axis * cfg.debris_length / 2, centre + axis * cfg.debris_length / 2
        grid = knots.reshape(n, n, 3)
        for a in range(n - 1):
            for b in range(n - 1):
                k00, k10, k01, k11 = grid[a, b], grid[a + 1, b], grid[a, b + 1], grid[a + 1, b + 1]
                assert not _segment_hits_triangle(p0, p1, k00, k10, k11), f"cell ({a},{b}) cut at t={t:.2f}"
                assert not _segment_hits_triangle(p0, p1, k00, k11, k01), f"cell ({a},{b}) cut at t={t:.2f}"
    assert worst <= 0.02, f"knot sphere penetration {worst:.3f} m"


def test_outcome_does_not_depend_on_the_batch(baseline_shape):
    """Each design steps at its own stability bound: alone or in a batch, the same outcome."""
    cfg = SimConfig(fidelity=FAST, mission=MissionConfig().shortened(1.0))
    a, b, c = baseline(), baseline().replace(r_thread=5e-4), baseline().replace(L_net=24.0)
    alone = simulate(baseline_shape, [a], reference_scenario(), cfg)
    batch = simulate(baseline_shape, [c, b, a], reference_scenario(), cfg)
    assert len(set(np.round(batch.dt_bound, 8))) == 3, "three different stability bounds"
    assert alone.failure.dtype == batch.failure.dtype == np.dtype("U9"), "failure labels never truncated"
    for key, value in alone.row(0).items():
        other = batch.row(2)[key]
        assert value == other or (value != value and other != other), key


def test_concatenate_keeps_the_longest_failure_label():
    """Sub-batches whose failure arrays differ in string width merge without truncation."""
    from tnmjx.sim.mission import Outcomes, concatenate

    def part(failure):
        b = len(failure)
        z, i = np.zeros(b), np.zeros(b, int)
        return Outcomes(fuel=z, cqi=z, n_locked=i, success=np.zeros(b, bool), failure=np.array(failure),
                        failure_time=z, failed_thread=i - 1, peak_tension=np.zeros((b, 4)), V_n=z, S_n=z, q_n=z,
                        inside=np.zeros(b, bool), first_contact=z, locked=np.zeros((b, 12), bool),
                        closing_tension=np.zeros((b, 12)), wall_time=1.0, timestep=1e-4, dt_bound=z)

    merged = concatenate([(np.array([0, 2]), part(["none", "none"])), (np.array([1]), part(["tension"]))], 3)
    assert list(merged.failure) == ["none", "tension", "none"]
    merged = concatenate([(np.array([1]), part(["numerical"])), (np.array([0]), part(["none"]))], 2)
    assert list(merged.failure) == ["none", "numerical"]
