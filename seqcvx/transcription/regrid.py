"""A trajectory carried from one grid to another, in normalised time ``s = t / T``.

Node values are interpolated linearly; zero-order-hold controls are averaged over each new interval (the integral
of the piecewise-constant control, piecewise linear in ``s``, differenced), so the same grid gives the same controls
and any grid the same impulse over the horizon.  What a sweep's warm start and a mesh refinement's next guess need.
"""

from __future__ import annotations

import numpy as np

__all__ = ["resampled_states", "resampled_controls"]


def resampled_states(x: np.ndarray, old: np.ndarray, new: np.ndarray) -> np.ndarray:
    """Node values interpolated linearly at other node fractions.

    Parameters
    ----------
    x : ndarray, shape (M + 1, k)
        Values at the nodes ``old``.
    old : ndarray, shape (M + 1,)
        Their node fractions, from 0 to 1.
    new : ndarray, shape (N + 1,)
        The node fractions wanted.

    Returns
    -------
    ndarray, shape (N + 1, k)
    """
    return np.stack([np.interp(new, old, column) for column in x.T], axis=1).reshape(new.size, x.shape[1])


def resampled_controls(u: np.ndarray, old: np.ndarray, new: np.ndarray) -> np.ndarray:
    """Zero-order-hold controls averaged over each interval of another grid.

    Parameters
    ----------
    u : ndarray, shape (M, n_u)
        Controls held on the intervals of ``old``.
    old : ndarray, shape (M + 1,)
        Their node fractions, from 0 to 1.
    new : ndarray, shape (N + 1,)
        The node fractions of the new intervals.

    Returns
    -------
    ndarray, shape (N, n_u)
    """
    integral = np.vstack([np.zeros((1, u.shape[1])), np.cumsum(u * np.diff(old)[:, None], axis=0)])
    return np.diff(resampled_states(integral, old, new), axis=0) / np.diff(new)[:, None]
