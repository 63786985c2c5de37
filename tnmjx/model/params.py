"""Per-design physical parameters of a net-shape model (SPEC section 2).

:func:`design_params` turns a :class:`~tnmjx.design.Design` (plus scenario
and :class:`~tnmjx.model.config.ModelConfig`) into plain arrays: masses,
initial positions, thread stiffness, damping, rest lengths and tension
limits, thrust limits.  The MJCF generator writes these numbers into the
XML, and :mod:`tnmjx.model.fields` writes the same numbers into the fields
of an already compiled shape model, so both routes give the same model.

Thread law (every thread: net, corner, closing, main tether), SPEC section 2:
tension T = max(0, k (l - L0) + c dl/dt) with

    k = E pi r^2 / L0,   m_seg = rho pi r^2 L0,   c = 2 zeta sqrt(k m_seg).

Thread order, used for every per-thread array: the net threads (all
(a, b)-(a+1, b) pairs, then all (a, b)-(a, b+1) pairs, each in row-major
order of (a, b)), the 4 corner threads (MU 1..4), the 12 closing segments
(perimeter order of :func:`tnmjx.design.catalogue.perimeter_points`), and
the main-tether segments from the chaser down to the net centre knot.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from tnmjx.design import Design, NetShape, Scenario, perimeter_points, reference_scenario
from tnmjx.model.config import ModelConfig

#: Integer codes of the thread classes, matching tnmjx.model.names.THREAD_CLASSES.
NET, CORNER, CLOSING, TETHER = 0, 1, 2, 3


def knot_index(n_k: int, a: int, b: int) -> int:
    """Flat index of knot (a, b) in the (N_k^2,) knot arrays: a * N_k + b."""
    return a * n_k + b


def net_thread_pairs(n_k: int) -> np.ndarray:
    """Grid-neighbour knot pairs, (2 N_k (N_k - 1), 2, 2) int of (a, b) per end."""
    along_a = [((a, b), (a + 1, b)) for a in range(n_k - 1) for b in range(n_k)]
    along_b = [((a, b), (a, b + 1)) for a in range(n_k) for b in range(n_k - 1)]
    return np.array(along_a + along_b, dtype=int)


#: Corner of each MU in units of L_net, (4, 2): MU 1 at knot (0, 0), MU 2 at (N_k-1, 0),
#: MU 3 at (0, N_k-1), MU 4 at (N_k-1, N_k-1).
MU_CORNERS = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])

#: Outward diagonal of each corner (unnormalised signs), (4, 2).
MU_OUTWARD = 2.0 * MU_CORNERS - 1.0


def mu_initial_positions(L_net, L_ct) -> np.ndarray:
    """MU start positions: L_ct beyond each corner knot along the net's outward diagonal.

    Args:
        L_net: (...) net side length, m.
        L_ct: (...) corner-thread length, m.

    Returns:
        (..., 4, 3) positions in frame O, m; z = 0.  MU 1 is at
        (-L_ct/sqrt2, -L_ct/sqrt2, 0), MU 4 at (L_net + L_ct/sqrt2, L_net + L_ct/sqrt2, 0).
    """
    L_net, L_ct = np.broadcast_arrays(np.asarray(L_net, dtype=float), np.asarray(L_ct, dtype=float))
    xy = L_net[..., None, None] * MU_CORNERS + (L_ct[..., None, None] / math.sqrt(2.0)) * MU_OUTWARD
    return np.concatenate([xy, np.zeros(xy.shape[:-1] + (1,))], axis=-1)


@dataclasses.dataclass(frozen=True)
class DesignParams:
    """Physical parameters of one design on its net shape.

    Shapes below: K = N_k^2 knots, T threads (in the module's thread order),
    n = config.tether_masses.

    Attributes:
        shape: the net shape.
        L0: net mesh segment length, m.
        knot_pos: (K, 3) initial knot positions, m.
        knot_mass: (K,) kg.
        knot_radius: knot collision-sphere radius, m.
        mu_pos: (4, 3) initial MU positions, m.
        mu_mass: (4,) m_MU + m_T, kg.
        tether_pos: (n, 3) initial positions of the tether masses, m.
        tether_mass: (n,) kg.
        chaser_pos: (3,) m.
        debris_pos: (3,) m.
        debris_quat: (4,) w, x, y, z.
        thread_class: (T,) int, NET/CORNER/CLOSING/TETHER.
        thread_k: (T,) axial stiffness at the rest length, N/m.
        thread_c: (T,) damping, N s/m.
        thread_rest: (T,) unstretched length, m (closing: the initial one).
        thread_ea: (T,) E A = E pi r^2, N.
        thread_tmax: (T,) tension limit sigma_ult pi r^2, N.
        thread_radius: (T,) m.
        thrust_limit: per-axis thrust bound F_max / sqrt(3), N.
        F_max: N.  I_sp: s.
    """

    shape: NetShape
    L0: float
    knot_pos: np.ndarray
    knot_mass: np.ndarray
    knot_radius: float
    mu_pos: np.ndarray
    mu_mass: np.ndarray
    tether_pos: np.ndarray
    tether_mass: np.ndarray
    chaser_pos: np.ndarray
    debris_pos: np.ndarray
    debris_quat: np.ndarray
    thread_class: np.ndarray
    thread_k: np.ndarray
    thread_c: np.ndarray
    thread_rest: np.ndarray
    thread_ea: np.ndarray
    thread_tmax: np.ndarray
    thread_radius: np.ndarray
    thrust_limit: float
    F_max: float
    I_sp: float

    @property
    def net_mass(self) -> float:
        """Total knot mass, kg."""
        return float(self.knot_mass.sum())


def design_params(
    design: Design, scenario: Scenario | None = None, config: ModelConfig | None = None
) -> DesignParams:
    """Compute the physical parameters of ``design`` (SPEC sections 2 and 6)."""
    scenario = reference_scenario() if scenario is None else scenario
    config = ModelConfig() if config is None else config
    shape, mat, thr = design.shape, design.material, design.thruster
    n_k = shape.n_k
    L_net, L_ct = design["L_net"], design["L_ct"]
    r_net, r_corner, r_close = design["r_thread"], design["r_corner"], config.closing_radius
    L0 = L_net / (n_k - 1)
    zeta = config.damping_ratio

    a, b = np.meshgrid(np.arange(n_k), np.arange(n_k), indexing="ij")
    knot_pos = np.stack([a.ravel() * L0, b.ravel() * L0, np.zeros(n_k * n_k)], axis=1)

    pairs = net_thread_pairs(n_k)
    n_net = len(pairs)
    perim = perimeter_points(shape.n_k, shape.k_cls)
    closing_rest = np.array(
        [abs(perim[(s + 1) % 12][0] - perim[s][0]) + abs(perim[(s + 1) % 12][1] - perim[s][1]) for s in range(12)],
        dtype=float,
    ) * L0
    n_teth = config.tether_masses + 1
    L_teth = config.tether_segment_length

    radius = np.concatenate([
        np.full(n_net, r_net), np.full(4, r_corner), np.full(12, r_close), np.full(n_teth, r_net)
    ])
    rest = np.concatenate([np.full(n_net, L0), np.full(4, L_ct), closing_rest, np.full(n_teth, L_teth)])
    cls = np.concatenate([
        np.full(n_net, NET), np.full(4, CORNER), np.full(12, CLOSING), np.full(n_teth, TETHER)
    ]).astype(int)
    area = math.pi * radius**2
    ea = mat.E * area
    k = ea / rest
    m_seg = mat.rho * area * rest
    c = 2.0 * zeta * np.sqrt(k * m_seg)
    tmax = mat.sigma_ult * area

    # Each net segment's mass is lumped half to each end knot.
    knot_mass = np.zeros(n_k * n_k)
    ends = pairs[:, :, 0] * n_k + pairs[:, :, 1]
    np.add.at(knot_mass, ends[:, 0], 0.5 * m_seg[:n_net])
    np.add.at(knot_mass, ends[:, 1], 0.5 * m_seg[:n_net])
    if config.lump_closing_mass:
        m_close = m_seg[n_net + 4 : n_net + 16]
        for s in range(12):
            for p in (perim[s], perim[(s + 1) % 12]):
                knot_mass[knot_index(n_k, *p)] += 0.5 * m_close[s]

    centre = np.array([L_net / 2, L_net / 2, 0.0])
    chaser_pos = centre + np.array([0.0, 0.0, config.chaser_height])
    frac = np.arange(1, config.tether_masses + 1)[:, None] / n_teth
    tether_pos = chaser_pos + frac * (centre - chaser_pos)
    m_tether = mat.rho * math.pi * r_net**2 * config.tether_length

    return DesignParams(
        shape=shape,
        L0=L0,
        knot_pos=knot_pos,
        knot_mass=knot_mass,
        knot_radius=config.knot_radius_ratio * L0,
        mu_pos=mu_initial_positions(L_net, L_ct),
        mu_mass=np.full(4, design["m_MU"] + thr.m_T),
        tether_pos=tether_pos,
        tether_mass=np.full(config.tether_masses, m_tether / config.tether_masses),
        chaser_pos=chaser_pos,
        debris_pos=np.array(scenario.r_D),
        debris_quat=scenario.quat_wxyz,
        thread_class=cls,
        thread_k=k,
        thread_c=c,
        thread_rest=rest,
        thread_ea=ea,
        thread_tmax=tmax,
        thread_radius=radius,
        thrust_limit=thr.F_max / math.sqrt(3.0),
        F_max=thr.F_max,
        I_sp=thr.I_sp,
    )
