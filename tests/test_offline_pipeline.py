"""The offline pipeline (fastslam_bringup.offline) gives a recorded synchronous run's estimates.

The recorded run is conftest.synchronous_paper_runs' first (paper_two_robots, seed 3, the
default fusion, every node a process over DDS).
"""
import numpy as np
from fastslam_bringup import offline
from fastslam_bringup.evaluation import read_run

from conftest import SYNCHRONOUS_PAPER_SEED


def assert_same_estimates(recorded, computed, own_frames=()):
    """A recorded run's series (read_run) holds the offline pipeline's estimates.

    Poses go through a quaternion in the message: the heading's last bits differ. The robots
    of ``own_frames`` (unknown starts) are evaluated moved into the world by their true
    start, which the bag gives through a quaternion too: their figures agree to rounding
    (1e-12), the others' bit for bit. Where the broker aligned robots, every transform and
    its covariance are equal bit for bit.
    """
    assert recorded.robots.keys() == computed.robots.keys()
    for name, robot in recorded.robots.items():
        twin = computed.robots[name]
        np.testing.assert_array_equal(robot.steps, twin.steps)
        np.testing.assert_allclose(robot.estimated_poses, twin.estimated_poses, rtol=0,
                                   atol=1e-12)
        np.testing.assert_array_equal(robot.final_landmark_ids, twin.final_landmark_ids)
        for field in ('pose_covariances', 'final_landmark_means', 'final_landmark_covariances',
                      'landmark_errors_m'):
            if name in own_frames:
                np.testing.assert_allclose(getattr(robot, field), getattr(twin, field),
                                           rtol=1e-12, atol=1e-12, err_msg=f'{name} {field}')
            else:
                np.testing.assert_array_equal(getattr(robot, field), getattr(twin, field),
                                              err_msg=f'{name} {field}')
    assert recorded.alignments.keys() == computed.alignments.keys()
    for name, alignment in recorded.alignments.items():
        twin = computed.alignments[name]
        for field in ('steps', 'stamps_s', 'aligned', 'transforms', 'covariances', 'fleet'):
            np.testing.assert_array_equal(getattr(alignment, field), getattr(twin, field),
                                          err_msg=f'{name} {field}')


def test_offline_pipeline_equals_a_recorded_run(synchronous_paper_runs):
    recorded = read_run(synchronous_paper_runs[0])
    computed = offline.scenario_run('paper_two_robots', SYNCHRONOUS_PAPER_SEED)
    assert_same_estimates(recorded, computed)
    assert recorded.alignments == {}
