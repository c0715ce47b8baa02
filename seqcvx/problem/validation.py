"""Validation of the arguments of a :class:`~seqcvx.Problem`: vectors, bounds, scales, labels, counts.

Every function returns the validated value or raises :class:`~seqcvx.ProblemDefinitionError`
with a message that names the argument and says what was expected.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..errors import ProblemDefinitionError

__all__ = ["vector", "bounds", "scale", "labels", "count", "substep_count", "horizon", "grid"]


def vector(value: Any, name: str, size: int) -> np.ndarray:
    """``value`` as a float vector of length ``size`` (a scalar is repeated).

    Parameters
    ----------
    value : array_like
        The vector, shape ``(size,)``, or a scalar.
    name : str
        The argument's name, for the message.
    size : int
        The expected length.

    Returns
    -------
    ndarray, shape (size,)
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ProblemDefinitionError(f"'{name}' must be a vector of {size} numbers, got {value!r}.") from None
    if array.ndim == 0:
        array = np.full(size, float(array))
    if array.shape != (size,):
        raise ProblemDefinitionError(f"'{name}' must have shape ({size},), got {array.shape}.")
    return array


def bounds(value: Any, name: str, size: int) -> tuple[np.ndarray, np.ndarray]:
    """A ``(lower, upper)`` pair of vectors; ``None`` means unbounded.

    Parameters
    ----------
    value : pair of array_like or None
        Lower and upper bounds, each of shape ``(size,)`` (or a scalar); ``-inf``/``inf`` for none.
    name : str
        The argument's name, for the message.
    size : int
        The number of bounded quantities.

    Returns
    -------
    lower, upper : ndarray, shape (size,)
    """
    if value is None:
        return np.full(size, -np.inf), np.full(size, np.inf)
    try:
        lower, upper = value
    except (TypeError, ValueError):
        raise ProblemDefinitionError(f"'{name}' must be a pair (lower, upper).") from None
    lower = vector(lower, f"{name}[0]", size)
    upper = vector(upper, f"{name}[1]", size)
    if np.any(np.isnan(lower)) or np.any(np.isnan(upper)):
        raise ProblemDefinitionError(f"'{name}' must not contain NaN (use -inf/inf for no bound).")
    bad = np.flatnonzero(lower > upper)
    if bad.size:
        j = bad[0]
        raise ProblemDefinitionError(f"'{name}' has lower > upper at index {j}: {lower[j]} > {upper[j]}.")
    return lower, upper


