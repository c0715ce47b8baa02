"""Issue 18, items 4 and 2: tails that converge — the terminal equalities in the Riccati recursion, a trust weight that
falls fast under a model that is as good as exact — and a hard box kept, eight times longer, after a good step.

The Riccati convexification (``seqcvx.iteration.convexify``) runs backward from a free final state: a terminal
condition such as the hanging chain's ``x1(1) = b, x3(1) = L`` is invisible to it, and where the reduced Hessian is
positive definite only on the conditions (the electric vehicle's: smallest eigenvalue 7.8e-5 with its final
position and speed fixed, -1.0e-3 without) it lifted stages or overflowed, and the step was first order.  The user's
equalities on the last block alone (:func:`~seqcvx.iteration.layout.terminal_equalities`) then enter it as a
multiple of ``‖C δ_N‖²``, a constant on the program's feasible set.  The references are IPOPT's, on the same
transcription from the same guess (``examples/published``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest

import seqcvx
from seqcvx.iteration import curvature_terms
from seqcvx.iteration.convexify import riccati_convexify
from seqcvx.iteration.layout import Columns, terminal_equalities
from seqcvx.iteration.trust import TrustRadius, TrustWeight
from seqcvx.iteration.user_program import UserProgram

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
import shooting_nlp  # noqa: E402
from published import electrical_vehicle, hanging_chain  # noqa: E402


def test_the_terminal_equalities_are_the_users_equality_rows_on_the_last_block_alone():
    N = 8

    def constraints(X, U):
        return [X[-1, 0] == 10.0, 2.0 * X[-1, 1] == 0.0, X[3, 0] == 1.0, X[-1, 2] + U[0, 0] == 1.0,
                X[-1, 2] <= 5.0, X[-1, 0] + U[-1, 0] == 3.0]

    problem = seqcvx.Problem(lambda x, u: np.stack([x[:, 1], u[:, 0], x[:, 0]], axis=1), np.zeros(3), n_u=1,
                             horizon=1.0, N=N, objective=lambda X, U: cp.sum_squares(U), constraints=constraints,
                             x_scale=[2.0, 1.0, 1.0])
    form = UserProgram(problem).form
    columns = Columns.of(problem, form)
    C = terminal_equalities(form, np.concatenate([columns.x[N], columns.w[N - 1]]))
    # Over the last block's scaled (x̂_N, û_{N-1}): x̂ = x / 2 for the first state, so X[-1, 0] + U[-1, 0] is
    # 2 x̂_0 + û, a row (2, 0, 0, 1) / sqrt(5); the inequality, the row at node 3 and the one with U[0] are left out.
    expected = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [2.0, 0.0, 0.0, 1.0] / np.sqrt(5.0)])
    assert C.shape == (3, 4)
    found = sorted(map(tuple, np.abs(C).round(12)))
    assert np.allclose(found, sorted(map(tuple, expected.round(12))))


def test_without_terminal_equalities_there_are_none():
    problem = seqcvx.Problem(lambda x, u: u, np.zeros(1), n_u=1, horizon=1.0, N=4,
                             objective=lambda X, U: cp.sum_squares(X[-1] - 1.0) + cp.sum_squares(U))
    form = UserProgram(problem).form
    columns = Columns.of(problem, form)
    assert terminal_equalities(form, np.concatenate([columns.x[4], columns.w[3]])).shape == (0, 2)


def _double_integrator(N: int, h: float):
    A = np.tile(np.array([[1.0, h], [0.0, 1.0]]), (N, 1, 1))
    B = np.tile(np.array([[0.5 * h * h], [h]]), (N, 1, 1))
    G = np.zeros((N + 1, 3, 3))
    G[:N, 2, 2] = h  # the controls' effort
    G[N, :2, :2] = -40.0 * np.eye(2)  # a final state that pays for going far: unbounded with it free
    return A, B, G


def _minimiser(A, B, G, d, fixed_final: bool, linear=None):
    """The minimiser of Σ ½ δ_bᵀ G_b δ_b (+ the linear terms) on δx_{k+1} = A δx_k + B δu_k + d_k, δx_0 = 0 (and
    δx_N = 0), by its KKT system; the variables (δx_0..δx_N, δu_0..δu_{N-1})."""
    N, n, m = B.shape
    size = (N + 1) * n + N * m
    H, g = np.zeros((size, size)), np.zeros(size)

    def block(k):
        return np.r_[np.arange(k * n, (k + 1) * n), (N + 1) * n + np.arange(min(k, N - 1) * m, (min(k, N - 1) + 1) * m)]

    for k in range(N + 1):
        H[np.ix_(block(k), block(k))] += G[k]
        if linear is not None:
            g[block(k)] += linear[k]
    rows, rhs = [], []
    for i in range(n):
        rows.append(np.eye(size)[i])
        rhs.append(0.0)
    for k in range(N):
        R = np.zeros((n, size))
        R[:, (k + 1) * n:(k + 2) * n] = -np.eye(n)
        R[:, k * n:(k + 1) * n] = A[k]
        R[:, (N + 1) * n + k * m:(N + 1) * n + (k + 1) * m] = B[k]
        rows.extend(R)
        rhs.extend(-d[k])
    if fixed_final:
        for i in range(n):
            rows.append(np.eye(size)[N * n + i])
            rhs.append(0.0)
    K = np.array(rows)
    kkt = np.block([[H, K.T], [K, np.zeros((len(rows), len(rows)))]])
    return np.linalg.solve(kkt, np.r_[-g, rhs])[:size]


def test_a_terminal_weight_lets_the_recursion_see_fixed_final_states_and_changes_no_minimiser():
    """With its final state fixed the quadratic is convex on the dynamics, with it free it is not: the recursion
    lifts stages without the terminal term and none with it, and its convex form has the fixed-final problem's
    minimiser (the term is a constant there)."""
    N, h = 10, 0.1
    A, B, G = _double_integrator(N, h)
    floor = 1e-8
    d = np.random.default_rng(18).standard_normal((N, 2)) * 1e-2
    plain = riccati_convexify(G, A, B, 1, floor)
    assert np.any(plain.regularisation)
    C = np.eye(2)
    weighted = G.copy()
    weighted[N, :2, :2] += curvature_terms.TERMINAL_WEIGHT * np.abs(G).max() * (C.T @ C)
    exact = riccati_convexify(weighted, A, B, 1, floor)
    assert not np.any(exact.regularisation)
    for k in range(N):
        assert np.linalg.eigvalsh(exact.blocks[k]).min() >= -1e-9  # the form is convex
    wanted = _minimiser(A, B, G, d, fixed_final=True)
    convex = _minimiser(A, B, exact.blocks, d, fixed_final=True, linear=exact.linear(d))
    assert np.allclose(convex, wanted, atol=1e-8 * np.abs(wanted).max())


@pytest.fixture(scope="module")
def chain_ipopt():
    solution = shooting_nlp.solve_shooting(hanging_chain.reference(100))
    assert solution.success
    return solution.cost


def test_the_hanging_chain_converges_at_ipopts_optimum_with_its_terminal_conditions_in_the_recursion(chain_ipopt):
    """Before: MAX_ITERATIONS after 100 iterations, 4.6e-4 above IPOPT's 5.0685 (IPOPT: 7 iterations)."""
    result = seqcvx.solve(hanging_chain.problem(100))
    assert result.success, result.message
    assert result.iterations <= 40
    assert result.cost == pytest.approx(chain_ipopt, rel=1e-7)


