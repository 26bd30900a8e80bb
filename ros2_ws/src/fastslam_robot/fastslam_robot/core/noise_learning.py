"""The robot's noise, learned from its own data: landmarks seen again through the odometry.

Why
---
A filter told the wrong noise is wrong about its own uncertainty: told half the real
standard deviation it is overconfident, told twice it under-weights what it sees. Users
rarely know their noise. What a robot does know is its odometry and its observations, and
the landmarks do not move: a landmark seen at control ``a`` and again at control ``b`` is at
the same place, so the two sightings, carried into one frame through the odometry between
them, differ only by the noise. Their difference is an innovation of the sensor and motion
models alone, independent of the filter's estimate (which may itself be wrong).

Model
-----
With odometry poses ``(p_k, th_k)`` (the controls integrated without noise, in any frame)
the sighting ``z`` at pose ``k`` puts the landmark at ``m_k = p_k + Rot(th_k) z``. For two
sightings ``a < b`` of one landmark, ``e = m_b - m_a`` has mean zero and, to first order,
covariance ``S = q O + beta M`` with

    O = Rot_b C_b Rot_b^T + Rot_a C_a Rot_a^T
    M = sum_{k = a+1..b} [ R_dd(u_k) t_k t_k^T + R_tt(u_k) n_k n_k^T
                           + R_dt(u_k) (t_k n_k^T + n_k t_k^T) ]

where ``C`` is an observation's covariance (its own, or Q), ``t_k`` the heading before
control ``k`` (its distance noise moves every later pose along it), ``n_k = perp(m - p_k)``
(its heading noise turns every later pose about ``p_k``), ``R(u)`` the motion noise the
filter is told, and ``q``, ``beta`` the factors by which the real noise differs from the
told (1 and 1 when told the truth). Each sum over the controls between two sightings is a
difference of prefix sums over the robot's controls (:class:`ControlLog`), so a pair costs
the same whatever the gap.

Estimation
----------
Each new sighting is paired with earlier sightings of the same landmark 1, 2, 4, ...
``2^(L-1)`` sightings back (short gaps see the sensor, long ones the motion). The factors
are the maximum-likelihood (Fisher-scoring) solution of the pairs' Gaussian likelihood
with the weights of the told noise: linear in ``(q, beta)``, so unbiased whatever they are
(MINQUE). Once ``GATE_AFTER_PAIRS`` pairs are in, a pair beyond the 0.999 quantile of its
chi-square distribution under the estimate is left out (a misread label or a moved
landmark is not noise to learn).

The pairs are far from independent: landmarks seen over the same stretch of path share its
motion noise, so that one robot's path holds only a few independent samples of it (the
motion noise of the report's world, 1 cm per step against 10 cm of sensor noise, is known
from 500 steps to about 50 %). The standard errors therefore come from the scatter of the
scores between blocks of ``block_controls`` controls (a clustered sandwich estimate), not
from the Fisher information, which would overstate them many times. A factor replaces the
told value only once the told value lies outside its 95 % interval (about two standard
errors): a larger noise is taken at its estimate, a smaller one at the upper end of its
interval, so that what the data cannot decide stays as told and the filter errs, if at
all, towards caution.

The sensor's factor is known far sooner: its pairs (a landmark seen at two neighbouring
steps) are nearly independent, so before the blocks give its standard error, the one from
the information (times ``EARLY_OBSERVATION_ERROR_ALLOWANCE`` and the factor) decides whether
the sensor is noisier than told, and a filter told half the sensor's standard deviation
takes the factor within its first 10-20 steps instead of the 130 that three blocks take. A
smaller noise waits for the blocks: told too much of both, a sharp sensor taken early
against a motion noise still as told made the particles' weights degenerate (pose RMSE
0.165 against 0.141 m, four_robots seeds 100-109).

The reported covariance does not wait for the motion's factor either: the error model takes
the motion noise at the larger of the factor in use and the estimate (capped at
``MAX_ERROR_MOTION_FACTOR``), from the first estimate on. Told too little motion noise, a robot's covariance would otherwise stay
overconfident for the hundreds of steps its motion factor takes to become significant, and
the damage is done by then; told the truth, a chance estimate above 1 makes the covariance a
little cautious and changes no particle (a larger motion noise in the particles themselves
costs accuracy: told twice the motion noise's standard deviation, the default filter's pose
error grew by about 30 % on four_robots; docs/consistency.md).
"""
import dataclasses
import math

