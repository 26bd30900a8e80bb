"""Each package's commented parameter YAML lists exactly its node's parameters and defaults."""
from pathlib import Path

import pytest
import yaml
from declared_parameters import declared_parameters

SRC = Path(__file__).resolve().parents[1] / 'ros2_ws' / 'src'


@pytest.mark.parametrize('yaml_path,package', [
    ('fastslam_robot/config/fastslam_robot.yaml', 'fastslam_robot'),
    ('landmark_broker/config/landmark_broker.yaml', 'landmark_broker'),
    ('fastslam_sim/config/world_simulator.yaml', 'fastslam_sim'),
])
def test_parameter_file_matches_declared_defaults(yaml_path, package):
    documented = yaml.safe_load((SRC / yaml_path).read_text())['/**']['ros__parameters']
    declared = declared_parameters(package)
    defaults = {name: default for name, default, _ in declared}
    assert documented == defaults
    for name, default, descriptor in declared:
        assert descriptor.description, name
        assert type(documented[name]) is (list if isinstance(default, list) else type(default)), name
