"""Slow, obvious twin of :class:`~fastslam_robot.core.fastslam.FastSlam`.

Written straight from Algorithm 1 of the report: a list of particles, each with a dict
of landmark EKFs, looped over particle by particle and observation by observation, with
plain matrix algebra in the robot frame. It makes exactly the same Generator calls as
the vectorised filter, so both consume the same random stream; tests check they agree.
It assumes valid input (no validation) and exists for tests and benchmarks only.
"""
import copy
import math

import numpy as np

from .fastslam import LandmarkEstimates, StepResult
from .models import lower_cholesky_2x2, novel_information, wrap_angle


class _Particle:
    def __init__(self, pose, weight):
        self.pose = pose  # (x, y, th)
        self.weight = weight  # log or linear, per config.log_weights
        self.landmarks = {}  # id -> (mean (2,), covariance (2, 2))


def _rotation_transpose(heading):
    """``H = Rot(th)^T``: Jacobian of the observation model w.r.t. the landmark."""
    c, s = math.cos(heading), math.sin(heading)
    return np.array([[c, s], [-s, c]])


def _observe(landmark, pose):
    return _rotation_transpose(pose[2]) @ (landmark - pose[:2])  # eqs. 4-5


def _inverse_observe(z, pose):
    return pose[:2] + _rotation_transpose(pose[2]).T @ z  # h^-1(z, x)


