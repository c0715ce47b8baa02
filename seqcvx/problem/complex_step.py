"""Derivatives of the user's vectorised functions by complex step, with checks that name the culprit.

A function ``h(a, b, ...)`` of row-stacked inputs (each of shape ``(K, n_i)``) returning
``(K, n_out)`` is evaluated once on ``n * K`` rows, each with one input component moved
by ``i * 1e-30``; the imaginary parts give every partial derivative to machine precision
(no subtractive cancellation), provided the function is analytic and written with
complex-safe numpy arithmetic.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ..errors import DynamicsError

__all__ = ["COMPLEX_STEP", "complex_step_jacobians", "complex_step_value_and_jacobians"]

#: The imaginary step of complex-step differentiation.
COMPLEX_STEP = 1e-30


def complex_step_jacobians(
    function: Callable[..., np.ndarray],
    inputs: Sequence[np.ndarray],
    *,
    label: str,
    output_names: Sequence[str],
    checked: bool = True,
) -> list[np.ndarray]:
    """Partial derivatives of ``function(*inputs)`` with respect to each input, by complex step.

    Parameters
    ----------
    function : callable
        ``function(*inputs) -> (K, n_out)``, vectorised over rows, complex-safe.
    inputs : sequence of ndarray
        The points, each of shape ``(K, n_i)`` (``n_i`` may be 0).
    label : str
        The user's name of the function (``"dynamics"``, ``"path_constraints"``), for messages.
    output_names : sequence of str
        How messages name each of the ``n_out`` outputs (``"state 0 (i)"``, ...).
    checked : bool
        Check that the function accepts complex input, keeps the imaginary part and stays
        finite (False: the caller checks what it computes from the result).

    Returns
    -------
    list of ndarray
        One array per input, of shape ``(K, n_out, n_i)``.

    Raises
    ------
    DynamicsError
        When ``checked`` and the function rejects complex input, drops the imaginary part
        or returns a non-finite value (the message names the row of the batch).
    """
    return complex_step_value_and_jacobians(function, inputs, label=label, output_names=output_names,
                                            checked=checked)[1]


def complex_step_value_and_jacobians(
    function: Callable[..., np.ndarray],
    inputs: Sequence[np.ndarray],
    *,
    label: str,
    output_names: Sequence[str],
    checked: bool = True,
) -> tuple[np.ndarray, list[np.ndarray]]:
    """``function(*inputs)`` and its partial derivatives from the same complex-step evaluation.

    The real part of the evaluation moved by ``i * 1e-30`` along the first input component is
    the value itself (its error is of order ``1e-60`` relative): no separate real evaluation.

    Parameters
    ----------
    function : callable
        ``function(*inputs) -> (K, n_out)``, vectorised over rows, complex-safe.
    inputs : sequence of ndarray
        The points, each of shape ``(K, n_i)`` (``n_i`` may be 0; their sum must not).
    label : str
        The user's name of the function, for messages.
    output_names : sequence of str
        How messages name each of the ``n_out`` outputs.
    checked : bool
        As for :func:`complex_step_jacobians`.

    Returns
    -------
    value : ndarray, shape (K, n_out)
    jacobians : list of ndarray
        One array per input, of shape ``(K, n_out, n_i)``.
    """
    bounds = np.cumsum([0] + [a.shape[1] for a in inputs]).tolist()  # input i: columns bounds[i]:bounds[i+1]
    K, n = inputs[0].shape[0], bounds[-1]
    z = np.concatenate(inputs, axis=1)
    # Row block j of zc is the batch with column j moved by i * COMPLEX_STEP.
    zc = np.repeat(z[None].astype(complex), n, axis=0)
    zc[np.arange(n), :, np.arange(n)] += 1j * COMPLEX_STEP
    zc = zc.reshape(n * K, n)
    parts = [zc[:, start:stop] for start, stop in zip(bounds[:-1], bounds[1:], strict=True)]
    if checked:
        out = _checked_values(function, parts, z, label, output_names, K)
    else:
        out = np.asarray(function(*parts))
    out = out.reshape(n, K, -1)
    d = np.ascontiguousarray((out.imag * (1.0 / COMPLEX_STEP)).transpose(1, 2, 0))
    return out[0].real, [d[:, :, start:stop] for start, stop in zip(bounds[:-1], bounds[1:], strict=True)]


def _checked_values(function: Callable[..., np.ndarray], parts: list[np.ndarray], z: np.ndarray, label: str,
                    output_names: Sequence[str], K: int) -> np.ndarray:
    """``function(*parts)`` at the perturbed points, checked: complex input accepted, the imaginary
    part kept, every value finite (naming the row ``k`` of the unperturbed batch ``z``)."""
    try:
        out = np.asarray(function(*parts))
    except TypeError as exc:
        raise DynamicsError(
            f"complex-step differentiation failed: '{label}' must accept complex arrays "
            f"(numpy arithmetic only), or give its Jacobians.") from exc
    if not np.iscomplexobj(out):
        raise DynamicsError(
            f"complex-step differentiation failed: '{label}' dropped the imaginary part "
            "(avoid float(), .astype(float), np.abs and np.maximum); give its Jacobians instead.")
    bad = ~np.isfinite(out)
    if bad.any():
        row, j = np.argwhere(bad.reshape(out.shape[0], -1))[0]
        k = row % K
        raise DynamicsError(
            f"'{label}' returned {np.real(out.reshape(out.shape[0], -1)[row, j])} for {output_names[j]} "
            f"during complex-step differentiation at row {k} of the batch "
            f"(inputs {np.array2string(z[k], precision=6)}).")
    return out
