"""Draw a cohort: N patients from the population, each screened at its 1-MET steady state.

Round r screens, in parallel on the engine, one candidate for every patient slot still open
(slot i's candidate of attempt a is drawn from (seed, i, a), see population.draw_patient); a
candidate is kept when its steady state exists and its MAP and CO lie in the population's
screen ranges, otherwise slot i draws attempt a + 1 in the next round. So the cohort depends
only on (population, seed, N) and the shipped base parameters, never on the number of workers.
"""
from __future__ import annotations

from collections import Counter

import numpy as np

from af_hemo_ros.analysis.cohort.patients import Cohort, Patient, patient_parameter_dict
from af_hemo_ros.analysis.cohort.population import Population, draw_patient
from af_hemo_ros.analysis.engine import Engine

SCREEN_BEATS = 10     # constant-RR beats averaged after the steady state is reached
NO_STEADY_STATE = 'no_steady_state'


def screen_candidate(task: dict) -> dict:
    """The 1-MET steady state of one candidate (AF: passive atria, constant RR at rest).

    ``task``: {'parameters': dict, 'resting_hr_bpm': float, 'map_range', 'co_range'}.
    Returns {'MAP_mmhg', 'CO_l_min', 'steady_state_beats', 'reject': reason or None}.
    """
    from af_hemo_ros.analysis.runner import STEADY_STATE_MAX_BEATS, STEADY_STATE_TOL, STUDY_RTOL
    from af_hemo_ros.model import NumericalInstabilityError, Parameters, Simulator, parameters_at_met
    from af_hemo_ros.model.metrics import summarize

    rr = 60.0 / task['resting_hr_bpm']
    try:
        params = parameters_at_met(Parameters.from_dict(task['parameters']), 1.0)
        sim = Simulator(params, atria_active=False, rtol=STUDY_RTOL)
        beats = sim.reset_to_steady_state(rr_s=rr, tol=STEADY_STATE_TOL, max_beats=STEADY_STATE_MAX_BEATS)
        summary = summarize(sim.run_beats(np.full(SCREEN_BEATS, rr)))
    except (RuntimeError, NumericalInstabilityError, ValueError):
        return {'MAP_mmhg': float('nan'), 'CO_l_min': float('nan'), 'steady_state_beats': -1,
                'reject': NO_STEADY_STATE}
    map_mmhg, co = summary['P_sas']['mean'], summary['CO']['mean']
    reject = None
    if not task['map_range'][0] <= map_mmhg <= task['map_range'][1]:
        reject = 'MAP_mmhg'
    elif not task['co_range'][0] <= co <= task['co_range'][1]:
        reject = 'CO_l_min'
    return {'MAP_mmhg': float(map_mmhg), 'CO_l_min': float(co), 'steady_state_beats': int(beats),
            'reject': reject}


class CohortImpossible(ValueError):
    """A patient slot found no acceptable candidate within max_draws."""


def make_cohort(population: Population, n_patients: int, seed: int, base_parameters: dict,
                engine: Engine, progress=None) -> Cohort:
    """Draw and screen until every one of the n_patients slots holds an accepted patient."""
    attempts = {i: 0 for i in range(n_patients)}
    accepted: dict[int, Patient] = {}
    rejected: Counter = Counter()
    draws = 0
    while attempts:
        slots = sorted(attempts)
        candidates, tasks = {}, []
        for i in slots:
            factors, rr_seed = draw_patient(population, seed, i, attempts[i])
            candidates[i] = (factors, rr_seed)
            tasks.append({'parameters': patient_parameter_dict(base_parameters, population, factors),
                          'resting_hr_bpm': factors['resting_hr_bpm'],
                          'map_range': population.map_range_mmhg, 'co_range': population.co_range_l_min})
        results = engine.map(screen_candidate, tasks,
                             on_result=(lambda i, r: progress(1) if r['reject'] is None else None) if progress else None,
                             name=lambda t: f'screening (resting {t["resting_hr_bpm"]:.1f} bpm)')
        draws += len(slots)
        for i, res in zip(slots, results):
            if res['reject'] is None:
                factors, rr_seed = candidates[i]
                accepted[i] = Patient(f'p{i:04d}', rr_seed, factors,
                                      {'MAP_mmhg': res['MAP_mmhg'], 'CO_l_min': res['CO_l_min']})
                del attempts[i]
            else:
                rejected[res['reject']] += 1
                attempts[i] += 1
                if attempts[i] >= population.max_draws:
                    raise CohortImpossible(
                        f'patient slot {i}: no candidate out of {population.max_draws} draws had a '
                        f'physiological 1-MET steady state (MAP {population.map_range_mmhg}, CO '
                        f'{population.co_range_l_min}); rejected so far: {dict(rejected)}; widen '
                        'the screen or narrow the distributions')
    return Cohort(seed, population, dict(base_parameters), [accepted[i] for i in range(n_patients)],
                  draws, dict(sorted(rejected.items())))
