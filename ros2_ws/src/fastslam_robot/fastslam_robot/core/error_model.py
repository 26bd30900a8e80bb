"""Linearised covariance of the error of a FastSLAM estimate: what the robot reports.

Why
---
A FastSLAM particle set represents the uncertainty of the robot's path by the diversity of
its particles. Resampling removes that diversity from the past: after a few resamplings all
particles descend from one ancestor, so they share one map of the older landmarks, and the
moment-matched covariances over the particles shrink to the per-particle EKF covariances,
which are conditioned on that single path and carry none of its error (Bailey, Nieto and
Nebot, "Consistency of the FastSLAM algorithm", ICRA 2006). The estimate stays good; the
uncertainty it states becomes far too small.

What
----
:class:`ErrorModel` propagates, beside the particles, the covariance ``P`` of the error
``e = truth - estimate`` of the filter's mean pose and map, linearised along the estimate:
state ``(x, y, th)`` of the pose, then ``(x, y)`` of every landmark slot in map order. It
does not estimate anything; it follows what the particle filter does to its estimate:

* prediction: ``e_x <- F e_x + V v``, ``v ~ N(0, R)``, with the motion model's Jacobians
  (report eqs. 1-3) at the filter's mean pose;
* an observation of a mapped landmark, in the world frame (``nu = p + Rot(th) z - m``, whose
  Jacobians are ``G_x = [[-1, 0, m_y - y], [0, -1, -(m_x - x)]]`` for the pose and the
  identity for the landmark): the particle set corrects its pose with its own Bayesian gain
  ``K_x = C_x G_x^T (G_x C_x G_x^T + C_m + Q_w)^-1`` (``C_x``, ``C_m``: the pose and landmark
  covariances over the particles, ``Q_w`` the noise rotated to the world frame), then each
  particle's landmark EKF takes ``K_m = C_m (C_m + Q_w)^-1`` of the remaining innovation; no
  other landmark moves. For any linear gains the error covariance follows exactly by the
  Joseph form ``P' = A P A^T + B Q B^T``, whatever the gains' optimality: so old landmarks
  whose particle maps have coalesced keep the uncertainty of the path they were mapped
  from, which an optimal (EKF-SLAM) update would have reduced through correlations that the
  particles no longer hold;
* a new landmark ``m = p + Rot(th) z``: ``e_m = J e_x + Rot v`` with
  ``J = [[1, 0, -(m_y - y)], [0, 1, m_x - x]]``.

Big maps: ``P`` is dense, so its memory grows with the square of the map. With a window of
``W`` landmarks (``FastSlamConfig.error_model_window``) only the ``W`` most recently used
landmarks are kept in ``P`` jointly with the pose. Beyond it, the least recently used move
out in groups of at least ``W / 8`` (landmarks used at about the same time: mapped from
about the same stretch of path): a group ``B`` keeps its own joint covariance ``D_B`` and its
cross-covariance with the pose ``C_B = Cov(e_x, e_B)``, and its correlation with everything
else is taken to pass through the pose: ``e_B = C_B^T P_xx^-1 e_x + n_B``, ``n_B``
independent of the rest. Under that model a change of the pose error
``e_x' = A_xx e_x + A_xr e_r + w`` moves every ``C_B`` by one 3x3 matrix
``T = A_xx + A_xr P_rx P_xx^-1`` (composed lazily), ``D_B`` does not change (unobserved
landmarks' errors do not), and a group one of whose landmarks is used again returns to ``P``
whole, with the cross-covariances the model implies. Memory and cost per step are then
bounded by ``W`` whatever the map's size; what the model leaves out is the correlation of
two groups beyond what they share through the current pose (its cost in honesty:
docs/big_maps.md). Maps within the window are exactly the dense model.

Information from other robots (fused estimates) is not counted here: its correlation with
the robot's own estimate is unknown (it contains what the robot sent), so the reported
covariance stays the robot's own bound, conservative once fusion has made the estimate
better (see :meth:`joint_correction`).
"""
import dataclasses
import math

import numpy as np

from .models import symmetrised

POSE_DIMENSION = 3
# Largest condition number of the linear system of a correction (the same bound the broker
# puts on a covariance): beyond it the correction is ill-defined and skipped.
MAX_CONDITION_NUMBER = 1e12
# External estimates whose normalised innovation against the robot's own is beyond this
# upper tail of its chi-square distribution contradict the robot (ErrorModel.correction).
CORRECTION_GATE_TAIL = 1e-6
# Weights w of the covariance-intersection posteriors of ErrorModel.conditioned.
CI_WEIGHTS = tuple(np.linspace(0.1, 0.9, 9))


@dataclasses.dataclass(frozen=True)
class Correction:
    """Outcome of :meth:`ErrorModel.correction`.

    Attributes
    ----------
    delta : numpy.ndarray or None
        The correction of the estimate (pose, then every landmark slot), or None when the
        estimates kept contradict the robot as a whole or the system is singular.
    kept : numpy.ndarray of bool, shape (L,)
        The estimates used.
    refused : dict of int to float
        Index of each estimate left out by the landmark test, and its statistic.
    """

    delta: object
    kept: np.ndarray
    refused: dict


