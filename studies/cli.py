"""``tnmjx study NAME``: run a study or a pipeline of studies from the command line.

Registered by the main CLI through :func:`add_commands`.
"""

from __future__ import annotations

import argparse


def summary(title: str, results: list[dict], ws, *, reports: bool = True, stopped: bool = True) -> str:
    """The per-study lines printed after a pipeline: name, complete or not, progress (and report path);
    ``stopped``: say how to resume when the last study is unfinished (a run, not ``--report-only``)."""
    lines = [f"\n{title}:"]
    for res in results:
        if res.get("not_run"):
            lines.append(f"  {res['name']:<9} not run")
            continue
        state = "complete" if res.get("complete") else "incomplete"
        lines.append(f"  {res['name']:<9} {state:<10} {res.get('progress', '')}")
        if reports:
            lines.append(f"  {'':<9} report: {ws.study_dir(res['name']) / 'report.md'}")
    if stopped and results and not results[-1].get("complete"):
        again = "stopped by the budget; run the same command again to resume"
        lines.append("  " + (results[-1].get("resume") or again))
    return "\n".join(lines)


def _cmd_study(args) -> int:
    import studies
    from studies.common import Budget, workspace_from

    ws = workspace_from(args)
    budget = Budget(args.budget_minutes)
    if args.report_only:
        results = studies.rewrite(args.name, ws)
        print(summary(f"{args.name} at scale {ws.scale.name}: reports written again", results, ws, stopped=False))
        return 0
    results = studies.run(args.name, ws, budget)
    print(summary(f"{args.name} at scale {ws.scale.name} ({budget.elapsed / 60:.1f} min)", results, ws))
    return 0


def add_commands(subparsers) -> None:
    """Register ``study`` on the main parser's subparsers."""
    import studies
    from studies.common import add_arguments

    p = subparsers.add_parser(
        "study", help="run a study (or the pipelines 'default' and 'all') and write its report",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        description="Studies: " + ", ".join(studies.STUDIES) + "; pipelines: default (the main job: "
        "baseline, survey, training, compare, table) and all (every study, refine included).")
    p.add_argument("name", choices=studies.STUDIES + tuple(studies.PIPELINES))
    add_arguments(p)
    p.set_defaults(func=_cmd_study)
