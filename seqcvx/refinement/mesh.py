"""The next grid of a mesh refinement: intervals cut where the error estimate is large, neighbours merged where
merging would change the trajectory by far less than the tolerance asks.

Where the control is smooth an interval's estimate grows as the cube of its length, ``e_k = c_k L_k³``, and the
mesh's estimate is their sum.  The fewest intervals whose sum meets ``SAFETY * tol`` have lengths
``ℓ ∝ c^(-1/3)`` (the error equidistributed under that model): interval k is cut into
``p_k = e_k^(1/3) / λ`` equal parts, ``λ = sqrt(SAFETY * tol / Σ_j e_j^(1/3))``, at most :data:`MAX_PARTS`
in one refinement (an interval whose estimate is not finite gets them all), rounded to whole parts with the
remainders carried from one interval to the next (so 2.3 parts wanted everywhere give 2, 2, 3, 2, ... and not 3
each).  Where the model does not hold (a switch inside an interval, whose estimate falls only as its length) the
next mesh's estimate says so and the interval is cut again.  Two neighbours that are not cut are merged into one
when the state at the end of the pair, simulated over the pair under their length-weighted mean control, moves by
less than :data:`MERGE_FRACTION` of the tolerance's share per interval (its movement weighed by the costates when
the errors measure the cost): so a control constant on an arc (at a bound, or a bang arc) loses its nodes there,
and a switch on a node, where the two controls differ, keeps its node.  Once the tolerance is met the same grid
with nothing to cut coarsens the mesh (:func:`seqcvx.refine`).
"""

from __future__ import annotations

import math

import numpy as np

from ..transcription.discretize import varying_flow
from ..transcription.flow_model import FlowModel

__all__ = ["next_grid", "MAX_PARTS", "MERGE_FRACTION", "SAFETY"]

#: The most parts one interval is cut into in one refinement.
MAX_PARTS = 16
#: The fraction of the tolerance the next mesh is sized for (below 1: a mesh that just misses costs a solve).
SAFETY = 0.7
#: Two neighbours are merged when that moves the pair's end state by less than this fraction of their share.
MERGE_FRACTION = 0.1


def next_grid(model: FlowModel, x: np.ndarray, w: np.ndarray, errors: np.ndarray, tolerance: float,
              *, merge: bool = True, weights: np.ndarray | None = None) -> np.ndarray:
    """The node fractions of the next mesh.

    Parameters
    ----------
    model : FlowModel
        The problem on the current grid (its lengths, scales and flow).
    x : ndarray, shape (N + 1, n_x)
        The current solution's node states.
    w : ndarray, shape (N, n_w)
        Its extended controls.
    errors : ndarray, shape (N,)
        Each interval's error estimate (relative cost, or scaled state units).
    tolerance : float
        The tolerance on the sum of the estimates.
    merge : bool
        Also merge neighbours (see the module docstring).
    weights : ndarray, shape (N, n_x), optional
        What a change of the state at node k + 1 costs per unit, row k (the costates over the cost's scale, for
        errors that measure the cost): a pair's movement is then ``Σ_j |weights_j δx_j|`` in the errors' units;
        by default the largest ``|δx_j| / x_scale_j`` (errors in scaled state units).

    Returns
    -------
    ndarray, shape (M + 1,)
        Node fractions from 0 to 1.
    """
    grid = model.problem.grid
    N = grid.size - 1
    share = tolerance / N
    finite = np.isfinite(errors)
    scale = math.sqrt(SAFETY * tolerance / max(float(np.sum(np.cbrt(errors[finite]))), np.finfo(float).tiny))
    wanted = np.full(N, float(MAX_PARTS))  # the parts each interval should have, not rounded
    wanted[finite] = np.clip(np.cbrt(errors[finite]) / scale, 1.0, MAX_PARTS)
    if np.sum(errors) <= tolerance:
        wanted[:] = 1.0
    # Rounded with the remainders carried along (error diffusion): on average the parts wanted, not their ceiling.
    rounded = np.round(np.cumsum(wanted))
    parts = np.maximum(np.diff(np.concatenate([[0.0], rounded])), 1.0).astype(int)
    cut = parts > 1
    keep = np.ones(N + 1, dtype=bool)  # which of the current nodes stay
    if merge and N >= 4:
        keep[1:-1] = ~_mergeable(model, x, w, cut, share, weights)
    nodes = [grid[0]]
    for k in range(N):
        if parts[k] > 1:
            nodes.extend(grid[k] + (grid[k + 1] - grid[k]) * np.arange(1, parts[k]) / parts[k])
        if keep[k + 1]:
            nodes.append(grid[k + 1])
    fractions = np.array(nodes)
    fractions[-1] = 1.0
    return fractions


def _mergeable(model: FlowModel, x: np.ndarray, w: np.ndarray, cut: np.ndarray, share: float,
               weights: np.ndarray | None) -> np.ndarray:
    """Which inner nodes (N - 1,) can go: the middle node of a pair (2j, 2j + 1) of uncut intervals whose merging
    moves the pair's end state by less than ``MERGE_FRACTION * share`` (in the errors' units: ``weights``)."""
    N = cut.size
    first = np.arange(0, N - 1, 2)
    first = first[~cut[first] & ~cut[first + 1]]
    drop = np.zeros(N - 1, dtype=bool)
    if not first.size:
        return drop
    lengths = model.lengths[first] + model.lengths[first + 1]
    mean = (model.lengths[first, None] * w[first] + model.lengths[first + 1, None] * w[first + 1]) / lengths[:, None]
    with np.errstate(all="ignore"):
        end = varying_flow(model, x[first], lambda fraction: mean, lengths)
        change = end - x[first + 2]
        moved = np.max(np.abs(change) / model.x_scale, axis=1) if weights is None else \
            np.sum(np.abs(weights[first + 1, : change.shape[1]] * change[:, : weights.shape[1]]), axis=1)
        moved = np.where(np.isfinite(moved), moved, np.inf)
    drop[first[moved < MERGE_FRACTION * share]] = True  # node first + 1 is inner node index first
    return drop
