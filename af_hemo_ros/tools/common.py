"""Options shared by the verbs that talk to a running patient."""
from __future__ import annotations

import argparse

from af_hemo_ros.ros.client import DEFAULT_TIMEOUT_S, PatientClient


def add_patient_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--patient', metavar='NS', default=None,
                        help='the patient: its node name (/bed1/virtual_patient) or namespace '
                             '(/bed1); default: the only patient on the ROS domain')
    parser.add_argument('--timeout', type=float, default=DEFAULT_TIMEOUT_S, metavar='S',
                        help='seconds to wait for the patient and its answers (default %(default)g)')


def connect(args: argparse.Namespace, node_name: str = 'af_hemo_cli') -> tuple[PatientClient, str]:
    """(client, patient name); the caller closes the client (CliError leaves nothing open)."""
    client = PatientClient(node_name, timeout_s=args.timeout)
    try:
        return client, client.resolve(args.patient)
    except BaseException:
        client.close()
        raise
