"""Record the paper's exercise protocol live from the node and check its VCIs against `af-hemo study`.

    .venv/bin/python examples/record_protocol.py [--beats 1000] [--warmup 50] [--seed 1]
                                                 [--rtol 1e-3] [--rtf 100] [--jobs J] [--out ./protocol_run]

What it does
1. Starts the virtual_patient node in this process (AF, ``--rtf`` times faster than real time,
   integrator tolerance ``rtol`` = the study's), recording from its first sample (``record``).
2. Walks the protocol: resting HR 70 bpm (SHR) at 1 -> 4 -> 6 -> 8 METs, then resting HR
   100 bpm (HHR) at 1 -> 4 -> 6 -> 8 METs. Each level is ONE ``set_parameters`` call
   (``met``, ``resting_heart_rate_bpm``, ``seed`` = the study's seed, ``rr_block_beats`` =
   warm-up + beats): from the next beat on, the node draws exactly the RR series the study draws
   for that run (same seed, one FFT block of the run's length). It stays exactly warm-up + beats
   beats at the level (``node.stream.hold_before_beat`` holds the stream at the level's last
   boundary until the next call is made, so the run is reproducible to the digit), then stops
   the recording (``~/stop_recording``).
3. Analyses the bag like ``af-hemo analyze BAG --skip-beats WARMUP --max-beats BEATS``.
4. Runs the study's 8 AF runs (``af-hemo study`` code: same seed, warm-up, beats and rtol) and
   prints, per variable and grade, the study's VCI, the recording's and the difference; the
   max / median |dVCI| and the number of equal relevance marks (VCI >= 1.15 or <= 0.85); per level the
   recorded vs the study's mean heart rate and the largest RR difference (0 when the sequences
   are identical).

What is left between the two: the study starts every run at the steady state for constant RR
at the run's rate; the node goes on from the previous level's last beat (the first level: from
its own steady state). After the warm-up beats the per-beat values still differ at the level of
the integrator tolerance (two adaptive integrations from different states), which the VCIs,
ratios of small differences, amplify somewhat. Measured figures: docs/recording.md.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from af_hemo_ros.analysis.analyze import analyse, read_beats
from af_hemo_ros.ros.node import VirtualPatientNode
from af_hemo_ros.ros.spin import SignalStop
from af_hemo_ros.analysis.protocol import DEFAULT_SEED, protocol_specs
from af_hemo_ros.analysis.results_io import write_json
from af_hemo_ros.analysis.runner import (DEFAULT_WARMUP_BEATS, STUDY_RTOL, check_beats, check_jobs, check_rtol,
                                      check_seed, default_jobs, rr_series_for, run_many)
from af_hemo_ros.analysis.variables import BY_KEY, EXERCISE_GRADES, MET_LEVELS, RESULT_KEYS
from af_hemo_ros.analysis.vci import RELEVANT_HIGH, RELEVANT_LOW, amplification, compute_vci, is_relevant

SERIES_HR = (('SHR', 70.0), ('HHR', 100.0))    # resting heart rates of the paper's two AF series
DEFAULT_BEATS = 1000


def spin_once(executor, stop: SignalStop | None) -> None:
    """One executor step; Ctrl-C (seen as a flag, never raised inside rclpy) ends the run."""
    if stop is not None and stop.requested:
        raise KeyboardInterrupt
    executor.spin_once(timeout_sec=0.01)


def call(executor, client, request, timeout_s=10.0, stop=None):
    if not client.wait_for_service(timeout_sec=timeout_s):
        raise RuntimeError(f'service {client.srv_name} not available')
    future = client.call_async(request)
    deadline = time.monotonic() + timeout_s
    while not future.done() and time.monotonic() < deadline:
        spin_once(executor, stop)
    if not future.done():
        raise RuntimeError(f'service {client.srv_name} did not answer')
    return future.result()


def protocol_levels():
    """(series, resting HR, MET) in the order the protocol walks them."""
    return [(label, hr, float(met)) for label, hr in SERIES_HR for met in MET_LEVELS]


def record_protocol(bag_dir: Path, beats: int, warmup: int, seed: int, rtol: float, rtf: float,
                    quiet: bool = False, stop: SignalStop | None = None) -> tuple[str, list[int]]:
    """Drive the node through the protocol while it records.

    Returns the bag directory and the beat_index of the first beat of every level. With
    ``stop`` (an installed SignalStop), Ctrl-C raises KeyboardInterrupt between executor steps,
    after which the recording is finished (the node is closed) on the way out."""
    run_beats = warmup + beats
    context = rclpy.Context()
    rclpy.init(context=context)
    node = VirtualPatientNode(context=context, parameter_overrides=[
        Parameter('rhythm', value='af'), Parameter('seed', value=seed),
        Parameter('rr_block_beats', value=run_beats), Parameter('rtol', value=rtol),
        Parameter('met', value=1.0), Parameter('resting_heart_rate_bpm', value=SERIES_HR[0][1]),
        Parameter('real_time_factor', value=rtf), Parameter('recording_dir', value=str(bag_dir)),
        Parameter('record', value=True)])
    driver = rclpy.create_node('protocol_driver', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(driver)
    stop_client = driver.create_client(Trigger, f'{node.get_fully_qualified_name()}/stop_recording')
    starts = []
    try:
        bag = node.recording_path
        if not bag:
            raise RuntimeError('the node did not start recording (see its log)')
        if not quiet:
            print(f'recording {bag}')
        t0 = time.monotonic()

        for label, hr, met in protocol_levels():
            # one call: all of it applies at the next beat, whose index is beats_computed
            node.set_parameters([Parameter('met', value=met), Parameter('resting_heart_rate_bpm', value=hr),
                                 Parameter('seed', value=seed), Parameter('rr_block_beats', value=run_beats)])
            starts.append(node.stream.beats_computed)
            end = starts[-1] + run_beats
            # The node computes the next beat as soon as one ends (whole beats ahead of the
            # pacing); hold it at the level's last boundary so the next change lands exactly there.
            node.stream.hold_before_beat(end)
            try:
                while node.stream.beats_completed < end:
                    spin_once(executor, stop)
            finally:
                node.stream.hold_before_beat(None)
            if not quiet:
                print(f'  {label} {met:g} MET: beats {starts[-1]}..{end - 1}, '
                      f'sim t = {node.sim_time_ns() / 1e9:7.1f} s, wall {time.monotonic() - t0:5.1f} s', flush=True)
        reply = call(executor, stop_client, Trigger.Request(), stop=stop)
        if not reply.success:
            raise RuntimeError(reply.message)
        if not quiet:
            print(reply.message)
        return bag, starts
    finally:
        node.close()
        executor.shutdown()
        driver.destroy_node()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def study_af(beats: int, warmup: int, seed: int, rtol: float, jobs: int) -> tuple[dict, dict]:
    """The 8 AF runs of `af-hemo study --beats N --warmup K --seed S --rtol R`:
    ({"SHR": {met: summary}, "HHR": ...}, {run name: RunResult})."""
    specs = [s for s in protocol_specs(beats, warmup, seed, rtol) if s.rhythm == 'af']
    results = run_many(specs, jobs)
    af = {'SHR': {}, 'HHR': {}}
    for r in results:
        series, met = r.spec.name.split()[:2]
        af[series][met] = r.summary
    return af, {r.spec.name: r for r in results}


def rr_check(bag: str, starts: list[int], runs: dict, beats: int, warmup: int) -> dict:
    """Recorded RR of every level vs the study's run series (warm-up included), beat for beat."""
    table, _ = read_beats([bag])
    index = np.asarray(table.columns['beat_index'], dtype=int)
    rr = np.asarray(table.columns['rr_s'], dtype=float)
    out = {}
    for (label, _hr, met), start in zip(protocol_levels(), starts):
        name = f'{label} {met:g} MET'
        sel = (index >= start) & (index < start + warmup + beats)
        study_rr = rr_series_for(runs[name].spec)
        if sel.sum() != study_rr.size:
            raise RuntimeError(f'{name}: {sel.sum()} beats recorded, {study_rr.size} expected')
        out[name] = float(np.max(np.abs(rr[sel] - study_rr)))
    return out


