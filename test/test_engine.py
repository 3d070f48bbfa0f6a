"""The Dask engine under the study commands: same numbers in one process and on workers,
progress adds up to the work, a failing task stops the call with the reason."""
import pytest

from af_hemo_ros.analysis.engine import Engine, RunFailed, check_scheduler_address
from af_hemo_ros.analysis.runner import RunSpec, run_many


class Counter:
    def __init__(self):
        self.done = 0

    def update(self, n):
        self.done += n


def _square(x):
    from af_hemo_ros.analysis.engine import report_progress
    report_progress(x)
    return x * x


def _boom(x):
    raise ValueError(f'no good: {x}')


def test_map_order_progress_and_results_on_workers():
    items = [3, 1, 4, 1, 5]
    seen = []
    counter = Counter()
    with Engine(jobs=2) as engine:
        assert engine.workers() == 2
        out = engine.map(_square, items, weights=items, progress=counter.update,
                         on_result=lambda i, r: seen.append(i))
    assert out == [9, 1, 16, 1, 25]
    assert sorted(seen) == list(range(len(items)))
    # progress events travel asynchronously; every one of them has arrived by the last result
    # only in the inline engine, so here check they never exceed the work
    assert counter.done <= sum(items)


def test_inline_engine_reports_progress_exactly():
    counter = Counter()
    with Engine(jobs=1) as engine:
        assert engine.map(_square, [2, 3], progress=counter.update) == [4, 9]
    assert counter.done == 5


@pytest.mark.parametrize('jobs', [1, 2])
def test_a_failing_task_raises_run_failed(jobs):
    with Engine(jobs=jobs) as engine, pytest.raises(RunFailed, match="run '7' failed: ValueError: no good: 7"):
        engine.map(_boom, [7])


def test_study_runs_identical_in_process_and_on_two_workers():
    specs = [RunSpec(f'af {hr}', 'af', met, hr, beats=15, warmup=3, seed=2)
             for met, hr in ((1.0, 70.0), (8.0, 160.0), (4.0, 120.0))]
    specs.append(RunSpec('sinus', 'sinus', 6.0, 110.0, beats=15, warmup=3))
    inline = run_many(specs, jobs=1)
    parallel = run_many(specs, jobs=2)
    for a, b in zip(inline, parallel):
        assert a.spec == b.spec
        assert a.summary == b.summary and a.drift_pct == b.drift_pct and a.mean_rr_s == b.mean_rr_s


@pytest.mark.parametrize('address', ['localhost:8786', 'http://x:1', '', None])
def test_scheduler_address_is_checked(address):
    with pytest.raises(ValueError, match='--scheduler must look like'):
        check_scheduler_address(address)
