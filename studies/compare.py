"""Optimizer comparison: GNN-aided MDPSO against integer-coded MDPSO (SPEC section 9).

Both runs start from the same seeded initial population (the 17 continuous
columns and the sampled combination of each particle are the same).  The
integer-coded run carries the combination as an 18th variable x_int in
1..180 under MDPSO's discrete update; the GNN-aided run has the recommender
trained by the training study pick each particle's combination from a
subgraph around its cached one.  The two runs advance in turn, one iteration
each, so a comparison cut short by the wall-clock budget (the paper scale
takes days on one machine) reports both at the same stage.  Both stop by
SPEC's rules (15 iterations without an improvement beyond 1e-5) or at the
scale's iteration budget, checkpointing after every iteration, so a run cut
by the wall-clock budget resumes where it stopped.

Reports best objective against iterations and against function evaluations,
the iteration of convergence (SPEC: the first iteration whose best objective
lies within the lowest 0.5 % of the range of the run's best-objective
history **[choice]**: the range is taken over the best-so-far history, the
only objective record the optimizer keeps), the evaluations needed to come
within 1e-4 kg of the run's final optimum, and for the GNN run a second
evaluation total that adds the data set's missions, as the study does.

Time is measured as simulation time (:class:`Cost`): per iteration, the
store's simulation time of the missions the run asked for the first time, so
it does not depend on where wall-clock budgets cut the runs (the wall time the
checkpoints count leaves out a cut iteration's first part).  It is kept beside
each checkpoint; a run without it is replayed against the store (nothing is
simulated), and one whose store lacks a mission of an early iteration is
counted from its next iteration on.  Best objective against simulation time is
the third plot, with the data set's simulation time added for the GNN run.
The report splits each run's time a mission into physics steps a mission
(each design steps at its own stability bound, which its threads' stiffness
and its bodies' masses set) and time a step (:func:`physics_steps`), so a
difference in cost between the runs is traced to the designs they visit.
Until the runs finish, the report says what they still have before them
(:func:`_pace`): at most the iterations to the cap, and at the least the
iterations each run's stall count leaves it if its best never improves
again, both at the simulation time of each run's latest iterations on the
workers the store's latest run kept busy.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from studies.common import (
    Budget,
    Report,
    Workspace,
    design_row,
    finish,
    fmt,
    main_for,
    pyplot,
    read_json,
    require_complete,
    save_figure,
    scale_note,
    store_throughput,
    write_json,
    write_unreported,
)
from tnmjx.errors import BudgetExhausted, TnmjxError
from tnmjx.fileio import savez_atomic

NAME = "compare"
RUNS = ("integer", "gnn")
LABELS = {"integer": "integer-coded MDPSO", "gnn": "GNN-aided MDPSO"}

#: SPEC section 9: evaluations to come within this of the final optimum, kg.
CLOSE_KG = 1e-4
#: SPEC section 9: convergence = best objective within this share of the history's range above its minimum.
CONVERGED_SHARE = 0.005
#: How far from the median of a run's last three iterations' cost (a share of it) the latest's may be before
#: the report's estimates of what is left are given at the latest's cost too (:func:`_pace`).
DRIFT = 0.25


#: How the reports name each of MDPSO's stop reasons (``MDPSOResult.stop_reason``).
STOPPED_BY = {"stall_feasible": "stall rule, feasible best", "stall_infeasible": "stall rule, infeasible best",
              "max_iter": "iteration cap", "budget": "paused by the wall-clock budget"}


def stopped_by(reason: str | None) -> str:
    """The reports' name of a run's stop reason; an unknown one as it is."""
    return STOPPED_BY.get(reason, str(reason))


def finished(record: dict) -> bool:
    """Whether a run's record is of a run SPEC's stopping rules have ended (not one the budget paused);
    ``record``: a comparison run's record (``done``) or the design table's copy of it (``stop_reason``)."""
    return bool(record.get("done", record.get("stop_reason") not in (None, "budget")))


def iterations_at(runs: dict) -> str:
    """Where the runs stand, e.g. "integer-coded MDPSO at iteration 3, GNN-aided MDPSO at iteration 3", or
    "integer-coded MDPSO finished at iteration 5 (stall rule, feasible best), ..." for a run that has
    ended; ``runs``: per-run records with ``n_iter`` (a run without one is left out)."""
    return ", ".join(f"{LABELS[n]} finished at iteration {runs[n].get('n_iter')} "
                     f"({stopped_by(runs[n].get('stop_reason'))})" if finished(runs[n]) else
                     f"{LABELS[n]} at iteration {runs[n].get('n_iter')}" for n in RUNS if n in runs)


def convergence_compared(runs: dict, n_dataset: int, before_sqp: bool = False) -> str:
    """What the two runs' convergence says of the study's claim that the GNN-aided run needs fewer
    evaluations: each run's count to come within 1e-4 kg of its own optimum (SPEC section 9) and, since a
    run that settles on a worse optimum gets there sooner, each one's count to come within 1e-4 kg of the
    better of the two optima (feasibility first); the GNN-aided counts also with the data set's missions.
    ``runs``: both runs' records. ``before_sqp``: say that the optima are the MDPSO runs' own, for a
    report (the design table's) whose columns are the optima after SQP."""
    i, g = runs["integer"], runs["gnn"]
    ci, cg = i.get("convergence") or {}, g.get("convergence") or {}
    own_i, own_g = ci.get("evals_to_within_1e-4"), cg.get("evals_to_within_1e-4")
    if own_i is None or own_g is None:
        return "Convergence cannot be compared yet: a run has no finished iteration."
    lead = "Convergence of the MDPSO runs (their optima before SQP)" if before_sqp else "Convergence"
    text = (f"{lead}: integer-coded MDPSO converged at iteration {ci.get('iteration_converged')} and came within "
            f"1e-4 kg of its optimum after {own_i} evaluations; GNN-aided MDPSO at iteration "
            f"{cg.get('iteration_converged')} after {own_g} ({own_g + n_dataset} with the data set's {n_dataset}). ")
    if not (i.get("feasible") or g.get("feasible")):
        return text + "Neither run found a feasible design, so their evaluations to a common optimum are not compared."
    rank = lambda r: (not r.get("feasible"), r["f"])  # noqa: E731
    if rank(i) == rank(g):
        text += f"Both found the same objective, {fmt(g['f'])}. "
    else:
        (bn, b), (_, w) = sorted((("GNN-aided", g), ("integer-coded", i)), key=lambda t: rank(t[1]))
        worse = fmt(w["f"]) + ("" if w.get("feasible") else ", infeasible")
        text += f"{bn} MDPSO found the better optimum ({fmt(b['f'])} against {worse}). "
    target = min(r["f"] for r in (i, g) if r.get("feasible")) + CLOSE_KG
    ri, rg = (next((e["n_evals"] for e in r["history"] if e["best_v"] == 0 and e["best_f"] <= target), None)
              for r in (i, g))
    text += ("To come within 1e-4 kg of the better optimum, integer-coded MDPSO "
             + ("never did" if ri is None else f"needed {ri} evaluations") + " and GNN-aided MDPSO "
             + ("never did" if rg is None else f"{rg} ({rg + n_dataset} with the data set)") + ". ")
    if rg is not None and (ri is None or rg < ri):
        verdict = "So the GNN-aided run needed fewer evaluations, as the study reports"
        if ri is not None and rg + n_dataset > ri:
            verdict += ", though not once the data set's missions are counted"
    elif rg is None:
        verdict = "So the GNN-aided run did not reach the better optimum; the study reports it converging sooner"
    elif rg == ri:
        verdict = "So both needed as many evaluations: the study's advantage does not show here"
    else:
        verdict = "So the GNN-aided run needed more evaluations, not fewer as the study reports"
    return text + verdict + "."


def checkpoint_path(ws: Workspace, run: str) -> Path:
    return ws.state_dir / f"mdpso_{run}.npz"


def convergence(history: list[dict]) -> dict:
    """Iteration of convergence and evaluations to come within 1e-4 of the final optimum (SPEC section 9).

    ``history``: the run's per-iteration records (dicts with iteration, best_f, n_evals).
    """
    f = np.array([h["best_f"] for h in history], dtype=float)
    n_evals = np.array([h["n_evals"] for h in history], dtype=int)
    it = np.array([h["iteration"] for h in history], dtype=int)
    final = f[-1]
    span = float(np.nanmax(f) - np.nanmin(f))
    conv = int(it[np.argmax(f <= np.nanmin(f) + CONVERGED_SHARE * span)])
    close = f <= final + CLOSE_KG
    k = int(np.argmax(close))
    return {"iteration_converged": conv, "evals_to_within_1e-4": int(n_evals[k]), "iteration_within_1e-4": int(it[k])}


def _problem(ws: Workspace, run: str, evaluator):
    from studies.training import model_path
    from tnmjx.optimize import tethernet_integer_encoding, tethernet_recommender_encoding
    from tnmjx.recommend import load_model, tethernet_recommender

    if run == "integer":
        return tethernet_integer_encoding(evaluator)
    sc = ws.scale
    model = load_model(model_path(ws), n_features=7, n_context=17)
    rec = tethernet_recommender(model, n_sn=sc.n_sn, n_near=min(14, sc.n_sn // 2), k_near=17)
    return tethernet_recommender_encoding(evaluator, rec)


def _inputs(ws: Workspace, run: str, beta: float) -> dict:
    """What a run's checkpoint depends on besides the scale: beta and, for the GNN run, the model file."""
    import hashlib

    from studies.training import model_path

    out = {"beta": float(beta)}
    if run == "gnn":
        out["model_sha256"] = hashlib.sha256(model_path(ws).read_bytes()).hexdigest()
    return out


def _fresh_checkpoint(ws: Workspace, run: str, beta: float) -> None:
    """Set aside a checkpoint written with other inputs (a survey or training run again), so the run restarts."""
    ckpt = checkpoint_path(ws, run)
    meta = ckpt.with_suffix(".inputs.json")
    want = _inputs(ws, run, beta)
    if ckpt.is_file() and (not meta.is_file() or read_json(meta) != want):
        stale = ckpt.with_suffix(".stale.npz")
        ckpt.replace(stale)
        print(f"compare: {LABELS[run]}: the checkpoint was written with other inputs (beta or recommender); "
              f"set aside as {stale.name}, starting afresh", file=sys.stderr)
    write_json(meta, want)


def _optimize(ws: Workspace, run: str, problem, budget: Budget, ckpt: Path | None = None, progress: bool | None = None):
    """One turn of ``run``: resume it from its checkpoint (``ckpt``, default :func:`checkpoint_path`), or
    start it, until ``budget`` says stop."""
    from tnmjx.optimize import MDPSOParams, minimize, resume

    sc = ws.scale
    ckpt = checkpoint_path(ws, run) if ckpt is None else ckpt
    progress = ws.progress if progress is None else progress
    if ckpt.is_file():
        return resume(ckpt, problem, max_iter=sc.max_iter, progress=progress, stop=budget)
    params = MDPSOParams.constrained(pop_size=sc.pop, max_iter=sc.max_iter)
    return minimize(problem, params, seed=sc.seed, checkpoint=ckpt, progress=progress, stop=budget)


def _one_iteration(budget: Budget):
    """A stop rule for one turn of a run: after one iteration, or when ``budget`` is spent."""
    asked = 0

    def stop() -> bool:
        nonlocal asked
        asked += 1
        return asked > 1 or budget()

    return stop


# ---------------------------------------------------------------------------
# simulation time per iteration
# ---------------------------------------------------------------------------
class NotStored(TnmjxError):
    """A replay asked for a mission the evaluation store lacks."""


class Asked:
    """The evaluator a run's problem calls: passes every call on to ``evaluator`` and notes each mission
    asked for with its stored simulation time (its share of its batch's, simulated now or earlier).

    ``stored_only``: refuse (:class:`NotStored`) a call with a mission the store lacks, before anything is
    simulated (a replay).
    """

    def __init__(self, evaluator, stored_only: bool = False):
        self.evaluator = evaluator
        self.stored_only = stored_only
        self.missions: dict[str, float] = {}

    def __call__(self, designs):
        if self.stored_only:
            from tnmjx.evaluate.keys import key_of

            ev = self.evaluator
            keys = {key_of(d, ev.scenario, ev.config.sim) for d in designs}
            missing = len(keys - set(ev.store.get(keys)))
            if missing:
                raise NotStored(f"{missing} of the {len(keys)} missions asked for are not in the store")
        out = self.evaluator(designs)
        r = self.evaluator.last
        self.missions.update(zip(r.keys, r.wall_time.tolist(), strict=True))
        return out


@dataclasses.dataclass
class Cost:
    """What each iteration of a run cost in simulation, the same however the budget cut the run.

    Per iteration: the missions the run asked for that it had not asked for before (a design it visits
    again is a store lookup) and their simulation time as stored, each mission's share of its batch's
    time in seconds of one worker.  The shared initial population counts in both runs (what each would
    cost alone).  Kept beside the run's checkpoint (:func:`cost_path`); ``best_f`` ties it to the
    checkpoint's history.  ``start``: the iterations before the count began (0, unless they could not be
    replayed: see :func:`_cost`); a design first asked for in one of them counts when it is asked again.
    """

    start: int = 0
    seen: set[int] = dataclasses.field(default_factory=set)  # the first 64 bits of every key asked for
    best_f: list[float] = dataclasses.field(default_factory=list)
    missions: list[int] = dataclasses.field(default_factory=list)
    sim_s: list[float] = dataclasses.field(default_factory=list)

    @property
    def n_iter(self) -> int:
        """The iterations this describes: ``start`` uncounted, then one per entry."""
        return self.start + len(self.best_f)

    def add(self, asked: dict[str, float], best_f: float) -> None:
        """One more iteration: ``asked``, its missions (key -> stored simulation time)."""
        new = {}
        for key, s in asked.items():
            h = key_hash(key)
            if h not in self.seen:
                new[h] = s
        self.seen.update(new)
        self.best_f.append(float(best_f))
        self.missions.append(len(new))
        self.sim_s.append(float(sum(new.values())))

    def fits(self, best_f: list[float]) -> bool:
        """Whether this is the cost of exactly the iterations whose best objectives are ``best_f``."""
        return len(best_f) == self.n_iter and self.best_f == [float(f) for f in best_f[self.start:]]

    def save(self, path: Path) -> None:
        savez_atomic(path, start=self.start, seen=np.array(sorted(self.seen), dtype=np.uint64),
                 best_f=np.array(self.best_f, float), missions=np.array(self.missions, np.int64),
                 sim_s=np.array(self.sim_s, float))

    @classmethod
    def load(cls, path: Path) -> Cost | None:
        if not path.is_file():
            return None
        try:
            with np.load(path) as d:
                return cls(int(d["start"]), {int(h) for h in d["seen"]}, d["best_f"].tolist(),
                           d["missions"].tolist(), d["sim_s"].tolist())
        except (OSError, KeyError, ValueError) as exc:
            print(f"compare: {path.name} unreadable ({exc}); counted again", file=sys.stderr)
            return None


def key_hash(key: str) -> int:
    """The first 64 bits of a mission key, as :attr:`Cost.seen` keeps them."""
    return int(key[:16], 16)


def cost_path(ws: Workspace, run: str) -> Path:
    return ws.state_dir / f"cost_{run}.npz"


def _cost(ws: Workspace, run: str, evaluator) -> Cost:
    """The simulation cost of ``run``'s iterations so far: kept beside its checkpoint or, where that is
    missing or behind (a run from before it was kept, a stop between checkpoint and cost), counted by
    :func:`_replay`; where the replay cannot reproduce the run (its store lost missions), counted from
    the next iteration on."""
    from tnmjx.optimize import load_checkpoint

    ckpt = checkpoint_path(ws, run)
    if not ckpt.is_file():
        return Cost()
    history = load_checkpoint(ckpt).state.history
    kept = Cost.load(cost_path(ws, run))
    if kept is not None and kept.fits([h.best_f for h in history]):
        return kept
    cost = _replay(ws, run, evaluator, history)
    if cost is None:
        print(f"compare: {LABELS[run]}: its simulation time is counted from iteration {len(history) + 1} on",
              file=sys.stderr)
        cost = Cost(start=len(history))
    cost.save(cost_path(ws, run))
    return cost


def _replay(ws: Workspace, run: str, evaluator, history) -> Cost | None:
    """Count the cost of ``run``'s iterations ``history`` by running them again from the seed, one at a time,
    against the store: nothing is simulated (each run depends only on its own evaluations, all stored), and
    each iteration's record must equal the checkpoint's, else ``None``."""
    import tempfile

    from tnmjx.evaluate import CaptureEvaluator

    print(f"compare: {LABELS[run]}: counting the simulation time of its {len(history)} iterations "
          "(a replay against the store, once)", file=sys.stderr)
    # in this process (a cluster's workers would have nothing to do), on the same store
    local = dataclasses.replace(evaluator.config, workers=1, scheduler=None, progress=False)
    asked = Asked(CaptureEvaluator(evaluator.scenario, local, store=evaluator.store), stored_only=True)
    problem = _problem(ws, run, asked)
    cost = Cost()
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = Path(tmp) / "replay.npz"
        for want in history:
            asked.missions.clear()
            try:
                result = _optimize(ws, run, problem, _one_iteration(Budget()), ckpt=ckpt, progress=False)
            except NotStored as exc:
                print(f"compare: {LABELS[run]}: its iteration {want.iteration} cannot be replayed ({exc})",
                      file=sys.stderr)
                return None
            if result.n_iter != want.iteration or result.history[-1].key() != want.key():
                print(f"compare: {LABELS[run]}: the replay of its iteration {want.iteration} differs from the "
                      "checkpoint's", file=sys.stderr)
                return None
            cost.add(asked.missions, want.best_f)
    return cost


def _with_cost(rec: dict, cost: Cost) -> dict:
    """``rec`` with the cumulative simulation time (``sim_s``, worker-seconds) of each history entry that
    ``cost`` counted, and the run's ``sim_s``, ``missions_simulated`` and ``sim_from_iteration``, where
    ``cost`` describes its iterations; else without."""
    history = [{k: v for k, v in e.items() if k != "sim_s"} for e in rec["history"]]
    out = {k: v for k, v in rec.items() if k not in ("sim_s", "missions_simulated", "sim_from_iteration")}
    if cost.fits([e["best_f"] for e in history]):
        out["sim_from_iteration"] = cost.start + 1
        if cost.best_f:
            for e, s in zip(history[cost.start:], np.cumsum(cost.sim_s).tolist(), strict=True):
                e["sim_s"] = s
            out.update(sim_s=float(sum(cost.sim_s)), missions_simulated=int(sum(cost.missions)))
    return {**out, "history": history}


def _initial_stored(ws: Workspace, problem, evaluator) -> dict:
    """How much of a run's initial population (iteration 1, the same for both runs) is in the store: read
    from the store only, for the progress of a run that has not finished its first iteration."""
    from tnmjx.evaluate.keys import key_of, resolve
    from tnmjx.optimize import MDPSOParams
    from tnmjx.optimize.encodings import designs_of

    sc = ws.scale
    x0, combos = problem.initial(sc.pop, sc.seed, MDPSOParams.constrained(pop_size=sc.pop).sampler)
    sim = resolve(evaluator.config.sim)
    keys = {key_of(d, evaluator.scenario, sim) for d in designs_of(x0[:, :17], combos)}
    return {"stored": len(evaluator.store.get(keys)), "missions": len(keys)}


def _at_checkpoint(ws: Workspace, run: str, problem, evaluator, before: dict | None) -> dict | None:
    """The record of ``run`` at its checkpoint, evaluating nothing new: what the results say of a run until
    its turn moves it on (a comparison the budget stops inside the next iteration, or before a turn, still
    reports both runs): the record ``before`` (the last ``results.json``) when it describes the same
    iteration, else :func:`_record`'s (a store lookup; ``None`` when the best design is not stored and the
    spent budget refuses to simulate it)."""
    from tnmjx.optimize import resume

    result = resume(checkpoint_path(ws, run), problem, max_iter=ws.scale.max_iter, progress=False,
                    stop=lambda: True)
    if result.n_iter == 0:
        return None
    if before and before.get("n_iter") == result.n_iter and before.get("f") == float(result.f):
        return {**before, "collapsed": _collapsed(result, problem.space), "stall": _stall(result.state, result.params)}
    try:
        return _record(result, evaluator, problem.space)
    except BudgetExhausted:
        return None


def _collapsed(result, space) -> list[dict]:
    """The continuous coordinates the run's swarm has collapsed onto (:func:`tnmjx.optimize.collapsed`)."""
    from tnmjx.optimize import collapsed

    return [dataclasses.asdict(c) for c in collapsed(result.state, space)]


def _stall(state, params) -> dict:
    """Where a run (its MDPSO ``state`` and ``params``) stands against SPEC's stall rule: the iterations in
    a row without an improvement beyond ``tol`` (``count``) and the number of them that ends it
    (``iters``; 0: the rule is off)."""
    return {"count": int(state.stall_count), "iters": int(params.stall_iters), "tol": float(params.stall_tol)}


def _record(result, evaluator, space) -> dict:
    """The results' record of a run: best design and outcome (a store lookup), history, convergence, the
    coordinates its swarm has collapsed onto and its stall count; ``space``: the run's search space."""
    from tnmjx.optimize.encodings import designs_of

    x = np.asarray(result.x, dtype=float)
    combo = int(result.label)  # the integer run's label is its rounded x_int
    best = designs_of(x[None, :17], np.array([combo]))[0]
    evaluator([best])  # in the store already: a lookup
    r = evaluator.last
    history = [{"iteration": h.iteration, "best_f": h.best_f, "best_v": h.best_v, "diversity": h.diversity,
                "n_evals": h.n_evals, "wall_s": h.wall_s} for h in result.history]
    return {
        "f": float(result.f), "v": float(result.v), "feasible": bool(result.feasible), "n_iter": int(result.n_iter),
        "n_evals": int(result.n_evals), "stop_reason": result.stop_reason, "history": history,
        "wall_s": history[-1]["wall_s"] if history else 0.0, "best_design": best.to_dict(),
        "best_row": design_row(best),
        "best_outcome": {"fuel": float(r.fuel[0]), "cqi": float(r.cqi[0]), "n_locked": int(r.n_locked[0]),
                         "success": bool(r.success[0]), "failure": str(r.failure[0])},
        "convergence": convergence(history) if history else {},
        "collapsed": _collapsed(result, space), "stall": _stall(result.state, result.params),
        "done": result.stop_reason != "budget",
    }


def run(ws: Workspace, budget: Budget | None = None) -> dict:
    budget = Budget() if budget is None else budget
    started = time.monotonic()
    require_complete(ws, "training")
    sc = ws.scale
    beta, beta_source = ws.beta()
    survey = read_json(Path(ws.results) / "survey" / sc.name / "results.json")
    n_dataset = survey["n_subgraphs"] * survey["n_nodes"]
    data = (n_dataset, float(sum(r["wall_time"] for r in survey["rows"])))  # its missions, their simulation time
    runs: dict[str, dict] = {}
    last = ws.study_dir(NAME) / "results.json"
    last = read_json(last) if last.is_file() else {}
    before = last.get("runs", {}) if last.get("beta") == beta else {}
    ev = ws.evaluator(budget, beta=beta)
    pending = list(RUNS)
    try:
        problems, asked, costs = {}, {}, {}
        for name in RUNS:
            _fresh_checkpoint(ws, name, beta)
            asked[name] = Asked(ev)
            problems[name] = _problem(ws, name, asked[name])
            costs[name] = _cost(ws, name, ev)
            if checkpoint_path(ws, name).is_file():  # where it stands, until its turn moves it on
                rec = _at_checkpoint(ws, name, problems[name], ev, before.get(name))
                if rec is not None:
                    runs[name] = _with_dataset(name, _with_cost(rec, costs[name]), data)
        # The runs advance in turn, one iteration each, so a comparison the budget cuts short
        # compares the two at (nearly) the same iteration instead of one finished run and one
        # not started.  Each run's iterations depend only on its own checkpoint, so the turns
        # change no result (test_compare_resumed_after_budget_equals_uninterrupted).
        # The turn goes to the run with fewer iterations (the integer-coded one on a tie), so a comparison
        # stopped inside the GNN-aided run's turn resumes that turn instead of giving the other run one more.
        while pending:
            name = min(pending, key=lambda n: (runs.get(n, {}).get("n_iter", 0), RUNS.index(n)))
            if budget():
                break
            asked[name].missions.clear()
            try:
                result = _optimize(ws, name, problems[name], _one_iteration(budget))
            except BudgetExhausted:
                break
            if result.n_iter == 0:  # the budget was spent before its first iteration
                break
            cost = costs[name]
            if result.n_iter == cost.n_iter + 1:
                cost.add(asked[name].missions, result.f)
                cost.save(cost_path(ws, name))
            runs[name] = _with_dataset(name, _with_cost(_record(result, ev, problems[name].space), cost), data)
            if runs[name]["done"]:
                pending.remove(name)
            # with the store's figures as they stand: results a stop leaves before the next turn describe it too
            write_unreported(ws, NAME, {**_result(ws, runs, beta, beta_source, data),
                                        **_stored(ev.store, costs, sc, runs)}, started)
        initial = {n: _initial_stored(ws, problems[n], ev) for n in RUNS
                   if n not in runs and not checkpoint_path(ws, n).is_file()}
        stored = _stored(ev.store, costs, sc, runs)
    finally:
        ev.close()
    res = _result(ws, runs, beta, beta_source, data, initial)
    return finish(ws, sys.modules[__name__], {**res, **stored}, started)


def _stored(store, costs: dict[str, Cost], sc, runs: dict | None = None) -> dict:
    """What the report says of the evaluation store: its throughput, the missions it holds, where the
    runs' ``costs`` are known the physics steps of each run's missions at scale ``sc``
    (:func:`physics_steps`), and where the ``runs``' records are given the roughness of the objective
    about each one's best combination (:func:`roughness`)."""
    from tnmjx.design import variables

    out = {"throughput": store_throughput(store.batches()), "store_missions": len(store)}
    combos = {n: r["best_row"]["combination"] for n, r in (runs or {}).items() if "best_row" in r}
    if not (costs or combos):
        return out
    names = ("key", "timestep", "wall_time") + (("combination", "success", "fuel")
                                                + tuple(v.name for v in variables.CONTINUOUS) if combos else ())
    rows = store.rows(names)  # read once, for each figure
    if costs:
        hashes = [key_hash(r["key"]) for r in rows]  # hashed once, for both
        out["steps"] = physics_steps(rows, hashes, costs, sc.sim_config().mission.timeline.t_end)
        out["pending"] = pending(hashes, costs)
    if combos:
        out["roughness"] = roughness(rows, combos)
    return out


#: Distance bins of :func:`roughness`: normalised distance (each continuous variable divided by its range);
#: the report's text reads those up to :data:`ROUGH_NEAR`, where a slope of 1e-2 kg a range moves the fuel by
#: 1e-4 kg at most, the figure all of them.
ROUGH_BINS = (0.0, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)
ROUGH_NEAR = 1e-2


def roughness(rows: list[dict], combos: dict[str, int]) -> dict:
    """Per run, how far apart in fuel two stored successful missions of its best combination (``combos``:
    run -> combination) are against how close their designs are: per distance bin (:data:`ROUGH_BINS`), the
    pairs and the median of their fuel differences, kg.  A difference that shrinks with the distance, in
    proportion, is the objective's slope; one that does not is roughness (a change of a design in its last
    digits changes the contact sequence, and the fuel with it).  ``rows``: the store's rows with their
    combination, success, fuel and continuous variables."""
    from scipy.spatial import cKDTree

    from tnmjx.design import variables

    names = [v.name for v in variables.CONTINUOUS]
    out = {}
    for run, combo in combos.items():
        mine = [r for r in rows if r["combination"] == combo and r["success"] and r["fuel"] is not None]
        bins = []
        if len(mine) > 1:
            x = variables.normalize(np.array([[r[n] for n in names] for r in mine], dtype=float))
            fuel = np.array([r["fuel"] for r in mine], dtype=float)
            pairs = cKDTree(x).query_pairs(ROUGH_BINS[-1], output_type="ndarray")
            d = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
            df = np.abs(fuel[pairs[:, 0]] - fuel[pairs[:, 1]])
            for a, b in zip(ROUGH_BINS[:-1], ROUGH_BINS[1:], strict=True):
                m = (d >= a) & (d < b)
                bins.append({"from": a, "to": b, "pairs": int(m.sum()),
                             "median": float(np.median(df[m])) if m.any() else None})
        out[run] = {"combination": int(combo), "missions": len(mine), "bins": bins}
    return out


def pending(hashes: list[str], costs: dict[str, Cost]) -> int:
    """The store's missions of an iteration no run has finished yet (``hashes``: the store's keys hashed by
    :func:`key_hash`, in the order stored): those stored after the last mission any run's :class:`Cost`
    counts (``costs``; a run stores its missions in the order it asks for them and counts an iteration once
    it is finished, so these are a part-finished iteration's)."""
    seen = set().union(*(c.seen for c in costs.values()))
    last = max((i for i, h in enumerate(hashes) if h in seen), default=None)
    return 0 if last is None else len(hashes) - 1 - last


def physics_steps(rows: list[dict], hashes: list[str], costs: dict[str, Cost], t_end: float) -> dict:
    """Per run, the physics steps of the missions its simulation time counts (``costs``: each run's
    :class:`Cost`), read from the store: each design steps at its own stability bound
    (:func:`tnmjx.sim.mission.stable_timestep`, set by the body with the most thread stiffness for its mass), so a
    mission's simulation time goes with its steps, ``t_end`` / step.  Per run: the missions found in the
    store (``missions``), their mean step (s), mean steps a mission and stored simulation time
    (worker-s); a run with none of its missions in the store is left out.  ``rows``: the store's rows with
    their ``timestep`` and ``wall_time``; ``hashes``: their keys hashed by :func:`key_hash`."""
    out = {}
    for name, cost in costs.items():
        mine = np.array([(r["timestep"], r["wall_time"]) for r, h in zip(rows, hashes, strict=True)
                         if h in cost.seen and r["timestep"] and r["wall_time"] is not None],
                        dtype=float).reshape(-1, 2)
        if not len(mine):
            continue
        steps = t_end / mine[:, 0]
        out[name] = {"missions": len(mine), "mean_timestep": float(mine[:, 0].mean()),
                     "mean_steps": float(steps.mean()), "sim_s": float(mine[:, 1].sum()),
                     "s_per_step": float(mine[:, 1].sum() / steps.sum())}
    return out


def refresh(ws: Workspace, res: dict) -> dict:
    """``res`` brought up to date for ``--report-only``.  The status line is written again from the runs'
    records where every run has one (a status line written before the stop reasons had their reports'
    names gains them; a run in its first iteration is described by what the run that stopped counted in
    the store, which stays as it was written).  An unfinished comparison's missions in the store and its
    throughput are read again: its runs' records are what the last finished iteration wrote, and a run
    stopped by a signal (or a crash, or one still going) may have stored missions since, which the store
    count and the rate then include.  A finished comparison's results are otherwise kept as they are (a
    later study's missions would show in its rate)."""
    from tnmjx.evaluate import Store

    records = res.get("runs", {})
    if all(n in records for n in RUNS):
        res = {**res, "progress": _progress(ws, records, {})}
    if res.get("complete") or not ws.store_path.is_file():
        return res
    costs = {n: c for n in RUNS if (c := Cost.load(cost_path(ws, n))) is not None}
    with Store(ws.store_path, readonly=True) as st:
        return {**res, **_stored(st, costs, ws.scale, records), "runs": _stall_at_checkpoints(ws, records)}


def _stall_at_checkpoints(ws: Workspace, runs: dict) -> dict:
    """``runs`` with each record's stall count (:func:`_stall`) read from its checkpoint, where that is
    of the record's iteration (a record written before the count was kept gains it)."""
    from tnmjx.optimize import load_checkpoint

    out = dict(runs)
    for name, rec in runs.items():
        path = checkpoint_path(ws, name)
        if not path.is_file():
            continue
        try:
            ck = load_checkpoint(path)
        except TnmjxError:  # unreadable: the record is kept as it is
            continue
        if ck.state.iteration == rec.get("n_iter"):
            out[name] = {**rec, "stall": _stall(ck.state, ck.params)}
    return out


def _with_dataset(run: str, rec: dict, data: tuple[int, float]) -> dict:
    """The GNN-aided run's record gains the second evaluation total, with the data set's missions, and
    (where its own is known) the second simulation time; ``data``: the data set's missions and their
    simulation time, worker-seconds."""
    if run != "gnn":
        return rec
    out = {**rec, "n_evals_with_dataset": rec["n_evals"] + data[0]}
    if rec.get("sim_from_iteration") == 1 and "sim_s" in rec:  # every iteration counted
        out["sim_s_with_dataset"] = rec["sim_s"] + data[1]
    return out


def _result(ws: Workspace, runs: dict, beta: float, beta_source: str, data: tuple[int, float],
            initial: dict | None = None) -> dict:
    """The comparison's results from its runs' records so far; ``initial``: per run that has not finished
    its first iteration, :func:`_initial_stored`."""
    sc = ws.scale
    done = [n for n in RUNS if finished(runs.get(n, {}))]
    return {"name": NAME, "scale": sc.name, "complete": len(done) == len(RUNS),
            "progress": _progress(ws, runs, initial or {}),
            "runs": runs, "beta": beta, "beta_source": beta_source, "n_dataset": data[0], "dataset_sim_s": data[1],
            "pop": sc.pop, "max_iter": sc.max_iter}


def _progress(ws: Workspace, runs: dict, initial: dict) -> str:
    """Where each run stands, for the status line and the results index; ``initial`` as for
    :func:`_result`."""
    parts = []
    for n in RUNS:
        if n in runs:
            parts.append(f"{LABELS[n]}: {runs[n]['n_iter']} iterations ({stopped_by(runs[n]['stop_reason'])})")
        elif checkpoint_path(ws, n).is_file():
            parts.append(f"{LABELS[n]}: stopped inside an iteration, resumes from its checkpoint")
        elif initial.get(n, {}).get("stored"):
            parts.append(f"{LABELS[n]}: in its first iteration ({initial[n]['stored']} of the initial population's "
                         f"{initial[n]['missions']} missions in the store)")
        else:
            parts.append(f"{LABELS[n]}: not started")
    return "; ".join(parts)


def _timed(runs: dict) -> bool:
    """Whether every run's simulation time is known (from some iteration on): the plot's third panel."""
    return bool(runs) and all("sim_s" in r for r in runs.values())


def plot(ws: Workspace) -> list[Path]:
    """Best objective against iterations and against function evaluations, both runs."""
    plt = pyplot()

    res = read_json(ws.study_dir(NAME) / "results.json")
    runs = res.get("runs", {})
    if not runs:
        return []
    timed = _timed(runs)
    most = max([r.get("sim_s_with_dataset", r.get("sim_s", 0.0)) for r in runs.values()], default=0.0)
    unit, per = next((u for u in (("hours", 3600.0), ("minutes", 60.0)) if most >= 2 * u[1]), ("seconds", 1.0))
    fig, axes = plt.subplots(1, 3 if timed else 2, figsize=(16 if timed else 11, 3.8))
    # a marker at every iteration's best, so the latest one (a zero-width step) shows as well; the
    # integer-coded line is the wider one, under the other, so where the two runs agree (the shared
    # initial population) both stay visible
    style = {"integer": {"color": "tab:blue", "lw": 2.6, "marker": "o", "ms": 5, "zorder": 2},
             "gnn": {"color": "tab:orange", "lw": 1.3, "marker": "s", "ms": 3, "zorder": 3}}
    for name, r in runs.items():
        h = r["history"]
        f = [e["best_f"] for e in h]
        kw = style[name]
        axes[0].step([e["iteration"] for e in h], f, where="post", label=LABELS[name], **kw)
        axes[1].step([e["n_evals"] for e in h], f, where="post", label=LABELS[name], **kw)
        if name == "gnn":
            axes[1].step([e["n_evals"] + res["n_dataset"] for e in h], f, where="post", ls="--",
                         label=LABELS[name] + " + data set", **kw)
        if timed:
            k = r["sim_from_iteration"] - 1
            t = np.array([e["sim_s"] for e in h[k:]]) / per
            since = f" (iterations {k + 1}-)" if k else ""
            axes[2].step(t, f[k:], where="post", label=LABELS[name] + since, **kw)
            if "sim_s_with_dataset" in r:
                axes[2].step(t + res["dataset_sim_s"] / per, f, where="post", ls="--",
                             label=LABELS[name] + " + data set", **kw)
        c = r.get("convergence", {})
        if c:
            axes[0].axvline(c["iteration_converged"], color=style[name]["color"], lw=0.6, ls=":")
    axes[0].set_xlabel("iteration")
    from matplotlib.ticker import MaxNLocator

    axes[0].xaxis.set_major_locator(MaxNLocator(integer=True))
    axes[1].set_xlabel("function evaluations (missions)")
    if timed:
        axes[2].set_xlabel(f"simulation time, worker-{unit} (missions new to the run)")
    for ax in axes:
        ax.set_ylabel("best objective f_MU (kg on a success)")
        ax.set_yscale("log")
        _plain_log_ticks(ax)
        ax.legend(fontsize=8)
    fig.suptitle("MDPSO convergence (dotted: iteration of convergence)")
    out = [save_figure(fig, ws.study_dir(NAME) / "convergence.png")]
    if _rough_points(res):
        out.append(_plot_roughness(plt, res, ws.study_dir(NAME) / "roughness.png"))
    return out


def _rough_points(res: dict) -> dict:
    """Per run, the (distance, median) points of its :func:`roughness` bins that hold a pair; a bin is drawn at
    its geometric centre, the first (from 0) at half its upper edge."""
    pts = {}
    for name in RUNS:
        bins = [b for b in res.get("roughness", {}).get(name, {}).get("bins", []) if b["pairs"]]
        if bins:
            pts[name] = [((b["from"] * b["to"]) ** 0.5 if b["from"] else b["to"] / 2, b["median"], b["pairs"])
                         for b in bins]
    return pts


def _plot_roughness(plt, res: dict, path: Path) -> Path:
    """The median fuel difference of nearby stored missions of each run's best combination against their
    distance (log-log), with MDPSO's stall tolerance."""
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for name, pts in _rough_points(res).items():
        d, m, n = (np.array(c, dtype=float) for c in zip(*pts, strict=True))
        combo = res["roughness"][name]["combination"]
        ax.loglog(d, m, "o-", label=f"{LABELS[name]} (combination {combo})")
        above = name == "gnn"  # one run's counts above its points, the other's below, so they do not collide
        for x, y, k in zip(d, m, n, strict=True):
            ax.annotate(f"{k:.0f}", (x, y), textcoords="offset points", xytext=(-4, 5) if above else (4, -11),
                        ha="right" if above else "left", fontsize=7)
    tol = _stall_tol(res.get("runs", {}))
    if tol is not None:
        ax.axhline(tol, color="k", ls="--", lw=0.8, label=f"MDPSO stall tolerance {tol:g} kg")
    ax.set_xlabel("distance between two designs (each variable / its range)")
    ax.set_ylabel("median fuel difference, kg")
    ax.legend(fontsize=8)
    fig.suptitle("Roughness of the objective near each run's best (numbers: pairs of stored missions)", fontsize=10)
    return save_figure(fig, path)


def _plain_log_ticks(ax) -> None:
    """Tick labels of a log y axis as plain numbers (0.0155, not 1.55 x 10^-2); within a decade the
    intermediate ticks are labelled too, as matplotlib does, beyond one only the decades."""
    from matplotlib.ticker import FuncFormatter, NullFormatter

    plain = FuncFormatter(lambda v, _pos: f"{v:.4g}")
    lo, hi = ax.get_ylim()
    ax.yaxis.set_major_formatter(plain)
    ax.yaxis.set_minor_formatter(plain if hi < 10 * lo else NullFormatter())


def report(ws: Workspace, started: float | None = None) -> Path:
    res = read_json(ws.study_dir(NAME) / "results.json")
    sc = ws.scale
    rep = Report("Optimizer comparison: GNN-aided vs integer-coded MDPSO", ws, NAME)
    rep.status(res, started)
    rep.para(scale_note(sc) + f" Population {sc.pop}, at most {sc.max_iter} iterations (the initial population "
             f"is iteration 1), SPEC's stopping rules, MDPSO's constrained defaults; both runs from the same seeded "
             f"initial population. beta = {fmt(res['beta'])} ({res['beta_source']}).")
    runs = res.get("runs", {})
    if runs:
        rows = []
        for name in RUNS:
            if name not in runs:
                continue
            r = runs[name]
            c, o = r.get("convergence", {}), r["best_outcome"]
            rows.append([LABELS[name], r["f"], r["feasible"], o["fuel"], o["cqi"], o["n_locked"],
                         r["best_row"]["combination"], r["n_iter"], stopped_by(r["stop_reason"]),
                         c.get("iteration_converged"),
                         c.get("evals_to_within_1e-4"), r["n_evals"], r.get("n_evals_with_dataset", r["n_evals"]),
                         _hours(r), _hours(r, "sim_s_with_dataset" if name == "gnn" else "sim_s")])
        rep.table(["optimizer", "best f_MU", "feasible", "fuel, kg", "I_CQI", "N_L", "combination", "iterations",
                   "stopped by", "iteration of convergence", "evaluations to within 1e-4", "evaluations",
                   "evaluations incl. data set", "simulation, worker-h", "simulation incl. data set, worker-h"],
                  rows)
        rep.para(simulation_time(res))
        for text in (collapsed_text(runs), roughness_text(res)):
            if text:
                rep.para(text)
        if res["complete"]:
            rep.para(convergence_compared(runs, res["n_dataset"]))
        else:
            ended = [n for n in RUNS if n in runs and finished(runs[n])]
            if ended:
                going = [LABELS[n] for n in RUNS if n not in ended]
                rep.para("The runs take turns, one iteration each, until SPEC's stopping rules end them: "
                         f"{iterations_at(runs)} (of at most {sc.max_iter}). {' and '.join(going)} goes on "
                         "alone; its figures above are the best so far and will change as it goes on, the "
                         "finished run's are final.")
            else:
                rep.para("The runs take turns, one iteration each, and are not finished: so far "
                         f"{iterations_at(runs)} (of at most {sc.max_iter}). Every figure above is the best so "
                         "far and will change as they go on.")
            table = Path(ws.results) / "table" / sc.name / "results.json"
            if table.is_file():
                at = iterations_at(read_json(table).get("compare", {}))
                rep.para(f"`tnmjx study table --scale {sc.name}` puts the best designs so far beside the baseline, "
                         f"with renders: [its latest table](../../table/{sc.name}/report.md) is of {at}.")
        if sc.name != "paper":
            rep.para(f"At the `{sc.name}` scale the runs are a few iterations of a tiny swarm: the table shows "
                     "that the comparison runs end to end, not which optimizer is better.")
    if not res["complete"]:
        rep.para(_pace(res, sc))
    p = ws.study_dir(NAME) / "roughness.png"
    if p.is_file() and _rough_points(res):
        rep.figure(p, "Median fuel difference between nearby stored successful missions of each run's best "
                      "combination against their distance, with MDPSO's stall tolerance")
    p = ws.study_dir(NAME) / "convergence.png"
    if p.is_file():
        rep.figure(p, "Best objective against iterations (left), function evaluations (middle) and simulation "
                      "time (right)" if _timed(runs) else "Best objective against iterations (left) and function "
                      "evaluations (right)")
    return rep.write()


def collapsed_text(runs: dict) -> str:
    """What the report says of the coordinates each run's swarm has collapsed onto (every position,
    personal best and the global best at one value); "" when none has, or the records predate the count."""
    parts = []
    for name in RUNS:
        cs = runs.get(name, {}).get("collapsed")
        if not cs:
            continue
        items = [f"{c['name']} = {fmt(c['value'])}" + (f" ({c['bound']} bound)" if c["bound"] else "")
                 + ("" if c["frozen"] else ", still moving") for c in cs]
        since = _zero_diversity_since(runs[name].get("history", []))
        parts.append(f"{LABELS[name]} {', '.join(items)}"
                     + (f", with D_c at 0 since iteration {since}" if since is not None else ""))
    if not parts:
        return ""
    return ("Coordinates the swarm has collapsed onto, every particle, personal best and the global best at one "
            "value: " + "; ".join(parts) + ". There MDPSO's update has nothing left to move: the cognitive, "
            "social and diversity terms act along p_i - x_i and g - x_i, which are zero, and a coordinate not "
            "marked as still moving has no velocity either, or only one out of the box from the bound it is on "
            "(the move is shortened to nothing), so the run keeps that value to its end, whatever the optimum. "
            "A collapsed coordinate's zero range makes the hypercube ratio H, and so the diversity D_c, zero: "
            "gamma_c is at its largest, to no effect there. SPEC's MDPSO has no other move for a continuous "
            "variable; the SQP refinement (`tnmjx study refine`) is the step that can still change these values.")


def roughness_text(res: dict) -> str:
    """What the report says of the objective's roughness about each run's best combination
    (:func:`roughness`) against MDPSO's stall tolerance; "" where no bin holds a pair."""
    rough, runs = res.get("roughness", {}), res.get("runs", {})
    parts, firsts, lasts, medians = [], [], [], []
    for name in RUNS:
        bins = [b for b in rough.get(name, {}).get("bins", []) if b["pairs"] and b["to"] <= ROUGH_NEAR]
        if not bins:
            continue
        parts.append(f"{LABELS[name]} (combination {rough[name]['combination']}, {rough[name]['missions']} "
                     "missions): " + ", ".join(f"{fmt(b['median'], 2)} kg {_apart(b)} ({b['pairs']} pairs)"
                                               for b in bins))
        firsts.append(bins[0]["median"])
        lasts.append(bins[-1]["median"])
        medians += [b["median"] for b in bins]
    if not parts:
        return ""
    tol = _stall_tol(runs)
    text = ("How rough the objective is about each run's best combination, from the store: the median difference "
            "in fuel between two of its successful missions, by how far apart their designs are (normalised "
            "distance: each continuous variable divided by its range): " + "; ".join(parts) + ". ")
    if all(f >= 0.5 * last for f, last in zip(firsts, lasts, strict=True)):
        text += ("The difference barely shrinks with the distance, as it would in proportion were it the slope: "
                 "it is roughness, a change of a design in its last digits changing the contact sequence of net and "
                 "debris, and the fuel with it.")
    else:
        text += "The difference shrinks with the distance: there the slope shows through the roughness."
    if tol is not None:
        text += (f" MDPSO's stall tolerance of {tol:g} kg is {tol / min(medians):.2g} times the smallest of these "
                 "medians, "
                 "so a design drawn next to a run's best can beat it by more than the tolerance by luck and start "
                 "the run's stall count again; the refinement's noise scan (`tnmjx study refine`) measures the "
                 "noise floor at each optimum.")
    return text


def _stall_tol(runs: dict) -> float | None:
    """MDPSO's stall tolerance as the runs' records keep it (None where none has its stall count)."""
    return next((r["stall"]["tol"] for r in runs.values() if "stall" in r), None)


def _apart(b: dict) -> str:
    """A distance bin of :func:`roughness` in words."""
    return f"under {b['to']:g} apart" if b["from"] == 0 else f"{b['from']:g} to {b['to']:g} apart"


def _zero_diversity_since(history: list[dict]) -> int | None:
    """The iteration from which the history's diversity D_c has stayed 0 to its end (None: it is not 0)."""
    since = None
    for h in history:
        since = (since or h["iteration"]) if h.get("diversity") == 0.0 else None
    return since


def _hours(rec: dict, field: str = "sim_s") -> str:
    """A run's simulation time in worker-hours, as a table cell: "-" where it is not known, and the first
    iteration counted where that is not the first."""
    if rec.get(field) is None:
        return "-"
    k = rec["sim_from_iteration"]
    return fmt(rec[field] / 3600, 3) + (f" ({_span(k, rec['n_iter'])})" if k > 1 else "")


def _span(first: int, last: int) -> str:
    return f"iteration {last}" if first == last else f"iterations {first}-{last}"


def simulation_time(res: dict) -> str:
    """What the runs' simulation time says (the report's last two columns), against the wall time their
    checkpoints count."""
    runs = res.get("runs", {})
    text = ("Simulation time: each mission's share of its batch's simulation time as the store keeps it (seconds "
            "of one worker), summed over the missions a run asked for the first time (a design visited again is a "
            "lookup), so it is the same however the wall-clock budget cut the runs; the shared initial population "
            "counts in both. ")
    parts = []
    for name in RUNS:
        r = runs.get(name)
        if r is None:
            continue
        if "sim_from_iteration" not in r:
            parts.append(f"{LABELS[name]}: not counted (results from before the count was kept; the comparison's "
                         "next run counts it)")
            continue
        if r.get("sim_s") is None:
            parts.append(f"{LABELS[name]}: not counted yet (the count begins with its iteration "
                         f"{r['sim_from_iteration']})")
            continue
        n, k = r["missions_simulated"], r["sim_from_iteration"]
        part = (f"{LABELS[name]} {fmt(r['sim_s'] / 3600, 3)} worker-h for {n} missions "
                + (f"of its {_span(k, r['n_iter'])} " if k > 1 else "")
                + f"({fmt(r['sim_s'] / max(n, 1), 3)} s a mission)")
        if "sim_s_with_dataset" in r:
            part += (f", {fmt(r['sim_s_with_dataset'] / 3600, 3)} with the data set's {res['n_dataset']} "
                     f"({fmt(res['dataset_sim_s'] / 3600, 3)})")
        parts.append(part)
    if any(r.get("sim_from_iteration", 1) > 1 for r in runs.values()):
        parts.append("a run's iterations before its count began could not be replayed against the store (a design "
                     "of theirs is not in it, such as missions lost with a machine before the store was saved), "
                     "so their simulation time is not known")
    walls = [f"{LABELS[n]} {runs[n]['wall_s'] / 60:.1f} min" for n in RUNS if n in runs]
    return (text + "; ".join(parts) + ". " + steps_text(res) + "The wall time the checkpoints count ("
            + ", ".join(walls) + ") is not compared: it leaves out the part of an iteration a budget cut, which "
            "the next run then read from the store, and it varies with the workers and the machine.")


def steps_text(res: dict) -> str:
    """What the report says of the physics steps behind each run's simulation time (:func:`physics_steps`):
    "" where neither run's is known."""
    runs, steps = res.get("runs", {}), res.get("steps", {})
    timed = [n for n in RUNS if n in steps and runs.get(n, {}).get("sim_s") is not None]
    if not timed:
        return ""
    parts = [f"{LABELS[n]}'s {steps[n]['missions']} missions stepped at {fmt(steps[n]['mean_timestep'], 3)} s on "
             f"average, {steps[n]['mean_steps']:,.0f} steps a mission, {fmt(steps[n]['s_per_step'] * 1e3, 3)} ms "
             "of one worker a step" for n in timed]
    text = ("Each design steps at its own stability bound (set by the body with the most thread stiffness for its "
            "mass: a stiffer corner thread, from a larger r_corner or a shorter L_ct, on a lighter corner knot can "
            "shorten it), so a mission's simulation time goes with its physics steps: " + "; ".join(parts) + ".")
    if len(timed) == 2:
        a, b = (steps[n] for n in timed)
        per_mission = (b["sim_s"] / b["missions"]) / (a["sim_s"] / a["missions"])
        text += (f" A {LABELS[timed[1]]} mission took {fmt(per_mission, 3)} x the simulation time of an "
                 f"{LABELS[timed[0]]} one: {fmt(b['mean_steps'] / a['mean_steps'], 3)} x the steps, at "
                 f"{fmt(b['s_per_step'] / a['s_per_step'], 3)} x the time a step (which grows with the net's "
                 "N_k^2 knots).")
    return text + " "


def _pace(res: dict, sc) -> str:
    """What the runs still have before them.  At most, the iterations left before the cap: at the
    simulation time of each run's latest iterations (:func:`_iteration_costs`) on the workers the store's
    latest run kept busy at once, where both are known, else at the latest run's rate of the store, or at
    the rate over all its runs where the latest simulated less than one iteration of both (an upper bound:
    a particle that revisits a stored design costs nothing, and the stall rule may stop a run early).  At
    the least, the iterations the stall rule leaves each run (:func:`_to_stall`).  Where a run's latest
    iteration cost far more or less than the median of its last three (a move to another machine, or dearer
    designs), both estimates are given at the latest's cost too."""
    tp = res.get("throughput") or {}
    rate = tp.get("last_per_min")
    if not rate:
        return "No missions were timed in the store yet, so the time the runs still take is not estimated."
    timed = (f"The latest run of the store simulated {tp['last_missions']} missions in "
             f"{tp['last_running_s'] / 60:.1f} min ({rate:.2f} missions a minute).")
    runs = res.get("runs", {})
    live = [n for n in RUNS if not finished(runs.get(n, {}))]
    left = {n: sc.max_iter - runs.get(n, {}).get("n_iter", 0) for n in live}
    per = {n: _iteration_costs(runs.get(n, {}).get("history", [])) for n in live}
    known = bool(live) and all(len(c) for c in per.values())
    cost = {n: float(np.median(c)) if len(c) else None for n, c in per.items()}
    among = min((len(c) for c in per.values()), default=0)
    busy = tp.get("last_busy") if known else None
    cap = f"the iterations left before the cap of {sc.max_iter} ({' + '.join(str(left[n]) for n in live)})"
    whose = "runs'" if len(live) > 1 else "run's"
    # the latest iteration alone, where it is far from the median (the machine or the designs changed)
    latest = {n: float(per[n][-1]) for n in live if known and abs(per[n][-1] - cost[n]) > DRIFT * cost[n]}
    alone = ("" if not latest else "; the latest alone: "
             + ", ".join(f"{LABELS[n]} {latest[n] / 3600:.2f}" for n in latest))
    costs = ("" if not known else f" The {whose} latest iterations took "
             + " and ".join(f"{cost[n] / 3600:.2f}" for n in live) + " worker-h of simulation each ("
             + ", ".join(LABELS[n] for n in live) + "; the median of the last "
             + ("three" if among >= 3 else "ones counted") + alone + ")")
    if busy:
        per_iter_h = sum(cost.values()) / busy / 3600.0
        most_h = sum(left[n] * cost[n] for n in live) / busy / 3600.0
        ahead = (f"{costs}: on the {busy:.2f} workers the latest run kept busy at once, one iteration of "
                 f"{'each run' if len(live) > 1 else 'the run'} takes about {per_iter_h:.1f} h, and {cap} at most "
                 f"{most_h:.0f} h ({most_h / 24:.1f} days)")
    else:
        if tp["last_missions"] < 2 * sc.pop and tp.get("per_min") and tp.get("missions", 0) > tp["last_missions"]:
            # a short run's rate is mostly its start and its last batches: go by every run of the store
            rate = tp["per_min"]
            timed += (f" That is less than one iteration of both runs, too few to go by: over all its runs (the "
                      f"data set's included) the store simulated {tp['missions']} missions in "
                      f"{tp['running_s'] / 3600:.1f} h ({rate:.2f} missions a minute).")
        per_iter_h = 2 * sc.pop / rate / 60.0
        most_h = sum(left.values()) * sc.pop / rate / 60.0
        ahead = (f" At that rate one iteration of both runs ({2 * sc.pop} missions) takes about {per_iter_h:.1f} h, "
                 f"and {cap} at most {most_h:.0f} h ({most_h / 24:.1f} days)")
    then = costs + "." if known and not busy else ""
    held = res.get("store_missions")
    beyond = ""
    if held is not None:
        extra = held - res["n_dataset"]
        part = res.get("pending")
        beyond = (f"The evaluation store holds {held} missions, {extra} beyond the data set's {res['n_dataset']} "
                  + ("(the comparison's so far, a part-finished iteration's included). " if part is None else
                     "(the comparison's so far, all of the runs' finished iterations). " if not part else
                     f"(the comparison's so far: {extra - part} of the runs' finished iterations and {part} of "
                     "an iteration not finished yet). "))
        # the runs' evaluations, the shared initial population counted once (a design visited twice is rare);
        # against the stored missions of their finished iterations, where the part-finished one's are known
        n_evals = [r["n_evals"] for r in runs.values()]
        evaluated = sum(n_evals) - sc.pop * (len(n_evals) - 1)
        kept = extra - (part or 0)
        if n_evals and kept < evaluated:
            beyond += (f"That is {evaluated - kept} fewer than the {evaluated} the runs have evaluated"
                       + ("" if part is not None else " (or more: some of those stored may be of a part-finished "
                          "iteration)")
                       + ": missions simulated but not kept in the store (a machine taken away before its store "
                       "was saved) are not simulated again, as each run goes on from its checkpoint; only a design "
                       "visited again is. ")
    return (beyond + timed + ahead + "; designs already in the store cost nothing, and SPEC's stall rule may end a "
            "run much sooner." + then + _to_stall(runs, live, cost if known else None, busy, latest))


def _iteration_costs(history: list[dict], last: int = 3) -> np.ndarray:
    """The simulation time (worker-seconds) of each of a run's ``last`` iterations whose cost is known (from
    the history's cumulative ``sim_s``); empty with none known.  The first iteration counted is known where
    it is the run's first: one counted later may hold missions an uncounted iteration asked for (see
    :class:`Cost`), so there the costs begin with the iteration after it."""
    counted = [e for e in history if e.get("sim_s") is not None]
    cum = [e["sim_s"] for e in counted]
    if counted and counted[0].get("iteration") == 1:
        cum = [0.0, *cum]
    return np.diff(cum)[-last:]


def _to_stall(runs: dict, live: list[str], cost: dict[str, float] | None, busy: float | None,
              latest: dict[str, float] | None = None) -> str:
    """What SPEC's stall rule leaves each unfinished run (``live``): the iterations to its end if its best
    never improves again, and, with each run's ``cost`` of an iteration (worker-seconds), what they take in
    worker-hours, and in wall hours at ``busy`` workers at once; with ``latest`` (the latest iteration's
    cost of the runs where it is far from ``cost``), what they take at that cost too; "" unless every
    unfinished run's stall count is known and its rule is on."""
    if not live or not all(runs.get(n, {}).get("stall", {}).get("iters") for n in live):
        return ""
    st = {n: runs[n]["stall"] for n in live}
    left = {n: st[n]["iters"] - st[n]["count"] for n in live}
    same = len({(st[n]["iters"], st[n]["tol"]) for n in live}) == 1
    rule = (f"{st[live[0]]['iters']} iterations in a row without improving by more than {st[live[0]]['tol']:g}"
            if same else "its number of iterations in a row without improving by more than its tolerance")
    text = (f" SPEC's stall rule ends a run once its best has gone {rule}: so far "
            + ", ".join(f"{LABELS[n]} has gone {st[n]['count']}"
                        + ("" if same else f" of {st[n]['iters']} (beyond {st[n]['tol']:g})") for n in live) + ".")
    text += (f" If {'neither improves' if len(live) > 1 else 'it does not improve'} again, "
             f"{'they end' if len(live) > 1 else 'it ends'} after " + " and ".join(str(left[n]) for n in live)
             + f" more iteration{'' if len(live) == 1 and left[live[0]] == 1 else 's'}")
    if cost is None:
        return text + "."

    def took(at: dict[str, float]) -> str:
        total_h = sum(left[n] * at[n] for n in live) / 3600.0
        wall = f", some {total_h / busy:.0f} h on {busy:.2f} workers" if busy else ""
        return f"about {total_h:.0f} worker-h{wall}"

    text += f": at the cost of {'their' if len(live) > 1 else 'its'} latest iterations, {took(cost)}"
    if latest:
        text += f"; at the cost of the latest alone, {took({**cost, **latest})}"
    return text + (". That is the soonest the comparison can finish, as long as iterations cost what the latest "
                   "did; an improvement starts a run's count again.")


def main(argv: list[str] | None = None) -> int:
    return main_for(NAME, run, argv)


if __name__ == "__main__":
    from tnmjx.command import exit_process

    exit_process(main())