class ErrorModel:
    """Error covariance of a filter's pose and map estimate (module docstring).

    Parameters
    ----------
    initial_pose : array_like, shape (3,)
        The known start pose: the error starts at zero.
    capacity : int
        Landmark slots to allocate at first (grown by doubling).
    window : int or None
        Landmarks kept jointly in ``P`` (module docstring, "Big maps"); None: all. ``P`` is
        allocated for the whole window at once (zeroed lazily by the system, so memory
        grows as the map does), so that no step copies it to grow.
    """

    def __init__(self, initial_pose, capacity=16, window=None):
        if window is not None and window < 1:
            raise ValueError(f'window must be >= 1 or None, got {window!r}')
        self._window = window
        rows = POSE_DIMENSION + 2 * (capacity if window is None else window)
        self._covariance = np.zeros((rows, rows))
        self._size = POSE_DIMENSION  # rows of P in use: the pose, then positions in use
        self._num_slots = 0
        self._position = np.zeros(capacity, dtype=np.intp)  # slot -> position in P, -1 outside
        self._occupant = []  # position -> slot, -1 free
        self._free = []  # positions freed by landmarks moved outside the window
        self._last_use = np.zeros(capacity, dtype=np.int64)  # per slot, of self._clock
        self._clock = 0
        self._outside_cross = np.zeros((capacity, POSE_DIMENSION, 2))  # C_j, outside slots
        self._outside_cov = np.zeros((capacity, 2, 2))  # marginal D_j, outside slots
        self._group_of = np.zeros(capacity, dtype=np.intp)  # outside slot -> its group
        self._groups = {}  # group -> (its slots, D_B (2K, 2K))
        self._next_group = 0
        self._outside_count = 0
        self._pending = None  # T (3, 3) not yet applied to the outside C_j; None: identity
        self._reference = [float(v) for v in initial_pose]  # pose the motion Jacobians use
        # The controls since the last update compose to F = I + (a, b, 0) e_th^T and a noise
        # covariance Q (6 entries: xx, xy, xth, yy, yth, thth): F of eqs. 1-3 keeps that form.
        self._transition = [0.0, 0.0]
        self._process_noise = (0.0,) * 6
        self._spread = (0.0,) * 6  # particles' pose covariance, same layout
        self._motion_pending = False
        self.skipped_observations = 0  # observations whose gains were degenerate

    # -- state ---------------------------------------------------------------------

    @property
    def num_landmarks(self):
        """int: landmark slots in the state."""
        return self._num_slots

    @property
    def outside_window(self):
        """int: landmark slots kept outside the window (module docstring, "Big maps")."""
        return self._outside_count

    @property
    def covariance(self):
        """numpy.ndarray, shape (3 + 2 M, 3 + 2 M): ``P`` in slot order with the pending
        motion applied (a copy; beyond the window, the model's; its size is the map's square)."""
        self._apply_motion()
        if not self._outside_count and self._size == POSE_DIMENSION + 2 * self._num_slots and \
                not self._free:
            return self._covariance[:self._size, :self._size].copy()
        self._flush()
        slots = np.arange(self._num_slots)
        inside = self._position[slots] >= 0
        order = np.concatenate([_POSE_ROWS, _landmark_rows(slots)])
        rows = np.concatenate([_POSE_ROWS, self._rows(slots[inside])])
        result = np.zeros((len(order),) * 2)
        mapped = np.concatenate([_POSE_ROWS, _landmark_rows(slots[inside])])
        result[np.ix_(mapped, mapped)] = self._covariance[np.ix_(rows, rows)]
        outside = slots[~inside]
        if outside.size:
            _fill_outside(result, mapped, _landmark_rows(outside), self._outside_cross[outside],
                          _pose_inverse(result))
            for members, joint in self._groups.values():
                rows = _landmark_rows(members)
                result[rows[:, None], rows] = joint
        return result

    def pose_covariance(self):
        """numpy.ndarray, shape (3, 3): error covariance of the pose [m^2, m rad, rad^2]."""
        self._apply_motion()
        return self._covariance[:POSE_DIMENSION, :POSE_DIMENSION].copy()

    def landmark_covariances(self, slots):
        """numpy.ndarray, shape (K, 2, 2): error covariances [m^2] of landmark ``slots``."""
        self._apply_motion()
        slots = np.asarray(slots, dtype=np.intp)
        if not self._outside_count:
            index = self._rows(slots).reshape(-1, 2)
            return self._covariance[index[:, :, None], index[:, None, :]]
        result = self._outside_cov[slots]
        inside = self._position[slots] >= 0
        index = self._rows(slots[inside]).reshape(-1, 2)
        result[inside] = self._covariance[index[:, :, None], index[:, None, :]]
        return result

    def observation_blocks(self, slots):
        """``P_xx`` (3, 3), ``P_xj`` (K, 3, 2) and ``P_jj`` (K, 2, 2) of landmark ``slots``."""
        self._apply_motion()
        self._bring_inside(slots)
        index = self._rows(slots).reshape(-1, 2)
        covariance = self._covariance
        cross = covariance[:POSE_DIMENSION][:, index].transpose(1, 0, 2)
        return (covariance[:POSE_DIMENSION, :POSE_DIMENSION].copy(), cross,
                covariance[index[:, :, None], index[:, None, :]])

    # -- what the filter does ------------------------------------------------------

    def predict(self, control, motion_noise, process_noise=None):
        """One control ``(d [m], dth [rad])`` at the reference pose (composed until the update),
        with noise ``R(u)`` given as its ``(r00, r01, r11)`` entries.

        ``e_x <- F e_x + V v`` with ``F = d(eqs. 1-3)/d pose = I + (-d s, d c, 0) e_th^T``
        and ``V = d(eqs. 1-3)/d v = [[c, 0], [s, 0], [0, 1]]`` at the reference heading. The
        particles' pose spread moves alike with ``motion_noise`` (the noise the particles were
        drawn with: what the filter's gain sees at the update); the error takes
        ``process_noise`` when given (a larger noise learned than the particles use).
        """
        distance, rotation = float(control[0]), float(control[1])
        x, y, heading = self._reference
        c, s = math.cos(heading), math.sin(heading)
        a, b = -distance * s, distance * c
        noise = _motion_noise_in_pose(c, s, motion_noise)
        self._spread = _moved(self._spread, a, b, noise)
        if process_noise is not None:
            noise = _motion_noise_in_pose(c, s, process_noise)
        self._process_noise = _moved(self._process_noise, a, b, noise)
        ta, tb = self._transition
        self._transition = [ta + a, tb + b]  # F_2 F_1 adds the (a, b) columns
        self._motion_pending = True
        self._reference = [x + distance * c, y + distance * s, heading + rotation]

    def prior(self):
        """The filter's mean pose (3,) and its particles' pose spread (3, 3) as predicted."""
        xx, xy, xt, yy, yt, tt = self._spread
        return (np.array(self._reference),
                np.array([[xx, xy, xt], [xy, yy, yt], [xt, yt, tt]]))

    def set_reference(self, pose, spread):
        """Take the filter's mean pose and its particles' pose covariance (3, 3) after an
        update as the next linearisation point and prior spread."""
        self._reference = [float(v) for v in pose]
        self._spread = (spread[0, 0], spread[0, 1], spread[0, 2], spread[1, 1], spread[1, 2],
                        spread[2, 2])

    def shift_reference(self, delta):
        """Move the linearisation point with a correction ``delta`` (3,) of the estimate."""
        self._reference = [v + float(d) for v, d in zip(self._reference, delta)]

    def observe(self, pose, pose_spread, slots, landmark_means, landmark_spreads, world_noise):
        """The particle set's update with observations of mapped landmarks, one at a time.

        For each observation the particle set corrects its pose, then the landmark's EKF
        takes the remaining innovation (module docstring); the particles' pose spread
        shrinks by the pose correction before the next observation. The small algebra of
        one observation is written out in Python floats: numpy's per-call cost dominates at
        this size.

        Parameters
        ----------
        pose : numpy.ndarray, shape (3,)
            The filter's mean pose before the update.
        pose_spread : numpy.ndarray, shape (3, 3)
            ``C_x``: covariance of the particle poses before the update.
        slots : numpy.ndarray of intp, shape (K,)
            Landmark slots observed (a slot may repeat).
        landmark_means : numpy.ndarray, shape (K, 2)
            Their moment-matched means [m] before the update.
        landmark_spreads : numpy.ndarray, shape (K, 2, 2)
            ``C_m``: their moment-matched covariances over the particles before the update.
        world_noise : numpy.ndarray, shape (K, 2, 2)
            ``Q_w = Rot Q Rot^T`` of each observation [m^2].
        """
        self._apply_motion()
        self._bring_inside(slots)
        positions = self._position[slots].tolist()
        x, y = float(pose[0]), float(pose[1])
        (c00, c01, c02), (_, c11, c12), (_, _, c22) = pose_spread.tolist()
        spread = [c00, c01, c02, c11, c12, c22]
        updated = {}  # slot -> C_m after an earlier observation of this update
        for slot, position, mean, landmark_spread, noise in zip(
                slots.tolist(), positions, landmark_means.tolist(),
                landmark_spreads.reshape(-1, 4).tolist(), world_noise.reshape(-1, 4).tolist()):
            cm = updated.get(slot, (landmark_spread[0], landmark_spread[1], landmark_spread[3]))
            step = _observation_transform(mean[1] - y, x - mean[0], spread, cm,
                                          (noise[0], noise[1], noise[3]))
            if step is None:  # a degenerate gain (non-finite spreads): the model skips it
                self.skipped_observations += 1
                continue
            transform, added, spread, updated[slot] = step
            rows = np.array([0, 1, 2, POSE_DIMENSION + 2 * position,
                             POSE_DIMENSION + 2 * position + 1])
            self._transform(rows, np.array(transform), np.array(added))

    def add_landmarks(self, pose, world_xy, world_noise):
        """Append new landmarks ``m = p + Rot(th) z`` observed from the mean ``pose``.

        Parameters
        ----------
        pose : numpy.ndarray, shape (3,)
            The filter's mean pose.
        world_xy : numpy.ndarray, shape (K, 2)
            ``Rot(th) z = m - p`` [m]: where the landmarks are seen from the pose.
        world_noise : numpy.ndarray, shape (K, 2, 2)
            ``Q_w`` [m^2].
        """
        self._apply_motion()
        count = len(world_xy)
        jacobian = np.zeros((2 * count, POSE_DIMENSION))  # J = d(p + Rot(th) z)/d pose
        jacobian[0::2, 0] = jacobian[1::2, 1] = 1.0
        jacobian[0::2, 2] = -world_xy[:, 1]
        jacobian[1::2, 2] = world_xy[:, 0]
        rows = self._rows_for_new(count)
        size, covariance = self._size, self._covariance
        cross = jacobian @ covariance[:POSE_DIMENSION, :size]
        covariance[rows, :size] = cross
        covariance[:size, rows] = cross.T
        covariance[rows[:, None], rows] = symmetrised(
            cross[:, :POSE_DIMENSION] @ jacobian.T + _block_diagonal(world_noise, count))

    def add_landmark_estimate(self, covariance):
        """Append a landmark known only from an external estimate: independent, ``covariance``."""
        self._apply_motion()
        rows = self._rows_for_new(1)
        self._covariance[rows, :self._size] = 0.0
        self._covariance[:self._size, rows] = 0.0
        self._covariance[rows[:, None], rows] = covariance

    def replace_landmark(self, slot, covariance):
        """A landmark's estimate replaced by an external one: its error taken as independent."""
        self._apply_motion()
        self._bring_inside([slot])
        rows = self._rows([slot])
        self._covariance[rows, :self._size] = 0.0
        self._covariance[:self._size, rows] = 0.0
        self._covariance[np.ix_(rows, rows)] = covariance

    def correction(self, slots, means, external_means, external_covariances,
                   landmark_gate=math.inf, correlated=False):
        """Correction of the whole estimate by external estimates of some landmarks.

        The external estimates taken as measurements of their landmarks with their own
        covariances ``R`` (block diagonal): the EKF update of the estimate,
        ``delta = P[:, F] (P_FF + R)^-1 (m_ext - m_F)`` over the landmarks ``F``, moves the
        pose and every landmark along their correlations with them. ``P`` is not reduced
        (module docstring).

        Before that, each estimate is tested against the others through the robot's own
        correlations: with ``S = P_FF + R`` and ``Lambda = S^-1``, the innovation of
        landmark ``l`` given the others' is ``r_l = Lambda_ll^-1 (Lambda nu)_l`` with
        covariance ``Lambda_ll^-1`` (the conditional of a Gaussian), so
        ``(Lambda nu)_l^T Lambda_ll^-1 (Lambda nu)_l`` is chi-square with 2 dof for an
        estimate that agrees with the rest. The one furthest beyond ``landmark_gate`` is
        left out and the test repeated on the rest (a single estimate is tested by its own
        innovation): a fused landmark that would pull the robot away from what its other
        fused landmarks say is refused, not averaged in.

        Parameters
        ----------
        slots : numpy.ndarray of intp, shape (L,)
            Distinct landmark slots.
        means : numpy.ndarray, shape (L, 2)
            The filter's estimates of them [m].
        external_means : numpy.ndarray, shape (L, 2)
            [m].
        external_covariances : numpy.ndarray, shape (L, 2, 2)
            [m^2], symmetric positive definite.
        landmark_gate : float
            Chi-square (2 dof) bound of the test above; inf tests nothing.
        correlated : bool
            Take the external estimates' errors as correlated with each other as the
            robot's own estimates of them are (:meth:`measurement_covariance`), instead of
            independent.

        Returns
        -------
        Correction
            ``delta`` (pose (x, y, th), then each landmark slot (x, y)), or None when the
            estimates kept contradict the robot's own as a whole (their normalised
            innovation squared ``nu^T (P_FF + R)^-1 nu`` beyond the
            ``1 - CORRECTION_GATE_TAIL`` chi-square quantile of its ``2 L`` degrees of
            freedom) or the system is numerically singular; and which estimates were left
            out, with their test statistics.
        """
        self._apply_motion()
        self._bring_inside(slots)
        count = len(slots)
        rows = self._rows(slots)
        column = self._covariance[:self._size, rows]  # P[:, F]
        system = column[rows] + self.measurement_covariance(
            slots, external_covariances, correlated)  # P_FF + R
        innovation = (external_means - means).ravel()
        if not np.isfinite(system).all() or np.linalg.cond(system) > MAX_CONDITION_NUMBER:
            return Correction(None, np.ones(count, dtype=bool), {})
        kept = np.ones(count, dtype=bool)
        refused = {}  # index -> statistic
        while math.isfinite(landmark_gate) and kept.any():
            index = np.flatnonzero(kept)
            local = np.stack([2 * index, 2 * index + 1], axis=-1).ravel()
            precision = np.linalg.inv(system[np.ix_(local, local)])
            weighted = (precision @ innovation[local]).reshape(-1, 2)  # (Lambda nu)_l
            blocks = precision.reshape(len(index), 2, len(index), 2)[
                np.arange(len(index)), :, np.arange(len(index)), :]  # Lambda_ll, (K, 2, 2)
            statistics = np.einsum('ki,ki->k', weighted, np.linalg.solve(
                blocks, weighted[..., None])[..., 0])
            worst = int(np.argmax(statistics))
            if not statistics[worst] > landmark_gate:
                break
            kept[index[worst]] = False
            refused[int(index[worst])] = float(statistics[worst])
        if not kept.any():
            return Correction(None, kept, refused)
        keep_rows = rows.reshape(-1, 2)[kept].ravel()
        index = np.flatnonzero(np.repeat(kept, 2))
        solved = np.linalg.solve(system[np.ix_(index, index)], innovation[index])
        if innovation[index] @ solved > _chi_square_quantile(len(index), CORRECTION_GATE_TAIL):
            return Correction(None, kept, refused)
        return Correction(self._in_slot_order(self._covariance[:self._size, keep_rows] @ solved),
                          kept, refused)

    def measurement_covariance(self, slots, covariances, correlated):
        """``R`` (2L, 2L) of external estimates of landmark ``slots`` with marginal
        ``covariances`` (L, 2, 2).

        Independent: block diagonal. Correlated: the estimates' errors correlated with each
        other as the robot's own estimates of them are, ``R = A P_FF A^T`` with
        ``A = blockdiag(L_R,l L_P,l^-1)`` (``L`` the blocks' Cholesky factors), so that its
        diagonal blocks are the given covariances. A fused map is, like the robot's own, a
        map drawn from drifting paths: its landmarks share their errors, and taken as
        independent measurements ten of them would count that shared error ten times. With
        a block of ``P_FF`` not positive definite (numerically), block diagonal.
        """
        count = len(slots)
        if not correlated:
            return _block_diagonal(covariances, count)
        rows = self._rows(slots)
        own = self._covariance[np.ix_(rows, rows)]
        index = np.arange(count)
        own_blocks = own.reshape(count, 2, count, 2)[index, :, index, :]
        try:
            scaling = np.linalg.cholesky(covariances) @ np.linalg.inv(
                np.linalg.cholesky(own_blocks))
        except np.linalg.LinAlgError:
            return _block_diagonal(covariances, count)
        transform = _block_diagonal(scaling, count)
        return symmetrised(transform @ own @ transform.T)

    def conditioned(self, fused_slots, fused_covariances, slots, correlated=False):
        """Covariances of the pose and of landmark ``slots`` given fused estimates of
        ``fused_slots`` (covariances ``R``), bounds whatever the fused estimates' correlation
        with the robot's own: per block, the least (by trace) of the robot's own bound and
        the covariance-intersection posteriors over ``CI_WEIGHTS``,
        ``P'(w) = (P - P[:, F] (P_FF + w / (1 - w) R)^-1 P[F, :]) / w``
        (the Kalman posterior of ``P / w`` and ``R / (1 - w)``). A fused map holds the
        robot's own information too, in an unknown share: taken as independent it would be
        counted twice (measured: landmark NEES 5 to 13 where 2 is honest). ``P`` itself is
        not changed (module docstring); ``correlated`` as in :meth:`correction`.

        Returns
        -------
        pose : numpy.ndarray, shape (3, 3)
        landmarks : numpy.ndarray, shape (K, 2, 2)
        """
        self._apply_motion()
        self._bring_inside(fused_slots)
        rows = self._rows(fused_slots)
        own_fused = self._covariance[np.ix_(rows, rows)]
        noise = self.measurement_covariance(fused_slots, fused_covariances, correlated)
        cross = np.concatenate([self._covariance[np.ix_(_POSE_ROWS, rows)],
                                self._cross_with(slots, rows)])
        count = len(slots)
        pose = self._covariance[:POSE_DIMENSION, :POSE_DIMENSION].copy()
        landmarks = self.landmark_covariances(slots)
        best_pose, best_landmarks = pose, landmarks.copy()
        for weight in CI_WEIGHTS:
            solved = np.linalg.solve(own_fused + weight / (1.0 - weight) * noise, cross.T)
            candidate = (pose - cross[:3] @ solved[:, :3]) / weight
            if np.trace(candidate) < np.trace(best_pose):
                best_pose = candidate
            reduction = np.einsum('kir,rkj->kij', cross[3:].reshape(count, 2, len(rows)),
                                  solved[:, 3:].reshape(len(rows), count, 2))
            candidates = (landmarks - reduction) / weight
            better = (np.trace(candidates, axis1=1, axis2=2)
                      < np.trace(best_landmarks, axis1=1, axis2=2))
            best_landmarks[better] = candidates[better]
        return symmetrised(best_pose), symmetrised(best_landmarks)

    # -- internals -----------------------------------------------------------------

    def _rows(self, slots):
        """Rows of ``P`` of landmark ``slots`` inside the window."""
        return _landmark_rows(self._position[np.asarray(slots, dtype=np.intp)])

    def _rows_for_new(self, count):
        """Rows of ``P`` for ``count`` new slots, appended to the map (their rows to be set)."""
        first = self._num_slots
        needed = first + count
        if needed > len(self._position):
            capacity = max(needed, 2 * len(self._position))
            for name in ('_position', '_last_use', '_outside_cross', '_outside_cov',
                         '_group_of'):
                old = getattr(self, name)
                grown = np.zeros((capacity,) + old.shape[1:], dtype=old.dtype)
                grown[:first] = old[:first]
                setattr(self, name, grown)
        slots = np.arange(first, needed)
        self._num_slots = needed
        self._clock += 1
        self._last_use[slots] = self._clock
        self._position[slots] = self._positions_for(slots, slots)
        return self._rows(slots)

    def _positions_for(self, slots, keep):
        """Positions in ``P`` for ``slots`` (to be filled): free ones first, then new rows at
        the end; beyond the window the least recently used slots not in ``keep`` move out."""
        count = len(slots)
        if self._window is not None:
            inside = len(self._occupant) - len(self._free)
            excess = inside + count - self._window
            if excess > 0:
                # Out in chunks, so that a long run moves landmarks out every W/8 new ones.
                self._move_outside(max(excess, self._window // 8), keep)
        reused = [self._free.pop() for _ in range(min(count, len(self._free)))]
        appended = count - len(reused)
        start = len(self._occupant)
        self._reserve(start + appended)
        self._occupant.extend([-1] * appended)
        self._size = POSE_DIMENSION + 2 * len(self._occupant)
        positions = reused + list(range(start, start + appended))
        for slot, position in zip(np.asarray(slots).tolist(), positions):
            self._occupant[position] = slot
        return np.array(positions, dtype=np.intp)

    def _move_outside(self, count, keep):
        """Move the ``count`` least recently used slots not in ``keep`` out of the window."""
        inside = np.flatnonzero(self._position[:self._num_slots] >= 0)
        inside = inside[~np.isin(inside, keep)]
        if not inside.size:
            return
        moved = inside[np.argsort(self._last_use[inside], kind='stable')[:count]]
        self._flush()  # the C_j outside are current before new ones join them
        rows = self._rows(moved)
        index = rows.reshape(-1, 2)
        covariance = self._covariance
        self._outside_cross[moved] = covariance[:POSE_DIMENSION, rows].reshape(
            POSE_DIMENSION, -1, 2).transpose(1, 0, 2)
        self._outside_cov[moved] = covariance[index[:, :, None], index[:, None, :]]
        self._groups[self._next_group] = (moved, covariance[rows[:, None], rows])
        self._group_of[moved] = self._next_group
        self._next_group += 1
        covariance[rows, :self._size] = 0.0
        covariance[:self._size, rows] = 0.0
        positions = self._position[moved]
        for position in positions.tolist():
            self._occupant[position] = -1
        self._free.extend(sorted(positions.tolist(), reverse=True))
        self._position[moved] = -1
        self._outside_count += len(moved)

    def _bring_inside(self, slots):
        """Mark ``slots`` used; those outside the window come back into ``P`` with the
        cross-covariances of the model (module docstring, "Big maps")."""
        slots = np.asarray(slots, dtype=np.intp)
        self._clock += 1
        self._last_use[slots] = self._clock
        if not self._outside_count:
            return
        returning = slots[self._position[slots] < 0]
        if not returning.size:
            return
        self._flush()
        groups = [self._groups.pop(group) for group in
                  dict.fromkeys(self._group_of[returning].tolist())]
        outside = np.concatenate([members for members, _ in groups])
        self._last_use[outside] = self._clock
        inside = np.array([slot for slot in self._occupant if slot >= 0], dtype=np.intp)
        positions = self._positions_for(outside, slots)
        self._position[outside] = positions
        self._outside_count -= len(outside)
        inside = inside[self._position[inside] >= 0]  # some may have moved out to make room
        known = np.concatenate([_POSE_ROWS, self._rows(inside)])
        covariance = self._covariance
        _fill_outside(covariance, known, _landmark_rows(positions), self._outside_cross[outside],
                      _pose_inverse(covariance))
        for members, joint in groups:
            rows = self._rows(members)
            covariance[rows[:, None], rows] = joint

    def _flush(self):
        """Apply the pending ``T`` to every outside slot's ``C_j``."""
        if self._pending is None:
            return
        count = self._num_slots
        self._outside_cross[:count] = np.einsum('ij,kjl->kil', self._pending,
                                                self._outside_cross[:count])
        self._pending = None

    def _compose(self, transform):
        """``T`` of a pose change (3, 3) composed into the pending one, when slots are outside."""
        self._pending = transform if self._pending is None else transform @ self._pending

    def _cross_with(self, slots, rows):
        """``P[slots, rows]`` (2K, len(rows)) for landmark ``slots`` inside or outside."""
        slots = np.asarray(slots, dtype=np.intp)
        if not self._outside_count:
            return self._covariance[np.ix_(self._rows(slots), rows)]
        self._flush()
        result = np.empty((2 * len(slots), len(rows)))
        inside = self._position[slots] >= 0
        result[np.repeat(inside, 2)] = self._covariance[np.ix_(self._rows(slots[inside]), rows)]
        outside = slots[~inside]
        through_pose = _pose_inverse(self._covariance) @ self._covariance[:POSE_DIMENSION, rows]
        result[np.repeat(~inside, 2)] = np.einsum(
            'kia,ir->kar', self._outside_cross[outside], through_pose).reshape(-1, len(rows))
        return result

    def _in_slot_order(self, vector):
        """A vector over the rows of ``P`` (pose, then positions) as (pose, then every slot);
        an outside slot's entry is ``C_j^T P_xx^-1`` times the pose's (its regression)."""
        if not self._outside_count and not self._free:
            return vector
        self._flush()
        slots = np.arange(self._num_slots)
        result = np.empty(POSE_DIMENSION + 2 * len(slots))
        result[:POSE_DIMENSION] = vector[:POSE_DIMENSION]
        inside = self._position[slots] >= 0
        result[_landmark_rows(slots[inside])] = vector[self._rows(slots[inside])]
        outside = slots[~inside]
        gain = _pose_inverse(self._covariance) @ vector[:POSE_DIMENSION]
        result[_landmark_rows(outside)] = np.einsum(
            'kia,i->ka', self._outside_cross[outside], gain).ravel()
        return result

    def _apply_motion(self):
        """Apply the composed motion since the last update: ``e_x <- F e_x + w``, ``w ~ N(0, Q)``."""
        if not self._motion_pending:
            return
        size, covariance = self._size, self._covariance
        a, b = self._transition
        row_x = covariance[0, :size] + a * covariance[2, :size]  # rows of F P
        row_y = covariance[1, :size] + b * covariance[2, :size]
        row_x[0] += a * row_x[2]  # the pose block of (F P) F^T
        row_x[1] += b * row_x[2]
        row_y[0] = row_x[1]
        row_y[1] += b * row_y[2]
        covariance[0, :size] = covariance[:size, 0] = row_x  # P stays exactly symmetric
        covariance[1, :size] = covariance[:size, 1] = row_y
        if self._outside_count:
            self._compose(np.array([[1.0, 0.0, a], [0.0, 1.0, b], [0.0, 0.0, 1.0]]))  # F
        qxx, qxy, qxt, qyy, qyt, qtt = self._process_noise
        covariance[:POSE_DIMENSION, :POSE_DIMENSION] += ((qxx, qxy, qxt), (qxy, qyy, qyt),
                                                         (qxt, qyt, qtt))
        self._transition = [0.0, 0.0]
        self._process_noise = (0.0,) * 6
        self._motion_pending = False

    def _transform(self, rows, transform, added_noise):
        """``e_r <- A e_r + w`` on the state rows ``rows`` (the pose's first): ``P_r. <- A P_r.``,
        ``P_rr <- A P_rr A^T + Cov(w)``; the other rows are unchanged. Written so that ``P``
        stays exactly symmetric."""
        size, covariance = self._size, self._covariance
        if self._outside_count:  # T = A_xx + A_xr P_rx P_xx^-1 for the slots outside
            self._compose(transform[:POSE_DIMENSION, :POSE_DIMENSION]
                          + transform[:POSE_DIMENSION, POSE_DIMENSION:]
                          @ covariance[rows[POSE_DIMENSION:], :POSE_DIMENSION]
                          @ _pose_inverse(covariance))
        top = transform @ covariance[rows, :size]  # (A P)_r.
        block = top[:, rows] @ transform.T + added_noise
        covariance[rows, :size] = top
        covariance[:size, rows] = top.T
        covariance[rows[:, None], rows] = symmetrised(block)

    def _reserve(self, positions):
        needed = POSE_DIMENSION + 2 * positions
        if needed <= self._covariance.shape[0]:
            return
        capacity = max(needed, POSE_DIMENSION + 2 * (2 * len(self._occupant)))
        grown = np.zeros((capacity, capacity))
        grown[:self._size, :self._size] = self._covariance[:self._size, :self._size]
        self._covariance = grown


_POSE_ROWS = np.arange(POSE_DIMENSION)


def _landmark_rows(positions):
    """State rows ``(x, y)`` of landmark positions, interleaved."""
    first = POSE_DIMENSION + 2 * np.asarray(positions, dtype=np.intp)
    return np.stack([first, first + 1], axis=-1).ravel()


def _pose_inverse(covariance):
    """``P_xx^-1`` (pseudo-inverse: ``P_xx`` is zero before the first motion)."""
    return symmetrised(np.linalg.pinv(covariance[:POSE_DIMENSION, :POSE_DIMENSION],
                                      rcond=1e-12, hermitian=True))


def _fill_outside(covariance, known, rows, cross, pose_inverse):
    """Set the rows ``rows`` of slots coming (back) into ``covariance`` from their ``C_j``
    (K, 3, 2): ``Cov(e_x, e_j) = C_j``, with the landmarks of rows ``known`` (the pose's
    first) and with each other ``C_i^T P_xx^-1 C_j`` (the caller then sets each group's own
    joint block)."""
    count = len(cross)
    pose_cross = cross.transpose(1, 0, 2).reshape(POSE_DIMENSION, 2 * count)
    covariance[:POSE_DIMENSION, rows] = pose_cross
    covariance[rows, :POSE_DIMENSION] = pose_cross.T
    landmark_rows = np.concatenate([known[POSE_DIMENSION:], rows])
    through_pose = covariance[landmark_rows, :POSE_DIMENSION] @ (pose_inverse @ pose_cross)
    covariance[landmark_rows[:, None], rows] = through_pose
    covariance[rows[:, None], landmark_rows] = through_pose.T
    covariance[rows[:, None], rows] = symmetrised(covariance[rows[:, None], rows])  # exactly


def _motion_noise_in_pose(c, s, motion_noise):
    """``V R V^T`` for ``V = [[c, 0], [s, 0], [0, 1]]`` and ``R`` as ``(r00, r01, r11)``; as
    ``(xx, xy, xth, yy, yth, thth)``."""
    r00, r01, r11 = motion_noise
    return (c * c * r00, c * s * r00, c * r01, s * s * r00, s * r01, r11)


def _moved(covariance, a, b, noise):
    """``F C F^T + W`` for ``F = I + (a, b, 0) e_th^T``; 3x3 symmetric matrices as
    ``(xx, xy, xth, yy, yth, thth)``."""
    xx, xy, xt, yy, yt, tt = covariance
    xt_moved, yt_moved = xt + a * tt, yt + b * tt
    return (xx + a * xt + a * xt_moved + noise[0], xy + a * yt + b * xt_moved + noise[1],
            xt_moved + noise[2], yy + b * yt + b * yt_moved + noise[3], yt_moved + noise[4],
            tt + noise[5])


def _observation_transform(gx, gy, spread, landmark_spread, noise):
    """``A`` (5x5) and ``Cov(B v)`` (5x5) of one observation over (pose, landmark) errors.

    ``G_x = [[-1, 0, gx], [0, -1, gy]]`` (``gx = m_y - y``, ``gy = -(m_x - x)``); the pose
    gain ``K_x = C_x G_x^T S^-1``, ``S = G_x C_x G_x^T + C_m + Q_w``; the landmark gain
    ``K_m = C_m (C_m + Q_w)^-1``. ``e_x' = (I - K_x G_x) e_x - K_x e_m - K_x v`` and
    ``e_m' = e_m - K_m (G_x e_x' + e_m + v)``: ``A = [[A_xx, -K_x], [-K_m G_x A_xx,
    I - L]]``, ``B = -[K_x; L]`` with ``A_xx = I - K_x G_x``, ``L = K_m (I - G_x K_x)``.
    Symmetric 3x3 and 2x2 matrices come as ``(xx, xy, xth, yy, yth, thth)`` and
    ``(xx, xy, yy)``. Written out in floats: numpy's per-call cost dominates at this size.

    Returns
    -------
    None
        When ``S`` or ``C_m + Q_w`` is not positive definite (or not finite).
    transform, added : list of list of float, 5x5
    spread : list of float
        ``C_x - K_x G_x C_x``: the particles' pose spread after the correction.
    landmark_spread : tuple of float
        ``(I - K_m) C_m``: the landmark's spread after its EKF update.
    """
    c00, c01, c02, c11, c12, c22 = spread
    m00, m01, m11 = landmark_spread
    q00, q01, q11 = noise
    u00, u01, u02 = gx * c02 - c00, gx * c12 - c01, gx * c22 - c02  # U = G_x C_x
    u10, u11, u12 = gy * c02 - c01, gy * c12 - c11, gy * c22 - c12
    t00, t01, t11 = m00 + q00, m01 + q01, m11 + q11  # C_m + Q_w
    s00, s01, s11 = gx * u02 - u00 + t00, gy * u02 - u01 + t01, gy * u12 - u11 + t11  # S
    det = s00 * s11 - s01 * s01
    t_det = t00 * t11 - t01 * t01
    if not (det > 0.0 and t_det > 0.0 and math.isfinite(det) and math.isfinite(t_det)):
        return None
    i00, i01, i11 = s11 / det, -s01 / det, s00 / det
    kx0, ky0, kt0 = u00 * i00 + u10 * i01, u01 * i00 + u11 * i01, u02 * i00 + u12 * i01  # K_x
    kx1, ky1, kt1 = u00 * i01 + u10 * i11, u01 * i01 + u11 * i11, u02 * i01 + u12 * i11
    hx, hy, ht = kx0 * gx + kx1 * gy, ky0 * gx + ky1 * gy, kt0 * gx + kt1 * gy
    # A_xx = I - K_x G_x, with K_x G_x = [[-k_i0, -k_i1, k_i0 gx + k_i1 gy]]
    a00, a01, a02 = 1.0 + kx0, kx1, -hx
    a10, a11, a12 = ky0, 1.0 + ky1, -hy
    a20, a21, a22 = kt0, kt1, 1.0 - ht
    r00, r01 = 1.0 + kx0 - gx * kt0, kx1 - gx * kt1  # R = I - G_x K_x
    r10, r11 = ky0 - gy * kt0, 1.0 + ky1 - gy * kt1
    j00, j01, j11 = t11 / t_det, -t01 / t_det, t00 / t_det
    n00, n01 = m00 * j00 + m01 * j01, m00 * j01 + m01 * j11
    n10, n11 = m01 * j00 + m11 * j01, m01 * j01 + m11 * j11
    l00, l01 = n00 * r00 + n01 * r10, n00 * r01 + n01 * r11  # L = K_m R
    l10, l11 = n10 * r00 + n11 * r10, n10 * r01 + n11 * r11
    g0, g1 = n00 * gx + n01 * gy, n10 * gx + n11 * gy  # K_m G_x = [[-n_r0, -n_r1, g_r]]
    # A_mx = -(K_m G_x) A_xx
    b00 = n00 * a00 + n01 * a10 - g0 * a20
    b01 = n00 * a01 + n01 * a11 - g0 * a21
    b02 = n00 * a02 + n01 * a12 - g0 * a22
    b10 = n10 * a00 + n11 * a10 - g1 * a20
    b11 = n10 * a01 + n11 * a11 - g1 * a21
    b12 = n10 * a02 + n11 * a12 - g1 * a22
    transform = [[a00, a01, a02, -kx0, -kx1], [a10, a11, a12, -ky0, -ky1],
                 [a20, a21, a22, -kt0, -kt1], [b00, b01, b02, 1.0 - l00, -l01],
                 [b10, b11, b12, -l10, 1.0 - l11]]
    rows = ((kx0, kx1), (ky0, ky1), (kt0, kt1), (l00, l01), (l10, l11))  # -B
    weighted = [(p * q00 + r * q01, p * q01 + r * q11) for p, r in rows]  # (-B) Q_w
    added = [[w0 * p + w1 * r for p, r in rows] for w0, w1 in weighted]
    new_spread = [c00 - (kx0 * u00 + kx1 * u10), c01 - (kx0 * u01 + kx1 * u11),
                  c02 - (kx0 * u02 + kx1 * u12), c11 - (ky0 * u01 + ky1 * u11),
                  c12 - (ky0 * u02 + ky1 * u12), c22 - (kt0 * u02 + kt1 * u12)]
    landmark_after = (m00 - (n00 * m00 + n01 * m01), m01 - (n00 * m01 + n01 * m11),
                      m11 - (n10 * m01 + n11 * m11))
    return transform, added, new_spread, landmark_after


def _chi_square_quantile(dof, tail):
    """Upper ``tail`` quantile of the chi-square distribution (Wilson-Hilferty: about 1 %
    off at a 5 % tail, 10 % high for 2 degrees of freedom at a 1e-6 tail; a gate only)."""
    z = math.sqrt(2.0) * _inverse_erfc(2.0 * tail)
    h = 2.0 / (9.0 * dof)
    return dof * (1.0 - h + z * math.sqrt(h)) ** 3


def _inverse_erfc(value):
    """``x`` with ``erfc(x) = value`` for ``0 < value < 1``, by Newton's method."""
    x = 1.0
    for _ in range(50):
        step = (math.erfc(x) - value) / (-2.0 / math.sqrt(math.pi) * math.exp(-x * x))
        x -= step
        if abs(step) < 1e-12:
            break
    return x


def _block_diagonal(blocks, count):
    """``(K, 2, 2)`` blocks as one ``(2K, 2K)`` block-diagonal matrix."""
    result = np.zeros((count, 2, count, 2))
    index = np.arange(count)
    result[index, :, index, :] = blocks
    return result.reshape(2 * count, 2 * count)

