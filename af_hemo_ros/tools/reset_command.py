"""``af-hemo reset``: ``~/reset`` a running patient (start-up targets, steady circulation)."""
from __future__ import annotations

import argparse

from af_hemo_ros.errors import CliError
from af_hemo_ros.tools.common import add_patient_arguments, connect


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_patient_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from std_srvs.srv import Trigger
    client, patient = connect(args, 'af_hemo_reset')
    with client:
        response = client.call(Trigger, f'{patient}/reset', Trigger.Request())
    if not response.success:
        raise CliError(f'{patient} refused: {response.message}')
    print(f'{patient}: {response.message}')
    return 0
