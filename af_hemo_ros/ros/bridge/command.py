"""``af-hemo bridge``: the Foxglove WebSocket server on its own (for patients started otherwise).

Prints one line ``af-hemo bridge: Foxglove WebSocket server on ws://HOST:PORT`` once it listens
(launchers and tests wait for it), then serves until Ctrl-C / SIGTERM.
"""
from __future__ import annotations

import argparse

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

from af_hemo_ros.errors import CliError
from af_hemo_ros.ros.bridge.server import DISCOVERY_PERIOD_S, FoxgloveBridge
from af_hemo_ros.ros.spin import SignalStop, spin_until_stopped
from af_hemo_ros.ros.web_address import DEFAULT_HOST, check_bind_address, ws_url

DEFAULT_PORT = 8765
EXECUTORS = ('events', 'single')
READY_PREFIX = 'af-hemo bridge: Foxglove WebSocket server on '


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--host', default=DEFAULT_HOST,
                        help=f'address to listen on (default {DEFAULT_HOST}; anything else, e.g. '
                             '0.0.0.0, exposes the patients and their controls to the network)')
    parser.add_argument('--port', type=int, default=DEFAULT_PORT,
                        help=f'TCP port (default {DEFAULT_PORT}; 0 = any free port)')
    parser.add_argument('--executor', choices=EXECUTORS, default='events',
                        help='rclpy executor: events (rclpy.experimental.EventsExecutor, the least '
                             'CPU per forwarded message; default) or single (SingleThreadedExecutor)')
    parser.add_argument('--discovery-period', type=float, default=DISCOVERY_PERIOD_S,
                        help=f'seconds between looks at the ROS graph (default {DISCOVERY_PERIOD_S:g})')


def run(args: argparse.Namespace) -> int:
    check_bind_address(args.host, args.port)
    if not 0.05 <= args.discovery_period <= 60:
        raise CliError(f'--discovery-period must be in [0.05, 60] s, got {args.discovery_period:g}')
    with SignalStop() as stop:
        context = rclpy.context.Context()
        rclpy.init(args=['af-hemo-bridge'], context=context,
                   signal_handler_options=SignalHandlerOptions.NO)
        executor = (EventsExecutor(context=context) if args.executor == 'events'
                    else SingleThreadedExecutor(context=context))
        bridge = None
        try:
            try:
                bridge = FoxgloveBridge(context, args.host, args.port,
                                        discovery_period_s=args.discovery_period)
            except RuntimeError as exc:     # foxglove-sdk: address in use, bad address
                raise CliError(f'cannot listen on {args.host}:{args.port}: {exc}') from None
            executor.add_node(bridge.node)
            print(READY_PREFIX + ws_url(args.host, bridge.port), flush=True)
            spin_until_stopped(executor, context, stop)
        except ExternalShutdownException:
            pass
        finally:
            if bridge is not None:
                executor.remove_node(bridge.node)
                bridge.close()
            executor.shutdown(timeout_sec=5.0)
            rclpy.try_shutdown(context=context)
    return 0
