"""Parameters as data (YAML), validation, and the exercise rules of Table 1."""

import pytest

from af_hemo_ros.model import (Parameters, default_parameters, exercise_heart_rate, load_parameters,
                               parameters_at_met, save_parameters)
from af_hemo_ros.model.exercise import table1


def test_yaml_round_trip(tmp_path):
    p = default_parameters().replace(C_sas=0.07, valve_model='orifice')
    path = tmp_path / 'p.yaml'
    save_parameters(p, path, header='test set')
    assert path.read_text().startswith('# test set')
    assert load_parameters(path) == p


def test_shipped_default_is_calibrated():
    p = default_parameters()
    assert p != Parameters()                     # the calibrated set differs from the K&S start
    assert p.E_lv_max == 2.5 and p.C_sas == 0.064 and p.R_pcp == 0.0385   # A2017 1 MET kept


@pytest.mark.parametrize('name,value', [('C_sas', -0.1), ('R_sar', 0.0), ('E_lv_min', float('nan')),
                                        ('stressed_volume_ml', float('inf')), ('V0_lv', -1.0),
                                        ('theta_max_ao_deg', 120.0)])
def test_out_of_range_parameter_names_itself(name, value):
    with pytest.raises(ValueError, match=name):
        Parameters().replace(**{name: value})


def test_bad_files(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_parameters(tmp_path / 'missing.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('parameters: {C_sass: 1.0}\n')
    with pytest.raises(ValueError, match='C_sass'):
        load_parameters(bad)
    bad.write_text('parameters: {C_sas: abc}\n')
    with pytest.raises(ValueError, match='C_sas'):
        load_parameters(bad)
    with pytest.raises(ValueError, match='valve_model'):
        Parameters(valve_model='leaky')
    with pytest.raises(ValueError, match='stressed_volume_ml'):
        from af_hemo_ros.model import Simulator
        Simulator(Parameters(stressed_volume_ml=10.0))


def test_table1_columns_reproduced_at_tabulated_levels():
    base = default_parameters()
    tab = table1()
    for j, met in enumerate(tab['met']):
        p = parameters_at_met(base, met)
        for name, column in tab['parameters'].items():
            assert getattr(p, name) == pytest.approx(column[j], rel=1e-12)
        # untouched parameters keep the base value
        assert p.E_lv_min == base.E_lv_min and p.R_par == base.R_par


def test_piecewise_linear_interpolation_and_volume_rule():
    base = default_parameters().replace(exercise_volume_rule='initial_state')
    p5 = parameters_at_met(base, 5.0)
    assert p5.E_lv_max == pytest.approx(7.0)          # halfway between 6 (4 MET) and 8 (6 MET)
    assert p5.C_svn == pytest.approx((14.0 + 9.5) / 2)
    p2 = parameters_at_met(base, 2.5)
    assert p2.R_sar == pytest.approx(0.44 + 0.5 * (0.2948 - 0.44))
    p8 = parameters_at_met(base, 8.0)
    assert p8.stressed_volume_ml == pytest.approx(base.stressed_volume_ml + (0.0448 - 0.064 + 0.896 - 1.28) * 100)
    # ratio rule: a modified base keeps its relative change under exercise
    mod = base.replace(C_sas=base.C_sas * 1.05)
    assert parameters_at_met(mod, 8.0).C_sas == pytest.approx(0.0448 * 1.05)


def test_exercise_volume_rules():
    base = default_parameters()
    v0 = base.stressed_volume_ml
    assert parameters_at_met(base.replace(exercise_volume_rule='none'), 8.0).stressed_volume_ml == v0
    slope = base.replace(exercise_volume_rule='slope', exercise_volume_ml_per_met=-10.0)
    assert parameters_at_met(slope, 4.0).stressed_volume_ml == pytest.approx(v0 - 30.0)
    assert parameters_at_met(slope, 1.0).stressed_volume_ml == v0
    with pytest.raises(ValueError, match='exercise_volume_rule'):
        base.replace(exercise_volume_rule='more')
    with pytest.raises(ValueError, match='timing_rr'):
        base.replace(timing_rr='median')
    with pytest.raises(ValueError, match='atrial_timing_exponent'):
        base.replace(atrial_timing_exponent=1.5)
    with pytest.raises(ValueError, match='timing_rr_beats'):
        base.replace(timing_rr_beats=0.5)


def test_exercise_heart_rate_rule():
    assert exercise_heart_rate(70, 1) == 70
    assert exercise_heart_rate(70, 4.0) == 90.0
    assert exercise_heart_rate(100, 6) == 140
    assert exercise_heart_rate(100, 8) == 160
    assert exercise_heart_rate(70, 2.5) == pytest.approx(80.0)
    assert exercise_heart_rate(70, 7) == pytest.approx(120.0)


@pytest.mark.parametrize('met', [0.5, 8.5, 13, float('nan'), 'x'])
def test_bad_met(met):
    with pytest.raises(ValueError, match='met'):
        parameters_at_met(default_parameters(), met)
    with pytest.raises(ValueError, match='met'):
        exercise_heart_rate(70, met)


@pytest.mark.parametrize('hr', [0, -10, 251, float('nan')])
def test_bad_resting_rate(hr):
    with pytest.raises(ValueError, match='resting_bpm'):
        exercise_heart_rate(hr, 4)


def test_exercise_rate_above_limit():
    with pytest.raises(ValueError, match='250'):
        exercise_heart_rate(200, 8)
