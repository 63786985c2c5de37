"""Subgraph data sets for the edge-flow recommender (SPEC section 8).

A data set is ``p_sg`` subgraphs of ``n_sn`` distinct combinations; subgraph
s has one context X_s (the continuous variables normalised to [0, 1]),
shared by its nodes, and every node is evaluated once:

    f[s, i] = f(Z_{nodes[s, i]}, X_s).

The whole plan (nodes and contexts) is drawn up front from the seed, so a
build is a pure function of (objective, sizes, seed).  Evaluation runs
subgraph chunk by chunk and the file is rewritten after every chunk; calling
:func:`build_dataset` again on the same path with the same metadata
evaluates only the subgraphs still missing (resume after an interruption).

File format (open): ``<path>.npz`` with arrays ``nodes`` (S, n) int64
(0-based rows of ``features``), ``x`` (S, n_x), ``f`` (S, n) (NaN: failed or
not yet evaluated), ``v`` (S, n) (constraint violation, NaN where the
objective reports none), ``done`` (S,) bool, ``features`` (K, k); and
``<path>.json`` with the metadata (sizes, seed, and the caller's keys such
as scenario, fidelity and beta).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tnmjx.design import Design, variables
from tnmjx.errors import DesignError
from tnmjx.fileio import savez_atomic, write_atomic

#: (nodes (M,) int 0-based, X (M, n_x) normalised) -> f (M,) or (f (M,), v (M,)).
Objective = Callable[[np.ndarray, np.ndarray], Any]

FORMAT = "tnmjx.recommend/subgraphs"
VERSION = 1


@dataclasses.dataclass(frozen=True, eq=False)
class SubgraphDataset:
    """Evaluated subgraphs.

    Attributes:
        nodes: (S, n) int64, node s, i = row of ``features`` (0-based combination).
        x: (S, n_x) float, normalised contexts in [0, 1].
        f: (S, n) float objectives (NaN = failed / missing).
        v: (S, n) float constraint violations (NaN when not reported).
        done: (S,) bool, subgraphs already evaluated.
        features: (K, k) float raw node features (normalised by the trainer).
        metadata: JSON-serialisable dict (sizes, seed, scenario, fidelity, beta, ...).
    """

    nodes: np.ndarray
    x: np.ndarray
    f: np.ndarray
    v: np.ndarray
    done: np.ndarray
    features: np.ndarray
    metadata: Mapping[str, Any]

    def __post_init__(self):
        s, n = np.shape(self.nodes)
        want = {"x": (s, None), "f": (s, n), "v": (s, n), "done": (s,)}
        for name, shape in want.items():
            got = np.shape(getattr(self, name))
            if len(got) != len(shape) or any(w is not None and g != w for g, w in zip(got, shape, strict=True)):
                raise DesignError(name, f"wrong shape {got}", str(shape))
        if np.ndim(self.features) != 2:
            raise DesignError("features", f"wrong shape {np.shape(self.features)}", "(K, k)")
        if s and (np.min(self.nodes) < 0 or np.max(self.nodes) >= len(self.features)):
            raise DesignError("nodes", "index outside the feature matrix", f"0..{len(self.features) - 1}")

    @property
    def n_subgraphs(self) -> int:
        return int(self.nodes.shape[0])

    @property
    def n_nodes(self) -> int:
        return int(self.nodes.shape[1])

    @property
    def complete(self) -> bool:
        return bool(np.all(self.done))

    def subset(self, idx: np.ndarray) -> SubgraphDataset:
        """The subgraphs ``idx`` (e.g. a train / validation split)."""
        idx = np.asarray(idx, dtype=np.int64)
        return dataclasses.replace(
            self, nodes=self.nodes[idx], x=self.x[idx], f=self.f[idx], v=self.v[idx], done=self.done[idx]
        )


def plan_subgraphs(
    n_subgraphs: int, n_nodes: int, n_combinations: int, n_continuous: int, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """The sampling plan: (nodes (S, n) distinct per row, x (S, n_x) uniform in [0, 1]).

    Raises:
        DesignError: n_nodes > n_combinations or a size < 1.
    """
    for name, val in (("n_subgraphs", n_subgraphs), ("n_nodes", n_nodes), ("n_combinations", n_combinations),
                      ("n_continuous", n_continuous)):
        if int(val) < 1:
            raise DesignError(name, f"invalid value {val!r}", ">= 1")
    if n_nodes > n_combinations:
        raise DesignError("n_nodes", f"{n_nodes} nodes from {n_combinations} combinations", f"<= {n_combinations}")
    rng = np.random.default_rng(seed)
    # a random key per (subgraph, combination); the n smallest are a uniform sample without replacement
    keys = rng.random((n_subgraphs, n_combinations))
    nodes = np.argsort(keys, axis=1, kind="stable")[:, :n_nodes].astype(np.int64)
    x = rng.random((n_subgraphs, n_continuous))
    return nodes, x


def _paths(path: str | Path) -> tuple[Path, Path]:
    p = Path(path)
    stem = p.with_suffix("") if p.suffix in (".npz", ".json") else p
    return stem.with_suffix(".npz"), stem.with_suffix(".json")


def _jsonable(meta: Mapping[str, Any]) -> dict:
    """Round-trip through JSON so comparisons see what the file holds (tuples -> lists, ...)."""
    return json.loads(json.dumps(dict(meta), sort_keys=True))


def save_dataset(path: str | Path, ds: SubgraphDataset) -> Path:
    """Write ``ds`` atomically as ``<path>.npz`` + ``<path>.json``; returns the .npz path."""
    npz, js = _paths(path)
    savez_atomic(npz, nodes=ds.nodes, x=ds.x, f=ds.f, v=ds.v, done=ds.done, features=ds.features)
    write_atomic(js, json.dumps(_jsonable(ds.metadata), indent=1, sort_keys=True))
    return npz


def load_dataset(path: str | Path) -> SubgraphDataset:
    """Read a data set written by :func:`save_dataset` / :func:`build_dataset`.

    Raises:
        DesignError: a file is missing or malformed.
    """
    npz, js = _paths(path)
    if not npz.is_file() or not js.is_file():
        raise DesignError("dataset", f"missing {npz.name} or {js.name} in {npz.parent}", "files from build_dataset")
    try:
        meta = json.loads(js.read_text())
        with np.load(npz, allow_pickle=False) as d:
            arrays = {k: d[k] for k in ("nodes", "x", "f", "v", "done", "features")}
    except (OSError, ValueError, KeyError) as exc:
        raise DesignError("dataset", f"cannot read {npz}: {exc}") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise DesignError("dataset", f"{js} is not a {FORMAT} metadata file")
    return SubgraphDataset(
        arrays["nodes"].astype(np.int64), arrays["x"].astype(float), arrays["f"].astype(float),
        arrays["v"].astype(float), arrays["done"].astype(bool), arrays["features"].astype(float), meta,
    )


def _split_fv(out, m: int) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(out, tuple):
        f, v = out
    else:
        f, v = out, np.full(m, np.nan)
    f, v = np.asarray(f, dtype=float), np.asarray(v, dtype=float)
    if f.shape != (m,) or v.shape != (m,):
        raise DesignError("objective", f"returned shapes {f.shape}, {v.shape}", f"({m},) each")
    return f, v


def build_dataset(
    objective: Objective,
    n_subgraphs: int = 100,
    n_nodes: int = 30,
    *,
    n_combinations: int,
    n_continuous: int,
    features: np.ndarray,
    seed: int,
    path: str | Path | None = None,
    metadata: Mapping[str, Any] | None = None,
    chunk: int = 10,
    progress: bool = False,
) -> SubgraphDataset:
    """Draw and evaluate ``n_subgraphs`` subgraphs of ``n_nodes`` distinct combinations.

    Args:
        objective: batched (nodes (M,) 0-based, X (M, n_x) in [0, 1]) -> f (M,) or (f, v);
            called once per chunk of subgraphs (M = chunk x n_nodes).  For the tether-net,
            wrap the Design evaluator with :func:`design_objective`.
        n_subgraphs, n_nodes: p_sg and n_sn (SPEC: 100 x 30).
        n_combinations: K (tether-net 180, psig20 101).
        n_continuous: n_x (tether-net 17).
        features: (K, k) node features, stored with the data.
        seed: seed of the sampling plan.
        path: where to save (``.npz`` + ``.json``); if it holds a data set with the same
            metadata, only its missing subgraphs are evaluated.  None: in memory only.
        metadata: extra JSON-serialisable keys (scenario, fidelity, beta, ...).
        chunk: subgraphs per objective call (and per save).
        progress: show a tqdm bar.

    Raises:
        DesignError: bad sizes, or ``path`` holds a data set with different metadata.
    """
    features = np.asarray(features, dtype=float)
    if features.shape[0] != n_combinations:
        raise DesignError("features", f"{features.shape[0]} rows for {n_combinations} combinations")
    meta = _jsonable({
        **dict(metadata or {}), "format": FORMAT, "version": VERSION, "n_subgraphs": int(n_subgraphs),
        "n_nodes": int(n_nodes), "n_combinations": int(n_combinations), "n_continuous": int(n_continuous),
        "n_features": int(features.shape[1]), "seed": int(seed),
    })
    nodes, x = plan_subgraphs(n_subgraphs, n_nodes, n_combinations, n_continuous, seed)
    ds = SubgraphDataset(nodes, x, np.full(nodes.shape, np.nan), np.full(nodes.shape, np.nan),
                         np.zeros(n_subgraphs, bool), features, meta)
    if path is not None and _paths(path)[0].is_file():
        old = load_dataset(path)
        if _jsonable(old.metadata) != meta:
            diff = sorted(k for k in set(meta) | set(old.metadata) if meta.get(k) != old.metadata.get(k))
            raise DesignError("dataset", f"{_paths(path)[0]} holds a data set with other metadata (keys {diff})",
                              "the same sizes, seed and metadata, or a new path")
        if not (np.array_equal(old.nodes, nodes) and np.allclose(old.x, x) and np.allclose(old.features, features)):
            raise DesignError("dataset", f"{_paths(path)[0]} does not match its own sampling plan")
        ds = old
    f, v, done = ds.f.copy(), ds.v.copy(), ds.done.copy()
    todo = np.flatnonzero(~done)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n_subgraphs, initial=n_subgraphs - len(todo), desc="subgraphs", unit="sg")
    try:
        for start in range(0, len(todo), max(1, int(chunk))):
            idx = todo[start:start + max(1, int(chunk))]
            m = idx.size * n_nodes
            out = objective(nodes[idx].reshape(-1), np.repeat(x[idx], n_nodes, axis=0))
            fc, vc = _split_fv(out, m)
            f[idx], v[idx], done[idx] = fc.reshape(-1, n_nodes), vc.reshape(-1, n_nodes), True
            ds = dataclasses.replace(ds, f=f.copy(), v=v.copy(), done=done.copy())
            if path is not None:
                save_dataset(path, ds)
            if bar is not None:
                bar.update(idx.size)
    finally:
        if bar is not None:
            bar.close()
    if path is not None and not todo.size:
        save_dataset(path, ds)
    return ds


def design_objective(
    evaluator: Callable[[Sequence[Design]], Any], *, base: int = 1
) -> Objective:
    """Adapt a tether-net Design evaluator to the batched :data:`Objective` of :func:`build_dataset`.

    Node r (0-based row of the catalogue's feature matrix) is combination
    ``r + base``; the normalised context u becomes the design's continuous
    vector ``variables.denormalize(u)``.  The evaluator gets one list of M
    designs per call and returns f (M,) or (f, v).

    Shapes: nodes (M,), u (M, 17) -> f (M,) or (f (M,), v (M,)).
    """

    def objective(nodes: np.ndarray, u: np.ndarray):
        x = variables.denormalize(np.clip(np.asarray(u, dtype=float), 0.0, 1.0))
        designs = [Design(tuple(row), int(r) + base) for row, r in zip(x, np.asarray(nodes), strict=True)]
        return evaluator(designs)

    return objective
