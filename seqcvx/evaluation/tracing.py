"""The user's dynamics and path constraints traced into CasADi expressions, once per problem.

The user's functions are written for numpy batches: ``f(x, u)`` on arrays of shape ``(K, n_x)`` and
``(K, n_u)``.  Called once on numpy *object* arrays of one row whose entries are CasADi ``SX``
scalars, most such code returns the symbolic expressions unchanged: numpy's ufuncs call the
entries' own ``sin``, ``exp`` or ``sqrt``, and indexing, arithmetic and ``np.stack`` work as they
are.  What does not trace — ``np.where`` or ``np.maximum`` on a symbol, writing a symbol into a
float array made by ``np.zeros((K, n))``, ``float()`` of a symbol, a branch on a symbol's value — raises
:class:`TracingError`, whose message says where, and the caller falls back to numpy.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import TracingError

__all__ = ["Traced", "trace"]


@dataclass(frozen=True)
class Traced:
    """The problem's functions as CasADi expressions of its symbols.

    Attributes
    ----------
    x, u, p : casadi.SX, shapes (n_x, 1), (n_u, 1), (n_p, 1)
        The symbols of the state, the control and the parameters (``p`` empty without parameters).
    f : casadi.SX, shape (n_x, 1)
        ``dx/dt = f(x, u, p)`` in physical time.
    g : casadi.SX, shape (n_g, 1)
        The path constraints ``g(x, u, p)`` (feasible where ``<= 0``; empty without them).
    """

    x: Any
    u: Any
    p: Any
    f: Any
    g: Any


def _entries(symbol: Any, count: int) -> np.ndarray:
    """One row of a batch, shape (1, count), whose entries are the scalar parts of ``symbol``."""
    row = np.empty((1, count), dtype=object)
    for i in range(count):
        row[0, i] = symbol[i]
    return row


def _expression(function: Callable[..., Any], label: str, arguments: tuple[np.ndarray, ...], count: int) -> Any:
    """What ``function`` returns on the one-row symbolic batch ``arguments``, as a column of ``count`` entries."""
    import casadi

    try:
        with np.errstate(all="ignore"):
            value = np.asarray(function(*arguments), dtype=object)
    except Exception as exc:  # noqa: BLE001 - any failure on symbols means: evaluate with numpy
        raise TracingError(f"{label!r} raised {type(exc).__name__} on CasADi symbols: {exc}") from exc
    if value.size != count or value.ndim not in (1, 2) or (value.ndim == 2 and value.shape[0] != 1):
        raise TracingError(f"{label!r} returned shape {value.shape} on a batch of one row of CasADi symbols, "
                           f"not (1, {count})")
    entries = []
    for entry in value.reshape(-1):
        if isinstance(entry, casadi.SX):
            if entry.numel() != 1:
                raise TracingError(f"{label!r} returned an entry of shape {entry.shape} on CasADi symbols")
            entries.append(entry)
        elif isinstance(entry, (int, float, np.integer, np.floating)) and np.isfinite(entry):
            entries.append(casadi.SX(float(entry)))  # a constant entry (a derivative that is identically 0)
        else:
            raise TracingError(f"{label!r} returned an entry of type {type(entry).__name__} on CasADi symbols")
    return casadi.vertcat(*entries) if entries else casadi.SX(0, 1)


def trace(problem: Any) -> Traced:
    """Trace the dynamics (and the path constraints) of ``problem`` into CasADi expressions.

    Parameters
    ----------
    problem : Problem
        Supplies ``dynamics``, ``path_constraints`` and the sizes ``n_x``, ``n_u``, ``n_p``, ``n_g``.

    Returns
    -------
    Traced

    Raises
    ------
    TracingError
        If either function does not return expressions of the symbols (the message says which and why).
    """
    import casadi

    x, u, p = (casadi.SX.sym(name, size) for name, size in (("x", problem.n_x), ("u", problem.n_u),
                                                            ("p", problem.n_p)))
    arguments = (_entries(x, problem.n_x), _entries(u, problem.n_u))
    if problem.n_p:
        arguments += (_entries(p, problem.n_p),)
    f = _expression(problem.dynamics, "dynamics", arguments, problem.n_x)
    g = (_expression(problem.path_constraints, "path_constraints", arguments, problem.n_g) if problem.n_g
         else casadi.SX(0, 1))
    return Traced(x=x, u=u, p=p, f=f, g=g)
