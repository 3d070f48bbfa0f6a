"""The parallel engine of the analysis commands (study, sensitivity, cohorts): Dask distributed.

    with Engine(jobs=4) as engine:                       # embedded LocalCluster, 4 processes
        results = engine.map(run_one_task, items, weights=beats, progress=bar.update)
    with Engine(scheduler='tcp://10.0.0.5:8786') as engine:   # an existing Dask cluster
        ...

* ``scheduler=None, jobs=1``: tasks run one after another in this process (no cluster to start).
* ``scheduler=None, jobs=N > 1``: a ``distributed.LocalCluster`` of N worker processes, one
  thread each (the model is numba code that holds the GIL between kernels), bound to
  127.0.0.1, no dashboard, logs at ERROR. It is closed when the ``with`` block ends.
* ``scheduler='tcp://HOST:PORT'``: a client of an existing cluster (``dask scheduler`` and
  ``dask worker`` processes, which must have this package installed); nothing is started or
  stopped there.

Tasks are submitted heaviest first (``weights``) so the long runs do not end up alone at the
end; results come back in the order of ``items``. A task is a pure function of its item, so
where it ran never changes its result: the numbers are identical on 1 or N workers, locally or
on a cluster. If a worker dies, the scheduler gives its tasks to the others (up to Dask's
``allowed-failures``); a task that raises stops the whole call with :class:`RunFailed`.

Progress: a task may call :func:`report_progress` (e.g. every 250 beats); inside a Dask worker
this sends a ``log_event`` on a topic private to this call, which the client forwards to the
``progress`` callback. Beats of a task re-run after a worker died are counted again, so the bar
can reach 100 % a little early in that case (it never passes it).
"""
from __future__ import annotations

import contextlib
import logging
import threading
import uuid
from typing import Callable, Iterable, Sequence

from af_hemo_ros.errors import CliError

PROGRESS_TOPIC_PREFIX = 'af-hemo-progress-'
LOG_LEVEL = logging.ERROR                # Dask's own log lines: errors only
CONNECT_TIMEOUT_S = 30                   # reaching an external scheduler


class RunFailed(RuntimeError):
    """A task failed (message says which and why)."""


class SchedulerUnreachable(CliError):
    """--scheduler names no reachable Dask scheduler (one line, exit 2)."""


# --- inside a task ----------------------------------------------------------------------------
_local = threading.local()


def report_progress(n: int) -> None:
    """Tell the caller that ``n`` more units (beats) of the current task are done."""
    sink = getattr(_local, 'sink', None)
    if sink is not None:
        sink(int(n))


def _run_task(fn, item, topic):
    """Wrapper executed on the worker: routes report_progress to a log_event of ``topic``."""
    if topic is None:
        return fn(item)
    from distributed import get_worker
    worker = get_worker()
    _local.sink = lambda n: worker.log_event(topic, n)
    try:
        return fn(item)
    finally:
        _local.sink = None


# --- the engine -------------------------------------------------------------------------------
def quiet_dask_logs() -> None:
    for name in ('distributed', 'dask', 'tornado', 'bokeh'):
        logging.getLogger(name).setLevel(LOG_LEVEL)


