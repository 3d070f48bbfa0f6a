"""numba's on-disk cache (``cache=True`` on every kernel): kept consistent, and queried.

* Consistent: numba invalidates a cached function only when *its own* source file changes, not
  when a function it calls from another module does: integrator.py compiles heart.py,
  circulation.py, valves.py and linsolve.py into its kernels, so after an edit to heart.py alone
  the old compiled code would keep running (checked: a callee edited in another file leaves the
  caller's cached result unchanged). Importing the model package therefore runs
  :func:`ensure_fresh_cache`: it compares a hash of every model source file with the hash the
  cache was built from and, on a mismatch, deletes the cache files so numba recompiles once
  (a hash of ~100 kB per process start).
* Queried: the first start of a fresh install compiles the integrator (tens of seconds on a slow
  machine); later starts load it from the cache. :func:`cache_ready` looks at the cache index
  of the entry points the simulator calls, as numba's own cache lookup does (same locator,
  index newer than the source), so ``af-hemo run`` can say "compiling the model" only when it will.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

MODEL_DIR = Path(__file__).resolve().parent
STAMP_NAME = 'jit_sources.sha256'     # kept in __pycache__, where numba puts the cache files


def sources_digest(source_dir: Path = MODEL_DIR) -> str:
    """SHA-256 over the names and contents of the Python sources in ``source_dir``."""
    h = hashlib.sha256()
    for path in sorted(Path(source_dir).glob('*.py')):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def ensure_fresh_cache(source_dir: Path = MODEL_DIR) -> bool:
    """Delete numba cache files built from other sources; True if any were deleted."""
    cache_dir = Path(source_dir) / '__pycache__'
    stamp = cache_dir / STAMP_NAME
    digest = sources_digest(source_dir)
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    dropped = False
    for path in list(cache_dir.glob('*.nbi')) + list(cache_dir.glob('*.nbc')):
        try:
            path.unlink()
            dropped = True
        except OSError:
            pass
    try:     # atomically, so concurrent processes never read half a stamp
        cache_dir.mkdir(exist_ok=True)
        tmp = cache_dir / f'{STAMP_NAME}.{os.getpid()}'
        tmp.write_text(digest)
        os.replace(tmp, stamp)
    except OSError:
        pass     # read-only install: numba then caches elsewhere (or not at all)
    return dropped


ENTRY_POINTS = ('integrate_beat', 'run_beats_kernel')


def cache_ready() -> bool | None:
    """True: the entry points will load from the cache; False: they will compile; None: unknown
    (numba internals changed)."""
    from af_hemo_ros.model import integrator
    source_mtime = os.path.getmtime(integrator.__file__)
    try:
        for name in ENTRY_POINTS:
            index = getattr(integrator, name)._cache._cache_file._index_path
            if not os.path.exists(index) or os.path.getmtime(index) < source_mtime:
                return False
    except AttributeError:
        return None
    return True


def main() -> int:       # `python -m af_hemo_ros.model.jit_cache`: prints True/False/None
    print(cache_ready())
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
