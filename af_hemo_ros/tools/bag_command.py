"""``af-hemo bag info BAG`` (what ``ros2 bag info`` prints) and ``af-hemo bag merge BAG... OUT``
(split files or several bags into one bag, one file, fresh metadata.yaml). No ROS needed."""
from __future__ import annotations

import argparse
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest='verb', metavar='VERB', required=True)
    info = sub.add_parser('info', help='duration, start/end, per-topic type and count, files, size')
    info.add_argument('bag', metavar='BAG', help='bag directory, metadata.yaml or .mcap file')
    merge = sub.add_parser('merge', help='join bags (e.g. split files) into one new bag')
    merge.add_argument('inputs', nargs='+', metavar='BAG', help='bags or .mcap files, in any order')
    merge.add_argument('out', metavar='OUT', help='the new bag directory (must not exist)')
    merge.add_argument('--quiet', action='store_true', help='print only warnings and errors')


def run(args: argparse.Namespace) -> int:
    if args.verb == 'info':
        from af_hemo_ros.recording.bag_info import format_summary, summarize_bag
        print(format_summary(summarize_bag(args.bag)))
        return 0
    from af_hemo_ros.recording.merge import merge_bags
    result = merge_bags(args.inputs, args.out)
    for text in result.warnings:
        print(f'af-hemo bag merge: warning: {text}', file=sys.stderr)
    if not args.quiet:
        dup = f', {result.duplicates} duplicate(s) dropped' if result.duplicates else ''
        print(f'wrote {result.path}: {result.messages} messages in {len(result.files)} file(s){dup}')
    return 0
