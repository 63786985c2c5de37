"""What every study shares: scales, wall-clock budgets, the workspace, reports.

A study is a module of this package with ``run(ws, budget) -> dict``,
``plot(ws) -> list[Path]`` and a thin ``main(argv)``.  ``run`` does the work
(through the evaluation store, so nothing is simulated twice), writes
``results.json``, its figures and ``report.md`` under
``studies/results/<study>/<scale>/`` and its images and videos under
``renders/<scale>/<study>/``; ``plot`` redraws the figures from
``results.json`` alone.

Every study runs under a :class:`Budget`.  When it is spent the study stops
between two units of work (an evaluator batch, an optimizer iteration, a
training run), writes a report that says how far it got, and returns with
``complete = False``; the same command run again resumes from the store, the
data set file and the optimizer checkpoints in the scale's state folder
(``studies/results/state/<scale>/``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from tnmjx.errors import DesignError
from tnmjx.fileio import savefig_atomic, write_atomic

#: why an unfinished study's report says it stopped, where the run did not write the report itself
STOPPED_UNREPORTED = ("The run did not write this report (it was stopped by a signal or it crashed, or it is "
                      "still going); `--report-only` wrote it from what the run had stored")

STUDIES_DIR = Path(__file__).resolve().parent
REPO_DIR = STUDIES_DIR.parent
RESULTS_DIR = STUDIES_DIR / "results"
RENDERS_DIR = REPO_DIR / "renders"


# ---------------------------------------------------------------------------
# scales
# ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True, kw_only=True)
class Scale:
    """The sizes of one run of the studies.

    Attributes:
        name: ``smoke``, ``quick`` or ``paper``.
        t_end: end of the simulated mission, s (None: the full 35 s mission).
            Only ``smoke`` shortens it: its outcomes test the plumbing, not the physics.
        fidelity: the simulator fidelity name (``tnmjx.sim.FIDELITIES``).
        survey_subgraphs, survey_nodes: p_sg x n_sn of the GNN data set (SPEC: 100 x 30).
        epochs, patience: GNN training budget per lambda_cycle.
        lambdas: the lambda_cycle values of the training study (SPEC: 0, 0.003, 1).
        lambda_used: the lambda_cycle of the recommender used by the optimizer comparison.
        pop, max_iter: MDPSO population and iteration budget (SPEC: 100, 200).
        n_sn: subgraph size of the recommender inside MDPSO (SPEC: 30).
        sqp_maxiter: SLSQP iterations of the refinement study.
        sqp_step: forward-difference step of the refinement, in normalised coordinates (None: the step the
            refinement's noise scan picks, :func:`tnmjx.optimize.noise_scan`).
        sqp_scan_steps, sqp_scan_dirs: the noise scan's ladder of steps and its number of directions.
        sqp_scan_small, sqp_scan_snr: the largest step of the scan that samples the noise only, and the
            change, in noise floors, that the step it picks must reach (``small`` and ``snr`` of
            :func:`tnmjx.optimize.noise_scan`).
        width, height: render size, px.  video: write the mp4.
        seed: seed of the data set plan and of both optimizers.
    """

    name: str
    t_end: float | None = None
    fidelity: str = "reference"
    survey_subgraphs: int = 100
    survey_nodes: int = 30
    epochs: int = 300
    patience: int = 40
    lambdas: tuple[float, ...] = (0.0, 0.003, 1.0)
    lambda_used: float = 0.003
    pop: int = 100
    max_iter: int = 200
    n_sn: int = 30
    sqp_maxiter: int = 10
    sqp_step: float | None = None
    # tnmjx.optimize.SCAN_STEPS, spelled out: this module imports no tnmjx at start-up (a test keeps them equal)
    sqp_scan_steps: tuple[float, ...] = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 3e-2, 1e-1)
    sqp_scan_dirs: int = 3
    sqp_scan_small: float = 1e-4
    sqp_scan_snr: float = 10.0
    width: int = 960
    height: int = 720
    video: bool = True
    seed: int = 0

    def sim_config(self):
        """The :class:`tnmjx.sim.SimConfig` of this scale (C engine on a CPU, see ``SimConfig.engine``)."""
        from tnmjx.sim import FIDELITIES, MissionConfig, SimConfig

        mission = MissionConfig() if self.t_end is None else MissionConfig().shortened(self.t_end)
        return SimConfig(mission=mission, fidelity=FIDELITIES[self.fidelity])


SCALES: dict[str, Scale] = {
    # seconds: a shortened mission, tiny budgets; exercises every entry point in the default test run
    "smoke": Scale(name="smoke", t_end=0.3, survey_subgraphs=2, survey_nodes=4, epochs=3, patience=0,
                   pop=4, max_iter=2, n_sn=4, sqp_maxiter=1, sqp_scan_steps=(1e-6, 1e-5, 1e-2),
                   sqp_scan_dirs=1, width=160, height=120),
    # minutes: the full mission at reference fidelity with small budgets (the default study, `make run`)
    "quick": Scale(name="quick", survey_subgraphs=3, survey_nodes=4, epochs=150, patience=50,
                   pop=4, max_iter=3, n_sn=4, sqp_maxiter=1, sqp_scan_steps=(1e-6, 1e-5, 1e-2),
                   sqp_scan_dirs=1, width=640, height=480),
    # hours: the study's sizes
    "paper": Scale(name="paper"),
}


#: Missions per batch on several workers.  The GNN-aided run's particles share few shapes: at the paper
#: scale one batch of 32 missions of one shape and step count took 1,321.6 s on one worker while the other
#: was idle, and a 30-min budget stop waited for it, ending at about 47 min.  Four missions are 1-5 min.
DISTRIBUTED_BATCH = 4


def get_scale(name: str) -> Scale:
    if name not in SCALES:
        raise DesignError("scale", f"unknown scale {name!r}", ", ".join(SCALES))
    return SCALES[name]


# ---------------------------------------------------------------------------
# budget
# ---------------------------------------------------------------------------
class Budget:
    """A wall-clock budget: ``budget()`` is True once it is spent.

    Passed as the ``stop`` callable of the evaluator and of the MDPSO driver.
    ``minutes=None`` never runs out.
    """

    def __init__(self, minutes: float | None = None):
        if minutes is not None and (not isinstance(minutes, (int, float)) or not math.isfinite(minutes)
                                    or minutes <= 0):
            raise DesignError("budget_minutes", f"value {minutes!r} must be a positive number of minutes", "> 0")
        self.minutes = minutes
        self.start = time.monotonic()
        self.deadline = math.inf if minutes is None else self.start + 60.0 * minutes

    def __call__(self) -> bool:
        return time.monotonic() >= self.deadline

    @property
    def remaining(self) -> float:
        """Seconds left (inf without a budget)."""
        return max(0.0, self.deadline - time.monotonic())

    def would_overrun(self, seconds: float) -> bool:
        """Whether work of ``seconds`` started now would end past the budget (the evaluator asks it
        before each batch with the time its batches take, so a run ends within its budget)."""
        return seconds > self.remaining

    @property
    def elapsed(self) -> float:
        return time.monotonic() - self.start


# ---------------------------------------------------------------------------
# workspace
# ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Workspace:
    """Where a scale's studies read and write.

    Attributes:
        scale: the :class:`Scale`.
        results: root of the reports (default ``studies/results``).
        renders: root of images and videos (default ``renders``).
        workers: evaluator workers (1: in this process, the C engine on every core;
            more: a local Dask cluster bound to 127.0.0.1).
        scheduler: a Dask scheduler address to run the missions on a cluster.
        progress: show progress bars.
    """

    scale: Scale
    results: Path = RESULTS_DIR
    renders: Path = RENDERS_DIR
    workers: int = 1
    scheduler: str | None = None
    progress: bool = True

    def study_dir(self, study: str) -> Path:
        path = Path(self.results) / study / self.scale.name
        path.mkdir(parents=True, exist_ok=True)
        return path

    def render_dir(self, study: str) -> Path:
        return Path(self.renders) / self.scale.name / study

    def result_file(self, rel: str) -> Path:
        """A path stored in a results.json relative to the results root (key frames)."""
        return Path(self.results) / rel

    def render_file(self, rel: str) -> Path:
        """A path stored in a results.json relative to the renders root (videos)."""
        return Path(self.renders) / rel

    @property
    def state_dir(self) -> Path:
        """The evaluation store, the data set, the GNN checkpoints and the optimizer checkpoints."""
        path = Path(self.results) / "state" / self.scale.name
        path.mkdir(parents=True, exist_ok=True)
        return path

    @property
    def store_path(self) -> Path:
        return self.state_dir / "store.db"

    def evaluator(self, budget: Budget | None = None, beta: float | None = None):
        """A :class:`tnmjx.evaluate.CaptureEvaluator` on this scale's store (close it after use).

        With several workers (or a cluster) a batch holds at most :data:`DISTRIBUTED_BATCH` missions: a
        single-threaded worker simulates a batch mission by mission, so a larger one gains nothing, holds one
        worker while the others wait, and makes a budget stop wait for it (see the constant).
        """
        from tnmjx.evaluate import BETA_DEFAULT, CaptureEvaluator, EvaluateConfig

        config = EvaluateConfig(sim=self.scale.sim_config(), beta=BETA_DEFAULT if beta is None else beta,
                                workers=self.workers, scheduler=self.scheduler, progress=self.progress)
        if config.distributed:
            config = dataclasses.replace(config, max_batch=DISTRIBUTED_BATCH)
        return CaptureEvaluator(config=config, store=self.store_path, stop=budget)

    def beta(self) -> tuple[float, str]:
        """beta of f_MU and where it came from: the survey's data set (SPEC section 7) or the default."""
        from tnmjx.evaluate import BETA_DEFAULT

        path = self.state_dir / "beta.json"
        if path.is_file():
            data = json.loads(path.read_text())
            return float(data["beta"]), str(data["source"])
        return BETA_DEFAULT, "the documented default (no survey data set yet)"


# ---------------------------------------------------------------------------
# files
# ---------------------------------------------------------------------------
def write_json(path: Path, data: Any) -> Path:
    """Write JSON atomically (a crash never leaves half a file); a file that already says the same is left as is."""
    path = Path(path)
    text = json.dumps(jsonable(data), indent=1, sort_keys=True)
    if path.is_file() and path.read_text() == text:
        return path
    return write_atomic(path, text)


def read_json(path: Path) -> Any:
    return json.loads(Path(path).read_text())


def jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def load_results(ws: Workspace, study: str) -> dict:
    """The ``results.json`` of an earlier study of this scale.

    Raises:
        DesignError: the study has not run (or not finished) at this scale.
    """
    path = Path(ws.results) / study / ws.scale.name / "results.json"
    if not path.is_file():
        raise DesignError("study", f"the {study!r} study has no results at scale {ws.scale.name!r} yet",
                          f"run `tnmjx study {study} --scale {ws.scale.name}` first")
    return read_json(path)


def require_complete(ws: Workspace, study: str) -> dict:
    res = load_results(ws, study)
    if not res.get("complete"):
        raise DesignError("study", f"the {study!r} study at scale {ws.scale.name!r} has not finished "
                          f"({res.get('progress', 'incomplete')})",
                          f"rerun `tnmjx study {study} --scale {ws.scale.name}` to resume it")
    return res


# ---------------------------------------------------------------------------
# reports
# ---------------------------------------------------------------------------
def fmt(value: Any, digits: int = 4) -> str:
    """A table cell."""
    if value is None:
        return "-"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if not math.isfinite(v):
            return "-"
        if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
            return f"{v:.{digits - 1}e}"
        return f"{v:.{digits}g}"
    return str(value)


class Report:
    """A Markdown report, written atomically to ``report.md``."""

    def __init__(self, title: str, ws: Workspace, study: str):
        self.ws, self.study = ws, study
        self.lines: list[str] = [f"# {title}", ""]

    def status(self, res: dict, started: float | None = None) -> None:
        """The status line of a study's results ``res``; ``started``: ``time.monotonic()`` at the start of
        this run of the study.

        From ``res``: ``complete`` and ``progress``; ``wall_s``: without ``started``, the wall time of the
        latest run that worked on the results (if known); ``run_log``: the runs recorded on the results
        (:func:`finish`), whose total is given where there are several (a study resumed from the store and
        checkpoints after a stop); ``stopped``: why an incomplete run ended, if not its wall-clock budget (a
        report written again from the store after a stopped run); ``resume``: how to go on, where not by
        running the study again.
        """
        wall_s = res.get("wall_s")
        log = [e for e in res.get("run_log") or () if isinstance(e, dict) and "wall_s" in e]
        if res["complete"]:
            self.para(f"**Status: complete** ({res['progress']}).")
        else:
            why = res.get("stopped") or "The wall-clock budget ran out"
            then = res.get("resume") or (f"run `tnmjx study {self.study} --scale {self.ws.scale.name}` again to "
                                         "resume (nothing finished is simulated twice)")
            self.para(f"**Status: incomplete** -- {res['progress']}. {why}; {then}.")
        total = ""
        if len(log) >= 2:
            since = str(log[0].get("started", "?"))[:16].replace("T", " ")
            total = (f" The {len(log)} runs recorded on these results since {since} UTC took "
                     f"{sum(float(e['wall_s']) for e in log) / 60:.1f} min in all.")
        if started is not None:
            self.para(f"Wall time of this run: {(time.monotonic() - started) / 60:.1f} min.{total}")
        elif wall_s is not None:
            self.para(f"Wall time of the latest run that worked on these results: {wall_s / 60:.1f} min"
                      + (f".{total}" if total else " (a study resumed after a stop took more in all)."))

    def heading(self, text: str, level: int = 2) -> None:
        self.lines += ["#" * level + " " + text, ""]

    def para(self, text: str) -> None:
        self.lines += [text, ""]

    def bullets(self, items: Sequence[str]) -> None:
        self.lines += [f"- {item}" for item in items] + [""]

    def table(self, header: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
        self.lines.append("| " + " | ".join(header) + " |")
        self.lines.append("|" + "|".join("---" for _ in header) + "|")
        for row in rows:
            self.lines.append("| " + " | ".join(fmt(c) for c in row) + " |")
        self.lines.append("")

    def figure(self, path: Path, caption: str) -> None:
        rel = os.path.relpath(Path(path), self.ws.study_dir(self.study))
        self.lines += [f"![{caption}]({rel})", "", f"*{caption}*", ""]

    def write(self) -> Path:
        path = self.ws.study_dir(self.study) / "report.md"
        return write_atomic(path, "\n".join(self.lines).rstrip() + "\n")


def store_throughput(batches: list[dict], gap_s: float = 600.0) -> dict:
    """Missions a minute the store's batches were committed at, over the spells of running.

    ``batches``: :meth:`tnmjx.evaluate.Store.batches` rows.  A batch started ``wall_time`` before
    its commit; one that started more than ``gap_s`` after the previous commit begins a new run
    (a batch of long missions keeps its run going however long it takes), and so does one that
    started after the previous commit on a Dask worker the run has not used (``worker``: a
    ``tcp://`` address; a local cluster's workers get new ports each time it starts, so two runs
    a few minutes apart are told apart; a batch that overlaps the run's last one stays in it).
    Each run counts from its first batch's start to its last commit (a batch without a wall time
    counts from its commit, and its missions are left out).  Returns missions counted, running
    seconds and missions per minute (``per_min`` None where no time was counted), ``gap_s``, and the
    same of the latest run (``last_*``: a machine slower or faster than the earlier runs' shows there),
    with its ``last_busy``: the workers busy at once on average, its batches' wall times summed over its
    running seconds (None where it counted none).
    """
    rows = sorted((b["committed_at"], b["size"], b.get("wall_time") or 0.0, b.get("worker") or "")
                  for b in batches if b.get("committed_at") is not None)
    spells: list[list] = []  # [start, last commit, missions, workers, busy seconds]
    for committed, size, wall, worker in rows:
        start = committed - wall
        new_worker = bool(spells) and worker.startswith("tcp://") and worker not in spells[-1][3]
        if spells and start - spells[-1][1] <= gap_s and not (new_worker and start > spells[-1][1]):
            spells[-1][1] = committed
            spells[-1][2] += size
            spells[-1][3].add(worker)
            spells[-1][4] += wall
        else:
            spells.append([start, committed, size if wall > 0 else 0, {worker}, wall])
    rate = lambda m, t: 60.0 * m / t if t > 0 else None  # noqa: E731
    missions = int(sum(sp[2] for sp in spells))
    running = float(sum(sp[1] - sp[0] for sp in spells))
    last = spells[-1] if spells else [0.0, 0.0, 0, set(), 0.0]
    last_s = float(last[1] - last[0])
    return {"missions": missions, "running_s": running, "per_min": rate(missions, running), "gap_s": float(gap_s),
            "last_missions": int(last[2]), "last_running_s": last_s, "last_per_min": rate(last[2], last_s),
            "last_busy": float(last[4]) / last_s if last_s > 0 and last[4] > 0 else None}


def scale_note(scale: Scale) -> str:
    mission = "the full 35 s mission" if scale.t_end is None else f"a mission shortened to {scale.t_end} s"
    return (f"Scale `{scale.name}`: {mission}, {scale.fidelity} fidelity, C engine "
            "(MuJoCo's `mujoco.rollout`), seed " + str(scale.seed) + ".")


def design_row(design) -> dict:
    """A design as a flat dict (17 continuous variables + its combination's attributes)."""
    from tnmjx.design import variables

    row = {v.name: float(x) for v, x in zip(variables.CONTINUOUS, design.vector, strict=True)}
    combo = design.combo
    row.update(combination=int(design.combination), thruster=int(combo.thruster.number),
               material=int(combo.material.number), N_k=int(combo.shape.n_k), K_cls=int(combo.shape.k_cls))
    return row


# ---------------------------------------------------------------------------
# entry points
# ---------------------------------------------------------------------------
WORKERS_HELP = ("evaluator workers: 1 (this process on every core), more (a local Dask cluster) or "
                "auto (2 where there are 2 cores or more, else 1) (default: %(default)s)")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scale", choices=tuple(SCALES), default="quick",
                        help="smoke (seconds, tests), quick (minutes), paper (the study's sizes, hours)")
    parser.add_argument("--budget-minutes", type=float, default=None,
                        help="stop cleanly within this much wall time, starting no batch that would end past it "
                             "(by the median time of its batches so far); rerun to resume (default: %(default)s, "
                             "no limit)")
    parser.add_argument("--workers", type=workers_arg, default="auto", help=WORKERS_HELP)
    parser.add_argument("--scheduler", default=None, help="a Dask scheduler address to run the missions on")
    parser.add_argument("--results", type=Path, default=RESULTS_DIR, help="root of the reports")
    parser.add_argument("--renders", type=Path, default=RENDERS_DIR, help="root of images and videos")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--report-only", action="store_true",
                        help="simulate nothing: write the reports and figures again from the results, the data set "
                             "and the evaluation store (after a run stopped by a signal; safe beside a running study)")


