"""The checks :class:`~seqcvx.Problem` makes of the user's functions once, when it is built, on a probe batch.

The probe batch has ``max(n_x, n_u, n_p) + 1`` rows, each ``x0`` with the default controls and parameters:
more rows than any input has entries, so that a function written for one state (``x[0]`` meaning the first
state rather than the first column) cannot pass by chance.  A failure gets a note that gives the shapes of the
call and of the result expected; a function that works on one state but not on the batch is named as not
vectorised.  The path constraints' probe also gives their number and their default scales.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import DynamicsError, ProblemDefinitionError
from .return_checks import check_path_values
from .validation import labels, vector

if TYPE_CHECKING:
    from .problem import Problem

__all__ = ["probe_batch", "check_dynamics", "path_constraint_count", "path_scale_in_use"]


def probe_batch(problem: Problem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The probe batch: ``K = max(n_x, n_u, n_p) + 1`` rows at ``x0`` with the default controls and parameters.

    Parameters
    ----------
    problem : Problem
        Its ``x0``, default controls and default parameters are repeated.

    Returns
    -------
    x : ndarray, shape (K, n_x)
    u : ndarray, shape (K, n_u)
    p : ndarray, shape (K, n_p)
    """
    K = max(problem.n_x, problem.n_u, problem.n_p) + 1
    return (np.tile(problem.x0, (K, 1)), problem.default_controls()[:1].repeat(K, axis=0),
            np.tile(problem.default_parameters(), (K, 1)))


def check_dynamics(problem: Problem) -> None:
    """Call the dynamics (and the Jacobians, or their complex step) once on the probe batch to check them.

    Parameters
    ----------
    problem : Problem
        Its ``f`` and ``jac`` are called, checked.

    Raises
    ------
    DynamicsError
        If a call fails but the same function works on one state: it is not vectorised (chained to the failure).
    Exception
        Any other failure of the user's function as it was raised, with a note giving the shapes of the call and
        of the result expected.
    """
    x, u, p = probe_batch(problem)
    K, sizes = x.shape[0], _input_sizes(problem)
    label = "jacobians" if problem.jacobians is not None else "dynamics (complex step)"
    matrices = " and ".join(f"{name} of shape {(K, problem.n_x, size)}"
                            for name, size in zip("ABC"[: len(sizes)], sizes, strict=True))
    inputs = _batch_inputs(problem, K)
    for name, check, expected in (("dynamics", problem.f, f"shape {x.shape}"), (label, problem.jac, matrices)):
        try:
            check(x, u, p)
        except Exception as exc:
            single = _on_one_state(problem, name)
            if single:
                one = ", ".join(f"{v} of shape ({size},)" for v, size in zip("xup"[: len(sizes)], sizes,
                                                                              strict=True))
                raise DynamicsError(
                    f"'{name}' is not vectorised: on one state ({one}) it returns {single}, but on a batch "
                    f"of {K} ({inputs}, one evaluation per row) it failed ({type(exc).__name__}: "
                    f"{str(exc).rstrip('.')}). It must return {expected}: index the columns (x[:, 0], "
                    f"not x[0]) so that each row of x gives one row of the result (np.stack([...], axis=1) "
                    f"builds it).") from exc
            exc.add_note(f"seqcvx: raised while Problem() checked '{name}' on a batch of {K}: {inputs} (each "
                         f"row x0 and the default controls), expecting {expected}")
            raise


