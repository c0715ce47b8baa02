"""The default guess of :class:`~seqcvx.Phases`: each phase simulated from where the one before ends."""

from __future__ import annotations

import numpy as np

from ..problem.phases import Phases
from .simulate import simulate

__all__ = ["phase_guess"]


def phase_guess(phases: Phases) -> dict[str, np.ndarray]:
    """The stacked problem's guess: each phase's controls and duration (its ``initial_guess``'s ``"u"`` and
    ``"final_time"``, or its controls alone, where given; else its defaults), its states simulated from the end of
    the phase before (its own fixed start components kept; the first phase from its ``x0``).

    Parameters
    ----------
    phases : Phases
        The phases.

    Returns
    -------
    dict
        ``"x"`` of shape (N + 1, Σ n_x), ``"u"`` of shape (N, Σ n_u) (on grids of their own: each phase's states
        held at its end and its controls at its last after its own intervals, the stretches appended, see
        :mod:`seqcvx.problem.phases`) and, with free durations, ``"parameters"`` (the durations' guesses, by
        default the middles of their bounds).
    """
    N = phases.problem.N
    xs, us, durations = [], [], []
    end: np.ndarray | None = None
    for phase in phases.phases:
        given = phase.initial_guess if isinstance(phase.initial_guess, dict) else \
            ({} if phase.initial_guess is None else {"u": phase.initial_guess})
        u = np.asarray(given.get("u", phase.default_controls()), dtype=float).reshape(phase.N, phase.n_u)
        T = float(given.get("final_time", phase.default_final_time()))
        started = phase if end is None or end.size != phase.n_x else phase.with_initial_state(end)
        x = simulate(started, u, final_time=T if phase.free_final_time else None).x
        xs.append(np.concatenate([x, np.repeat(x[-1:], N - phase.N, axis=0)]))
        us.append(np.concatenate([u, np.repeat(u[-1:], N - phase.N, axis=0)]))
        if phase.free_final_time:
            durations.append(T)
        end = x[-1]
    stretches = phases.problem.phase_stretches
    guess = {"x": np.concatenate(xs, axis=1),
             "u": np.concatenate(us + ([] if stretches is None else [stretches.T]), axis=1)}
    if durations:
        guess["parameters"] = np.array(durations)
    return guess
