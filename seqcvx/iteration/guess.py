"""Initial guesses: the forms :func:`~seqcvx.solve` accepts, validated and completed into a reference.

A guess may be

- ``None``: the problem's ``initial_guess``, else the defaults (controls and parameters at the
  middle of their bounds, the final time at the middle of its bounds);
- controls of shape ``(N, n_u)``;
- a pair ``(x, u)`` of node states ``(N + 1, n_x)`` (``x[0] == x0``) and controls;
- a dict with any of the keys ``"x"``, ``"u"``, ``"final_time"``, ``"parameters"`` (``"x"`` needs
  ``"u"``);
- a previous :class:`~seqcvx.Result` (its states, controls, final time and parameters): a warm start.

Every part of the guess is checked before anything is simulated (a :class:`~seqcvx.ProblemDefinitionError`
naming the part); missing states then follow by forward simulation of the transcription's flow from ``x0``
(an exception the user's dynamics raise there carries the note :data:`ROLLOUT_NOTE`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import ProblemDefinitionError
from ..problem.clock import with_clock
from ..problem.problem import Problem
from ..transcription.discretize import Discretization
from ..transcription.flow_model import FlowModel
from ..transcription.shooting import node_states
from ..transcription.simulate import check_controls, check_final_time, check_parameters

__all__ = ["GUESS_KEYS", "ROLLOUT_NOTE", "initial_reference", "clocked_guess"]

#: The keys a dict guess may have.
GUESS_KEYS = ("x", "u", "final_time", "parameters")
#: The note an exception raised while the guess's states are simulated carries.
ROLLOUT_NOTE = "seqcvx: raised while simulating the initial guess"


def _as_dict(guess: Any) -> dict[str, Any]:
    """Any accepted form of guess as a dict with keys from :data:`GUESS_KEYS`."""
    if guess is None:
        return {}
    if isinstance(guess, dict):
        unknown = sorted(set(guess) - set(GUESS_KEYS))
        if unknown:
            raise ProblemDefinitionError(f"'initial_guess' has unknown keys {unknown}; known: {list(GUESS_KEYS)}.")
        if "x" in guess and "u" not in guess:
            raise ProblemDefinitionError("'initial_guess' with states 'x' needs the controls 'u' too.")
        return dict(guess)
    if all(hasattr(guess, name) for name in ("x", "u", "final_time", "parameters")):  # a Result
        return {"x": guess.x, "u": guess.u, "final_time": guess.final_time, "parameters": guess.parameters}
    if isinstance(guess, tuple) and len(guess) == 2:
        return {"x": guess[0], "u": guess[1]}
    return {"u": guess}


def clocked_guess(problem: Problem, guess: Any) -> Any:
    """A guess for a time-varying ``problem`` (any accepted form, its states the user's ``n_x``) as one for its
    clocked problem (:mod:`seqcvx.problem.clock`): states given get the clock (the node times) as a last column.

    Parameters
    ----------
    problem : Problem
        A problem with ``time_varying=True``.
    guess : array_like, pair, dict, Result or None
        As :func:`~seqcvx.solve` takes it (None: the problem's own ``initial_guess``).

    Returns
    -------
    array_like, dict or None
    """
    guess = problem.initial_guess if guess is None else guess
    values = _as_dict(guess)
    if "x" not in values:
        return guess
    final_time = values.get("final_time")
    T = problem.default_final_time() if final_time is None else float(final_time)
    x = np.asarray(values["x"], dtype=float)
    if x.shape == (problem.N + 1, problem.n_x):
        values["x"] = with_clock(x, problem.node_times(T))
    return values


def _labels(guess: Any) -> dict[str, str]:
    """How messages name each part of ``guess``: ``initial_guess[0]`` of a pair, ``initial_guess['x']`` of a
    dict, ``initial_guess.x`` of a Result, ``initial_guess`` for controls alone."""
    if isinstance(guess, tuple) and len(guess) == 2:
        return {"x": "initial_guess[0]", "u": "initial_guess[1]", "final_time": "initial_guess",
                "parameters": "initial_guess"}
    if isinstance(guess, dict):
        return {key: f"initial_guess[{key!r}]" for key in GUESS_KEYS}
    if guess is not None and hasattr(guess, "final_time"):
        return {key: f"initial_guess.{key}" for key in GUESS_KEYS}
    return dict.fromkeys(GUESS_KEYS, "initial_guess")


def initial_reference(problem: Problem, model: FlowModel,
                      guess: Any) -> tuple[np.ndarray, np.ndarray, Discretization | None]:
    """The node states and extended controls of the first reference.

    Parameters
    ----------
    problem : Problem
        The problem to be solved (its x0, bounds, defaults and sizes).
    model : FlowModel
        The problem's dynamics on extended controls.
    guess : any of the forms in the module docstring
        ``None`` takes ``problem.initial_guess``.

    Returns
    -------
    x : ndarray, shape (N + 1, n_x)
    w : ndarray, shape (N, n_w)
    linear : Discretization or None
        The variational linearisation about ``(x, w)`` where the states' rollout made one.

    Raises
    ------
    ProblemDefinitionError
        For a guess of the wrong shape, with a non-finite entry, not starting at ``x0``, or with
        parameters or a final time outside their bounds; raised before anything is simulated.
    """
    if guess is None:
        guess = problem.initial_guess
    values = _as_dict(guess)
    label = _labels(guess)
    u = problem.default_controls() if "u" not in values else check_controls(problem, values["u"], label["u"])
    p = check_parameters(problem, values.get("parameters"), label["parameters"], within_bounds=True)
    T = problem.default_final_time() if values.get("final_time") is None else \
        check_final_time(problem, values["final_time"], label["final_time"], within_bounds=True)
    w = model.controls(u, p, T)
    if "x" in values:
        return _checked_states(problem, values["x"], label["x"]), w, None
    try:
        x, linear = node_states(model, w)
    except Exception as exc:
        exc.add_note(ROLLOUT_NOTE)
        raise
    return x, w, linear


def _checked_states(problem: Problem, x: Any, label: str) -> np.ndarray:
    """The guess's node states ``x`` (N + 1, n_x) as a new float array, checked: shape, finite, ``x[0] == x0``
    (where it is fixed)."""
    x = np.array(x, dtype=float)
    if x.shape != (problem.N + 1, problem.n_x):
        raise ProblemDefinitionError(f"'{label}' must have shape ({problem.N + 1}, {problem.n_x}), got {x.shape}.")
    if not np.all(np.isfinite(x)):
        raise ProblemDefinitionError(f"'{label}' must be finite.")
    differs = np.flatnonzero(~np.isclose(x[0], problem.x0) & ~problem.free_start)
    if differs.size:
        components = "; ".join(f"state {j} ({problem.state_names[j]!r}) is {x[0, j]:.6g} instead of "
                               f"{problem.x0[j]:.6g}" for j in differs)
        raise ProblemDefinitionError(f"'{label}[0]' must equal x0 = {problem.x0.tolist()} (the states at the first "
                                     f"node are fixed): {components}.")
    return x
