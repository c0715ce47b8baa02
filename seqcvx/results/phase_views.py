"""The phases of a solved :class:`~seqcvx.Phases`, each in its own states and in physical time."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["PhaseView", "phase_views"]


@dataclass(frozen=True)
class PhaseView:
    """One phase of a multi-phase result.

    Attributes
    ----------
    name : str
        The phase's label (the prefix of its names in the stacked problem).
    start, duration : float
        When the phase begins and how long it lasts [s].
    t : ndarray, shape (N_i + 1,)
        Its node times [s], from ``start`` to ``start + duration`` (its own N_i intervals).
    x : ndarray, shape (N_i + 1, n_x)
        Its states at the nodes.
    u : ndarray, shape (N_i, n_u)
        Its controls.
    t_fine : ndarray, shape (M,)
        The re-simulation's fine grid in physical time [s].
    x_fine : ndarray, shape (M, n_x)
        Its re-simulated states on ``t_fine``.
    state_names, control_names : tuple of str
        Its own names (without the prefix).
    state_units, control_units : tuple of str
        Its units.
    """

    name: str
    start: float
    duration: float
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    t_fine: np.ndarray
    x_fine: np.ndarray
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    state_units: tuple[str, ...]
    control_units: tuple[str, ...]


def phase_views(result: Any) -> list[PhaseView]:
    """Each phase of ``result`` (a solve of :class:`~seqcvx.Phases`, also read back from a file), one after the other.

    Parameters
    ----------
    result : Result
        Its ``problem`` has the stacking's ``phase_*`` attributes.

    Returns
    -------
    list of PhaseView
        Empty for a result of a single problem.
    """
    problem = result.problem
    names = getattr(problem, "phase_names", None)
    if names is None:
        return []
    states, controls = np.asarray(problem.phase_states), np.asarray(problem.phase_controls)
    fixed, index = np.asarray(problem.phase_durations), np.asarray(problem.phase_duration_index)
    views, start = [], 0.0
    tau, tau_fine = np.asarray(result.t), np.asarray(result.simulation.t_fine)
    N = tau.size - 1
    # (a result saved before phases had grids of their own: they shared the stacked one)
    intervals = np.asarray(getattr(problem, "phase_intervals", np.full(len(names), N)))
    fractions = getattr(problem, "phase_fractions", None)
    for i, name in enumerate(names):
        duration = float(result.parameters[index[i]]) if index[i] >= 0 else float(fixed[i])
        x_part, u_part = slice(int(states[i]), int(states[i + 1])), slice(int(controls[i]), int(controls[i + 1]))
        prefix = f"{name}."
        own = tau if fractions is None else np.asarray(fractions[i])  # its fractions on the stacked nodes
        end = int(intervals[i])
        fine = tau_fine <= tau[end] * (1.0 + 1e-12)
        views.append(PhaseView(
            name=str(name), start=start, duration=duration, t=start + own[: end + 1] * duration,
            x=result.x[: end + 1, x_part], u=result.u[:end, u_part],
            t_fine=start + np.interp(tau_fine[fine], tau, own) * duration,
            x_fine=result.simulation.x_fine[fine, x_part],
            state_names=tuple(n.removeprefix(prefix) for n in problem.state_names[x_part]),
            control_names=tuple(n.removeprefix(prefix) for n in problem.control_names[u_part]),
            state_units=tuple(problem.state_units[x_part]), control_units=tuple(problem.control_units[u_part])))
        start += duration
    return views
