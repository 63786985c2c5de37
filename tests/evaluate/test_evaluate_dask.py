"""Local, 2-worker Dask and resumed evaluations store identical outcomes (real simulator, short mission)."""

import distributed  # noqa: F401 - the dist extra, installed by the test command: a missing one fails
import pytest
from _evaluate_helpers import SHORT, LoggingSimulator, aiming_variants

from tnmjx.evaluate import OUTCOME_NAMES, EvaluateConfig, Store, evaluate
from tnmjx.evaluate.store import INPUT_COLUMNS

COLUMNS = ("key", *(n for n, _ in INPUT_COLUMNS), *OUTCOME_NAMES)


def _stored(st: Store) -> dict:
    return {r["key"]: r for r in st.rows(COLUMNS)}


def _same(a: dict, b: dict) -> bool:
    """Equal rows, NaN equal to NaN, bit for bit otherwise."""
    if a.keys() != b.keys():
        return False
    for k in a:
        for c in COLUMNS:
            x, y = a[k][c], b[k][c]
            if isinstance(x, float) and x != x:
                if not (isinstance(y, float) and y != y):
                    return False
            elif x != y or type(x) is not type(y):
                return False
    return True


def test_local_dask_and_resumed_are_identical(tmp_path):
    designs = aiming_variants(8, start=3)
    local_cfg = EvaluateConfig(sim=SHORT, max_batch=4)
    with Store(tmp_path / "local.db") as st:
        local = evaluate(designs, config=local_cfg, store=st)
        local_rows = _stored(st)
    assert local.simulated == 8

    # resumed: half the designs first (other batch compositions), then all
    with Store(tmp_path / "resumed.db") as st:
        evaluate(designs[1::2], config=local_cfg, store=st)
        resumed = evaluate(designs, config=local_cfg, store=st)
        resumed_rows = _stored(st)
    assert resumed.simulated == 4 and resumed.cached.sum() == 4

    dask_cfg = EvaluateConfig(sim=SHORT, max_batch=4, workers=2)
    with Store(tmp_path / "dask.db") as st:
        dask = evaluate(designs, config=dask_cfg, store=st)
        dask_rows = _stored(st)
        workers = {b["worker"] for b in st.batches()}
    assert dask.simulated == 8
    assert all(w.startswith("tcp://127.0.0.1:") for w in workers), workers

    assert _same(local_rows, dask_rows)
    assert _same(local_rows, resumed_rows)
    for res in (dask, resumed):
        assert res.keys == local.keys
        assert (res.objective == local.objective).all() and (res.fuel == local.fuel).all()
        assert (res.failure == local.failure).all()


def test_local_cluster_serves_http_on_a_free_loopback_port():
    """The scheduler's HTTP server (no dashboard) binds 127.0.0.1 on a free port, not the default 8787."""
    import socket
    import warnings

    from tnmjx.evaluate.dask_backend import DaskBackend

    held = socket.socket()
    try:
        held.bind(("127.0.0.1", 8787))
    except OSError:
        held.close()
        held = None  # 8787 is taken already: the same situation the test sets up
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with DaskBackend(EvaluateConfig(sim=SHORT, workers=1)) as backend:
                http = backend.cluster.scheduler.http_server
                assert http.address == "127.0.0.1" and http.port != 8787
        assert not [w for w in caught if "already in use" in str(w.message)]
    finally:
        if held is not None:
            held.close()


def test_local_workers_share_the_cores():
    """A local cluster's workers cap their rollout threads at cores // workers; a job's own count wins."""
    import dataclasses
    import os

    from tnmjx.design import baseline
    from tnmjx.design.scenario import reference_scenario
    from tnmjx.evaluate.dask_backend import PLUGIN_NAME, DaskBackend, job_for_worker, local_nthread
    from tnmjx.evaluate.evaluator import BatchJob

    assert [local_nthread(w, cores=2) for w in (1, 2, 3)] == [2, 1, 1]
    assert local_nthread(4, cores=16) == 4

    b = baseline()
    job = BatchJob(0, b.shape, 1, (b,), reference_scenario(), dataclasses.replace(SHORT, nthread=None))
    assert job_for_worker(job, 3).sim.nthread == 3
    assert job_for_worker(job, None).sim.nthread is None
    own = dataclasses.replace(job, sim=SHORT)  # SHORT asks for one thread itself
    assert job_for_worker(own, 3).sim.nthread == 1

    with DaskBackend(EvaluateConfig(sim=SHORT, workers=2)) as backend:
        caps = backend.client.run(lambda dask_worker: dask_worker.plugins[PLUGIN_NAME].nthread)
    assert set(caps.values()) == {local_nthread(2, os.cpu_count())}