import numpy as np
from fastslam_util.rules import inverse_symmetric_2x2

from .models import wrap_angle

# Earlier sightings of a landmark that a new one is paired with: this many back, 1, 2, 4, ...
DEFAULT_LAGS = 7
PAIR_GATE = 13.8155  # chi-square quantile 0.999, 2 dof
# A factor in use is never below this (half the told standard deviation). On real data the
# pairs understate the noise: MRCLAM's sightings of a landmark at neighbouring steps share
# much of their error, the learner found 0.03-0.1 of the fitted sensor variance, and a filter
# that took it lost robot1 (2.4-2.8 m pose RMSE, Dataset 7, seeds 0-1; docs/consistency.md).
MIN_FACTOR = 0.25
GATE_AFTER_PAIRS = 200  # pairs taken before the gate applies (it needs an estimate)
# Before the blocks give the sensor factor's standard error, it is this many times the one the
# information gives at the told noise, times the factor (the error grows with the noise):
# against the blocks' later, the information's was 2-7 times too small when told half.
EARLY_OBSERVATION_ERROR_ALLOWANCE = 2.0
EARLY_OBSERVATION_DOF = 30  # the early interval's t quantile (hundreds of pairs: about normal)
# The error model's motion factor at most (the estimate from the first pairs ranges over
# -30 to 20 when the truth is 1 to 4; a cap keeps one wild start from swamping the covariance).
MAX_ERROR_MOTION_FACTOR = 10.0
DEFAULT_BLOCK_CONTROLS = 64


class ControlLog:
    """Prefix sums over one robot's controls, from which :class:`NoiseLearner` takes the
    motion term ``M`` of any run of controls in constant time.

    With the told motion noise of each control, ``a = R_dd(u)``, ``b = R_tt(u)`` and
    ``c = R_dt(u)``, it keeps the running sums of ``a t t^T`` (3 entries), ``b``, ``b p`` (2),
    ``b p p^T`` (3), ``c t`` (2) and ``c t perp(p)^T`` (4), with ``t`` the heading before the
    control and ``p`` the position after it (module docstring).

    Parameters
    ----------
    pose : sequence of float, shape (3,)
    told : numpy.ndarray, shape (3, 3)
        Rows ``(1, |d|, |dth|)``, columns ``(dd, dt, tt)``: ``R(u)`` is linear in them.
    """

    WIDTH = 15

    def __init__(self, pose, told):
        self.pose = [float(v) for v in pose]
        self._told = [tuple(map(float, row)) for row in np.asarray(told).T]  # dd, dt, tt
        self._sums = np.zeros((64, self.WIDTH))  # row k: the sums over controls 1..k
        self.count = 0  # controls so far: the index of the current pose

    def add(self, controls):
        """Take controls ``(d, dth)`` (K, 2); the pose moves through them without noise."""
        controls = np.asarray(controls, dtype=float).reshape(-1, 2)
        if self.count + len(controls) >= len(self._sums):
            grown = np.zeros((2 * (self.count + len(controls)) + 1, self.WIDTH))
            grown[:self.count + 1] = self._sums[:self.count + 1]
            self._sums = grown
        x, y, th = self.pose
        (dd0, dd1, dd2), (dt0, dt1, dt2), (tt0, tt1, tt2) = self._told
        running = self._sums[self.count].tolist()
        for d, dth in controls.tolist():
            c, s = math.cos(th), math.sin(th)
            x, y, th = x + d * c, y + d * s, wrap_angle(th + dth)
            ad, at = abs(d), abs(dth)
            a = dd0 + dd1 * ad + dd2 * at
            b = tt0 + tt1 * ad + tt2 * at
            k = dt0 + dt1 * ad + dt2 * at
            # t = (c, s), perp(p) = (-y, x)
            for index, value in enumerate((
                    a * c * c, a * c * s, a * s * s, b, b * x, b * y, b * x * x, b * x * y,
                    b * y * y, k * c, k * s, -k * c * y, k * c * x, -k * s * y, k * s * x)):
                running[index] += value
            self.count += 1
            self._sums[self.count] = running
        self.pose = [x, y, th]

    def motion(self, first, last, m):
        """``M`` (K, 2, 2) over the controls ``first + 1 .. last`` (K,), for landmarks at
        ``m`` (K, 2)."""
        sums = self._sums[last] - self._sums[first]
        mx, my = m[:, 0], m[:, 1]
        weight, px, py = sums[:, 3], sums[:, 4], sums[:, 5]
        # sum b v v^T, v = m - p; n n^T = perp(v) perp(v)^T = [[vy^2, -vx vy], [., vx^2]]
        vxx = weight * mx * mx - 2.0 * mx * px + sums[:, 6]
        vxy = weight * mx * my - mx * py - my * px + sums[:, 7]
        vyy = weight * my * my - 2.0 * my * py + sums[:, 8]
        # sum c t perp(v)^T = (sum c t) perp(m)^T - sum c t perp(p)^T, perp(m) = (-my, mx)
        c00 = -sums[:, 9] * my - sums[:, 11]
        c01 = sums[:, 9] * mx - sums[:, 12]
        c10 = -sums[:, 10] * my - sums[:, 13]
        c11 = sums[:, 10] * mx - sums[:, 14]
        result = np.empty((len(m), 2, 2))
        result[:, 0, 0] = sums[:, 0] + vyy + 2.0 * c00
        result[:, 1, 1] = sums[:, 2] + vxx + 2.0 * c11
        result[:, 0, 1] = result[:, 1, 0] = sums[:, 1] - vxy + c01 + c10
        return result


