"""The paper's published sinus-rhythm numbers (A2017 Table 2), as the study's tables use them.

The data live in one place, the model's ``data/table2_sr.yaml`` (read by
af_hemo_ros.model.validation); this module only re-shapes them to {variable: {MET key: value}}.
"""
from __future__ import annotations

from functools import lru_cache


@lru_cache(maxsize=1)
def table2() -> dict[str, dict[str, float]]:
    """Table 2 as {variable: {"1": v, "4": v, "6": v, "8": v}}."""
    from af_hemo_ros.model.validation import table2 as model_table2
    tab = model_table2()
    return {k: {str(m): float(v) for m, v in zip(tab['met'], values)} for k, values in tab['values'].items()}


def table2_heart_rates_bpm() -> dict[str, float]:
    from af_hemo_ros.model.validation import table2 as model_table2
    tab = model_table2()
    return {str(m): float(hr) for m, hr in zip(tab['met'], tab['heart_rate_bpm'])}
