"""numba's array reference counts as plain (non-atomic) increments in this process — the
default; ``AF_HEMO_ATOMIC_REFCOUNTS=1`` keeps numba's atomic counts.

Every array a compiled function receives is reference-counted when it enters and leaves the
function. numba does that with atomic (lock-prefixed) instructions, and in the integrator's
step loop these were a third of the CPU samples (perf: NRT_incref / NRT_decref). The model's
kernels never release the GIL (no ``nogil``, no ``parallel``; test_architecture.py and
test_model_refcounts.py check it), and numba's C runtime changes a count only from code that
holds the GIL too, so no two threads ever change a count at the same time and plain increments
are exact; the results are bit-identical either way (test_model_refcounts.py compares the bytes).

numba has a switch for this (``nrtdynmod._disable_atomicity``, there to measure the overhead),
but it is broken in numba 0.68: its non-atomic ``nrt_atomic_sub`` returns the count *before*
the decrement while the atomic one (and ``NRT_decref``, which frees the array when the result is
0) expects the count after it, so no array is ever freed (the simulator leaked ~20 KB per beat;
a 1x node's RSS grew 18.6 MiB per minute). :func:`use_plain_refcounts` therefore installs its
own definition of the two increment functions (:func:`_define_plain_inc_dec`: load, add or
subtract 1, store, return the new count) in place of numba's, before numba builds its runtime
(i.e. before the first compiled function runs in the process). If the runtime is already built,
or numba's module no longer has the layout this replaces, it does nothing and the process keeps
numba's atomic counts (:func:`plain_refcounts` says which mode is active). The switch is
process-wide: it would also cover other numba code in the process, which is why it requires
that nothing compiled releases the GIL; no dependency of this project uses numba.
"""
from __future__ import annotations

import os

_installed = False        # True once this process's numba runtime is built with our definition


def plain_requested(environ=os.environ) -> bool:
    """Plain counts unless ``AF_HEMO_ATOMIC_REFCOUNTS=1`` asks for numba's atomic ones."""
    return environ.get('AF_HEMO_ATOMIC_REFCOUNTS') != '1'


def _define_plain_inc_dec(module, op, ordering):
    """``nrt_atomic_add``/``nrt_atomic_sub`` as plain load-modify-store returning the NEW count
    (what ``NRT_decref`` tests against 0), replacing numba's ``_define_atomic_inc_dec``;
    ``ordering`` is unused (no atomic instruction)."""
    from llvmlite import ir
    from numba.core.runtime import nrtdynmod
    word = nrtdynmod._word_type
    fn = ir.Function(module, ir.FunctionType(word, [word.as_pointer()]), name=f'nrt_atomic_{op}')
    [ptr] = fn.args
    builder = ir.IRBuilder(fn.append_basic_block())
    new = getattr(builder, op)(builder.load(ptr), ir.Constant(word, 1))
    builder.store(new, ptr)
    builder.ret(new)
    return fn


def _layout_known(nrt, nrtdynmod) -> bool:
    """numba still builds its increments as this module replaces them (else keep atomic ones)."""
    create = getattr(nrtdynmod, 'create_nrt_module', None)
    return (hasattr(nrt, 'rtsys') and hasattr(nrt.rtsys, '_init')
            and callable(getattr(nrtdynmod, '_define_atomic_inc_dec', None))
            and hasattr(nrtdynmod, '_word_type') and create is not None
            and '_define_atomic_inc_dec' in create.__code__.co_names)


def use_plain_refcounts() -> bool:
    """Make numba's reference counts plain (correct ones) if its runtime is not built yet;
    True if this process uses plain counts afterwards."""
    global _installed
    if _installed:
        return True
    try:
        from numba.core.runtime import nrt, nrtdynmod
    except ImportError:       # pragma: no cover - numba's layout changed
        return False
    if not _layout_known(nrt, nrtdynmod) or nrt.rtsys._init:
        return False          # numba's atomic counts stay (a built runtime cannot change)
    nrtdynmod._define_atomic_inc_dec = _define_plain_inc_dec
    _installed = True
    return True


def plain_refcounts() -> bool:
    """True if this process's numba runtime uses (this module's) plain reference counts."""
    return _installed