def path_constraint_count(problem: Problem) -> int:
    """Call ``path_constraints`` once on the probe batch, check what it returns and count its components.

    Parameters
    ----------
    problem : Problem
        Its ``path_constraints`` is called (the default names ``g[j]`` are used in the messages).

    Returns
    -------
    int
        n_g, the number of path constraints (the columns of the result).

    Raises
    ------
    DynamicsError
        If the result is not of shape ``(K, n_g)``, ``n_g >= 1``, or has a non-finite entry.
    """
    x, u, p = probe_batch(problem)
    K = x.shape[0]
    try:
        g = np.asarray(problem.path_constraints(*problem._arguments(x, u, p)))
    except Exception as exc:
        exc.add_note(f"seqcvx: raised while Problem() checked 'path_constraints' on a batch of {K}: "
                     f"{_batch_inputs(problem, K)} (each row x0 and the default controls), expecting shape ({K}, n_g)")
        raise
    if g.ndim != 2 or g.shape[0] != K or g.shape[1] < 1:
        raise DynamicsError(
            f"'path_constraints' returned shape {g.shape} for x of shape {x.shape}; expected ({K}, n_g): one "
            "row per evaluation, one column per constraint (for a single constraint return g[:, None]).")
    n_g = g.shape[1]
    check_path_values(g, K, n_g, labels(None, "path_names", n_g, "g"))
    return n_g


def path_scale_in_use(problem: Problem, value: Any) -> np.ndarray:
    """The path constraints' scales: ``value`` validated, or the largest change of each ``g_j`` per scaled unit.

    The derivatives of the path constraints are checked on the probe batch either way (by
    :meth:`~seqcvx.Problem.path_jac`); by default each scale is the largest of ``|dg_j/dz_i| * z_scale_i`` over
    the states, controls and parameters ``z`` there (1 where that is 0).

    Parameters
    ----------
    problem : Problem
        With its ``n_g``, ``path_names`` and the scales of the states, controls and parameters set.
    value : array_like or None
        The given ``path_scale``, shape (n_g,); None for the default.

    Returns
    -------
    ndarray, shape (n_g,)

    Raises
    ------
    ProblemDefinitionError
        If ``value`` is not a vector of n_g finite positive numbers.
    """
    derivatives = problem.path_jac(*probe_batch(problem)) if problem.n_g else ()
    if value is not None:
        result = vector(value, "path_scale", problem.n_g)
        if not np.all(np.isfinite(result) & (result > 0)):
            raise ProblemDefinitionError(f"'path_scale' must be finite and positive, got {result}.")
        return result
    if not problem.n_g:
        return np.zeros(0)
    scales = (problem.x_scale, problem.u_scale, problem.p_scale)
    change = np.max([np.max(np.abs(G * s[None, None, :]), axis=(0, 2), initial=0.0)
                     for G, s in zip(derivatives, scales, strict=False)], axis=0)
    return np.where(change > 0, change, 1.0)


def _input_sizes(problem: Problem) -> list[int]:
    """The widths of the user's functions' inputs: n_x, n_u and, with parameters, n_p."""
    return [problem.n_x, problem.n_u] + ([problem.n_p] if problem.n_p else [])


def _batch_inputs(problem: Problem, K: int) -> str:
    """The user's functions' inputs on a batch of ``K`` rows, as text: ``x of shape (K, n_x), u of ...``."""
    sizes = _input_sizes(problem)
    return ", ".join(f"{v} of shape {(K, size)}" for v, size in zip("xup"[: len(sizes)], sizes, strict=True))


def _on_one_state(problem: Problem, name: str) -> str:
    """The shapes the user's ``name`` ("dynamics" or "jacobians") returns on one state (``x0``, shape
    (n_x,)) if they are what one row should give, as text; else an empty string."""
    function = {"dynamics": problem.dynamics, "jacobians": problem.jacobians}.get(name)
    sizes = _input_sizes(problem)
    titles, expected = (("shape ",), [(problem.n_x,)]) if name == "dynamics" else \
        ([f"{m} of shape " for m in "ABC"[: len(sizes)]], [(problem.n_x, size) for size in sizes])
    try:
        value = function(*problem._arguments(problem.x0.copy(), problem.default_controls()[0],
                                             problem.default_parameters()))
        shapes = [np.shape(value)] if name == "dynamics" else [np.shape(m) for m in value]
    except Exception:  # noqa: BLE001 - it fails on one state too (or is absent): not a vectorisation problem
        return ""
    if shapes != expected:
        return ""
    return " and ".join(f"{title}{shape}" for title, shape in zip(titles, shapes, strict=True))
