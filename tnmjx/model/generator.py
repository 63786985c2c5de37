"""MJCF generator for the net-shape model family (SPEC section 2).

One model per net shape (N_k, K_cls).  The XML is written from
:class:`~tnmjx.model.params.DesignParams`, so a model generated for a design
and a shape model with that design's parameters applied
(:func:`tnmjx.model.fields.apply_design`) are the same model.

How SPEC section 2 is realised in MuJoCo:

* **Knots** are bodies of the world with three slide joints (3 translational
  DOF) and an explicit inertial (point mass; a tiny rotational inertia that
  no joint uses).  Each carries a collision sphere of radius
  ``knot_radius_ratio * L0`` (group 3, hidden in renders) and a small site
  that the tendons attach to and renders show.
* **Threads** (net, corner, closing, main tether) are two-site spatial
  tendons, each driven by a ``general`` actuator whose force is

      F = gain * ctrl + b0 + b1 * l + b2 * dl/dt,  clamped to [-cap, 0],

  a negative actuator force being a tension.  Static threads use
  ``gainprm = 0`` and ``biasprm = (k L0, -k, -c)``: F = -(k (l - L0) + c
  dl/dt), clamped, i.e. a tension-only spring-damper.  MuJoCo's own tendon
  damping is not used: it has no dead band.  The one way this differs from
  SPEC's law: a slack thread (l < L0) that is lengthening faster than
  k (L0 - l) / c carries a small tension before it is taut (c dl/dt is
  compared with the slack, not zeroed).
* **Closing segments** are winch-driven: ``gaintype affine`` with
  ``gainprm = (0, -EA, 0)``, ``biasprm = (EA, 0, -c)`` and ``ctrl = 1 /
  L_rest``, so F = -(EA (l / L_rest - 1) + c dl/dt): the stiffness follows
  the current unstretched length, k = EA / L_rest (SPEC section 2), with no
  change of model fields while reeling.  With the segment's mass
  rho A L_rest, c = 2 zeta sqrt(k m) = 2 zeta A sqrt(E rho) does not depend
  on L_rest either **[choice]**.
* **MUs** are point-mass bodies with three slide joints, a small collision
  sphere, and three ``motor`` actuators along the world axes whose control
  range is the per-axis thrust bound F_max / sqrt(3).
* **Debris** and **chaser** are free bodies; the tether masses are point
  masses with slide joints.  Only knots and MUs collide, and only with the
  debris: contype/conaffinity bits 2 (net side) and 1 (debris) make every
  other pair, self-contact included, impossible.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from tnmjx.design import Design, NetShape, Scenario, catalogue
from tnmjx.design.design import baseline
from tnmjx.model import names
from tnmjx.model.config import ModelConfig
from tnmjx.model.params import CLOSING, DesignParams, design_params, net_thread_pairs

#: Point masses get a rotational inertia of mass * this (m^2); no joint uses it.
POINT_GYRATION2 = 1.0e-4
#: Visual site sizes, m.
KNOT_SITE_SIZE = 0.08
TETHER_SITE_SIZE = 0.05
THREAD_WIDTH = 0.02

# contype / conaffinity bits: net side (knots, MUs) and debris.
_NET_BITS = dict(contype="2", conaffinity="1")
_DEBRIS_BITS = dict(contype="1", conaffinity="2")
_NO_CONTACT = dict(contype="0", conaffinity="0")


def _f(*values) -> str:
    return " ".join(repr(float(v)) for v in np.ravel(values))


def _point_mass(body: ET.Element, mass: float) -> None:
    ET.SubElement(body, "inertial", pos="0 0 0", mass=_f(mass), diaginertia=_f([mass * POINT_GYRATION2] * 3))


def _slides(body: ET.Element, joint_name) -> None:
    for axis, vec in zip(names.AXES, ("1 0 0", "0 1 0", "0 0 1"), strict=True):
        ET.SubElement(body, "joint", name=joint_name(axis), type="slide", axis=vec)


def nominal_design(shape: NetShape) -> Design:
    """The design a shape model is generated for: the baseline's continuous
    variables and thruster/material with this shape's (N_k, K_cls)."""
    base = baseline()
    index = catalogue.combination_index(base.thruster.number, base.material.number, shape.n_k, shape.k_cls)
    return base.replace(combination=index)


