"""Information returned by the broker is not counted again (the double-counting checks)."""
import numpy as np
import pytest

from landmark_broker.core import FUSION_STRATEGIES, BrokerConfig, LandmarkBroker

LANDMARK = 7


def report(broker, robot_id, step, mean, covariance, landmark_id=LANDMARK, count=1):
    """One robot's report of one landmark at time ``step`` [s]."""
    result = broker.receive(robot_id, step, float(step), float(step), [landmark_id], [mean],
                            [covariance], [count])
    assert result.accepted == 1, result


def information(mean, covariance):
    matrix = np.linalg.inv(covariance)
    return matrix, matrix @ mean


def moments(matrix, vector):
    covariance = np.linalg.inv(matrix)
    return covariance @ vector, covariance


def two_robot_broker(strategy):
    """r1 and r2 report independent estimates of one landmark at step 0; fused once."""
    broker = LandmarkBroker(BrokerConfig(strategy=strategy))
    first = (np.array([1.0, 2.0]), np.array([[0.5, 0.1], [0.1, 0.3]]))
    second = (np.array([1.4, 1.7]), np.array([[0.2, -0.05], [-0.05, 0.6]]))
    report(broker, 'r1', 0, *first)
    report(broker, 'r2', 0, *second)
    return broker, first, second, broker.fuse(0.0)[LANDMARK]


