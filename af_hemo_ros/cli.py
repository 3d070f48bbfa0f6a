"""The ``af-hemo`` command: one entry point, one module per subcommand.

Each subcommand lives in its own module, which provides ``add_arguments(parser)`` and
``run(args) -> int``. Modules are imported only when their subcommand runs, so ``af-hemo
validate`` never pays for importing rclpy, and the model never depends on ROS.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from af_hemo_ros import __version__
from af_hemo_ros.errors import CliError  # noqa: F401  (re-exported: CliError has lived here)

# name -> (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    'run': ('af_hemo_ros.ros.node', 'run the virtual-patient node with a live summary (Ctrl-C stops)'),
    'validate': ('af_hemo_ros.model.validation', 'sinus-rhythm check against the paper\'s Table 2'),
    'calibrate': ('af_hemo_ros.model.calibration', 'fit the unknown resting parameters on Table 2, 1 MET'),
    'simulate': ('af_hemo_ros.analysis.simulate', 'simulate one configuration and print its 16 variables'),
    'study': ('af_hemo_ros.analysis.protocol', 'run the paper\'s 12-run protocol: tables, VCI, figures'),
    'sensitivity': ('af_hemo_ros.analysis.sensitivity', 'the paper\'s +/-5%% parameter sensitivity check'),
    'record': ('af_hemo_ros.tools.record_command', 'record a patient\'s topics to an MCAP bag '
               '(or: record start [NAME] / record stop inside the node)'),
    'analyze': ('af_hemo_ros.analysis.analyze', 'VCI analysis of recorded MCAP sessions'),
    'play': ('af_hemo_ros.tools.play_command', 'replay a recording on ROS 2 (like ros2 bag play)'),
    'bag': ('af_hemo_ros.tools.bag_command', 'bag info BAG | bag merge BAG... OUT (like ros2 bag info)'),
    'list': ('af_hemo_ros.tools.list_command', 'the patients on the ROS domain'),
    'info': ('af_hemo_ros.tools.info_command', 'a running patient\'s ~/info, readable'),
    'set': ('af_hemo_ros.tools.set_command', 'steer a running patient: set met|hr|rhythm|param VALUE'),
    'reset': ('af_hemo_ros.tools.reset_command', 'reset a running patient (~/reset)'),
    'echo': ('af_hemo_ros.tools.echo_command', 'print a running patient\'s beat|state|events'),
    'scenario': ('af_hemo_ros.controllers.scenario', 'run a closed-loop scenario file and score it'),
    'cohort': ('af_hemo_ros.controllers.cohort', 'virtual AF cohorts on Dask: make a population, run the paper protocol or a scenario per patient'),
    'bridge': ('af_hemo_ros.ros.bridge.command', 'Foxglove WebSocket server for every patient on the domain'),
    'monitor': ('af_hemo_ros.ros.monitor.server', 'bedside-monitor web page (needs the Foxglove server)'),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='af-hemo', description='Virtual atrial-fibrillation patient (Korakianitis-Shi model).')
    parser.add_argument('--version', action='version', version=f'af-hemo {__version__}')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    for name, (_module, help_text) in COMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = build_parser()
    if not argv:
        parser.print_help()
        return 0
    name = argv[0]
    if name not in COMMANDS:
        parser.parse_args(argv[:1])  # --help, --version, or usage error for unknown commands
        return 2
    module_name = COMMANDS[name][0]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name and module_name.startswith(exc.name):
            print(f'af-hemo: the "{name}" command is not available in this build', file=sys.stderr)
            return 2
        raise
    sub = argparse.ArgumentParser(prog=f'af-hemo {name}', description=COMMANDS[name][1].replace('%%', '%'))
    module.add_arguments(sub)
    args = sub.parse_args(argv[1:])
    try:
        return int(module.run(args) or 0)
    except KeyboardInterrupt:
        print('interrupted', file=sys.stderr)
        return 130
    except BrokenPipeError:      # stdout closed early (`af-hemo echo beat | head`): not an error
        import os
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (CliError, ValueError, FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        print(f'af-hemo {name}: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
