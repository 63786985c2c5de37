"""Test configuration of the control tests: float64 JAX, restored afterwards."""

import jax
import pytest


@pytest.fixture(autouse=True)
def x64():
    """Run each control test with 64-bit JAX (the library itself never sets global config)."""
    previous = jax.config.jax_enable_x64
    jax.config.update("jax_enable_x64", True)
    yield
    jax.config.update("jax_enable_x64", previous)
