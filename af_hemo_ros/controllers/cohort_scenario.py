"""A closed-loop scenario per cohort patient, controlled and uncontrolled, without ROS.

``af-hemo scenario`` runs a real patient node and controller node in lockstep over DDS. For a
cohort that would need a ROS domain per Dask worker and would make the numbers depend on how
busy the machine is. Here each run is a pure function of (patient, scenario): the patient is
the node's own ROS-free :class:`~af_hemo_ros.patient.stream.PatientStream` with the node's
:class:`~af_hemo_ros.patient.setpoints.Setpoints`, and the controller is the same law object the
ROS node holds (controllers/laws.py). The loop plays what the nodes do:

* every ``command_period_s`` of simulation time (the controller's timer), the stream is
  advanced to that time (it computes beats ahead, as in the node, so a command reaches the beat
  after the one being computed), the law sees every beat that ended, and its rate, clamped to
  [min_bpm, max_bpm], is handed to the setpoints as a ``heart_rate_command`` (valid for
  ``heart_rate_command_timeout_s``);
* protocol step i is requested (``set_met(met, ramp_s)``) once the beats reach its start time,
  as the scenario driver does.

What this leaves out: DDS latency and the lockstep's lag on a busy machine (the ROS run's
``max_lag_s``). Each patient uses its own RR seed for both runs (common random numbers).
Score cards: controllers/scorecard.py, as ``af-hemo scenario``.
"""
from __future__ import annotations

import functools
import json
import math
import time
from pathlib import Path
from types import SimpleNamespace

from af_hemo_ros.analysis.cohort import figures
from af_hemo_ros.analysis.cohort.run import run_journaled
from af_hemo_ros.analysis.cohort.store import Journal, write_table
from af_hemo_ros.analysis.engine import Engine, report_progress
from af_hemo_ros.controllers import scorecard
from af_hemo_ros.controllers.laws import (COMMAND_PERIOD_RANGE_S, DEFAULT_COMMAND_PERIOD_S, LAWS,
                                          check_value, clamp)
from af_hemo_ros.controllers.scenario import NO_CONTROLLER, Scenario
from af_hemo_ros.errors import CliError

STREAM_RATE_HZ = 50.0           # the stream's sample grid (its samples are not used here)
PROGRESS_EVERY_BEATS = 100
# scenario patient keys: used here / ignored (they only shape published streams) / refused
PATIENT_KEYS_USED = {'rhythm', 'met', 'resting_heart_rate_bpm', 'rr_block_beats',
                     'heart_rate_command_timeout_s', 'rtol'}
PATIENT_KEYS_IGNORED = {'state_rate_hz', 'sample_rate_hz', 'waveform_chunk_s', 'console'}
LAW_OPTIONS = {'command_period_s', 'min_bpm', 'max_bpm'}
RUNS_FILE = 'scores.parquet'


def check_supported(scenario: Scenario) -> None:
    """CliError unless the scenario can run ROS-free (built-in controller, known patient keys)."""
    if scenario.has_controller and scenario.controller_type not in LAWS:
        raise CliError(f'controller {scenario.controller_type!r}: cohort runs use the ROS-free laws of '
                       f'the built-in controllers ({", ".join(LAWS)}); run a custom controller with '
                       'af-hemo scenario')
    refused = sorted(set(scenario.patient) - PATIENT_KEYS_USED - PATIENT_KEYS_IGNORED)
    if refused:
        raise CliError(f'patient: {", ".join(refused)} cannot be set in a cohort run (each patient '
                       'comes from the cohort file)')
    if scenario.patient.get('rhythm', 'af') not in ('af', 'paced', 'sinus'):
        raise CliError(f'patient: unknown rhythm {scenario.patient.get("rhythm")!r}')
    if scenario.has_controller:
        make_law(scenario.controller_type, scenario.controller_parameters)   # ValueError = bad value


def make_law(ctype: str, parameters: dict):
    """(law, command period [s]) from the scenario's controller parameters."""
    values = dict(parameters)
    period = check_value('command_period_s', values.pop('command_period_s', DEFAULT_COMMAND_PERIOD_S),
                         *COMMAND_PERIOD_RANGE_S, 's')
    try:
        law = LAWS[ctype](**values)
    except ValueError as exc:
        raise ValueError(f'controller {ctype}: {exc}') from None
    return law, period


def _beat(ctx, metrics) -> SimpleNamespace:
    """A BeatMetrics look-alike (as conversion.beat_message builds it): every metric of the
    model's beat, the stream's beat clock and the beat's targets."""
    fields = {k: float(v) for k, v in metrics.to_dict().items()}
    fields.update(t_start_s=ctx.t_start_s, rr_s=ctx.rr_s, beat_index=ctx.beat_index,
                  mean_heart_rate_bpm=ctx.targets.mean_heart_rate_bpm, met=ctx.targets.met,
                  resting_heart_rate_bpm=ctx.targets.resting_heart_rate_bpm, rhythm=ctx.rhythm)
    return SimpleNamespace(**fields)