def compare(study: dict, recorded: dict) -> dict:
    """|VCI_rec - VCI_study| statistics and agreement of the relevance marks."""
    diffs, same, n, worst = [], 0, 0, ('', '', 0.0)
    for k in RESULT_KEYS:
        for g in EXERCISE_GRADES:
            x, y = study[k][g], recorded[k][g]
            if not (math.isfinite(x) and math.isfinite(y)):
                continue
            d = abs(x - y)
            diffs.append(d)
            if d >= worst[2]:
                worst = (k, g, d)
            n += 1
            same += is_relevant(x) == is_relevant(y)
    margin = min(min(abs(v - RELEVANT_HIGH), abs(v - RELEVANT_LOW)) for v in (
        study[k][g] for k in RESULT_KEYS for g in EXERCISE_GRADES) if math.isfinite(v))
    return {'max_abs_diff': max(diffs), 'median_abs_diff': statistics.median(diffs),
            'worst': f'{worst[0]} at {worst[1]} METs', 'relevance_equal': same, 'compared': n,
            'study_margin_to_relevance_threshold': margin}


def mean_agreement(study_af: dict, recorded_af: dict, study_vci: dict, recorded_vci: dict) -> dict:
    """The run means' agreement and what it explains of the VCIs' (a VCI is a ratio of changes):
    max |mean_rec / mean_study - 1| over the 8 runs x 16 variables, and the max over the VCIs of
    |dVCI| / (VCI x amplification), the relative mean error each VCI difference corresponds to."""
    worst_mean = (0.0, '')
    for series, runs in study_af.items():
        for met, summary in runs.items():
            for k, v in summary.items():
                d = abs(recorded_af[series][met][k]['mean'] / v['mean'] - 1.0) if v['mean'] else 0.0
                if d >= worst_mean[0]:
                    worst_mean = (d, f'{k}, {series} {met} MET')
    worst_vci = (0.0, '')
    for k in RESULT_KEYS:
        for g in EXERCISE_GRADES:
            x, y = study_vci[k][g], recorded_vci[k][g]
            if not (math.isfinite(x) and math.isfinite(y)) or x == 0.0:
                continue
            r = abs(y - x) / (abs(x) * amplification(study_af, k, g))
            if r >= worst_vci[0]:
                worst_vci = (r, f'{k} at {g} METs')
    return {'max_rel_mean_diff': worst_mean[0], 'worst_mean': worst_mean[1],
            'max_dvci_per_amplification': worst_vci[0], 'worst_dvci_per_amplification': worst_vci[1]}