def workers_arg(text: str):
    """The type of a ``--workers`` option: ``auto`` or an integer (resolved by :func:`resolve_workers`)."""
    if text == "auto":
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is neither a positive integer nor 'auto'") from None


def check_workers(workers) -> int:
    """``workers`` if it is a positive integer; else a DesignError naming the field."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise DesignError("workers", f"value {workers!r} must be a positive integer", ">= 1")
    return workers


def resolve_workers(workers) -> int:
    """A ``--workers`` value as a count: ``auto`` is :func:`tnmjx.cli.main_workers`, else :func:`check_workers`."""
    from tnmjx.cli import main_workers

    return main_workers() if workers == "auto" else check_workers(workers)


def workspace_from(args) -> Workspace:
    return Workspace(get_scale(args.scale), Path(args.results), Path(args.renders), resolve_workers(args.workers),
                     args.scheduler, not args.quiet)


def main_for(name: str, run: Callable[[Workspace, Budget], dict], argv: list[str] | None = None) -> int:
    """The thin ``main`` of a study module."""
    from tnmjx.command import run_command

    parser = argparse.ArgumentParser(prog=f"studies.{name}", description=f"the {name} study")
    add_arguments(parser)
    args = parser.parse_args(argv)

    def _run() -> int:
        if args.report_only:
            from studies import rewrite

            result = rewrite(name, workspace_from(args))[0]
        else:
            result = run(workspace_from(args), Budget(args.budget_minutes))
        print(f"{name}: {'complete' if result.get('complete') else 'incomplete'} -- {result.get('progress', '')}")
        return 0

    return run_command(name, _run)


# ---------------------------------------------------------------------------
# one capture, simulated with a recorded trajectory and rendered
# ---------------------------------------------------------------------------
def capture(ws: Workspace, study: str, design, name: str, *, frame_rate: float = 20.0) -> dict:
    """Simulate ``design`` in the reference scenario with a recorded trajectory and render it.

    Returns a dict with the outcome row (``tnmjx.sim.Outcomes.row``), the
    per-segment lock flags, the physics step, the wall time, and the rendered
    key frames and video (paths relative to the repository where possible).
    """
    from tnmjx.design import reference_scenario
    from tnmjx.evaluate import ObjectiveConfig, objective
    from tnmjx.sim import simulate

    sim = dataclasses.replace(ws.scale.sim_config(), frame_rate=frame_rate)
    out = simulate(design.shape, [design], reference_scenario(), sim, progress=ws.progress)
    row = out.row(0)
    beta, _ = ws.beta()
    row["objective"] = float(objective(out.fuel, out.cqi, out.n_locked, out.success,
                                       ObjectiveConfig(beta=beta, cqi_limit=sim.mission.cqi_success))[0])
    row["beta"] = float(beta)
    row["locked"] = [bool(v) for v in out.locked[0]]
    row["closing_tension"] = [float(v) for v in out.closing_tension[0]]
    row["timestep"] = float(out.timestep)
    row["sim_wall_s"] = float(out.wall_time)
    frames = render(ws, study, design, out, name)
    return {"outcome": row, "design": design.to_dict(), "renders": frames}


def render(ws: Workspace, study: str, design, outcomes, name: str) -> dict:
    """Render a simulated capture (its recorded trajectory) to key frames and an mp4."""
    from tnmjx.design import reference_scenario
    from tnmjx.render import render_outcome

    sim = ws.scale.sim_config()
    out_dir = ws.render_dir(study) / name
    res = render_outcome(outcomes, design, out_dir, scenario=reference_scenario(), mission=sim.mission,
                         model_config=sim.model, width=ws.scale.width, height=ws.scale.height,
                         video=ws.scale.video, progress=ws.progress)
    # the key frames also go beside the report, where git keeps them (renders/ is scratch, videos stay out)
    import shutil

    keep = ws.study_dir(study) / "frames"
    keep.mkdir(exist_ok=True)
    kept = []
    for p in res.key_frames:
        dst = keep / f"{name}_{Path(p).name}"
        shutil.copyfile(p, dst)
        kept.append(str(dst.relative_to(ws.results)))
    # paths relative to the results and renders roots, so a results.json stays valid in another checkout
    return {"frames": kept, "rendered": [relative_path(p, ws.renders) for p in res.key_frames],
            "video": None if res.video is None else relative_path(res.video, ws.renders),
            "frame_times": [float(t) for t in res.key_times], "render_wall_s": float(res.render_seconds)}


def relative_path(path, root) -> str:
    """``path`` relative to ``root`` where it lies inside it (results that name files stay valid in a clone
    elsewhere), else absolute."""
    path, root = Path(path).resolve(), Path(root).resolve()
    return str(path.relative_to(root)) if path.is_relative_to(root) else str(path)


def write_index(results: Path) -> Path:
    """``<results>/README.md``: every study's report per scale, with its status and progress."""
    results = Path(results)
    lines = ["# Study results", "",
             "Written by `tnmjx study`; each report says whether its study finished and, if not, how far it got.",
             "", "| study | scale | status | progress | report |", "|---|---|---|---|---|"]
    from studies import STUDIES

    for study in STUDIES:
        for scale in SCALES:
            path = results / study / scale / "results.json"
            if not path.is_file():
                continue
            res = read_json(path)
            state = "complete" if res.get("complete") else "incomplete"
            lines.append(f"| {study} | {scale} | {state} | {res.get('progress', '')} | "
                         f"[report]({study}/{scale}/report.md) |")
    out = results / "README.md"
    return write_atomic(out, "\n".join(lines) + "\n")