def mjcf_from_params(p: DesignParams, config: ModelConfig) -> str:
    """MJCF text of the model with parameters ``p``."""
    n_k = p.shape.n_k
    root = ET.Element("mujoco", model=f"tnmjx_{p.shape.name}")
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="true")
    ET.SubElement(
        root, "option", timestep=_f(config.timestep), integrator=config.integrator, gravity=_f(config.gravity)
    )
    visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "global", offwidth="1280", offheight="720")
    ET.SubElement(visual, "map", znear="0.01", zfar="500")
    ET.SubElement(visual, "headlight", ambient="0.35 0.35 0.35", diffuse="0.6 0.6 0.6")
    asset = ET.SubElement(root, "asset")
    ET.SubElement(
        asset, "texture", name="space", type="skybox", builtin="gradient", rgb1="0.05 0.06 0.12",
        rgb2="0 0 0", width="256", height="256",
    )
    world = ET.SubElement(root, "worldbody")
    ET.SubElement(world, "light", name=names.FLOOR_LIGHT, directional="true", pos="0 0 50", dir="0.2 0.3 -1")

    friction = _f(config.friction, 0.005, 0.0001)
    contact = dict(friction=friction, condim=str(config.condim), solref=_f(config.solref), solimp=_f(config.solimp))

    # Debris: solid-cylinder inertia whatever the collision shape, unless the config gives one.
    m, r, L = config.debris_mass, config.debris_radius, config.debris_length
    debris = ET.SubElement(world, "body", name=names.DEBRIS, pos=_f(p.debris_pos), quat=_f(p.debris_quat))
    ET.SubElement(debris, "freejoint", name=names.DEBRIS + "_free")
    inertia = config.debris_inertia or (m * (3 * r**2 + L**2) / 12, m * (3 * r**2 + L**2) / 12, m * r**2 / 2)
    ET.SubElement(debris, "inertial", pos="0 0 0", mass=_f(m), diaginertia=_f(inertia))
    if config.debris_geom == "cylinder":
        size = _f(r, L / 2)
    else:
        size = _f(r, L / 2 - r)
    ET.SubElement(
        debris, "geom", name=names.DEBRIS_GEOM, type=config.debris_geom, size=size,
        rgba="0.78 0.74 0.66 1", **_DEBRIS_BITS, **contact,
    )
    ET.SubElement(debris, "site", name=names.DEBRIS_SITE, size="0.1", rgba="1 0.3 0.2 1")

    # Chaser.
    ms, s = config.chaser_mass, config.chaser_side
    chaser = ET.SubElement(world, "body", name=names.CHASER, pos=_f(p.chaser_pos))
    ET.SubElement(chaser, "freejoint", name=names.CHASER + "_free")
    ET.SubElement(chaser, "inertial", pos="0 0 0", mass=_f(ms), diaginertia=_f([ms * s**2 / 6] * 3))
    ET.SubElement(
        chaser, "geom", name=names.CHASER_GEOM, type="box", size=_f([s / 2] * 3), rgba="0.85 0.75 0.3 1",
        **_NO_CONTACT,
    )
    ET.SubElement(chaser, "site", name=names.CHASER_SITE, size="0.05")

    # Knots.
    for a in range(n_k):
        for b in range(n_k):
            j = a * n_k + b
            body = ET.SubElement(world, "body", name=names.knot(a, b), pos=_f(p.knot_pos[j]))
            _slides(body, lambda axis, a=a, b=b: names.knot_joint(a, b, axis))
            _point_mass(body, p.knot_mass[j])
            ET.SubElement(
                body, "geom", name=names.knot_geom(a, b), type="sphere", size=_f(p.knot_radius), group="3",
                rgba="0.3 0.8 1 0.15", **_NET_BITS, **contact,
            )
            ET.SubElement(body, "site", name=names.knot(a, b), size=_f(KNOT_SITE_SIZE), rgba="0.95 0.95 1 1")

    # MUs.
    for i in range(1, 5):
        body = ET.SubElement(world, "body", name=names.mu(i), pos=_f(p.mu_pos[i - 1]))
        _slides(body, lambda axis, i=i: names.mu_joint(i, axis))
        _point_mass(body, p.mu_mass[i - 1])
        ET.SubElement(
            body, "geom", name=names.mu_geom(i), type="sphere", size=_f(config.mu_radius), rgba="1 0.45 0.1 1",
            **_NET_BITS, **contact,
        )
        ET.SubElement(body, "site", name=names.mu(i), size="0.02")

    # Tether masses.
    for j in range(1, config.tether_masses + 1):
        body = ET.SubElement(world, "body", name=names.tether_mass(j), pos=_f(p.tether_pos[j - 1]))
        _slides(body, lambda axis, j=j: f"{names.tether_mass(j)}_{axis}")
        _point_mass(body, p.tether_mass[j - 1])
        ET.SubElement(body, "site", name=names.tether_mass(j), size=_f(TETHER_SITE_SIZE), rgba="0.9 0.8 0.4 1")

    # Threads: (tendon name, site 1, site 2, rgba) in the thread order of tnmjx.model.params.
    threads = thread_sites(p.shape, config)
    tendon = ET.SubElement(root, "tendon")
    rgba = {0: "0.85 0.9 1 1", 1: "1 0.6 0.2 1", 2: "1 0.2 0.3 1", 3: "0.9 0.8 0.4 1"}
    for t, (name, s1, s2) in enumerate(threads):
        sp = ET.SubElement(
            tendon, "spatial", name=name, width=_f(THREAD_WIDTH), rgba=rgba[int(p.thread_class[t])]
        )
        ET.SubElement(sp, "site", site=s1)
        ET.SubElement(sp, "site", site=s2)

    act = ET.SubElement(root, "actuator")
    for i in range(1, 5):
        for axis in names.AXES:
            ET.SubElement(
                act, "motor", name=names.thrust(i, axis), joint=names.mu_joint(i, axis), gear="1",
                ctrlrange=_f(-p.thrust_limit, p.thrust_limit),
            )
    force_range = _f(-config.thread_force_cap, 0.0)
    for t, (name, _, _) in enumerate(threads):
        gaintype, gain, bias = thread_actuator_prm(p, t)
        ET.SubElement(
            act, "general", name=name, tendon=name, gaintype=gaintype, gainprm=_f(gain), biastype="affine",
            biasprm=_f(bias), forcelimited="true", forcerange=force_range, ctrllimited="false",
        )
    # Sensors, read per physics step by the engines: every thread's actuator force (the negative
    # of its tension), then the closing segments' lengths and length rates (locking, winch stall).
    sensor = ET.SubElement(root, "sensor")
    for name, _, _ in threads:
        ET.SubElement(sensor, "actuatorfrc", name=names.force_sensor(name), actuator=name)
    closing = [name for t, (name, _, _) in enumerate(threads) if p.thread_class[t] == CLOSING]
    for name in closing:
        ET.SubElement(sensor, "tendonpos", name=names.length_sensor(name), tendon=name)
    for name in closing:
        ET.SubElement(sensor, "tendonvel", name=names.rate_sensor(name), tendon=name)
    ET.SubElement(sensor, "contact", name=names.CONTACT_SENSOR, geom1=names.DEBRIS_GEOM, num="1", data="found")
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


