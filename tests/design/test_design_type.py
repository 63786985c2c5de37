"""The Design value type: validation, views, JSON round trip; the scenario."""

import json
import math

import numpy as np
import pytest

from tnmjx.design import (
    LOWER,
    NAMES,
    UPPER,
    Design,
    Scenario,
    Timeline,
    baseline,
    combination_index,
    reference_scenario,
    variables,
)
from tnmjx.errors import DesignError


def mid_design(**changes) -> Design:
    x = (LOWER + UPPER) / 2
    d = Design(tuple(x), 100)
    return d.replace(**changes) if changes else d


def test_baseline_matches_spec():
    b = baseline()
    assert b["m_MU"] == 2.0 and b["r_thread"] == 0.001 and b["r_corner"] == 0.001
    assert b["L_net"] == 22.0 and b["L_ct"] == 2.414
    assert np.all(b.dx == 0) and np.all(b.dy == 0) and np.all(b.v == 0)
    assert (b.thruster.number, b.material.number, b.shape.n_k, b.shape.k_cls) == (1, 1, 11, 1)
    assert b.combination == combination_index(1, 1, 11, 1) == 7
    # L_ct = 2.414 m lies outside [0.5, 2]: the baseline is the one documented exemption
    assert b.bounds_exempt == {"L_ct"}
    with pytest.raises(DesignError, match=r"L_ct.*\[0.5, 2\] m"):
        b.replace(bounds_exempt=frozenset())


def test_variables_order_and_bounds():
    assert len(NAMES) == 17
    assert NAMES[:4] == ("dx_1", "dx_2", "dx_3", "dx_4") and NAMES[-5:] == (
        "m_MU", "r_thread", "r_corner", "L_net", "L_ct")
    np.testing.assert_array_equal(variables.normalize(LOWER), 0.0)
    np.testing.assert_array_equal(variables.normalize(UPPER), 1.0)
    u = np.random.default_rng(0).random((5, 17))
    np.testing.assert_allclose(variables.normalize(variables.denormalize(u)), u)


def test_json_round_trip():
    d = mid_design()
    assert Design.from_json(d.to_json()) == d
    b = baseline()
    again = Design.from_json(b.to_json())
    assert again == b and again.bounds_exempt == {"L_ct"}
    data = json.loads(b.to_json())
    assert data["N_k"] == 11 and data["continuous"]["L_net"] == 22.0


@pytest.mark.parametrize(
    "x, field, allowed",
    [
        (np.zeros(16), "x", "17 values"),
        (np.zeros((17, 1)), "x", "17 values"),
    ],
)
def test_wrong_length_rejected(x, field, allowed):
    with pytest.raises(DesignError, match=allowed) as err:
        Design(tuple(np.ravel(x)) if x.ndim == 1 else x, 1)
    assert err.value.field == field


@pytest.mark.parametrize("name", NAMES)
def test_out_of_bounds_rejected_naming_field_and_range(name):
    var = variables.CONTINUOUS[variables.INDEX[name]]
    for bad in (var.lower - 0.01 * (var.upper - var.lower) - 1e-9, var.upper + 0.01 * (var.upper - var.lower)):
        with pytest.raises(DesignError) as err:
            mid_design(**{name: bad})
        assert err.value.field == name
        assert f"[{var.lower:g}, {var.upper:g}]" in str(err.value)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_rejected(bad):
    with pytest.raises(DesignError, match="not finite") as err:
        mid_design(L_net=bad)
    assert err.value.field == "L_net"


def test_bounds_are_inclusive():
    lo, hi = Design(tuple(LOWER), 1), Design(tuple(UPPER), 180)
    assert lo.x == tuple(LOWER) and hi.x == tuple(UPPER) and (lo.combination, hi.combination) == (1, 180)
    np.testing.assert_array_equal(variables.normalize(np.array([lo.x, hi.x])), [np.zeros(17), np.ones(17)])


def test_unknown_combination_rejected():
    x = tuple((LOWER + UPPER) / 2)
    for bad in (0, 181, -3, 1.5, "7", True):
        with pytest.raises(DesignError) as err:
            Design(x, bad)
        assert err.value.field == "combination"
        assert "1..180" in str(err.value)


def test_invalid_shape_rejected_in_from_parts():
    kw = dict(m_MU=2.5, r_thread=1e-3, r_corner=1e-3, L_net=22.0, L_ct=1.0, thruster=1, material=1)
    with pytest.raises(DesignError, match="K_cls") as err:
        Design.from_parts(**kw, N_k=9, K_cls=1)
    assert "-2..0" in str(err.value)
    with pytest.raises(DesignError, match="N_k"):
        Design.from_parts(**kw, N_k=12, K_cls=0)
    with pytest.raises(DesignError, match="dx"):
        Design.from_parts(**kw, N_k=11, K_cls=0, dx=(0, 0, 0))


def test_malformed_json_rejected():
    with pytest.raises(DesignError, match="malformed JSON"):
        Design.from_json("{not json")
    data = json.loads(mid_design().to_json())
    del data["continuous"]["L_ct"]
    with pytest.raises(DesignError, match="L_ct: missing"):
        Design.from_dict(data)
    data = json.loads(mid_design().to_json())
    data["continuous"]["L_net"] = "22"
    with pytest.raises(DesignError, match="L_net: not a number"):
        Design.from_dict(data)
    data = json.loads(mid_design().to_json())
    data["combination"] = 5
    with pytest.raises(DesignError, match="disagrees"):
        Design.from_dict(data)
    data = json.loads(mid_design().to_json())
    data["continuous"]["L_nett"] = 1.0
    with pytest.raises(DesignError, match="L_nett: unknown"):
        Design.from_dict(data)


def test_design_is_frozen():
    d = mid_design()
    with pytest.raises(AttributeError):
        d.combination = 3


def test_reference_scenario_rotation():
    s = reference_scenario()
    R = s.rotation
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    fx, fy, fz = np.deg2rad(s.euler_deg)
    Rx = np.array([[1, 0, 0], [0, np.cos(fx), -np.sin(fx)], [0, np.sin(fx), np.cos(fx)]])
    Ry = np.array([[np.cos(fy), 0, np.sin(fy)], [0, 1, 0], [-np.sin(fy), 0, np.cos(fy)]])
    Rz = np.array([[np.cos(fz), -np.sin(fz), 0], [np.sin(fz), np.cos(fz), 0], [0, 0, 1]])
    np.testing.assert_allclose(R, Rz @ Ry @ Rx, atol=1e-12)
    w, x, y, z = s.quat_wxyz
    assert w > 0 and np.isclose(w * w + x * x + y * y + z * z, 1.0)
    with pytest.raises(DesignError, match="r_D"):
        Scenario(r_D=(0.0, math.nan, 0.0))
    with pytest.raises(DesignError, match="omega_deg"):
        Scenario(omega_deg=(1.0, 2.0))
    assert Scenario.from_dict(s.to_dict()) == s


def test_timeline_validation():
    t = Timeline()
    assert (t.t_f, t.t_close, t.t_end, t.dt_control) == (25.0, 25.0, 35.0, 0.05)
    with pytest.raises(DesignError, match="t_f"):
        Timeline(t_f=40.0)
    with pytest.raises(DesignError, match="dt_control"):
        Timeline(dt_control=0.0)