@dataclasses.dataclass(frozen=True)
class NoiseEstimate:
    """What a :class:`NoiseLearner` has learned: factors on the told noise's variances.

    Attributes
    ----------
    observation_scale, motion_scale : float
        The factors in use (1 where the data do not reject the told noise).
    error_motion_scale : float
        The factor on the motion noise in the error model (the reported covariance): the
        larger of ``motion_scale`` and the estimate, at most ``MAX_ERROR_MOTION_FACTOR``.
    observation_estimate, motion_estimate : float
        The maximum-likelihood factors (NaN before any pair).
    observation_error, motion_error : float
        Their standard errors (NaN before three blocks; the observation's, before then, the
        cautious one from the information).
    pairs : int
        Pairs of sightings taken.
    """

    observation_scale: float = 1.0
    motion_scale: float = 1.0
    error_motion_scale: float = 1.0
    observation_estimate: float = math.nan
    motion_estimate: float = math.nan
    observation_error: float = math.nan
    motion_error: float = math.nan
    pairs: int = 0


def factor_in_use(estimate, error, dof):
    """The factor a filter uses: 1 (the told noise) unless 1 lies outside the 95 % interval
    ``estimate +- t error`` (``t`` of Student's distribution with ``dof`` degrees of
    freedom, those of the error); then the estimate if the noise is larger, the interval's
    upper end if it is smaller, but not below ``MIN_FACTOR`` (a filter told too much noise
    can trust its data at most twice as much as told)."""
    if not (math.isfinite(estimate) and math.isfinite(error)) or dof < 1:
        return 1.0
    half_width = _student_t_975(dof) * error
    if estimate - half_width > 1.0:
        return estimate
    if estimate + half_width < 1.0:
        return max(estimate + half_width, MIN_FACTOR)
    return 1.0


def error_motion_factor(motion_scale, estimate):
    """The error model's factor on the motion noise: the larger of the factor in use and the
    estimate (module docstring), at most ``MAX_ERROR_MOTION_FACTOR``."""
    if not math.isfinite(estimate):
        return motion_scale
    return max(motion_scale, min(estimate, MAX_ERROR_MOTION_FACTOR))


def _student_t_975(dof):
    """The 0.975 quantile of Student's t with ``dof`` degrees of freedom (table; 1.96 beyond)."""
    table = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201,
             2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086)
    if dof <= len(table):
        return table[dof - 1]
    return 1.96 + 2.4 / dof  # within 0.005 of the quantile from 21 dof on


