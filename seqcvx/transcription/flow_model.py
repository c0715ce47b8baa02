"""The dynamics as the transcription integrates them: one extended control per interval.

On interval ``k`` the flow depends on the interval's controls ``u_k`` and on the decision
variables that are constant over the horizon — the static parameters ``p`` and, when the
final time is free, ``T``.  :class:`FlowModel` joins them into one extended control
``w_k = (u_k, p, T)`` of ``n_w = n_u + n_p (+ 1)`` components, so that the Runge–Kutta
flow, its exact derivatives and the re-simulation treat all of them alike:

- a fixed horizon integrates ``f(x, u, p)`` over intervals of ``dt = T / N`` seconds;
- a free final time integrates the dilated dynamics ``T f(x, u, p)`` over the normalised
  intervals ``dt = 1 / N`` (time ``tau = t / T``), whose derivative with respect to ``T``
  is ``f`` itself: the exact sensitivity of the flow to the final time comes out of the
  same variational equations as the others.

On a non-uniform grid (``Problem.grid``) interval ``k`` is ``T (s_{k+1} - s_k)`` seconds long, or
``s_{k+1} - s_k`` in normalised time: :meth:`FlowModel.step_lengths` gives each row of a batch its own.

Without parameters and with a fixed horizon, ``w = u`` and :meth:`FlowModel.f` is the
problem's dynamics unchanged.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..evaluation.casadi_flow import CasadiEngine
from ..evaluation.engine import EngineChoice, engine_for
from ..evaluation.numpy_flow import NumpyEngine
from ..problem.problem import Problem

__all__ = ["FlowModel"]


class FlowModel:
    """A :class:`~seqcvx.Problem`'s dynamics on extended controls ``w = (u, p, T)``.

    Parameters
    ----------
    problem : Problem
        The problem whose dynamics are integrated.
    engine : {"numpy", "auto", "casadi"} or CasadiEngine or NumpyEngine
        What evaluates the flows and their derivatives (:mod:`seqcvx.evaluation`); a choice is settled by
        :func:`~seqcvx.evaluation.engine.engine_for` when the engine is first used (a problem is traced only
        then, after its guess has been validated).

    Attributes
    ----------
    problem : Problem
    N, n_x, n_u, n_p : int
        The problem's sizes.
    n_q : int
        Number of decision variables constant over the horizon: ``n_p``, plus 1 for a free final time.
    n_w : int
        Components of an extended control, ``n_u + n_q``.
    dt : float
        Interval length in the model's own time on the uniform grid: ``T / N`` [s], or ``1 / N`` for a
        free final time (NaN on a non-uniform grid: see :attr:`lengths`).
    uniform : bool
        Whether the grid is uniform.
    lengths : ndarray, shape (N,)
        Every interval's length in the model's own time.
    span : float
        The horizon in the model's own time: ``T`` [s], or 1 for a free final time.
    substeps : int
        Runge-Kutta 4 steps per interval.
    x0, x_scale : ndarray, shape (n_x,)
        The problem's initial state and state scales.
    w_scale : ndarray, shape (n_w,)
        Scales of the extended control: control, parameter and final-time scales.
    state_names : tuple of str
        The problem's state names.
    """

    def __init__(self, problem: Problem, engine: EngineChoice | CasadiEngine | NumpyEngine = "numpy") -> None:
        self.problem = problem
        self._engine = engine
        self.N, self.n_x, self.n_u, self.n_p = problem.N, problem.n_x, problem.n_u, problem.n_p
        self.free_time = problem.free_final_time
        self.n_q = self.n_p + int(self.free_time)
        self.n_w = self.n_u + self.n_q
        self.uniform = problem.uniform_grid
        span = 1.0 if self.free_time else float(problem.horizon)
        if self.uniform:
            self.dt = span / self.N
            self.span = self.N * self.dt
            self.lengths = np.full(self.N, self.dt)
        else:
            self.dt, self.span, self.lengths = np.nan, span, span * np.diff(problem.grid)
        self.substeps = problem.substeps
        self.x0, self.x_scale, self.state_names = problem.x0, problem.x_scale, problem.state_names
        self.w_scale = np.concatenate([problem.u_scale, problem.p_scale,
                                       [problem.final_time_scale] if self.free_time else []])

    def step_lengths(self, intervals: np.ndarray | None = None, parts: int = 1) -> float | np.ndarray:
        """The length of ``1 / parts`` of an interval for each row of a batch, in the model's own time.

        Parameters
        ----------
        intervals : ndarray of int, shape (K,), optional
            The interval of each row (by default the N intervals in order).
        parts : int
            Into how many equal steps each interval is cut (Runge-Kutta substeps).

        Returns
        -------
        float or ndarray, shape (K, 1)
            One float on the uniform grid (the same for every row), else a column.
        """
        if self.uniform:
            return self.dt / parts
        lengths = self.lengths if intervals is None else self.lengths[np.asarray(intervals)]
        return (lengths / parts)[:, None]

    @property
    def engine(self) -> CasadiEngine | NumpyEngine:
        """What evaluates the flows and their derivatives (settled on first use).

        Raises
        ------
        TracingError
            For the choice ``"casadi"``, if the problem's functions do not trace.
        """
        if isinstance(self._engine, str):
            self._engine = engine_for(self.problem, self._engine)
        return self._engine

    def controls(self, u: np.ndarray, parameters: Any = None, final_time: float | None = None) -> np.ndarray:
        """The extended controls of every interval.

        Parameters
        ----------
        u : ndarray, shape (N, n_u)
            Controls.
        parameters : array_like, shape (n_p,), optional
            Static parameters (the problem's defaults when omitted).
        final_time : float, optional
            T [s] when the final time is free (the middle of its bounds when omitted).

        Returns
        -------
        ndarray, shape (N, n_w)
        """
        if not self.n_q:
            return u
        q = []
        if self.n_p:
            q.append(self.problem.default_parameters() if parameters is None else np.asarray(parameters, float))
        if self.free_time:
            q.append([self.problem.default_final_time() if final_time is None else float(final_time)])
        return np.concatenate([u, np.tile(np.concatenate(q), (u.shape[0], 1))], axis=1)

    def split(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """The controls, parameters and final times of rows of extended controls.

        Parameters
        ----------
        w : ndarray, shape (K, n_w)
            Extended controls, one row per evaluation.

        Returns
        -------
        u : ndarray, shape (K, n_u)
        p : ndarray, shape (K, n_p), or None without parameters
        T : ndarray, shape (K,), or None for a fixed horizon
        """
        n_u, n_p = self.n_u, self.n_p
        return (w[:, :n_u], w[:, n_u : n_u + n_p] if n_p else None, w[:, -1] if self.free_time else None)

    def final_time(self, w: np.ndarray) -> float:
        """The final time [s] the extended controls ``w`` (N, n_w) carry (the horizon when it is fixed).

        Parameters
        ----------
        w : ndarray, shape (N, n_w)
            Extended controls of every interval.

        Returns
        -------
        float
        """
        return float(w[0, -1]) if self.free_time else float(self.problem.horizon)

    def node_times(self, w: np.ndarray) -> np.ndarray:
        """Physical node times [s] of the extended controls ``w`` (N, n_w).

        Parameters
        ----------
        w : ndarray, shape (N, n_w)
            Extended controls of every interval.

        Returns
        -------
        ndarray, shape (N + 1,)
        """
        return self.problem.node_times(self.final_time(w))

    def f(self, x: np.ndarray, w: np.ndarray, *, checked: bool = True) -> np.ndarray:
        """The right-hand side in the model's time.

        Parameters
        ----------
        x : ndarray, shape (K, n_x)
            States, one evaluation per row.
        w : ndarray, shape (K, n_w)
            Extended controls, one evaluation per row.
        checked : bool
            Check the user's result (see :meth:`Problem.f`).

        Returns
        -------
        ndarray, shape (K, n_x)
            ``f(x, u, p)``, or ``T f(x, u, p)`` for a free final time.
        """
        if not self.n_q:
            return self.problem.f(x, w, checked=checked)
        u, p, T = self.split(w)
        dx = self.problem.f(x, u, p, checked=checked)
        return dx if T is None else T[:, None] * dx

    def f_and_jac(self, x: np.ndarray, w: np.ndarray, *,
                  checked: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`f` and :meth:`jac` together, from one evaluation where the derivatives are by complex step.

        Parameters
        ----------
        x : ndarray, shape (K, n_x)
            States, one evaluation per row.
        w : ndarray, shape (K, n_w)
            Extended controls, one evaluation per row.
        checked : bool
            Check the user's results (see :meth:`Problem.f_and_jac`).

        Returns
        -------
        dx : ndarray, shape (K, n_x)
        A : ndarray, shape (K, n_x, n_x)
        B : ndarray, shape (K, n_x, n_w)
        """
        if not self.n_q:
            return self.problem.f_and_jac(x, w, checked=checked)
        u, p, T = self.split(w)
        f, A, *B = self.problem.f_and_jac(x, u, p, checked=checked)
        B = np.concatenate(B, axis=2) if len(B) > 1 else B[0]
        if T is None:
            return f, A, B
        return T[:, None] * f, T[:, None, None] * A, np.concatenate([T[:, None, None] * B, f[:, :, None]], axis=2)

    def jac(self, x: np.ndarray, w: np.ndarray, *, checked: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Derivatives of :meth:`f` with respect to the state and the extended control.

        Parameters
        ----------
        x : ndarray, shape (K, n_x)
            States, one evaluation per row.
        w : ndarray, shape (K, n_w)
            Extended controls, one evaluation per row.
        checked : bool
            Check the user's results (see :meth:`Problem.jac`).

        Returns
        -------
        A : ndarray, shape (K, n_x, n_x)
        B : ndarray, shape (K, n_x, n_w)
            Columns for ``u``, then ``p``, then ``T`` (where ``d(T f)/dT = f``).
        """
        if not self.n_q:
            return self.problem.jac(x, w, checked=checked)
        u, p, T = self.split(w)
        A, *B = self.problem.jac(x, u, p, checked=checked)
        B = np.concatenate(B, axis=2) if len(B) > 1 else B[0]
        if T is None:
            return A, B
        f = self.problem.f(x, u, p, checked=checked)
        return T[:, None, None] * A, np.concatenate([T[:, None, None] * B, f[:, :, None]], axis=2)
