"""Controls recovered from odometry, up to observation stamps (core/odometry.py)."""
import math

import numpy as np
import pytest
from fastslam_robot.core.models import wrap_angle
from fastslam_robot.core.odometry import InvalidOdometryError, OdometryTrack, control_between


def integrate(pose, control):
    """The report's motion model without noise (eqs. 1-3)."""
    x, y, th = pose
    d, dth = control
    return (x + d * math.cos(th), y + d * math.sin(th), wrap_angle(th + dth))


def test_controls_integrated_with_the_motion_model_are_recovered_exactly():
    rng = np.random.default_rng(3)
    controls = np.column_stack([rng.uniform(0, 0.2, 200), rng.uniform(-0.3, 0.3, 200)])
    track, pose = OdometryTrack(), (1.0, -2.0, 3.1)
    track.add(0.0, pose)
    for k, control in enumerate(controls):
        pose = integrate(pose, control)
        track.add(0.1 * (k + 1), pose)
    recovered = track.controls_until(20.0)
    np.testing.assert_allclose(recovered, controls, atol=1e-12)


def test_heading_change_across_pi_is_wrapped():
    assert control_between((0.0, 0.0, math.pi - 0.05), (0.0, 0.0, -math.pi + 0.05))[1] \
        == pytest.approx(0.1)


def test_partial_increment_up_to_a_stamp_between_samples():
    track = OdometryTrack()
    track.add(0.0, (0.0, 0.0, 0.0))
    track.add(1.0, (1.0, 0.0, 0.2))
    first = track.controls_until(0.25)
    np.testing.assert_allclose(first, [[0.25, 0.05]])
    second = track.controls_until(1.0)
    assert second.shape == (1, 2)
    assert second[0, 1] == pytest.approx(0.15)
    assert track.cursor_pose == (1.0, 0.0, 0.2)
    assert track.controls_until(1.0).shape == (0, 2)


def test_time_not_yet_covered_is_refused():
    track = OdometryTrack()
    track.add(0.0, (0.0, 0.0, 0.0))
    assert not track.covers(0.5)
    with pytest.raises(ValueError):
        track.controls_until(0.5)


@pytest.mark.parametrize('stamp,pose,reason', [
    (0.0, (1.0, 0.0, 0.0), 'odometry_stamp_not_increasing'),
    (-1.0, (1.0, 0.0, 0.0), 'odometry_stamp_not_increasing'),
    (2.0, (float('nan'), 0.0, 0.0), 'odometry_non_finite'),
    (float('inf'), (0.0, 0.0, 0.0), 'odometry_non_finite'),
    (1.0, (1.1, 0.0, 0.0), 'odometry_jump'),
    (1.0, (0.0, 5.0, 0.0), 'odometry_jump'),  # sideways: its control would be (0, 0)
    (1.0, (0.1, 0.0, -0.6), 'odometry_jump'),
    (1.0, (1e300, 0.0, 0.0), 'odometry_jump'),
])
def test_bad_samples_are_rejected_and_leave_the_track_unchanged(stamp, pose, reason):
    track = OdometryTrack(max_step_distance_m=1.0, max_step_rotation_rad=0.5)
    track.add(0.0, (0.0, 0.0, 0.0))
    with pytest.raises(InvalidOdometryError) as raised:
        track.add(stamp, pose)
    assert raised.value.reason == reason
    assert track.latest_stamp == 0.0


def test_a_rejected_jump_does_not_corrupt_the_next_control():
    track = OdometryTrack(max_step_distance_m=1.0, max_step_rotation_rad=0.5)
    track.add(0.0, (0.0, 0.0, 0.0))
    with pytest.raises(InvalidOdometryError):
        track.add(1.0, (40.0, -3.0, 0.0))
    track.add(2.0, (0.2, 0.0, 0.1))
    track.add(3.0, (1.1, 0.0, 0.5))  # 0.9 m and 0.4 rad from the previous sample: in bounds
    np.testing.assert_allclose(track.controls_until(3.0), [[0.2, 0.1], [0.9 * math.cos(0.1), 0.4]])
