"""numba's array reference counts as plain (non-atomic) increments in this process — OFF by
default, on with ``AF_HEMO_PLAIN_REFCOUNTS=1`` (benchmarks only): in numba's non-atomic mode
memory is not freed (the simulator leaked ~20 KB per beat; a 1x node's RSS grew 18.6 MiB per
minute in ``bench_node.py --soak``), so it measures the cost of atomic counts, nothing more.

Every array a compiled function receives is reference-counted when it enters and leaves the
function. numba does that with atomic (lock-prefixed) instructions, and in the integrator's
step loop these were a third of the CPU samples (perf: NRT_incref / NRT_decref). The model's
kernels never release the GIL (no ``nogil``, no ``parallel``; test_architecture.py checks it),
so no two threads ever change a count at the same time and plain increments are exact; the
results are bit-identical either way (benchmarks/bench_model.py measures both).

numba provides the switch (``nrtdynmod._disable_atomicity``, there to measure this overhead). It
takes effect only if set before numba builds its runtime, i.e. before the first compiled
function runs in the process; :func:`use_plain_refcounts` does nothing (and says so) otherwise,
or if a numba version no longer has it.
"""
from __future__ import annotations


def use_plain_refcounts() -> bool:
    """Make numba's reference counts non-atomic if its runtime is not built yet; True if so."""
    try:
        from numba.core.runtime import nrt, nrtdynmod
    except ImportError:       # pragma: no cover - numba's layout changed
        return False
    if getattr(nrt.rtsys, '_init', True) or not hasattr(nrtdynmod, '_disable_atomicity'):
        return bool(getattr(nrtdynmod, '_disable_atomicity', 0))
    nrtdynmod._disable_atomicity = 1
    return True


def plain_refcounts() -> bool:
    """True if this process's numba runtime uses plain reference counts."""
    from numba.core.runtime import nrtdynmod
    return bool(getattr(nrtdynmod, '_disable_atomicity', 0))
