"""The convenience driver: run MDPSO on a problem to a stopping rule, with checkpoints.

:func:`minimize` loops ``ask -> problem.evaluate -> tell`` and, when given a
checkpoint path, writes the full state after every iteration; :func:`resume`
continues from such a file and reproduces the uninterrupted run exactly (the
optimizer's generator state is in the checkpoint, and the problem's
per-iteration generator is derived from (seed, iteration)).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np

from tnmjx.errors import DesignError
from tnmjx.optimize.checkpoint import load_checkpoint, save_checkpoint
from tnmjx.optimize.mdpso import MDPSO, IterationRecord, MDPSOParams, MDPSOState
from tnmjx.optimize.problems import Evaluation, Problem


@dataclasses.dataclass(frozen=True)
class Result:
    """The outcome of a run.

    Attributes:
        x: (N_v,) best position found; f, v: its objective and violation; label: its carried label.
        feasible: v == 0.
        n_iter: iterations done; n_evals: evaluations done.
        stop_reason: ``"max_iter"``, ``"stall_feasible"``, ``"stall_infeasible"``, or ``"budget"``
            when a ``stop`` callable ended the run early (continue it with :func:`resume`).
        history: one record per iteration.
        state: the final optimizer state.
        params: the hyper-parameters used.
    """

    x: np.ndarray
    f: float
    v: float
    label: int
    feasible: bool
    n_iter: int
    n_evals: int
    stop_reason: str
    history: tuple[IterationRecord, ...]
    state: MDPSOState
    params: MDPSOParams


def evaluation_rng(seed: int, iteration: int) -> np.random.Generator:
    """The generator a problem gets at a 1-based iteration: a pure function of (seed, iteration)."""
    return np.random.default_rng([int(seed), 2, int(iteration)])


def default_params(problem: Problem) -> MDPSOParams:
    """SPEC defaults for the problem (the constrained set when ``problem.constrained``)."""
    return MDPSOParams.constrained() if problem.constrained else MDPSOParams.unconstrained()


def minimize(
    problem: Problem,
    params: MDPSOParams | None = None,
    seed: int = 0,
    max_iter: int | None = None,
    checkpoint: str | Path | None = None,
    progress: bool = True,
    stop: Callable[[], bool] | None = None,
) -> Result:
    """Minimise ``problem`` with MDPSO from a seeded initial population.

    Args:
        problem: see :class:`~tnmjx.optimize.problems.Problem`.
        params: hyper-parameters (default: :func:`default_params`).
        seed: integer seed; the same seed gives the same result.
        max_iter: overrides ``params.max_iter``.
        checkpoint: file written atomically after every iteration (see :mod:`tnmjx.optimize.checkpoint`).
        progress: show a tqdm progress bar.
        stop: optional callable asked before every iteration (a wall-clock
            budget); when it returns True the run ends with ``stop_reason``
            ``"budget"`` and can be continued by :func:`resume`.
    """
    params = default_params(problem) if params is None else params
    if max_iter is not None:
        params = params.replace(max_iter=max_iter)
    opt = MDPSO(problem.space, problem.constrained)
    x0, labels0 = problem.initial(params.pop_size, seed, params.sampler)
    state = opt.init(seed, params, x0=x0, labels=labels0)
    return _run(opt, problem, state, params, checkpoint, progress, stop)


def resume(
    path: str | Path,
    problem: Problem,
    *,
    max_iter: int | None = None,
    checkpoint: str | Path | None = None,
    progress: bool = True,
    stop: Callable[[], bool] | None = None,
) -> Result:
    """Continue a run from its checkpoint.

    Args:
        path: a file written by :func:`minimize` (or :func:`~tnmjx.optimize.checkpoint.save_checkpoint`).
        problem: the same problem (its space and name must match the checkpoint's).
        max_iter: optionally a new iteration budget.
        checkpoint: where to keep writing checkpoints (default: ``path``).
        progress: show a tqdm progress bar.
        stop: see :func:`minimize`.

    Raises:
        DesignError: the checkpoint belongs to a different problem or space.
    """
    ckpt = load_checkpoint(path)
    if ckpt.space != problem.space.fingerprint():
        raise DesignError("checkpoint", "its search space differs from the problem's")
    if ckpt.problem != problem.name:
        raise DesignError("checkpoint", f"written for problem {ckpt.problem!r}, not {problem.name!r}")
    params = ckpt.params if max_iter is None else ckpt.params.replace(max_iter=max_iter)
    opt = MDPSO(problem.space, problem.constrained)
    return _run(opt, problem, ckpt.state, params, path if checkpoint is None else checkpoint, progress, stop)


def _run(opt: MDPSO, problem: Problem, state: MDPSOState, params: MDPSOParams, checkpoint, progress: bool,
         stop=None) -> Result:
    bar = None
    budget_spent = False
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=params.max_iter, initial=state.iteration, desc=f"MDPSO {problem.name}", unit="it")
    try:
        while opt.stop_reason(state, params) is None:
            if stop is not None and stop():
                budget_spent = True
                break
            x, state = opt.ask(state, params)
            it = state.iteration + 1
            ev = problem.evaluate(x, np.array(state.labels), evaluation_rng(state.seed, it), it)
            if not isinstance(ev, Evaluation):
                raise DesignError("evaluate", f"returned {type(ev).__name__}, not an Evaluation")
            state = opt.tell(state, x, ev.f, ev.v, params, labels=ev.labels)
            if checkpoint is not None:
                save_checkpoint(checkpoint, state, params, problem.space, problem=problem.name)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(best=f"{state.gbest_f:.6g}", v=f"{state.gbest_v:.3g}")
    finally:
        if bar is not None:
            bar.close()
    return Result(
        x=np.array(state.gbest_x), f=state.gbest_f, v=state.gbest_v, label=state.gbest_label,
        feasible=state.gbest_v == 0.0, n_iter=state.iteration, n_evals=state.n_evals,
        stop_reason="budget" if budget_spent else (opt.stop_reason(state, params) or ""),
        history=state.history, state=state, params=params,
    )
