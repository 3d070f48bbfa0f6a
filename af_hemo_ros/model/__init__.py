"""ROS-free Korakianitis & Shi heart/circulation model (see docs/model.md)."""
from .circulation import N_STATE, SIGNAL_NAMES, SIGNAL_UNITS, STATE_NAMES, initial_state, total_volume
from .exercise import exercise_heart_rate, parameters_at_met
from .metrics import METRIC_NAMES, METRIC_UNITS, RESULT_KEYS, RESULT_UNITS, BeatMetrics, summarize
from .parameters import Parameters, default_parameters, load_parameters, save_parameters
from .simulator import BeatResult, NumericalInstabilityError, Simulator, run_to_steady_state

__all__ = [
    'Parameters', 'default_parameters', 'load_parameters', 'save_parameters', 'parameters_at_met',
    'exercise_heart_rate', 'Simulator', 'BeatResult', 'NumericalInstabilityError', 'BeatMetrics',
    'summarize', 'run_to_steady_state', 'SIGNAL_NAMES', 'SIGNAL_UNITS', 'METRIC_NAMES',
    'METRIC_UNITS', 'RESULT_KEYS', 'RESULT_UNITS', 'STATE_NAMES', 'N_STATE', 'initial_state',
    'total_volume',
]
