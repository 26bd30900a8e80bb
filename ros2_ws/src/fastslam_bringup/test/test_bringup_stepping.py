"""The robot parameters that follow from a run's stepping mode."""
from fastslam_bringup.stepping import robot_stepping_parameters


def test_stepping_parameters_of_each_mode():
    assert robot_stepping_parameters(True, True) == {
        'fusion_enabled': True, 'wait_for_fusion': True, 'max_prediction_interval_s': 0.0}
    assert robot_stepping_parameters(True, False) == {
        'fusion_enabled': False, 'wait_for_fusion': False, 'max_prediction_interval_s': 0.0}
    # Free-running robots keep their own prediction interval and do not wait.
    assert robot_stepping_parameters(False, True) == {
        'fusion_enabled': True, 'wait_for_fusion': False}
