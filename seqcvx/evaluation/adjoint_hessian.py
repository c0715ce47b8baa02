"""The Hessian of a weighted Runge-Kutta flow by its stages: forward tangents, reverse adjoints, the dynamics'
second derivatives at each stage.

The flow ``Φ(x, w)`` of ``substeps`` classical Runge-Kutta steps is linear in everything but its stage
evaluations ``k_e = f(y_e, w)``.  The Hessian of ``λᵀ Φ`` with respect to ``z = (x, w)`` is therefore the sum over
the stage evaluations of the dynamics' second derivatives, weighted by each stage's adjoint and contracted with
its input's tangent::

    ∇²(λᵀ Φ) = Σ_e Ỹ_eᵀ ∇²(k̄_eᵀ f)(y_e, w) Ỹ_e,     Ỹ_e = d(y_e, w) / dz,

``k̄_e = ∂(λᵀ Φ) / ∂k_e`` by the reverse sweep (the stages' Jacobians transposed), ``Ỹ_e`` by the forward sweep.
The same values as differentiating the whole flow's expression twice, to rounding, but the expressions
differentiated are one evaluation of the dynamics: where the whole flow's Hessian is too large to compile (a
40-state chain's: 1.3 million instructions, 0.42 s a call on CasADi's virtual machine at N = 60), this is
evaluated from small compiled functions and batched numpy.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .numpy_flow import NumpyEngine

__all__ = ["flow_hessians"]

#: The classical Runge-Kutta scheme: each stage's offset along the previous stage's slope, and its weight.
_OFFSETS = (0.0, 0.5, 0.5, 1.0)
_WEIGHTS = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)

WeightedHessian = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def flow_hessians(model: Any, weighted_hessian: WeightedHessian, x: np.ndarray, w: np.ndarray,
                  h: float | np.ndarray, steps: int, weights: np.ndarray,
                  support: np.ndarray | None = None, stages: list | None = None) -> np.ndarray:
    """The Hessians of ``weights_kᵀ Φ(x_k, w_k)`` with respect to ``(x_k, w_k)``, ``Φ`` ``steps`` Runge-Kutta steps
    of length ``h``.

    Parameters
    ----------
    model : object
        The right-hand side on extended controls as :meth:`~seqcvx.evaluation.numpy_flow.NumpyEngine.variational_flow`
        calls it: ``model.f_and_jac(y, w) -> (f, A, B)``, shapes (K, n_x), (K, n_x, n_x), (K, n_x, n_w), for ``y``
        of shape (K, n_x) and ``w`` of shape (K, n_w), and ``model.n_w``.
    weighted_hessian : callable
        ``weighted_hessian(y, w, a) -> H``: the Hessians of ``a_kᵀ f(y_k, w_k)`` with respect to ``(y_k, w_k)``,
        shape (M, S, S) for ``y``, ``w``, ``a`` of M rows: their rows and columns ``support`` (all, S = n_x + n_w,
        without one).
    x : ndarray, shape (K, n_x)
        Start states.
    w : ndarray, shape (K, n_w)
        Extended controls.
    h : float or ndarray, shape (K, 1)
        The step length, one for all rows or one per row.
    steps : int
        Runge-Kutta steps.
    weights : ndarray, shape (K, n_x)
        The weights of the flow's components.
    support : ndarray of int, shape (S,), optional
        The components of ``(y, w)`` in which ``f`` is not linear, sorted (the rows and columns of its Hessians that
        can be nonzero): the stages' tangents are contracted on them alone (a 40-state chain's springs: 20 of 41).
    stages : list, optional
        The forward sweep of this flow as :meth:`~seqcvx.evaluation.numpy_flow.NumpyEngine.variational_flow` records
        it (``stages=``), if it was recorded; computed here otherwise.

    Returns
    -------
    ndarray, shape (K, n_x + n_w, n_x + n_w)
    """
    K, n = x.shape
    n_w = w.shape[1]
    n_b = n + n_w
    step = np.broadcast_to(np.asarray(h, dtype=float).reshape(-1, 1), (K, 1))
    # The forward sweep (the flow's own, numpy's): every stage's input y_e, its tangent Y_e = dy_e / dz and the
    # Jacobian A_e of f there.
    if stages is None:
        stages = []
        NumpyEngine().variational_flow(model, x, w, h, steps, stages=stages)
    inputs, tangents, jacobians = zip(*stages, strict=True)
    # The reverse sweep: the adjoint of each stage's slope k_e.
    adjoints = [np.empty((K, n))] * len(inputs)
    x_bar = np.asarray(weights, dtype=float)
    for first in range(len(inputs) - 4, -1, -4):  # each step from the last
        k_bar = [weight * step * x_bar for weight in _WEIGHTS]
        y_bar = np.zeros((K, n))
        for stage in range(3, -1, -1):
            if stage < 3:
                k_bar[stage] = k_bar[stage] + _OFFSETS[stage + 1] * step * y_bar
            adjoints[first + stage] = k_bar[stage]
            y_bar = np.einsum("kji,kj->ki", jacobians[first + stage], k_bar[stage])
            x_bar = x_bar + y_bar
    # The sum over the stages of Ỹ_eᵀ ∇²(k̄_eᵀ f) Ỹ_e, Ỹ_e = [[Y_e], [0, I]], on the rows of the support alone.
    support = np.arange(n_b) if support is None else np.asarray(support, dtype=int)
    if not support.size:  # linear dynamics: a flow linear in (x, w)
        return np.zeros((K, n_b, n_b))
    E = len(inputs)
    curvature = weighted_hessian(np.concatenate(inputs), np.tile(w, (E, 1)), np.concatenate(adjoints))
    curvature = curvature.reshape(E, K, support.size, support.size)
    states, controls = support < n, np.flatnonzero(support >= n)
    tangent = np.zeros((E, K, support.size, n_b))
    tangent[:, :, states, :] = np.stack(tangents)[:, :, support[states], :]
    tangent[:, :, controls, support[controls]] = 1.0
    hessians = np.matmul(tangent.transpose(0, 1, 3, 2), np.matmul(curvature, tangent)).sum(axis=0)
    return 0.5 * (hessians + hessians.transpose(0, 2, 1))
