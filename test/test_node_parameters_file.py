"""config/virtual_patient.yaml lists every node parameter with its default (docs/node.md says so)."""
from pathlib import Path

import yaml

from af_hemo_ros.ros.node_parameters import PARAMETERS


def test_the_params_file_lists_every_parameter_with_its_default():
    path = Path(__file__).resolve().parents[1] / 'config' / 'virtual_patient.yaml'
    values = yaml.safe_load(path.read_text())['/**']['ros__parameters']
    assert set(values) == {p.name for p in PARAMETERS}
    assert {p.name: values[p.name] for p in PARAMETERS} == {p.name: p.default for p in PARAMETERS}
