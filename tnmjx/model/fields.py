"""Apply a design's parameters to a compiled shape model, as arrays.

A net shape (N_k, K_cls) fixes the model's structure; every continuous
quantity of a design is a value of a model field.  This is what lets one
compiled model per shape serve every design of that shape, and a batch of
designs be one vmapped MJX call over stacked fields.

The mapping, design quantity -> MuJoCo model field (ids from
:class:`ShapeIndex`):

============================  ==============================================
knot masses (thread masses)   ``body_mass``, ``body_inertia`` (knot bodies)
knot positions (scale L_net)  ``body_pos`` (knot bodies)
knot sphere radius 0.45 L0    ``geom_size[:, 0]``, ``geom_rbound``,
                              ``geom_aabb`` (knot geoms)
MU mass m_MU + m_T            ``body_mass``, ``body_inertia`` (MU bodies)
MU start (L_net, L_ct)        ``body_pos`` (MU bodies)
tether masses and positions   ``body_mass``, ``body_inertia``, ``body_pos``
chaser position               ``body_pos``, ``qpos0``, ``qpos_spring``
debris pose (scenario)        ``body_pos``, ``body_quat``, ``qpos0``,
                              ``qpos_spring``
thread k, L0, c               ``actuator_gainprm[:, :3]``,
                              ``actuator_biasprm[:, :3]`` (thread actuators)
thrust limit F_max / sqrt(3)  ``actuator_ctrlrange`` (thrust actuators)
============================  ==============================================

followed by :func:`mujoco.mj_setConst`, which recomputes the quantities the
compiler derives from these (subtree masses, inverse weights, tendon and
actuator reference lengths), and by the two statistics the constraint
solver uses (``stat.meanmass``, ``stat.meaninertia``).  The visual
statistics ``stat.extent``, ``stat.center`` and ``stat.meansize`` keep the
shape model's values: they only scale the free camera and decorations.  Thread radii and tension limits are not model
fields: they travel in :class:`~tnmjx.model.params.DesignParams`
(``thread_tmax``).  The fields that differ between designs of one shape
are listed in :data:`DESIGN_FIELDS`; :func:`design_fields` returns their
values, which a batched engine stacks.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

from tnmjx.design import Design, NetShape, Scenario
from tnmjx.model import names
from tnmjx.model.config import ModelConfig
from tnmjx.model.generator import POINT_GYRATION2, shape_mjcf, thread_actuator_prm, thread_sites
from tnmjx.model.params import DesignParams, design_params

#: Model fields that may differ between two designs of one shape.
DESIGN_FIELDS: tuple[str, ...] = (
    "body_pos", "body_quat", "body_mass", "body_inertia", "body_subtreemass", "body_invweight0",
    "geom_size", "geom_rbound", "geom_aabb", "qpos0", "qpos_spring", "dof_invweight0",
    "actuator_gainprm", "actuator_biasprm", "actuator_ctrlrange", "actuator_acc0", "actuator_length0",
    "tendon_length0", "tendon_invweight0", "tendon_lengthspring", "dof_M0", "light_poscom0", "bvh_aabb",
)


@dataclasses.dataclass(frozen=True)
class ShapeIndex:
    """Ids of the named elements of a compiled shape model.

    Attributes:
        shape: the net shape.
        knot_body: (N_k^2,) body ids, flat knot order a * N_k + b.
        knot_geom: (N_k^2,) collision-sphere geom ids.
        knot_qpos: (N_k^2, 3) qpos addresses (x, y, z slides).
        mu_body: (4,) body ids of MU 1..4.
        mu_qpos: (4, 3) qpos addresses.
        tether_body: (n,) body ids of the tether masses.
        chaser_body, debris_body: body ids.
        chaser_qpos, debris_qpos: qpos addresses of the free joints (7 each).
        debris_geom: geom id.
        thrust_actuator: (4, 3) actuator ids (MU, axis).
        thread_actuator: (T,) actuator ids in the thread order.
        thread_tendon: (T,) tendon ids in the thread order.
        thread_bodies: (T, 2) body ids at the two ends of every thread.
        knot_dof, mu_dof: (N_k^2, 3) and (4, 3) dof addresses.
        force_sensor: (T,) sensordata addresses of the thread-force sensors.
        closing_length_sensor, closing_rate_sensor: (12,) sensordata
            addresses of the closing segments' length and length rate.
        contact_sensor: sensordata address of the debris contact count.
    """

    shape: NetShape
    knot_body: np.ndarray
    knot_geom: np.ndarray
    knot_qpos: np.ndarray
    mu_body: np.ndarray
    mu_qpos: np.ndarray
    tether_body: np.ndarray
    chaser_body: int
    debris_body: int
    chaser_qpos: int
    debris_qpos: int
    debris_geom: int
    thrust_actuator: np.ndarray
    thread_actuator: np.ndarray
    thread_tendon: np.ndarray
    thread_bodies: np.ndarray
    knot_dof: np.ndarray
    mu_dof: np.ndarray
    force_sensor: np.ndarray
    closing_length_sensor: np.ndarray
    closing_rate_sensor: np.ndarray
    contact_sensor: int

    @classmethod
    def of(cls, model: mujoco.MjModel, shape: NetShape, config: ModelConfig) -> ShapeIndex:
        n_k = shape.n_k

        def oid(kind, name):
            i = mujoco.mj_name2id(model, kind, name)
            if i < 0:
                raise KeyError(f"model has no {kind.name} named {name!r}")
            return i

        B, G, J, A, T, S = (mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_JOINT,
                            mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_TENDON, mujoco.mjtObj.mjOBJ_SENSOR)

        def sensor(name):
            return int(model.sensor_adr[oid(S, name)])

        knots = [(a, b) for a in range(n_k) for b in range(n_k)]
        threads = thread_sites(shape, config)
        closing = [name for name, _, _ in threads if name.startswith("closing")]
        return cls(
            shape=shape,
            knot_body=np.array([oid(B, names.knot(a, b)) for a, b in knots]),
            knot_geom=np.array([oid(G, names.knot_geom(a, b)) for a, b in knots]),
            knot_qpos=np.array(
                [[model.jnt_qposadr[oid(J, names.knot_joint(a, b, ax))] for ax in names.AXES] for a, b in knots]
            ),
            mu_body=np.array([oid(B, names.mu(i)) for i in range(1, 5)]),
            mu_qpos=np.array([[model.jnt_qposadr[oid(J, names.mu_joint(i, ax))] for ax in names.AXES]
                              for i in range(1, 5)]),
            tether_body=np.array([oid(B, names.tether_mass(j)) for j in range(1, config.tether_masses + 1)]),
            chaser_body=oid(B, names.CHASER),
            debris_body=oid(B, names.DEBRIS),
            chaser_qpos=int(model.jnt_qposadr[oid(J, names.CHASER + "_free")]),
            debris_qpos=int(model.jnt_qposadr[oid(J, names.DEBRIS + "_free")]),
            debris_geom=oid(G, names.DEBRIS_GEOM),
            thrust_actuator=np.array([[oid(A, names.thrust(i, ax)) for ax in names.AXES] for i in range(1, 5)]),
            thread_actuator=np.array([oid(A, name) for name, _, _ in threads]),
            thread_tendon=np.array([oid(T, name) for name, _, _ in threads]),
            thread_bodies=np.array([[model.site_bodyid[oid(mujoco.mjtObj.mjOBJ_SITE, s)] for s in (s1, s2)]
                                    for _, s1, s2 in threads]),
            knot_dof=np.array(
                [[model.jnt_dofadr[oid(J, names.knot_joint(a, b, ax))] for ax in names.AXES] for a, b in knots]
            ),
            mu_dof=np.array([[model.jnt_dofadr[oid(J, names.mu_joint(i, ax))] for ax in names.AXES]
                             for i in range(1, 5)]),
            force_sensor=np.array([sensor(names.force_sensor(name)) for name, _, _ in threads]),
            closing_length_sensor=np.array([sensor(names.length_sensor(name)) for name in closing]),
            closing_rate_sensor=np.array([sensor(names.rate_sensor(name)) for name in closing]),
            contact_sensor=sensor(names.CONTACT_SENSOR),
        )


@dataclasses.dataclass(frozen=True)
class ShapeModel:
    """A compiled net-shape model with its index and the config it was built with.

    ``model`` is the template: :func:`design_model` copies it before applying a
    design, so it is never changed.
    """

    shape: NetShape
    config: ModelConfig
    xml: str
    model: mujoco.MjModel
    index: ShapeIndex


def build_shape(shape: NetShape, config: ModelConfig | None = None) -> ShapeModel:
    """Generate and compile the model of ``shape``."""
    config = ModelConfig() if config is None else config
    xml = shape_mjcf(shape, config)
    model = mujoco.MjModel.from_xml_string(xml)
    return ShapeModel(shape, config, xml, model, ShapeIndex.of(model, shape, config))


def apply_params(model: mujoco.MjModel, index: ShapeIndex, p: DesignParams) -> None:
    """Write design parameters ``p`` into ``model`` in place (see module doc)."""
    if p.shape != index.shape:
        raise ValueError(f"parameters for shape {p.shape.name} applied to a {index.shape.name} model")

    def set_mass(bodies, masses):
        model.body_mass[bodies] = masses
        model.body_inertia[bodies] = np.asarray(masses)[:, None] * POINT_GYRATION2

    set_mass(index.knot_body, p.knot_mass)
    set_mass(index.mu_body, p.mu_mass)
    set_mass(index.tether_body, p.tether_mass)
    model.body_pos[index.knot_body] = p.knot_pos
    model.body_pos[index.mu_body] = p.mu_pos
    model.body_pos[index.tether_body] = p.tether_pos
    model.body_pos[index.chaser_body] = p.chaser_pos
    model.body_pos[index.debris_body] = p.debris_pos
    model.body_quat[index.debris_body] = p.debris_quat
    for qadr, pos, quat in (
        (index.chaser_qpos, p.chaser_pos, model.body_quat[index.chaser_body]),
        (index.debris_qpos, p.debris_pos, p.debris_quat),
    ):
        for field in (model.qpos0, model.qpos_spring):
            field[qadr : qadr + 3] = pos
            field[qadr + 3 : qadr + 7] = quat

    r = p.knot_radius
    model.geom_size[index.knot_geom, 0] = r
    model.geom_rbound[index.knot_geom] = r
    model.geom_aabb[index.knot_geom] = [0.0, 0.0, 0.0, r, r, r]

    for t, act in enumerate(index.thread_actuator):
        _, gain, bias = thread_actuator_prm(p, t)
        model.actuator_gainprm[act, :3] = gain
        model.actuator_biasprm[act, :3] = bias
    model.actuator_ctrlrange[index.thrust_actuator.ravel()] = [-p.thrust_limit, p.thrust_limit]

    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)
    # The compiler sets these from the qpos0 configuration too; mj_setConst does not.
    model.tendon_lengthspring[:] = model.tendon_length0[:, None]
    model.stat.meanmass = float(np.mean(model.body_mass[1:]))
    mujoco.mj_forward(model, data)
    full_m = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full_m)
    model.stat.meaninertia = float(np.mean(np.diag(full_m)))


def design_model(
    shape_model: ShapeModel, design: Design, scenario: Scenario | None = None
) -> tuple[mujoco.MjModel, DesignParams]:
    """A copy of the shape model with ``design`` (and ``scenario``) applied."""
    if design.shape != shape_model.shape:
        raise ValueError(
            f"design of shape {design.shape.name} given to the {shape_model.shape.name} model"
        )
    p = design_params(design, scenario, shape_model.config)
    model = shape_model.model.__copy__()
    apply_params(model, shape_model.index, p)
    return model, p


def design_fields(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Copies of the :data:`DESIGN_FIELDS` of a model with a design applied."""
    return {name: np.array(getattr(model, name)) for name in DESIGN_FIELDS}
