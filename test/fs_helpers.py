"""File systems that fail on purpose: a tiny tmpfs (disk full) and a read-only tmpfs.

Mounting needs root (CI and the development machine run as root); elsewhere the tests that
need a real mount are skipped and the storage-layer injections in the same modules still run.
"""
from __future__ import annotations

import contextlib
import os
import subprocess
from pathlib import Path

import pytest


def _run(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run(list(argv), capture_output=True, text=True)


@contextlib.contextmanager
def mounted_tmpfs(directory: Path, size: str = '700k', read_only: bool = False):
    """Mount a tmpfs of ``size`` on ``directory`` for the block; unmount afterwards (lazily if
    something still holds a file open, so the test run never leaves a mount behind)."""
    if os.geteuid() != 0:
        pytest.skip('mounting a tmpfs needs root')
    directory.mkdir(parents=True, exist_ok=True)
    options = f'size={size}' + (',ro' if read_only else '')
    done = _run('mount', '-t', 'tmpfs', '-o', options, 'tmpfs', str(directory))
    if done.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {done.stderr.strip()}')
    try:
        yield directory
    finally:
        if _run('umount', str(directory)).returncode != 0:
            _run('umount', '-l', str(directory))
