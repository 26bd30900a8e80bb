"""Each package's commented parameter YAML lists exactly its node's parameters and defaults."""
from pathlib import Path

import pytest
import yaml

SRC = Path(__file__).resolve().parents[1] / 'ros2_ws' / 'src'


def robot_parameters():
    from fastslam_robot.core import FastSlamConfig
    from fastslam_robot.robot_node import _parameter_table
    return _parameter_table(FastSlamConfig())


def broker_parameters():
    from landmark_broker.broker_node import PARAMETERS
    return PARAMETERS


def simulator_parameters():
    from fastslam_sim.input_feeder import FEEDER_PARAMETERS
    from fastslam_sim.simulator_node import SIMULATOR_PARAMETERS
    return FEEDER_PARAMETERS + SIMULATOR_PARAMETERS


@pytest.mark.parametrize('yaml_path,declared', [
    ('fastslam_robot/config/fastslam_robot.yaml', robot_parameters),
    ('landmark_broker/config/landmark_broker.yaml', broker_parameters),
    ('fastslam_sim/config/world_simulator.yaml', simulator_parameters),
])
def test_parameter_file_matches_declared_defaults(yaml_path, declared):
    documented = yaml.safe_load((SRC / yaml_path).read_text())['/**']['ros__parameters']
    defaults = {name: default for name, default, _ in declared()}
    assert documented == defaults
    for name, default, descriptor in declared():
        assert descriptor.description, name
        assert type(documented[name]) is type(default), name
