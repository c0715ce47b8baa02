"""Nonlinear one-step flow and its exact ZOH linearisation, batched over all intervals.

For a reference ``(x_k, w_k)`` (``w_k`` the interval's extended control, see
:mod:`seqcvx.transcription.flow_model`) the flow ``Phi_k`` integrates the dynamics over one interval
from ``x_k`` under the constant ``w_k`` with ``substeps`` classical Runge-Kutta 4 steps,
all intervals at once.  The linear model

    x_{k+1} ~ Phi_k + A_k (x - x_k) + B_k (w - w_k)

uses one of two derivative choices:

``"magnus"``
    ``A, B`` of ``f`` at the interval's midpoint on the propagated reference,
    discretised exactly by one augmented matrix exponential per interval,
    ``expm([[A, B], [0, 0]] dt) = [[A_d, B_d], [0, I]]`` (second-order Magnus).
``"variational"`` (the default of :func:`~seqcvx.solve`)
    The exact derivatives of the Runge-Kutta flow itself (the variational
    equations integrated by the same scheme).  The iteration then converges
    to the exact optimum of the discretised problem; with ``"magnus"`` it
    converges to a feasible point slightly above it (6.5e-6 relative on the
    car at N = 100) and needs more iterations.

Either way the affine term comes from the nonlinear flow, so a converged
reference satisfies the nonlinear dynamics at the nodes.  The variational flow can
also return the states inside each interval (after Runge-Kutta steps 1 .. substeps - 1)
with their exact sensitivities, and :func:`partial_flow` the state and sensitivities
at any fraction of an interval: the points where constraints between nodes are imposed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.linalg

from ..evaluation.numpy_flow import NumpyEngine
from .flow_model import FlowModel

__all__ = ["Discretization", "DERIVATIVES", "discretize", "discretize_many", "flow", "partial_flow", "rollout",
           "interval_note", "varying_flow"]

#: The accepted values of ``derivatives`` (see the module docstring).
DERIVATIVES = ("magnus", "variational")
Derivatives = Literal["magnus", "variational"]


@dataclass(frozen=True)
class Discretization:
    """The linear model of every interval about a reference.

    Attributes
    ----------
    A : ndarray, shape (N, n_x, n_x)
        ``d Phi_k / d x_k``, exact (``"variational"``) or by matrix exponential.
    B : ndarray, shape (N, n_x, n_w)
        ``d Phi_k / d w_k``.
    flow : ndarray, shape (N, n_x)
        ``Phi_k``: the state reached from node k after one interval.
    defect : ndarray, shape (N, n_x)
        ``Phi_k - x_{k+1}``: the nonlinear dynamics defect of the reference.
    inner : tuple of ndarray, or None
        With ``inner=True``: the states after Runge-Kutta steps ``j = 1 .. substeps - 1`` of
        every interval, shape ``(substeps - 1, N, n_x)``, and their derivatives with respect
        to ``x_k`` and ``w_k``, shapes ``(substeps - 1, N, n_x, n_x)`` and
        ``(substeps - 1, N, n_x, n_w)``.
    """

    A: np.ndarray
    B: np.ndarray
    flow: np.ndarray
    defect: np.ndarray
    inner: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None


def _rk4_step(model: FlowModel, x: np.ndarray, w: np.ndarray, h: float | np.ndarray,
              w_middle: np.ndarray | None = None, w_end: np.ndarray | None = None) -> np.ndarray:
    """One classical Runge-Kutta 4 step of length ``h`` for a batch; x (K, n_x), w (K, n_w) at the step's start,
    ``w_middle`` and ``w_end`` at its middle and end when the control varies (``w`` throughout by default)."""
    w_middle = w if w_middle is None else w_middle
    k1 = model.f(x, w)
    k2 = model.f(x + 0.5 * h * k1, w_middle)
    k3 = model.f(x + 0.5 * h * k2, w_middle)
    k4 = model.f(x + h * k3, w if w_end is None else w_end)
    return x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def varying_flow(model: FlowModel, x: np.ndarray, controls: Any, lengths: np.ndarray) -> np.ndarray:
    """The transcription's Runge-Kutta flow over intervals of given lengths under controls that vary inside them.

    Parameters
    ----------
    model : FlowModel
        The problem's dynamics on extended controls (controls, parameters, final time).
    x : ndarray, shape (K, n_x)
        Start states.
    controls : callable
        ``controls(fraction) -> ndarray (K, n_w)``: the extended controls a fraction (0 to 1) of the way along.
    lengths : ndarray, shape (K,)
        Each row's interval length in the model's own time.

    Returns
    -------
    ndarray, shape (K, n_x)
        The states after ``model.substeps`` RK4 steps over each length.
    """
    steps = model.substeps
    h = (np.asarray(lengths, dtype=float) / steps)[:, None]
    for j in range(steps):
        x = _rk4_step(model, x, controls(j / steps), h, controls((j + 0.5) / steps), controls((j + 1) / steps))
    return x


def flow(model: FlowModel, x: np.ndarray, w: np.ndarray,
         intervals: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Propagate each row of ``x`` over one interval under the matching row of ``w``.

    Parameters
    ----------
    model : FlowModel
        The problem's dynamics on extended controls (controls, parameters, final time).
    x : ndarray, shape (K, n_x)
        Start states.
    w : ndarray, shape (K, n_w)
        Constant extended controls.
    intervals : ndarray of int, shape (K,), optional
        The interval of each row (by default the N intervals in order).

    Returns
    -------
    end : ndarray, shape (K, n_x)
        States after one interval.
    middle : ndarray, shape (K, n_x)
        States after half an interval.
    """
    h = model.step_lengths(intervals, model.substeps)
    middle = x
    for step in range(model.substeps):
        x = _rk4_step(model, x, w, h)
        if step + 1 == model.substeps // 2:
            middle = x
    return x, middle