@pytest.mark.parametrize('strategy', FUSION_STRATEGIES)
@pytest.mark.parametrize('reporters', [('r1', 'r2'), ('r1',)])
def test_adopted_estimates_reported_back_unchanged_do_not_shrink(strategy, reporters):
    broker, _, _, fused = two_robot_broker(strategy)
    for step in range(1, 6):
        for robot_id in reporters:
            report(broker, robot_id, step, fused.mean, fused.covariance)
        again = broker.fuse(float(step))[LANDMARK]
        np.testing.assert_allclose(again.mean, fused.mean, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(again.covariance, fused.covariance, rtol=1e-12, atol=1e-14)


def test_inverse_covariance_of_the_first_fusion_is_the_independent_fusion():
    _, first, second, fused = two_robot_broker('inverse_covariance')
    (y1, v1), (y2, v2) = information(*first), information(*second)
    expected_mean, expected_covariance = moments(y1 + y2, v1 + v2)
    np.testing.assert_allclose(fused.covariance, expected_covariance, rtol=1e-12)
    np.testing.assert_allclose(fused.mean, expected_mean, rtol=1e-12)


@pytest.mark.parametrize('second_robot_reports_back', [False, True])
def test_inverse_covariance_adds_exactly_a_robots_new_information(second_robot_reports_back):
    # Linear-Gaussian check: after adopting the fused estimate r1 measures the landmark
    # directly, z = x + v, v ~ N(0, R). The new fused estimate must be the centralised
    # one from both initial estimates and z, no more and no less.
    broker, first, second, fused = two_robot_broker('inverse_covariance')
    z, noise = np.array([1.1, 1.9]), np.array([[0.4, 0.05], [0.05, 0.25]])
    fused_information, fused_vector = information(fused.mean, fused.covariance)
    measured_information, measured_vector = information(z, noise)
    report(broker, 'r1', 1, *moments(fused_information + measured_information,
                                     fused_vector + measured_vector))
    if second_robot_reports_back:
        report(broker, 'r2', 1, fused.mean, fused.covariance)
    updated = broker.fuse(1.0)[LANDMARK]
    (y1, v1), (y2, v2) = information(*first), information(*second)
    expected_mean, expected_covariance = moments(y1 + y2 + measured_information,
                                                 v1 + v2 + measured_vector)
    np.testing.assert_allclose(updated.covariance, expected_covariance, rtol=1e-10)
    np.testing.assert_allclose(updated.mean, expected_mean, rtol=1e-10)


def test_mean_averages_a_new_report_against_what_the_others_hold():
    # As in the report: after fusing, r2 holds the fused value F, so r1's next report C
    # is averaged with F, not with r2's original estimate.
    broker, first, second, fused = two_robot_broker('mean')
    newer = (np.array([3.0, 3.0]), np.array([[1.0, 0.0], [0.0, 1.0]]))
    report(broker, 'r1', 1, *newer)
    updated = broker.fuse(1.0)[LANDMARK]
    np.testing.assert_allclose(updated.mean, 0.5 * (newer[0] + fused.mean))
    np.testing.assert_allclose(updated.covariance, 0.5 * (newer[1] + fused.covariance))


def test_inverse_covariance_counts_a_restarted_robot_in_full():
    # r1 restarts (silent past the timeout, step back to 0) and holds only a new
    # measurement; its old information stays in the map, since r2 holds it.
    broker, first, second, _ = two_robot_broker('inverse_covariance')
    fresh = (np.array([0.9, 2.2]), np.array([[0.3, 0.0], [0.0, 0.3]]))
    later = 10.0
    result = broker.receive('r1', 0, later, later, [LANDMARK], [fresh[0]], [fresh[1]], [1])
    assert result.accepted == 1
    broker.receive('r2', 10, later, later, [], [], [], [])
    fused = broker.fuse(later)[LANDMARK]
    total = [sum(parts) for parts in zip(information(*first), information(*second),
                                         information(*fresh))]
    expected_mean, expected_covariance = moments(*total)
    np.testing.assert_allclose(fused.covariance, expected_covariance, rtol=1e-10)
    np.testing.assert_allclose(fused.mean, expected_mean, rtol=1e-10)


def test_inverse_covariance_falls_back_to_covariance_intersection_when_information_is_lost():
    # Both robots report something far vaguer than what they were sent (they did not
    # adopt it): Y_b + 2 (Y_vague - Y_b) is not positive definite.
    broker, _, _, _ = two_robot_broker('inverse_covariance')
    vague = (np.array([1.2, 1.8]), 50.0 * np.eye(2))
    report(broker, 'r1', 1, *vague)
    report(broker, 'r2', 1, *vague)
    fused = broker.fuse(1.0)[LANDMARK]
    assert broker.fallback_count == 1
    np.testing.assert_allclose(fused.covariance, vague[1], rtol=1e-12)
    np.testing.assert_allclose(fused.mean, vague[0], rtol=1e-12)


class DirectMeasurementRobot:
    """A linear-Gaussian robot: measures landmarks directly, z = x + v, v ~ N(0, R).

    Keeps one information-form estimate and its own observation count per landmark, and
    adopts a fused estimate by replacement (as the report does) when it is among the
    contributors and has observed the landmark itself.
    """

    def __init__(self, robot_id):
        self.robot_id = robot_id
        self.estimates = {}  # landmark id -> (information matrix, information vector)
        self.counts = {}  # landmark id -> own observations

    def measure(self, landmark_id, z, noise):
        matrix, vector = information(z, noise)
        old_matrix, old_vector = self.estimates.get(landmark_id, (np.zeros((2, 2)), np.zeros(2)))
        self.estimates[landmark_id] = (old_matrix + matrix, old_vector + vector)
        self.counts[landmark_id] = self.counts.get(landmark_id, 0) + 1

    def send(self, broker, step, landmark_ids):
        ordered = sorted(landmark_ids)
        pairs = [moments(*self.estimates[i]) for i in ordered]
        result = broker.receive(
            self.robot_id, step, float(step), float(step), np.array(ordered, dtype=np.int64),
            np.array([m for m, _ in pairs]).reshape(-1, 2),
            np.array([c for _, c in pairs]).reshape(-1, 2, 2),
            np.array([self.counts[i] for i in ordered]))
        assert result.message_accepted and not result.rejections, result

    def adopt(self, fused_map):
        for landmark_id, fused in fused_map.items():
            if self.robot_id in fused.contributors and landmark_id in self.estimates:
                self.estimates[landmark_id] = information(fused.mean, fused.covariance)


def run_fleet(strategy, check):
    """Three robots, two landmarks, a late joiner, an outage and a restart.

    Synchronous protocol with the simulator's step numbers: at step k each connected
    robot measures, reports and, if the broker fuses step k (no robot pending), adopts
    the fused estimates. r2 joins at step 5, r3 at step 10; r3 is off during steps 20-25
    and comes back where it left off; r2 is off during steps 30-33 and restarts with an
    empty map. ``check`` gets the fused map and the centralised information of every
    measurement made.
    """
    rng = np.random.default_rng(11)
    truth = {0: np.array([2.0, -1.0]), 1: np.array([-3.0, 4.0])}
    broker = LandmarkBroker(BrokerConfig(strategy=strategy, staleness_timeout_s=2.5))
    robots = {robot_id: DirectMeasurementRobot(robot_id) for robot_id in ('r1', 'r2', 'r3')}
    central = {landmark_id: (np.zeros((2, 2)), np.zeros(2)) for landmark_id in truth}
    fusions = 0
    for step in range(45):
        connected = ['r1']
        if step >= 5 and not 30 <= step <= 33:
            connected.append('r2')
        if step >= 10 and not 20 <= step <= 25:
            connected.append('r3')
        if step == 34:
            robots['r2'] = DirectMeasurementRobot('r2')
        for robot_id in connected:
            observed = [i for i in truth if rng.uniform() < 0.6]
            for landmark_id in observed:
                factor = rng.normal(size=(2, 2))
                noise = 0.3 * (factor @ factor.T + 0.1 * np.eye(2))
                z = rng.multivariate_normal(truth[landmark_id], noise)
                robots[robot_id].measure(landmark_id, z, noise)
                matrix, vector = information(z, noise)
                central[landmark_id] = (central[landmark_id][0] + matrix,
                                        central[landmark_id][1] + vector)
            robots[robot_id].send(broker, step, observed)
        if not broker.pending_robots(step, float(step)):
            fused_map = broker.fuse(float(step))
            fusions += bool(fused_map)
            check(step, broker, fused_map, central)
            for robot_id in connected:
                robots[robot_id].adopt(fused_map)
    assert fusions > 25


def test_inverse_covariance_equals_the_centralised_estimate_over_a_fleet_run():
    def check(step, broker, fused_map, central):
        for landmark_id, fused in fused_map.items():
            expected_mean, expected_covariance = moments(*central[landmark_id])
            np.testing.assert_allclose(fused.covariance, expected_covariance, rtol=1e-9,
                                       err_msg=f'step {step}')
            np.testing.assert_allclose(fused.mean, expected_mean, rtol=1e-9, atol=1e-9,
                                       err_msg=f'step {step}')
        assert broker.fallback_count == 0

    run_fleet('inverse_covariance', check)


def test_covariance_intersection_is_never_more_confident_than_the_centralised_estimate():
    def check(step, broker, fused_map, central):
        for landmark_id, fused in fused_map.items():
            _, optimal_covariance = moments(*central[landmark_id])
            excess = fused.covariance - optimal_covariance
            assert np.linalg.eigvalsh(excess).min() >= -1e-12, f'step {step}'

    run_fleet('covariance_intersection', check)
