"""Output paths of the study commands, checked before any simulation runs.

A bad --out (a file, under a file, not writable) raises ValueError before anything is written;
a directory this function had to create is removed again if it turns out unusable.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path


def prepare_out_dir(path) -> Path:
    """Create (if needed) and return the output directory; ValueError if it cannot be written."""
    if path is None or str(path).strip() == '':
        raise ValueError('--out must name a directory')
    out = Path(path).expanduser()
    if out.exists() and not out.is_dir():
        raise ValueError(f'output directory {out} exists and is not a directory')
    created = []
    if not out.exists():
        missing = [out] + [p for p in out.parents if not p.exists()]
        try:
            out.mkdir(parents=True)
        except OSError as exc:
            raise ValueError(f'cannot create output directory {out}: {exc.strerror or exc}') from None
        created = [p for p in missing if p.exists()]
    try:
        fd, probe = tempfile.mkstemp(prefix='.af-hemo-write-test-', dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        for p in created:                    # deepest first: leave nothing behind
            try:
                p.rmdir()
            except OSError:
                pass
        raise ValueError(f'output directory {out} is not writable: {exc.strerror or exc}') from None
    return out


def check_output_file(path) -> Path:
    """A file path we are about to write (e.g. --json): parent must be a writable directory."""
    p = Path(path).expanduser()
    if p.is_dir():
        raise ValueError(f'{p} is a directory, not a file')
    parent = p.parent if str(p.parent) else Path('.')
    if not parent.is_dir():
        raise ValueError(f'cannot write {p}: directory {parent} does not exist')
    if not os.access(parent, os.W_OK | os.X_OK) or (p.exists() and not os.access(p, os.W_OK)):
        raise ValueError(f'cannot write {p}: permission denied')
    return p
