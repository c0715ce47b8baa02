"""How far each interval of a solution is from the continuous problem: an error estimate per interval.

A converged solution satisfies the discretised problem: its nodes follow the transcription's Runge-Kutta flow under
zero-order-hold controls.  Two things separate it from the continuous problem's optimum, and each is estimated per
interval in scaled state units (``|δx_j| / x_scale_j``, the largest over the states):

``control``
    The control's representation.  Where the continuous optimal control varies inside an interval, a constant
    stands for it.  The variation is read off the neighbouring intervals: a linear reconstruction through the
    interval's own value at its middle, its slope the one-sided difference quotient to a neighbour of the smaller
    magnitude (where the two agree in sign, the *minmod* limiter of finite-volume schemes), clipped into the
    control bounds.  So a smooth control is reconstructed to second order, a control constant on an arc (at a
    bound, or on a bang arc) not at all, and a switch that lies on a node (one side flat) not at all either, while
    a switch inside an interval (an intermediate value between two others) is; at an extremum of the control
    (the differences of opposite signs, where minmod would read 0) the smaller slope, about ``u'' dt / 2``, keeps
    the estimate of the order of the interval's actual error, which there falls as ``dt⁵`` (Euler's elastica
    refined from 10 intervals left its extrema uncut while the rest was cut sixteenfold).  The estimate is the
    state the interval ends in under the reconstruction, minus the state it ends in under the constant, both by
    the transcription's flow from the same start: for a smooth control about ``|A B u'| dt³ / 12``; at a switch
    inside the interval about ``|B Δu| dt``.
``flow``
    The integration: the transcription's Runge-Kutta 4 flow of each interval against DOP853 with as many steps.

``cost``
    Both weighed by the solution's costates ``λ_k`` (the multipliers of the dynamics, ``Result.costates``), which
    say how much the optimal cost moves when the state the interval ends in moves (a dual-weighted residual, as
    in the a-posteriori estimates of finite elements): ``|λ_kᵀ δx_flow| + |λ_kᵀ δx_control|``, in the
    objective's units.  The control's term is a first-order prediction of what reconstructing the control
    would gain, of which a quadratic model of the cost would realise half; measured against the continuous
    optima of the brachistochrone, Bryson-Denham, the hyper-sensitive problem and the electric car, the sum over
    the intervals lies between 1 and 2 times the cost's actual error once the grid resolves the solution's arcs,
    and is kept whole (conservative).  Where the costates are not known (a back-end without dual variables) it
    is None.

These are what :func:`seqcvx.refine` refines by.  The objective is the user's convex expression over the nodes and
is not estimated: an integral cost written as a state (``c' = L(x, u)``) is integrated by the same flow and so is
covered by all three estimates; one summed over the intervals with their lengths is exact under the zero-order
hold for a control-only integrand and otherwise the user's own quadrature.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ProblemDefinitionError
from ..problem.clock import with_clock
from ..problem.problem import Problem
from .discretize import flow, varying_flow
from .flow_model import FlowModel
from .shooting import accurate_flow
from .simulate import check_controls, check_final_time, check_parameters

__all__ = ["IntervalErrors", "interval_errors", "flow_setting"]


@dataclass(frozen=True)
class IntervalErrors:
    """The error estimate of every interval of a solution (see the module docstring).

    Attributes
    ----------
    control : ndarray, shape (N,)
        The control representation's estimate, scaled state units.
    flow : ndarray, shape (N,)
        The Runge-Kutta flow's estimate (against DOP853), scaled state units.
    cost : ndarray, shape (N,), or None
        Both weighed by the costates: the estimated change of the optimal cost, the objective's units (None
        without costates).
    """

    control: np.ndarray
    flow: np.ndarray
    cost: np.ndarray | None = None

    @property
    def total(self) -> np.ndarray:
        """Both estimates added, shape (N,)."""
        return self.control + self.flow

    @property
    def largest(self) -> float:
        """The largest of :attr:`total`."""
        return float(np.max(self.total))


def interval_errors(problem: Problem, x: Any, u: Any, *, final_time: float | None = None,
                    parameters: Any = None, costates: Any = None) -> IntervalErrors:
    """Estimate how far each interval of a trajectory is from the continuous problem.

    Parameters
    ----------
    problem : Problem
        The problem the trajectory is on (its grid, dynamics, bounds and scales).
    x : array_like, shape (N + 1, n_x)
        States at the nodes (a solution's ``x``).
    u : array_like, shape (N, n_u)
        Zero-order-hold controls.
    final_time : float, optional
        T [s] when the final time is free.
    parameters : array_like, shape (n_p,), optional
        The static parameters.
    costates : array_like, shape (N, n_x), optional
        The solution's costates (``Result.costates``), for the cost estimate.

    Returns
    -------
    IntervalErrors
    """
    model, x, w = flow_setting(problem, x, u, final_time=final_time, parameters=parameters)
    n_u = model.n_u
    start = x[:-1]
    constant = flow(model, start, w)[0]
    slope = _limited_slopes(w[:, :n_u], model.lengths)
    slope[:, model.problem.pinned_controls] = 0.0  # (held by the constraints: the stretches of phases' own grids)
    lower, upper = model.problem.u_bounds

    def reconstructed(fraction: float) -> np.ndarray:
        varied = w.copy()
        varied[:, :n_u] = np.clip(w[:, :n_u] + slope * ((fraction - 0.5) * model.lengths[:, None]), lower, upper)
        return varied

    with np.errstate(all="ignore"):
        linear = varying_flow(model, start, reconstructed, model.lengths)
        accurate = accurate_flow(model, start, w, model.substeps)[-1]
    scale = model.x_scale
    cost = None
    if costates is not None:
        weights = np.asarray(costates, dtype=float)
        if weights.shape != (model.N, problem.n_x):
            raise ProblemDefinitionError(f"'costates' must have shape ({model.N}, {problem.n_x}), got {weights.shape}.")
        weights = np.pad(weights, ((0, 0), (0, model.n_x - problem.n_x)))  # (the clock's: its flow is exact)
        with np.errstate(all="ignore"):
            cost = np.abs(np.sum(weights * (accurate - constant), axis=1)) \
                + np.abs(np.sum(weights * (linear - constant), axis=1))
        cost = np.where(np.isfinite(cost), cost, np.inf)
    return IntervalErrors(control=_largest(linear - constant, scale), flow=_largest(accurate - constant, scale),
                          cost=cost)


def flow_setting(problem: Problem, x: Any, u: Any, *, final_time: float | None = None,
                 parameters: Any = None) -> tuple[FlowModel, np.ndarray, np.ndarray]:
    """The flow a trajectory of ``problem`` is integrated by: a time-varying problem's clocked one.

    Parameters
    ----------
    problem : Problem
        The user's problem.
    x : array_like, shape (N + 1, n_x)
        Its states at the nodes.
    u : array_like, shape (N, n_u)
        Its zero-order-hold controls.
    final_time : float, optional
        T [s] when the final time is free.
    parameters : array_like, shape (n_p,), optional
        The static parameters.

    Returns
    -------
    model : FlowModel
        On the problem, or on its clocked problem.
    x : ndarray, shape (N + 1, n_x) (n_x + 1 with the clock)
    w : ndarray, shape (N, n_w)
        The extended controls.
    """
    u = check_controls(problem, u)
    p = check_parameters(problem, parameters)
    T = check_final_time(problem, final_time)
    x = np.asarray(x, dtype=float)
    if problem.time_varying:  # the clocked problem carries the time
        x, problem = with_clock(x, problem.node_times(T)), problem.clocked
    model = FlowModel(problem)
    return model, x, model.controls(u, p, T)


def _limited_slopes(u: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """The limited slopes (N, n_u) of ZOH controls ``u`` (N, n_u) on intervals of ``lengths`` (N,): of the two
    one-sided difference quotients between neighbouring middles, the one of smaller magnitude; the end intervals
    take their one inner difference."""
    if u.shape[0] < 2:
        return np.zeros_like(u)
    gaps = 0.5 * (lengths[1:] + lengths[:-1])[:, None]
    quotient = np.diff(u, axis=0) / gaps  # (N - 1, n_u): between intervals k and k + 1
    before = np.vstack([quotient[:1], quotient])
    after = np.vstack([quotient, quotient[-1:]])
    return np.where(np.abs(before) <= np.abs(after), before, after)


def _largest(change: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """The largest scaled component of each row (N,); a row that is not finite counts as infinite."""
    scaled = np.abs(change) / scale
    return np.where(np.all(np.isfinite(scaled), axis=1), np.max(scaled, axis=1), np.inf)
