"""Virtual cohorts on Dask: make, the paper protocol per patient, an explicit scheduler, a killed
worker, a killed run that resumes, bad cohort files. Short runs (a few beats) keep this quick;
the numbers are compared bit for bit between the ways of running them."""
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from af_hemo_ros.analysis.cohort.store import JOURNAL_FILE, read_table, same_rows
from af_hemo_ros.cli import main

BEATS = ['--beats', '12', '--warmup', '3']
N_PATIENTS = 4
AF_HEMO = [sys.executable, '-m', 'af_hemo_ros.cli']
DASK_START_TIMEOUT_S = 120      # starting processes on a loaded 2-core machine


@pytest.fixture(scope='module')
def cohort_file(tmp_path_factory):
    path = tmp_path_factory.mktemp('cohort') / 'cohort.yaml'
    assert main(['cohort', 'make', '--patients', str(N_PATIENTS), '--seed', '5', '--out', str(path),
                 '--jobs', '1', '--quiet']) == 0
    return path


@pytest.fixture(scope='module')
def local_run(cohort_file, tmp_path_factory):
    """The cohort on an embedded LocalCluster with 2 workers."""
    out = tmp_path_factory.mktemp('local')
    assert main(['cohort', 'run', str(cohort_file), *BEATS, '--jobs', '2', '--quiet',
                 '--out', str(out)]) == 0
    return out


def test_make_draws_reproducible_screened_patients(cohort_file, tmp_path):
    doc = yaml.safe_load(cohort_file.read_text())
    head, patients = doc['cohort'], doc['patients']
    assert head['n_patients'] == N_PATIENTS == len(patients)
    assert head['draws'] == N_PATIENTS + sum(head['rejected'].values())
    factors = head['population']['factors']
    for p in patients:
        assert set(p['factors']) == set(factors)
        for name, value in p['factors'].items():
            low, high = factors[name]['range']
            assert low <= value <= high
        assert 65.0 <= p['steady_state_1met']['MAP_mmhg'] <= 110.0
        assert 3.0 <= p['steady_state_1met']['CO_l_min'] <= 8.0
    assert len({p['rr_seed'] for p in patients}) == N_PATIENTS
    # same seed, same file, also on 2 workers; another seed, other patients
    again, other = tmp_path / 'again.yaml', tmp_path / 'other.yaml'
    assert main(['cohort', 'make', '--patients', str(N_PATIENTS), '--seed', '5', '--out', str(again),
                 '--jobs', '2', '--quiet']) == 0
    assert again.read_text() == cohort_file.read_text()
    assert main(['cohort', 'make', '--patients', '2', '--seed', '6', '--out', str(other),
                 '--jobs', '1', '--quiet']) == 0
    assert yaml.safe_load(other.read_text())['patients'][0]['factors'] != patients[0]['factors']


def test_screen_redraws_and_reports(tmp_path, capsys):
    """A narrow MAP window rejects candidates: they are redrawn and counted."""
    from af_hemo_ros.analysis.cohort.population import load_population
    pop = load_population().to_dict()
    pop['screen']['MAP_mmhg'] = [85.0, 110.0]
    path = tmp_path / 'pop.yaml'
    path.write_text(yaml.safe_dump(pop))
    out = tmp_path / 'c.yaml'
    assert main(['cohort', 'make', '--patients', '3', '--seed', '1', '--population', str(path),
                 '--out', str(out), '--jobs', '1', '--quiet']) == 0
    doc = yaml.safe_load(out.read_text())
    assert all(p['steady_state_1met']['MAP_mmhg'] >= 85.0 for p in doc['patients'])
    redrawn = doc['cohort']['draws'] - 3
    assert redrawn == sum(doc['cohort']['rejected'].values())
    assert f'({redrawn} redrawn' in capsys.readouterr().out


def test_paper_protocol_end_to_end_on_a_local_cluster(local_run, cohort_file):
    rows = read_table(local_run / 'runs.parquet')
    assert len(rows) == N_PATIENTS * 8
    patients = yaml.safe_load(cohort_file.read_text())['patients']
    by_id = {p['id']: p for p in patients}
    for r in rows:
        rest = by_id[r['patient']]['factors']['resting_hr_bpm']
        gap = -15.0 if r['series'] == 'SHR' else 15.0
        assert r['hr_bpm'] == pytest.approx(rest + gap + {1: 0, 4: 20, 6: 40, 8: 60}[r['met']])
        assert r['rr_seed'] == by_id[r['patient']]['rr_seed']
        assert r['beats'] == 12 and r['mean_CO'] > 0
    vci = read_table(local_run / 'vci.parquet')
    assert len(vci) == N_PATIENTS * 16 * 3
    # the VCI of a patient is analysis/vci.py's, from its own runs
    from af_hemo_ros.analysis.cohort.paper import patient_af
    from af_hemo_ros.analysis.vci import compute_vci
    pid = patients[0]['id']
    expected = compute_vci(patient_af([r for r in rows if r['patient'] == pid]))
    got = {(v['variable'], str(v['grade_met'])): v['vci'] for v in vci if v['patient'] == pid}
    assert all(got[(var, g)] == expected[var][g] for var in expected for g in expected[var]
               if expected[var][g] == expected[var][g])
    for name in ('cohort_vci.png', 'vci_summary.csv', 'vci_summary.md', 'run.json', JOURNAL_FILE):
        assert (local_run / name).stat().st_size > 0