class ReferenceFastSlam:
    """Per-particle loop implementation with the same interface as ``FastSlam``.

    Parameters
    ----------
    config : FastSlamConfig
    rng : numpy.random.Generator
    initial_pose : array_like, shape (3,)
    """

    def __init__(self, config, rng, initial_pose=(0.0, 0.0, 0.0)):
        self.config = config.validate()
        self.rng = rng
        pose = np.array(initial_pose, dtype=float)
        pose[2] = wrap_angle(pose[2])
        self.particles = [_Particle(pose.copy(), self._uniform_weight())
                          for _ in range(config.num_particles)]
        self.observation_counts = {}
        self.motion_factor = lower_cholesky_2x2(config.motion_noise)

    def _uniform_weight(self):
        n = self.config.num_particles
        return -math.log(n) if self.config.log_weights else 1.0 / n

    @property
    def poses(self):
        """numpy.ndarray, shape (N, 3)."""
        return np.array([p.pose for p in self.particles])

    @property
    def weights(self):
        """numpy.ndarray, shape (N,): normalised linear weights."""
        if self.config.log_weights:
            return np.array([math.exp(p.weight) for p in self.particles])
        return np.array([p.weight for p in self.particles])

    def landmark_arrays(self, ids):
        """Per-particle landmark means ``(N, M, 2)``, covariances ``(N, M, 2, 2)``, seen mask."""
        n, m = len(self.particles), len(ids)
        means, covs, seen = np.zeros((n, m, 2)), np.zeros((n, m, 2, 2)), np.zeros((n, m), bool)
        for k, particle in enumerate(self.particles):
            for j, landmark_id in enumerate(ids):
                if landmark_id in particle.landmarks:
                    means[k, j], covs[k, j] = particle.landmarks[landmark_id]
                    seen[k, j] = True
        return means, covs, seen

    def step(self, control, observations):
        self.predict(control)
        recovered, new, updated = self.update(observations)
        weights = self.weights
        ess = 1.0 / sum(w * w for w in weights)
        resampled = (self.config.resampling == 'every_step'
                     or ess < self.config.ess_threshold * len(self.particles))
        if resampled:
            self.resample()
        return StepResult(ess, resampled, recovered, new, updated)

    def predict(self, control):
        d, dth = float(control[0]), float(control[1])
        noise = self.rng.standard_normal((len(self.particles), 2))
        for particle, n in zip(self.particles, noise):
            v = self.motion_factor @ n  # v ~ N(0, R)
            x, y, th = particle.pose
            particle.pose = np.array([x + (d + v[0]) * math.cos(th),  # eq. 1
                                      y + (d + v[0]) * math.sin(th),  # eq. 2
                                      wrap_angle(th + dth + v[1])])  # eq. 3

    def update(self, observations):
        default_q = np.asarray(self.config.observation_noise, dtype=float)
        q_per_observation = []
        for i in range(len(observations.ids)):
            if observations.has_covariance is not None and observations.has_covariance[i]:
                q = observations.covariances[i]
                q_per_observation.append(0.5 * (q + q.T))
            else:
                q_per_observation.append(default_q)
        ids = [int(i) for i in observations.ids]
        known = set().union(*(p.landmarks.keys() for p in self.particles))
        new = tuple(dict.fromkeys(i for i in ids if i not in known))
        updated = tuple(dict.fromkeys(i for i in ids if i in known))
        for particle in self.particles:
            for landmark_id, z, q in zip(ids, observations.xy, q_per_observation):
                pose = particle.pose
                h = _rotation_transpose(pose[2])
                if landmark_id not in particle.landmarks:
                    mean = _inverse_observe(z, pose)  # line 7
                    h_inv = np.linalg.inv(h)
                    cov = h_inv @ q @ h_inv.T  # line 9
                    likelihood = self.config.new_landmark_weight  # line 10: p0
                    log_likelihood = math.log(likelihood)
                else:
                    mean, cov = particle.landmarks[landmark_id]
                    z_hat = _observe(mean, pose)  # line 12
                    s = h @ cov @ h.T + q  # line 14
                    gain = cov @ h.T @ np.linalg.inv(s)  # line 15
                    innovation = z - z_hat
                    mean = mean + gain @ innovation  # line 16
                    i_kh = np.eye(2) - gain @ h
                    if self.config.joseph_form:
                        cov = i_kh @ cov @ i_kh.T + gain @ q @ gain.T
                    else:
                        cov = i_kh @ cov  # line 17
                    cov = 0.5 * (cov + cov.T)
                    mahalanobis = innovation @ np.linalg.inv(s) @ innovation
                    normaliser = math.sqrt(np.linalg.det(2.0 * math.pi * s))  # |2 pi S|^1/2
                    likelihood = math.exp(-0.5 * mahalanobis) / normaliser  # line 18
                    log_likelihood = -0.5 * mahalanobis - math.log(normaliser)
                particle.landmarks[landmark_id] = (mean, cov)
                if self.config.log_weights:
                    particle.weight += log_likelihood
                else:
                    particle.weight *= likelihood
        for landmark_id in ids:
            self.observation_counts[landmark_id] = self.observation_counts.get(landmark_id, 0) + 1
        return self._normalise(), new, updated

    def _normalise(self):
        values = [p.weight for p in self.particles]
        if self.config.log_weights:
            peak = max(values)
            if any(math.isnan(v) for v in values) or not math.isfinite(peak):
                return self._reset_weights()
            total = sum(math.exp(v - peak) for v in values)
            for particle in self.particles:
                particle.weight = particle.weight - peak - math.log(total)
            return False
        total = sum(values)
        if not (math.isfinite(total) and total > 0.0):
            return self._reset_weights()
        for particle in self.particles:
            particle.weight = particle.weight / total
        return False

    def _reset_weights(self):
        for particle in self.particles:
            particle.weight = self._uniform_weight()
        return True

    def resample(self):
        weights = self.weights
        n = len(weights)
        cumulative, running = [], 0.0
        for w in weights:
            running += w
            cumulative.append(running)
        cumulative[-1] = 1.0
        indices = []
        if self.config.resampler == 'multinomial':
            for u in self.rng.random(n):
                j = 0
                while cumulative[j] <= u:
                    j += 1
                indices.append(j)
        else:
            offset = self.rng.random()
            j = 0
            for i in range(n):
                u = (offset + i) / n
                while cumulative[j] <= u:
                    j += 1
                indices.append(j)
        self.particles = [copy.deepcopy(self.particles[j]) for j in indices]
        for particle in self.particles:
            particle.weight = self._uniform_weight()

    def pose_estimate(self):
        weights = self.weights
        sin_sum = sum(w * math.sin(p.pose[2]) for w, p in zip(weights, self.particles))
        cos_sum = sum(w * math.cos(p.pose[2]) for w, p in zip(weights, self.particles))
        mean = np.array([sum(w * p.pose[0] for w, p in zip(weights, self.particles)),
                         sum(w * p.pose[1] for w, p in zip(weights, self.particles)),
                         math.atan2(sin_sum, cos_sum)])
        cov = np.zeros((3, 3))
        for w, p in zip(weights, self.particles):
            r = p.pose - mean
            r[2] = wrap_angle(r[2])
            cov += w * np.outer(r, r)
        return mean, cov

    def landmark_estimates(self, ids):
        weights = self.weights
        means, covs = [], []
        for landmark_id in ids:
            holders = [(w, p.landmarks[landmark_id])
                       for w, p in zip(weights, self.particles) if landmark_id in p.landmarks]
            total = sum(w for w, _ in holders)
            mean = sum(w * m for w, (m, _) in holders) / total
            cov = sum(w * (c + np.outer(m - mean, m - mean)) for w, (m, c) in holders) / total
            means.append(mean)
            covs.append(cov)
        return LandmarkEstimates(
            ids=np.array(ids, dtype=np.int64), means=np.array(means), covariances=np.array(covs),
            observation_counts=np.array([self.observation_counts.get(i, 0) for i in ids]))

    def apply_external_estimate(self, landmark_id, mean, cov, mode=None):
        mode = self.config.external_estimate_mode if mode is None else mode
        mean, cov = np.asarray(mean, dtype=float), np.asarray(cov, dtype=float)
        cov = 0.5 * (cov + cov.T)
        informed = mode == 'information_update' and any(
            landmark_id in p.landmarks for p in self.particles)
        if informed:
            own = self.landmark_estimates([landmark_id])
            d_info, d_vec = novel_information(own.means[0], own.covariances[0], mean, cov)
        for particle in self.particles:
            if informed and landmark_id in particle.landmarks:
                mu, sigma = particle.landmarks[landmark_id]
                information = np.linalg.inv(sigma)  # Y_k
                vector = information @ mu  # y_k = Y_k mu_k
                new_cov = np.linalg.inv(information + d_info)  # (Y_k + dY)^-1
                new_mean = new_cov @ (vector + d_vec)  # (Y_k + dY)^-1 (y_k + dy)
                particle.landmarks[landmark_id] = (new_mean, 0.5 * (new_cov + new_cov.T))
            else:
                particle.landmarks[landmark_id] = (mean.copy(), cov.copy())
