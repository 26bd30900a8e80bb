"""The broker with robots whose start is unknown: alignment, fusion in the fleet frame, and
fused maps back in each robot's frame (LandmarkBroker with ``unknown_start_robots``); the
transform's covariance for landmark errors of unknown correlation."""
import math

import numpy as np
import pytest

from landmark_broker.core import (
    AlignmentConfig, BrokerConfig, InvalidConfigError, LandmarkBroker, fit_transform,
    transform_error, transform_poses)
from landmark_broker.core.alignment import (
    chi_square_quantile, rotation_matrix, unknown_correlation_bound)

STD_M = 0.05
TRANSFORM_2 = np.array([2.0, 5.0, -3.0])  # robot2's frame in the fleet frame (robot1's)


def field(seed, count=12):
    rng = np.random.default_rng(seed)
    return rng, rng.uniform(-10.0, 10.0, size=(count, 2))


def own_frame(transform, positions):
    """Fleet-frame positions (K, 2) in the frame whose pose in the fleet frame is
    ``transform``."""
    return (positions - transform[1:]) @ rotation_matrix(transform[0])


def send(broker, rng, robot_id, step, transform, positions, ids, offsets=None):
    """Report noisy estimates (isotropic, STD_M) of ``positions[ids]`` in the robot's frame."""
    ids = np.asarray(ids, dtype=np.int64)
    means = own_frame(transform, positions[ids]) + STD_M * rng.standard_normal((len(ids), 2))
    if offsets is not None:
        means = means + offsets
    covariances = np.repeat([np.eye(2) * STD_M ** 2], len(ids), axis=0)
    result = broker.receive(robot_id, step, float(step), float(step), ids, means, covariances,
                            np.ones(len(ids), dtype=np.int64))
    assert result.accepted == len(ids), result.rejections


def make_broker(**overrides):
    return LandmarkBroker(BrokerConfig(allowed_robots=('robot1', 'robot2'),
                                       unknown_start_robots=('robot1', 'robot2'), **overrides))


def test_without_unknown_starts_every_robot_gets_the_fused_map_itself():
    rng, positions = field(1)
    broker = LandmarkBroker(BrokerConfig(allowed_robots=('robot1', 'robot2')))
    send(broker, rng, 'robot1', 0, np.zeros(3), positions, range(4))
    send(broker, rng, 'robot2', 0, np.zeros(3), positions, range(2, 6))
    fused_map = broker.fuse(0.0)
    assert sorted(fused_map) == [2, 3]
    assert broker.fused_map_for('robot2', fused_map) is fused_map
    assert broker.alignment_states == {}


def test_an_unaligned_robot_is_not_fused_and_gets_nothing():
    rng, positions = field(2)
    broker = make_broker()
    send(broker, rng, 'robot1', 0, np.zeros(3), positions, range(12))
    send(broker, rng, 'robot2', 0, TRANSFORM_2, positions, [0, 1])  # two shared: too few
    fused_map = broker.fuse(0.0)
    assert fused_map == {}
    states = broker.alignment_states
    assert (states['robot1'].status, states['robot2'].status) == ('aligned', 'waiting')
    assert states['robot2'].shared_count == 2
    assert broker.fused_map_for('robot2', fused_map) == {}
    assert broker.fused_map_for('robot1', fused_map) == {}


def test_an_aligned_robot_is_fused_in_the_fleet_frame_and_gets_the_map_in_its_own():
    rng, positions = field(3)
    broker = make_broker()
    send(broker, rng, 'robot1', 0, np.zeros(3), positions, range(12))
    send(broker, rng, 'robot2', 0, TRANSFORM_2, positions, range(4, 12))
    fused_map = broker.fuse(0.0)
    state = broker.alignment_states['robot2']
    assert (state.status, state.aligned_since_step, state.shared_count) == ('aligned', 0, 8)
    assert transform_error(state.transform, state.covariance, TRANSFORM_2)[2] < (
        chi_square_quantile(3, 0.999))
    assert sorted(fused_map) == list(range(4, 12))
    for landmark_id, fused in fused_map.items():
        assert fused.contributors == ('robot1', 'robot2')
        error = fused.mean - positions[landmark_id]  # the fleet frame is robot1's
        assert error @ np.linalg.solve(fused.covariance, error) < chi_square_quantile(2, 0.999)
    # Robot1's frame is the fleet frame: its map is the fused one; robot2's is in its frame,
    # covariances with the transform's uncertainty added.
    assert broker.fused_map_for('robot1', fused_map) is fused_map
    own = broker.fused_map_for('robot2', fused_map)
    assert sorted(own) == sorted(fused_map)
    truth = own_frame(TRANSFORM_2, positions)
    for landmark_id, fused in own.items():
        error = fused.mean - truth[landmark_id]
        assert error @ np.linalg.solve(fused.covariance, error) < chi_square_quantile(2, 0.999)
        assert fused.contributors == fused_map[landmark_id].contributors
        rotated = rotation_matrix(-TRANSFORM_2[0])
        assert np.all(np.linalg.eigvalsh(fused.covariance - rotated @ fused_map[
            landmark_id].covariance @ rotated.T) > -1e-15)
    assert not own[4].mean.flags.writeable


