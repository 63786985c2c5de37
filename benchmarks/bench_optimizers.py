"""MDPSO against pymoo's MixedVariableGA and Optuna's TPE on the analytic mixed-discrete problems.

Equal evaluation budgets (``--budget``, default 1000 evaluations per run);
MDPSO runs ``--pop`` particles (default 100, the study's population) for
budget / pop iterations with the stall rule off, so that every optimizer
spends the whole budget; pymoo's MixedVariableGA runs its own default
population (``--ga-pop``, 50).  With 25 particles (40 iterations) MDPSO lost
on all three problems: a small swarm converges onto its first discrete
choices before the diversity step can help.  Reported: the median
(and quartiles) over ``--seeds`` seeds of the best objective found, minus the
known optimum (the gap; 0 is optimal).  Problems: mixed sphere and mixed
Rosenbrock with a categorical choice, and cvxnonsep_psig20 over the 101
GNN-ReCo combinations (the combination one categorical with 101 options).

Usage::

    python benchmarks/bench_optimizers.py [--budget 1000] [--pop 100] [--ga-pop 50] [--seeds 10] [--data ../shared/data]
        [--out benchmarks/results/bench_optimizers.json] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from tnmjx.fileio import write_atomic
from tnmjx.optimize import MDPSOParams, minimize
from tnmjx.optimize.problems import AnalyticProblem, load_psig20, mixed_rosenbrock, mixed_sphere, psig20_problem
from tnmjx.optimize.space import Choice, Integer, Real

ROOT = Path(__file__).resolve().parents[1]
OPTIMIZERS = ("mdpso", "pymoo_mixed_ga", "optuna_tpe")


def _problem(name: str, data_dir: str) -> AnalyticProblem:
    if name == "psig20":
        return psig20_problem(load_psig20(data_dir))
    return {"mixed_sphere": mixed_sphere, "mixed_rosenbrock": mixed_rosenbrock}[name]()


def run_mdpso(problem: AnalyticProblem, budget: int, seed: int, pop: int) -> float:
    params = MDPSOParams.unconstrained(pop_size=pop, max_iter=budget // pop, stall_iters=0)
    return minimize(problem, params, seed=seed, progress=False).f


def run_pymoo(problem: AnalyticProblem, budget: int, seed: int, pop: int) -> float:
    from pymoo.core.mixed import MixedVariableGA
    from pymoo.core.problem import ElementwiseProblem
    from pymoo.core.variable import Choice as PChoice
    from pymoo.core.variable import Integer as PInteger
    from pymoo.core.variable import Real as PReal
    from pymoo.optimize import minimize as pminimize

    vars_ = {}
    for v in problem.space.variables:
        if isinstance(v, Real):
            vars_[v.name] = PReal(bounds=(v.lower, v.upper))
        elif isinstance(v, Integer):
            vars_[v.name] = PInteger(bounds=(int(v.lower), int(v.upper)))
        else:  # Discrete or Choice: an unordered choice among the feasible coded values
            vars_[v.name] = PChoice(options=[float(x) for x in v.values])
    names = problem.space.names

    class P(ElementwiseProblem):
        def __init__(self):
            super().__init__(vars=vars_, n_obj=1)

        def _evaluate(self, x, out, *args, **kwargs):
            out["F"] = float(problem(np.array([[float(x[n]) for n in names]]))[0][0])

    res = pminimize(P(), MixedVariableGA(pop_size=pop), ("n_evals", budget), seed=seed, verbose=False)
    return float(np.min(res.F))


def run_optuna(problem: AnalyticProblem, budget: int, seed: int, pop: int) -> float:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)

    def objective(trial):
        row = []
        for v in problem.space.variables:
            if isinstance(v, Real):
                row.append(trial.suggest_float(v.name, v.lower, v.upper))
            elif isinstance(v, Integer):
                row.append(trial.suggest_int(v.name, int(v.lower), int(v.upper)))
            elif isinstance(v, Choice):
                row.append(trial.suggest_categorical(v.name, list(range(len(v.options)))))
            else:
                row.append(trial.suggest_categorical(v.name, [float(x) for x in v.values]))
        return float(problem(np.array([row], dtype=float))[0][0])

    study = optuna.create_study(sampler=optuna.samplers.TPESampler(seed=seed))
    study.optimize(objective, n_trials=budget)
    return float(study.best_value)


RUNNERS = {"mdpso": run_mdpso, "pymoo_mixed_ga": run_pymoo, "optuna_tpe": run_optuna}


def _job(args):
    name, opt, seed, budget, pop, ga_pop, data_dir = args
    problem = _problem(name, data_dir)
    t0 = time.perf_counter()
    best = RUNNERS[opt](problem, budget, seed, ga_pop if opt == "pymoo_mixed_ga" else pop)
    return name, opt, seed, best, best - problem.f_star, time.perf_counter() - t0


def run(budget: int = 1000, pop: int = 100, seeds: int = 10, data_dir: str | None = None, workers: int = 2,
        ga_pop: int = 50) -> dict:
    """Run the benchmark; returns the JSON-ready results."""
    data_dir = str(data_dir or ROOT / ".." / "shared" / "data")
    names = ("mixed_sphere", "mixed_rosenbrock", "psig20")
    jobs = [(n, o, s, budget, pop, ga_pop, data_dir) for n in names for o in OPTIMIZERS for s in range(seeds)]
    with ProcessPoolExecutor(max_workers=workers) as ex:
        rows = list(ex.map(_job, jobs))
    out: dict = {
        "budget_evals": budget, "mdpso_pop": pop, "mdpso_iters": budget // pop, "ga_pop": ga_pop, "seeds": seeds,
        "metric": "best objective found minus known optimum (gap), over seeds",
        "python": platform.python_version(), "problems": {},
    }
    for n in names:
        f_star = _problem(n, data_dir).f_star
        entry = {"f_star": f_star, "optimizers": {}}
        for o in OPTIMIZERS:
            gaps = np.array([r[4] for r in rows if r[0] == n and r[1] == o])
            secs = [r[5] for r in rows if r[0] == n and r[1] == o]
            entry["optimizers"][o] = {
                "median_gap": float(np.median(gaps)),
                "q25_gap": float(np.quantile(gaps, 0.25)),
                "q75_gap": float(np.quantile(gaps, 0.75)),
                "median_best": float(np.median(gaps) + f_star),
                "gaps": [float(g) for g in gaps],
                "mean_seconds": float(np.mean(secs)),
            }
        meds = {o: entry["optimizers"][o]["median_gap"] for o in OPTIMIZERS}
        best_other = min(meds["pymoo_mixed_ga"], meds["optuna_tpe"])
        entry["mdpso_at_least_as_good_as_best_other"] = bool(meds["mdpso"] <= best_other)
        out["problems"][n] = entry
    out["mdpso_wins"] = sum(e["mdpso_at_least_as_good_as_best_other"] for e in out["problems"].values())
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=int, default=1000)
    ap.add_argument("--pop", type=int, default=100, help="MDPSO particles")
    ap.add_argument("--ga-pop", type=int, default=50, help="MixedVariableGA population")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--data", default=None)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_optimizers.json"))
    a = ap.parse_args(argv)
    res = run(a.budget, a.pop, a.seeds, a.data, a.workers, a.ga_pop)
    write_atomic(a.out, json.dumps(res, indent=2) + "\n")
    print(f"{'problem':18s} {'optimizer':16s} {'median gap':>12s} {'median best':>12s}")
    for n, e in res["problems"].items():
        for o, r in e["optimizers"].items():
            print(f"{n:18s} {o:16s} {r['median_gap']:12.5g} {r['median_best']:12.6g}")
    print(f"MDPSO at least as good as the better of the others on {res['mdpso_wins']} of 3 problems")


if __name__ == "__main__":
    main()
