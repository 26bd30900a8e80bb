"""The particles' landmark maps as a structure of arrays, one slot per landmark id.

Landmark ids map to slots ``0..M-1`` in the order they first appear. Every particle holds
every slot in use: all particles see a landmark for the first time in the same update, so a
slot is either new in an update or mapped by all of them. The arrays are allocated and
written for ``max_landmarks`` slots when the filter is made (49 bytes per particle and slot),
so that no step pays for them: neither a copy to grow (61 ms at 4,096 landmarks and 100
particles, measured when they doubled) nor the system's first zeroing of their pages (56 ms
in the first step at 10,000 slots, measured when they were left to it).
"""
import numpy as np
# Moments over more slots than this are taken this many at a time: their temporaries are
# about 100 bytes per particle and slot (a whole 10,000-landmark map at once, 100 MB).
MOMENTS_BLOCK = 1024


class LandmarkSlots:
    """Every particle's landmark EKFs and the map's id of each slot.

    Parameters
    ----------
    num_particles : int
        ``N``.
    capacity : int
        The most slots the map may hold (``max_landmarks``).

    Attributes
    ----------
    means : numpy.ndarray, shape (N, C, 2)
        Landmark means [m], world frame, of ``C = max_landmarks`` slots (those beyond ``M``
        unused). Changed in place by updates and resampling.
    covs : numpy.ndarray, shape (N, C, 2, 2)
        Landmark covariances [m^2].
    slot_ids : numpy.ndarray of int64, shape (C,)
        Landmark id of each slot.
    observation_counts : numpy.ndarray of int64, shape (C,)
        Times the robot observed each slot's landmark.
    slot_of : dict of int to int
        Slot of each landmark id in the map.
    """

    def __init__(self, num_particles, capacity):
        self.means = np.full((num_particles, capacity, 2), 0.0)  # np.full writes every page
        self.covs = np.full((num_particles, capacity, 2, 2), 0.0)
        self.slot_ids = np.zeros(capacity, dtype=np.int64)
        self.observation_counts = np.zeros(capacity, dtype=np.int64)
        self.slot_of = {}
        self._diverse = np.zeros(capacity, dtype=bool)  # particles' EKFs of a slot may differ

    def __len__(self):
        """``M``, the slots in use."""
        return len(self.slot_of)

    @property
    def capacity(self):
        """int: slots the arrays have room for."""
        return self.slot_ids.shape[0]

    def slot_for(self, landmark_id):
        """Slot of a landmark id, adding it to the map if new (the caller keeps the map
        within ``max_landmarks``)."""
        slot = self.slot_of.get(landmark_id)
        if slot is None:
            slot = len(self.slot_of)
            self.slot_of[landmark_id] = slot
            self.slot_ids[slot] = landmark_id
        return slot

    def slots_of(self, ids):
        """Slots of ``ids`` (KeyError for an id not in the map); None: all, sorted by id."""
        if ids is None:
            return np.argsort(self.slot_ids[:len(self)], kind='stable')
        return np.array([self.slot_of[int(i)] for i in ids], dtype=np.intp)

    def moments(self, slots, weights):
        """Weighted means (K, 2) and covariances (K, 2, 2) over the particles of ``slots``.

        ``mean = sum w mu_k``, ``cov = sum w (Sigma_k + d d^T)``, ``d = mu_k - mean``.
        """
        count = len(slots)
        if count > MOMENTS_BLOCK:
            parts = [self.moments(slots[start:start + MOMENTS_BLOCK], weights)
                     for start in range(0, count, MOMENTS_BLOCK)]
            return (np.concatenate([means for means, _ in parts]),
                    np.concatenate([covariances for _, covariances in parts]))
        n = weights.size
        means_k = np.take(self.means, slots, axis=1)  # (N, K, 2)
        means = weights @ means_k.reshape(n, 2 * count)
        offsets = means_k - means.reshape(count, 2)
        spread = offsets[..., :, None] * offsets[..., None, :]  # d d^T, (N, K, 2, 2)
        spread += np.take(self.covs, slots, axis=1)
        covariances = (weights @ spread.reshape(n, 4 * count)).reshape(count, 2, 2)
        return means.reshape(count, 2), covariances

    def resample(self, indices):
        """Keep the particles ``indices`` (N,), in place. Only the slots whose particles
        differ are copied: after a few resamplings all particles hold one copy of an old
        landmark (they descend from one ancestor), and copying it would cost O(N M) per
        resampling (33 ms at 9,000 landmarks and 100 particles)."""
        diverse = np.flatnonzero(self._diverse[:len(self)])
        if not diverse.size:
            return
        means, covs = self.means, self.covs
        means[:, diverse] = means[indices[:, None], diverse]
        covs[:, diverse] = covs[indices[:, None], diverse]
        same = ((means[:, diverse] == means[:1, diverse]).all(axis=(0, 2))
                & (covs[:, diverse] == covs[:1, diverse]).all(axis=(0, 2, 3)))
        self._diverse[diverse[same]] = False

    def mark_diverse(self, slots):
        """The particles' EKFs of ``slots`` were written and may differ from each other."""
        self._diverse[slots] = True