class Engine:
    """Runs independent tasks on this process, a LocalCluster or an existing Dask cluster."""

    def __init__(self, jobs: int = 1, scheduler: str | None = None):
        if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
            raise ValueError(f'jobs must be a positive integer, got {jobs!r}')
        if scheduler is not None:
            check_scheduler_address(scheduler)
        self.jobs = jobs
        self.scheduler = scheduler
        self.client = None
        self._cluster = None
        self._tracker_was_running = True

    @property
    def inline(self) -> bool:
        return self.scheduler is None and self.jobs == 1

    def __enter__(self) -> 'Engine':
        if self.inline:
            return self
        quiet_dask_logs()
        import dask
        from distributed import Client, LocalCluster
        self._tracker_was_running = _resource_tracker_pid() is not None
        dask.config.set({'distributed.scheduler.work-stealing': True,
                         'distributed.admin.system-monitor.gil.enabled': False,
                         'logging.distributed': 'error'})
        try:
            if self.scheduler is None:
                self._cluster = LocalCluster(
                    n_workers=self.jobs, threads_per_worker=1, processes=True,
                    host='127.0.0.1', dashboard_address='127.0.0.1:0', silence_logs=LOG_LEVEL,
                    worker_dashboard_address='127.0.0.1:0')
                self.client = Client(self._cluster)
            else:
                self.client = Client(self.scheduler, timeout=CONNECT_TIMEOUT_S)
                try:   # tasks sent to a cluster without workers would wait forever
                    self.client.wait_for_workers(1, timeout=CONNECT_TIMEOUT_S)
                except TimeoutError:
                    self.close()
                    raise SchedulerUnreachable(f'the Dask scheduler {self.scheduler} has no workers '
                                               f'(waited {CONNECT_TIMEOUT_S} s)') from None
        except OSError as exc:
            self.close()
            raise SchedulerUnreachable(f'cannot reach the Dask scheduler {self.scheduler}: {exc}') from None
        except Exception:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self.client is not None:
            with contextlib.suppress(Exception):
                self.client.close()
            self.client = None
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()
            self._cluster = None
            if not self._tracker_was_running:
                _stop_resource_tracker()

    def workers(self) -> int:
        """Number of workers (1 inline)."""
        if self.inline:
            return 1
        return len(self.client.scheduler_info(n_workers=-1)['workers'])

    def map(self, fn: Callable, items: Sequence, *, weights: Sequence[float] | None = None,
            progress: Callable[[int], None] | None = None,
            on_result: Callable[[int, object], None] | None = None,
            name: Callable[[object], str] = str) -> list:
        """``[fn(item) for item in items]``, in parallel; heaviest items (``weights``) first.

        ``on_result(index, result)`` is called in this process as each task finishes (in
        completion order), e.g. to save it at once. ``name(item)`` labels a failed task.
        """
        items = list(items)
        order = _heaviest_first(items, weights)
        results: list = [None] * len(items)
        if not items:
            return results
        if self.inline:
            _local.sink = progress
            try:
                for i in order:
                    try:
                        results[i] = fn(items[i])
                    except Exception as exc:
                        raise RunFailed(f'run {name(items[i])!r} failed: {type(exc).__name__}: {exc}') from exc
                    if on_result is not None:
                        on_result(i, results[i])
            finally:
                _local.sink = None
            return results
        return self._map_distributed(fn, items, order, progress, on_result, name, results)

    def _map_distributed(self, fn, items, order, progress, on_result, name, results) -> list:
        from distributed import as_completed
        client = self.client
        topic = None
        if progress is not None:
            topic = PROGRESS_TOPIC_PREFIX + uuid.uuid4().hex
            client.subscribe_topic(topic, lambda event: progress(int(event[1])))
        batch = uuid.uuid4().hex[:8]
        futures = {}
        try:
            for rank, i in enumerate(order):
                # priority: Dask starts higher numbers first -> the heaviest first
                fut = client.submit(_run_task, fn, items[i], topic, key=f'af-hemo-{batch}-{i}',
                                    pure=False, priority=len(order) - rank, retries=0)
                futures[fut] = i
            for fut in as_completed(list(futures)):
                i = futures[fut]
                if fut.status == 'error':
                    exc = fut.exception()
                    raise RunFailed(f'run {name(items[i])!r} failed: {type(exc).__name__}: {exc}')
                results[i] = fut.result()
                if on_result is not None:
                    on_result(i, results[i])
                fut.release()
        finally:
            for fut in futures:
                if fut.status == 'pending':
                    fut.cancel()
            if topic is not None:
                with contextlib.suppress(Exception):
                    client.unsubscribe_topic(topic)
        return results


def _resource_tracker_pid():
    from multiprocessing import resource_tracker
    return getattr(resource_tracker._resource_tracker, '_pid', None)


def _stop_resource_tracker() -> None:
    """Stop the multiprocessing resource tracker the LocalCluster's spawned workers started,
    so that no helper process outlives the engine (it is restarted on demand if needed)."""
    from multiprocessing import resource_tracker
    with contextlib.suppress(Exception):
        resource_tracker._resource_tracker._stop()


def _heaviest_first(items: list, weights: Iterable[float] | None) -> list[int]:
    if weights is None:
        return list(range(len(items)))
    w = list(weights)
    if len(w) != len(items):
        raise ValueError('weights must have one value per item')
    return sorted(range(len(items)), key=lambda i: -w[i])


def check_scheduler_address(address) -> str:
    """'tcp://HOST:PORT' (also tls:// and inproc://); ValueError otherwise."""
    if not isinstance(address, str) or '://' not in address:
        raise ValueError(f'--scheduler must look like tcp://HOST:8786, got {address!r}')
    proto, _, rest = address.partition('://')
    if proto not in ('tcp', 'tls', 'ucx', 'inproc') or not rest:
        raise ValueError(f'--scheduler must look like tcp://HOST:8786, got {address!r}')
    return address


def add_engine_arguments(parser, jobs_help: str = 'worker processes of the embedded Dask '
                         'cluster (default: number of CPUs; 1 = run in this process)') -> None:
    parser.add_argument('--jobs', type=int, default=None, help=jobs_help)
    parser.add_argument('--scheduler', default=None, metavar='tcp://HOST:8786',
                        help='run on this existing Dask scheduler instead of an embedded '
                             'cluster (--jobs is then ignored)')