def test_local_cluster_keeps_its_bookkeeping_rare_and_leaves_the_callers_config():
    """Scheduler, workers and nannies start with LOCAL_CLUSTER_CONFIG; the caller's Dask config is untouched."""
    import dask

    from tnmjx.evaluate.dask_backend import LOCAL_CLUSTER_CONFIG, DaskBackend

    keys = tuple(LOCAL_CLUSTER_CONFIG)
    before = {k: dask.config.get(k) for k in keys}
    assert before != LOCAL_CLUSTER_CONFIG  # otherwise the test could not tell
    with DaskBackend(EvaluateConfig(sim=SHORT, workers=2)) as backend:
        assert {k: dask.config.get(k) for k in keys} == before
        scheduler = backend.cluster.scheduler
        assert scheduler._tick_interval == 0.5
        assert scheduler.periodic_callbacks["monitor"].callback_time == 2000

        def seen(dask_worker):
            return ({k: dask.config.get(k) for k in keys}, dask_worker._tick_interval,
                    "profile" in dask_worker.periodic_callbacks,
                    dask_worker.periodic_callbacks["memory_monitor"].callback_time,
                    dask_worker.periodic_callbacks["monitor"].callback_time)

        workers = backend.client.run(seen)
        nannies = backend.client.run(lambda dask_worker: dask_worker.memory_manager.memory_monitor_interval,
                                     nanny=True)
    assert len(workers) == 2
    for cfg, tick, profiling, memory_ms, system_ms in workers.values():
        assert cfg == LOCAL_CLUSTER_CONFIG
        assert tick == 0.5 and not profiling
        assert memory_ms == 1000 and system_ms == 2000
    assert set(nannies.values()) == {1.0}


def test_a_script_without_a_main_guard_is_told_why_workers_fail(tmp_path):
    """Spawned workers re-run an unguarded script's top level; the error says so instead of 'Nanny failed'."""
    import subprocess
    import sys
    from pathlib import Path

    helpers = Path(__file__).resolve().parent
    script = tmp_path / "unguarded.py"
    script.write_text(
        "import sys\n"
        f"sys.path.insert(0, {str(helpers)!r})\n"
        "from _evaluate_helpers import SHORT, LoggingSimulator, aiming_variants\n"
        "from tnmjx.evaluate import EvaluateConfig, evaluate\n"
        "evaluate(aiming_variants(1), config=EvaluateConfig(sim=SHORT, workers=2))\n"
    )
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode != 0
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("tnmjx.errors.") and "workers" in last and "__name__ == \"__main__\"" in last, last


def test_a_spent_budget_waits_for_the_batches_in_flight_and_starts_no_more(tmp_path):
    """Stopped by the budget, a 2-worker evaluation stores every batch a worker started: no work is lost."""
    from tnmjx.errors import BudgetExhausted

    b = aiming_variants(1)[0]
    # four net shapes, two designs each: four batches for two workers
    designs = [b.replace(combination=c, dx_1=0.1 * i) for i, c in enumerate((1, 1, 2, 2, 3, 3, 4, 4))]
    log = tmp_path / "started.txt"
    cfg = EvaluateConfig(sim=SHORT, max_batch=2, workers=2)
    with pytest.raises(BudgetExhausted):
        evaluate(designs, config=cfg, store=tmp_path / "s.db", simulate_fn=LoggingSimulator(log), stop=lambda: True)
    started = log.read_text().split()
    with Store(tmp_path / "s.db") as st:
        stored, batches = len(st), st.batches()
    # both workers' first batches were in flight at the first commit: both are stored, and no third was started
    assert len(batches) == len(started) == 2, (started, batches)
    assert stored == sum(int(n) for n in started) == 4
    assert len({bt["worker"] for bt in batches}) == 2