def test_same_numbers_inline_as_on_the_cluster(local_run, cohort_file, tmp_path):
    """One process (--jobs 1) or two workers: identical rows (timings aside)."""
    assert main(['cohort', 'run', str(cohort_file), *BEATS, '--jobs', '1', '--quiet',
                 '--out', str(tmp_path)]) == 0
    assert same_rows(read_table(tmp_path / 'runs.parquet'), read_table(local_run / 'runs.parquet'))


# --- an explicitly started cluster: dask scheduler + 2 dask worker processes on 127.0.0.1 -----
class DaskProcesses:
    def __init__(self, directory: Path, nanny: bool = True):
        self.dir = directory
        self.procs: dict[str, subprocess.Popen] = {}
        self.nanny = nanny
        self.address = None

    def start(self, workers=('w1', 'w2')):
        sched_file = self.dir / 'scheduler.json'
        log = open(self.dir / 'dask.log', 'ab')
        self.procs['scheduler'] = subprocess.Popen(
            [sys.executable, '-m', 'distributed.cli.dask_scheduler', '--host', '127.0.0.1',
             '--port', '0', '--no-dashboard', '--scheduler-file', str(sched_file)],
            stdout=log, stderr=log, cwd=self.dir)
        from distributed import Client
        self.wait_for_file(sched_file)
        self.address = json.loads(sched_file.read_text())['address']
        for name in workers:
            self.procs[name] = subprocess.Popen(
                [sys.executable, '-m', 'distributed.cli.dask_worker', self.address, '--name', name,
                 '--nthreads', '1', '--host', '127.0.0.1', '--no-dashboard',
                 '--nanny' if self.nanny else '--no-nanny', '--local-directory', str(self.dir)],
                stdout=log, stderr=log, cwd=self.dir)
        with Client(self.address, timeout=DASK_START_TIMEOUT_S) as client:
            client.wait_for_workers(len(workers), timeout=DASK_START_TIMEOUT_S)
        return self

    def wait_for_file(self, path: Path):
        import time
        deadline = time.monotonic() + DASK_START_TIMEOUT_S
        while not (path.exists() and path.stat().st_size > 0):
            assert self.procs['scheduler'].poll() is None, 'dask scheduler exited'
            assert time.monotonic() < deadline, 'dask scheduler did not start'
            time.sleep(0.05)   # polling a file the scheduler writes (not a stand-in for sync)

    def stop(self):
        for name, proc in reversed(list(self.procs.items())):
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
        for proc in self.procs.values():
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


@pytest.fixture()
def dask_cluster(tmp_path):
    cluster = DaskProcesses(tmp_path)
    try:
        yield cluster.start()
    finally:
        cluster.stop()


def test_explicit_scheduler_gives_identical_results(dask_cluster, local_run, cohort_file, tmp_path):
    out = tmp_path / 'out'
    assert main(['cohort', 'run', str(cohort_file), *BEATS, '--scheduler', dask_cluster.address,
                 '--quiet', '--out', str(out)]) == 0
    assert same_rows(read_table(out / 'runs.parquet'), read_table(local_run / 'runs.parquet'))
    assert same_rows(read_table(out / 'vci.parquet'), read_table(local_run / 'vci.parquet'))


