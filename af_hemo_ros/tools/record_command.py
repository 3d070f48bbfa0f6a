"""``af-hemo record``: the standalone recorder, or start/stop a running patient's own recording.

    af-hemo record [--out DIR --name NAME --node NODE ...]   # standalone recorder (any patient)
    af-hemo record start [NAME] [--patient NS]               # ~/start_recording in the node
    af-hemo record stop [--patient NS]                       # ~/stop_recording

Without ``start``/``stop`` this is exactly the ``recorder`` console script
(``af_hemo_ros.ros.recorder_node``).
"""
from __future__ import annotations

import argparse

from af_hemo_ros.errors import CliError
from af_hemo_ros.ros import recorder_node
from af_hemo_ros.tools.common import add_patient_arguments, connect

ACTIONS = ('start', 'stop')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('action', nargs='?', choices=ACTIONS, default=None,
                        help='start / stop the recording inside a running patient; '
                             'omitted: run the standalone recorder (options below)')
    parser.add_argument('bag_name', nargs='?', default=None, metavar='NAME',
                        help='with start: bag name (one path component; default timestamped)')
    add_patient_arguments(parser)
    recorder_node.add_arguments(parser.add_argument_group('standalone recorder'))


def run(args: argparse.Namespace) -> int:
    if args.action is None:
        return recorder_node.run(args)
    if args.bag_name is not None and args.action == 'stop':
        raise CliError('record stop takes no name')
    from std_srvs.srv import Trigger

    from af_hemo_msgs.srv import StartRecording
    client, patient = connect(args, 'af_hemo_record')
    with client:
        if args.action == 'start':
            response = client.call(StartRecording, f'{patient}/start_recording',
                                   StartRecording.Request(name=args.bag_name or ''))
        else:
            response = client.call(Trigger, f'{patient}/stop_recording', Trigger.Request())
    if not response.success:
        raise CliError(f'{patient} refused: {response.message}')
    print(f'{patient}: {response.message}')
    return 0
