"""Per-design parameters applied as model fields equal a model generated from scratch."""

import mujoco
import numpy as np
import pytest

from tnmjx.design import LOWER, SHAPES, UPPER, Design, Scenario, baseline, combination_index
from tnmjx.model import DESIGN_FIELDS, ModelConfig, build_shape, design_fields, design_model, mjcf
from tnmjx.model.generator import nominal_design

#: Visual statistics the compiler derives and that no engine reads (see tnmjx.model.fields).
VISUAL_STATS = ("extent", "center", "meansize")


def array_fields(m: mujoco.MjModel) -> dict[str, np.ndarray]:
    return {n: getattr(m, n) for n in dir(m) if not n.startswith("_") and isinstance(getattr(m, n), np.ndarray)}


def assert_same_model(a: mujoco.MjModel, b: mujoco.MjModel):
    fa, fb = array_fields(a), array_fields(b)
    assert fa.keys() == fb.keys()
    differing = [n for n in fa if fa[n].shape != fb[n].shape
                 or not np.allclose(fa[n], fb[n], rtol=1e-12, atol=1e-12, equal_nan=True)]
    assert differing == []
    for name in ("meanmass", "meaninertia"):
        assert np.isclose(getattr(a.stat, name), getattr(b.stat, name), rtol=1e-12)
    assert a.opt.timestep == b.opt.timestep


@pytest.mark.parametrize("shape", [SHAPES[1], SHAPES[6], SHAPES[8]], ids=lambda s: s.name)
def test_applied_design_equals_generated_design(shape):
    rng = np.random.default_rng(7)
    sm = build_shape(shape)
    for trial in range(2):
        x = LOWER + rng.random(17) * (UPPER - LOWER)
        design = Design(tuple(x), combination_index(trial + 2, trial + 2, shape.n_k, shape.k_cls))
        scen = Scenario(r_D=tuple(rng.uniform(-9, 9, 3)), euler_deg=tuple(rng.uniform(-180, 180, 3)))
        applied, _ = design_model(sm, design, scen)
        fresh = mujoco.MjModel.from_xml_string(mjcf(design, scen))
        assert_same_model(applied, fresh)
    # the template is left as it was
    assert_same_model(sm.model, mujoco.MjModel.from_xml_string(mjcf(nominal_design(shape))))


def test_design_fields_are_exactly_what_differs():
    sm = build_shape(baseline().shape)
    d = baseline().replace(L_net=24.0, r_thread=0.0014, m_MU=2.8, combination=combination_index(4, 2, 11, 1))
    m1, _ = design_model(sm, d, Scenario(r_D=(1.0, -2.0, -45.0)))
    a, b = array_fields(sm.model), array_fields(m1)
    differing = {n for n in a if not np.array_equal(a[n], b[n])}
    assert differing <= set(DESIGN_FIELDS)
    f = design_fields(m1)
    assert set(f) == set(DESIGN_FIELDS)
    assert all(np.array_equal(f[n], getattr(m1, n)) for n in DESIGN_FIELDS)


def test_shape_mismatch_rejected():
    sm = build_shape(SHAPES[0])
    with pytest.raises(ValueError, match="shape"):
        design_model(sm, baseline())


def test_model_config_is_validated():
    from tnmjx.errors import DesignError

    with pytest.raises(DesignError, match="knot_radius_ratio"):
        ModelConfig(knot_radius_ratio=0.6)
    with pytest.raises(DesignError, match="debris_geom"):
        ModelConfig(debris_geom="sphere")
    with pytest.raises(DesignError, match="timestep"):
        ModelConfig(timestep=-1.0)
    with pytest.raises(DesignError, match="tether_masses"):
        ModelConfig(tether_masses=0)
    with pytest.raises(DesignError, match="frictionn"):
        ModelConfig.from_dict({"frictionn": 0.2})


def test_model_config_from_toml(tmp_path):
    path = tmp_path / "model.toml"
    path.write_text("[model]\nknot_radius_ratio = 0.3\ndebris_geom = 'capsule'\n")
    cfg = ModelConfig.from_toml(path)
    assert cfg.knot_radius_ratio == 0.3 and cfg.debris_geom == "capsule"


def test_debris_inertia_and_gravity_are_configurable():
    from tnmjx.errors import DesignError
    from tnmjx.model import names

    cfg = ModelConfig(debris_inertia=(1e5, 1e5, 2e4), gravity=(0.0, 0.0, -1e-3))
    m = mujoco.MjModel.from_xml_string(mjcf(baseline(), None, cfg))
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, names.DEBRIS)
    np.testing.assert_allclose(m.body_inertia[b], [1e5, 1e5, 2e4])
    np.testing.assert_allclose(m.opt.gravity, [0.0, 0.0, -1e-3])
    np.testing.assert_allclose(mujoco.MjModel.from_xml_string(mjcf(baseline())).opt.gravity, 0.0)
    with pytest.raises(DesignError, match="debris_inertia"):
        ModelConfig(debris_inertia=(1.0, -1.0, 1.0))
    with pytest.raises(DesignError, match="gravity"):
        ModelConfig(gravity=(0.0, float("nan"), 0.0))
