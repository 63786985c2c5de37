"""Distributed evaluation on Dask: workers simulate, the coordinator writes.

:class:`DaskBackend` connects to the scheduler named in
``EvaluateConfig.scheduler``, or starts a local cluster of
``EvaluateConfig.workers`` single-threaded worker processes bound to
127.0.0.1 (no dashboard).  Each batch (:class:`~tnmjx.evaluate.evaluator.BatchJob`)
is one task; a worker keeps one shape model per shape in a worker plugin
(:class:`ShapeModelPlugin`), so a shape is built once per worker process.
A local cluster's workers share the machine's cores: each worker's C engine
runs at most ``cores // workers`` rollout threads (:func:`local_nthread`)
unless the batch's ``SimConfig.nthread`` says otherwise, so two workers on
two cores start two threads, not four.  A remote worker keeps the default
(all of its machine's cores).
A local cluster also makes Dask's periodic bookkeeping rarer
(:data:`LOCAL_CLUSTER_CONFIG`): with Dask's defaults the event loops, the
profiler and the system and memory monitors of a coordinator and two idle
workers take about a fifth of one core between them, which a 2-core machine
takes from the simulations (``benchmarks/bench_dask_overhead.py``).
Results come back to the coordinating process, which commits each batch to
the store as it completes; workers never touch the store.

Batches are planned by the coordinator exactly as for local evaluation, and
each design's outcome does not depend on its batch (see
:mod:`tnmjx.evaluate.evaluator`), so stored outcomes are identical to a
local evaluation's.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import uuid

from tnmjx.errors import TnmjxError
from tnmjx.evaluate.evaluator import BatchJob, BatchResult, ShapeModelCache, run_batch

PLUGIN_NAME = "tnmjx-shape-models"

try:  # distributed is an optional dependency (the ``dist`` extra)
    from distributed import WorkerPlugin as _WorkerPlugin
except ImportError:  # pragma: no cover - exercised only without distributed
    _WorkerPlugin = object


#: Dask settings a local cluster starts with (a remote cluster keeps its own): its
#: bookkeeping, made rarer.  Without a dashboard nothing reads the profiler or the system
#: monitor; the tick only measures how long the event loop was blocked; the memory monitor
#: checks the workers' memory limits once a second instead of ten times.
LOCAL_CLUSTER_CONFIG = {
    "distributed.admin.tick.interval": "500ms",  # Dask: 20 ms
    "distributed.admin.system-monitor.interval": "2s",  # Dask: 500 ms
    "distributed.worker.profile.enabled": False,  # Dask: sampled every 10 ms
    "distributed.worker.memory.monitor-interval": "1s",  # Dask: 100 ms
}


def local_nthread(workers: int, cores: int | None = None) -> int:
    """C-engine threads per worker of a local cluster: the cores shared out, at least one."""
    cores = cores if cores is not None else (os.cpu_count() or 1)
    return max(1, cores // max(1, workers))


def job_for_worker(job: BatchJob, nthread: int | None) -> BatchJob:
    """``job`` with the worker's thread cap, unless the job asks for a thread count itself."""
    if nthread is None or job.sim.nthread is not None:
        return job
    return dataclasses.replace(job, sim=dataclasses.replace(job.sim, nthread=nthread))


def local_cluster(workers: int):
    """A ``LocalCluster`` of ``workers`` single-threaded worker processes on 127.0.0.1, without a dashboard.

    The scheduler, the nannies and the workers they spawn take
    :data:`LOCAL_CLUSTER_CONFIG` when they are made (a restarted worker too: its nanny
    keeps the configuration it was made with).
    """
    import dask
    from distributed import LocalCluster

    # The scheduler opens an HTTP server (health and metrics routes) even without the
    # dashboard, on port 8787 unless told otherwise: a free port on 127.0.0.1 instead, so a
    # second cluster on the machine neither collides nor warns.
    try:
        with dask.config.set(LOCAL_CLUSTER_CONFIG):
            return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                dashboard_address=None, silence_logs=logging.ERROR,
                                scheduler_kwargs={"dashboard_address": "127.0.0.1:0"})
    except RuntimeError as exc:
        # Most often a script without a main guard: each spawned worker imports the main module,
        # runs the script's top level again and fails there before it can serve.
        raise TnmjxError(
            f"workers: the local Dask cluster's {workers} worker processes did not start "
            f"({exc}). Worker processes are spawned and import the main module, so a script that "
            "evaluates with workers > 1 must do so under `if __name__ == \"__main__\":`"
        ) from exc