# ---------------------------------------------------------------------------
# figures and the end of a run
# ---------------------------------------------------------------------------
def pyplot():
    """matplotlib's pyplot on the non-interactive Agg backend (studies run without a display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: Path) -> Path:
    """Lay out, write (PNG, 120 dpi) and close a figure."""
    fig.tight_layout()
    savefig_atomic(fig, path, dpi=120)
    pyplot().close(fig)
    return Path(path)


def _same_results(prev: dict | None, res: dict) -> bool:
    """Whether the stored results ``prev`` (complete) say what ``res`` says, apart from the wall time and
    the run log."""
    if not isinstance(prev, dict) or not prev.get("complete") or prev.get("stopped"):
        return False
    strip = lambda d: {k: v for k, v in d.items() if k not in ("wall_s", "run_log")}  # noqa: E731
    return json.loads(json.dumps(jsonable(strip(res)), sort_keys=True)) == strip(prev)


#: the UTC start of each run of this process, by its ``time.monotonic()`` start
_RUN_STARTS: dict[float, str] = {}


def run_start(started: float) -> str:
    """When (UTC, ISO 8601 to the microsecond: two runs never share it) the run whose ``time.monotonic()``
    start is ``started`` began; the same string for every call of one run."""
    if started not in _RUN_STARTS:
        t = time.time() - (time.monotonic() - started)
        _RUN_STARTS[started] = datetime.fromtimestamp(t, UTC).strftime("%Y-%m-%dT%H:%M:%S.%fZ")
    return _RUN_STARTS[started]


def _run_log(prev: Any, started: float, wall_s: float) -> list[dict]:
    """The run log of the stored results ``prev`` with this run's entry (its start and wall time so far)
    replacing its own earlier one or added after the others."""
    log = [dict(e) for e in (prev.get("run_log") or ()) if isinstance(e, dict)] if isinstance(prev, dict) else []
    entry = {"started": run_start(started), "wall_s": round(float(wall_s), 1)}
    if log and log[-1].get("started") == entry["started"]:
        log[-1] = entry
    else:
        log.append(entry)
    return log


def _read_prev(path: Path) -> Any:
    """The stored results at ``path``, or None where there are none or they do not parse (a run log then
    starts afresh; the file is written again by this run)."""
    try:
        return read_json(path) if path.is_file() else None
    except (OSError, ValueError):
        return None


def write_unreported(ws: Workspace, study: str, res: dict, started: float) -> Path:
    """Write ``res`` as a study's ``results.json`` between two units of work, marked as not reported: what
    a stop by a signal (or a crash) before the next one leaves for ``--report-only``."""
    path = ws.study_dir(study) / "results.json"
    wall_s = time.monotonic() - started
    return write_json(path, {**res, "stopped": STOPPED_UNREPORTED, "wall_s": wall_s,
                             "run_log": _run_log(_read_prev(path), started, wall_s)})


def finish(ws: Workspace, study, res: dict, started: float | None) -> dict:
    """Write a study's ``results.json``, redraw its figures and write its report; returns ``res``.

    A complete study run again (``tnmjx study all`` passes through the finished ones on its way to the
    next) that finds the same results as the stored ones, apart from its wall time, recomputed nothing:
    the wall time of the run that did the work is kept, in ``results.json`` and the report, and the run
    is not added to the run log.  Otherwise the run log (``run_log``: each run's UTC start and wall time,
    so that a study resumed over several runs can say what it took in all) gains this run, or its entry
    is brought up to date where the run wrote results before (:func:`write_unreported`).  Without
    ``started`` (a report written again) the stored log is kept.
    """
    path = ws.study_dir(study.NAME) / "results.json"
    if started is not None:
        res["wall_s"] = time.monotonic() - started
        prev = _read_prev(path)
        if res.get("complete") and _same_results(prev, res):
            res["wall_s"] = prev.get("wall_s")
            if "run_log" in prev:
                res["run_log"] = prev["run_log"]
            started = None
        else:
            res["run_log"] = _run_log(prev, started, res["wall_s"])
    write_json(path, res)
    study.plot(ws)
    study.report(ws, started)
    return res
