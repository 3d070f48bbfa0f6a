#!/usr/bin/env python3
"""Compare two result JSON files number for number, bit for bit.

    scripts/compare_results.py BEFORE.json AFTER.json [--ignore KEY ...] [--rtol R]

Walks both documents in parallel and reports every path where they differ: a different
structure (missing key, different list length, different type) or a different number. Numbers
are compared exactly (IEEE bits, so 0.0 vs -0.0 and NaN payloads count, NaN equals NaN)
unless --rtol is given. Keys named with --ignore (at any depth) are skipped: wall times,
dates, versions. Exit status 0 if identical, 1 if not, 2 on bad input.

Used to check that a refactoring changed no number (`af-hemo validate --json`, the
results.json of a fixed-seed `af-hemo study`).
"""
from __future__ import annotations

import argparse
import json
import math
import struct
import sys

DEFAULT_IGNORE = ('wall_s', 'beats_per_s', 'created', 'date', 'elapsed_s', 'version', 'model_version', 'jobs',
                  'command', 'out', 'host')


def _bits(x: float) -> bytes:
    return struct.pack('<d', x)


def _same_number(a, b, rtol: float | None) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return a is b
    fa, fb = float(a), float(b)
    if math.isnan(fa) and math.isnan(fb):
        return True
    if rtol is None:
        return type(a) is type(b) and _bits(fa) == _bits(fb)
    return abs(fa - fb) <= rtol * max(abs(fa), abs(fb))


def differences(a, b, ignore: set[str], rtol: float | None, path: str = '$'):
    """Yield (path, description) for every difference between two JSON values."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            if k in ignore:
                continue
            if k not in a or k not in b:
                yield f'{path}.{k}', 'only in ' + ('AFTER' if k not in a else 'BEFORE')
            else:
                yield from differences(a[k], b[k], ignore, rtol, f'{path}.{k}')
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            yield path, f'length {len(a)} vs {len(b)}'
        for i, (x, y) in enumerate(zip(a, b)):
            yield from differences(x, y, ignore, rtol, f'{path}[{i}]')
    elif isinstance(a, (int, float)) and isinstance(b, (int, float)):
        if not _same_number(a, b, rtol):
            yield path, f'{a!r} vs {b!r}'
    elif a != b:
        yield path, f'{a!r} vs {b!r}'


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('before')
    ap.add_argument('after')
    ap.add_argument('--ignore', action='append', default=[],
                    help=f'key to skip at any depth (always skipped: {", ".join(DEFAULT_IGNORE)})')
    ap.add_argument('--rtol', type=float, default=None, help='compare within this relative tolerance')
    args = ap.parse_args(argv)
    try:
        docs = [json.loads(open(p).read()) for p in (args.before, args.after)]
    except (OSError, ValueError) as exc:
        print(f'compare_results: error: {exc}', file=sys.stderr)
        return 2
    diffs = list(differences(*docs, set(DEFAULT_IGNORE) | set(args.ignore), args.rtol))
    n_numbers = sum(1 for _ in _numbers(docs[0]))
    for where, what in diffs[:50]:
        print(f'DIFF {where}: {what}')
    if len(diffs) > 50:
        print(f'... {len(diffs) - 50} more')
    how = 'bitwise' if args.rtol is None else f'within rtol {args.rtol:g}'
    print(f'{"IDENTICAL" if not diffs else "DIFFERENT"} ({how}): {len(diffs)} difference(s), '
          f'{n_numbers} numbers in {args.before}')
    return 0 if not diffs else 1


def _numbers(x):
    if isinstance(x, dict):
        for v in x.values():
            yield from _numbers(v)
    elif isinstance(x, list):
        for v in x:
            yield from _numbers(v)
    elif isinstance(x, (int, float)) and not isinstance(x, bool):
        yield x


if __name__ == '__main__':
    sys.exit(main())
