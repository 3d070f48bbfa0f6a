"""``af-hemo play BAG``: replay a recording on ROS 2 like ``ros2 bag play`` (recorded QoS, the
latched ``~/info`` latched again, ``/clock`` from the bag's time). Ctrl-C stops (exit 0)."""
from __future__ import annotations

import argparse
import os
import sys

from af_hemo_ros.errors import CliError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', metavar='BAG', help='bag directory, metadata.yaml or .mcap file')
    parser.add_argument('--rate', type=float, default=1.0, metavar='X',
                        help='bag seconds per wall second (default 1)')
    parser.add_argument('--loop', action='store_true', help='start again at the end, until Ctrl-C')
    parser.add_argument('--start', type=float, default=0.0, metavar='S',
                        help='start S seconds into the recording (default 0)')
    parser.add_argument('--topics', nargs='+', metavar='T', default=None,
                        help='play only these topics (default: all)')
    parser.add_argument('--clock-hz', type=float, default=100.0, metavar='HZ',
                        help='/clock messages per wall second (default 100; 0: no /clock)')
    parser.add_argument('--wait-for-subscribers', action='store_true',
                        help='start only once every played topic and /clock has a subscriber')
    parser.add_argument('--quiet', action='store_true', help='no progress output')


def run(args: argparse.Namespace) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from af_hemo_ros.ros.player import BagPlayer
    from af_hemo_ros.ros.spin import SignalStop
    if not args.rate > 0:      # before touching ROS or the files
        raise CliError(f'--rate must be positive, got {args.rate:g}')
    if not args.start >= 0:
        raise CliError(f'--start must be >= 0, got {args.start:g}')
    context = rclpy.context.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(f'af_hemo_player_{os.getpid()}', context=context,
                             start_parameter_services=False)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        with SignalStop() as stop:
            player = BagPlayer(node, args.bag, rate=args.rate, start_offset_s=args.start, loop=args.loop,
                               topics=args.topics, clock_hz=args.clock_hz)
            for text in player.recording.warnings:
                print(f'af-hemo play: warning: {text}', file=sys.stderr)
            if args.wait_for_subscribers:
                if not args.quiet:
                    print('waiting for subscribers on ' + ', '.join(player.topics + ['/clock']), flush=True)
                while not player.subscribers_matched() and not stop.requested:
                    executor.spin_once(timeout_sec=0.05)
            length_s = player.length_s
            if not args.quiet:
                print(f'playing {args.bag}: {len(player.topics)} topic(s), {length_s:.3f} s at rate '
                      f'{args.rate:g}{" (loop)" if args.loop else ""}; Ctrl-C stops', flush=True)
            stats = player.play(stop=lambda: stop.requested)
            player.wait_for_delivery()
        if not args.quiet:
            counts = ', '.join(f'{t} {n}' for t, n in stats.published.items())
            print(f'published {sum(stats.published.values())} messages ({counts}), '
                  f'{stats.clock_messages} /clock', flush=True)
    finally:
        executor.remove_node(node)
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    return 0