def vci_comparison_text(study: dict, recorded: dict) -> str:
    head = f'{"variable":<16}' + ''.join(f' | {"grade " + g:^26}' for g in EXERCISE_GRADES)
    sub = f'{"":<16}' + ''.join(f' | {"study":>8}{"rec":>9}{"diff":>9}' for _ in EXERCISE_GRADES)
    lines = [head, sub, '-' * len(sub)]
    for k in RESULT_KEYS:
        cells = []
        for g in EXERCISE_GRADES:
            s, r = study[k][g], recorded[k][g]
            mark = lambda v: '*' if is_relevant(v) else ' '
            cells.append(f' | {s:7.3f}{mark(s)}{r:8.3f}{mark(r)}{r - s:+9.4f}')
        lines.append(f'{BY_KEY[k].label:<16}' + ''.join(cells))
    lines.append(f'* relevant (VCI >= {RELEVANT_HIGH:g} or <= {RELEVANT_LOW:g}); diff = recording - study')
    return '\n'.join(lines)


def protocol_comparison(bag: str, starts: list[int], beats: int, warmup: int, seed: int, rtol: float,
                        jobs: int) -> dict:
    """Everything the example reports, as a JSON-able dict."""
    t = time.monotonic()
    recorded = analyse([bag], skip_beats=warmup, max_beats=beats, shr=SERIES_HR[0][1], hhr=SERIES_HR[1][1])
    analyse_wall = time.monotonic() - t
    if recorded['vci'] is None:
        raise RuntimeError('no VCI from the recording: ' + '; '.join(recorded['meta']['notes']))
    t = time.monotonic()
    study, runs = study_af(beats, warmup, seed, rtol, jobs)
    study_wall = time.monotonic() - t
    vci_study = compute_vci(study)
    levels = {}
    max_rr = rr_check(bag, starts, runs, beats, warmup)
    for label, hr, met in protocol_levels():
        name = f'{label} {met:g} MET'
        group = next(g for g in recorded['groups'] if g['rhythm'] == 'af'
                     and g['resting_heart_rate_bpm'] == hr and g['met'] == met)
        levels[name] = {'target_hr_bpm': runs[name].spec.hr_bpm, 'beats': group['beats'],
                        'study_mean_rr_s': runs[name].mean_rr_s, 'recorded_mean_rr_s': group['mean_rr_s'],
                        'study_mean_hr_bpm': 60.0 / runs[name].mean_rr_s,
                        'recorded_mean_hr_bpm': group['mean_heart_rate_bpm'],
                        'max_abs_rr_diff_s': max_rr[name]}
    return {'bag': bag, 'beats': beats, 'warmup': warmup, 'seed': seed, 'rtol': rtol,
            'level_first_beat_index': starts, 'levels': levels,
            'recording': {'af': recorded['af'], 'vci': recorded['vci'], 'groups': recorded['groups']},
            'study': {'af': study, 'vci': vci_study},
            'agreement': {**compare(vci_study, recorded['vci']),
                          **mean_agreement(study, recorded['af'], vci_study, recorded['vci'])},
            'wall_s': {'analyse': analyse_wall, 'study': study_wall}}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--beats', type=int, default=DEFAULT_BEATS,
                        help=f'kept beats per level, as `af-hemo study --beats` (default {DEFAULT_BEATS}; '
                             'the paper: 5000)')
    parser.add_argument('--warmup', type=int, default=DEFAULT_WARMUP_BEATS,
                        help=f'beats dropped at the start of every level (default {DEFAULT_WARMUP_BEATS}, '
                             'the study\'s)')
    parser.add_argument('--seed', type=int, default=DEFAULT_SEED,
                        help=f'seed of the AF RR series (default {DEFAULT_SEED}, the study\'s)')
    parser.add_argument('--rtol', type=float, default=STUDY_RTOL,
                        help=f'integrator tolerance of node and study (default {STUDY_RTOL:g}, the study\'s)')
    parser.add_argument('--rtf', type=float, default=100.0, help='real-time factor of the node (max 100)')
    parser.add_argument('--jobs', type=int, default=None, help='worker processes of the study runs '
                                                                '(default: number of CPUs)')
    parser.add_argument('--out', default='./protocol_run', help='output directory (bag + JSON)')
    args = parser.parse_args(argv)
    try:
        beats, seed, rtol = check_beats(args.beats), check_seed(args.seed), check_rtol(args.rtol)
        jobs = check_jobs(default_jobs() if args.jobs is None else args.jobs)
        if isinstance(args.warmup, bool) or args.warmup < 0:
            raise ValueError(f'--warmup must be a non-negative integer, got {args.warmup!r}')
    except ValueError as exc:
        parser.error(str(exc))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    t = time.monotonic()
    with SignalStop() as stop:      # Ctrl-C while rclpy runs: a flag, acted on between steps
        bag, starts = record_protocol(out / 'recordings', beats, args.warmup, seed, rtol, args.rtf,
                                      stop=stop)
    record_wall = time.monotonic() - t
    doc = protocol_comparison(bag, starts, beats, args.warmup, seed, rtol, jobs)
    doc['rtf'] = args.rtf
    doc['wall_s']['record'] = record_wall

    print()
    print(f'VCI, `af-hemo study --beats {beats} --warmup {args.warmup} --seed {seed} --rtol {rtol:g}` '
          f'vs the recording (same seed, beats and rtol):')
    print(vci_comparison_text(doc['study']['vci'], doc['recording']['vci']))
    print()
    print(f'{"level":<12}{"target":>8}{"study HR":>10}{"rec HR":>9}{"|d mean RR|":>13}{"max |dRR|":>11}{"beats":>7}')
    for name, lv in doc['levels'].items():
        print(f'{name:<12}{lv["target_hr_bpm"]:8.0f}{lv["study_mean_hr_bpm"]:10.3f}{lv["recorded_mean_hr_bpm"]:9.3f}'
              f'{abs(lv["recorded_mean_rr_s"] - lv["study_mean_rr_s"]):13.2e}{lv["max_abs_rr_diff_s"]:11.1e}'
              f'{lv["beats"]:7d}')
    a = doc['agreement']
    print()
    print(f'recording vs study: max |dVCI| {a["max_abs_diff"]:.4f} ({a["worst"]}), median |dVCI| '
          f'{a["median_abs_diff"]:.2g}, relevance marks equal {a["relevance_equal"]}/{a["compared"]} '
          f'(nearest study VCI {a["study_margin_to_relevance_threshold"]:.3f} from a threshold)')
    print(f'run means: max relative difference {a["max_rel_mean_diff"]:.2g} ({a["worst_mean"]}); '
          f'max |dVCI| / (VCI x amplification) {a["max_dvci_per_amplification"]:.2g} '
          f'({a["worst_dvci_per_amplification"]})')
    w = doc['wall_s']
    print(f'recorded {8 * (beats + args.warmup)} beats in {w["record"]:.1f} s wall (rtf {args.rtf:g}), '
          f'analysed in {w["analyse"]:.1f} s; study runs {w["study"]:.1f} s ({jobs} process(es))')
    path = write_json(out / 'record_protocol.json', doc)
    print(f'wrote {path}; analyse the bag yourself with:\n  af-hemo analyze {bag} '
          f'--skip-beats {args.warmup} --max-beats {beats} --shr 70 --hhr 100')
    return 0


if __name__ == '__main__':
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print('interrupted (Ctrl-C); a recording in progress was finished', file=sys.stderr)
        sys.exit(0)