def scale(value: Any, name: str, limits: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """A positive scale vector; by default the largest finite bound magnitude, else 1.

    Parameters
    ----------
    value : array_like or None
        Typical magnitudes, shape ``(n,)``; None for the default.
    name : str
        The argument's name, for the message.
    limits : (ndarray, ndarray)
        The validated bounds of the same quantities, shapes ``(n,)``.

    Returns
    -------
    ndarray, shape (n,)
    """
    lower, upper = limits
    if value is None:
        magnitude = np.fmax(np.where(np.isfinite(lower), np.abs(lower), 0.0),
                            np.where(np.isfinite(upper), np.abs(upper), 0.0))
        return np.where(magnitude > 0, magnitude, 1.0)
    result = vector(value, name, lower.size)
    if not np.all(np.isfinite(result) & (result > 0)):
        raise ProblemDefinitionError(f"'{name}' must be finite and positive, got {result}.")
    return result


def substep_count(value: Any) -> int:
    """The Runge-Kutta 4 steps per interval: an even integer >= 2.

    Parameters
    ----------
    value : int
        The given count.

    Returns
    -------
    int
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 2 or value % 2:
        raise ProblemDefinitionError(f"'substeps' must be an even integer >= 2, got {value!r}.")
    return int(value)


def labels(value: Sequence[str] | None, name: str, size: int, stem: str | None) -> tuple[str, ...]:
    """``size`` labels, defaulting to ``stem[0], stem[1], ...`` (or empty strings without a stem).

    The brackets keep a default name from reading as another one: ``x[0]`` is the first state,
    never the initial state ``x0``.

    Parameters
    ----------
    value : sequence of str or None
        The labels.
    name : str
        The argument's name, for the message.
    size : int
        The number of labels expected.
    stem : str or None
        The stem of the default labels; None for empty ones.

    Returns
    -------
    tuple of str
    """
    if value is None:
        return tuple("" if stem is None else f"{stem}[{j}]" for j in range(size))
    result = tuple(str(v) for v in value)
    if len(result) != size:
        raise ProblemDefinitionError(f"'{name}' must have {size} entries, got {len(result)}.")
    return result


def count(value: Any, name: str, minimum: int) -> int:
    """``value`` as an integer >= ``minimum`` (not a bool).

    Parameters
    ----------
    value : int
        The count.
    name : str
        The argument's name, for the message.
    minimum : int
        The least accepted value.

    Returns
    -------
    int
    """
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ProblemDefinitionError(f"'{name}' must be an integer >= {minimum}, got {value!r}.")
    return int(value)


def horizon(value: Any) -> tuple[float, float, bool]:
    """The horizon: a duration T, or a pair ``(T_min, T_max)`` that makes the final time free.

    Parameters
    ----------
    value : float or pair of float
        ``T > 0``, or ``0 < T_min <= T_max``, all finite [s].

    Returns
    -------
    T_min, T_max : float
        The final time's bounds (equal for a fixed horizon).
    free : bool
        Whether a pair was given.
    """
    if isinstance(value, (tuple, list, np.ndarray)) and np.ndim(value) == 1:
        if len(value) != 2:
            raise ProblemDefinitionError(
                f"'horizon' must be a duration T or a pair (T_min, T_max), got {len(value)} values.")
        low, high = (_duration(v, f"horizon[{j}]") for j, v in enumerate(value))
        if low > high:
            raise ProblemDefinitionError(f"'horizon' must satisfy T_min <= T_max, got ({low}, {high}).")
        return low, high, True
    T = _duration(value, "horizon")
    return T, T, False


def _duration(value: Any, name: str) -> float:
    try:
        result = float(value)
    except (TypeError, ValueError):
        raise ProblemDefinitionError(f"'{name}' must be a number, got {value!r}.") from None
    if not (math.isfinite(result) and result > 0):
        raise ProblemDefinitionError(f"'{name}' must be finite and positive, got {result}.")
    return result


def grid(value: Any, N: int | None) -> tuple[np.ndarray | None, int]:
    """Node fractions of the horizon, ``0 = s_0 < s_1 < ... < s_N = 1``, and the number of intervals.

    Parameters
    ----------
    value : array_like or None
        The fractions, shape ``(N + 1,)``; None for the uniform grid ``s_k = k / N``.
    N : int or None
        The number of intervals given beside them (it must then agree), or None.

    Returns
    -------
    fractions : ndarray, shape (N + 1,), or None
        None for the uniform grid (none given, or one given that is uniform to 1e-15).
    N : int
    """
    if value is None:
        if N is None:
            raise ProblemDefinitionError("'N' (the number of intervals) or 'grid' (the node fractions) is needed.")
        return None, count(N, "N", 1)
    try:
        s = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ProblemDefinitionError(f"'grid' must be a vector of node fractions, got {value!r}.") from None
    if s.ndim != 1 or s.size < 2:
        raise ProblemDefinitionError(f"'grid' must be a vector of at least 2 node fractions, got shape {s.shape}.")
    if N is not None and count(N, "N", 1) != s.size - 1:
        raise ProblemDefinitionError(f"'grid' has {s.size} nodes, so N must be {s.size - 1}, got N = {N}.")
    if not np.all(np.isfinite(s)) or s[0] != 0.0 or s[-1] != 1.0:
        raise ProblemDefinitionError(f"'grid' must run from 0 to 1 (fractions of the horizon), got {s[0]} .. {s[-1]}.")
    step = np.diff(s)
    if np.any(step <= 0.0):
        k = int(np.flatnonzero(step <= 0.0)[0])
        raise ProblemDefinitionError(f"'grid' must increase strictly: s[{k}] = {s[k]} >= s[{k + 1}] = {s[k + 1]}.")
    N = s.size - 1
    if np.max(np.abs(s - np.arange(N + 1) / N)) <= 1e-15:
        return None, N
    return s, N
