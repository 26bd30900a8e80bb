"""Mutual consistency: robots whose estimates of a landmark disagree are not fused.

Why
---
Fusion weighs each robot by the covariance it reports. A robot whose map is wrong and
overconfident (a drift beyond its bound, a bug, a misread label, a planted fault) is
weighed most, and passes its error to every robot that applies the fused map. What the
broker can check is whether the robots' estimates of the same landmark agree with each
other as their covariances say they should.

The test
--------
For a landmark reported by robots ``R``, robot ``i``'s estimate is compared with the
covariance intersection of the others' (consistent whatever their correlation):
``d = m_i - m_-i``, ``T_i = d^T (P_i + P_-i)^-1 d``. Ignoring the correlation of ``i`` with the
others only makes ``P_i + P_-i`` larger than the difference's covariance (the robots'
errors share what fusion gave them), so for estimates that agree ``T_i`` is at most
chi-square with 2 degrees of freedom: a robot beyond the ``gate`` quantile is held back,
the one furthest beyond first, and the test repeated on the rest. Two robots that
disagree are both held back: nothing says which is right, and neither is worse off than
alone.

Robots
------
A robot held back on at least ``QUARANTINE_MIN_LANDMARKS`` landmarks and on at least
``QUARANTINE_FRACTION`` of the landmarks it shares, and on more of them (as a fraction)
than any robot it disagrees with, is quarantined: none of its estimates is fused until
every landmark it shares agrees with the fused estimate of the others again. A robot whose
whole map is off (a frame offset, a scaled covariance) disagrees with every robot it
meets; its partners disagree only with it.

Evidence over time
------------------
One test at a time cannot tell a small persistent error from noise: a robot whose whole
map is 0.5 m off lies inside the robots' bounds at first contact (``T`` about 6 against
their 0.1), and once fused it has pulled the others towards it. :class:`DisagreementCusum`
adds the evidence up, per robot, as Page's CUSUM ``S <- max(0, S + T - k)`` over every new
report of a landmark another trusted robot holds, tested against those (a weighted
covariance intersection, consistent for any weights); ``k = CUSUM_REFERENCE = 4``, beyond
the chi-square mean of 2 that a consistent robot's ``T`` averages at most. A robot whose
``S`` passes the limit is distrusted: none of its estimates is fused, and its reports are
still tested, against the trusted robots (all others if none is: two robots that disagree
are both distrusted until they agree), until ``S`` is back at 0,
with the reference ``RELEASE_REFERENCE = 2`` meanwhile: to be trusted again a robot must
agree as a consistent one does on average, not merely less than it did (a map 0.5 m off
whose covariance has grown scores about 2-3, under 4). ``S`` stops at twice the limit, so
that a robot that agrees again is trusted again within a bounded number of tests, however
long it disagreed.
For an exactly consistent robot (``T`` chi-square, 2 dof) ``S`` passes a limit ``h`` about
once in ``exp(0.398 h)`` tests (Wald's bound: ``0.398`` solves
``exp(-k theta) = 1 - 2 theta``): once in 150,000 for ``h = 30``; the robots' conservative
covariances (their ``T`` averages 0.02-0.3) put it further still.
"""
import dataclasses
import math

import numpy as np

from .fusion import fuse_covariance_intersection, information_form, moment_form

QUARANTINE_MIN_LANDMARKS = 2
QUARANTINE_FRACTION = 0.5
CUSUM_REFERENCE = 4.0  # k of DisagreementCusum (module docstring)
RELEASE_REFERENCE = 2.0  # k while distrusted: the chi-square mean (module docstring)


def chi_square_2_quantile(probability):
    """The ``probability`` quantile of the chi-square distribution with 2 dof (exact)."""
    return -2.0 * math.log(1.0 - probability)


def disagreement(mean, covariance, others_means, others_covariances,
                 intersection=fuse_covariance_intersection):
    """``T = d^T (P + P_others)^-1 d`` of one estimate against the covariance intersection of
    others (n, 2) and (n, 2, 2): ``intersection(means, covariances)`` gives (mean, covariance)
    (default the determinant-minimising one; :func:`trace_weighted_intersection`)."""
    if len(others_means) == 1:
        other_mean, other_covariance = others_means[0], others_covariances[0]
    else:
        other_mean, other_covariance = intersection(others_means, others_covariances)
    difference = mean - other_mean
    return float(difference @ np.linalg.solve(covariance + other_covariance, difference))


def trace_weighted_intersection(means, covariances):
    """Covariance intersection with weights proportional to ``1 / trace(P)``: consistent for
    any weights, without the optimisation's cost. (mean (2,), covariance (2, 2))"""
    information, information_vector = information_form(means, covariances)
    weights = 1.0 / np.trace(covariances, axis1=1, axis2=2)
    weights /= weights.sum()
    return moment_form(np.einsum('n,nij->ij', weights, information), weights @ information_vector)


