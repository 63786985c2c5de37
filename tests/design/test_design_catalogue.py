"""The catalogues, the 180-combination enumeration and the closing-knot mapping."""

import numpy as np
import pytest

from tnmjx.design import (
    FEATURE_NAMES,
    N_COMBINATIONS,
    SHAPES,
    catalogue,
    closing_knots,
    combination,
    combination_index,
    combinations,
    feature_matrix,
    normalize_features,
    perimeter_points,
)
from tnmjx.errors import DesignError


def test_enumeration_count_order_uniqueness():
    combos = combinations()
    assert N_COMBINATIONS == 180 == len(combos)
    assert [c.index for c in combos] == list(range(1, 181))
    keys = [(c.thruster.number, c.material.number, c.shape.n_k, c.shape.k_cls) for c in combos]
    assert len(set(keys)) == 180
    # thruster-major, then material, then shape
    assert keys == sorted(keys, key=lambda k: (k[0], k[1], SHAPES.index(catalogue.NetShape(k[2], k[3]))))
    assert [k[0] for k in keys[:36]] == [1] * 36 and keys[36][0] == 2
    assert [k[1] for k in keys[:12]] == [1] * 12 and keys[12][1] == 2
    for c in combos:
        assert combination_index(c.thruster.number, c.material.number, c.shape.n_k, c.shape.k_cls) == c.index


def test_features_of_first_and_last():
    assert FEATURE_NAMES == ("F_max", "I_sp", "m_T", "E_n", "rho_n", "N_k", "K_cls")
    np.testing.assert_array_equal(combination(1).features, [8.9, 60.0, 0.37, 70.0e9, 1390.0, 9, -2])
    np.testing.assert_array_equal(combination(180).features, [6.0, 250.0, 0.25, 112.4e9, 1440.0, 13, 1])


def test_shapes_are_the_twelve_of_the_spec():
    assert [(s.n_k, s.k_cls) for s in SHAPES] == [
        (9, -2), (9, -1), (9, 0), (11, -2), (11, -1), (11, 0), (11, 1),
        (13, -3), (13, -2), (13, -1), (13, 0), (13, 1),
    ]


def test_normalized_features_span_unit_interval():
    z = normalize_features(feature_matrix())
    assert z.shape == (180, 7)
    np.testing.assert_allclose(z.min(axis=0), 0.0)
    np.testing.assert_allclose(z.max(axis=0), 1.0)


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.name)
def test_closing_knots_valid_for_every_allowed_shape(shape):
    c, cm = closing_knots(shape.n_k, shape.k_cls)
    n = shape.n_k - 1
    assert c != cm, "distinct"
    assert c + cm == n, "symmetric about the edge middle"
    assert 0 < c < n and 0 < cm < n, "in range and not a corner"
    assert c < cm, "c lies on the corner-0 half"
    pts = perimeter_points(shape.n_k, shape.k_cls)
    assert len(pts) == 12 and len(set(pts)) == 12
    for a, b in pts:
        assert a in (0, n) or b in (0, n), "on the perimeter"
    # consecutive points share an edge, so each closing segment runs along one edge
    for s in range(12):
        (a1, b1), (a2, b2) = pts[s], pts[(s + 1) % 12]
        assert a1 == a2 or b1 == b2


def test_closing_offset_extremes_match_study_bounds():
    # lowest K_cls: knots next to the corners; highest: next to the edge centre
    for n_k, ks in catalogue.K_CLS_RANGES.items():
        assert closing_knots(n_k, ks[0])[0] == 1
        centre = (n_k - 1) // 2
        assert closing_knots(n_k, ks[-1])[0] == centre - 1


@pytest.mark.parametrize("n_k", [9, 11, 13])
def test_next_k_cls_outside_range_is_rejected(n_k):
    ks = catalogue.K_CLS_RANGES[n_k]
    n = n_k - 1
    for k in (ks[0] - 1, ks[-1] + 1):
        c = catalogue.closing_knot_offset(n_k, k)
        # the mapping itself gives an invalid pair there ...
        assert c == 0 or c == n - c, "a corner, or the two knots coincide"
        # ... and the catalogue refuses it
        with pytest.raises(DesignError, match="K_cls") as err:
            closing_knots(n_k, k)
        assert f"{ks[0]}..{ks[-1]}" in str(err.value)


def test_unknown_shape_and_combination_rejected():
    with pytest.raises(DesignError, match="N_k.*9, 11, 13"):
        closing_knots(10, 0)
    with pytest.raises(DesignError, match=r"combination.*1\.\.180"):
        combination(0)
    with pytest.raises(DesignError, match=r"combination.*1\.\.180"):
        combination(181)
    with pytest.raises(DesignError, match=r"thruster.*1\.\.5"):
        combination_index(6, 1, 11, 0)
    with pytest.raises(DesignError, match=r"material.*1\.\.3"):
        combination_index(1, 0, 11, 0)


def test_thread_limit():
    m = catalogue.MATERIALS[0]
    assert catalogue.thread_limit(m, 1e-3) == pytest.approx(3.0e9 * np.pi * 1e-6)
