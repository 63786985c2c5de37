"""MuJoCo MJX for a batch of missions: jit and vmap over designs, scan over a control period.

The per-design model fields (:data:`tnmjx.model.fields.DESIGN_FIELDS`, with
the fidelity applied) are stacked along a batch axis and vmapped with an
``in_axes`` tree, so a batch of designs of one shape is one compiled call
per control period.  Inside the period a ``lax.scan`` over the physics
steps reduces on the fly (most negative thread force, shortest closing
length, finiteness): no per-step state leaves the device.

Precision: JAX's default float32; the MJX data is kept in the model's dtype
(float64 breaks the scan carry over ``mjx.step``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from tnmjx.model.fields import DESIGN_FIELDS, ShapeModel
from tnmjx.model.mjx_import import import_mjx
from tnmjx.sim.mission import ChunkResult

mjx = import_mjx()


def batched_model(models) -> tuple[mjx.Model, object]:
    """(mjx model with stacked per-design fields, its vmap in_axes tree)."""
    mx = mjx.put_model(models[0])
    fields = {}
    for name in DESIGN_FIELDS:
        if not hasattr(mx, name):
            continue
        stacked = np.stack([np.asarray(getattr(m, name)) for m in models])
        fields[name] = jnp.asarray(stacked, dtype=getattr(mx, name).dtype)
    batched = mx.tree_replace(fields)
    in_axes = jax.tree_util.tree_map(lambda _: None, mx)
    in_axes = in_axes.tree_replace({name: 0 for name in fields})
    return batched, in_axes


def _make_chunk(in_axes, index):
    force_adr = jnp.asarray(index.force_sensor)
    len_adr = jnp.asarray(index.closing_length_sensor)
    rate_adr = jnp.asarray(index.closing_rate_sensor)

    contact_adr = int(index.contact_sensor)

    def one(m, d, ctrl):
        def body(carry, u):
            d, min_f, min_l, ok, first, j = carry
            d = mjx.step(m, d.replace(ctrl=u))
            s = d.sensordata
            ok = ok & jnp.all(jnp.isfinite(d.qpos)) & jnp.all(jnp.isfinite(d.qvel))
            first = jnp.where((first < 0) & (s[contact_adr] > 0), j + 1, first)
            return (d, jnp.minimum(min_f, s[force_adr]), jnp.minimum(min_l, s[len_adr]), ok, first, j + 1), None

        init = (d, jnp.full(force_adr.shape, jnp.inf, d.qpos.dtype), jnp.full(len_adr.shape, jnp.inf, d.qpos.dtype),
                jnp.array(True), jnp.array(-1), jnp.array(0))
        (d, min_f, min_l, ok, first, _), _ = jax.lax.scan(body, init, ctrl)
        return d, min_f, min_l, d.sensordata[len_adr], d.sensordata[rate_adr], first, ok

    return jax.jit(jax.vmap(one, in_axes=(in_axes, 0, 0)))


class MJXEngine:
    """Batched MJX stepping; see the module doc.

    Args:
        models: B MjModels of one shape (per-design fields applied).
        qpos0, qvel0: (B, nq), (B, nv) initial state.
        shape_model: the shape model (sensor and id maps).
    """

    def __init__(self, models, qpos0, qvel0, shape_model: ShapeModel):
        self.mx, in_axes = batched_model(list(models))
        self.B = len(models)
        dtype = self.mx.body_mass.dtype
        d0 = mjx.make_data(self.mx.tree_replace({n: getattr(self.mx, n)[0] for n in ("body_mass",)}))
        qpos0 = jnp.asarray(qpos0, dtype)
        qvel0 = jnp.asarray(qvel0, dtype)
        self.data = jax.vmap(lambda q, v: d0.replace(qpos=q, qvel=v))(qpos0, qvel0)
        self._chunk = _make_chunk(in_axes, shape_model.index)
        self.nu = models[0].nu

    def chunk(self, active: np.ndarray, ctrl: np.ndarray) -> ChunkResult:
        full = np.zeros((self.B,) + ctrl.shape[1:], dtype=np.float32)
        full[active] = ctrl
        d, min_f, min_l, cl, cr, first, ok = self._chunk(self.mx, self.data, jnp.asarray(full))
        self.data = d
        a = np.asarray(active)
        return ChunkResult(
            qpos=np.asarray(d.qpos, dtype=float)[a],
            qvel=np.asarray(d.qvel, dtype=float)[a],
            min_force=np.asarray(min_f, dtype=float)[a],
            min_closing=np.asarray(min_l, dtype=float)[a],
            closing_len=np.asarray(cl, dtype=float)[a],
            closing_rate=np.asarray(cr, dtype=float)[a],
            contact_step=np.asarray(first)[a],
            finite=np.asarray(ok)[a],
        )

    def close(self) -> None:
        self.data = None
