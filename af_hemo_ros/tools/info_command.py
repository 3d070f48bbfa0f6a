"""``af-hemo info``: a running patient's latched ``~/info``, readable (``--yaml``: the parameter
set as the node's YAML)."""
from __future__ import annotations

import argparse
import time

from af_hemo_ros.errors import CliError
from af_hemo_ros.tools.common import add_patient_arguments, connect


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--yaml', action='store_true', help='print the model parameter set as YAML only')
    add_patient_arguments(parser)


def utc(sec: int, nanosec: int = 0) -> str:
    return time.strftime('%Y-%m-%d %H:%M:%S', time.gmtime(sec)) + f'.{nanosec // 1_000_000:03d} UTC'


def describe(patient: str, info) -> str:
    """The PatientInfo message as aligned text."""
    signals = ', '.join(f'{n} [{u}]' if u else n for n, u in zip(info.signal_names, info.signal_units))
    width = max((len(n) for n in info.parameter_names), default=0)
    params = '\n'.join(f'  {n:<{width}}  {v:.6g} {u}'.rstrip()
                       for n, v, u in zip(info.parameter_names, info.parameter_values, info.parameter_units))
    return (f'patient:     {patient}\n'
            f'model:       {info.model_name}, version {info.model_version}\n'
            f'rhythm:      {info.rhythm}\n'
            f'seed:        {info.seed}\n'
            f'real time:   {info.real_time_factor:g}x\n'
            f'rates:       ~/state {info.state_rate_hz:g} Hz, ~/waveforms {info.sample_rate_hz:g} Hz '
            f'in {info.waveform_chunk_s:g} s chunks\n'
            f'epoch:       {utc(info.epoch.sec, info.epoch.nanosec)} (t_sim = 0; stamps are epoch + t_sim)\n'
            f'signals:     {signals}\n'
            f'parameters ({len(info.parameter_names)}):\n{params}')


def fetch_info(client, patient: str):
    from af_hemo_msgs.msg import PatientInfo
    info = client.latched(PatientInfo, f'{patient}/info')
    if info is None:
        raise CliError(f'no {patient}/info within {client.timeout_s:g} s')
    return info


def run(args: argparse.Namespace) -> int:
    client, patient = connect(args, 'af_hemo_info')
    with client:
        info = fetch_info(client, patient)
    print(info.parameters_yaml.rstrip('\n') if args.yaml else describe(patient, info))
    return 0
