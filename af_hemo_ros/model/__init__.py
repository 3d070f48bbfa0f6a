"""ROS-free Korakianitis & Shi heart/circulation model (see docs/model.md)."""

from .jit_cache import ensure_fresh_cache
from .refcounts import plain_requested, use_plain_refcounts

ensure_fresh_cache()      # before any compiled kernel is loaded from numba's on-disk cache
if plain_requested():
    use_plain_refcounts()     # before the first kernel runs (model/refcounts.py)

from .circulation import N_STATE, SIGNAL_NAMES, SIGNAL_UNITS, STATE_NAMES, initial_state, total_volume  # noqa: E402
from .exercise import exercise_heart_rate, parameters_at_met  # noqa: E402
from .metrics import METRIC_NAMES, METRIC_UNITS, RESULT_KEYS, RESULT_UNITS, BeatMetrics, summarize  # noqa: E402
from .parameters import Parameters, default_parameters, load_parameters, save_parameters  # noqa: E402
from .simulator import BeatResult, NumericalInstabilityError, Simulator, run_to_steady_state  # noqa: E402

__all__ = [
    'Parameters', 'default_parameters', 'load_parameters', 'save_parameters', 'parameters_at_met',
    'exercise_heart_rate', 'Simulator', 'BeatResult', 'NumericalInstabilityError', 'BeatMetrics',
    'summarize', 'run_to_steady_state', 'SIGNAL_NAMES', 'SIGNAL_UNITS', 'METRIC_NAMES',
    'METRIC_UNITS', 'RESULT_KEYS', 'RESULT_UNITS', 'STATE_NAMES', 'N_STATE', 'initial_state',
    'total_volume',
]