def test_without_the_terminal_equalities_the_hanging_chain_takes_more_than_twice_as_long(monkeypatch):
    # (14 iterations with them; without them MAX_ITERATIONS at 40 until the Newton steps' corrections were
    # iterated, which rescue it in 37.)
    monkeypatch.setattr(curvature_terms, "TERMINAL_WEIGHT", 0.0)
    result = seqcvx.solve(hanging_chain.problem(100), max_iterations=40)
    assert result.status is seqcvx.Status.MAX_ITERATIONS or result.iterations >= 30


def test_an_exact_model_lowers_the_weight_and_its_floor_tenfold_but_not_right_after_a_rejection():
    weight = TrustWeight(1.0, (1e-3, 1e6))
    assert weight.update(0.98) and weight.value == pytest.approx(0.1)
    assert weight.update(0.6) and weight.value == pytest.approx(0.05)
    assert not weight.update(-1.0) and weight.value == pytest.approx(0.1)  # the floor is now 0.1 ...
    assert weight.update(1.0) and weight.value == pytest.approx(0.05)  # ... halved, as after any rejection
    assert weight.update(1.0) and weight.value == pytest.approx(0.005)  # the floor fell tenfold too
    assert weight.update(1.05) and weight.value == pytest.approx(1e-3)  # the lower bound


def test_the_electrical_vehicle_converges_at_ipopts_optimum_with_the_box_kept_after_good_steps():
    """Its exact-dynamics steps from the infeasible guess are 1e3 scaled units long and rejected; with the box dropped
    after every good step (of about 30) they came back each time: 73 iterations two changes ago, IPOPT 4."""
    ipopt = shooting_nlp.solve_shooting(electrical_vehicle.reference(100))
    assert ipopt.success
    result = seqcvx.solve(electrical_vehicle.problem(100))
    assert result.success, result.message
    assert result.iterations <= 30  # measured 26
    assert result.cost == pytest.approx(ipopt.cost, rel=1e-8)


def test_dropping_the_box_after_good_steps_leaves_the_vehicle_unconverged_at_forty(monkeypatch):
    # (Either the box kept after good steps or the box about a step grown beyond the last accepted one's reach
    # stops its rejected exact-dynamics steps of 1e3 scaled units: 22 iterations with the second alone, 99 with
    # neither, 20 with both.)
    monkeypatch.setattr(TrustRadius, "EXPAND", np.inf)  # Δ = inf × step: the box dropped, as before
    monkeypatch.setattr(TrustRadius, "GROWN", np.inf)
    result = seqcvx.solve(electrical_vehicle.problem(100), max_iterations=40)
    assert result.status is seqcvx.Status.MAX_ITERATIONS
