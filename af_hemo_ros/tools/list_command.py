"""``af-hemo list``: the patients on the ROS domain (like ``ros2 node list``), one per line with
their rhythm, seed and speed from ``~/info``. None found: one line, exit 2."""
from __future__ import annotations

import argparse

from af_hemo_ros.errors import CliError
from af_hemo_ros.ros.client import DEFAULT_TIMEOUT_S, PatientClient, domain_id


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--timeout', type=float, default=DEFAULT_TIMEOUT_S, metavar='S',
                        help='seconds to wait for a first patient (default %(default)g)')


def run(args: argparse.Namespace) -> int:
    from af_hemo_msgs.msg import PatientInfo
    with PatientClient('af_hemo_list', timeout_s=args.timeout) as client:
        names = client.discover()
        if not names:
            raise CliError(f'no patient on ROS_DOMAIN_ID {domain_id()} (waited {args.timeout:g} s)')
        for name in names:
            info = client.latched(PatientInfo, f'{name}/info', timeout_s=min(args.timeout, 2.0))
            if info is None:
                print(name)
            else:
                print(f'{name}  rhythm {info.rhythm}  seed {info.seed}  real_time_factor '
                      f'{info.real_time_factor:g}  model {info.model_version}')
    return 0
