"""Resamplers: functions from normalised weights to the indices of the surviving particles.

Both search the cumulative weights ``c_i = w_0 + ... + w_i`` (last entry forced to 1) for
positions ``u`` in ``[0, 1)``: particle ``i`` is chosen for ``c_{i-1} <= u < c_i``.
"""
import numpy as np


def effective_sample_size(weights):
    """Effective sample size ``1 / sum(w^2)`` of normalised weights.

    Parameters
    ----------
    weights : numpy.ndarray, shape (N,)
        Normalised weights (sum 1).

    Returns
    -------
    float
        In ``[1, N]``.
    """
    return float(1.0 / np.dot(weights, weights))


def _cumulative(weights):
    cumulative = np.cumsum(weights)
    cumulative[-1] = 1.0  # guard against rounding: every u < 1 finds a particle
    return cumulative


def multinomial_resample(weights, rng):
    """Draw ``N`` indices independently with probabilities ``weights``.

    Parameters
    ----------
    weights : numpy.ndarray, shape (N,)
        Normalised weights.
    rng : numpy.random.Generator
        Consumes ``rng.random(N)``.

    Returns
    -------
    numpy.ndarray of int, shape (N,)
        Indices of the drawn particles, in the order of the draws.
    """
    positions = rng.random(weights.shape[0])
    return np.searchsorted(_cumulative(weights), positions, side='right')


def systematic_resample(weights, rng):
    """Low-variance (systematic) resampling: ``N`` evenly spaced positions, one random offset.

    Parameters
    ----------
    weights : numpy.ndarray, shape (N,)
        Normalised weights.
    rng : numpy.random.Generator
        Consumes one ``rng.random()``.

    Returns
    -------
    numpy.ndarray of int, shape (N,)
        Indices of the drawn particles, ascending.
    """
    n = weights.shape[0]
    positions = (rng.random() + np.arange(n)) / n  # u_i = (u + i) / N
    return np.searchsorted(_cumulative(weights), positions, side='right')


RESAMPLER_FUNCTIONS = {'systematic': systematic_resample, 'multinomial': multinomial_resample}