def closed_loop(task: dict) -> dict:
    """One run of the protocol for one patient; the score-card row."""
    from af_hemo_ros.model import Parameters, Simulator, exercise_heart_rate
    from af_hemo_ros.patient.setpoints import Setpoints
    from af_hemo_ros.patient.stream import NS_PER_S, CompletedBeat, PatientStream

    t0 = time.perf_counter()
    patient = task['patient_options']
    protocol = task['protocol']
    setpoints = Setpoints(patient.get('met', 1.0), task['resting_hr_bpm'], exercise_heart_rate,
                          patient.get('heart_rate_command_timeout_s', 5.0))
    stream = PatientStream(Parameters.from_dict(task['parameters']), setpoints,
                           patient.get('rhythm', 'af'), task['rr_seed'], STREAM_RATE_HZ, STREAM_RATE_HZ,
                           simulator_factory=functools.partial(Simulator, rtol=task['rtol']),
                           rr_block_beats=patient.get('rr_block_beats', 8192), af_cv=task['af_cv'])
    law, period = (make_law(task['controller'], task['controller_parameters'])
                   if task['controlled'] else (None, DEFAULT_COMMAND_PERIOD_S))
    starts, t = [], 0.0
    for step in protocol:
        starts.append(t)
        t += step['duration_s']
    t_total = t
    setpoints.set_met(protocol[0]['met'], protocol[0]['ramp_s'], 0.0)
    beats = scorecard.BeatLog()
    next_step, k, seen_until, commands, incidents, unreported = 1, 0, 0.0, 0, 0, 0
    while seen_until < t_total:
        k += 1
        res = stream.advance(round(k * period * NS_PER_S))
        now = stream.reached_ns / NS_PER_S
        incidents += sum(1 for i in res.incidents if i.kind == 'numerical_error')
        for item in res.items:
            if isinstance(item, CompletedBeat):
                beat = _beat(item.beat, item.metrics)
                beats.append(beat)
                seen_until = beat.t_start_s + beat.rr_s
                unreported += 1
                if law is not None:
                    law.on_beat(beat)
        while next_step < len(protocol) and seen_until >= starts[next_step]:
            setpoints.set_met(protocol[next_step]['met'], protocol[next_step]['ramp_s'], now)
            next_step += 1
        if law is not None:
            rate = law.rate_bpm()
            if rate is not None and math.isfinite(rate):
                setpoints.command(clamp(rate, law.min_bpm, law.max_bpm), now)
                commands += 1
        setpoints.expire_command(now)
        if unreported >= PROGRESS_EVERY_BEATS:
            report_progress(unreported)
            unreported = 0
    report_progress(unreported)
    card = scorecard.score_run(beats.arrays(), protocol, task['pvn_limits_mmhg'], task['skip_s'])
    row = {'patient': task['patient'], 'run': 'controlled' if task['controlled'] else 'uncontrolled',
           'controller': task['controller'] if task['controlled'] else NO_CONTROLLER,
           'resting_hr_bpm': task['resting_hr_bpm'], 'af_cv': task['af_cv'], 'rr_seed': task['rr_seed'],
           'beats': card['beats'], 'duration_s': card['duration_s'],
           'P_pvn_mmhg': card['P_pvn_mmhg'], 'P_pvn_max_beat_mmhg': card['P_pvn_max_beat_mmhg'],
           'MAP_mmhg': card['MAP_mmhg'], 'CO_l_min': card['CO_l_min'],
           'HR_mean_bpm': card['HR_bpm']['mean'], 'HR_sd_bpm': card['HR_bpm']['sd'],
           'HR_min_bpm': card['HR_bpm']['min'], 'HR_max_bpm': card['HR_bpm']['max'],
           'beats_per_min': card['HR_bpm']['beats_per_min']}
    for i, above in enumerate(card['time_above_pvn_limit']):
        tag = f'{above["limit_mmhg"]:g}'.replace('.', 'p')
        row[f'pvn_above_{tag}_s'] = above['seconds']
        row[f'pvn_above_{tag}_pct'] = above['percent']
        if i == 0:
            row['pvn_above_first_limit_pct'] = above['percent']
    row.update({'commands': commands, 'numerical_errors': incidents,
                'steps_json': json.dumps(card['steps']), 'wall_s': time.perf_counter() - t0})
    return row


