"""MuJoCo's C engine for a batch of missions: ``mujoco.rollout`` in control-period chunks.

Each control period is one threaded ``rollout`` call over the active
rollouts (one MjModel per design, so per-design fields differ), started from
the state the previous chunk ended in.  Only one period of states and
sensor values is held at a time (the period's reductions are taken at once),
so memory stays bounded whatever the mission length.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
from mujoco import rollout

from tnmjx.model.fields import ShapeModel
from tnmjx.sim.mission import ChunkResult

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


class CEngine:
    """Batched C-engine stepping; see the module doc.

    Args:
        models: B MjModels of one shape (per-design fields applied).
        qpos0, qvel0: (B, nq), (B, nv) initial state.
        shape_model: the shape model (for sensor and id maps).
        nthread: worker threads (default: the CPU count).
    """

    def __init__(self, models, qpos0, qvel0, shape_model: ShapeModel, *, nthread: int | None = None):
        self.models = list(models)
        self.index = shape_model.index
        self.nthread = max(1, min(nthread or os.cpu_count() or 1, len(self.models)))
        m = self.models[0]
        self.nq, self.nv = m.nq, m.nv
        self.nstate = mujoco.mj_stateSize(m, _FULL)
        self.datas = [mujoco.MjData(m) for _ in range(self.nthread)]
        self.state = np.zeros((len(self.models), self.nstate))
        for b, model in enumerate(self.models):
            d = mujoco.MjData(model)
            d.qpos[:] = qpos0[b]
            d.qvel[:] = qvel0[b]
            mujoco.mj_getState(model, d, self.state[b], _FULL)
        self.warmstart = np.zeros((len(self.models), self.nv))
        self._roll = rollout.Rollout(nthread=self.nthread) if self.nthread > 1 else None
        self._probe = mujoco.MjData(m)

    def chunk(self, active: np.ndarray, ctrl: np.ndarray) -> ChunkResult:
        idx = self.index
        models = [self.models[b] for b in active]
        n = ctrl.shape[1]
        init = self.state[active]
        if self._roll is not None:
            states, sens = self._roll.rollout(models, self.datas, init, ctrl, initial_warmstart=self.warmstart[active])
        else:
            states, sens = rollout.rollout(models, self.datas[:1], init, ctrl, initial_warmstart=self.warmstart[active])
        t0 = init[:, 0]
        dt = np.array([m.opt.timestep for m in models])
        # mj_step resets a diverging simulation to qpos0 (time 0): catch it by the clock as well
        in_sequence = np.abs(states[:, -1, 0] - (t0 + n * dt)) < 1e-6
        finite = np.all(np.isfinite(states[:, -1]), axis=1) & np.all(np.isfinite(sens), axis=(1, 2)) & in_sequence
        end = states[:, -1]
        self.state[active] = end
        qpos, qvel = end[:, 1 : 1 + self.nq], end[:, 1 + self.nq : 1 + self.nq + self.nv]
        contact_steps = sens[:, :, idx.contact_sensor] > 0
        first = np.where(contact_steps.any(axis=1), contact_steps.argmax(axis=1) + 1, -1)
        for j, b in enumerate(active):
            mujoco.mj_setState(self.models[b], self._probe, end[j], _FULL)
            mujoco.mj_forward(self.models[b], self._probe)
            self.warmstart[b] = self._probe.qacc_warmstart
        return ChunkResult(
            qpos=qpos.copy(),
            qvel=qvel.copy(),
            min_force=sens[:, :, idx.force_sensor].min(axis=1),
            min_closing=sens[:, :, idx.closing_length_sensor].min(axis=1),
            closing_len=sens[:, -1, idx.closing_length_sensor],
            closing_rate=sens[:, -1, idx.closing_rate_sensor],
            contact_step=first,
            finite=finite,
        )

    def close(self) -> None:
        if self._roll is not None:
            self._roll.close()
            self._roll = None
