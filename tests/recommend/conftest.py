"""Shared fixtures of the recommender tests: one synthetic data set and one model trained on it."""

from __future__ import annotations

import time

import numpy as np
import pytest
import torch

from tnmjx.design import catalogue
from tnmjx.recommend import TrainConfig, build_dataset, synthetic_objective, train

N_X = 6  # continuous variables of the synthetic problem
TRAIN_EPOCHS = 60  # a fixed epoch count (not a time limit) keeps the shared model deterministic


@pytest.fixture(scope="session", autouse=True)
def _one_thread():
    # one thread is faster than two on a shared 2-core machine, and fixes the reduction order
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


@pytest.fixture(scope="session")
def synthetic():
    """The synthetic objective over the 180 tether-net combinations with 6 context variables."""
    return synthetic_objective(catalogue.normalize_features(catalogue.feature_matrix()), N_X, seed=0)


@pytest.fixture(scope="session")
def synthetic_dataset(synthetic):
    """100 subgraphs x 30 nodes = 3,000 samples."""
    return build_dataset(synthetic, 100, 30, n_combinations=180, n_continuous=N_X,
                         features=catalogue.feature_matrix(), seed=1, metadata={"objective": "synthetic"})


@pytest.fixture(scope="session")
def trained(synthetic_dataset):
    """(TrainResult, seconds) of the shared run: lambda_cycle 0.003, TRAIN_EPOCHS epochs."""
    t0 = time.perf_counter()
    res = train(synthetic_dataset, TrainConfig(epochs=TRAIN_EPOCHS, patience=0, seed=0))
    return res, time.perf_counter() - t0


def held_out_contexts(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(u (n, N_X), nodes (n, 30)): fresh contexts and random 30-node subgraphs."""
    rng = np.random.default_rng([seed, 99])
    return rng.random((n, N_X)), np.argsort(rng.random((n, 180)), axis=1)[:, :30]