class ShapeModelPlugin(_WorkerPlugin):
    """Holds a worker process's :class:`ShapeModelCache` and its C-engine thread cap.

    Args:
        nthread: rollout threads per batch on this worker (None: the machine's cores).
    """

    name = PLUGIN_NAME

    def __init__(self, nthread: int | None = None):
        self.nthread = nthread

    def setup(self, worker) -> None:
        self.cache = ShapeModelCache()


def _run_on_worker(job: BatchJob) -> BatchResult:
    from distributed import get_worker

    worker = get_worker()
    plugin = worker.plugins.get(PLUGIN_NAME)
    cache = plugin.cache if plugin is not None else ShapeModelCache()
    res = run_batch(job_for_worker(job, getattr(plugin, "nthread", None)), cache)
    return BatchResult(res.batch_id, res.records, res.wall_time, str(worker.address))


class DaskBackend:
    """A Dask client for the duration of a ``with`` block.

    Args:
        config: an :class:`~tnmjx.evaluate.evaluator.EvaluateConfig`; its
            ``scheduler`` (an address) or ``workers`` (a local cluster) is used.
    """

    def __init__(self, config):
        self.config = config
        self.cluster = None
        self.client = None

    def __enter__(self) -> DaskBackend:
        try:
            from distributed import Client
        except ImportError:
            raise TnmjxError("distributed evaluation needs dask.distributed (pip install 'tnmjx[dist]')") from None
        if self.config.scheduler is not None:
            try:
                self.client = Client(self.config.scheduler, timeout="30s")
            except OSError as exc:
                raise TnmjxError(f"scheduler: cannot connect to {self.config.scheduler!r}: {exc}") from None
        else:
            self.cluster = local_cluster(self.config.workers)
            self.client = Client(self.cluster)
        nthread = None if self.cluster is None else local_nthread(self.config.workers)
        self.client.register_plugin(ShapeModelPlugin(nthread), name=PLUGIN_NAME)
        return self

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None

    def run(self, jobs: list[BatchJob], commit, stop=None) -> bool:
        """Run ``jobs`` on the cluster; call ``commit(result)`` here, in this process, as each completes.

        No more batches are in flight than the cluster has worker threads (asked again after each
        batch, so workers that join are used), so that when ``stop()`` (asked after each commit)
        says stop, the batches in flight are the ones being simulated: they are waited for and
        committed, and none is started after them.  A budget's stop therefore loses no work; an
        exception (a signal's, or one of ``commit``) releases the batches in flight unfinished.
        Returns True if every job was committed, False if ``stop`` ended the run early.
        """
        from distributed import as_completed

        if self.client is None:
            raise TnmjxError("DaskBackend.run outside its with-block")
        tag = uuid.uuid4().hex[:8]
        queue = list(reversed(jobs))
        futures = []
        running = as_completed()

        def top_up() -> None:
            slots = max(1, sum(self.client.nthreads().values()))
            while queue and running.count() < slots:
                job = queue.pop()
                fut = self.client.submit(_run_on_worker, job, key=f"tnmjx-batch-{tag}-{job.batch_id}", pure=False)
                futures.append(fut)
                running.add(fut)

        stopping = False
        try:
            top_up()
            for fut in running:
                commit(fut.result())
                fut.release()
                if not stopping and queue and stop is not None and stop():
                    stopping = True
                if not stopping:
                    top_up()
        finally:
            for fut in futures:
                fut.release()
        return not queue
