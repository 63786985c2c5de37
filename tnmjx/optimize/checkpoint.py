"""Checkpoints of an MDPSO run: one ``.npz`` file, written atomically after every iteration.

The file is a plain NumPy archive (no pickles): the state's arrays under
their field names plus ``meta``, a JSON document (UTF-8, stored as a uint8
array) with the scalars, the generator's bit-generator state, the
hyper-parameters, the search space's fingerprint, the problem's name and the
history.  Floats round-trip exactly (JSON writes the shortest repr, and
``Infinity`` for inf), so a resumed run reproduces the uninterrupted one.

Writing goes through :func:`tnmjx.fileio.savez_atomic` (a temporary file in
the same directory, then :func:`os.replace`), so a crash mid-write leaves the
previous checkpoint.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from tnmjx.errors import DesignError
from tnmjx.fileio import savez_atomic
from tnmjx.optimize.mdpso import ARRAY_FIELDS, IterationRecord, MDPSOParams, MDPSOState
from tnmjx.optimize.space import Space

FORMAT = "tnmjx.mdpso.checkpoint"
VERSION = 1
_SCALARS = (
    "gbest_f", "gbest_v", "gbest_label", "gamma_c", "diversity", "iteration", "n_evals",
    "stall_ref_f", "stall_ref_v", "stall_count", "seed", "rng_state", "wall_s",
)


def checkpoint_beside(store_path: str | Path, name: str = "mdpso") -> Path:
    """The checkpoint path next to an evaluation store: ``<store stem>.<name>.ckpt.npz`` in its folder."""
    store = Path(store_path)
    return store.with_name(f"{store.stem}.{name}.ckpt.npz")


def save_checkpoint(
    path: str | Path, state: MDPSOState, params: MDPSOParams, space: Space, *, problem: str = "", extra=None
) -> Path:
    """Atomically write ``state`` (and what is needed to continue it) to ``path``.

    Args:
        path: target file (``.npz`` is the natural suffix; the name is used as given).
        state: the state after a :meth:`~tnmjx.optimize.mdpso.MDPSO.tell`.
        params: the run's hyper-parameters.
        space: the search space (its fingerprint is checked on load).
        problem: the problem's name (checked on resume).
        extra: optional JSON-ready dict stored alongside.
    """
    path = Path(path)
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "problem": problem,
        "space": space.fingerprint(),
        "params": params.to_dict(),
        "scalars": {k: getattr(state, k) for k in _SCALARS},
        "history": [dataclasses.asdict(r) for r in state.history],
        "extra": extra or {},
    }
    arrays = {name: np.asarray(getattr(state, name)) for name in ARRAY_FIELDS}
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8)
    savez_atomic(path, **arrays)
    return path


@dataclasses.dataclass(frozen=True)
class Checkpoint:
    """A loaded checkpoint.

    Attributes:
        state: the optimizer state (``t_last`` reset to now).
        params: the hyper-parameters of the run.
        space: the search-space fingerprint stored with it.
        problem: the problem name stored with it.
        extra: the extra dict stored with it.
    """

    state: MDPSOState
    params: MDPSOParams
    space: list[Any]
    problem: str
    extra: dict[str, Any]


def load_checkpoint(path: str | Path) -> Checkpoint:
    """Read a checkpoint written by :func:`save_checkpoint`.

    Raises:
        DesignError: missing file, not a checkpoint, or an unknown version.
    """
    path = Path(path)
    if not path.is_file():
        raise DesignError("checkpoint", f"file not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: np.array(data[k]) for k in data.files}
    except (OSError, ValueError) as exc:
        raise DesignError("checkpoint", f"not a readable .npz archive: {path} ({exc})") from None
    if "meta" not in arrays:
        raise DesignError("checkpoint", f"no metadata in {path}")
    meta = json.loads(arrays.pop("meta").tobytes().decode("utf-8"))
    if meta.get("format") != FORMAT:
        raise DesignError("checkpoint", f"not an MDPSO checkpoint: {path}")
    if meta.get("version") != VERSION:
        raise DesignError("checkpoint", f"unsupported version {meta.get('version')!r}", str(VERSION))
    missing = [k for k in ARRAY_FIELDS if k not in arrays]
    if missing:
        raise DesignError("checkpoint", f"missing arrays {missing}")
    history = tuple(IterationRecord(**r) for r in meta["history"])
    state = MDPSOState(
        **{k: arrays[k] for k in ARRAY_FIELDS}, **meta["scalars"], history=history, t_last=time.perf_counter()
    )
    return Checkpoint(state, MDPSOParams(**meta["params"]), meta["space"], meta["problem"], meta["extra"])
