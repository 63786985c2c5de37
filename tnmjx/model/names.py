"""MJCF names of every body, joint, site, geom, tendon and actuator.

The one source of model names: the generator writes them, the simulator,
metrics and renderer look them up.  Knot (a, b) is the knot at grid
position (a L0, b L0, 0) of the flat initial net (SPEC section 2).
"""

from __future__ import annotations

AXES = ("x", "y", "z")

DEBRIS = "debris"
DEBRIS_GEOM = "debris_geom"
DEBRIS_SITE = "debris_com"
CHASER = "chaser"
CHASER_GEOM = "chaser_geom"
CHASER_SITE = "chaser_site"
FLOOR_LIGHT = "sun"
#: Sensor counting the contacts of the debris (found), per physics step.
CONTACT_SENSOR = "debris_contacts"


def knot(a: int, b: int) -> str:
    """Body (and site) of knot (a, b)."""
    return f"knot_{a}_{b}"


def knot_geom(a: int, b: int) -> str:
    """Collision sphere of knot (a, b)."""
    return f"knot_{a}_{b}_col"


def knot_joint(a: int, b: int, axis: str) -> str:
    return f"knot_{a}_{b}_{axis}"


def mu(i: int) -> str:
    """Body (and site) of MU i, i = 1..4."""
    return f"mu{i}"


def mu_geom(i: int) -> str:
    return f"mu{i}_col"


def mu_joint(i: int, axis: str) -> str:
    return f"mu{i}_{axis}"


def thrust(i: int, axis: str) -> str:
    """Thrust actuator of MU i along world axis ``axis``."""
    return f"thrust_mu{i}_{axis}"


def net_thread(a: int, b: int, a2: int, b2: int) -> str:
    """Tendon (and actuator) of the net thread between knots (a, b) and (a2, b2)."""
    return f"net_{a}_{b}__{a2}_{b2}"


def corner_thread(i: int) -> str:
    """Tendon (and actuator) of the corner thread of MU i."""
    return f"corner{i}"


def closing_thread(s: int) -> str:
    """Tendon (and actuator) of closing segment s, s = 0..11."""
    return f"closing{s}"


def tether_mass(j: int) -> str:
    """Body (and site) of the j-th intermediate tether mass, j = 1..n."""
    return f"tether_mass{j}"


def tether_thread(j: int) -> str:
    """Tendon (and actuator) of main-tether segment j, j = 0..n (chaser side first)."""
    return f"tether{j}"


def force_sensor(thread: str) -> str:
    """Sensor of a thread actuator's force (negative of the tension)."""
    return f"{thread}_force"


def length_sensor(thread: str) -> str:
    """Sensor of a thread tendon's length."""
    return f"{thread}_length"


def rate_sensor(thread: str) -> str:
    """Sensor of a thread tendon's length rate."""
    return f"{thread}_rate"


#: Thread classes, in the order used for per-class arrays (peak tensions, limits).
THREAD_CLASSES = ("net", "corner", "closing", "tether")
