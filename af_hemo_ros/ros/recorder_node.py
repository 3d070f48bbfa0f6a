"""Standalone recorder: ``recorder`` / ``af-hemo record`` — a virtual_patient's topics to MCAP.

Subscribes to ``<node>/state``, ``<node>/beat``, ``<node>/events``, ``<node>/info`` (and
``<node>/waveforms`` with ``--waveforms``) and writes them with :class:`BagRecorder` into
``<out>/<name>/``. Messages are taken as raw CDR (``raw=True``: no decode/encode round trip)
and stamped with their ``header.stamp`` (log time = publish time = sample time). A channel is
registered when its first message arrives, with the QoS the publisher offers (as rosbag2's
recorder does). The first ``~/info`` message adds the patient's model version, seed, rhythm and
parameter set to the bag's provenance record.

Stops cleanly — file finished, metadata.yaml written — on Ctrl-C, SIGTERM, or after
``--duration`` seconds of wall time counted from the first recorded message (so a recorder
started before its patient, or slowed by DDS discovery, still holds S seconds of data). One file per recording unless ``--max-bag-duration`` /
``--max-bag-size-mb`` ask for splits; the chunk in progress is flushed and fsync'ed every
``--flush-interval`` (1 s) of wall time, so a SIGKILL loses at most about that much, and the
reader (``af-hemo analyze``, ``bag info``, ``play``, ``bag merge``) recovers the rest.
"""
from __future__ import annotations

import argparse
import atexit
import os
import shlex
import struct
import sys
import time

from af_hemo_ros import __version__
from af_hemo_ros.recording.bag import (DEFAULT_FLUSH_INTERVAL_S, DEFAULT_MIN_SPLIT_WALL_SECONDS,
                                       BagRecorder)
from af_hemo_ros.timebase import NS_PER_S, join_ns

# topic suffix -> message type name (af_hemo_msgs)
TOPICS = {'state': 'HemodynamicState', 'beat': 'BeatMetrics', 'events': 'PatientEvent', 'info': 'PatientInfo'}
WAVEFORM_TOPIC = ('waveforms', 'WaveformChunk')
NO_DATA_HINT_S = 5.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--out', default='./recordings', metavar='DIR',
                        help='recording directory; the bag goes into DIR/NAME/ (default ./recordings)')
    parser.add_argument('--name', default='', metavar='NAME',
                        help='bag name, one path component (default af_hemo_YYYYmmdd_HHMMSS)')
    parser.add_argument('--node', default='/virtual_patient', metavar='NODE',
                        help='fully qualified name of the virtual_patient node (default /virtual_patient)')
    parser.add_argument('--duration', type=float, default=None, metavar='S',
                        help='stop S seconds of wall time after the first recorded message (default: until Ctrl-C / SIGTERM)')
    parser.add_argument('--waveforms', action='store_true', help='also record <node>/waveforms')
    parser.add_argument('--max-bag-duration', '--split-seconds', dest='max_bag_duration', type=float,
                        default=0.0, metavar='S',
                        help='start a new file every S seconds of sample time (default 0: one file)')
    parser.add_argument('--max-bag-size-mb', '--split-mb', dest='max_bag_size_mb', type=float,
                        default=0.0, metavar='MB',
                        help='... or every MB megabytes of message data (default 0: one file)')
    parser.add_argument('--flush-interval', type=float, default=DEFAULT_FLUSH_INTERVAL_S, metavar='S',
                        help='flush and fsync the data at least every S seconds of wall time '
                             '(default %(default)g): a killed recorder loses at most about that')
    parser.add_argument('--min-split-wall-seconds', type=float, default=DEFAULT_MIN_SPLIT_WALL_SECONDS,
                        metavar='S', help='never split more often than every S wall seconds '
                                          '(default %(default)g)')
    parser.add_argument('--compression', choices=('none', 'zstd'), default='none',
                        help='chunk compression (default none, like rosbag2)')
    parser.add_argument('--quiet', action='store_true', help='no progress output')


def stamp_from_cdr_header(data: bytes) -> int | None:
    """``header.stamp`` [ns] of a CDR message whose first field is a std_msgs/Header."""
    if len(data) < 12 or data[0] != 0:
        return None
    sec, nanosec = struct.unpack_from('<iI' if data[1] & 1 else '>iI', data, 4)
    stamp = join_ns(sec, nanosec)
    return stamp if stamp >= 0 and nanosec < NS_PER_S else None


def node_topics(node_name: str, waveforms: bool) -> dict[str, str]:
    """Topic name -> ``af_hemo_msgs/msg/Type`` for a virtual_patient node."""
    if not node_name or not node_name.strip('/'):
        raise ValueError(f'invalid node name {node_name!r}')
    base = '/' + node_name.strip().strip('/')
    items = list(TOPICS.items()) + ([WAVEFORM_TOPIC] if waveforms else [])
    return {f'{base}/{suffix}': f'af_hemo_msgs/msg/{type_}' for suffix, type_ in items}


