"""Checks of the derivatives seqcvx uses: the user's Jacobians, and complex step, against independent ones.

seqcvx linearises the dynamics and the path constraints with the user's ``jacobians`` and
``path_jacobians`` where given, else by complex step (:mod:`seqcvx.problem.complex_step`).  Either can be
silently wrong: a Jacobian with a sign error, or a function whose code is not analytic (``np.abs``,
``np.real``, ``.astype(float)`` on part of an expression) so that complex step drops part of the
derivative while :class:`~seqcvx.Problem`'s probe at construction still sees a complex result.  Wrong
derivatives make the iteration creep, converge to a point that is not optimal, or declare a false
``INFEASIBLE``.  :func:`check_derivatives` compares, at the guess's nodes and at random points within
the bounds,

- the user's Jacobians against complex step (to ``rtol``) where complex step agrees with a central
  difference, else against the central difference (to ``difference_rtol``);
- complex step against a central difference (to ``difference_rtol``) for every function seqcvx
  differentiates by complex step;

and names the worst entry of each comparison that disagrees.  Entries are compared in scaled units
(each input column times its scale), relative to the larger of the two values plus ``1e-3`` times the
largest entry of the same output row, so that an entry negligible within its row is not judged alone.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import DynamicsError, ProblemDefinitionError
from ..problem.complex_step import complex_step_jacobians
from ..problem.problem import Problem
from ..problem.validation import count
from ..transcription.flow_model import FlowModel
from ..transcription.simulate import check_problem
from .guess import clocked_guess, initial_reference

__all__ = ["wrong_jacobians", "check_derivatives", "DerivativeReport", "DerivativeMismatch", "check_at_points"]

#: An entry counts against the largest of its output row times this (scaled units).
ROW_FLOOR = 1e-3
#: The step of the central difference, relative to ``max(|z|, scale)``: about the cube root of the precision.
DIFFERENCE_STEP = 6e-6
#: The step of the second central difference, relative to the first, where the first disagrees (see
#: ``compare_with_differences``).
FINER_STEP = 0.1
#: The finer central difference is allowed this many times its truncation error as the two estimate it.
TRUNCATION_MARGIN = 10.0
#: The rounding error allowed to a central difference: this many times the precision, times the function's size.
ROUNDING = 100 * np.finfo(float).eps

_NOT_ANALYTIC = ("np.abs, np.real (or .real), np.linalg.norm and casts to float (float(), .astype(float)) drop the "
                 "imaginary part that complex step differentiates (or the function has a kink here, as np.maximum and "
                 "np.clip have): write it with complex-safe numpy arithmetic (np.sqrt(x * x) for |x|), or give its "
                 "Jacobians")


@dataclass(frozen=True)
class DerivativeMismatch:
    """The worst disagreement of one comparison of one function's derivatives.

    Attributes
    ----------
    function : str
        ``"dynamics"`` or ``"path_constraints"``.
    comparison : str
        ``"jacobians vs complex step"``, ``"jacobians vs central difference"`` (``"path_jacobians ..."``
        for the path constraints) or ``"complex step vs central difference"``.
    entry : str
        The entry, as the user's Jacobians name it: ``"B[1, 0]"``, ``"G_x[0, 2]"``.
    output : str
        The output differentiated, e.g. ``"f[1] ('omega')"`` or ``"g[0] ('zone 1')"``.
    input : str
        The variable differentiated by, e.g. ``"x[0] ('i')"`` or ``"u[0] ('p')"``.
    value : float
        The derivative by the first method of ``comparison`` (physical units).
    reference : float
        The derivative by the second method.
    error : float
        Their difference relative to the larger of the two plus the row's floor (see the module docstring).
    tolerance : float
        The tolerance ``error`` exceeded.
    where : str
        Where it was found: ``"node 3 of the guess (t = 0.3 s)"``, ``"random point 1 within the bounds"``.
    point : dict of str to ndarray
        The inputs there: ``"x"``, ``"u"`` and, with parameters, ``"p"``.
    count : int
        How many entries of the same comparison exceeded the tolerance, at all points.
    """

    function: str
    comparison: str
    entry: str
    output: str
    input: str
    value: float
    reference: float
    error: float
    tolerance: float
    where: str
    point: dict[str, np.ndarray]
    count: int

    def describe(self) -> str:
        """One sentence naming the entry, both values and the place, with the likely cause.

        Returns
        -------
        str
        """
        first, second = self.comparison.split(" vs ")
        label = f"'{first}'" if "jacobians" in first else first
        inputs = ", ".join(f"{name} = {np.array2string(value, precision=4)}" for name, value in self.point.items())
        what = f"{self.entry} = d {self.output} / d {self.input}"
        text = (f"{what} is {self.value:.6g} by {label} but {self.reference:.6g} by {second} at {self.where} "
                f"({inputs}); {self.count} entr{'y' if self.count == 1 else 'ies'} disagree beyond "
                f"{self.tolerance:g}")
        if first == "complex step":
            return f"the {self.function} are not complex-step safe: {text}. {_NOT_ANALYTIC}."
        return f"'{first}' disagrees with {second}: {text}."


@dataclass(frozen=True)
class DerivativeReport:
    """The outcome of :func:`check_derivatives`.

    Attributes
    ----------
    ok : bool
        True when no comparison found an entry beyond its tolerance.
    mismatches : tuple of DerivativeMismatch
        The worst entry of each comparison that disagrees, the largest excess first.
    notes : tuple of str
        What could not be compared and why (a function that rejects complex input, points where a
        function is not finite).
    points : int
        How many points were checked (the guess's nodes and the random points).
    """

    ok: bool
    mismatches: tuple[DerivativeMismatch, ...]
    notes: tuple[str, ...]
    points: int

    @property
    def message(self) -> str:
        """The report as text: the first mismatch's description, then the others and the notes."""
        if self.ok:
            head = f"the derivatives agree at {self.points} points"
        else:
            head = "; ".join(m.describe() for m in self.mismatches)
        return "; ".join([head, *self.notes])

    def __str__(self) -> str:
        return self.message


def _positive(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not (np.isfinite(value) and value > 0):
        raise ProblemDefinitionError(f"'{name}' must be a finite positive number, got {value!r}.")
    return float(value)


def check_derivatives(problem: Problem, *, initial_guess: Any = None, random_points: int = 3, seed: int = 0,
                      rtol: float = 1e-6, difference_rtol: float = 1e-4, verbose: bool = False) -> DerivativeReport:
    """Check the derivatives seqcvx would use for ``problem`` against independent ones.

    At every node of the guess (with the control of its interval) and at ``random_points`` points
    drawn within the bounds, the user's ``jacobians`` and ``path_jacobians`` (where given) are
    compared with complex step, and every function differentiated by complex step is compared with
    a central difference; the worst entry of each disagreement is named (see
    :class:`DerivativeMismatch`).  Nothing is printed unless ``verbose``.

    Parameters
    ----------
    problem : Problem
        The problem whose dynamics (and path constraints) to check.
    initial_guess : array_like, pair, dict or Result, optional
        The guess whose nodes are checked, in any form :func:`~seqcvx.solve` accepts; by default
        the one ``solve`` would start from.
    random_points : int
        Further points, each state, control and parameter uniform within its bounds (an infinite
        bound replaced by the guess's range widened by one scale); 0 for the guess alone.
    seed : int
        Seed of the random points.
    rtol : float
        Tolerance of the comparison of the user's Jacobians with complex step (both exact).
    difference_rtol : float
        Tolerance of a comparison with the central difference (its truncation and rounding errors).
    verbose : bool
        Print the report.

    Returns
    -------
    DerivativeReport
        ``ok`` and the worst mismatches.

    Raises
    ------
    TypeError
        If ``problem`` is not a :class:`~seqcvx.Problem`, with what to do instead for a loaded result's
        (:func:`~seqcvx.transcription.simulate.check_problem`).
    ProblemDefinitionError
        For a negative ``random_points``, a tolerance that is not positive or a bad ``initial_guess``.
    """
    check_problem(problem)
    random_points = count(random_points, "random_points", 0)
    rtol, difference_rtol = _positive(rtol, "rtol"), _positive(difference_rtol, "difference_rtol")
    if problem.time_varying:  # its functions as solve calls them: on the clocked problem (the clock a state)
        problem, initial_guess = problem.clocked, clocked_guess(problem, initial_guess)
    model = FlowModel(problem)
    x, w, _ = initial_reference(problem, model, initial_guess)
    report = check_at_points(problem, x, w, model.node_times(w), random_points=random_points,
                             rng=np.random.default_rng(seed), rtol=rtol, difference_rtol=difference_rtol)
    if verbose:
        print(report)
    return report


def wrong_jacobians(report: DerivativeReport) -> bool:
    """Whether ``report`` found the Jacobians the user gave (``jacobians``, ``path_jacobians``) wrong: a
    comparison of theirs with complex step or central differences that disagrees.

    Parameters
    ----------
    report : DerivativeReport
        A check of the problem's derivatives.

    Returns
    -------
    bool
        False for agreement, and for a finding about complex step alone (no Jacobians given).
    """
    return any(m.comparison.split(" vs ")[0] in ("jacobians", "path_jacobians") for m in report.mismatches)


def check_at_points(problem: Problem, x: np.ndarray, w: np.ndarray, t: np.ndarray, *, random_points: int,
                    rng: np.random.Generator, rtol: float = 1e-6, difference_rtol: float = 1e-4,
                    label: str = "the guess") -> DerivativeReport:
    """:func:`check_derivatives` at the nodes of a given trajectory (and random points).

    Parameters
    ----------
    problem : Problem
        The problem whose functions to check.
    x : ndarray, shape (N + 1, n_x)
        Node states.
    w : ndarray, shape (N, n_w)
        Extended controls (controls, parameters, final time; see :mod:`seqcvx.transcription.flow_model`).
    t : ndarray, shape (N + 1,)
        Node times [s], for the messages.
    random_points : int
        Further points within the bounds.
    rng : numpy.random.Generator
        Draws them.
    rtol, difference_rtol : float
        As in :func:`check_derivatives`.
    label : str
        How messages name the trajectory (``"the guess"``, ``"the last iterate"``).

    Returns
    -------
    DerivativeReport
    """
    n_u, n_p = problem.n_u, problem.n_p
    u = w[:, :n_u]
    p = np.tile(w[0, n_u : n_u + n_p], (x.shape[0], 1))
    nodes = [np.concatenate([x, np.vstack([u, u[-1:]]), p], axis=1)]  # node k with the control of interval k
    where = [f"node {k} of {label} (t = {t[k]:.4g} s)" for k in range(x.shape[0])]
    scale = np.concatenate([problem.x_scale, problem.u_scale, problem.p_scale])
    lower, upper = _box(problem, nodes[0], scale)
    if random_points:
        nodes.append(lower + (upper - lower) * rng.random((random_points, lower.size)))
        where += [f"random point {r + 1} within the bounds" for r in range(random_points)]
    z = np.concatenate(nodes)
    mismatches: list[DerivativeMismatch] = []
    notes: list[str] = []
    functions = [("dynamics", problem.f, problem.jac if problem.jacobians is not None else None,
                  problem.state_names, "f", ("A", "B", "C"))]
    if problem.n_g:
        functions.append(("path_constraints", problem.path,
                          problem.path_jac if problem.path_jacobians is not None else None,
                          problem.path_names, "g", ("G_x", "G_u", "G_p")))
    for name, function, analytic, output_names, symbol, matrices in functions:
        checker = _FunctionCheck(problem, name, function, analytic, output_names, symbol, matrices, z, where,
                                 scale, rtol, difference_rtol)
        try:
            found, note = checker.run()
        except Exception as exc:  # noqa: BLE001 - the user's code failing at a point is a finding, not a crash
            found, note = [], [f"the {name} or their Jacobians raised at these points "
                               f"({type(exc).__name__}: {exc}): not checked"]
        mismatches += found
        notes += note
    mismatches.sort(key=lambda m: m.error / m.tolerance, reverse=True)
    return DerivativeReport(ok=not mismatches, mismatches=tuple(mismatches), notes=tuple(notes), points=len(z))


def _box(problem: Problem, z: np.ndarray, scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where random points are drawn: the bounds of every input, an infinite one replaced by the range of
    the rows ``z`` (n_x + n_u + n_p columns) widened by one ``scale``."""
    lower = np.concatenate([problem.x_bounds[0], problem.u_bounds[0], problem.p_bounds[0]])
    upper = np.concatenate([problem.x_bounds[1], problem.u_bounds[1], problem.p_bounds[1]])
    lower = np.where(np.isfinite(lower), lower, z.min(axis=0) - scale)
    upper = np.where(np.isfinite(upper), upper, z.max(axis=0) + scale)
    return lower, upper


@dataclass
class _FunctionCheck:
    """The comparisons of one function (the dynamics or the path constraints) at the rows ``z``."""

    problem: Problem
    name: str
    function: Callable[..., np.ndarray]
    analytic: Callable[..., tuple[np.ndarray, ...]] | None
    output_names: Sequence[str]
    symbol: str
    matrices: Sequence[str]
    z: np.ndarray
    where: list[str]
    scale: np.ndarray
    rtol: float
    difference_rtol: float

    def split(self, z: np.ndarray) -> list[np.ndarray]:
        """The user's arguments ``(x, u)`` or ``(x, u, p)`` of rows ``z``."""
        n_x, n_u = self.problem.n_x, self.problem.n_u
        parts = [z[:, :n_x], z[:, n_x : n_x + n_u]]
        return parts + ([z[:, n_x + n_u :]] if self.problem.n_p else [])

    def call(self, z: np.ndarray) -> np.ndarray:
        return np.asarray(self.function(*self.split(z), checked=False))

    def run(self) -> tuple[list[DerivativeMismatch], list[str]]:
        """The mismatches found and the notes on what could not be compared."""
        notes: list[str] = []
        with np.errstate(all="ignore"):
            values = self.call(self.z)
        finite = np.all(np.isfinite(values.reshape(len(self.z), -1)), axis=1)
        if not finite.all():
            notes.append(f"the {self.name} are not finite at {int((~finite).sum())} of the points (left out)")
        keep = np.flatnonzero(finite)
        z = self.z[keep]
        where = [self.where[k] for k in keep]
        if not z.size:
            return [], notes
        differences = [self.central_difference(z)]
        complex_step = self.complex_step(z, notes)
        found = []
        if complex_step is not None and self.analytic is None:
            found.append(self.compare_with_differences(complex_step, differences, "complex step vs central difference",
                                                       z, where))
        if self.analytic is not None:
            given = [np.asarray(m, dtype=float) for m in self.analytic(*self.split(z), checked=False)]
            jacobian = np.concatenate(given, axis=2)
            label = "jacobians" if self.name == "dynamics" else "path_jacobians"
            trusted = complex_step is not None and self.compare_with_differences(
                complex_step, differences, "", z, where) is None
            if trusted:
                found.append(self.compare(jacobian, complex_step, f"{label} vs complex step", self.rtol, z, where))
            else:
                if complex_step is not None:
                    notes.append(f"complex step disagrees with central differences on the {self.name} (not "
                                 f"complex-step safe, but unused: '{label}' is given): '{label}' was compared with "
                                 "central differences")
                found.append(self.compare_with_differences(jacobian, differences, f"{label} vs central difference",
                                                           z, where))
        return [m for m in found if m is not None], notes

    def compare_with_differences(self, value: np.ndarray, differences: list[tuple[np.ndarray, np.ndarray]],
                                 comparison: str, z: np.ndarray, where: list[str]) -> DerivativeMismatch | None:
        """The worst entry where ``value`` (K, n_out, n_in) disagrees with the central differences beyond
        ``difference_rtol``.

        ``differences`` holds the central difference (and its rounding bound) at ``DIFFERENCE_STEP``; where
        ``value`` disagrees with it, one with a ``FINER_STEP`` times shorter step is added to the list (once)
        and ``value`` is compared with that one, allowed ``TRUNCATION_MARGIN`` times its truncation error as
        the two differences estimate it (second order: ``1 / FINER_STEP²`` times the longer one's).  A smooth
        function that curves within the longer step (a smoothed ``max(0, s)`` of width 1e-3 on a clock scaled
        by a horizon of 200 s) truncates both differences, and they disagree with each other; a dropped
        imaginary part or a wrong Jacobian disagrees with two differences that agree.
        """
        difference, noise = differences[0]
        found = self.compare(value, difference, comparison, self.difference_rtol, z, where, noise)
        if found is None:
            return None
        if len(differences) == 1:
            differences.append(self.central_difference(z, FINER_STEP))
        finer, finer_noise = differences[1]
        truncation = TRUNCATION_MARGIN * np.abs(difference - finer) * self.scale / (FINER_STEP**-2 - 1.0)
        return self.compare(value, finer, comparison, self.difference_rtol, z, where, finer_noise + truncation)

    def central_difference(self, z: np.ndarray, shrink: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """The Jacobian by central differences with ``shrink`` times the step ``DIFFERENCE_STEP`` and a bound on
        its rounding error in scaled units, both of shape (K, n_out, n_in)."""
        K, n = z.shape
        h = shrink * DIFFERENCE_STEP * np.maximum(np.abs(z), self.scale)  # (K, n)
        steps = np.eye(n)[:, None, :] * h[None, :, :]  # (n, K, n)
        with np.errstate(all="ignore"):
            plus = self.call((z[None] + steps).reshape(n * K, n)).reshape(n, K, -1)
            minus = self.call((z[None] - steps).reshape(n * K, n)).reshape(n, K, -1)
            step = 2.0 * h.T[:, :, None]
            noise = ROUNDING * (np.abs(plus) + np.abs(minus)) / step * self.scale[:, None, None]
            return ((plus - minus) / step).transpose(1, 2, 0), noise.transpose(1, 2, 0)

    def complex_step(self, z: np.ndarray, notes: list[str]) -> np.ndarray | None:
        """The Jacobian by complex step, shape (K, n_out, n_in); None (with a note) where the function rejects
        complex input or drops its imaginary part."""
        outputs = [f"{self.symbol}[{j}] ({name!r})" for j, name in enumerate(self.output_names)]
        try:
            with np.errstate(all="ignore"):
                parts = complex_step_jacobians(lambda *a: self.function(*a, checked=False), self.split(z),
                                               label=self.name, output_names=outputs, checked=True)
        except (DynamicsError, TypeError) as exc:
            compared = "their Jacobians were compared with central differences only" if self.analytic is not None \
                else "complex step could not be compared"
            notes.append(f"complex step failed on the {self.name} at these points ({exc}): {compared}")
            return None
        return np.concatenate(parts, axis=2)

    def compare(self, value: np.ndarray, reference: np.ndarray, comparison: str, tolerance: float, z: np.ndarray,
                where: list[str], noise: np.ndarray | float = 0.0) -> DerivativeMismatch | None:
        """The worst entry where ``value`` and ``reference`` (K, n_out, n_in) disagree beyond ``tolerance``
        (``noise``: a bound on the reference's rounding error in scaled units, which no difference is blamed
        for; entries not finite in either are skipped)."""
        scaled_value, scaled_reference = value * self.scale, reference * self.scale
        size = np.maximum(np.abs(scaled_value), np.abs(scaled_reference))
        with np.errstate(all="ignore"):
            floor = ROW_FLOOR * np.nanmax(np.where(np.isfinite(size), size, np.nan), axis=2, keepdims=True,
                                          initial=0.0)
            error = np.maximum(np.abs(scaled_value - scaled_reference) - noise, 0.0) / (size + floor)
        error = np.where(np.isfinite(error), error, 0.0)
        bad = error > tolerance
        if not bad.any():
            return None
        k, i, j = np.unravel_index(np.argmax(error), error.shape)
        return DerivativeMismatch(
            function=self.name, comparison=comparison, entry=self.entry(i, j), output=self.output(i),
            input=self.input(j), value=float(value[k, i, j]), reference=float(reference[k, i, j]),
            error=float(error[k, i, j]), tolerance=tolerance, where=where[k],
            point={name: part[0] for name, part in zip("xup", self.split(z[k : k + 1]), strict=False)},
            count=int(bad.sum()))

    def output(self, i: int) -> str:
        return f"{self.symbol}[{i}] ({self.output_names[i]!r})"

    def input(self, j: int) -> str:
        problem = self.problem
        for letter, names in (("x", problem.state_names), ("u", problem.control_names), ("p", problem.parameter_names)):
            if j < len(names):
                return f"{letter}[{j}] ({names[j]!r})"
            j -= len(names)
        raise IndexError(j)

    def entry(self, i: int, j: int) -> str:
        sizes = [self.problem.n_x, self.problem.n_u, self.problem.n_p]
        for matrix, size in zip(self.matrices, sizes, strict=True):
            if j < size:
                return f"{matrix}[{i}, {j}]"
            j -= size
        raise IndexError(j)
