"""The numpy evaluation engine: the Runge-Kutta flow's exact derivatives by the variational equations, batched.

Every stage of every interval calls the user's dynamics and Jacobians (given, or by complex step) on the
whole batch of intervals at once; the sensitivities are propagated by the same Runge-Kutta scheme.  It
evaluates any dynamics the problem accepts, and gives no second derivatives: the curvature then comes from
differences of these first derivatives (:mod:`seqcvx.iteration.curvature`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["NumpyEngine"]


class NumpyEngine:
    """The flows and their first derivatives evaluated with numpy (see the module docstring).

    Parameters
    ----------
    note : str or None
        Why a solve that allowed another engine runs on this one.

    Attributes
    ----------
    name : str
        ``"numpy"``.
    exact_hessians : bool
        False: no second derivatives.
    note : str or None
        Why a solve that asked for another engine runs on this one (None when it was asked for).
    """

    name = "numpy"
    exact_hessians = False

    def __init__(self, note: str | None = None) -> None:
        self.note = note

    def variational_flow(self, model: Any, x: np.ndarray, w: np.ndarray, h: float | np.ndarray, steps: int,
                         inner: bool = False, stages: list | None = None) -> tuple[np.ndarray, ...]:
        """``steps`` RK4 steps of length ``h`` from each row, with the exact derivatives of the result.

        Parameters
        ----------
        model : FlowModel
            The dynamics on extended controls (its ``f_and_jac`` and ``n_w``).
        x : ndarray, shape (K, n_x)
            Start states.
        w : ndarray, shape (K, n_w)
            Constant extended controls.
        h : float or ndarray, shape (K, 1)
            The step length, one for all rows or one per row.
        steps : int
            Runge-Kutta steps.
        inner : bool
            Also return the states and derivatives after each step but the last.
        stages : list, optional
            Where every stage's input ``y`` (K, n_x), its tangent ``dy / d(x, w)`` (K, n_x, n_x + n_w) and the
            Jacobian of the dynamics there ``∂f/∂x`` (K, n_x, n_x) are appended as a tuple, in the order of the
            evaluations (:mod:`seqcvx.evaluation.adjoint_hessian` sums the flow's Hessian over them).

        Returns
        -------
        end : ndarray, shape (K, n_x)
        d_end_dx : ndarray, shape (K, n_x, n_x)
        d_end_dw : ndarray, shape (K, n_x, n_w)
        inner : tuple of ndarray
            Only with ``inner``: the states after steps ``1 .. steps - 1``, shape ``(steps - 1, K, n_x)``, and
            their derivatives, shapes ``(steps - 1, K, n_x, n_x)`` and ``(steps - 1, K, n_x, n_w)``.
        """
        K, n = x.shape
        hs = h[:, :, None] if isinstance(h, np.ndarray) else h  # the step for the (K, n, .) sensitivities
        # The sensitivities to the start state and to the extended control side by side, S = [S_x | S_w]: one
        # matrix product per stage for both.
        S = np.zeros((K, n, n + model.n_w))
        S[:, :, :n] = np.eye(n)
        states, Ss = [], []
        for step in range(steps):
            y, Y = x, S
            ks, kSs = [], []
            for a in (0.0, 0.5, 0.5, 1.0):
                if ks:
                    y = x + a * h * ks[-1]
                    Y = S + a * hs * kSs[-1]
                k, A, B = model.f_and_jac(y, w)
                if stages is not None:
                    stages.append((y, Y, A))
                kS = A @ Y
                kS[:, :, n:] += B
                ks.append(k)
                kSs.append(kS)
            x = x + (h / 6.0) * (ks[0] + 2.0 * ks[1] + 2.0 * ks[2] + ks[3])
            S = S + (hs / 6.0) * (kSs[0] + 2.0 * kSs[1] + 2.0 * kSs[2] + kSs[3])
            if inner and step + 1 < steps:
                states.append(x)
                Ss.append(S)
        Sx, Sw = S[:, :, :n].copy(), S[:, :, n:].copy()
        if not inner:
            return x, Sx, Sw
        inner_S = np.stack(Ss) if Ss else np.zeros((0, K, n, n + model.n_w))
        inner_x = np.stack(states) if states else np.zeros((0, K, n))
        return x, Sx, Sw, (inner_x, inner_S[..., :n].copy(), inner_S[..., n:].copy())