class PatientTopicRecorder:
    """Subscriptions of one rclpy node feeding a BagRecorder (no spinning of its own)."""

    def __init__(self, node, recorder: BagRecorder, topics: dict[str, str]):
        import importlib

        from af_hemo_ros.ros.qos import LATCHED_QOS, SUBSCRIBER_QOS
        self.node = node
        self.recorder = recorder
        self.counts = {topic: 0 for topic in topics}
        self._registered: set[str] = set()
        self._subscriptions = []
        msgs = importlib.import_module('af_hemo_msgs.msg')
        for topic, type_name in topics.items():
            msg_type = getattr(msgs, type_name.rsplit('/', 1)[1])
            qos = LATCHED_QOS if topic.endswith('/info') else SUBSCRIBER_QOS
            self._subscriptions.append(node.create_subscription(
                msg_type, topic, self._callback(topic, msg_type, qos), qos, raw=True))

    def _callback(self, topic, msg_type, qos):
        def on_message(data: bytes):
            if self.recorder.closed:
                return
            if topic not in self._registered:
                self._register(topic, msg_type, qos)
            stamp = stamp_from_cdr_header(data)
            if stamp is None:
                stamp = self.node.get_clock().now().nanoseconds
            self.recorder.write_serialized(topic, data, stamp)
            self.counts[topic] += 1
            if topic.endswith('/info'):
                self._note_info(data, msg_type)
        return on_message

    def _register(self, topic, msg_type, fallback_qos):
        # record what the publishers offer (rosbag2 does the same); our own QoS if none is known yet
        offered = [info.qos_profile for info in self.node.get_publishers_info_by_topic(topic)]
        self.recorder.add_topic(topic, msg_type, offered or fallback_qos)
        self._registered.add(topic)

    def _note_info(self, data, msg_type):
        from rclpy.serialization import deserialize_message
        info = deserialize_message(data, msg_type)
        self.recorder.update_provenance({
            'model_name': info.model_name, 'model_version': info.model_version, 'rhythm': info.rhythm,
            'seed': str(info.seed), 'real_time_factor': repr(info.real_time_factor),
            'state_rate_hz': repr(info.state_rate_hz), 'sample_rate_hz': repr(info.sample_rate_hz),
            'parameters_yaml': info.parameters_yaml})


def run(args: argparse.Namespace) -> int:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from af_hemo_ros.ros.spin import SignalStop

    if args.duration is not None and not args.duration > 0:
        raise ValueError(f'--duration must be positive, got {args.duration}')
    topics = node_topics(args.node, args.waveforms)
    provenance = {'recorder': f'af_hemo_ros recorder {__version__}', 'source_node': args.node,
                  'command_line': shlex.join(sys.argv),
                  'recorded_at_utc': time.strftime('%Y-%m-%dT%H:%M:%SZ', time.gmtime())}
    for flag, value in (('--max-bag-duration', args.max_bag_duration), ('--max-bag-size-mb', args.max_bag_size_mb)):
        if not value >= 0:
            raise ValueError(f'{flag} must be >= 0 (0: no split), got {value:g}')
    if not args.flush_interval > 0:
        raise ValueError(f'--flush-interval must be positive, got {args.flush_interval:g}')
    recorder = BagRecorder(args.out, args.name, provenance, split_seconds=args.max_bag_duration,
                           split_bytes=int(args.max_bag_size_mb * 1024 * 1024), compression=args.compression,
                           min_split_wall_seconds=args.min_split_wall_seconds,
                           flush_interval_s=args.flush_interval)
    atexit.register(recorder.close)  # any way out of the process still finishes the file
    stop = SignalStop().install()   # signals only set a flag; the loop closes the file
    context = rclpy.Context()
    rclpy.init(args=getattr(args, 'ros_args', None), context=context,
               signal_handler_options=SignalHandlerOptions.NO)
    node = executor = None
    try:
        node = rclpy.create_node(f'af_hemo_recorder_{os.getpid()}', context=context)
        topic_recorder = PatientTopicRecorder(node, recorder, topics)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        if not args.quiet:
            print(f'recording {recorder.path} ({", ".join(topics)}); Ctrl-C stops', flush=True)
        start = time.monotonic()
        first_message_at = None   # the --duration clock starts with the data, not with discovery
        hinted = False
        while not stop.requested:
            now = time.monotonic()
            elapsed = now - start
            if first_message_at is None and recorder.message_count:
                first_message_at = now
            if args.duration is not None and first_message_at is not None \
                    and now - first_message_at >= args.duration:
                break
            executor.spin_once(timeout_sec=0.05)
            recorder.flush_if_due()
            if not hinted and elapsed > NO_DATA_HINT_S and not any(topic_recorder.counts.values()):
                hinted = True
                if not args.quiet:
                    print(f'no messages from {args.node} yet: is the node running on this '
                          f'ROS_DOMAIN_ID ({os.environ.get("ROS_DOMAIN_ID", "0")})?', file=sys.stderr, flush=True)
    finally:
        recorder.close()
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        stop.restore()
    if not args.quiet:
        counts = ', '.join(f'{t.rsplit("/", 1)[1]} {n}' for t, n in topic_recorder.counts.items())
        print(f'wrote {recorder.path}: {recorder.message_count} messages ({counts}) in '
              f'{len(recorder.files)} file(s)', flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Console script ``recorder`` (ROS arguments after ``--ros-args`` are passed to rclpy)."""
    from rclpy.utilities import remove_ros_args
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog='recorder', description=__doc__.split('\n')[0])
    add_arguments(parser)
    args = parser.parse_args(remove_ros_args(['recorder'] + argv)[1:])
    args.ros_args = ['recorder'] + argv
    try:
        return run(args)
    except (ValueError, FileNotFoundError, PermissionError) as exc:
        print(f'recorder: error: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
