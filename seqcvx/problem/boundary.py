"""Nonlinear boundary conditions ``h(x_0, x_N) = 0`` or ``<= 0``: their validation, values and derivatives.

A problem's boundary function ``h(x0, xN)`` (``h(x0, xN, T)`` with a free final time, ``p`` last with
parameters, as the objective takes them) returns a vector of ``n_h`` components, each an equality
(``"eq"``, ``h_j = 0``) or an inequality (``"le"``, ``h_j <= 0``).  The final state, the final time, the
parameters and a free start's components move ``h``; each iteration linearises it about the reference
into elastic rows under the exact L1 penalty, like the path constraints
(:func:`seqcvx.transcription.path.linearise_constraints`): one row for an inequality, two (``h_j <= 0`` and
``-h_j <= 0``) for an equality.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..errors import ProblemDefinitionError

__all__ = ["BoundaryConditions", "KINDS", "COMPLEX_STEP", "JACOBIAN_RTOL", "SCALE_FLOOR"]

#: The kinds of boundary components: ``"eq"`` (``h_j = 0``) and ``"le"`` (``h_j <= 0``).
KINDS = ("eq", "le")
#: Largest relative difference between given boundary Jacobians and complex step at the probe.
JACOBIAN_RTOL = 1e-6
#: A default scale's smallest change: one below it (a component stationary at the probe) gets scale 1.
SCALE_FLOOR = 1e-12
#: The complex step of the boundary function's derivatives, relative to each variable's scale.
COMPLEX_STEP = 1e-30


class BoundaryConditions:
    """The validated boundary conditions of a problem.

    Parameters
    ----------
    function : callable
        ``h(x0, xN[, T][, p]) -> (n_h,)``; ``x0`` and ``xN`` of shape ``(n_x,)``, ``T`` a float, ``p`` of
        shape ``(n_p,)``.  Without ``jacobians`` it must accept complex arguments (complex step).
    kinds : sequence of str or None
        ``"eq"`` or ``"le"`` per component, or one string for all; all ``"eq"`` by default.
    jacobians : callable or None
        ``jacobians(x0, xN[, T][, p]) -> (H_0, H_N[, H_T][, H_p])`` of shapes ``(n_h, n_x)``, ``(n_h, n_x)``,
        ``(n_h,)`` and ``(n_h, n_p)``.
    names : sequence of str or None
        A name per component; ``h[0], h[1], ...`` by default.
    scale : array_like or None
        Typical change of each component, shape ``(n_h,)``; by default from the derivatives at the start.
    x0 : ndarray, shape (n_x,)
        The problem's initial state (also the final state the function is first probed at).
    free_final_time : bool
        Whether ``T`` is passed.
    n_p : int
        Number of parameters (``p`` passed when positive).
    probe : (float, ndarray)
        A final time and parameters to probe the function at (the defaults of the guess).
    scales : (ndarray, float, ndarray)
        The states', final time's and parameters' scales (for the default ``scale``).

    Attributes
    ----------
    n_h : int
        Number of components.
    kinds : tuple of str
        Each component's kind.
    names : tuple of str
        Each component's name.
    scale : ndarray, shape (n_h,)
        The scales in use.
    scale_given : bool
        Whether ``scale`` was given (else it follows the variables' scales, :meth:`rescaled`).
    """

    def __init__(self, function: Callable[..., Any], kinds: str | Sequence[str] | None,
                 jacobians: Callable[..., Any] | None, names: Sequence[str] | None, scale: Any, *,
                 x0: np.ndarray, free_final_time: bool, n_p: int, probe: tuple[float, np.ndarray],
                 scales: tuple[np.ndarray, float, np.ndarray]) -> None:
        for label, given in (("boundary_constraints", function), ("boundary_jacobians", jacobians)):
            if given is not None and not callable(given):
                raise ProblemDefinitionError(f"'{label}' must be callable, got {given!r}.")
        self.function, self.jacobians = function, jacobians
        self.free_final_time, self.n_p, self.n_x = bool(free_final_time), int(n_p), x0.size
        T, p = probe
        try:
            value = self.value(x0, x0, T, p, checked=False)
        except TypeError as error:
            raise ProblemDefinitionError(f"'boundary_constraints' is called as h({self._signature()}) here and "
                                         f"raised: {error}") from error
        if value.ndim != 1 or value.size == 0:
            raise ProblemDefinitionError(
                f"'boundary_constraints' must return a vector of shape (n_h,), got shape {value.shape} "
                f"(called as h({self._signature()}) with x0 and xN of shape ({x0.size},)).")
        self.n_h = value.size
        self._check_finite(value, "boundary_constraints")
        if kinds is None:
            kinds = ("eq",) * self.n_h
        elif isinstance(kinds, str):
            kinds = (kinds,) * self.n_h
        kinds = tuple(kinds)
        if len(kinds) != self.n_h or any(kind not in KINDS for kind in kinds):
            raise ProblemDefinitionError(f"'boundary_kinds' must give {self.n_h} of {KINDS}, one per component "
                                         f"of 'boundary_constraints', got {kinds!r}.")
        self.kinds = kinds
        if names is None:
            names = [f"h[{j}]" for j in range(self.n_h)]
        names = tuple(str(n) for n in names)
        if len(names) != self.n_h:
            raise ProblemDefinitionError(f"'boundary_names' must give {self.n_h} names, got {len(names)}.")
        self.names = names
        self.scale_given = scale is not None
        self._probe = (x0, T, p)
        if jacobians is not None:
            self._compare_given(x0, T, p)
        if scale is None:
            self.scale = self._default_scale(scales)
        else:
            given = np.broadcast_to(np.asarray(scale, dtype=float), (self.n_h,)) if np.ndim(scale) == 0 else \
                np.asarray(scale, dtype=float)
            if given.shape != (self.n_h,) or not np.all(np.isfinite(given)) or np.any(given <= 0.0):
                raise ProblemDefinitionError(f"'boundary_scale' must be {self.n_h} finite positive numbers, "
                                             f"got {scale!r}.")
            self.scale = given.copy()

    def _default_scale(self, scales: tuple[np.ndarray, float, np.ndarray]) -> np.ndarray:
        """The largest change of each component per scaled unit of the final state, time and parameters."""
        x0, T, p = self._probe
        _, H_N, H_T, H_p = self.derivatives(x0, x0, T, p)
        x_scale, T_scale, p_scale = scales
        change = np.max(np.abs(np.concatenate([H_N * x_scale, H_T[:, None] * T_scale, H_p * p_scale], axis=1)),
                        axis=1, initial=0.0)
        # (Below SCALE_FLOOR the change is complex step's rounding at a stationary point, x³ at 0 giving 1e-60.)
        return np.where(change > SCALE_FLOOR, change, 1.0)

    def rescaled(self, scales: tuple[np.ndarray, float, np.ndarray]) -> BoundaryConditions:
        """A copy with its default scales derived anew for other variable scales (given scales kept).

        Parameters
        ----------
        scales : (ndarray, float, ndarray)
            The states', final time's and parameters' scales.

        Returns
        -------
        BoundaryConditions
        """
        copied = copy.copy(self)
        if not self.scale_given:
            copied.scale = self._default_scale(scales)
        return copied

    def _signature(self) -> str:
        return ", ".join(["x0", "xN"] + (["T"] if self.free_final_time else []) + (["p"] if self.n_p else []))

    def _arguments(self, x0: Any, xN: Any, T: Any, p: Any) -> tuple[Any, ...]:
        return (x0, xN) + ((T,) if self.free_final_time else ()) + ((p,) if self.n_p else ())

    def _check_finite(self, value: np.ndarray, label: str) -> None:
        bad = np.flatnonzero(~np.isfinite(value))
        if bad.size:
            raise ProblemDefinitionError(f"'{label}' returned a non-finite value in component {bad[0]}.")

    def value(self, x0: np.ndarray, xN: np.ndarray, T: float, p: np.ndarray, *, checked: bool = True) -> np.ndarray:
        """``h`` at an initial and a final state.

        Parameters
        ----------
        x0, xN : ndarray, shape (n_x,)
            The initial and final states.
        T : float
            The final time (ignored when it is fixed).
        p : ndarray, shape (n_p,)
            The parameters (ignored without them).
        checked : bool
            Check the result's shape.

        Returns
        -------
        ndarray, shape (n_h,)
        """
        value = np.asarray(self.function(*self._arguments(x0, xN, T, p)))
        if checked and value.shape != (self.n_h,):
            raise ProblemDefinitionError(f"'boundary_constraints' returned shape {value.shape}, expected "
                                         f"({self.n_h},).")
        return value

    def derivatives(self, x0: np.ndarray, xN: np.ndarray, T: float, p: np.ndarray, *, start: bool = False
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The derivatives of ``h`` with respect to the initial state, the final state, the final time and the
        parameters: from ``jacobians`` (called once), else by complex step.

        Parameters
        ----------
        x0, xN : ndarray, shape (n_x,)
            The initial and final states.
        T : float
            The final time (ignored when it is fixed).
        p : ndarray, shape (n_p,)
            The parameters (ignored without them).
        start : bool
            Also the derivative with respect to ``x0`` (a free start's components move it); zero otherwise,
            without the complex-step evaluations it would cost.

        Returns
        -------
        H_0 : ndarray, shape (n_h, n_x)
        H_N : ndarray, shape (n_h, n_x)
        H_T : ndarray, shape (n_h,)
            Zero for a fixed final time.
        H_p : ndarray, shape (n_h, n_p)
        """
        if self.jacobians is not None:
            H_0, H_N, H_T, H_p = self._given(x0, xN, T, p)
            return (H_0 if start else np.zeros_like(H_0)), H_N, H_T, H_p
        x0, xN = np.asarray(x0, dtype=float), np.asarray(xN, dtype=float)
        p = np.asarray(p, dtype=float).reshape(self.n_p)
        complex_results = []

        def imaginary(x0_: Any, xN_: Any, T_: Any, p_: Any) -> np.ndarray:
            value = np.asarray(self.function(*self._arguments(x0_, xN_, T_, p_)))
            complex_results.append(np.iscomplexobj(value))
            return np.imag(value).ravel() / COMPLEX_STEP

        def moved(vector: np.ndarray, j: int) -> np.ndarray:
            stepped = vector.astype(complex)
            stepped[j] += 1j * COMPLEX_STEP
            return stepped

        H_N = np.stack([imaginary(x0, moved(xN, j), T, p) for j in range(self.n_x)], axis=-1)
        n_h = H_N.shape[0]
        H_0 = np.stack([imaginary(moved(x0, j), xN, T, p) for j in range(self.n_x)], axis=-1) if start else \
            np.zeros((n_h, self.n_x))
        H_T = imaginary(x0, xN, T + 1j * COMPLEX_STEP, p) if self.free_final_time else np.zeros(n_h)
        H_p = np.stack([imaginary(x0, xN, T, moved(p, j)) for j in range(self.n_p)], axis=-1) if self.n_p else \
            np.zeros((n_h, 0))
        if not any(complex_results):  # real whatever moved: the function turned its complex arguments into floats
            raise ProblemDefinitionError("'boundary_constraints' dropped the imaginary part of its complex arguments "
                                         "(complex-step derivatives): use numpy arithmetic, or give "
                                         "'boundary_jacobians'.")
        for label, value in (("dh/dx0", H_0), ("dh/dxN", H_N), ("dh/dT", H_T), ("dh/dp", H_p)):
            self._check_finite(value.ravel(), f"boundary_constraints' {label} (complex step)")
        return H_0, H_N, H_T, H_p

    def _compare_given(self, x0: np.ndarray, T: float, p: np.ndarray) -> None:
        """Raise if the given Jacobians disagree with complex step at the probe (skipped where ``h`` is not
        complex-safe)."""
        given = self._given(x0, x0, T, p)[1:]
        jacobians, self.jacobians = self.jacobians, None
        try:
            exact = self.derivatives(x0, x0, T, p)[1:]
        except ProblemDefinitionError:  # not complex-safe: nothing to compare with
            return
        finally:
            self.jacobians = jacobians
        for label, mine, theirs in zip(("H_N", "H_T", "H_p"), given, exact, strict=True):
            error = np.abs(mine - theirs)
            bad = np.argwhere(error > JACOBIAN_RTOL * np.maximum(1.0, np.abs(theirs)))
            if bad.size:
                at = tuple(int(i) for i in bad[0])
                raise ProblemDefinitionError(
                    f"'boundary_jacobians' disagrees with complex step at xN = x0: {label}{list(at)} is "
                    f"{mine[at]:.6g}, complex step gives {theirs[at]:.6g}.")

    def _given(self, x0: np.ndarray, xN: np.ndarray, T: float, p: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        parts = tuple(np.asarray(a, dtype=float) for a in self.jacobians(*self._arguments(x0, xN, T, p)))
        n_h = self.n_h
        names = ["H_0", "H_N"] + (["H_T"] if self.free_final_time else []) + (["H_p"] if self.n_p else [])
        shapes = [(n_h, self.n_x), (n_h, self.n_x)] + ([(n_h,)] if self.free_final_time else []) + \
            ([(n_h, self.n_p)] if self.n_p else [])
        if len(parts) != len(names) or any(a.shape != shape for a, shape in zip(parts, shapes, strict=False)):
            raise ProblemDefinitionError(
                f"'boundary_jacobians' must return ({', '.join(names)}) of shapes {shapes}, got "
                f"{[a.shape for a in parts]}.")
        H_T = parts[2] if self.free_final_time else np.zeros(n_h)
        H_p = parts[-1] if self.n_p else np.zeros((n_h, 0))
        return parts[0], parts[1], H_T, H_p

    def row_signs(self) -> tuple[np.ndarray, np.ndarray]:
        """The elastic rows the components give: each row's component and sign (``sign h_j <= 0``).

        Returns
        -------
        component : ndarray of int, shape (R_h,)
            An inequality's one row, an equality's two (``+1`` then ``-1``).
        sign : ndarray, shape (R_h,)
        """
        component, sign = [], []
        for j, kind in enumerate(self.kinds):
            component.append(j)
            sign.append(1.0)
            if kind == "eq":
                component.append(j)
                sign.append(-1.0)
        return np.array(component, dtype=int), np.array(sign)

    def violation(self, x0: np.ndarray, xN: np.ndarray, T: float, p: np.ndarray) -> np.ndarray:
        """Each component's scaled violation: ``|h_j| / scale_j`` for an equality, ``max(h_j, 0) / scale_j``.

        Parameters
        ----------
        x0, xN : ndarray, shape (n_x,)
            The initial and final states.
        T : float
            The final time (ignored when it is fixed).
        p : ndarray, shape (n_p,)
            The parameters (ignored without them).

        Returns
        -------
        ndarray, shape (n_h,)
        """
        h = self.value(x0, xN, T, p) / self.scale
        return np.where(np.array(self.kinds) == "eq", np.abs(h), np.maximum(h, 0.0))
