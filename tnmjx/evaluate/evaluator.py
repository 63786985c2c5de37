"""The evaluator: designs in, objective and outcomes out, each simulated at most once.

``evaluate(designs, scenario, config=..., store=...)`` returns a
:class:`Results` in the order of ``designs``.  It

1. validates every input before anything is simulated or written;
2. keys each design canonically (:mod:`tnmjx.evaluate.keys`) and drops
   duplicates and every design the store already holds;
3. plans batches (:func:`plan_batches`): one net shape and one physics step
   per batch, sized to a memory budget;
4. simulates them, here or on Dask workers (:mod:`tnmjx.evaluate.dask_backend`),
   and commits each batch to the store as it finishes (only this, the
   coordinating process, writes);
5. reads every result back from the store and adds the objective f_MU and
   the constraint violation v (:mod:`tnmjx.evaluate.objective`).

**Batch independence.**  With an automatic step (``Fidelity.timestep`` None)
the simulator steps a batch at the smallest stability bound of its designs,
so a design's outcome would depend on its batch companions.  The planner
therefore groups designs by (net shape, physics steps per control period
n_sub), where n_sub = ceil(dt_control / (dt_safety x the design's own
stability bound)) is a function of the design alone: within a group every
design steps at dt_control / n_sub whatever the batch, and every rollout of
a batch is otherwise independent (own MjModel, own QP in the batched MPC,
whose finished problems are frozen).  A stored outcome is thus the outcome
of the design simulated on its own, and local, distributed and resumed
evaluations store identical outcomes.

**Batch sizes.**  A group is cut into batches of at most
``min(max_batch, memory_budget / per-mission estimate)`` designs, by
default in powers of two (``pow2_batches``): the simulator's MPC is
compiled by JAX once per batch size and process, so powers of two bound the
compilations at log2(max_batch) + 1 per process.
"""

from __future__ import annotations

import dataclasses
import math
import socket
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import mujoco
import numpy as np

from tnmjx.command import check_stop
from tnmjx.design import Design, NetShape, Scenario, reference_scenario
from tnmjx.errors import BudgetExhausted, DesignError, TnmjxError
from tnmjx.evaluate import keys as keys_mod
from tnmjx.evaluate.objective import BETA_DEFAULT, ObjectiveConfig, objective, violation
from tnmjx.evaluate.store import OUTCOME_NAMES, Store, input_columns, outcome_records
from tnmjx.model.config import ModelConfig
from tnmjx.model.fields import ShapeModel, build_shape
from tnmjx.sim import SimConfig
from tnmjx.sim.mission import design_steps as sim_design_steps

#: simulate_fn(shape_model, designs, scenario, sim_config) -> Outcomes, e.g. :func:`tnmjx.sim.simulate`.
SimulateFn = Callable[..., object]


def _default_sim() -> SimConfig:
    # The simulator's default (REFERENCE fidelity): PRODUCTION has not passed the fidelity contract
    # (benchmarks/results/fidelity.md), so it is used only when asked for.
    return SimConfig()


