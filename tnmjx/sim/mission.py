"""The capture mission, engine-independent (SPEC sections 3-5).

A mission is a loop over control ticks (20 Hz).  At each tick the loop

1. reads the MUs' states and asks the batched JAX MPC for thrust (zero from
   t_f on);
2. plans the closing winch over the tick (see :func:`winch_plan`);
3. hands the engine one control period of open-loop controls, and gets back
   the state at its end plus per-step reductions (peak thread tensions,
   shortest closing lengths, finiteness);
4. books fuel, locks, tension failures (a failed rollout is frozen and
   dropped from later ticks; it never stops the batch) and numerical failures.

At t_end the metrics of SPEC section 5 are taken.  Engines implement
:class:`Engine`; :mod:`tnmjx.sim.engine_c` and :mod:`tnmjx.sim.engine_mjx`
are the two.

The winch (SPEC section 2, closing mechanism) is written by hand: no library
models a force-limited reel.  A segment whose tension (spring plus damping)
is below T_stall at the start of a control period is reeled in over that
period on the schedule (rate reel_fraction L_init / T_stroke, floor
reel_floor L_init, stiffness EA / L_rest); one at or above T_stall is held
(L_rest constant) for the period.  Because the stall decision is taken at
20 Hz while the physics steps much faster, the closing actuators' force is
also capped at T_stall inside MuJoCo (``actuator_forcerange``): a segment
never carries more than T_stall, so a segment held open stalls at T_stall
exactly instead of overshooting by up to k times one period's reel-in
**[choice]**.  Above T_stall the drum thus slips rather than holding rigidly.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Protocol

import mujoco
import numpy as np

from tnmjx.command import check_stop
from tnmjx.design import Design, Scenario
from tnmjx.model.fields import ShapeModel, design_model
from tnmjx.model.params import CLOSING, CORNER, NET, TETHER, DesignParams
from tnmjx.sim.config import REFERENCE, Fidelity, MissionConfig
from tnmjx.sim.metrics import capture_quality

FAILURE_NONE, FAILURE_TENSION, FAILURE_NUMERICAL = "none", "tension", "numerical"
#: dtype of ``Outcomes.failure``: wide enough for every label whatever a batch's rollouts ended in
#: (``astype(str)`` would give "<U4" to an all-"none" batch, and a merge would cut "tension" to "tens").
FAILURE_DTYPE = np.dtype(f"U{max(map(len, (FAILURE_NONE, FAILURE_TENSION, FAILURE_NUMERICAL)))}")
THREAD_CLASS_CODES = {"net": NET, "corner": CORNER, "closing": CLOSING, "tether": TETHER}


@dataclasses.dataclass(frozen=True)
class Outcomes:
    """What a batch of B missions produced.

    Attributes:
        fuel: (B,) propellant mass, kg.
        cqi: (B,) I_CQI (failed_cqi for a failed rollout).
        n_locked: (B,) int, locked closing segments N_L (0 for a failed rollout).
        success: (B,) bool, I_CQI <= 2.5 and N_L = 12, no failure.
        failure: (B,) str, "none", "tension" or "numerical".
        failure_time: (B,) s, time of the failure (nan if none).
        failed_thread: (B,) int, thread index that broke (-1 if none).
        peak_tension: (B, 4) N, largest tension of the net, corner, closing
            and tether threads over the mission.
        V_n, S_n, q_n: (B,) hull volume (m^3), area (m^2), CoM distance (m).
        inside: (B,) bool, debris CoM inside the knots' hull (diagnostic).
        first_contact: (B,) s, first contact of the debris with a knot or MU
            (to the physics step; nan if none).
        locked: (B, 12) bool, which closing segments locked.
        closing_tension: (B, 12) N, closing-segment tensions at the end.
        wall_time: wall seconds for the whole batch.
        timestep: physics step used, s (the smallest, where sub-batches
            stepped differently; each design steps at its own bound).
        dt_bound: (B,) s, each design's explicit stability bound
            (:func:`stable_timestep`) with the fidelity's stiffness; a step
            above it makes tension failures numerical artefacts.
        trajectory: optional :class:`Trajectory`.
    """

    fuel: np.ndarray
    cqi: np.ndarray
    n_locked: np.ndarray
    success: np.ndarray
    failure: np.ndarray
    failure_time: np.ndarray
    failed_thread: np.ndarray
    peak_tension: np.ndarray
    V_n: np.ndarray
    S_n: np.ndarray
    q_n: np.ndarray
    inside: np.ndarray
    first_contact: np.ndarray
    locked: np.ndarray
    closing_tension: np.ndarray
    wall_time: float
    timestep: float
    dt_bound: np.ndarray
    trajectory: Trajectory | None = None

    def __len__(self) -> int:
        return len(self.fuel)

    def row(self, i: int) -> dict:
        """Outcome of rollout ``i`` as a plain dict."""
        return {
            "fuel": float(self.fuel[i]), "cqi": float(self.cqi[i]), "n_locked": int(self.n_locked[i]),
            "success": bool(self.success[i]), "failure": str(self.failure[i]),
            "failure_time": float(self.failure_time[i]), "failed_thread": int(self.failed_thread[i]),
            **{f"peak_{c}": float(self.peak_tension[i, k]) for c, k in THREAD_CLASS_CODES.items()},
            "V_n": float(self.V_n[i]), "S_n": float(self.S_n[i]), "q_n": float(self.q_n[i]),
            "inside": bool(self.inside[i]), "first_contact": float(self.first_contact[i]),
        }


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """Positions sampled at a frame rate (never every physics step).

    Attributes:
        t: (F,) s.
        qpos: (B, F, nq) generalized positions (the model's layout).
        thrust: (B, F, 4, 3) N, the thrust held at each frame.
    """

    t: np.ndarray
    qpos: np.ndarray
    thrust: np.ndarray


@dataclasses.dataclass(frozen=True)
class ChunkResult:
    """What an engine returns for one control period of the active rollouts (A of them).

    Attributes:
        qpos: (A, nq), qvel: (A, nv) at the end of the period.
        min_force: (A, T) most negative thread actuator force over the steps (= -peak tension), N.
        min_closing: (A, 12) shortest closing length over the steps, m.
        closing_len, closing_rate: (A, 12) at the end, m and m/s.
        contact_step: (A,) int, first step (1-based) of the period with a
            debris contact, -1 if none.
        finite: (A,) bool, every step finite and in sequence.
    """

    qpos: np.ndarray
    qvel: np.ndarray
    min_force: np.ndarray
    min_closing: np.ndarray
    closing_len: np.ndarray
    closing_rate: np.ndarray
    contact_step: np.ndarray
    finite: np.ndarray


class Engine(Protocol):
    """A physics engine for a batch of B models of one shape."""

    def chunk(self, active: np.ndarray, ctrl: np.ndarray) -> ChunkResult:
        """Advance the rollouts ``active`` (A,) int by ctrl.shape[1] steps under ``ctrl`` (A, n, nu)."""

    def close(self) -> None:
        """Release threads and buffers."""


def stable_timestep(model, index, stiffness_scale: float = 1.0, closing_floor: float = 1.0) -> float:
    """Explicit stability bound of the thread network of a model with a design applied, s.

    Gershgorin's bound on the largest eigenvalue of M^-1 K gives, body by
    body, omega_i^2 <= 2 sum_j k_j / m_i over the threads j at body i, and
    the semi-implicit Euler step is stable below 2 / omega_max:
    dt_i = sqrt(2 m_i / sum_j k_j).  Returns the smallest dt_i.  The thread
    stiffness is read from the actuators (k = -biasprm[1]; closing segments
    EA / L at ``closing_floor`` times their current length).  The mission
    uses their initial stiffness: a reeled-in segment is stiffer, but its
    force is capped at T_stall, which bounds what an unstable step could do.
    """
    act = index.thread_actuator
    k = -model.actuator_biasprm[act, 1]
    closing = model.actuator_gainprm[act, 1] != 0
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    k = np.where(closing, -model.actuator_gainprm[act, 1] / (closing_floor * data.ten_length[index.thread_tendon]), k)
    ksum = np.zeros(model.nbody)
    np.add.at(ksum, index.thread_bodies[:, 0], k * stiffness_scale)
    np.add.at(ksum, index.thread_bodies[:, 1], k * stiffness_scale)
    bodies = np.flatnonzero(ksum > 0)
    return float(np.min(np.sqrt(2.0 * model.body_mass[bodies] / ksum[bodies])))


def steps_per_period(dt: float, dt_control: float, ladder: bool = True) -> int:
    """Physics steps per control period for a step of at most ``dt``.

    With ``ladder`` (automatic steps) the count is rounded up to the ladder round(2^(k/4)), k = 0, 1, ... (at
    most 19 % more steps than needed): designs whose stability bounds differ
    a little then share a step, so a batch of random designs of one shape
    falls into a few groups that step together (``mujoco.rollout`` spreads a
    group over the cores; a group of one uses one core).
    """
    need = max(1, math.ceil(dt_control / dt - 1e-9))
    if not ladder:
        return need
    k = max(0, math.floor(4 * math.log2(need)) - 1)
    while round(2 ** (k / 4)) < need:
        k += 1
    return int(round(2 ** (k / 4)))


def design_steps(shape_model: ShapeModel, design: Design, scenario: Scenario, fidelity: Fidelity,
                 mission: MissionConfig) -> int:
    """Steps per control period that ``design`` needs at ``fidelity`` (its own stability bound).

    A design's step depends on that design alone, so its outcome does not
    depend on the batch it is simulated in; :func:`tnmjx.sim.simulate` groups
    a batch by this number.
    """
    if fidelity.timestep is not None:
        return steps_per_period(fidelity.timestep, mission.timeline.dt_control, ladder=False)
    m, _ = design_model(shape_model, design, scenario)
    dt = fidelity.dt_safety * stable_timestep(m, shape_model.index, fidelity.stiffness_scale)
    return steps_per_period(dt, mission.timeline.dt_control)


def prepare_models(
    shape_model: ShapeModel, designs: list[Design], scenario: Scenario, fidelity: Fidelity, mission: MissionConfig
):
    """Per-design C models with the fidelity applied, and the batch's time step.

    With an automatic step (``fidelity.timestep is None``) the batch steps at
    the smallest of its designs' steps; :func:`tnmjx.sim.simulate` only forms
    batches whose designs need the same step.

    Returns:
        (models, params, dt, n_sub): MjModels and DesignParams per design, the
        physics step and the number of steps per control period.
    """
    models, params = [], []
    for d in designs:
        m, p = design_model(shape_model, d, scenario)
        models.append(m)
        params.append(p)
    dt_control = mission.timeline.dt_control
    idx = shape_model.index
    for m, p in zip(models, params, strict=True):
        # The winch caps a closing segment's tension at T_stall (see the module doc).
        m.actuator_forcerange[idx.thread_actuator[p.thread_class == CLOSING], 0] = -mission.T_stall
    if fidelity.timestep is None:
        dt = fidelity.dt_safety * min(
            stable_timestep(m, idx, fidelity.stiffness_scale) for m in models
        )
    else:
        dt = fidelity.timestep
    n_sub = steps_per_period(dt, dt_control, ladder=fidelity.timestep is None)
    dt = dt_control / n_sub
    s, sq = fidelity.stiffness_scale, math.sqrt(fidelity.stiffness_scale)
    for m, p in zip(models, params, strict=True):
        m.opt.timestep = dt
        m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{fidelity.integrator.upper()}")
        if s != 1.0:
            act = idx.thread_actuator
            closing = p.thread_class == CLOSING
            m.actuator_biasprm[act, 0] *= s
            m.actuator_biasprm[act, 1] *= s
            m.actuator_biasprm[act, 2] *= sq
            m.actuator_gainprm[act[closing], 1] *= s
    return models, params, dt, n_sub


def concatenate(parts: list[tuple[np.ndarray, Outcomes]], n: int) -> Outcomes:
    """Merge the outcomes of sub-batches (each with the indices it covers) into one of length n."""
    if len(parts) == 1 and np.array_equal(parts[0][0], np.arange(n)):
        return parts[0][1]
    fields = {}
    for f in dataclasses.fields(Outcomes):
        if f.name in ("wall_time", "timestep", "trajectory"):
            continue
        values = [getattr(o, f.name) for _, o in parts]
        # the widest dtype of the parts, so that no part's values are cast down (strings cut)
        out = np.empty((n,) + values[0].shape[1:], dtype=np.result_type(*values))
        for (ids, _), v in zip(parts, values, strict=True):
            out[ids] = v
        fields[f.name] = out
    traj = None
    if all(o.trajectory is not None for _, o in parts):
        t = parts[0][1].trajectory.t
        qpos = np.empty((n,) + parts[0][1].trajectory.qpos.shape[1:])
        thrust = np.empty((n,) + parts[0][1].trajectory.thrust.shape[1:])
        for ids, o in parts:
            qpos[ids], thrust[ids] = o.trajectory.qpos, o.trajectory.thrust
        traj = Trajectory(t, qpos, thrust)
    return Outcomes(**fields, wall_time=sum(o.wall_time for _, o in parts),
                    timestep=min(o.timestep for _, o in parts), trajectory=traj)


def winch_plan(L_rest, L_init, length, rate, ea, c, t0, n_sub, dt, mission: MissionConfig):
    """Closing controls over one control period.

    Args:
        L_rest: (A, 12) unstretched lengths at the period's start, m.
        L_init: (A, 12) initial lengths, m.
        length, rate: (A, 12) actual lengths (m) and rates (m/s) at the start.
        ea, c: (A, 12) EA (N) and damping (N s/m) of the segments (fidelity applied).
        t0: period start, s.  n_sub: steps.  dt: step, s.

    Returns:
        (ctrl, L_rest_end, held): (A, n_sub, 12) winch controls 1 / L_rest per
        step, (A, 12) the unstretched lengths at the end, and (A, 12) bool,
        the segments held over this period.
    """
    A = L_rest.shape[0]
    t = t0 + dt * np.arange(1, n_sub + 1)
    elapsed = np.clip(t - mission.timeline.t_close, 0.0, None) - max(t0 - mission.timeline.t_close, 0.0)
    tension_now = ea * (length / L_rest - 1.0) + c * rate
    held = (tension_now >= mission.T_stall) | (elapsed[-1] <= 0)
    schedule = L_rest[:, None, :] - mission.reel_rate * L_init[:, None, :] * elapsed[None, :, None]
    schedule = np.maximum(schedule, mission.reel_floor * L_init[:, None, :])
    plan = np.where(held[:, None, :], np.broadcast_to(L_rest[:, None, :], (A, n_sub, 12)), schedule)
    return 1.0 / plan, plan[:, -1, :], held


def initial_state(model, p: DesignParams, scenario: Scenario, index) -> tuple[np.ndarray, np.ndarray]:
    """(qpos, qvel) at t = 0: everything at rest but the tumbling debris."""
    qpos = np.array(model.qpos0)
    qvel = np.zeros(model.nv)
    j = int(np.flatnonzero(model.jnt_qposadr == index.debris_qpos)[0])
    dof = model.jnt_dofadr[j]
    qvel[dof : dof + 3] = scenario.v_D
    qvel[dof + 3 : dof + 6] = scenario.omega_rad  # a free joint's angular velocity is in the body frame
    return qpos, qvel


def run_mission(
    engine_factory,
    shape_model: ShapeModel,
    designs: list[Design],
    scenario: Scenario,
    mission: MissionConfig,
    fidelity: Fidelity = REFERENCE,
    *,
    frame_rate: float | None = None,
    mpc_config=None,
    progress: bool = False,
    model_hook=None,
) -> Outcomes:
    """Simulate the mission for ``designs`` (one shape) with the engine ``engine_factory`` builds.

    Args:
        engine_factory: callable (models, qpos0 (B, nq), qvel0 (B, nv), shape_model) -> Engine.
        model_hook: optional callable (b, MjModel) -> None applied to each
            prepared model before the engine is built (perturbation studies,
            tests that pin bodies).
        frame_rate: record a :class:`Trajectory` at this rate (Hz, at most
            the control rate); None records none.
    """
    import jax
    import jax.numpy as jnp

    from tnmjx.control import minimum_energy_path, mission_targets, propellant_mass
    from tnmjx.control import mpc as mpc_mod

    t_wall = time.perf_counter()
    if not designs:
        raise ValueError("no designs to simulate")
    for d in designs:
        if d.shape != shape_model.shape:
            raise ValueError(f"design of shape {d.shape.name} in a {shape_model.shape.name} batch")
    tl = mission.timeline
    models, params, dt, n_sub = prepare_models(shape_model, designs, scenario, fidelity, mission)
    idx = shape_model.index
    B = len(designs)
    if model_hook is not None:
        for b, m in enumerate(models):
            model_hook(b, m)
    nu = models[0].nu
    q0 = np.stack([initial_state(m, p, scenario, idx)[0] for m, p in zip(models, params, strict=True)])
    v0 = np.stack([initial_state(m, p, scenario, idx)[1] for m, p in zip(models, params, strict=True)])
    engine = engine_factory(models, q0, v0, shape_model)

    targets = mission_targets(designs, scenario, tl)
    path = minimum_energy_path(targets.r_0, targets.v_0, targets.r_final, targets.v_final, tl.t_f)
    mpc_config = mpc_mod.MPCConfig(dt=tl.dt_control) if mpc_config is None else mpc_config
    state = mpc_mod.init(jnp.asarray(targets.mass), jnp.asarray(targets.F_max), path, mpc_config)
    mpc_step = jax.jit(mpc_mod.step) if mpc_config.backend == "jax" else mpc_mod.step

    cls = params[0].thread_class
    closing = np.flatnonzero(cls == CLOSING)
    L_init = np.stack([p.thread_rest[closing] for p in params])
    L_rest = L_init.copy()
    s, sq = fidelity.stiffness_scale, math.sqrt(fidelity.stiffness_scale)
    ea = np.stack([p.thread_ea[closing] for p in params]) * s
    cdamp = np.stack([p.thread_c[closing] for p in params]) * sq
    tmax = np.stack([p.thread_tmax for p in params]) / mission.tension_safety_factor
    closing_act = idx.thread_actuator[closing]
    thrust_act = idx.thrust_actuator.reshape(-1)

    mu_origin = np.stack([m.body_pos[idx.mu_body] for m in models])
    n_ticks = int(round(tl.t_end / tl.dt_control))
    qpos, qvel = q0.copy(), v0.copy()
    length = np.broadcast_to(L_init, L_init.shape).copy()
    rate = np.zeros_like(L_init)
    locked = np.zeros((B, 12), bool)
    peak = np.zeros((B, 4))
    failure = np.full(B, FAILURE_NONE, dtype=object)
    failure_time = np.full(B, np.nan)
    failed_thread = np.full(B, -1)
    first_contact = np.full(B, np.nan)
    forces_hist = np.zeros((B, n_ticks, 4, 3))
    alive = np.ones(B, bool)
    record_every = None if frame_rate is None else max(1, int(round(1.0 / (frame_rate * tl.dt_control))))
    frames_t, frames_q, frames_f = [], [], []

    from tqdm.auto import tqdm

    ticks = tqdm(range(n_ticks), desc=f"{shape_model.shape.name} x{B}", unit="tick", disable=not progress,
                 leave=False)
    try:
        for k in ticks:
            check_stop()  # a stop (SIGTERM, Ctrl-C) whose raise was lost (tnmjx.command)
            t0 = k * tl.dt_control
            if record_every is not None and k % record_every == 0:
                frames_t.append(t0)
                frames_q.append(qpos.copy())
            mu = np.concatenate([mu_origin + qpos[:, idx.mu_qpos], qvel[:, idx.mu_dof]], axis=-1)
            if t0 < tl.t_f:
                force, state = mpc_step(jnp.asarray(np.where(alive[:, None, None], mu, 0.0)), t0, state)
                force = np.asarray(force)
            else:
                force = np.zeros((B, 4, 3))
            force = np.where(alive[:, None, None], force, 0.0)
            forces_hist[:, k] = force
            if record_every is not None and k % record_every == 0:
                frames_f.append(force.copy())
            active = np.flatnonzero(alive)
            if active.size == 0:
                continue
            ctrl_close, L_rest_end, _ = winch_plan(
                L_rest[active], L_init[active], length[active], rate[active], ea[active], cdamp[active], t0, n_sub,
                dt, mission,
            )
            ctrl = np.zeros((active.size, n_sub, nu))
            ctrl[:, :, thrust_act] = force[active].reshape(active.size, 1, 12)
            ctrl[:, :, closing_act] = ctrl_close
            res = engine.chunk(active, ctrl)
            L_rest[active] = L_rest_end
            tension = 0.0 - res.min_force  # not -min_force: a thread never pulled peaks at +0.0, not -0.0
            for code in THREAD_CLASS_CODES.values():
                sel = cls == code
                peak[active, code] = np.maximum(peak[active, code], tension[:, sel].max(axis=1))
            over = tension > tmax[active]
            ok = res.finite & np.all(np.isfinite(res.qpos), axis=1) & np.all(np.isfinite(res.qvel), axis=1)
            for j, b in enumerate(active):
                if not ok[j]:
                    failure[b], failure_time[b], alive[b] = FAILURE_NUMERICAL, t0 + tl.dt_control, False
                elif over[j].any():
                    failure[b], failure_time[b], alive[b] = FAILURE_TENSION, t0 + tl.dt_control, False
                    failed_thread[b] = int(np.argmax(tension[j] / tmax[b]))
                else:
                    qpos[b], qvel[b] = res.qpos[j], res.qvel[j]
                    length[b], rate[b] = res.closing_len[j], res.closing_rate[j]
                    locked[b] |= res.min_closing[j] <= mission.lock_fraction * L_init[b]
                    if np.isnan(first_contact[b]) and res.contact_step[j] > 0:
                        first_contact[b] = t0 + res.contact_step[j] * dt
    finally:
        engine.close()

    if record_every is not None:
        frames_t.append(n_ticks * tl.dt_control)
        frames_q.append(qpos.copy())
        frames_f.append(np.zeros((B, 4, 3)))
    fuel = np.asarray(propellant_mass(forces_hist, targets.I_sp, tl.dt_control))
    cqi = np.full(B, mission.failed_cqi)
    n_locked = np.zeros(B, int)
    V_n, S_n, q_n = (np.full(B, np.nan) for _ in range(3))
    inside = np.zeros(B, bool)
    for b in range(B):
        if failure[b] != FAILURE_NONE:
            continue
        knots = qpos[b, idx.knot_qpos] + models[b].body_pos[idx.knot_body]
        debris = qpos[b, idx.debris_qpos : idx.debris_qpos + 3]
        cqi[b], parts = capture_quality(knots, params[b].knot_mass, debris, mission.V_D, mission.S_D, mission.L_c)
        V_n[b], S_n[b], q_n[b], inside[b] = parts["V_n"], parts["S_n"], parts["q_n"], parts["inside"]
        n_locked[b] = int(locked[b].sum())
    success = (failure == FAILURE_NONE) & (cqi <= mission.cqi_success) & (n_locked == 12)
    traj = None
    if record_every is not None:
        traj = Trajectory(np.array(frames_t), np.stack(frames_q, axis=1), np.stack(frames_f, axis=1))
    return Outcomes(
        fuel=fuel, cqi=cqi, n_locked=n_locked, success=success, failure=failure.astype(FAILURE_DTYPE),
        failure_time=failure_time, failed_thread=failed_thread, peak_tension=peak, V_n=V_n, S_n=S_n, q_n=q_n,
        inside=inside, first_contact=first_contact, locked=locked,
        closing_tension=np.clip(ea * (length / L_rest - 1.0) + cdamp * rate, 0.0, mission.T_stall),
        wall_time=time.perf_counter() - t_wall, timestep=dt,
        # the models carry the fidelity's stiffness already
        dt_bound=np.array([stable_timestep(m, idx) for m in models]),
        trajectory=traj,
    )

