"""Motion and observation models of the simulator core (report eqs. 1-5)."""

import math

import numpy as np
import pytest

from fastslam_sim.core.models import (
    motion_step, noise_factor, observe, relative_positions, visible, wrap_angle)
from fastslam_util import rules

FOV_180 = math.radians(180.0)
RANGE = 4.0


def test_headings_are_wrapped_by_the_shared_rule():
    """The one generic rule the simulator shares with the robots: [-pi, pi)."""
    assert wrap_angle is rules.wrap_angle
    pose = motion_step([0.0, 0.0, 3.0], [0.0, 0.5], [0.0, 0.0])
    assert pose[2] == pytest.approx(3.5 - 2.0 * math.pi)


def test_motion_step_follows_report_equations():
    pose = np.array([1.0, -2.0, 0.3])
    control = np.array([0.5, 0.2])
    noise = np.array([0.01, -0.02])
    moved = motion_step(pose, control, noise)
    # eqs. 1-3: translation along the previous heading, then the heading change
    assert moved[0] == pytest.approx(1.0 + 0.51 * math.cos(0.3))
    assert moved[1] == pytest.approx(-2.0 + 0.51 * math.sin(0.3))
    assert moved[2] == pytest.approx(0.3 + 0.18)


def test_motion_step_wraps_heading_and_broadcasts():
    poses = np.array([[0.0, 0.0, 3.0], [1.0, 1.0, -3.0]])
    moved = motion_step(poses, np.array([0.0, 0.5]), np.zeros(2))
    assert moved.shape == (2, 3)
    assert moved[0, 2] == pytest.approx(3.5 - 2.0 * math.pi)
    assert moved[1, 2] == pytest.approx(-2.5)


def test_relative_positions_follow_report_equations():
    pose = np.array([1.0, 2.0, 0.7])
    landmarks = np.array([[3.0, -1.0], [-2.0, 5.0]])
    relative = relative_positions(pose, landmarks)
    for (x_m, y_m), (z_x, z_y) in zip(landmarks, relative):
        # eqs. 4-5 without noise
        assert z_x == pytest.approx(math.cos(0.7) * (x_m - 1.0) + math.sin(0.7) * (y_m - 2.0))
        assert z_y == pytest.approx(-math.sin(0.7) * (x_m - 1.0) + math.cos(0.7) * (y_m - 2.0))


@pytest.mark.parametrize('relative_xy, expected', [
    ((4.0, 0.0), True),                          # exactly at range, straight ahead
    ((0.0, 4.0), True),                          # exactly at range and at +90 degrees
    ((0.0, -4.0), True),                         # exactly at range and at -90 degrees
    ((np.nextafter(4.0, 5.0), 0.0), False),      # just beyond range
    ((2.4, 3.2), True),                          # hypot exactly 4 off-axis
    ((0.0, 1.0), True),                          # exactly at +90 degrees
    ((0.0, -1.0), True),                         # exactly at -90 degrees
    ((-1e-12, 1.0), False),                      # just behind, left
    ((-1e-12, -1.0), False),                     # just behind, right
    ((-1.0, 0.0), False),                        # straight behind
    ((0.0, 0.0), True),                          # at the sensor itself
])
def test_visible_boundaries_are_inclusive(relative_xy, expected):
    assert visible(np.array([relative_xy]), RANGE, FOV_180).tolist() == [expected]


def test_visible_narrow_field_of_view_boundary():
    fov_90 = math.radians(90.0)
    inside = visible(np.array([[1.0, 1.0], [1.0, -1.0]]), RANGE, fov_90)
    outside = visible(np.array([[1.0, np.nextafter(1.0, 2.0)]]), RANGE, fov_90)
    assert inside.tolist() == [True, True]
    assert outside.tolist() == [False]


def test_observe_from_world_pose_at_boundaries():
    # Heading 0 makes the rotation exact, so world offsets are body offsets bit for bit.
    pose = np.array([1.0, 2.0, 0.0])
    landmarks = np.array([
        [5.0, 2.0],                      # 4 m ahead: at range
        [np.nextafter(5.0, 6.0), 2.0],   # just beyond range
        [1.0, 6.0],                      # 4 m abeam left: at range and +90 degrees
        [1.0, -1.0],                     # abeam right
        [np.nextafter(1.0, 0.0), 3.0],   # just behind abeam
        [0.0, 2.0],                      # behind
    ])
    indices, relative_xy = observe(pose, landmarks, RANGE, FOV_180)
    assert indices.tolist() == [0, 2, 3]
    np.testing.assert_array_equal(relative_xy, [[4.0, 0.0], [0.0, 4.0], [0.0, -3.0]])


def test_observe_rotates_into_body_frame():
    pose = np.array([0.0, 0.0, math.pi / 2.0])  # facing +y
    indices, relative_xy = observe(pose, np.array([[0.0, 2.0], [0.0, -2.0]]), RANGE, FOV_180)
    assert indices.tolist() == [0]
    np.testing.assert_allclose(relative_xy, [[2.0, 0.0]], atol=1e-15)


@pytest.mark.parametrize('covariance', [
    [[1e-4, 3e-6], [3e-6, 1e-5]],
    [[0.01, 0.0], [0.0, 0.0]],
    [[0.0, 0.0], [0.0, 0.02]],
    [[0.0, 0.0], [0.0, 0.0]],
    [[1.0, 1.0], [1.0, 1.0]],  # singular, perfectly correlated
])
def test_noise_factor_reproduces_covariance(covariance):
    factor = noise_factor(covariance)
    assert factor[0, 1] == 0.0
    np.testing.assert_allclose(factor @ factor.T, covariance, atol=1e-15)