def rollout(model: FlowModel, w: np.ndarray, *, substeps: int = 2) -> np.ndarray:
    """States at the nodes from ``x0`` under the ZOH controls ``w``, by a coarse RK4 flow.

    Used for initial guesses, where speed matters more than accuracy: ``substeps``
    RK4 steps per interval (the iteration itself uses ``model.substeps``).

    Parameters
    ----------
    model : FlowModel
        The problem's dynamics on extended controls (controls, parameters, final time).
    w : ndarray, shape (N, n_w)
        Zero-order-hold extended controls, one row per interval.
    substeps : int
        RK4 steps per interval.

    Returns
    -------
    ndarray, shape (N + 1, n_x)
    """
    x = np.empty((model.N + 1, model.n_x))
    x[0] = model.x0
    for k in range(model.N):
        state = x[k : k + 1]
        h = model.step_lengths(np.array([k]), substeps)
        try:
            for _ in range(substeps):
                state = _rk4_step(model, state, w[k : k + 1], h)
        except Exception as exc:
            exc.add_note(interval_note(model, k, x[k], w))
            raise
        x[k + 1] = state[0]
    return x


def _magnus_matrices(model: FlowModel, middle: np.ndarray, w: np.ndarray,
                     intervals: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """ZOH matrices from the midpoint Jacobians by one batched augmented matrix exponential."""
    n, m = model.n_x, model.n_w
    A, B = model.jac(middle, w)
    dt = model.step_lengths(intervals)
    dt = dt[:, :, None] if isinstance(dt, np.ndarray) else dt
    augmented = np.zeros((middle.shape[0], n + m, n + m))
    augmented[:, :n, :n] = A * dt
    augmented[:, :n, n:] = B * dt
    exponential = scipy.linalg.expm(augmented)
    return exponential[:, :n, :n], exponential[:, :n, n:]


def discretize(
    model: FlowModel, x: np.ndarray, w: np.ndarray, *, derivatives: Derivatives = "variational",
    inner: bool = False,
) -> Discretization:
    """Linearise the dynamics about a reference trajectory, every interval at once.

    Parameters
    ----------
    model : FlowModel
        The problem's dynamics on extended controls (controls, parameters, final time).
    x : ndarray, shape (N + 1, n_x)
        Reference states at the nodes.
    w : ndarray, shape (N, n_w)
        Reference extended controls.
    derivatives : {"variational", "magnus"}
        How ``A`` and ``B`` are obtained (see the module docstring).
    inner : bool
        Also return the states inside the intervals and their sensitivities (variational only).

    Returns
    -------
    Discretization
    """
    return discretize_many(model, x[None], w[None], derivatives=derivatives, inner=inner)[0]


def discretize_many(
    model: FlowModel, x: np.ndarray, w: np.ndarray, *, derivatives: Derivatives = "variational",
    inner: bool = False,
) -> list[Discretization]:
    """Linearise the dynamics about several reference trajectories in one batch of intervals.

    One evaluation of the user's dynamics per Runge-Kutta stage for all of them (what the
    curvature's differences need: the same trajectory moved along several directions).

    Parameters
    ----------
    model : FlowModel
        The problem's dynamics on extended controls (controls, parameters, final time).
    x : ndarray, shape (M, N + 1, n_x)
        Reference states at the nodes of each trajectory.
    w : ndarray, shape (M, N, n_w)
        Their extended controls.
    derivatives : {"variational", "magnus"}
        How ``A`` and ``B`` are obtained (see the module docstring).
    inner : bool
        Also return the states inside the intervals and their sensitivities (variational only).

    Returns
    -------
    list of Discretization
        One per trajectory.
    """
    if derivatives not in DERIVATIVES:
        raise ValueError(f"'derivatives' must be one of {DERIVATIVES}, got {derivatives!r}.")
    if inner and derivatives != "variational":
        raise ValueError("the states inside the intervals need derivatives='variational'.")
    M, N, n, n_w = x.shape[0], model.N, model.n_x, model.n_w
    try:
        with np.errstate(all="ignore"):
            batch = _linearise(_Unchecked(model), x[:, :-1].reshape(M * N, n), w.reshape(M * N, n_w), derivatives,
                               inner, intervals=np.tile(np.arange(N), M))
        end, A, B, *rest = batch
        sound = (end.shape == (M * N, n) and A.shape == (M * N, n, n) and B.shape == (M * N, n, n_w)
                 and all(np.isrealobj(m) and np.all(np.isfinite(m)) for m in (end, A, B, *(rest[0] if rest else ()))))
    except Exception:  # noqa: BLE001 - the checked evaluation below reports it precisely
        sound = False
    if not sound:  # again with the checks, one trajectory at a time: they name the culprit
        return [_checked_discretization(model, x[m], w[m], derivatives, inner) for m in range(M)]
    inner_parts = None
    if rest:
        states, d_dx, d_dw = (v.reshape(v.shape[0], M, N, *v.shape[2:]) for v in rest[0])
        inner_parts = [(states[:, m], d_dx[:, m], d_dw[:, m]) for m in range(M)]
    end, A, B = end.reshape(M, N, n), A.reshape(M, N, n, n), B.reshape(M, N, n, n_w)
    return [Discretization(A=A[m], B=B[m], flow=end[m], defect=end[m] - x[m, 1:],
                           inner=None if inner_parts is None else inner_parts[m]) for m in range(M)]


def _checked_discretization(model: FlowModel, x: np.ndarray, w: np.ndarray, derivatives: Derivatives,
                            inner: bool) -> Discretization:
    """:func:`discretize` with the per-call checks of the user's code, which name what is wrong and where."""
    try:
        end, A, B, *rest = _linearise(model, x[:-1], w, derivatives, inner, checked=True)
    except Exception as exc:
        exc.add_note(_failure_location(model, x, w, derivatives))
        raise
    return Discretization(A=A, B=B, flow=end, defect=end - x[1:], inner=rest[0] if rest else None)


def partial_flow(model: FlowModel, x: np.ndarray, w: np.ndarray, fractions: np.ndarray,
                 intervals: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """States a fraction of an interval after its start, with their exact sensitivities.

    Each row is integrated by ``substeps`` RK4 steps of length ``fraction * dt / substeps``:
    the transcription's flow, stopped part-way.

    Parameters
    ----------
    model : FlowModel
        The problem's dynamics on extended controls (controls, parameters, final time).
    x : ndarray, shape (K, n_x)
        States at the start of the intervals.
    w : ndarray, shape (K, n_w)
        The intervals' extended controls.
    fractions : ndarray, shape (K,)
        Where in the interval, in (0, 1].
    intervals : ndarray of int, shape (K,)
        The interval of each row.

    Returns
    -------
    state : ndarray, shape (K, n_x)
    d_state_dx : ndarray, shape (K, n_x, n_x)
    d_state_dw : ndarray, shape (K, n_x, n_w)
    """
    h = np.asarray(fractions, dtype=float)[:, None] * model.step_lengths(intervals, model.substeps)
    if not isinstance(model.engine, NumpyEngine):
        with np.errstate(all="ignore"):
            values = model.engine.variational_flow(model, x, w, h, model.substeps)
        if all(np.all(np.isfinite(v)) for v in values):
            return values
    return NumpyEngine().variational_flow(model, x, w, h, model.substeps)  # with the checks that name a culprit


class _Unchecked:
    """``model`` with the dynamics and Jacobians evaluated without per-call checks.

    The per-call shape and finiteness checks cost as much as a small model; a
    linearisation checks its results once instead and, if they are not sound,
    repeats the evaluation with the checks, which name the culprit.
    """

    def __init__(self, model: FlowModel) -> None:
        self._model = model

    def __getattr__(self, name: str) -> Any:
        return getattr(self._model, name)

    def f(self, x: np.ndarray, w: np.ndarray) -> np.ndarray:
        return self._model.f(x, w, checked=False)

    def jac(self, x: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self._model.jac(x, w, checked=False)

    def f_and_jac(self, x: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self._model.f_and_jac(x, w, checked=False)


def _linearise(model: FlowModel, x: np.ndarray, w: np.ndarray, derivatives: Derivatives,
               inner: bool = False, checked: bool = False, intervals: np.ndarray | None = None) -> tuple[Any, ...]:
    """End states and ZOH matrices of the intervals starting at the rows of ``x`` (K, n_x), ``intervals`` their
    indices (the N in order by default); ``checked``: by the numpy engine, whose per-call checks of the user's
    code name what is wrong and where."""
    if derivatives == "magnus":
        end, middle = flow(model, x, w, intervals)
        return (end, *_magnus_matrices(model, middle, w, intervals))
    engine = NumpyEngine() if checked else model.engine
    return engine.variational_flow(model, x, w, model.step_lengths(intervals, model.substeps), model.substeps,
                                   inner)


def _failure_location(model: FlowModel, x: np.ndarray, w: np.ndarray, derivatives: Derivatives) -> str:
    """Say on which interval the user's code raises, by linearising the intervals one at a time."""
    for k in range(model.N):
        try:
            _linearise(model, x[k : k + 1], w[k : k + 1], derivatives, checked=True, intervals=np.array([k]))
        except Exception:
            return interval_note(model, k, x[k], w)
    return "seqcvx: raised on the whole batch of intervals, though on none of them alone"


def interval_note(model: FlowModel, k: int, x: np.ndarray, w: np.ndarray) -> str:
    """The note added to an exception raised by the user's code on interval ``k``.

    Parameters
    ----------
    model : FlowModel
        The problem's dynamics on extended controls (controls, parameters, final time); it
        gives the node times.
    k : int
        Interval index, 0 <= k < N.
    x : ndarray, shape (n_x,)
        State at the start of the interval.
    w : ndarray, shape (N, n_w)
        The extended controls of every interval (the interval's controls, parameters and
        final time are named).

    Returns
    -------
    str
    """
    u, p, _ = model.split(w[k : k + 1])
    t = model.node_times(w)[k]
    details = "" if p is None else f" and parameters {np.array2string(p[0], precision=6)}"
    return (f"seqcvx: raised on interval {k} (node {k}, t = {t:.6g} s) "
            f"starting from x = {np.array2string(np.asarray(x), precision=6)} "
            f"with u = {np.array2string(u[0], precision=6)}{details}")
