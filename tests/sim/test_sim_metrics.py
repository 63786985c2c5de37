"""End-of-mission metrics and the winch plan, against closed forms."""

import itertools

import numpy as np
import pytest

from tnmjx.design import Timeline
from tnmjx.sim import MissionConfig, capture_quality, hull_volume_area, winch_plan
from tnmjx.sim.config import load_config


def cube(side=2.0, centre=(0.0, 0.0, 0.0)):
    return np.array(list(itertools.product([-side / 2, side / 2], repeat=3))) + np.asarray(centre)


def test_hull_of_a_cube_and_of_a_flat_square():
    V, S = hull_volume_area(cube(2.0))
    assert V == pytest.approx(8.0) and S == pytest.approx(24.0)
    flat = np.array([[0, 0, 0], [3, 0, 0], [0, 3, 0], [3, 3, 0], [1, 1, 0]], float)
    V, S = hull_volume_area(flat)
    assert V == 0.0 and S == pytest.approx(18.0), "a flat net: both faces of the sheet"


def test_cqi_closed_form():
    pts = cube(5.0, centre=(1.0, 2.0, 3.0))
    mass = np.ones(len(pts))
    V_D, S_D, L_c = 125.3, 159.9, 1.95
    debris = np.array([1.0, 2.0, 3.0 + 0.5])
    cqi, parts = capture_quality(pts, mass, debris, V_D, S_D, L_c)
    expected = 0.1 * abs(125.0 - V_D) / V_D + 0.1 * abs(150.0 - S_D) / S_D + 0.8 * 0.5 / L_c
    assert cqi == pytest.approx(expected, rel=1e-12)
    assert parts["inside"] and parts["q_n"] == pytest.approx(0.5)
    # the net CoM is mass-weighted
    heavy = mass.copy()
    heavy[pts[:, 2] > 3.0] = 3.0
    _, parts = capture_quality(pts, heavy, debris, V_D, S_D, L_c)
    assert parts["q_n"] == pytest.approx(abs(3.0 + 2.5 * (3 - 1) / (3 + 1) - 3.5))
    _, parts = capture_quality(pts, mass, debris + 10.0, V_D, S_D, L_c)
    assert not parts["inside"]


def test_winch_reels_on_schedule_and_holds_at_stall():
    m = MissionConfig(timeline=Timeline(t_f=1.0, t_close=1.0, t_end=20.0))
    L_init = np.full((2, 12), 8.0)
    L_rest = L_init.copy()
    length = L_init.copy()
    length[1, 3] = 8.0 * (1 + 300 / 2.2e5 * 1.0)  # segment 3 of rollout 1 stretched past T_stall
    ea, c = np.full((2, 12), 2.2e5), np.full((2, 12), 5.0)
    rate = np.zeros((2, 12))
    ctrl, end, held = winch_plan(L_rest, L_init, length, rate, ea, c, 0.95, 50, 0.001, m)
    assert np.all(ctrl == 1 / 8.0) and np.all(end == 8.0), "nothing before t_close"
    ctrl, end, held = winch_plan(L_rest, L_init, length, rate, ea, c, 1.0, 50, 0.001, m)
    step = m.reel_rate * 8.0 * 0.05
    np.testing.assert_allclose(end[0], 8.0 - step)
    assert held[1, 3] and end[1, 3] == 8.0
    np.testing.assert_allclose(1 / ctrl[0, :, 0], 8.0 - m.reel_rate * 8.0 * 0.001 * np.arange(1, 51))
    # the floor
    ctrl, end, _ = winch_plan(np.full((1, 12), 0.41), np.full((1, 12), 8.0), np.full((1, 12), 0.41),
                              np.zeros((1, 12)), ea[:1], c[:1], 5.0, 50, 0.001, m)
    np.testing.assert_allclose(end, m.reel_floor * 8.0)


def test_mission_config_validation_and_toml(tmp_path):
    from tnmjx.errors import DesignError

    with pytest.raises(DesignError, match="lock_fraction"):
        MissionConfig(lock_fraction=1.5)
    with pytest.raises(DesignError, match="T_stall"):
        MissionConfig(T_stall=-1.0)
    path = tmp_path / "c.toml"
    path.write_text("[mission]\nT_stall = 150.0\n[mission.timeline]\nt_end = 30.0\n[fidelity]\nstiffness_scale = 0.5\n")
    mission, fid = load_config(path)
    assert mission.T_stall == 150.0 and mission.timeline.t_end == 30.0 and fid.stiffness_scale == 0.5
    path.write_text("[mission]\nT_stal = 150.0\n")
    with pytest.raises(DesignError, match="T_stal"):
        load_config(path)
