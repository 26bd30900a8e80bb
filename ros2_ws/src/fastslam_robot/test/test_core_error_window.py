"""The error model's window (error_model.py, "Big maps"): exact where its model holds, the
dense model within the window, bounded state beyond it, and the filter's estimates unchanged."""
import math

import numpy as np
import pytest
from fastslam_robot.core import FastSlam, FastSlamConfig, Observations
from fastslam_robot.core.error_model import ErrorModel

NOISE = np.tile(0.01 * np.eye(2), (1, 1, 1))


def drifted(window):
    """A model whose pose error is full rank (noisy motion with turns), no landmark yet."""
    model = ErrorModel((0.0, 0.0, 0.0), capacity=2, window=window)
    for _ in range(20):
        model.predict((0.2, 0.1), (1e-3, 0.0, 1e-3))
    return model


def add_one(model, offset):
    pose = model.prior()[0]
    model.add_landmarks(pose, np.array([offset]), NOISE)


def test_landmarks_moved_out_and_back_are_exact_when_the_pose_explains_their_correlation():
    """Landmarks mapped from one drifting pose, then noise-free motion: each landmark's error
    is the pose's error through a linear map plus its own noise, which is the window's model,
    so moving them outside and bringing them back loses nothing (against the dense model)."""
    dense, windowed = drifted(None), drifted(2)
    offsets = [(1.0, 0.5), (2.0, -1.0), (0.5, 2.0), (3.0, 0.0), (-1.0, 1.5)]
    for offset in offsets:
        for model in (dense, windowed):
            add_one(model, offset)
            model.predict((0.3, -0.2), (0.0, 0.0, 0.0))
    assert windowed.outside_window >= 3 and dense.outside_window == 0
    np.testing.assert_allclose(windowed.covariance, dense.covariance, rtol=1e-9, atol=1e-14)
    windowed.observation_blocks(np.array([0, 1, 2]))  # back into the window
    assert windowed.outside_window == 2
    np.testing.assert_allclose(windowed.covariance, dense.covariance, rtol=1e-9, atol=1e-14)
    for slots in ([0], [4, 2]):
        np.testing.assert_allclose(windowed.landmark_covariances(slots),
                                   dense.landmark_covariances(slots), rtol=1e-9, atol=1e-14)
    # One observation: the pose's correlation with every landmark, outside ones included
    # (moved by T), is still exact; the model holds from then on only approximately.
    pose, spread = dense.prior()
    for model in (dense, windowed):
        model.observe(pose, spread, np.array([1]), np.array([pose[:2] + 1.0]),
                      np.array([0.02 * np.eye(2)]), NOISE)
    assert windowed.outside_window == 2
    np.testing.assert_allclose(windowed.covariance[:3], dense.covariance[:3], rtol=1e-9,
                               atol=1e-14)


def observed_runs(window, steps=120, seed=3):
    """The dense and a windowed model following the same filter-like sequence: motion,
    new landmarks, and observations of landmarks seen before (some of them long ago)."""
    rng = np.random.default_rng(seed)
    dense, windowed = drifted(None), drifted(window)
    mapped, observed = 0, set()
    first_return = mapped_before = None
    for step in range(steps):
        for model in (dense, windowed):
            model.predict((0.2, 0.05), (1e-4, 0.0, 1e-5))
        if step % 3 == 0:
            offset = rng.uniform(-3, 3, size=2)
            for model in (dense, windowed):
                add_one(model, offset)
            mapped += 1
        elif mapped > 2:
            # The latest landmarks; from step 60 on, now and then one from anywhere (a return).
            slot = int(rng.integers(mapped) if step % 10 == 1 and step > 60
                       else mapped - 1 - rng.integers(min(mapped, 2)))
            observed.add(slot)
            if first_return is None and windowed._position[slot] < 0:
                first_return, mapped_before = step, mapped
            pose, spread = dense.prior()
            for model in (dense, windowed):
                model.observe(pose, spread + 1e-4 * np.eye(3), np.array([slot]),
                              np.array([pose[:2] + 1.0]), np.array([0.02 * np.eye(2)]), NOISE)
    return dense, windowed, first_return, observed, mapped_before


