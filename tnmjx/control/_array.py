"""Array-namespace choice shared by the control modules.

The guidance functions are written once against the common subset of numpy
and jax.numpy: called with numpy arrays (or floats) they compute in numpy at
the input's precision, called with JAX arrays or inside a trace they stay in
JAX.  This keeps the model generator and the tests free of JAX's default
float32 while the MPC uses the same code inside a jitted step.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def namespace(*arrays):
    """``jax.numpy`` if any argument is a JAX array or tracer, else ``numpy``."""
    return jnp if any(isinstance(a, jax.Array) for a in arrays) else np


def asfloat(xp, x):
    """``x`` as a floating array of namespace ``xp`` (numpy: float64; JAX: its default float)."""
    if xp is np:
        return np.asarray(x, dtype=float)
    x = jnp.asarray(x)
    return x if jnp.issubdtype(x.dtype, jnp.floating) else x.astype(jnp.result_type(float))
