"""The checks of what the user's dynamics, Jacobians and path constraints return on each call.

:meth:`~seqcvx.Problem.f`, :meth:`~seqcvx.Problem.jac`, :meth:`~seqcvx.Problem.path` and
:meth:`~seqcvx.Problem.path_jac` call the user's functions and pass what comes back through these: the
values as arrays, their shapes and finiteness checked (when asked), or a
:class:`~seqcvx.DynamicsError` that names the function, the entry and the row of the batch.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..errors import DynamicsError, NonFiniteError

__all__ = ["checked_dynamics", "checked_jacobians", "check_path_values"]


def checked_dynamics(value: Any, x: np.ndarray, u: np.ndarray, state_names: Sequence[str],
                     checked: bool) -> np.ndarray:
    """What ``dynamics`` returned on the batch ``(x, u)``, as an array, its shape and finiteness checked.

    Parameters
    ----------
    value : array_like
        What ``dynamics`` returned; shape (K, n_x) expected.
    x : ndarray, shape (K, n_x)
        The states it was called on (the expected shape, and the message's row).
    u : ndarray, shape (K, n_u)
        The controls it was called on (for the message).
    state_names : sequence of str
        The names of the n_x states (for the message).
    checked : bool
        Check the shape and the finiteness (False: only made an array; the caller checks what it
        computes from it).

    Returns
    -------
    ndarray, shape (K, n_x)
        ``value`` as an array (complex values are kept, and not checked for finiteness).

    Raises
    ------
    DynamicsError
        If ``value`` cannot be made one array, or (``checked``) has the wrong shape or a non-finite entry.
    """
    try:
        dx = np.asarray(value)
    except ValueError as exc:  # a list of entries of different shapes
        shapes = [np.shape(item) for item in value] if isinstance(value, (list, tuple)) else "?"
        raise DynamicsError(
            f"'dynamics' returned a {type(value).__name__} numpy cannot make into one array of shape "
            f"{x.shape} (entries of shapes {shapes}): every entry must hold one value per row of x, "
            f"e.g. np.zeros(len(x)) rather than 0.0.") from exc
    if not checked:
        return dx
    if dx.shape != x.shape:
        raise DynamicsError(
            f"'dynamics' returned shape {dx.shape} for x of shape {x.shape}; "
            f"expected {x.shape} (vectorised over the leading axis).")
    if not np.iscomplexobj(dx):
        bad = ~np.isfinite(dx)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise NonFiniteError(
                f"'dynamics' returned {dx[k, j]} for state {j} ({state_names[j]!r}) "
                f"at row {k} of the batch (x={x[k]}, u={u[k]}).")
    return dx


def checked_jacobians(values: Any, label: str, names: Sequence[str], shapes: Sequence[tuple[int, ...]],
                      checked: bool) -> tuple[np.ndarray, ...]:
    """The user's Jacobians as float arrays, their count, shapes and finiteness checked when ``checked``.

    Parameters
    ----------
    values : sequence of array_like
        What ``jacobians`` or ``path_jacobians`` returned: one array per input.
    label : str
        The function's name, ``"jacobians"`` or ``"path_jacobians"`` (for the message).
    names : sequence of str
        The arrays' names, e.g. ``("A", "B")`` or ``("G_x", "G_u", "G_p")``.
    shapes : sequence of tuple of int
        The expected shape of each array, e.g. ``(K, n_x, n_x)`` and ``(K, n_x, n_u)``.
    checked : bool
        Check the count, shapes and finiteness (False: only made float arrays).

    Returns
    -------
    tuple of ndarray
        The arrays, of the shapes ``shapes`` when checked.

    Raises
    ------
    DynamicsError
        If ``values`` is not a sequence of arrays, or (``checked``) holds too few or too many, one of
        the wrong shape or a non-finite entry.
    """
    try:
        matrices = tuple(np.asarray(m, dtype=float) for m in values)
    except TypeError:
        raise DynamicsError(f"'{label}' must return a tuple ({', '.join(names)}).") from None
    if not checked:
        return matrices
    if len(matrices) != len(names):
        raise DynamicsError(f"'{label}' returned {len(matrices)} arrays; expected {len(names)}: "
                            f"({', '.join(names)}).")
    for name, matrix, shape in zip(names, matrices, shapes, strict=True):
        if matrix.shape != shape:
            raise DynamicsError(f"'{label}' returned {name} of shape {matrix.shape}; expected {shape}.")
        if not np.all(np.isfinite(matrix)):
            raise NonFiniteError(f"'{label}' returned a non-finite entry in {name}.")
    return matrices


def check_path_values(g: np.ndarray, K: int, n_g: int, names: Sequence[str]) -> None:
    """Raise :class:`~seqcvx.DynamicsError` unless ``g`` has shape ``(K, n_g)`` and (if real) finite entries.

    Parameters
    ----------
    g : ndarray
        What ``path_constraints`` returned on a batch of ``K`` rows.
    K : int
        The number of rows of the batch.
    n_g : int
        The number of path constraints.
    names : sequence of str
        The constraints' names (for the message).

    Raises
    ------
    DynamicsError
        If ``g`` has the wrong shape or a non-finite real entry.
    """
    if g.shape != (K, n_g):
        raise DynamicsError(f"'path_constraints' returned shape {g.shape}; expected ({K}, {n_g}) "
                            "(one row per evaluation, one column per constraint).")
    if not np.iscomplexobj(g):
        bad = ~np.isfinite(g)
        if bad.any():
            k, j = np.argwhere(bad)[0]
            raise NonFiniteError(f"'path_constraints' returned {g[k, j]} for constraint {j} ({names[j]!r}) "
                                f"at row {k} of the batch.")