def test_a_killed_worker_does_not_stop_the_cohort(local_run, cohort_file, tmp_path):
    """SIGKILL a worker (no nanny to restart it) while it runs a task: the other one finishes."""
    import time
    from distributed import Client
    cluster = DaskProcesses(tmp_path, nanny=False)
    run = None
    try:
        cluster.start()
        out = tmp_path / 'out'
        run = subprocess.Popen(AF_HEMO + ['cohort', 'run', str(cohort_file), '--beats', '60',
                                          '--warmup', '3', '--scheduler', cluster.address,
                                          '--quiet', '--out', str(out)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        with Client(cluster.address, timeout=DASK_START_TIMEOUT_S) as client:
            victim = {info['name']: addr for addr, info in client.scheduler_info(n_workers=-1)['workers'].items()}['w1']
            deadline = time.monotonic() + DASK_START_TIMEOUT_S
            while not client.processing(workers=[victim]).get(victim):
                assert run.poll() is None, run.communicate()
                assert time.monotonic() < deadline, 'w1 never got a task'
                time.sleep(0.02)   # polling the scheduler's state
            cluster.procs['w1'].kill()
            cluster.procs['w1'].wait()
        stdout, stderr = run.communicate(timeout=600)
        assert run.returncode == 0, stderr.decode()
        rows = read_table(out / 'runs.parquet')
        assert len(rows) == N_PATIENTS * 8
        # same numbers as a run that lost nothing (60 beats: its own reference, computed inline)
        ref = tmp_path / 'ref'
        assert main(['cohort', 'run', str(cohort_file), '--beats', '60', '--warmup', '3',
                     '--jobs', '1', '--quiet', '--out', str(ref)]) == 0
        assert same_rows(rows, read_table(ref / 'runs.parquet'))
    finally:
        if run is not None and run.poll() is None:
            run.kill()
            run.wait()
        cluster.stop()


def test_a_killed_run_resumes_without_recomputing(local_run, cohort_file, tmp_path):
    """SIGKILL the command after some runs are in its journal; the rerun does only the rest."""
    import time
    out = tmp_path / 'out'
    run = subprocess.Popen(AF_HEMO + ['cohort', 'run', str(cohort_file), *BEATS, '--jobs', '1',
                                      '--quiet', '--out', str(out)],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    journal = out / JOURNAL_FILE
    try:
        deadline = time.monotonic() + 600
        while not (journal.exists() and journal.read_bytes().count(b'\n') >= 9):
            assert run.poll() is None, run.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.02)   # polling the journal the run appends to
        run.send_signal(signal.SIGKILL)
        run.wait()
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()
    done = journal.read_bytes().count(b'\n')
    assert 9 <= done < N_PATIENTS * 8
    with open(journal, 'ab') as f:
        f.write(b'{"key": "cut sh')            # a line cut short by the kill
    result = subprocess.run(AF_HEMO + ['cohort', 'run', str(cohort_file), *BEATS, '--jobs', '1',
                                       '--quiet', '--out', str(out)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert f'{N_PATIENTS * 8 - done} runs computed, {done} taken from the journal' in result.stdout
    assert same_rows(read_table(out / 'runs.parquet'), read_table(local_run / 'runs.parquet'))
    # another protocol into the same directory is refused
    assert main(['cohort', 'run', str(cohort_file), '--beats', '13', '--warmup', '3', '--jobs', '1',
                 '--quiet', '--out', str(out)]) == 2


# --- bad input: one line, exit 2 --------------------------------------------------------------
def _edit(doc, path, change):
    doc = json.loads(json.dumps(doc))
    change(doc)
    path.write_text(yaml.safe_dump(doc))
    return path


BAD_COHORTS = {
    'unknown key': (lambda d: d['cohort'].update(colour='blue'), 'unknown key(s) colour'),
    'negative N': (lambda d: d['cohort'].update(n_patients=-3), 'n_patients must be a positive integer'),
    'impossible range': (lambda d: d['cohort']['population']['factors']['af_cv'].update(range=[0.3, 0.2]),
                         'is impossible'),
    'range without probability': (
        lambda d: d['cohort']['population']['factors']['resting_hr_bpm'].update(range=[160.0, 170.0]),
        'is impossible for its normal distribution'),
    'patient outside range': (lambda d: d['patients'][0]['factors'].update(resting_hr_bpm=20.0),
                              'outside its range'),
    'count mismatch': (lambda d: d['patients'].pop(), 'n_patients is 4 but the file lists 3'),
    'unknown patient key': (lambda d: d['patients'][1].update(weight=70), 'unknown key(s) weight'),
}


@pytest.mark.parametrize('case', sorted(BAD_COHORTS))
def test_bad_cohort_file_one_line_exit_2(case, cohort_file, tmp_path, capsys):
    change, message = BAD_COHORTS[case]
    bad = _edit(yaml.safe_load(cohort_file.read_text()), tmp_path / 'bad.yaml', change)
    out = tmp_path / 'never'
    assert main(['cohort', 'run', str(bad), *BEATS, '--jobs', '1', '--out', str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count('\n') == 1, err
    assert not out.exists()


@pytest.mark.parametrize('argv, message', [
    (['cohort', 'make', '--patients', '-3', '--out', '{tmp}/c.yaml'], '--patients must be an integer'),
    (['cohort', 'make', '--patients', '2', '--out', '{tmp}/nodir/c.yaml'], 'does not exist'),
    (['cohort', 'make', '--patients', '2', '--population', '{tmp}/missing.yaml', '--out', '{tmp}/c.yaml'],
     'population file not found'),
    (['cohort', 'run', '{tmp}/missing.yaml', '--out', '{tmp}/o'], 'cohort file not found'),
    (['cohort', 'run', '{cohort}', '--scheduler', 'localhost:8786', '--out', '{tmp}/o'], '--scheduler must look like'),
    (['cohort', 'run', '{cohort}', '--protocol', '{tmp}/missing.yaml', '--out', '{tmp}/o'], 'scenario file not found'),
    (['cohort', 'run', '{cohort}', '--beats', '0', '--out', '{tmp}/o'], 'beats must be'),
])
def test_bad_arguments_one_line_exit_2(argv, message, cohort_file, tmp_path, capsys):
    argv = [a.replace('{tmp}', str(tmp_path)).replace('{cohort}', str(cohort_file)) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count('\n') == 1, err
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_bad_population_file(tmp_path, capsys):
    from af_hemo_ros.analysis.cohort.population import load_population
    pop = load_population().to_dict()
    pop['factors']['E_lv_max_scale']['parameters'] = ['E_lv_maximum']
    path = tmp_path / 'pop.yaml'
    path.write_text(yaml.safe_dump(pop))
    assert main(['cohort', 'make', '--patients', '2', '--population', str(path),
                 '--out', str(tmp_path / 'c.yaml')]) == 2
    err = capsys.readouterr().err
    assert 'unknown model parameter(s) E_lv_maximum' in err and err.count('\n') == 1


# --- a closed-loop scenario per patient (ROS-free loop) -----------------------------------------
SCENARIO = {
    'name': 'short_climb', 'seed': 1,
    'patient': {'rhythm': 'af', 'resting_heart_rate_bpm': 100},
    'controller': {'type': 'pvn_pi', 'parameters': {'pvn_limit_mmhg': 11.0, 'max_backoff_bpm': 60.0}},
    'protocol': [{'met': 1, 'duration_s': 10}, {'met': 8, 'duration_s': 30, 'ramp_s': 5}],
    'score': {'pvn_limits_mmhg': [11.0], 'skip_s': 2},
}


def test_scenario_per_patient_controlled_vs_uncontrolled(cohort_file, tmp_path, capsys):
    scenario = tmp_path / 'short.yaml'
    scenario.write_text(yaml.safe_dump(SCENARIO))
    out = tmp_path / 'out'
    assert main(['cohort', 'run', str(cohort_file), '--protocol', str(scenario), '--jobs', '2',
                 '--quiet', '--out', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'controlled | uncontrolled' in text and '8 runs computed' in text
    rows = read_table(out / 'scores.parquet')
    assert sorted((r['patient'], r['run']) for r in rows) == sorted(
        (f'p{i:04d}', run) for i in range(N_PATIENTS) for run in ('controlled', 'uncontrolled'))
    by = {(r['patient'], r['run']): r for r in rows}
    for i in range(N_PATIENTS):
        c, u = by[(f'p{i:04d}', 'controlled')], by[(f'p{i:04d}', 'uncontrolled')]
        assert c['commands'] > 0 and u['commands'] == 0
        # holding P_pvn at 11 mmHg at 8 METs: the controller cuts the rate below the exercise rule
        assert c['HR_mean_bpm'] < u['HR_mean_bpm']
    assert (out / 'cohort_scorecards.png').stat().st_size > 0
    # the same task in this process gives the same row (timings aside)
    from af_hemo_ros.analysis.cohort.patients import load_cohort
    from af_hemo_ros.controllers.cohort_scenario import closed_loop, scenario_tasks
    from af_hemo_ros.controllers.scenario import load_scenario
    task = scenario_tasks(load_cohort(cohort_file), load_scenario(scenario), None)[0]
    assert same_rows([closed_loop(task)], [by[(task['patient'], 'controlled')]])


@pytest.mark.parametrize('change, message', [
    (lambda s: s['controller'].update(type='collections:OrderedDict'), 'ROS-free laws of the built-in'),
    (lambda s: s['patient'].update(parameters_file='x.yaml'), 'parameters_file cannot be set'),
    (lambda s: s['controller']['parameters'].update(kp_bpm_per_mmhg=-1), 'kp_bpm_per_mmhg must be in'),
    (lambda s: s['controller']['parameters'].update(gain=1), 'unknown parameter(s) gain'),
])
def test_unsupported_scenario_one_line_exit_2(change, message, cohort_file, tmp_path, capsys):
    doc = json.loads(json.dumps(SCENARIO))
    change(doc)
    scenario = tmp_path / 'bad.yaml'
    scenario.write_text(yaml.safe_dump(doc))
    assert main(['cohort', 'run', str(cohort_file), '--protocol', str(scenario), '--jobs', '1',
                 '--out', str(tmp_path / 'never')]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count('\n') == 1, err
    assert not (tmp_path / 'never').exists()