class NoiseLearner:
    """Factors on a robot's told noise, learned from pairs of sightings of a landmark.

    Parameters
    ----------
    initial_pose : sequence of float, shape (3,)
        The robot's first odometry pose (any frame).
    motion_noise : array_like, shape (2, 2)
        The told R.
    motion_noise_per_m, motion_noise_per_rad : array_like, shape (2,)
        The told variances added per metre and per radian of a control.
    lags : int
        A new sighting is paired with the earlier ones ``1, 2, ..., 2^(lags-1)`` back.
    block_controls : int
        Controls per block of the standard errors; pairs longer than that are not taken,
        so that only neighbouring blocks share noise.
    batch_observations : int
        The pairs of this many :meth:`observe` calls are learned from at once (numpy's
        cost per call, not the arithmetic, is what a small batch pays).
    """

    def __init__(self, initial_pose, motion_noise, motion_noise_per_m=(0.0, 0.0),
                 motion_noise_per_rad=(0.0, 0.0), lags=DEFAULT_LAGS,
                 block_controls=DEFAULT_BLOCK_CONTROLS, batch_observations=10):
        r = np.asarray(motion_noise, dtype=float)
        per_m = np.asarray(motion_noise_per_m, dtype=float)
        per_rad = np.asarray(motion_noise_per_rad, dtype=float)
        # R(u) = (1, |d|, |dth|) . the rows, per entry (dd, dt, tt) in the columns
        told = np.array([[r[0, 0], 0.5 * (r[0, 1] + r[1, 0]), r[1, 1]],
                         [per_m[0], 0.0, per_m[1]], [per_rad[0], 0.0, per_rad[1]]])
        self._log = ControlLog(initial_pose, told)
        self._lags = [2 ** k for k in range(lags)]
        self._keep = self._lags[-1]
        self._history = {}  # landmark id -> list of (control index, m (2,), C_w (2, 2))
        self._block_controls = block_controls
        self._information = np.zeros((2, 2))
        self._score = np.zeros(2)
        # Closed blocks' scores and information, summed as the sandwich needs them:
        # sum g g^T, sum g (x) F, sum F (x) F; the open block's apart.
        self._block = None  # (index, information, score) of the open block
        self._closed = [np.zeros((2, 2)), np.zeros((2, 2, 2)), np.zeros((2, 2, 2, 2)), 0]
        self._estimate = NoiseEstimate()
        self._batch = batch_observations
        self._calls = 0
        self._pending = ([], [], [], [])  # pairs not yet learned from

    def add_controls(self, controls):
        """The controls ``(d, dth)`` (K, 2) the robot moved through since its last call."""
        self._log.add(controls)

    @property
    def estimate(self):
        """NoiseEstimate: what has been learned so far."""
        return self._estimate

    def observe(self, ids, xy, covariances):
        """Sightings at the current pose: landmark ids (K,), robot-frame positions (K, 2)
        and covariances (K, 2, 2) (each observation's own, or Q). Pairs them with earlier
        sightings, learns from the pairs, and remembers them; returns the estimate."""
        x, y, th = self._log.pose
        c, s = math.cos(th), math.sin(th)
        rotation = np.array([[c, -s], [s, c]])
        here = self._log.count
        world = np.array([x, y]) + np.asarray(xy, dtype=float) @ rotation.T
        world_covariances = rotation @ np.asarray(covariances, dtype=float) @ rotation.T
        firsts, means, previous, lasts = self._pending
        for landmark_id, m, cov in zip(np.asarray(ids).tolist(), world, world_covariances):
            history = self._history.setdefault(landmark_id, [])
            for lag in self._lags:
                if lag > len(history):
                    break
                first, m_a, cov_a = history[-lag]
                if first == here or here - first > self._block_controls:
                    continue
                firsts.append(first)
                lasts.append(here)
                means.append((m, m_a))
                previous.append((cov, cov_a))
            history.append((here, m, cov))
            del history[:-self._keep]
        self._calls += 1
        if firsts and self._calls % self._batch == 0:
            self._learn(np.array(firsts), np.array(lasts), np.array(means), np.array(previous))
            self._pending = ([], [], [], [])
        return self._estimate

    def _learn(self, firsts, lasts, means, covariances):
        """Scores of a batch of pairs: control indices (P,) and (P,), means (P, 2, 2),
        covariances (P, 2, 2, 2)."""
        residuals = means[:, 0] - means[:, 1]
        sensor = covariances[:, 0] + covariances[:, 1]
        motion = self._log.motion(firsts, lasts, means[:, 0])
        here = int(lasts[-1])
        estimate = self._estimate
        inside = np.ones(len(firsts), dtype=bool)
        if estimate.pairs >= GATE_AFTER_PAIRS:
            # The gate at the estimate (at the told noise it would cut off the tails of a
            # larger noise than told, and bias what is learned towards the told).
            current = (max(estimate.observation_estimate, 0.1) * sensor
                       + max(estimate.motion_estimate, 0.1) * motion)
            inside = _mahalanobis(current, residuals) <= PAIR_GATE
            if not inside.any():
                return
        residuals, sensor, motion = residuals[inside], sensor[inside], motion[inside]
        inverse = inverse_symmetric_2x2(sensor + motion)  # weights at the told noise
        parts = (sensor, motion)
        weighted = [inverse @ part @ inverse for part in parts]  # S^-1 B S^-1
        score = np.array([0.5 * np.einsum('pi,pij,pj->', residuals, w, residuals)
                          for w in weighted])
        information = np.array([[0.5 * np.einsum('pij,pji->', w, part) for part in parts]
                                for w in weighted])
        self._information += information
        self._score += score
        block = here // self._block_controls
        if self._block is None or self._block[0] != block:
            if self._block is not None:
                self._close(*self._block[1:])
            self._block = (block, np.zeros((2, 2)), np.zeros(2))
        self._block[1][...] += information
        self._block[2][...] += score
        self._estimate = self._solve(estimate.pairs + int(inside.sum()))

    def _close(self, information, score):
        outer, cross, square, count = self._closed
        self._closed = [outer + np.outer(score, score),
                        cross + np.einsum('i,jk->ijk', score, information),
                        square + np.einsum('ij,kl->ijkl', information, information), count + 1]

    def _solve(self, pairs):
        try:
            factors = np.linalg.solve(self._information, self._score)
        except np.linalg.LinAlgError:
            return dataclasses.replace(self._estimate, pairs=pairs)
        outer, cross, square, count = self._closed
        # Clustered sandwich: F^-1 (sum_b u_b u_b^T) F^-1 with u_b = g_b - F_b theta, the
        # blocks' scores at the estimate: their scatter, not F, says how well it is known.
        blocks = count + 1
        errors = (math.nan, math.nan)
        if blocks >= 3:
            fitted = np.einsum('ijk,k->ij', cross, factors)  # sum g_b (F_b theta)^T
            spread = (outer - fitted - fitted.T
                      + np.einsum('ijkl,j,l->ik', square, factors, factors))
            _, information, score = self._block
            open_score = score - information @ factors
            spread = spread + np.outer(open_score, open_score)
            inverse = np.linalg.inv(self._information)
            variance = inverse @ spread @ inverse * blocks / (blocks - 1)
            errors = tuple(math.sqrt(max(v, 0.0)) for v in np.diag(variance))
        (q, beta), (q_error, beta_error) = factors.tolist(), errors
        dof = observation_dof = blocks - 1
        if not math.isfinite(q_error) and q > 1.0:
            # Before the blocks: a larger sensor noise from the information, made cautious
            # (module docstring); its pairs are nearly independent, the motion's are not.
            q_error = (EARLY_OBSERVATION_ERROR_ALLOWANCE * q
                       * math.sqrt(max(np.linalg.inv(self._information)[0, 0], 0.0)))
            observation_dof = EARLY_OBSERVATION_DOF
        motion_scale = factor_in_use(beta, beta_error, dof)
        return NoiseEstimate(observation_scale=factor_in_use(q, q_error, observation_dof),
                             motion_scale=motion_scale,
                             error_motion_scale=error_motion_factor(motion_scale, beta),
                             observation_estimate=q, motion_estimate=beta,
                             observation_error=q_error, motion_error=beta_error, pairs=pairs)


def _mahalanobis(matrices, residuals):
    """``e^T S^-1 e`` of residuals (P, 2) under symmetric (P, 2, 2) covariances."""
    a, b, d = matrices[:, 0, 0], matrices[:, 0, 1], matrices[:, 1, 1]
    x, y = residuals[:, 0], residuals[:, 1]
    return (d * x * x - 2.0 * b * x * y + a * y * y) / (a * d - b * b)
