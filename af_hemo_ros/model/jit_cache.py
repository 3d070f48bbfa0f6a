"""Is the compiled model in numba's on-disk cache? (``cache=True`` on every kernel.)

The first start of a fresh install compiles the integrator (tens of seconds on a slow
machine); later starts load it from the cache. :func:`cache_ready` looks at the cache index
of the entry points the simulator calls, as numba's own cache lookup does (same locator,
index newer than the source), so ``af-hemo run`` can say "compiling the model" only when it will.
"""
from __future__ import annotations

import os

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