def scenario_tasks(cohort, scenario: Scenario, rtol) -> list[dict]:
    from af_hemo_ros.model.simulator import DEFAULT_RTOL
    rtol = rtol if rtol is not None else scenario.patient.get('rtol', DEFAULT_RTOL)
    options = {k: v for k, v in scenario.patient.items() if k in PATIENT_KEYS_USED}
    plan = ([True] if scenario.has_controller else []) + [False]
    tasks = []
    for p in cohort.patients:
        params = cohort.parameter_dict(p)
        for controlled in plan:
            label = 'controlled' if controlled else 'uncontrolled'
            tasks.append({'key': f'{p.id} {label}', 'patient': p.id, 'controlled': controlled,
                          'resting_hr_bpm': p.resting_hr_bpm, 'af_cv': p.af_cv, 'rr_seed': p.rr_seed,
                          'parameters': params, 'patient_options': options,
                          'controller': scenario.controller_type,
                          'controller_parameters': scenario.controller_parameters,
                          'protocol': scenario.protocol, 'pvn_limits_mmhg': scenario.pvn_limits_mmhg,
                          'skip_s': scenario.skip_s, 'rtol': rtol})
    return tasks


def scenario_run_info(cohort, scenario: Scenario, tasks) -> dict:
    t = tasks[0]
    return {'protocol': 'scenario', 'cohort_sha256': cohort.digest(), 'scenario': scenario.name,
            'controller': scenario.controller_type, 'controller_parameters': scenario.controller_parameters,
            'patient': t['patient_options'], 'steps': scenario.protocol,
            'pvn_limits_mmhg': scenario.pvn_limits_mmhg, 'skip_s': scenario.skip_s, 'rtol': t['rtol']}


def summary_lines(rows: list[dict]) -> list[str]:
    import numpy as np
    keys = (('P_pvn_mmhg', 'time-averaged P_pvn [mmHg]', 2), ('MAP_mmhg', 'MAP [mmHg]', 1),
            ('CO_l_min', 'CO [l/min]', 2), ('HR_mean_bpm', 'HR mean [bpm]', 1),
            ('pvn_above_first_limit_pct', 'time P_pvn above the first limit [%]', 1))
    labels = [l for l in ('controlled', 'uncontrolled') if any(r['run'] == l for r in rows)]
    lines = ['median [quartiles] across patients: ' + ' | '.join(labels)]
    for key, label, d in keys:
        cells = []
        for l in labels:
            v = np.array([r[key] for r in rows if r['run'] == l], dtype=float)
            q = np.percentile(v, [25, 50, 75])
            cells.append(f'{q[1]:.{d}f} [{q[0]:.{d}f}-{q[2]:.{d}f}]')
        lines.append(f'  {label:<40} ' + '  |  '.join(cells))
    return lines


def run_scenario_cohort(cohort, scenario: Scenario, out_dir: Path, rtol, engine: Engine,
                        quiet: bool = False) -> int:
    tasks = scenario_tasks(cohort, scenario, rtol)
    # a rough beat count for the progress bar: the protocol at the resting rate (+ exercise)
    beats_of = lambda t: int(sum(s['duration_s'] * exercise_hr(t['resting_hr_bpm'], s['met']) / 60.0
                                 for s in t['protocol']))
    t0 = time.perf_counter()
    with Journal(out_dir, scenario_run_info(cohort, scenario, tasks)) as journal, engine:
        workers = engine.workers()
        already = sum(t['key'] in journal.rows for t in tasks)
        rows = run_journaled(tasks, closed_loop, journal, engine, beats_of, quiet, f'cohort {scenario.name}')
    wall = time.perf_counter() - t0
    written = [write_table(rows, out_dir / RUNS_FILE),
               figures.scorecard_distributions(rows, out_dir / 'cohort_scorecards.png',
                                               f'{scenario.name} ({scenario.controller_type})')]
    print(f'scenario {scenario.name}: controller {scenario.controller_type}, {scenario.duration_s:g} s '
          f'per run, {len(cohort.patients)} patients (ROS-free loop, docs/cohorts.md)')
    if 'resting_heart_rate_bpm' in scenario.patient:
        print(f'  (the scenario\'s resting_heart_rate_bpm {scenario.patient["resting_heart_rate_bpm"]:g} '
              'is replaced by each patient\'s own resting rate)')
    for line in summary_lines(rows):
        print(line)
    errors = sum(r['numerical_errors'] for r in rows)
    if errors:
        print(f'note: {errors} numerical-error recoveries in the patient streams (numerical_errors column)')
    print(f'{len(tasks) - already} runs computed' + (f', {already} taken from the journal' if already else '')
          + f' in {wall:.1f} s on {workers} worker(s)')
    print(f'wrote {len(written)} files to {out_dir}')
    return 0


def exercise_hr(resting: float, met: float) -> float:
    from af_hemo_ros.model import exercise_heart_rate
    return exercise_heart_rate(resting, met)