def thread_actuator_prm(p: DesignParams, t: int) -> tuple[str, np.ndarray, np.ndarray]:
    """(gaintype, gainprm[:3], biasprm[:3]) of thread ``t``'s actuator (see module doc)."""
    k, c, rest, ea = p.thread_k[t], p.thread_c[t], p.thread_rest[t], p.thread_ea[t]
    if p.thread_class[t] == CLOSING:
        return "affine", np.array([0.0, -ea, 0.0]), np.array([ea, 0.0, -c])
    return "fixed", np.array([0.0, 0.0, 0.0]), np.array([k * rest, -k, -c])


def thread_sites(shape: NetShape, config: ModelConfig) -> list[tuple[str, str, str]]:
    """(name, site 1, site 2) of every thread, in the thread order."""
    n_k = shape.n_k
    out = []
    for (a, b), (a2, b2) in net_thread_pairs(n_k):
        out.append((names.net_thread(a, b, a2, b2), names.knot(a, b), names.knot(a2, b2)))
    n = n_k - 1
    for i, (ca, cb) in enumerate(((0, 0), (n, 0), (0, n), (n, n)), start=1):
        out.append((names.corner_thread(i), names.mu(i), names.knot(ca, cb)))
    perim = catalogue.perimeter_points(shape.n_k, shape.k_cls)
    for s in range(12):
        p1, p2 = perim[s], perim[(s + 1) % 12]
        out.append((names.closing_thread(s), names.knot(*p1), names.knot(*p2)))
    c = n_k // 2
    chain = [names.CHASER_SITE] + [names.tether_mass(j) for j in range(1, config.tether_masses + 1)]
    chain.append(names.knot(c, c))
    for j in range(config.tether_masses + 1):
        out.append((names.tether_thread(j), chain[j], chain[j + 1]))
    return out


