"""The studies of tnmjx: importable modules that reproduce the study end to end.

Each module (``baseline``, ``survey``, ``training``, ``compare``, ``refine``,
``table``) has ``run(ws, budget)``, ``plot(ws)`` and ``main(argv)``; see
:mod:`studies.common` for scales, budgets and where results go.  Two
pipelines run several in order: ``default`` (the main job: the baseline
capture and a quick optimizer comparison with renders) and ``all`` (every
study).  ``tnmjx study NAME --scale smoke|quick|paper [--budget-minutes M]``
is the command line.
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
