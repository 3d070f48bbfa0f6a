"""JSON output of the study commands: NaN/inf become null, floats stay plain Python floats."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np


def json_safe(obj):
    """A copy of ``obj`` that json.dump accepts: numpy scalars -> float/int, NaN/inf -> None."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else None
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    return obj


def write_json(path, obj) -> Path:
    path = Path(path)
    path.write_text(json.dumps(json_safe(obj), indent=2, allow_nan=False) + '\n')
    return path


def nan_if_none(x) -> float:
    return math.nan if x is None else float(x)
