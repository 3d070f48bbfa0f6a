"""The recorded protocol reproduces `af-hemo study` (issue 6): examples/record_protocol.py at
small N. The node draws the study's RR series at every level (seed restart + rr_block_beats in
the same set_parameters call as the MET / resting-HR change), so RR and mean RR agree exactly.
The VCIs differ only because the node goes on from the previous level while the study starts
each run at its steady state: after the warm-up beats the per-beat values still differ at the
level of the integrator tolerance (docs/recording.md)."""
import importlib.util
from pathlib import Path

import pytest

from af_hemo_ros.analysis.runner import DEFAULT_WARMUP_BEATS, STUDY_RTOL

BEATS = 150
SEED = 1
# Why the VCIs are judged through the run means: a VCI is |dq_SHR| / |dq_HHR|, and where a
# series hardly changes from rest the same agreement of the run means is amplified by
# |q| / |dq|. With the shipped set the left-atrial values at 4 METs change by hundredths of a
# mmHg on ~10 mmHg (amplification ~1,700 at 1,000 beats), so a 1e-5 difference of the means
# moves that VCI by ~0.02, while the best-conditioned VCIs agree to 1e-5. So: every run mean must
# agree within MAX_REL_MEAN, and every VCI within what that agreement allows, VCI * MAX_REL_MEAN *
# sum over SHR, HHR of (|q_rest| + |q_ex|) / |q_ex - q_rest| (first order).
# Measured at BEATS = 150 (seed 1, the study's rtol 1e-3, the shipped set of main 889f954;
# examples/record_protocol.py --beats 150): run means within 1.5e-5 (SW/min, SHR 1 MET); max
# |dVCI| / (VCI * amplification) 2.9e-6; median |dVCI| 1.3e-5; 48/48 marks equal; the study VCI
# nearest a threshold (P_pas,dias at 8 METs, 0.853) agrees to 1.1e-5 (docs/recording.md).
# (With set J before its refit, on the integrator before main 3a26bd6: run means within 7.2e-5;
# with variant C the bound was |dVCI| / max(1, VCI) < 0.004.)
MAX_REL_MEAN = 5e-4
MEDIAN_ABS_DVCI = 0.0002
NEAREST_THRESHOLD_DVCI = 0.001


def load_example():
    path = Path(__file__).resolve().parents[1] / 'examples' / 'record_protocol.py'
    spec = importlib.util.spec_from_file_location('record_protocol_example', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope='module')
def comparison(tmp_path_factory):
    example = load_example()
    out = tmp_path_factory.mktemp('protocol')
    bag, starts = example.record_protocol(out / 'recordings', BEATS, DEFAULT_WARMUP_BEATS, SEED, STUDY_RTOL,
                                          rtf=100.0, quiet=True)
    return example.protocol_comparison(bag, starts, BEATS, DEFAULT_WARMUP_BEATS, SEED, STUDY_RTOL, jobs=1)


def test_every_level_records_the_study_rr_series(comparison):
    levels = comparison['levels']
    assert len(levels) == 8
    # every level starts exactly warm-up + beats after the previous one
    assert comparison['level_first_beat_index'] == [k * (DEFAULT_WARMUP_BEATS + BEATS) for k in range(8)]
    for name, lv in levels.items():
        assert lv['beats'] == BEATS, name
        assert lv['max_abs_rr_diff_s'] == 0.0, name                  # identical RR, beat for beat
        assert lv['recorded_mean_rr_s'] == pytest.approx(lv['study_mean_rr_s'], rel=0, abs=1e-9), name


def test_recorded_vcis_equal_the_study_within_the_warmup_transient(comparison):
    from af_hemo_ros.analysis.vci import RELEVANT_HIGH, RELEVANT_LOW, amplification
    a = comparison['agreement']
    assert a['compared'] == 48
    study, rec = comparison['study']['vci'], comparison['recording']['vci']
    cells = [(k, g) for k in study for g in study[k]]
    s_af = comparison['study']['af']
    assert a['max_rel_mean_diff'] < MAX_REL_MEAN, a
    for k, g in cells:
        bound = study[k][g] * MAX_REL_MEAN * amplification(s_af, k, g)
        assert abs(rec[k][g] - study[k][g]) <= bound, (k, g, a)
    assert a['median_abs_diff'] < MEDIAN_ABS_DVCI, a
    assert a['relevance_equal'] == a['compared'], a
    # where the study's VCI is nearest a relevance threshold the two agree closely
    k, g = min(cells, key=lambda c: min(abs(study[c[0]][c[1]] - t) for t in (RELEVANT_HIGH, RELEVANT_LOW)))
    assert abs(rec[k][g] - study[k][g]) < NEAREST_THRESHOLD_DVCI, (k, g)