def test_fusing_again_without_new_reports_changes_nothing():
    rng, positions = field(4)
    broker = make_broker()
    send(broker, rng, 'robot1', 0, np.zeros(3), positions, range(12))
    send(broker, rng, 'robot2', 0, TRANSFORM_2, positions, range(12))
    first = broker.fuse(0.0)
    again = broker.fuse(0.5)
    assert all(again[landmark_id] is first[landmark_id] for landmark_id in first)
    send(broker, rng, 'robot2', 1, TRANSFORM_2, positions, [3])
    moved = broker.fuse(1.0)
    assert moved[3] is not first[3]


def test_a_forged_landmark_set_is_refused_not_fused():
    rng, positions = field(5)
    broker = make_broker()
    send(broker, rng, 'robot1', 0, np.zeros(3), positions, range(12))
    offsets = np.zeros((12, 2))
    offsets[5] = [1.0, 0.0]  # one landmark moved by 1 m, 20 standard deviations
    send(broker, rng, 'robot2', 0, TRANSFORM_2, positions, range(12), offsets)
    fused_map = broker.fuse(0.0)
    state = broker.alignment_states['robot2']
    assert state.status == 'rejected'
    assert state.reason in ('residuals_inconsistent', 'landmark_inconsistent')
    assert fused_map == {} and broker.fused_map_for('robot2', fused_map) == {}
    # Honest estimates of the same landmarks align it again.
    send(broker, rng, 'robot2', 1, TRANSFORM_2, positions, range(12))
    fused_map = broker.fuse(1.0)
    assert broker.alignment_states['robot2'].aligned_since_step == 1
    assert sorted(fused_map) == list(range(12))


def test_robots_with_known_starts_share_the_fleet_frame_of_a_fleet_robot_with_a_known_start():
    rng, positions = field(6)
    robots = ('robot1', 'robot2', 'robot3')
    broker = LandmarkBroker(BrokerConfig(allowed_robots=robots, unknown_start_robots=('robot3',)))
    send(broker, rng, 'robot1', 0, np.zeros(3), positions, range(6))
    send(broker, rng, 'robot2', 0, np.zeros(3), positions, range(4, 12))
    send(broker, rng, 'robot3', 0, TRANSFORM_2, positions, [4, 5])
    fused_map = broker.fuse(0.0)
    assert sorted(fused_map) == [4, 5]
    assert all(fused.contributors == ('robot1', 'robot2') for fused in fused_map.values())
    assert set(broker.alignment_states) == {'robot1', 'robot3'}
    assert broker.fused_map_for('robot2', fused_map) is fused_map
    assert broker.fused_map_for('robot3', fused_map) == {}


def test_a_restarted_robot_loses_its_alignment():
    rng, positions = field(7)
    broker = LandmarkBroker(BrokerConfig(allowed_robots=('robot1', 'robot2'),
                                         unknown_start_robots=('robot2',),
                                         staleness_timeout_s=1.0))
    send(broker, rng, 'robot1', 0, np.zeros(3), positions, range(12))
    send(broker, rng, 'robot2', 0, TRANSFORM_2, positions, range(12))
    broker.fuse(0.0)
    assert broker.alignment_states['robot2'].status == 'aligned'
    broker.forget_robot('robot2')
    send(broker, rng, 'robot1', 1, np.zeros(3), positions, range(12))
    assert 'robot2' not in broker.alignment_states
    assert all(fused.contributors == ('robot1',) for fused in broker.fuse(1.0).values())


@pytest.mark.parametrize('overrides', [
    dict(strategy='mean'), dict(strategy='inverse_covariance'), dict(allowed_robots=()),
    dict(unknown_start_robots=('',)), dict(fleet_robot=3), dict(fleet_robot='robot2')])
def test_invalid_alignment_configuration_is_refused(overrides):
    config = dict(allowed_robots=('robot1', 'robot2'), unknown_start_robots=('robot2',))
    with pytest.raises(InvalidConfigError):
        BrokerConfig(**{**config, **overrides}).validate()


@pytest.mark.parametrize('unknown,fleet_robot', [
    (('robot1',), 'robot2'), (('robot1', 'robot3'), 'robot2'), (('robot3',), 'robot1'),
    (('robot1', 'robot2', 'robot3'), 'robot1')])
def test_the_fleet_robot_is_by_default_the_first_allowed_robot_whose_start_is_known(
        unknown, fleet_robot):
    """Robots with known starts share one frame: it is the fleet frame."""
    config = BrokerConfig(allowed_robots=('robot1', 'robot2', 'robot3'),
                          unknown_start_robots=unknown).validate()
    assert config.fleet_frame_robot == fleet_robot


