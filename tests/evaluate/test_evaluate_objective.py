"""The objective f_MU (SPEC section 7), the constraint violation (SPEC section 9) and beta."""

import math

import numpy as np
import pytest

from tnmjx.errors import DesignError
from tnmjx.evaluate import BETA_DEFAULT, ObjectiveConfig, Store, beta_from_fuel, beta_from_store, objective, violation


def f(fuel, cqi, n_locked, success, beta=BETA_DEFAULT):
    return float(objective([fuel], [cqi], [n_locked], [success], ObjectiveConfig(beta=beta))[0])


def test_success_scores_the_fuel():
    assert f(0.153, 1.2, 12, True) == 0.153
    assert violation([1.2], [12])[0] == 0.0


def test_cqi_failure():
    # all 12 locked but the net is too far off the debris
    assert f(0.2, 4.0, 12, False, beta=0.3) == pytest.approx(math.log(1.5**2 + 1) + 0.0 + 0.3, abs=1e-15)
    assert violation([4.0], [12])[0] == pytest.approx(1.5)


def test_locking_failure():
    assert f(0.2, 2.5, 9, False, beta=0.3) == pytest.approx(0.0 + math.log(3**2 + 1) + 0.3, abs=1e-15)
    # I_CQI below 2.5 costs ln((I - 2.5)^2 + 1) too, as SPEC writes it
    assert f(0.2, 2.0, 9, False, beta=0.3) == pytest.approx(math.log(0.25 + 1) + math.log(10) + 0.3, abs=1e-15)
    assert violation([2.0], [9])[0] == 3.0


def test_tension_failure():
    # SPEC section 5: a tension failure reports I_CQI = 50, N_L = 0
    expected = math.log(47.5**2 + 1) + math.log(12**2 + 1) + 1.0
    assert f(0.05, 50.0, 0, False) == pytest.approx(expected, abs=1e-14)
    assert violation([50.0], [0])[0] == pytest.approx(47.5 + 12)


def test_every_failure_scores_above_every_success_with_spec_beta():
    fuel = np.array([0.10, 0.18, 0.3, 0.05])
    success = np.array([True, True, False, False])
    beta = beta_from_fuel(fuel, success)
    assert beta == pytest.approx(1.5 * 0.18)
    f_all = objective(fuel, [1.0, 2.0, 2.5, 50.0], [12, 12, 11, 0], success, ObjectiveConfig(beta=beta))
    assert f_all[~success].min() > f_all[success].max()


def test_beta_needs_a_success_and_a_valid_value():
    with pytest.raises(DesignError, match="beta"):
        beta_from_fuel([0.1], [False])
    with pytest.raises(DesignError, match="beta.*>= 0"):
        ObjectiveConfig(beta=float("nan"))


def test_beta_from_store():
    from _evaluate_helpers import aiming_variants, fake_outcomes

    from tnmjx.evaluate.store import input_columns, outcome_records

    designs = aiming_variants(3)
    out = fake_outcomes(designs)
    with Store() as st:
        rows = [{"key": str(i), **input_columns(d, "{}", "{}"), **r, "wall_time": 0.0}
                for i, (d, r) in enumerate(zip(designs, outcome_records(out), strict=True))]
        st.put_batch(rows, settings_key="s", settings="{}")
        assert beta_from_store(st) == pytest.approx(1.5 * out.fuel[out.success].max())


def test_objective_has_the_same_bits_as_the_c_librarys_log_on_every_host():
    """numpy's vectorised log differs in the last bit on AVX-512 hosts; the objective must not (a data set's
    digest, and so the recommender's checkpoints, are resumed on whichever host a study continues)."""
    rng = np.random.default_rng(7)
    n = 20_000
    cqi = rng.uniform(0.0, 50.0, n)
    n_locked = rng.integers(0, 13, n)
    got = objective(np.zeros(n), cqi, n_locked, np.zeros(n, bool), ObjectiveConfig(beta=1.7595841516030348))
    want = [math.log((c - 2.5) ** 2 + 1.0) + math.log((k - 12.0) ** 2 + 1.0) + 1.7595841516030348
            for c, k in zip(cqi.tolist(), n_locked.tolist(), strict=True)]
    assert got.tolist() == want
    # the survey outcome whose objective came out one bit apart on an AVX-512 host and an AVX2 host
    assert f(1.166568492906121, 1.1774825967785758, 10, False, beta=1.7595841516030348) == 4.3802782915274046
    # shape, NaN and a batch of one survive the element-wise log
    assert objective([[0.1]], [[np.nan]], [[12]], [[False]]).shape == (1, 1)
    assert np.isnan(objective([0.1], [np.nan], [12], [False])[0])
