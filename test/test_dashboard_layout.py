"""The shipped Foxglove layout refers only to topics and fields the patient really has."""
from __future__ import annotations

import json
import re
from pathlib import Path

from af_hemo_msgs.msg import BeatMetrics, HemodynamicState

LAYOUT = Path(__file__).resolve().parents[1] / 'config' / 'foxglove' / 'patient_monitor.json'
TOPICS = {'/virtual_patient/state': HemodynamicState, '/virtual_patient/beat': BeatMetrics}


def leaves(node):
    if isinstance(node, str):
        return [node]
    return leaves(node['first']) + leaves(node['second'])


def message_paths(config):
    for series in config.get('paths', []):
        yield series['value']
    if config.get('xAxisVal') == 'custom':
        yield config['xAxisPath']['value']


def test_layout_is_complete_and_every_path_exists():
    doc = json.loads(LAYOUT.read_text())
    assert set(doc) >= {'configById', 'layout', 'globalVariables', 'userNodes'}
    panels = leaves(doc['layout'])
    assert sorted(panels) == sorted(doc['configById'])           # every panel placed, configured
    assert any(p.startswith('Parameters!') for p in panels)
    for panel in panels:
        for path in message_paths(doc['configById'][panel]):
            topic, field = re.fullmatch(r'(/[\w/]+)\.(\w+)', path).groups()
            assert field in TOPICS[topic].get_fields_and_field_types(), path


def test_layout_has_the_monitoring_views():
    doc = json.loads(LAYOUT.read_text())
    every = {p for cfg in doc['configById'].values() for p in message_paths(cfg)}
    s, b = '/virtual_patient/state', '/virtual_patient/beat'
    assert {f'{s}.p_sas', f'{s}.p_lv', f'{s}.v_lv'} <= every                  # waveforms
    assert {f'{b}.heart_rate_bpm', f'{b}.p_sas_syst', f'{b}.p_sas_dias', f'{b}.co',
            f'{b}.p_pvn_mean'} <= every                                    # trends
    pv = [c for c in doc['configById'].values() if c.get('xAxisVal') == 'custom']
    assert pv and pv[0]['xAxisPath']['value'] == f'{s}.v_lv' and pv[0]['paths'][0]['value'] == f'{s}.p_lv'