def test_beyond_the_window_the_state_stays_a_covariance_and_the_unobserved_marginals_exact():
    dense, windowed, first_return, observed, mapped_before = observed_runs(window=8)
    assert first_return is not None and windowed.outside_window > 20
    joint = windowed.covariance
    np.testing.assert_array_equal(joint, joint.T)
    assert np.linalg.eigvalsh(joint).min() > -1e-10 * np.abs(joint).max()
    assert windowed._covariance.shape[0] <= 3 + 2 * 8  # P holds the window only
    # A landmark mapped before the first return (the pose is exact until then) and not
    # observed since keeps its marginal whatever the window.
    unobserved = sorted(set(range(mapped_before)) - observed)
    assert len(unobserved) >= 3
    np.testing.assert_allclose(windowed.landmark_covariances(unobserved),
                               dense.landmark_covariances(unobserved), rtol=1e-12)


def test_until_a_landmark_comes_back_the_pose_covariance_is_the_dense_models():
    first_return = observed_runs(window=8, steps=200)[2]
    # Both re-run up to the first return: the pose is exact there.
    dense, windowed = observed_runs(window=8, steps=first_return)[:2]
    assert windowed.outside_window > 0
    np.testing.assert_allclose(windowed.pose_covariance(), dense.pose_covariance(),
                               rtol=1e-10, atol=1e-15)


def test_a_correction_moves_outside_landmarks_along_their_regression_on_the_pose():
    windowed = observed_runs(window=8)[1]
    outside = np.flatnonzero(windowed._position[:windowed.num_landmarks] < 0)
    inside = np.flatnonzero(windowed._position[:windowed.num_landmarks] >= 0)[:2]
    joint = windowed.covariance
    correction = windowed.correction(inside, np.zeros((2, 2)), np.full((2, 2), 0.05),
                                     np.tile(0.01 * np.eye(2), (2, 1, 1)))
    rows = np.ravel([[3 + 2 * s, 4 + 2 * s] for s in inside])
    expected = joint[:, rows] @ np.linalg.solve(joint[np.ix_(rows, rows)] + 0.01 * np.eye(4),
                                                np.full(4, 0.05))
    np.testing.assert_allclose(correction.delta, expected, rtol=1e-8, atol=1e-12)
    assert np.abs(correction.delta[3 + 2 * outside[0]:5 + 2 * outside[0]]).max() > 0.0


def test_the_window_changes_no_estimate_and_bounds_the_model():
    """The filter's gains come from its particles, not from the error model: a window
    smaller than the map changes the reported covariances only (no gate, no fusion)."""
    rng = np.random.default_rng(0)
    landmarks = rng.uniform(-6.0, 6.0, size=(150, 2))

    def run(window):
        config = FastSlamConfig(num_particles=20, max_landmarks=200,
                                error_model_window=window).validate()
        slam = FastSlam(config, np.random.default_rng(1), (0.0, 0.0, 0.0))
        pose = np.zeros(3)
        for _ in range(300):
            slam.step((0.1, 0.05), visible(pose, landmarks))
            pose = pose + (0.1 * math.cos(pose[2]), 0.1 * math.sin(pose[2]), 0.05)
        return slam

    dense, windowed = run(1000), run(16)
    np.testing.assert_array_equal(windowed.poses, dense.poses)
    np.testing.assert_array_equal(windowed.landmark_means, dense.landmark_means)
    assert windowed.num_landmarks > 100
    assert not np.allclose(windowed.landmark_estimates().covariances,
                           dense.landmark_estimates().covariances)
    mean, covariance = windowed.pose_estimate()
    assert np.linalg.eigvalsh(covariance).min() > 0.0


def visible(pose, landmarks):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    relative = (landmarks - pose[:2]) @ np.array([[c, -s], [s, c]])
    seen = (np.hypot(*relative.T) < 4.0) & (relative[:, 0] > 0.0)
    return Observations(ids=np.flatnonzero(seen) + 1, xy=relative[seen])


def test_a_window_below_one_is_refused():
    with pytest.raises(ValueError, match='window'):
        ErrorModel((0.0, 0.0, 0.0), window=0)
