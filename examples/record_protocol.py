"""Record the paper's exercise protocol live from the node, then get its VCI table from the bag.

    .venv/bin/python examples/record_protocol.py [--beats 500] [--skip-beats 50] [--seed 1]
                                                 [--rtf 100] [--out ./protocol_run]

What it does
1. Starts the virtual_patient node in this process (AF, seed ``--seed``, ``--rtf`` times faster
   than real time) and starts a recording through its ``~/start_recording`` service.
2. Walks the protocol: resting HR 70 bpm (SHR) at 1 -> 4 -> 6 -> 8 METs, then resting HR
   100 bpm (HHR) at 1 -> 4 -> 6 -> 8 METs, each a step change of the ``met`` /
   ``resting_heart_rate_bpm`` parameters, staying ``skip + beats`` beats at every level.
3. Stops the recording (``~/stop_recording``) and analyses the bag exactly like
   ``af-hemo analyze BAG --skip-beats K --max-beats N``.
4. Replays the recording offline: the recorded parameter set (provenance), the node's AF
   generator with the same seed, one RR per recorded beat at the recorded target rate, MET
   applied at beat boundaries. Every RR and every per-beat value must come out identical —
   the recording is the model, nothing lost or altered (0.0 difference measured).
5. Runs the study's 8 AF runs in-process (the ``af-hemo study`` code, same seed, ``--warmup K``,
   ``--beats N``) and compares the two VCI tables, and, for scale, the study with seed + 1.

How seeds and beat counts are matched: same seed, K warm-up/transient beats dropped and N beats
kept per level on both sides. The RR sequences are still *different realisations*: the study
draws one independent EMG series per run, standardised over the whole run (so each run's mean
RR is exact, and changing the seed barely moves the VCIs), while the node draws one continuous
1/f series across the whole protocol, whose mean over a window of N beats wanders (measured:
mean HR 67.6 / 87.0 / 107.8 / 138.7 bpm for targets 70 / 90 / 110 / 130 with N = 2000). VCIs
are ratios of small differences, so they inherit that wander: the recording agrees with the
study to a median |dVCI| of ~0.04 at N = 2000 (seed 1), not to the study's own
seed-to-seed spread. The agreement is statistical and improves with N.
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

import rclpy
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from af_hemo_msgs.srv import StartRecording
from af_hemo_ros.model import Parameters, Simulator, default_parameters, parameters_at_met
from af_hemo_ros.model.metrics import METRIC_NAMES
from af_hemo_ros.recording.analyze import analyse, read_beats
from af_hemo_ros.rhythm import make_rhythm
from af_hemo_ros.ros.node import VirtualPatientNode
from af_hemo_ros.study.protocol import protocol_specs
from af_hemo_ros.study.results_io import write_json
from af_hemo_ros.study.runner import run_one
from af_hemo_ros.study.tables import vci_table
from af_hemo_ros.study.variables import BY_KEY, EXERCISE_GRADES, MET_LEVELS, RESULT_KEYS
from af_hemo_ros.study.vci import compute_vci, is_relevant

SERIES_HR = (('SHR', 70.0), ('HHR', 100.0))


def call(executor, client, request, timeout_s=10.0):
    if not client.wait_for_service(timeout_sec=timeout_s):
        raise RuntimeError(f'service {client.srv_name} not available')
    future = client.call_async(request)
    deadline = time.monotonic() + timeout_s
    while not future.done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)
    if not future.done():
        raise RuntimeError(f'service {client.srv_name} did not answer')
    return future.result()


def record_protocol(out_dir: Path, beats: int, skip: int, seed: int, rtf: float) -> str:
    """Drive the node through the protocol while it records; return the bag directory."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = VirtualPatientNode(context=context, parameter_overrides=[
        Parameter('rhythm', value='af'), Parameter('seed', value=seed), Parameter('met', value=1.0),
        Parameter('resting_heart_rate_bpm', value=70.0), Parameter('real_time_factor', value=rtf),
        Parameter('recording_dir', value=str(out_dir))])
    driver = rclpy.create_node('protocol_driver', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(driver)
    ns = node.get_fully_qualified_name()
    start = driver.create_client(StartRecording, f'{ns}/start_recording')
    stop = driver.create_client(Trigger, f'{ns}/stop_recording')
    try:
        reply = call(executor, start, StartRecording.Request(name=f'protocol_seed{seed}_{time.strftime("%H%M%S")}'))
        if not reply.success:
            raise RuntimeError(reply.message)
        bag = reply.path
        print(f'recording {bag}')
        t0 = time.monotonic()
        for label, hr in SERIES_HR:
            for met in MET_LEVELS:
                node.set_parameters([Parameter('resting_heart_rate_bpm', value=hr),
                                     Parameter('met', value=float(met))])
                # the change applies at the next beat boundary: +1 beat still at the old level
                target = node.stream.beats_completed + 1 + skip + beats
                while node.stream.beats_completed < target:
                    executor.spin_once(timeout_sec=0.01)
                print(f'  {label} {met} MET: {skip + beats} beats, sim t = {node.sim_time_ns() / 1e9:7.1f} s, '
                      f'wall {time.monotonic() - t0:5.1f} s', flush=True)
        reply = call(executor, stop, Trigger.Request())
        print(reply.message)
        return bag
    finally:
        node.close()
        executor.shutdown()
        driver.destroy_node()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def study_af(beats: int, skip: int, seed: int) -> dict:
    """The 8 AF runs of `af-hemo study --beats N --warmup K --seed S` as {"SHR": .., "HHR": ..}.

    Run in this process (run_one, as `af-hemo study --jobs 1` does), so the study uses exactly
    the model code the recording used."""
    af = {'SHR': {}, 'HHR': {}}
    for spec in protocol_specs(beats, skip, seed):
        if not spec.name.startswith('SR'):
            series, met = spec.name.split()[:2]
            af[series][met] = run_one(spec).summary
    return af


def replay(bag: str, seed: int, sample_rate_hz: float) -> dict:
    """Recompute every recorded beat offline from the recorded targets: same AF generator and
    seed, RR drawn beat by beat at the recorded mean rate, MET applied at beat boundaries, the
    circulation carried over from level to level. Returns the largest deviations found."""
    table, info = read_beats([bag])
    cols = table.columns
    # the parameter set the recording was made with (its provenance), not today's default
    recorded = info['provenance'][bag].get('parameters_yaml')
    base = Parameters.from_dict(yaml.safe_load(recorded)) if recorded else default_parameters()
    met0, hr0 = float(cols['met'][0]), float(cols['mean_heart_rate_bpm'][0])
    sim = Simulator(parameters_at_met(base, met0), atria_active=False)
    sim.reset_to_steady_state(rr_s=60.0 / hr0)
    generator = make_rhythm('af', seed)
    # beats the node completed before the recording started (same targets as the first level)
    for _ in range(int(cols['beat_index'][0])):
        sim.step_beat(rr_s=generator.next_rr(hr0), sample_rate_hz=sample_rate_hz)
    applied_met, max_rr, max_rel = met0, 0.0, 0.0
    fields = [n for n in METRIC_NAMES if n not in ('beat_index', 't_start_s')]
    for i in range(table.n):
        if i and int(cols['beat_index'][i]) != int(cols['beat_index'][i - 1]) + 1:
            raise RuntimeError(f'beat_index jumps at recorded beat {i}: cannot replay')
        met = float(cols['met'][i])
        if met != applied_met:
            sim.set_parameters(parameters_at_met(base, met))
            applied_met = met
        rr = generator.next_rr(float(cols['mean_heart_rate_bpm'][i]))
        max_rr = max(max_rr, abs(rr - float(cols['rr_s'][i])))
        m = sim.step_beat(rr_s=rr, sample_rate_hz=sample_rate_hz).metrics
        for n in fields:
            ref = float(cols[n][i])
            max_rel = max(max_rel, abs(getattr(m, n) - ref) / max(abs(ref), 1e-9))
    return {'beats': table.n, 'max_abs_rr_diff_s': max_rr, 'max_rel_metric_diff': max_rel}


def compare(a: dict, b: dict) -> dict:
    """|VCI_a - VCI_b| statistics and agreement of the relevance marks."""
    diffs, same_relevance, n = [], 0, 0
    worst = (None, None, 0.0)
    for k in RESULT_KEYS:
        for g in EXERCISE_GRADES:
            x, y = a[k][g], b[k][g]
            if not (math.isfinite(x) and math.isfinite(y)):
                continue
            d = abs(x - y)
            diffs.append(d)
            if d > worst[2]:
                worst = (k, g, d)
            n += 1
            same_relevance += is_relevant(x) == is_relevant(y)
    return {'median_abs_diff': statistics.median(diffs), 'max_abs_diff': max(diffs),
            'worst': f'{worst[0]} at {worst[1]} METs', 'relevance_agreement': f'{same_relevance}/{n}'}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--beats', type=int, default=500, help='kept beats per level (default 500)')
    parser.add_argument('--skip-beats', type=int, default=50, help='transient beats dropped per level (default 50)')
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--rtf', type=float, default=100.0, help='real-time factor of the node (max 100)')
    parser.add_argument('--no-replay', action='store_true', help='skip the offline replay check')
    parser.add_argument('--out', default='./protocol_run', help='output directory (bag + JSON)')
    parser.add_argument('--bag', default=None, help='skip the recording: compare an existing protocol bag')
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    t = time.monotonic()
    bag = args.bag or record_protocol(out, args.beats, args.skip_beats, args.seed, args.rtf)
    record_wall = time.monotonic() - t
    t = time.monotonic()
    recorded = analyse([bag], skip_beats=args.skip_beats, max_beats=args.beats)
    analyse_wall = time.monotonic() - t
    if recorded['vci'] is None:
        print('no VCI from the recording:', '; '.join(recorded['meta']['notes']))
        return 1
    t = time.monotonic()
    study = study_af(args.beats, args.skip_beats, args.seed)
    study_other = study_af(args.beats, args.skip_beats, args.seed + 1)
    study_wall = time.monotonic() - t
    replayed = None
    if not args.no_replay:
        t = time.monotonic()
        replayed = replay(bag, args.seed, 500.0)
        print(f'replay of the recording offline ({replayed["beats"]} beats, {time.monotonic() - t:.1f} s): '
              f'max |RR diff| {replayed["max_abs_rr_diff_s"]:.3g} s, '
              f'max relative metric diff {replayed["max_rel_metric_diff"]:.3g}')
    vci_study, vci_other = compute_vci(study), compute_vci(study_other)

    print()
    print(vci_table(recorded['vci']).text().replace('Variation comparative index',
                                                   'VCI from the recording'))
    print(f'{"variable":<16}' + ''.join(f'  VCI_{g} rec / study / study(seed+1)' for g in EXERCISE_GRADES))
    for k in RESULT_KEYS:
        cells = ''.join(f'  {recorded["vci"][k][g]:7.2f} / {vci_study[k][g]:6.2f} / {vci_other[k][g]:6.2f}     '
                        for g in EXERCISE_GRADES)
        print(f'{BY_KEY[k].label:<16}{cells}')
    rec_vs_study = compare(recorded['vci'], vci_study)
    seed_vs_seed = compare(vci_other, vci_study)
    print()
    print(f'recording vs study (seed {args.seed}):      {rec_vs_study}')
    print(f'study seed {args.seed + 1} vs seed {args.seed} (yardstick): {seed_vs_seed}')
    print(f'recorded {8 * (args.beats + args.skip_beats)}+ beats in {record_wall:.1f} s wall '
          f'(rtf {args.rtf:g}), analysed in {analyse_wall:.1f} s; study runs {study_wall:.1f} s')
    doc = {'bag': bag, 'beats': args.beats, 'skip_beats': args.skip_beats, 'seed': args.seed, 'rtf': args.rtf,
           'recording': {'af': recorded['af'], 'vci': recorded['vci'], 'groups': recorded['groups']},
           'study': {'af': study, 'vci': vci_study}, 'study_seed_plus_1': {'vci': vci_other},
           'recording_vs_study': rec_vs_study, 'study_seed_vs_seed': seed_vs_seed, 'replay': replayed,
           'wall_s': {'record': record_wall, 'analyse': analyse_wall, 'study': study_wall}}
    path = write_json(out / 'record_protocol.json', doc)
    print(f'wrote {path}; analyse the bag yourself with:\n  af-hemo analyze {bag} '
          f'--skip-beats {args.skip_beats} --max-beats {args.beats} --out {os.path.join(args.out, "analysis")}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