def test_poses_are_transformed_with_the_transform_uncertainty_added():
    rng = np.random.default_rng(8)
    transform = np.array([0.7, 1.0, -2.0])
    transform_covariance = np.diag([0.01, 0.04, 0.09])
    pose = np.array([3.0, -1.0, 2.8])
    pose_covariance = np.diag([0.02, 0.03, 0.005])
    moved, covariance = transform_poses(transform, transform_covariance, [pose],
                                        [pose_covariance])
    rotation = rotation_matrix(transform[0])
    np.testing.assert_allclose(moved[0, :2], rotation @ pose[:2] + transform[1:])
    assert moved[0, 2] == pytest.approx(pose[2] + transform[0] - 2 * math.pi)
    # Monte Carlo: draws of the transform and the pose, pushed through exactly.
    count = 200000
    transforms = rng.multivariate_normal(transform, transform_covariance, count)
    poses = rng.multivariate_normal(pose, pose_covariance, count)
    c, s = np.cos(transforms[:, 0]), np.sin(transforms[:, 0])
    x = c * poses[:, 0] - s * poses[:, 1] + transforms[:, 1]
    y = s * poses[:, 0] + c * poses[:, 1] + transforms[:, 2]
    samples = np.stack([x, y, poses[:, 2] + transforms[:, 0]], axis=1)
    np.testing.assert_allclose(np.cov(samples.T), covariance[0], rtol=0.05, atol=2e-3)


# ---------------------------------------------------------------- errors of unknown correlation

def test_the_unknown_correlation_bound_is_exact_for_fully_correlated_scalars():
    stds = np.array([0.1, 0.3, 0.6])
    parts = (stds ** 2)[:, None, None]
    np.testing.assert_allclose(unknown_correlation_bound(parts), [[stds.sum() ** 2]])


def test_the_unknown_correlation_bound_holds_for_any_correlation():
    rng = np.random.default_rng(9)
    for _ in range(200):
        # A random joint covariance of three 2-d terms; the bound sees only its blocks.
        factor = rng.standard_normal((6, 6)) * rng.uniform(0.1, 2.0, size=6)
        joint = factor @ factor.T
        parts = np.array([joint[2 * k:2 * k + 2, 2 * k:2 * k + 2] for k in range(3)])
        summed = np.kron(np.ones((1, 3)), np.eye(2))
        difference = unknown_correlation_bound(parts) - summed @ joint @ summed.T
        assert np.linalg.eigvalsh(difference).min() > -1e-9


def common_error_fit(rng, correlation, count=10, common_std=(0.02, 0.1, 0.1), std_m=0.02):
    """One fit of a robot map whose landmarks share one rigid error (its path's): each
    estimate's covariance is the common error's and its own, as a robot reports them."""
    positions = rng.uniform(-8.0, 8.0, size=(count, 2))
    common = rng.standard_normal(3) * common_std
    robot = positions @ rotation_matrix(common[0]).T + common[1:]
    robot += std_m * rng.standard_normal((count, 2))
    jacobians = np.zeros((count, 2, 3))
    jacobians[:, :, 0] = np.stack([-positions[:, 1], positions[:, 0]], axis=1)  # R'(0) x
    jacobians[:, :, 1:] = np.eye(2)
    robot_covariances = (jacobians @ np.diag(np.square(common_std)) @ np.swapaxes(
        jacobians, 1, 2) + np.eye(2) * std_m ** 2)
    fleet = positions + std_m * rng.standard_normal((count, 2))
    fleet_covariances = np.repeat([np.eye(2) * std_m ** 2], count, axis=0)
    ids = np.arange(count)
    result = fit_transform(ids, robot, robot_covariances, ids, fleet, fleet_covariances,
                           AlignmentConfig(correlation=correlation, max_outlier_shift=math.inf))
    return result


@pytest.mark.parametrize('correlation, inside', [('independent', (0.0, 0.6)),
                                                 ('unknown', (0.95, 1.0))])
def test_a_common_map_error_is_covered_only_by_the_unknown_correlation_bound(correlation,
                                                                             inside):
    rng = np.random.default_rng(10)
    values = []
    for _ in range(300):
        result = common_error_fit(rng, correlation)
        if result.accepted:
            values.append(transform_error(result.transform, result.covariance, np.zeros(3))[2])
    assert len(values) > 250
    fraction = np.mean(np.array(values) <= chi_square_quantile(3, 0.95))
    assert inside[0] <= fraction <= inside[1], fraction


def test_the_bound_only_widens_the_covariances_and_keeps_the_decision():
    rng = np.random.default_rng(11)
    for _ in range(20):
        seed = int(rng.integers(1 << 30))
        independent = common_error_fit(np.random.default_rng(seed), 'independent')
        unknown = common_error_fit(np.random.default_rng(seed), 'unknown')
        assert independent.reason == unknown.reason
        np.testing.assert_array_equal(independent.transform, unknown.transform)
        if unknown.accepted:
            assert np.linalg.eigvalsh(unknown.covariance - independent.covariance).min() > -1e-15
            assert np.all(np.linalg.eigvalsh(unknown.fitted_covariances
                                             - independent.fitted_covariances) > -1e-12)
