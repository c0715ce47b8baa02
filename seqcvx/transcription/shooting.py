"""Forward simulation of every interval at once: an accurate batched flow plus Newton shooting.

A forward simulation ``s_0 = x0``, ``s_{k+1} = Φ_k(s_k)`` is sequential, and one
``solve_ivp`` call per interval costs about half a millisecond of Python overhead.
Here the same trajectory is found with a few calls on the whole batch:

1. ``Φ_k`` is the Dormand–Prince 8(5,3) Runge–Kutta method (the coefficients of
   scipy's DOP853) with a fixed number ``m`` of steps per interval, applied to all
   intervals at once, its dense output giving the states between the steps.  ``m``
   (at first about a quarter of the transcription's RK4 substeps, at least 2) is doubled
   until, at the converged trajectory, the ``m``- and ``m / 2``-step results agree to the
   tolerance on every interval (so the ``m``-step result is about 255 times more accurate
   than that).
2. The shooting equations ``R_k(s) = Φ_k(s_k) - s_{k+1} = 0`` are solved by Newton's
   method, starting from the given node states: the correction obeys the linear
   recursion ``δ_{k+1} = A_k δ_k + R_k`` with the interval sensitivities ``A_k``.

The result is accepted only when every residual ``R_k`` is below the tolerance and the
step-doubling check holds at the final start states, so the returned states are a
forward simulation up to per-interval errors of the same size as an adaptive
integrator's.  If the steps stop agreeing (a stiff or explosive
problem) or Newton does not converge, :func:`shooting_simulation` returns ``None``
and the caller integrates interval by interval instead.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate._ivp import dop853_coefficients as _dop853

from .discretize import Discretization, discretize, rollout
from .flow_model import FlowModel

__all__ = ["accurate_flow", "shooting_simulation", "transcription_rollout", "propagate", "node_states"]

_STAGES = _dop853.N_STAGES
_EXTENDED = _dop853.N_STAGES_EXTENDED
_A = _dop853.A
_B = _dop853.B
_D = _dop853.D
_MAX_STEPS = 1280
#: The first try of the DOP853 steps per interval: the transcription's RK4 substeps over twice this.
START_RATIO = 8
_NEWTON_PASSES = 6


def _dop853_step(model: FlowModel, x: np.ndarray, w: np.ndarray, h: float,
                 dense: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
    """One DOP853 step of length ``h`` for a batch; x (K, n_x), w (K, n_w).

    Returns the end states and, with ``dense``, the coefficients (7, K, n_x) of the method's
    own seventh-order interpolant over the step (scipy's ``Dop853DenseOutput``; three more
    evaluations of the dynamics).
    """
    k = np.empty(((_EXTENDED if dense else _STAGES),) + x.shape)
    flat = k.reshape(k.shape[0], -1)  # (stages, K n_x): the stages' combinations as matrix products
    k[0] = model.f(x, w)
    for s in range(1, _STAGES):
        k[s] = model.f(x + h * (_A[s, :s] @ flat[:s]).reshape(x.shape), w)
    end = x + h * (_B @ flat[:_STAGES]).reshape(x.shape)
    if not dense:
        return end, None
    k[_STAGES] = model.f(end, w)
    for s in range(_STAGES + 1, _EXTENDED):
        k[s] = model.f(x + h * (_A[s, :s] @ flat[:s]).reshape(x.shape), w)
    change = end - x
    F = np.empty((_dop853.INTERPOLATOR_POWER,) + x.shape)
    F[0] = change
    F[1] = h * k[0] - change
    F[2] = 2.0 * change - h * (k[_STAGES] + k[0])
    F[3:] = h * (_D @ flat).reshape((_D.shape[0],) + x.shape)
    return end, F


def _interpolate(start: np.ndarray, F: np.ndarray, fraction: float) -> np.ndarray:
    """The DOP853 interpolant of one step at ``fraction`` of it (0: the step's start, 1: its end)."""
    y = np.zeros_like(start)
    for i, f in enumerate(reversed(F)):
        y += f
        y *= fraction if i % 2 == 0 else 1.0 - fraction
    return y + start


def accurate_flow(model: FlowModel, x: np.ndarray, w: np.ndarray, steps: int,
                  samples: int = 1) -> np.ndarray:
    """States along each interval under DOP853 with ``steps`` equal steps per interval.

    Samples that fall inside a step come from the method's dense output (as ``solve_ivp``'s
    ``t_eval``), those at a step's end from the step itself.

    Parameters
    ----------
    model : FlowModel
        The problem's dynamics on extended controls (controls, parameters, final time).
    x : ndarray, shape (N, n_x)
        Start states, one interval per row, in order.
    w : ndarray, shape (N, n_w)
        Constant controls.
    steps : int
        Steps per interval (>= 1).
    samples : int
        Equally spaced points returned per interval (after the start).

    Returns
    -------
    ndarray, shape (samples, N, n_x)
        States at ``t_k + j * (t_{k+1} - t_k) / samples`` for ``j = 1 .. samples``; the last is the end state.
    """
    h = model.step_lengths(None, steps)
    out = np.empty((samples,) + x.shape)
    # Sample j lies in step floor(j * steps / samples) at the fraction j * steps / samples - that step.
    where = np.arange(1, samples + 1) * steps
    step_of, remainder = np.divmod(where, samples)
    for step in range(steps):
        inside = np.flatnonzero((step_of == step) & (remainder > 0))
        end, F = _dop853_step(model, x, w, h, dense=inside.size > 0)
        for j in inside:
            out[j] = _interpolate(x, F, remainder[j] / samples)
        x = end
        out[np.flatnonzero((step_of == step + 1) & (remainder == 0))] = x
    return out


def _close(a: np.ndarray, b: np.ndarray, scale: np.ndarray, rtol: float, atol: float) -> bool:
    return bool(np.all(np.abs(a - b) <= atol * scale + rtol * np.abs(b)))


def shooting_simulation(
    model: FlowModel, w: np.ndarray, guess: np.ndarray, *, rtol: float, atol: float, samples: int,
    jacobians: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Forward simulation of ``w`` from ``x0`` by Newton shooting on the batched DOP853 flow.

    Parameters
    ----------
    model : FlowModel
        The problem's dynamics on extended controls (controls, parameters, final time).
    w : ndarray, shape (N, n_w)
        Zero-order-hold extended controls (see :class:`~seqcvx.transcription.flow_model.FlowModel`).
    guess : ndarray, shape (N + 1, n_x)
        Starting point for Newton's method (for example a solution's node states).
    rtol, atol : float
        Per-interval tolerance: relative, and absolute in scaled units (times ``x_scale``).
    samples : int
        Points per interval returned on the fine grid.
    jacobians : ndarray, shape (N, n_x, n_x), optional
        The transcription's flow's ``∂Φ_k/∂x_k`` at ``guess`` if known (a solve's linearisation about its nodes):
        they steer the first Newton correction instead of a linearisation computed here.

    Returns
    -------
    (x, fine) or None
        ``x`` of shape (N + 1, n_x): the simulated node states; ``fine`` of shape
        (samples, N, n_x): the states at ``t_k + j * dt / samples``, ``j = 1 .. samples``.
        None if the flow or Newton's method did not reach the tolerance.
    """
    scale = model.x_scale
    steps = 2 * max(1, -(-model.substeps // START_RATIO))  # even, so that it can be halved
    start = np.array(guess, dtype=float)
    start[0] = model.x0
    at_start = jacobians  # the flow's Jacobians at the start, the same for every number of steps (computed once)
    while steps <= _MAX_STEPS:
        s = start.copy()
        fine = accurate_flow(model, s[:-1], w, steps, samples)
        for corrections in range(_NEWTON_PASSES):
            if _close(fine[-1], s[1:], scale, rtol, atol):
                break
            if corrections:
                A = discretize(model, s, w).A
            else:
                at_start = discretize(model, s, w).A if at_start is None else at_start
                A = at_start
            s[1:] += propagate(A, fine[-1] - s[1:])
            fine = accurate_flow(model, s[:-1], w, steps, samples)
        else:
            return None
        # Step doubling where the trajectory now is: half the steps must agree to the tolerance.
        if _close(accurate_flow(model, s[:-1], w, steps // 2)[-1], fine[-1], scale, rtol, atol):
            return s, fine
        steps *= 2
    return None


def propagate(A: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """Solve the linear recursion ``δ_0 = 0``, ``δ_{k+1} = A_k δ_k + r_k`` by a parallel prefix scan.

    The affine maps ``δ ↦ A_k δ + r_k`` are composed in ``ceil(log2 N)`` batched
    steps instead of a Python loop over the intervals.

    Parameters
    ----------
    A : ndarray, shape (N, n, n)
        The ``A_k``.
    residual : ndarray, shape (N, n)
        The ``r_k``.

    Returns
    -------
    ndarray, shape (N, n)
        ``δ_1 … δ_N``.
    """
    A, b = A.copy(), residual.copy()
    offset = 1
    while offset < len(b):
        b[offset:] = b[offset:] + np.einsum("kij,kj->ki", A[offset:], b[:-offset])
        A[offset:] = A[offset:] @ A[:-offset]
        offset *= 2
    return b


def transcription_rollout(model: FlowModel, w: np.ndarray, *, rtol: float = 1e-10,
                          atol: float = 1e-12, passes: int = 8) -> tuple[np.ndarray, Discretization] | None:
    """Node states of the transcription's own RK4 flow from ``x0`` under ``w``, by Newton shooting.

    The same states as stepping ``model.substeps`` RK4 steps per interval in turn,
    found with a few batched linearisations (starting from ``x0`` at every node).

    Parameters
    ----------
    model : FlowModel
        The problem's dynamics on extended controls (controls, parameters, final time).
    w : ndarray, shape (N, n_w)
        Zero-order-hold extended controls, one row per interval.
    rtol, atol : float
        Tolerance on every interval's defect, relative and absolute in scaled units.
    passes : int
        Largest number of Newton passes.

    Returns
    -------
    (ndarray, Discretization), or None
        The node states, shape (N + 1, n_x), and the (variational) linearisation about them that
        confirmed them; None if Newton's method did not reach the tolerance (or the dynamics failed
        on an iterate far from the trajectory): the caller then steps the intervals in turn.
    """
    s = np.tile(model.x0, (model.N + 1, 1))
    try:
        for _ in range(passes):
            linear = discretize(model, s, w)
            if _close(linear.flow, s[1:], model.x_scale, rtol, atol):
                return s, linear
            s[1:] += propagate(linear.A, linear.defect)
            if not np.all(np.isfinite(s)):
                return None
    except Exception:  # noqa: BLE001 - stepping in turn reports any error of the user's code precisely
        return None
    return None


def node_states(model: FlowModel, w: np.ndarray) -> tuple[np.ndarray, Discretization | None]:
    """Node states under ``w`` from ``x0``: the transcription's RK4 flow by :func:`transcription_rollout`,
    or, if that does not converge, a coarse RK4 stepping of the intervals in turn.

    Parameters
    ----------
    model : FlowModel
        The problem's dynamics on extended controls (controls, parameters, final time).
    w : ndarray, shape (N, n_w)
        Zero-order-hold extended controls, one row per interval.

    Returns
    -------
    x : ndarray, shape (N + 1, n_x)
    linear : Discretization or None
        The variational linearisation about ``x`` (None after the coarse stepping).
    """
    found = transcription_rollout(model, w)
    return (rollout(model, w), None) if found is None else found