@dataclasses.dataclass(frozen=True, kw_only=True)
class EvaluateConfig:
    """How evaluations are run.

    Attributes:
        sim: the simulator settings (default: the simulator's defaults:
            engine "auto", REFERENCE fidelity, the full mission).  They enter every
            evaluation's key; an ``"auto"`` engine is resolved by the
            coordinating process (:func:`tnmjx.evaluate.keys.resolve`).
        beta: failure offset of f_MU, kg (default
            :data:`~tnmjx.evaluate.objective.BETA_DEFAULT`); it does not
            enter the key: stored outcomes are independent of it.
        max_batch: at most this many missions per simulator call (32).
        memory_budget: bytes one process may spend on a batch's models and
            buffers (1 GiB); batches are cut to fit (:func:`mission_bytes`).
        pow2_batches: cut batches in powers of two (see the module doc).
        workers: 1 simulates in this process; more starts a local Dask
            cluster of that many single-threaded worker processes bound to
            127.0.0.1.
        scheduler: a Dask scheduler address (``"tcp://host:8786"``); when
            set, batches run on that cluster whatever ``workers`` says.
        progress: show a progress bar (missions/s).
    """

    sim: SimConfig = dataclasses.field(default_factory=_default_sim)
    beta: float = BETA_DEFAULT
    max_batch: int = 32
    memory_budget: float = float(2**30)
    pow2_batches: bool = True
    workers: int = 1
    scheduler: str | None = None
    progress: bool = False

    def __post_init__(self):
        if not isinstance(self.sim, SimConfig):
            raise DesignError("sim", f"expected a SimConfig, got {type(self.sim).__name__}")
        ObjectiveConfig(beta=self.beta)  # validates beta
        for name in ("max_batch", "workers"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise DesignError(name, f"value {value!r} must be a positive integer", "integers >= 1")
        mb = self.memory_budget
        if isinstance(mb, bool) or not isinstance(mb, (int, float)) or not math.isfinite(mb) or mb <= 0:
            raise DesignError("memory_budget", f"value {mb!r} must be a finite positive number", "> 0 bytes")
        if self.scheduler is not None and (not isinstance(self.scheduler, str) or not self.scheduler.strip()):
            raise DesignError("scheduler", f"value {self.scheduler!r} is not an address", "e.g. 'tcp://host:8786'")

    @property
    def objective(self) -> ObjectiveConfig:
        return ObjectiveConfig(beta=self.beta, cqi_limit=self.sim.mission.cqi_success)

    @property
    def distributed(self) -> bool:
        return self.scheduler is not None or self.workers > 1


class ShapeModelCache:
    """One built :class:`ShapeModel` per (shape, model config), held by whoever owns the cache (a process)."""

    def __init__(self):
        self._models: dict[tuple[NetShape, ModelConfig], ShapeModel] = {}

    def get(self, shape: NetShape, config: ModelConfig) -> ShapeModel:
        key = (shape, config)
        if key not in self._models:
            self._models[key] = build_shape(shape, config)
        return self._models[key]

    def __len__(self) -> int:
        return len(self._models)


# ---------------------------------------------------------------------------
# planning
# ---------------------------------------------------------------------------
def design_steps(shape_model: ShapeModel, design: Design, scenario: Scenario, sim: SimConfig) -> int:
    """Physics steps per control period of ``design`` alone: :func:`tnmjx.sim.mission.design_steps`."""
    return sim_design_steps(shape_model, design, scenario, sim.fidelity, sim.mission)


def mission_bytes(shape_model: ShapeModel, n_sub: int, sim: SimConfig) -> int:
    """Estimated memory of one mission of a batch, bytes.

    Its MjModel copy and MjData (about twice the model size), one control
    period of full-physics states and sensor values (the C engine holds one
    period at a time), and the thrust history of the mission.
    """
    m = shape_model.model
    nstate = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    n_ticks = int(round(sim.mission.timeline.t_end / sim.mission.timeline.dt_control))
    return int(2 * mujoco.mj_sizeModel(m) + 8 * n_sub * (nstate + m.nsensordata) + 8 * n_ticks * 12)


@dataclasses.dataclass(frozen=True)
class Batch:
    """One simulator call: designs of one shape and one step.

    Attributes:
        shape: the net shape.  n_sub: physics steps per control period.
        items: indices into the planner's design list, in input order.
    """

    shape: NetShape
    n_sub: int
    items: tuple[int, ...]


def _cut(n: int, cap: int, pow2: bool) -> list[int]:
    sizes = []
    while n > 0:
        size = min(n, cap)
        if pow2:
            size = 1 << (size.bit_length() - 1)
        sizes.append(size)
        n -= size
    return sizes


def plan_batches(designs: Sequence[Design], scenario: Scenario, config: EvaluateConfig,
                 cache: ShapeModelCache) -> list[Batch]:
    """Group ``designs`` by (shape, n_sub) and cut the groups into batches (see the module doc).

    Groups come in order of their first design; designs keep their input order.
    """
    groups: dict[tuple[NetShape, int], list[int]] = {}
    for i, d in enumerate(designs):
        sm = cache.get(d.shape, config.sim.model)
        groups.setdefault((d.shape, design_steps(sm, d, scenario, config.sim)), []).append(i)
    batches = []
    for (shape, n_sub), items in groups.items():
        sm = cache.get(shape, config.sim.model)
        cap = max(1, min(config.max_batch, int(config.memory_budget // mission_bytes(sm, n_sub, config.sim))))
        start = 0
        for size in _cut(len(items), cap, config.pow2_batches):
            batches.append(Batch(shape, n_sub, tuple(items[start : start + size])))
            start += size
    return batches


# ---------------------------------------------------------------------------
# running one batch (here or on a worker)
# ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class BatchJob:
    """Everything a process needs to simulate one batch (picklable)."""

    batch_id: int
    shape: NetShape
    n_sub: int
    designs: tuple[Design, ...]
    scenario: Scenario
    sim: SimConfig
    simulate_fn: SimulateFn | None = None


@dataclasses.dataclass(frozen=True)
class BatchResult:
    """A simulated batch: the stored outcome columns per design, and timings."""

    batch_id: int
    records: tuple[dict, ...]
    wall_time: float
    worker: str


def run_batch(job: BatchJob, cache: ShapeModelCache) -> BatchResult:
    """Simulate ``job`` with the shape model from ``cache``; the unit of work of every backend."""
    if job.simulate_fn is None:
        from tnmjx.sim import simulate as simulate_fn
    else:
        simulate_fn = job.simulate_fn
    sm = cache.get(job.shape, job.sim.model)
    t0 = time.perf_counter()
    out = simulate_fn(sm, list(job.designs), job.scenario, job.sim)
    wall = time.perf_counter() - t0
    if len(out.fuel) != len(job.designs):
        raise TnmjxError(f"simulator returned {len(out.fuel)} outcomes for a batch of {len(job.designs)}")
    return BatchResult(job.batch_id, tuple(outcome_records(out)), wall, f"{socket.gethostname()}")


# ---------------------------------------------------------------------------
# results
# ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Results:
    """Evaluations of B designs, in input order.

    Attributes:
        keys: (B,) canonical evaluation keys.
        objective: (B,) f_MU (SPEC section 7), kg for a success.
        violation: (B,) v = max(0, I_CQI - 2.5) + |N_L - 12| (SPEC section 9).
        fuel: (B,) kg.  cqi: (B,) I_CQI.  n_locked: (B,) int N_L.
        success: (B,) bool.  failure: (B,) str "none", "tension" or "numerical".
        wall_time: (B,) s, the design's share of its batch's simulation time.
        cached: (B,) bool, the outcome was in the store before this call.
        outcomes: (B,) dicts of every stored outcome column (:data:`OUTCOME_NAMES`).
        simulated: missions simulated by this call.
    """

    keys: tuple[str, ...]
    objective: np.ndarray
    violation: np.ndarray
    fuel: np.ndarray
    cqi: np.ndarray
    n_locked: np.ndarray
    success: np.ndarray
    failure: np.ndarray
    wall_time: np.ndarray
    cached: np.ndarray
    outcomes: tuple[dict, ...]
    simulated: int

    def __len__(self) -> int:
        return len(self.keys)

    @property
    def feasible(self) -> np.ndarray:
        """(B,) bool, v = 0."""
        return self.violation == 0

    def row(self, i: int) -> dict:
        """Design ``i``'s result as a plain dict."""
        return {
            "key": self.keys[i], "objective": float(self.objective[i]), "violation": float(self.violation[i]),
            "fuel": float(self.fuel[i]), "cqi": float(self.cqi[i]), "n_locked": int(self.n_locked[i]),
            "success": bool(self.success[i]), "failure": str(self.failure[i]),
            "wall_time": float(self.wall_time[i]), "cached": bool(self.cached[i]),
        }


def _results(keys: list[str], found: dict[str, dict], cached: np.ndarray, simulated: int,
             objective_config: ObjectiveConfig) -> Results:
    rows = [found[k] for k in keys]
    col = {n: [r[n] for r in rows] for n in (*OUTCOME_NAMES, "wall_time")}
    fuel = np.array(col["fuel"], dtype=float)
    cqi = np.array(col["cqi"], dtype=float)
    n_locked = np.array(col["n_locked"], dtype=int)
    success = np.array(col["success"], dtype=bool)
    return Results(
        keys=tuple(keys), objective=objective(fuel, cqi, n_locked, success, objective_config),
        violation=violation(cqi, n_locked, objective_config), fuel=fuel, cqi=cqi, n_locked=n_locked,
        success=success, failure=np.array(col["failure"], dtype=str), wall_time=np.array(col["wall_time"], float),
        cached=cached, outcomes=tuple({n: r[n] for n in OUTCOME_NAMES} for r in rows), simulated=simulated,
    )


# ---------------------------------------------------------------------------
# evaluate
# ---------------------------------------------------------------------------
def _check_designs(designs) -> list[Design]:
    if isinstance(designs, (Design, str, bytes)) or not isinstance(designs, Iterable):
        raise DesignError("designs", f"expected a sequence of designs, got {type(designs).__name__}")
    checked = []
    for i, d in enumerate(designs):
        if isinstance(d, dict):
            try:
                d = Design.from_dict(d)
            except DesignError as exc:
                raise DesignError(f"designs[{i}].{exc.field}", str(exc).split(": ", 1)[-1]) from None
        if not isinstance(d, Design):
            raise DesignError(f"designs[{i}]", f"not a Design: {type(d).__name__}", "Design or its to_dict()")
        checked.append(d)
    return checked


def open_store(store) -> tuple[Store, bool]:
    """(store, owned): a :class:`Store` as given, or opened from a path (None: in memory)."""
    if store is None:
        return Store(), True
    if isinstance(store, Store):
        return store, False
    if isinstance(store, (str, Path)):
        return Store(store), True
    raise DesignError("store", f"expected a Store or a path, got {type(store).__name__}", "Store, path or None")


def evaluate(
    designs: Sequence[Design],
    scenario: Scenario | None = None,
    *,
    config: EvaluateConfig | None = None,
    store: Store | str | Path | None = None,
    simulate_fn: SimulateFn | None = None,
    cache: ShapeModelCache | None = None,
    backend=None,
    stop: Callable[[], bool] | None = None,
    stop_before_start: bool = False,
    batch_times: list[float] | None = None,
) -> Results:
    """Evaluate B designs in one scenario; see the module doc.

    Args:
        designs: B designs (or their ``to_dict()``), duplicates allowed.
        scenario: the debris scenario (default: the reference scenario).
        config: an :class:`EvaluateConfig` (default: reference fidelity, full mission, local).
        store: a :class:`Store`, a path to one (created when missing), or
            None for an in-memory store that lives for this call.
        simulate_fn: the simulator, ``(shape_model, designs, scenario, sim_config) -> Outcomes``
            (default :func:`tnmjx.sim.simulate`; must be picklable for Dask).
        cache: shape models of this process (default: a cache for this call).
        backend: an open :class:`~tnmjx.evaluate.dask_backend.DaskBackend` to
            reuse; by default one is opened for the call when ``config`` asks
            for more workers or a scheduler.
        stop: optional callable asked after every committed batch (a
            wall-clock budget); when it returns True the call raises
            :class:`~tnmjx.errors.BudgetExhausted` with every finished batch
            already in the store.
        batch_times: wall times (s) of batches committed before this call (this
            call appends its own), for a ``stop`` that can tell whether a batch
            started now would end past its budget: one with a method
            ``would_overrun(seconds) -> bool`` (as the studies' budget) is asked
            it with the median of these times before each further batch (and,
            with ``stop_before_start``, before the first), and a batch it says
            would overrun is not started, so a run ends within its budget
            rather than up to one batch past it.  Until a batch has been timed
            only ``stop()`` is asked.
        stop_before_start: ask ``stop`` before the first batch as well, so
            that a budget already spent starts nothing (the call raises
            before simulating).  By default the first batches are started
            whatever ``stop`` says, so that every call makes progress;
            :class:`CaptureEvaluator` asks first from its second simulating
            call on, so a run past its budget starts no new batches.

    Returns:
        :class:`Results` in the order of ``designs``.

    Raises:
        DesignError: naming the offending design index and field, before
            anything is simulated or written.
        BudgetExhausted: ``stop`` said so before the last batch was done.
    """
    config = EvaluateConfig() if config is None else config
    if not isinstance(config, EvaluateConfig):
        raise DesignError("config", f"expected an EvaluateConfig, got {type(config).__name__}")
    # the coordinator fixes the engine, so every worker runs the engine the keys name
    config = dataclasses.replace(config, sim=keys_mod.resolve(config.sim))
    scenario = reference_scenario() if scenario is None else scenario
    if not isinstance(scenario, Scenario):
        raise DesignError("scenario", f"expected a Scenario, got {type(scenario).__name__}")
    designs = _check_designs(designs)
    cache = ShapeModelCache() if cache is None else cache
    st, owned = open_store(store)
    try:
        return _evaluate(designs, scenario, config, st, simulate_fn, cache, backend, stop, stop_before_start,
                         [] if batch_times is None else batch_times)
    finally:
        if owned:
            st.close()


def _evaluate(designs, scenario, config, st: Store, simulate_fn, cache, backend, stop,
              stop_before_start: bool, batch_times: list[float]) -> Results:
    settings = keys_mod.settings_json(config.sim)
    settings_key = keys_mod.digest(settings)
    scen_text = keys_mod.scenario_json(scenario)
    texts = [keys_mod.design_json(d) for d in designs]
    keys = [keys_mod.evaluation_key(t, scen_text, settings_key) for t in texts]
    found = st.get(dict.fromkeys(keys))
    cached = np.array([k in found for k in keys], dtype=bool)
    first: dict[str, int] = {}
    for i, k in enumerate(keys):
        if k not in found and k not in first:
            first[k] = i
    todo = list(first.values())  # input positions of the distinct designs still to simulate
    if todo:
        why = _stop_reason(stop, batch_times) if stop_before_start else None
        if why is not None:
            raise BudgetExhausted(f"budget spent before this call started: 0 of {len(todo)} missions simulated"
                                  + why)
        _simulate(todo, designs, texts, keys, scen_text, scenario, config, st, settings, settings_key,
                  simulate_fn, cache, backend, n_cached=int(cached.sum()), stop=stop, batch_times=batch_times)
        found.update(st.get(first))
    return _results(keys, found, cached, len(todo), config.objective)


def _stop_reason(stop, batch_times: list[float]) -> str | None:
    """Why ``stop`` says to start no further batch, asked once: ``""`` where ``stop()`` says stop, a
    clause naming the batch time where a batch started now (the median of ``batch_times``) would end past
    its budget (a ``stop`` with ``would_overrun``; see :func:`evaluate`), and None where neither holds."""
    if stop is None:
        return None
    if stop():
        return ""
    would_overrun = getattr(stop, "would_overrun", None)
    if batch_times and callable(would_overrun):
        median = float(np.median(batch_times))
        if would_overrun(median):
            return f" (a batch takes about {median:.0f} s, more than the budget has left)"
    return None


def _simulate(todo, designs, texts, keys, scen_text, scenario, config, st, settings, settings_key, simulate_fn,
              cache, backend, n_cached, stop, batch_times: list[float]):
    from tqdm.auto import tqdm

    todo_designs = [designs[i] for i in todo]
    batches = plan_batches(todo_designs, scenario, config, cache)
    jobs = [BatchJob(b, batch.shape, batch.n_sub, tuple(todo_designs[j] for j in batch.items), scenario,
                     config.sim, simulate_fn) for b, batch in enumerate(batches)]
    bar = tqdm(total=len(todo), unit="mission", desc="evaluate", disable=not config.progress, dynamic_ncols=True)
    t0 = time.perf_counter()
    done = 0
    why = ""  # what the stop said when it ended the call early (_stop_reason)

    def commit(res: BatchResult) -> None:
        nonlocal done
        batch = batches[res.batch_id]
        rows = []
        share = res.wall_time / max(1, len(batch.items))
        for j, rec in zip(batch.items, res.records, strict=True):
            i = todo[j]
            rows.append({"key": keys[i], **input_columns(designs[i], texts[i], scen_text), **rec, "wall_time": share})
        st.put_batch(rows, settings_key=settings_key, settings=settings, shape=batch.shape.name,
                     n_sub=batch.n_sub, wall_time=res.wall_time, worker=res.worker)
        batch_times.append(float(res.wall_time))
        done += len(rows)
        bar.update(len(rows))
        bar.set_postfix({"missions/s": f"{done / max(time.perf_counter() - t0, 1e-9):.2f}", "cached": n_cached})
        check_stop()  # a stop (SIGTERM, Ctrl-C) whose raise was lost while waiting for this batch (tnmjx.command)

    def spent() -> bool:
        nonlocal why
        reason = _stop_reason(stop, batch_times)
        if reason is not None:
            why = reason
        return reason is not None

    try:
        if config.distributed or backend is not None:
            from tnmjx.evaluate.dask_backend import DaskBackend

            # the backend waits for the batches in flight when the budget is spent, and starts no more
            if backend is None:
                with DaskBackend(config) as be:
                    be.run(jobs, commit, stop=spent)
            else:
                backend.run(jobs, commit, stop=spent)
        else:
            for k, job in enumerate(jobs):
                commit(run_batch(job, cache))
                if k + 1 < len(jobs) and spent():
                    break
    finally:
        bar.close()
    if done < len(todo):
        raise BudgetExhausted(f"budget spent after {done} of {len(todo)} missions of this call; "
                              "the finished ones are stored" + why)


# ---------------------------------------------------------------------------
# the optimizers' Evaluator protocol
# ---------------------------------------------------------------------------
class CaptureEvaluator:
    """The optimizer layer's ``Evaluator`` (tnmjx.optimize.encodings): designs -> (f, v).

    Holds one store (in memory unless given), one shape-model cache and,
    when the config asks for workers, one Dask backend for all calls; close
    it (or use it as a context manager) to release them.

    Args:
        scenario: the debris scenario (default: the reference scenario).
        config: an :class:`EvaluateConfig`.
        store: a :class:`Store` or a path (default: in memory).
        simulate_fn: see :func:`evaluate`.
        stop: see :func:`evaluate` (a wall-clock budget).  The first call
            that has missions to simulate starts its first batches whatever
            ``stop`` says (so every run makes progress); once one has, a call
            made after ``stop`` says stop starts none and raises
            :class:`~tnmjx.errors.BudgetExhausted` (lookups of stored
            designs still answer).  A ``stop`` with ``would_overrun`` is
            asked with the median time of the batches of all its calls so
            far (``batch_times``), so a batch that would end past the budget
            is not started.
    """

    def __init__(self, scenario: Scenario | None = None, config: EvaluateConfig | None = None,
                 store: Store | str | Path | None = None, simulate_fn: SimulateFn | None = None,
                 stop: Callable[[], bool] | None = None):
        self.scenario = reference_scenario() if scenario is None else scenario
        self.config = EvaluateConfig() if config is None else config
        self.store, self._owned = open_store(store)
        self.simulate_fn = simulate_fn
        self.stop = stop
        self.cache = ShapeModelCache()
        self._backend = None
        self._simulated = False  # some call of this evaluator has started batches
        self.batch_times: list[float] = []  # wall times of the batches its calls committed, s
        self.last: Results | None = None

    def __call__(self, designs: Sequence[Design]) -> tuple[np.ndarray, np.ndarray]:
        """(f, v): (B,) objective f_MU and (B,) total constraint violation."""
        if self.config.distributed and self._backend is None:
            from tnmjx.evaluate.dask_backend import DaskBackend

            self._backend = DaskBackend(self.config).__enter__()
        try:
            self.last = evaluate(list(designs), self.scenario, config=self.config, store=self.store,
                                 simulate_fn=self.simulate_fn, cache=self.cache, backend=self._backend,
                                 stop=self.stop, stop_before_start=self._simulated,
                                 batch_times=self.batch_times)
        except BudgetExhausted:
            self._simulated = True  # raised after a committed batch, or before any once this was set
            raise
        self._simulated = self._simulated or self.last.simulated > 0
        return self.last.objective.copy(), self.last.violation.copy()

    def close(self) -> None:
        if self._backend is not None:
            self._backend.__exit__(None, None, None)
            self._backend = None
        if self._owned:
            self.store.close()

    def __enter__(self) -> CaptureEvaluator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
