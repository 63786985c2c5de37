"""The studies of tnmjx: importable modules that reproduce the study end to end.

Each module (``baseline``, ``survey``, ``training``, ``compare``, ``refine``,
``table``) has ``run(ws, budget)``, ``plot(ws)`` and ``main(argv)``; see
:mod:`studies.common` for scales, budgets and where results go.  Two
pipelines run several in order: ``default`` (the main job: the baseline
capture and a quick optimizer comparison with renders) and ``all`` (every
study).  ``tnmjx study NAME --scale smoke|quick|paper [--budget-minutes M]``
is the command line; ``--report-only`` writes the reports again without
simulating (:func:`rewrite`).
"""

from __future__ import annotations

import importlib

#: the studies in the order their inputs require
STUDIES = ("baseline", "survey", "training", "compare", "refine", "table")
#: pipelines: the main job skips the SQP refinement (36 missions per iteration at full length)
PIPELINES = {"default": ("baseline", "survey", "training", "compare", "table"), "all": STUDIES}


def module(name: str):
    """The module of study ``name``."""
    if name not in STUDIES:
        from tnmjx.errors import DesignError

        raise DesignError("study", f"unknown study {name!r}", ", ".join(STUDIES + tuple(PIPELINES)))
    return importlib.import_module(f"studies.{name}")


def run(name: str, ws, budget) -> list[dict]:
    """Run one study or a pipeline; a pipeline stops at the first study that does not finish."""
    from studies.common import write_index

    names = PIPELINES.get(name, (name,))
    results = []
    try:
        for n in names:
            res = module(n).run(ws, budget)
            results.append(res)
            if not res.get("complete"):
                break
    finally:
        write_index(ws.results)
    return results


def rewrite(name: str, ws) -> list[dict]:
    """Write the reports and figures of a study or a pipeline again, simulating nothing.

    Each study that has results is written again from them; a study with ``refresh(ws, res)`` first
    brings its results up to date (the survey reads an unfinished data set from the evaluation
    store: a run stopped by a signal has not written its results).  A study without results is
    returned as ``{"name": ..., "complete": False, "not_run": True}`` and nothing is written for it.
    Nothing is simulated, so the evaluator opened to read the store runs in this process.
    """
    import dataclasses

    from studies.common import finish, read_json, write_index

    ws = dataclasses.replace(ws, workers=1, scheduler=None)
    out = []
    try:
        for n in PIPELINES.get(name, (name,)):
            mod = module(n)
            path = ws.study_dir(n) / "results.json"
            if not path.is_file():
                out.append({"name": n, "complete": False, "not_run": True, "progress": "not run yet"})
                continue
            res = read_json(path)
            if hasattr(mod, "refresh"):
                res = mod.refresh(ws, res)
            out.append(finish(ws, mod, res, None))
    finally:
        write_index(ws.results)
    return out
