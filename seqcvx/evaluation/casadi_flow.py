"""The CasADi evaluation engine: the Runge-Kutta flow, its exact derivatives and second derivatives, generated.

The problem's dynamics, traced once into CasADi ``SX`` expressions (:mod:`seqcvx.evaluation.tracing`), give
the flow of one interval — ``substeps`` classical Runge-Kutta steps of a symbolic length ``h`` under a
constant extended control ``w = (u, p, T)``, the dilated dynamics ``T f`` for a free final time — as one
expression of ``(x, w, h)``.  CasADi's algorithmic differentiation then gives what the iteration needs:

- the flow's Jacobian with respect to ``(x, w)`` (forward mode), with the states after steps
  ``1 .. substeps - 1`` and theirs for the constraints between nodes;
- the Hessian of ``λᵀ Φ(x, w)`` for the Lagrangian's curvature, and of ``ηᵀ g(x, u, p)`` for the path
  constraints', exact and in one evaluation (where differences of first derivatives need ``n_x + n_w``
  more flows).

Each function is mapped over the batch of intervals (``Function.map``) and evaluated by CasADi's virtual
machine until its generated C, compiled in the background and cached on disk, is there
(:mod:`seqcvx.evaluation.compiled`); the built functions are cached per problem.  The values agree with the
numpy engine's to rounding.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .adjoint_hessian import flow_hessians
from .buffered import BufferedFunction
from .compiled import CompiledFunction, expression_digest
from .numpy_flow import NumpyEngine
from .tracing import Traced, trace

__all__ = ["CasadiEngine"]

#: Built engines by what they depend on (the user's functions, the sizes, a free final time, the substeps), and by
#: the digest of their expressions.
_CACHE: dict[tuple | str, CasadiEngine] = {}
#: Entries kept at most (the oldest is dropped).
CACHE_SIZE = 64


class CasadiEngine:
    """The flows of a problem and their first and second derivatives by CasADi (see the module docstring).

    Use :meth:`for_problem`, which traces the problem once and caches the engine.

    Parameters
    ----------
    traced : Traced
        The problem's dynamics and path constraints as expressions.
    free_time : bool
        The extended control ends with the final time ``T`` and the flow integrates ``T f``.
    substeps : int
        Runge-Kutta steps per interval.

    Attributes
    ----------
    name : str
        ``"casadi"``.
    exact_hessians : bool
        True: :meth:`dynamics_hessians` and :meth:`path_hessians` are available.
    note : str or None
        None (the engine asked for runs).
    """

    name = "casadi"
    exact_hessians = True
    note = None

    def __init__(self, traced: Traced, free_time: bool, substeps: int) -> None:
        import casadi

        self._casadi = casadi
        self.n_x, self.n_u, self.n_p = traced.x.numel(), traced.u.numel(), traced.p.numel()
        self.n_g = traced.g.numel()
        self.n_w = self.n_u + self.n_p + int(free_time)
        self.substeps = substeps
        n_b = self.n_x + self.n_w
        self._x = casadi.SX.sym("x", self.n_x)
        self._w = casadi.SX.sym("w", self.n_w)
        self._h = casadi.SX.sym("h")
        self._z = casadi.vertcat(self._x, self._w)
        u, p = self._w[: self.n_u], self._w[self.n_u : self.n_u + self.n_p]
        physical = casadi.Function("f", [traced.x, traced.u, traced.p], [traced.f])
        dilation = self._w[-1] if free_time else 1.0
        self._f = casadi.Function("f_w", [self._x, self._w], [dilation * physical(self._x, u, p)])
        constraints = casadi.Function("g", [traced.x, traced.u, traced.p], [traced.g])
        self._g = constraints(self._x, u, p)
        # What names the generated functions (and their compiled libraries): the traced expressions and the flow.
        self._digest = expression_digest(physical, constraints, extra=f"{substeps} {free_time} {self.n_w}")
        self._n_b = n_b
        self._built: dict[str, CompiledFunction] = {}
        self._numpy = NumpyEngine()
        self._mapped: dict[tuple[str, int, str], BufferedFunction] = {}
        self._support: tuple[Any, np.ndarray, Any] | None = None  # see _weighted_hessian_support
        self._stages: tuple[tuple[np.ndarray, ...], list] | None = None  # see _recorded_stages

    @classmethod
    def for_problem(cls, problem: Any) -> CasadiEngine:
        """The engine of ``problem``, traced and built once per dynamics, sizes and substeps.

        Parameters
        ----------
        problem : Problem
            The problem (its ``dynamics``, ``path_constraints``, sizes, ``free_final_time`` and ``substeps``).

        Returns
        -------
        CasadiEngine

        Raises
        ------
        TracingError
            If the problem's functions do not trace (see :mod:`seqcvx.evaluation.tracing`).
        """
        key = (problem.dynamics, problem.path_constraints, problem.n_x, problem.n_u, problem.n_p, problem.n_g,
               problem.free_final_time, problem.substeps)
        engine = _CACHE.get(key)
        if engine is None:
            engine = cls(trace(problem), problem.free_final_time, problem.substeps)
            # Another problem object with the same expressions (a builder's new closure) shares the functions built.
            engine = _CACHE.get(engine._digest, engine)
            for entry in (key, engine._digest):
                if len(_CACHE) >= CACHE_SIZE:
                    _CACHE.pop(next(iter(_CACHE)))
                _CACHE[entry] = engine
        return engine

    # -- the expressions -----------------------------------------------------------------------

    def _states(self) -> list[Any]:
        """The states after each Runge-Kutta step of length ``h`` from ``x`` (the last is the flow)."""
        x, w, h, f = self._x, self._w, self._h, self._f
        states = []
        for _ in range(self.substeps):
            k1 = f(x, w)
            k2 = f(x + 0.5 * h * k1, w)
            k3 = f(x + 0.5 * h * k2, w)
            k4 = f(x + h * k3, w)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            states.append(x)
        return states

    def function(self, name: str) -> CompiledFunction:
        """The one-interval function ``name`` (``"flow"``, ``"flow_inner"``, ``"dynamics_hessian"``,
        ``"interval_hessian"``, ``"point_hessian"``, ``"path_hessian"``; at one point, ``"dynamics_jacobian"``: the
        right-hand side and its Jacobian, ``"weighted_hessian_block"``: the Hessian of ``aᵀ f`` on the components
        where ``f`` is not linear), built on first use and
        compiled in the background (:mod:`seqcvx.evaluation.compiled`).

        Parameters
        ----------
        name : str
            Which function.

        Returns
        -------
        CompiledFunction
        """
        if name not in self._built:
            self._built[name] = CompiledFunction(f"seqcvx_{name}_{self._digest}", lambda: self._build(name))
        return self._built[name]

    def _build(self, name: str) -> Any:
        casadi, z = self._casadi, self._z
        inputs = [self._x, self._w, self._h]
        unique = f"seqcvx_{name}_{self._digest}"
        if name == "dynamics_jacobian":  # the right-hand side and its Jacobian, for flows too large to compile
            dynamics = self._f(self._x, self._w)
            return casadi.Function(unique, [self._x, self._w], [dynamics, casadi.jacobian(dynamics, z)])
        if name == "weighted_hessian_block":  # the Hessian of aᵀ f, for flows whose Hessian is too large to compile
            a, support, hessian = self._weighted_hessian_support()
            return casadi.Function(unique, [self._x, self._w, a], [hessian[support.tolist(), support.tolist()]])
        if name == "path_hessian":
            eta = casadi.SX.sym("eta", self.n_g)
            return casadi.Function(unique, [self._x, self._w, eta],
                                   [casadi.hessian(casadi.dot(eta, self._g), z)[0]])
        states = self._states()
        end = states[-1]
        if name == "flow":
            return casadi.Function(unique, inputs, [end, casadi.jacobian(end, z)])
        if name == "flow_inner":
            inner = casadi.vertcat(*states[:-1]) if len(states) > 1 else casadi.SX(0, 1)
            inner_states = casadi.horzcat(*states[:-1]) if len(states) > 1 else casadi.SX(self.n_x, 0)
            return casadi.Function(unique, inputs, [end, casadi.jacobian(end, z), inner_states,
                                                    casadi.jacobian(inner, z)])
        if name == "dynamics_hessian":
            lam = casadi.SX.sym("lam", self.n_x)
            return casadi.Function(unique, [*inputs, lam], [casadi.hessian(casadi.dot(lam, end), z)[0]])
        constraints = casadi.Function("g_at", [self._x, self._w], [self._g])
        if name == "interval_hessian":  # the flow and the rows at the states inside the interval
            inside = len(states) - 1
            lam = casadi.SX.sym("lam", self.n_x)
            nu, eta = casadi.SX.sym("nu", self.n_x, inside), casadi.SX.sym("eta", self.n_g, inside)
            lagrangian = casadi.dot(lam, end)
            for j in range(inside):
                lagrangian += casadi.dot(nu[:, j], states[j]) + casadi.dot(eta[:, j], constraints(states[j], self._w))
            return casadi.Function(unique, [*inputs, lam, nu, eta], [casadi.hessian(lagrangian, z)[0]])
        if name == "point_hessian":  # the rows at the end of a partial flow (h: its step)
            nu, eta = casadi.SX.sym("nu", self.n_x), casadi.SX.sym("eta", self.n_g)
            lagrangian = casadi.dot(nu, end) + casadi.dot(eta, constraints(end, self._w))
            return casadi.Function(unique, [*inputs, nu, eta], [casadi.hessian(lagrangian, z)[0]])
        raise KeyError(f"no one-interval function {name!r}")

    def wait_compiled(self) -> bool:
        """Wait for the compiling of the functions built so far to end (benchmarks time the compiled code).

        Returns
        -------
        bool
            Whether every one of them is now evaluated by its compiled library.
        """
        return all([function.wait() for function in self._built.values()])

    def _map(self, name: str, count: int) -> BufferedFunction:
        """The function ``name`` mapped over ``count`` intervals (compiled, once its library is there), evaluated on
        buffers of its own (:mod:`seqcvx.evaluation.buffered`)."""
        function = self.function(name).current()
        key = (name, count, function.name())
        if key not in self._mapped:
            self._mapped[key] = BufferedFunction(function.map(count))
        return self._mapped[key]

    # -- the evaluations -----------------------------------------------------------------------

    def variational_flow(self, model: Any, x: np.ndarray, w: np.ndarray, h: float | np.ndarray, steps: int,
                         inner: bool = False) -> tuple[np.ndarray, ...]:
        """``steps`` RK4 steps of length ``h`` from each row, with the exact derivatives of the result.

        The same as :meth:`seqcvx.evaluation.numpy_flow.NumpyEngine.variational_flow`, to rounding.

        Parameters
        ----------
        model : FlowModel
            The dynamics on extended controls, for a flow too large to compile, which numpy evaluates (the
            engine holds the traced dynamics otherwise).
        x : ndarray, shape (K, n_x)
            Start states.
        w : ndarray, shape (K, n_w)
            Constant extended controls.
        h : float or ndarray, shape (K, 1)
            The step length, one for all rows or one per row.
        steps : int
            Runge-Kutta steps: the engine's ``substeps``.
        inner : bool
            Also return the states and derivatives after each step but the last.

        Returns
        -------
        end : ndarray, shape (K, n_x)
        d_end_dx : ndarray, shape (K, n_x, n_x)
        d_end_dw : ndarray, shape (K, n_x, n_w)
        inner : tuple of ndarray
            Only with ``inner``: the states after steps ``1 .. steps - 1``, shape ``(steps - 1, K, n_x)``, and
            their derivatives, shapes ``(steps - 1, K, n_x, n_x)`` and ``(steps - 1, K, n_x, n_w)``.
        """
        if steps != self.substeps:
            raise ValueError(f"'steps' must be the engine's {self.substeps} substeps, got {steps}.")
        function = self.function("flow_inner" if inner else "flow")
        if _too_large(function):
            # Too large to compile, and the virtual machine loses to numpy's batches on such flows (a 40-state
            # chain's: 208 ms against 93 ms at N = 60, with complex step's Jacobians); the right-hand sides and
            # Jacobians at its stages are this engine's ("dynamics_jacobian": 134 -> 48 ms).
            # Its stages are kept for the Hessians at the same point, which sum over them (the curvature about the
            # reference just linearised: a 40-state chain's forward sweep, 38 ms, not done twice).
            stages: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
            result = self._numpy.variational_flow(_RightHandSide(self), x, w, h, steps, inner, stages=stages)
            point = (x.copy(), w.copy(), np.array(h, dtype=float))
            if stages:
                stages[0] = (point[0], *stages[0][1:])  # (the caller's x, which it might change in place)
            self._stages = (point, stages)
            return result
        K, n, n_b = x.shape[0], self.n_x, self._n_b
        step = _row(h)
        outputs = self._map("flow_inner" if inner else "flow", K)(x.T, w.T, step)
        end = np.asarray(outputs[0]).T
        S = np.asarray(outputs[1]).reshape(n, K, n_b).transpose(1, 0, 2)
        result = (end, S[:, :, :n], S[:, :, n:])
        if not inner:
            return result
        s = self.substeps - 1
        states = np.asarray(outputs[2]).reshape(n, K, s).transpose(2, 1, 0)
        S_inner = np.asarray(outputs[3]).reshape(s, n, K, n_b).transpose(0, 2, 1, 3)
        return (*result, (states, S_inner[..., :n], S_inner[..., n:]))

    def dynamics_hessians(self, x: np.ndarray, w: np.ndarray, h: float | np.ndarray,
                          weights: np.ndarray) -> np.ndarray:
        """The Hessians of ``weights_kᵀ Φ(x_k, w_k)`` with respect to ``(x_k, w_k)``, every interval at once.

        Parameters
        ----------
        x : ndarray, shape (K, n_x)
            Start states.
        w : ndarray, shape (K, n_w)
            Extended controls.
        h : float or ndarray, shape (K, 1)
            The Runge-Kutta step length (the interval over the substeps), one for all rows or one per row.
        weights : ndarray, shape (K, n_x)
            The weights of the flow's components (the multipliers of the physical dynamics).

        Returns
        -------
        ndarray, shape (K, n_x + n_w, n_x + n_w)
        """
        # (A flow too large to compile has a larger Hessian: that one is not built to find it out, which took seconds.)
        flows = [self._built[name] for name in ("flow", "flow_inner") if name in self._built]
        if any(_too_large(flow) for flow in flows) or _too_large(self.function("dynamics_hessian")):
            # Too large to compile (a 40-state chain's: 1.3 million instructions, 0.42 s a call on the virtual
            # machine at N = 60): the flow's stages, their adjoints and the dynamics' own second derivatives
            # (0.19 s; differences of first derivatives, numpy's curvature, 3.8 s).
            return flow_hessians(_RightHandSide(self), self._weighted_hessians, x, w, h, self.substeps, weights,
                                 support=self._weighted_hessian_support()[1], stages=self._recorded_stages(x, w, h))
        return self._hessians("dynamics_hessian", x.shape[0], x.T, w.T, _row(h), weights.T)

    def _recorded_stages(self, x: np.ndarray, w: np.ndarray, h: float | np.ndarray) -> list | None:
        """The stages of the last flow too large to compile if it started from ``x``, ``w`` with step ``h``, else
        None."""
        if self._stages is None:
            return None
        (x0, w0, h0), stages = self._stages
        h = np.array(h, dtype=float)
        same = (x.shape == x0.shape and w.shape == w0.shape and h.shape == h0.shape and np.array_equal(x, x0)
                and np.array_equal(w, w0) and np.array_equal(h, h0))
        return stages if same else None

    def _weighted_hessian_support(self) -> tuple[Any, np.ndarray, Any]:
        """The weights' symbol ``a``, the components of ``(x, w)`` in which the dynamics are not linear (the rows
        of the Hessian of ``aᵀ f`` that can be nonzero), shape (S,), sorted, and that Hessian's expression; computed
        once."""
        if self._support is None:
            a = self._casadi.SX.sym("a", self.n_x)
            hessian = self._casadi.hessian(self._casadi.dot(a, self._f(self._x, self._w)), self._z)[0]
            self._support = (a, np.unique(np.asarray(hessian.sparsity().get_triplet()[0], dtype=int)), hessian)
        return self._support

    def _weighted_hessians(self, y: np.ndarray, w: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The Hessians of ``a_kᵀ f(y_k, w_k)`` with respect to ``(y_k, w_k)`` on the rows and columns of
        :meth:`_weighted_hessian_support`, shape (M, S, S), for ``y`` (M, n_x), ``w`` (M, n_w) and ``a`` (M, n_x)."""
        M, S = y.shape[0], self._weighted_hessian_support()[1].size
        (H,) = self._map("weighted_hessian_block", M)(y.T, w.T, a.T)
        return np.asarray(H).reshape(S, M, S).transpose(1, 0, 2)

    def interval_hessians(self, x: np.ndarray, w: np.ndarray, h: float | np.ndarray, weights: np.ndarray,
                          states: np.ndarray, constraints: np.ndarray) -> np.ndarray:
        """The Hessians of ``weights_kᵀ Φ(x_k, w_k) + Σ_j (states_kjᵀ X_j + constraints_kjᵀ g(X_j, u_k, p))``, ``X_j``
        the state after Runge-Kutta step ``j`` (``1 .. substeps - 1``) inside interval ``k``.

        Parameters
        ----------
        x : ndarray, shape (K, n_x)
            Start states.
        w : ndarray, shape (K, n_w)
            Extended controls.
        h : float or ndarray, shape (K, 1)
            The Runge-Kutta step length, one for all rows or one per row.
        weights : ndarray, shape (K, n_x)
            The weights of the flow's components.
        states : ndarray, shape (K, substeps - 1, n_x)
            The weights of the inner states' components (the state bounds' multipliers over their scales).
        constraints : ndarray, shape (K, substeps - 1, n_g)
            The weights of the path constraints at the inner states.

        Returns
        -------
        ndarray, shape (K, n_x + n_w, n_x + n_w)
        """
        K, inside = x.shape[0], self.substeps - 1
        nu = states.transpose(2, 0, 1).reshape(self.n_x, K * inside)
        eta = constraints.transpose(2, 0, 1).reshape(self.n_g, K * inside)
        return self._hessians("interval_hessian", K, x.T, w.T, _row(h), weights.T, nu, eta)

    def point_hessians(self, x: np.ndarray, w: np.ndarray, h: np.ndarray, states: np.ndarray,
                       constraints: np.ndarray) -> np.ndarray:
        """The Hessians of ``states_eᵀ X_e + constraints_eᵀ g(X_e, u, p)``, ``X_e`` the state ``substeps`` steps of
        length ``h_e`` from ``x_e`` (a point a fraction of an interval in).

        Parameters
        ----------
        x : ndarray, shape (E, n_x)
            The intervals' start states.
        w : ndarray, shape (E, n_w)
            Their extended controls.
        h : ndarray, shape (E,)
            Each point's step length.
        states : ndarray, shape (E, n_x)
            The weights of the points' state components.
        constraints : ndarray, shape (E, n_g)
            The weights of the path constraints there.

        Returns
        -------
        ndarray, shape (E, n_x + n_w, n_x + n_w)
        """
        return self._hessians("point_hessian", x.shape[0], x.T, w.T, _row(h), states.T,
                              constraints.T)

    def path_hessians(self, x: np.ndarray, w: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """The Hessians of ``weights_kᵀ g(x_k, u_k, p)`` with respect to ``(x_k, w_k)``.

        Parameters
        ----------
        x : ndarray, shape (K, n_x)
            States.
        w : ndarray, shape (K, n_w)
            Extended controls.
        weights : ndarray, shape (K, n_g)
            The weights of the path constraints (their multipliers over their scales).

        Returns
        -------
        ndarray, shape (K, n_x + n_w, n_x + n_w)
        """
        return self._hessians("path_hessian", x.shape[0], x.T, w.T, weights.T)

    def _hessians(self, name: str, count: int, *columns: Any) -> np.ndarray:
        """The Hessian function ``name`` mapped over ``count`` rows (its inputs one column a row), shape
        (count, n_b, n_b)."""
        (H,) = self._map(name, count)(*columns)
        return H.reshape(self._n_b, count, self._n_b).transpose(1, 0, 2)


class _RightHandSide:
    """The dynamics on extended controls and their exact Jacobians by an engine's ``"dynamics_jacobian"``, as
    :meth:`~seqcvx.evaluation.numpy_flow.NumpyEngine.variational_flow` calls them (``f_and_jac``, ``n_w``)."""

    def __init__(self, engine: CasadiEngine) -> None:
        self.engine, self.n_w = engine, engine.n_w

    def f_and_jac(self, x: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``T f(x, u, p)`` (or ``f``) and its Jacobians with respect to ``x`` and ``w``, shapes (K, n_x),
        (K, n_x, n_x), (K, n_x, n_w), for ``x`` of shape (K, n_x) and ``w`` of shape (K, n_w)."""
        engine = self.engine
        K, n = x.shape
        dynamics, jacobian = engine._map("dynamics_jacobian", K)(x.T, w.T)
        J = jacobian.reshape(n, K, engine._n_b).transpose(1, 0, 2)
        return dynamics.T, J[:, :, :n], J[:, :, n:]


def _too_large(function: CompiledFunction) -> bool:
    """Whether ``function`` is too large to compile (and no library of it was found): the virtual machine's."""
    return not function.compiled and not function.compilable


def _row(h: float | np.ndarray) -> np.ndarray:
    """Step lengths as the mapped functions take them: one row, one column per interval (or one for all)."""
    return np.asarray(h, dtype=float).reshape(1, -1)