@dataclasses.dataclass(frozen=True)
class Agreement:
    """Outcome of :func:`agreeing_reports` for one landmark.

    Attributes
    ----------
    kept : tuple of str
        Robots whose estimates agree (may be fewer than two: nothing is fused).
    held_back : dict of str to float
        Robots held back, with their statistic when held back.
    """

    kept: tuple
    held_back: dict


def agreeing_reports(robot_ids, means, covariances, gate):
    """The robots of one landmark whose estimates agree (module docstring).

    Parameters
    ----------
    robot_ids : sequence of str, length n >= 2
    means : numpy.ndarray, shape (n, 2)
    covariances : numpy.ndarray, shape (n, 2, 2)
    gate : float
        Chi-square (2 dof) bound.

    Returns
    -------
    Agreement
    """
    kept = list(range(len(robot_ids)))
    held = {}
    while len(kept) >= 2:
        statistics = [disagreement(means[i], covariances[i],
                                   means[[j for j in kept if j != i]],
                                   covariances[[j for j in kept if j != i]]) for i in kept]
        worst = int(np.argmax(statistics))
        if statistics[worst] <= gate:
            break
        if len(kept) == 2:  # two that disagree: neither is taken
            for index, statistic in zip(kept, statistics):
                held[robot_ids[index]] = statistic
            kept = []
            break
        held[robot_ids[kept[worst]]] = statistics[worst]
        del kept[worst]
    return Agreement(tuple(robot_ids[i] for i in kept), held)


def quarantine_candidates(shared, held):
    """Robots to quarantine (module docstring).

    Parameters
    ----------
    shared : dict of str to set of int
        Per robot, the landmarks it shares with another live robot.
    held : dict of str to dict of int to tuple of str
        Per robot, the landmarks it is held back on, each with the robots it was tested
        against there.

    Returns
    -------
    set of str
    """
    fraction = {robot: len(held.get(robot, ())) / len(landmarks)
                for robot, landmarks in shared.items() if landmarks}
    chosen = set()
    for robot, landmarks in held.items():
        if (len(landmarks) < QUARANTINE_MIN_LANDMARKS
                or fraction.get(robot, 0.0) < QUARANTINE_FRACTION):
            continue
        partners = {other for others in landmarks.values() for other in others} - {robot}
        if all(fraction[robot] > fraction.get(other, 0.0) for other in partners):
            chosen.add(robot)
    return chosen


class DisagreementCusum:
    """Per robot, the evidence over time that its estimates disagree with the others'
    (module docstring, "Evidence over time").

    Parameters
    ----------
    limit : float
        ``h``: a robot whose sum passes it is distrusted.
    """

    def __init__(self, limit):
        self.limit = limit
        self._sums = {}  # robot -> S
        self._tested = {}  # (robot, landmark) -> version of the report last tested
        self._distrusted = set()

    @property
    def sums(self):
        """dict of str to float: each tested robot's ``S``."""
        return dict(self._sums)

    @property
    def distrusted(self):
        """frozenset of str: robots none of whose estimates is to be fused."""
        return frozenset(self._distrusted)

    def update(self, reports, live):
        """Test every report not tested yet; return the robots newly distrusted.

        Parameters
        ----------
        reports : dict of int to dict of str to LandmarkReport
            Per landmark, each robot's latest report (in one frame).
        live : frozenset of str
            Robots whose reports count.

        Returns
        -------
        set of str
        """
        trusted = live - self._distrusted
        for landmark_id in sorted(reports):
            held = {robot: report for robot, report in reports[landmark_id].items()
                    if robot in live}
            if len(held) < 2:
                continue
            for robot in sorted(held):
                report = held[robot]
                if self._tested.get((robot, landmark_id)) == report.version:
                    continue
                others = [o for o in sorted(held) if o != robot and o in trusted]
                if not others:
                    if robot in trusted:  # a trusted robot is not judged by distrusted ones
                        continue
                    others = [o for o in sorted(held) if o != robot]
                self._tested[(robot, landmark_id)] = report.version
                statistic = disagreement(
                    report.mean, report.covariance, np.array([held[o].mean for o in others]),
                    np.array([held[o].covariance for o in others]), trace_weighted_intersection)
                reference = (RELEASE_REFERENCE if robot in self._distrusted
                             else CUSUM_REFERENCE)
                self._sums[robot] = min(2.0 * self.limit, max(
                    0.0, self._sums.get(robot, 0.0) + statistic - reference))
        newly = set()
        for robot, total in self._sums.items():
            if total > self.limit and robot not in self._distrusted:
                newly.add(robot)
            elif total == 0.0:
                self._distrusted.discard(robot)
        self._distrusted |= newly
        return newly

    def forget(self, robot):
        """Drop a robot's evidence (a restart: its next reports are a new robot's)."""
        self._sums.pop(robot, None)
        self._distrusted.discard(robot)
        self._tested = {key: version for key, version in self._tested.items()
                        if key[0] != robot}
