"""``af-hemo set met|hr|rhythm|param``: steer a running patient (its services and parameters).

    af-hemo set met 4 [--ramp 30]          # ~/set_exercise
    af-hemo set hr 100 [--ramp 20] [--hold]  # ~/set_heart_rate
    af-hemo set rhythm sinus               # the rhythm parameter
    af-hemo set param seed 3               # any parameter (value read as YAML, like ros2 param set)

Prints the node's answer; a refusal prints its reason and exits 2.
"""
from __future__ import annotations

import argparse

import yaml

from af_hemo_ros.errors import CliError
from af_hemo_ros.tools.common import add_patient_arguments, connect


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest='what', metavar='WHAT', required=True)
    met = sub.add_parser('met', help='exercise level [MET, 1..8] (~/set_exercise)')
    met.add_argument('value', type=float, metavar='MET')
    met.add_argument('--ramp', type=float, default=0.0, metavar='S',
                     help='linear ramp over S seconds of simulation time (default: step at the next beat)')
    hr = sub.add_parser('hr', help='resting heart rate [bpm, 30..190] (~/set_heart_rate)')
    hr.add_argument('value', type=float, metavar='BPM')
    hr.add_argument('--ramp', type=float, default=0.0, metavar='S', help='linear ramp over S seconds')
    hr.add_argument('--hold', action='store_true',
                    help='keep the mean rate at BPM whatever the MET (until a call without --hold)')
    rhythm = sub.add_parser('rhythm', help='rhythm: af, sinus or paced (the rhythm parameter)')
    rhythm.add_argument('value', metavar='RHYTHM')
    param = sub.add_parser('param', help='any node parameter, e.g. seed 3 (like ros2 param set)')
    param.add_argument('name', metavar='NAME')
    param.add_argument('value', metavar='VALUE', help='read as YAML: 4 is an integer, 4.0 a double, '
                                                       'true a bool')
    for p in (met, hr, rhythm, param):
        add_patient_arguments(p)


def _parameter_value(text: str):
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    return value if isinstance(value, (bool, int, float, str)) else text


def _set_parameter(client, patient: str, name: str, value) -> str:
    (result,) = client.set_parameters(patient, **{name: value})
    if not result.successful:
        raise CliError(f'{patient} refused {name} = {value!r}: {result.reason or "no reason given"}')
    return f'{patient}: {name} = {value!r} (takes effect at the next beat)'


def run(args: argparse.Namespace) -> int:
    from af_hemo_msgs.srv import SetExercise, SetHeartRate
    client, patient = connect(args, 'af_hemo_set')
    with client:
        if args.what == 'met':
            response = client.call(SetExercise, f'{patient}/set_exercise',
                                   SetExercise.Request(met=args.value, ramp_s=args.ramp))
        elif args.what == 'hr':
            response = client.call(SetHeartRate, f'{patient}/set_heart_rate', SetHeartRate.Request(
                heart_rate_bpm=args.value, ramp_s=args.ramp, hold=args.hold))
        elif args.what == 'rhythm':
            print(_set_parameter(client, patient, 'rhythm', args.value))
            return 0
        else:
            print(_set_parameter(client, patient, args.name, _parameter_value(args.value)))
            return 0
    if not response.success:
        raise CliError(f'{patient} refused: {response.message}')
    print(f'{patient}: {response.message}')
    return 0