def mjcf(design: Design, scenario: Scenario | None = None, config: ModelConfig | None = None) -> str:
    """MJCF text of the model of one design."""
    config = ModelConfig() if config is None else config
    return mjcf_from_params(design_params(design, scenario, config), config)


def shape_mjcf(shape: NetShape, config: ModelConfig | None = None) -> str:
    """MJCF text of the shape model (generated for :func:`nominal_design`)."""
    return mjcf(nominal_design(shape), None, config)



def segment_mjcf(k: float, c: float, L0: float, mass: float, *, stretch: float = 1.0, timestep: float = 1e-4) -> str:
    """MJCF of a single thread segment between two free point masses.

    The thread is realised exactly as in the net models (a two-site spatial
    tendon driven by a tension-only ``general`` actuator), so tests and
    closed-form checks of the thread law apply to the net's threads.

    Args:
        k: axial stiffness, N/m.  c: damping, N s/m.  L0: rest length, m.
        mass: mass of each end, kg.
        stretch: initial length / L0 (end 1 at the origin, end 2 on +x).
        timestep: physics step, s.
    """
    root = ET.Element("mujoco", model="tnmjx_segment")
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", autolimits="true")
    ET.SubElement(root, "option", timestep=_f(timestep), integrator="Euler", gravity="0 0 0")
    world = ET.SubElement(root, "worldbody")
    for j, x in ((1, 0.0), (2, stretch * L0)):
        body = ET.SubElement(world, "body", name=f"end{j}", pos=_f(x, 0, 0))
        _slides(body, lambda axis, j=j: f"end{j}_{axis}")
        _point_mass(body, mass)
        ET.SubElement(body, "site", name=f"end{j}", size="0.01")
    tendon = ET.SubElement(root, "tendon")
    sp = ET.SubElement(tendon, "spatial", name="thread")
    ET.SubElement(sp, "site", site="end1")
    ET.SubElement(sp, "site", site="end2")
    act = ET.SubElement(root, "actuator")
    ET.SubElement(
        act, "general", name="thread", tendon="thread", gaintype="fixed", gainprm="0", biastype="affine",
        biasprm=_f(k * L0, -k, -c), forcelimited="true", forcerange=_f(-1e9, 0), ctrllimited="false",
    )
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")
