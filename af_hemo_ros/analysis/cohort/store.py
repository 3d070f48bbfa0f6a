"""Where a cohort run keeps its results, so that a killed run resumes where it stopped.

``DIR/run.json``       what the run is (cohort digest, protocol, beats, ...); a resumed run
                       must match it, else it is refused (one line, exit 2)
``DIR/journal.jsonl``  one line per finished task (its key and its result row), appended and
                       fsync'ed as each task finishes; a line cut short by a kill is dropped
``DIR/*.parquet``      the tables, written from the journal at the end

JSON keeps floats exactly (shortest round-trip repr), so rows read back from the journal are
bit-identical to freshly computed ones.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

RUN_FILE = 'run.json'
JOURNAL_FILE = 'journal.jsonl'


class Journal:
    def __init__(self, out_dir: Path, run_info: dict):
        self.dir = Path(out_dir)
        self.path = self.dir / JOURNAL_FILE
        info_path = self.dir / RUN_FILE
        if info_path.exists():
            try:
                previous = json.loads(info_path.read_text())
            except (OSError, ValueError):
                previous = None
            if previous != run_info:
                diff = sorted(k for k in set(run_info) | set(previous or {})
                              if (previous or {}).get(k) != run_info.get(k))
                raise ValueError(f'{self.dir} holds another cohort run (differs in: '
                                 f'{", ".join(diff) or "run.json"}); use another --out directory')
        else:
            info_path.write_text(json.dumps(run_info, indent=2, sort_keys=True) + '\n')
        self.rows: dict[str, dict] = {}
        self._read()
        self._file = open(self.path, 'a', encoding='utf-8')

    def _read(self) -> None:
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        good = 0
        # every complete entry ends with a newline; the piece after the last one was cut short
        for line in data.split(b'\n')[:-1]:
            if line.strip():
                try:
                    entry = json.loads(line)
                    self.rows[entry['key']] = entry['row']
                except (ValueError, KeyError, TypeError):
                    break
            good += len(line) + 1
        if good < len(data):
            with open(self.path, 'r+b') as f:
                f.truncate(good)

    def append(self, key: str, row: dict) -> None:
        self._file.write(json.dumps({'key': key, 'row': row}, allow_nan=True) + '\n')
        self._file.flush()
        os.fsync(self._file.fileno())
        self.rows[key] = row

    def close(self) -> None:
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def write_table(rows: list[dict], path: Path) -> Path:
    """Rows (dicts with the same keys) as a Parquet file."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    columns = list(rows[0]) if rows else []
    table = pa.table({c: [r[c] for r in rows] for c in columns})
    pq.write_table(table, path)
    return path


def read_table(path: Path) -> list[dict]:
    import pyarrow.parquet as pq
    return pq.read_table(path).to_pylist()


def same_rows(a: list[dict], b: list[dict], ignore=('wall_s',)) -> bool:
    """Bit-for-bit equality of two result tables, ignoring the timing columns (NaN == NaN)."""
    if len(a) != len(b):
        return False
    for ra, rb in zip(a, b):
        if set(ra) != set(rb):
            return False
        for k in ra:
            if k in ignore:
                continue
            x, y = ra[k], rb[k]
            if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
                continue
            if x != y:
                return False
    return True
