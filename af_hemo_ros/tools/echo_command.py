"""``af-hemo echo beat|state|events``: print a running patient's messages (like ``ros2 topic echo``).

Default: one readable line per message (beats as ``af-hemo run`` prints them). ``--yaml``: every
field, ``ros2 topic echo`` style (``---`` between messages). ``--csv``: a header row of field
names (nested fields dotted, ``header.stamp.sec``), then one row per message. ``--once`` /
``--count N`` stop after one / N messages; Ctrl-C stops at any time (exit 0). ``--timeout``
bounds only the search for the patient: like ``ros2 topic echo``, it waits for messages as long
as it takes (``events`` come only when something changes).
"""
from __future__ import annotations

import argparse
import csv
import math
import sys

from af_hemo_ros.errors import CliError
from af_hemo_ros.tools.common import add_patient_arguments, connect

TOPICS = {'beat': 'BeatMetrics', 'state': 'HemodynamicState', 'events': 'PatientEvent'}
STATE_LINE_SIGNALS = (('p_sas', 'mmHg'), ('p_lv', 'mmHg'), ('v_lv', 'ml'), ('p_la', 'mmHg'), ('p_pvn', 'mmHg'))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('topic', choices=tuple(TOPICS), help='which topic of the patient')
    parser.add_argument('--once', action='store_true', help='print one message and exit')
    parser.add_argument('--count', type=int, default=None, metavar='N', help='print N messages and exit')
    form = parser.add_mutually_exclusive_group()
    form.add_argument('--csv', action='store_true', help='CSV: header row, then every field of each message')
    form.add_argument('--yaml', action='store_true', help='every field, ros2 topic echo style')
    add_patient_arguments(parser)


def flatten(msg, prefix: str = '') -> dict:
    """Field name (dotted for nested messages) -> value, in message order."""
    out = {}
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        if hasattr(value, 'get_fields_and_field_types'):
            out.update(flatten(value, f'{prefix}{name}.'))
        else:
            out[f'{prefix}{name}'] = list(value) if not isinstance(value, (str, bytes)) and hasattr(value, '__len__') else value
    return out


def stamp_s(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def line(topic: str, msg, epoch_s: float, mean_hr=None) -> str:
    """One readable line; time is simulation time when the epoch is known (from ~/info);
    beats as ``af-hemo run`` prints them, with the rolling mean (``mean_hr``: a RollingHeartRate)."""
    t = stamp_s(msg) - epoch_s
    if topic == 'beat':
        from af_hemo_ros.ros.console import beat_line
        return beat_line(msg, t, mean_hr.add(t, msg.rr_s) if mean_hr is not None else None)
    if topic == 'state':
        values = '  '.join(f'{n} {getattr(msg, n):6.1f} {u}' for n, u in STATE_LINE_SIGNALS)
        return f't {t:9.3f} s  beat {msg.beat_index:5d}  {values}  HR {msg.heart_rate_bpm:3.0f} bpm  MET {msg.met:3.1f}'
    return f't {t:9.3f} s  [{msg.kind}] {msg.message}'


def _format(value) -> str:
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    if isinstance(value, list):
        return '[' + ', '.join(_format(v) for v in value) + ']'
    return str(value)


def yaml_block(msg) -> str:
    return '\n'.join(f'{k}: {_format(v)}' for k, v in flatten(msg).items()) + '\n---'


def run(args: argparse.Namespace) -> int:
    import importlib

    from af_hemo_ros.ros.console import RollingHeartRate
    from af_hemo_ros.ros.spin import SignalStop
    if args.count is not None and args.count < 1:
        raise CliError(f'--count must be at least 1, got {args.count}')
    limit = 1 if args.once else args.count
    msgs = importlib.import_module('af_hemo_msgs.msg')
    client, patient = connect(args, 'af_hemo_echo')
    with client, SignalStop() as stop:
        info = client.latched(msgs.PatientInfo, f'{patient}/info', timeout_s=min(args.timeout, 2.0))
        epoch_s = (info.epoch.sec + info.epoch.nanosec * 1e-9) if info is not None else 0.0
        topic = f'{patient}/{args.topic}'
        printed = [0]
        writer = csv.writer(sys.stdout) if args.csv else None
        mean_hr = RollingHeartRate()

        def on_message(msg):
            if limit is not None and printed[0] >= limit:
                return
            if writer is not None:
                row = flatten(msg)
                if printed[0] == 0:
                    writer.writerow(row.keys())
                writer.writerow(_format(v) for v in row.values())
            else:
                print(yaml_block(msg) if args.yaml else line(args.topic, msg, epoch_s, mean_hr))
            sys.stdout.flush()
            printed[0] += 1

        client.subscribe(getattr(msgs, TOPICS[args.topic]), topic, on_message)
        done = (lambda: printed[0] >= limit) if limit is not None else (lambda: False)
        client.spin_until(done, None, stop=lambda: stop.requested)   # messages: no time limit
    return 0
