"""The run log of a study's results: what a study resumed over several runs took in all."""

from __future__ import annotations

import time
from types import SimpleNamespace

from studies.common import SCALES, Report, Workspace, finish, read_json, write_unreported


def _study(ws: Workspace):
    """A study that reports its status line only."""
    def report(ws, started=None):
        rep = Report("Dummy", ws, "dummy")
        rep.status(read_json(ws.study_dir("dummy") / "results.json"), started)
        rep.write()

    return SimpleNamespace(NAME="dummy", plot=lambda ws: [], report=report)


def _started(seconds_ago: float) -> float:
    return time.monotonic() - seconds_ago


def test_each_run_is_logged_once_and_the_report_gives_their_total(tmp_path):
    ws = Workspace(SCALES["smoke"], tmp_path / "results", tmp_path / "renders", progress=False)
    study, path = _study(ws), ws.study_dir("dummy") / "results.json"
    report = lambda: (ws.study_dir("dummy") / "report.md").read_text()  # noqa: E731

    first = _started(600.0)  # a run of ten minutes, stopped by its budget
    finish(ws, study, {"complete": False, "progress": "1 of 3"}, first)
    (one,) = read_json(path)["run_log"]
    assert 600.0 <= one["wall_s"] < 630.0 and one["started"].endswith("Z")
    assert "Wall time of this run: 10.0 min." in report() and "in all" not in report()

    second = _started(1200.0)  # the next run writes its results between units of work, then finishes
    write_unreported(ws, "dummy", {"complete": False, "progress": "2 of 3"}, second)
    write_unreported(ws, "dummy", {"complete": False, "progress": "2 of 3"}, second)
    finish(ws, study, {"complete": True, "progress": "3 of 3"}, second)
    log = read_json(path)["run_log"]
    assert len(log) == 2 and log[0] == one and log[1]["started"] != one["started"]
    assert 1200.0 <= log[1]["wall_s"] < 1230.0
    total = sum(e["wall_s"] for e in log) / 60
    since = one["started"][:16].replace("T", " ")
    assert f"The 2 runs recorded on these results since {since} UTC took {total:.1f} min in all." in report()

    # a run that finds the same finished results recomputed nothing: neither its wall time nor the log moves
    stored = read_json(path)
    finish(ws, study, {"complete": True, "progress": "3 of 3"}, _started(5.0))
    assert read_json(path)["run_log"] == stored["run_log"] and read_json(path)["wall_s"] == stored["wall_s"]

    # a report written again keeps the log and names the latest run and the total
    finish(ws, study, read_json(path), None)
    assert read_json(path)["run_log"] == log
    assert (f"Wall time of the latest run that worked on these results: {stored['wall_s'] / 60:.1f} min. "
            f"The 2 runs recorded") in report()


def test_a_run_log_starts_afresh_where_the_stored_results_do_not_parse(tmp_path):
    ws = Workspace(SCALES["smoke"], tmp_path / "results", tmp_path / "renders", progress=False)
    study, path = _study(ws), ws.study_dir("dummy") / "results.json"
    path.write_text("{not json")
    finish(ws, study, {"complete": False, "progress": "1 of 3"}, _started(60.0))
    assert len(read_json(path)["run_log"]) == 1
    # results without a log (written before it was kept) say that a resumed study took more in all
    path.write_text('{"complete": false, "progress": "1 of 3", "wall_s": 120.0}')
    study.report(ws)
    assert ("Wall time of the latest run that worked on these results: 2.0 min (a study resumed after a stop "
            "took more in all).") in (ws.study_dir("dummy") / "report.md").read_text()

