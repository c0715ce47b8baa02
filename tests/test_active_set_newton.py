"""The Newton step on a program's active set (``seqcvx/iteration/active_set.py``) and what it does to the tails.

The linear algebra is checked against independent solutions: Clarabel's of a strictly convex QP (the step with that
QP's own Hessian is its solution again, multipliers included), the null-space minimiser of an equality-constrained
quadratic whose Hessian is indefinite but positive definite on the active rows' null space, and a blocking row found
by the ratio test.  In the iteration: the cart pendulum's least-time tail (a reduced Hessian on the active set with
eigenvalues 1e-5 to 6e-4, its program's steps 4e-3 long where the Newton step is 0.6) ended ``MAX_ITERATIONS``
2.7e-6 above IPOPT's optimum and now converges at it; Goddard's singular tail is shorter.
"""

from __future__ import annotations

import sys
from pathlib import Path

import clarabel
import numpy as np
import pytest
import scipy.linalg
import scipy.sparse as sp

import seqcvx
from seqcvx.iteration import active_set as active_set_module
from seqcvx.iteration import solve as solve_module
from seqcvx.iteration import subproblem as subproblem_module
from seqcvx.iteration.active_set import active_set_step

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
if str(EXAMPLES) not in sys.path:
    sys.path.insert(0, str(EXAMPLES))

import references  # noqa: E402
import shooting_nlp  # noqa: E402
from published import cart_pendulum  # noqa: E402


def _clarabel(P, q, A, b, cones):
    """Clarabel's solution and multipliers of ``min ½ zᵀ P z + qᵀ z, A z + s = b, s in cones`` (P upper)."""
    kinds = {"zero": clarabel.ZeroConeT, "nonneg": clarabel.NonnegativeConeT}
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-12
    solver = clarabel.DefaultSolver(sp.csc_matrix(P), q, sp.csc_matrix(A), b,
                                    [kinds[kind](size) for kind, size in cones], settings)
    solution = solver.solve()
    assert str(solution.status) == "Solved"
    return np.array(solution.x), np.array(solution.z)


def _random_qp(seed, n=12, m_eq=3, m_in=10):
    """A strictly convex QP with equalities and inequalities, several of them active at its solution."""
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n))
    H = M @ M.T + 0.5 * np.eye(n)
    q = rng.normal(size=n) * 5.0
    A = np.vstack([rng.normal(size=(m_eq, n)), rng.normal(size=(m_in, n))])
    b = np.concatenate([rng.normal(size=m_eq), np.abs(rng.normal(size=m_in)) * 0.3])
    cones = [("zero", m_eq), ("nonneg", m_in)]
    return sp.csc_array(np.triu(H)), q, sp.csc_array(A), b, cones, H


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_with_the_programs_own_hessian_the_step_is_its_solution_again(seed):
    P, q, A, b, cones, _ = _random_qp(seed)
    z, y = _clarabel(P, q, A, b, cones)
    assert np.sum(y[3:] > 1e-6) >= 2  # some inequalities are active: the set matters
    step = active_set_step(P, q, A, b, cones, z, y, np.zeros(b.size, dtype=bool))
    assert step is not None and step.fraction == 1.0
    np.testing.assert_allclose(step.z, z, atol=1e-7)
    np.testing.assert_allclose(step.y, y, atol=1e-6)


def test_with_an_indefinite_hessian_the_step_is_the_equality_constrained_minimiser():
    P, q, A, b, cones, H = _random_qp(5)
    z, y = _clarabel(P, q, A, b, cones)
    active = np.concatenate([np.ones(3, dtype=bool), y[3:] > 1e-6])
    A_active, b_active = A.toarray()[active], b[active]
    Z = scipy.linalg.null_space(A_active)
    # Indefinite on the whole space, positive definite on the null space of the active rows.
    rng = np.random.default_rng(9)
    W = rng.normal(size=(H.shape[0], 3))
    H_new = H - 20.0 * W @ W.T
    H_new += Z @ Z.T * (1.0 + max(0.0, -np.linalg.eigvalsh(Z.T @ H_new @ Z).min()))
    assert np.linalg.eigvalsh(H_new).min() < -1.0 and np.linalg.eigvalsh(Z.T @ H_new @ Z).min() > 0.5
    # The null-space minimiser: a particular solution plus the reduced Newton step.
    z_particular = np.linalg.lstsq(A_active, b_active, rcond=None)[0]
    reduced = np.linalg.solve(Z.T @ H_new @ Z, -Z.T @ (H_new @ z_particular + q))
    expected = z_particular + Z @ reduced
    # (The inactive rows ignored, so that none blocks the step.)
    step = active_set_step(sp.csc_array(np.triu(H_new)), q, A, b, cones, z, y, ~active)
    assert step.fraction == 1.0
    np.testing.assert_allclose(step.z, expected, atol=1e-7)
    # Its multipliers, where those of the active inequalities have the right sign; here one has not.
    multipliers = np.linalg.lstsq(A_active.T, -(H_new @ expected + q), rcond=None)[0]
    assert multipliers[3:].min() < -1e-3
    assert step.y is None


def test_the_multipliers_of_a_whole_step_make_it_stationary():
    P, q, A, b, cones, H = _random_qp(5)
    z, y = _clarabel(P, q, A, b, cones)
    active = np.concatenate([np.ones(3, dtype=bool), y[3:] > 1e-6])
    H_new = H + np.diag(np.linspace(0.5, 3.0, H.shape[0]))  # another positive definite Hessian
    step = active_set_step(sp.csc_array(np.triu(H_new)), q, A, b, cones, z, y, ~active)
    assert step.fraction == 1.0 and step.y is not None
    np.testing.assert_allclose(H_new @ step.z + q + A.T @ step.y, 0.0, atol=1e-8)
    np.testing.assert_allclose(A.toarray()[active] @ step.z, b[active], atol=1e-9)
    assert np.all(step.y[~active] == 0.0) and np.all(step.y[3:] >= -1e-8)


def test_a_row_the_step_would_break_joins_the_active_set():
    # min ½ (z1² + z2²) - 4 z1 - 4 z2 subject to z1 <= 1, z2 <= 2, from the point (1, 1) at which a program with
    # more curvature stopped (z1 <= 1 active, multiplier 1): the Newton step of this Hessian goes to (1, 4) and
    # breaks z2 <= 2, which joins the set; the point then solves the system with both rows: (1, 2).
    A = sp.csc_array(np.array([[1.0, 0.0], [0.0, 1.0]]))
    b = np.array([1.0, 2.0])
    step = active_set_step(sp.csc_array(np.eye(2)), np.array([-4.0, -4.0]), A, b, [("nonneg", 2)],
                           np.array([1.0, 1.0]), np.array([1.0, 0.0]), np.zeros(2, dtype=bool))
    np.testing.assert_allclose(step.z, [1.0, 2.0], atol=1e-12)
    np.testing.assert_allclose(step.y, [3.0, 2.0], atol=1e-9)  # ∇ = (z - 4) + y = 0
    assert step.fraction == 1.0


def test_a_step_still_blocked_after_its_rounds_is_cut_at_the_blocking_row(monkeypatch):
    monkeypatch.setattr(active_set_module, "ROUNDS", 1)
    A = sp.csc_array(np.array([[1.0, 0.0], [0.0, 1.0]]))
    step = active_set_step(sp.csc_array(np.eye(2)), np.array([-4.0, -4.0]), A, np.array([1.0, 2.0]),
                           [("nonneg", 2)], np.array([1.0, 1.0]), np.array([1.0, 0.0]), np.zeros(2, dtype=bool))
    np.testing.assert_allclose(step.z, [1.0, 2.0], atol=1e-12)  # where z2 reaches 2 on the way to (1, 4)
    assert step.fraction == pytest.approx(1.0 / 3.0) and step.y is None


def test_a_chain_of_rows_that_block_one_after_another_joins_over_the_rounds(monkeypatch):
    # min ½ |z|² - t·z with t = (1, 2, ..., 7) under z_i <= 1, from the origin: the Newton step to t breaks all
    # seven bounds and each round's ratio test blocks at the one with the largest t left (fractions 1/7, 1/6,
    # 1/5 ... of the remaining way), so the rows join one per round.  Seven rounds reach the KKT point
    # (1, ..., 1) with the multipliers t - 1; fewer leave the step cut (as Goddard's singular arc's were).
    n = 7
    t = np.arange(1.0, n + 1.0)
    args = (sp.csc_array(np.eye(n)), -t, sp.csc_array(np.eye(n)), np.ones(n), [("nonneg", n)], np.zeros(n),
            np.zeros(n), np.zeros(n, dtype=bool))
    step = active_set_step(*args)
    assert active_set_module.ROUNDS >= n
    np.testing.assert_allclose(step.z, np.ones(n), atol=1e-12)
    np.testing.assert_allclose(step.y, t - 1.0, atol=1e-9)
    assert step.fraction == 1.0
    monkeypatch.setattr(active_set_module, "ROUNDS", 4)
    cut = active_set_step(*args)  # the fourth round holds z7, z6, z5 at 1 and is blocked by z4 <= 1 on its way
    assert cut.y is None and cut.fraction == pytest.approx(0.25)
    np.testing.assert_allclose(cut.z, 0.25 * np.array([1.0, 2.0, 3.0, 4.0, 1.0, 1.0, 1.0]), atol=1e-12)


def test_rows_bordered_onto_a_factorisation_solve_the_system_factored_whole():
    # An indefinite quadratic on random rows: the KKT system on 3 rows, then with 4 more bordered onto its
    # factorisation (the Schur complement), against the system on all 7 factored whole.
    rng = np.random.default_rng(11)
    n, m = 9, 7
    M = rng.normal(size=(n, n))
    H = M + M.T
    A = sp.csr_array(rng.normal(size=(m, n)))
    upper = sp.coo_array(np.triu(H))
    strict = upper.row != upper.col
    quadratic = (np.concatenate([upper.row, upper.col[strict]]), np.concatenate([upper.col, upper.row[strict]]),
                 np.concatenate([upper.data, upper.data[strict]]))
    first = np.zeros(m, dtype=bool)
    first[[0, 3, 5]] = True
    base = active_set_module._kkt_system(quadratic, A, first)
    every = np.ones(m, dtype=bool)
    bordered = active_set_module._kkt_system(quadratic, A, every, base=base)
    whole = active_set_module._kkt_system(quadratic, A, every)
    assert isinstance(bordered.factor, active_set_module.BorderedFactor) and bordered.root is base
    assert not isinstance(whole.factor, active_set_module.BorderedFactor)
    np.testing.assert_array_equal(bordered.rows, [0, 3, 5, 1, 2, 4, 6])
    q, b = rng.normal(size=n), rng.normal(size=m)
    z_b, y_b = bordered.solve(q, b)
    z_w, y_w = whole.solve(q, b)
    np.testing.assert_allclose(z_b, z_w, rtol=1e-9, atol=1e-10)
    y_of_b, y_of_w = np.zeros(m), np.zeros(m)
    y_of_b[bordered.rows], y_of_w[whole.rows] = y_b, y_w
    np.testing.assert_allclose(y_of_b, y_of_w, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(H @ z_b + A.T @ y_of_b, -q, atol=1e-9)  # the KKT conditions themselves
    np.testing.assert_allclose(A @ z_b, b, atol=1e-9)


def test_a_bordered_row_that_repeats_an_active_one_gives_the_same_point():
    # A joined row equal to a row already held (a bound and a user's row on the same variable): the Schur complement
    # is the regularisation alone, and the point is still the one of the system factored whole.
    rng = np.random.default_rng(3)
    n = 6
    M = rng.normal(size=(n, n))
    H = M @ M.T + np.eye(n)
    rows = rng.normal(size=(3, n))
    A = sp.csr_array(np.vstack([rows, rows[1:2]]))
    upper = sp.coo_array(np.triu(H))
    strict = upper.row != upper.col
    quadratic = (np.concatenate([upper.row, upper.col[strict]]), np.concatenate([upper.col, upper.row[strict]]),
                 np.concatenate([upper.data, upper.data[strict]]))
    base = active_set_module._kkt_system(quadratic, A, np.array([True, True, False, False]))
    every = np.ones(4, dtype=bool)
    bordered = active_set_module._kkt_system(quadratic, A, every, base=base)
    whole = active_set_module._kkt_system(quadratic, A, every)
    assert isinstance(bordered.factor, active_set_module.BorderedFactor)
    b = np.append(rng.normal(size=3), 0.0)
    b[3] = b[1]
    q = rng.normal(size=n)
    (z_b, y_b), (z_w, y_w) = bordered.solve(q, b), whole.solve(q, b)
    np.testing.assert_allclose(z_b, z_w, atol=1e-12)
    y_of_b = np.zeros(4)
    y_of_b[bordered.rows] = y_b
    np.testing.assert_allclose(H @ z_b + A.T @ y_of_b, -q, atol=1e-9)
    assert y_of_b[1] + y_of_b[3] == pytest.approx(y_w[1] + y_w[3], abs=1e-9)  # (split between the twins)


def test_a_row_it_ignores_is_neither_active_nor_enforced():
    A = sp.csc_array(np.array([[1.0, 0.0], [0.0, 1.0]]))
    step = active_set_step(sp.csc_array(np.eye(2)), np.array([-4.0, -4.0]), A, np.array([1.0, 2.0]),
                           [("nonneg", 2)], np.array([1.0, 1.0]), np.array([1.0, 0.0]), np.array([True, True]))
    np.testing.assert_allclose(step.z, [4.0, 4.0], atol=1e-8)
    assert step.fraction == 1.0


def test_a_step_cut_too_short_or_a_program_with_cones_gives_none(monkeypatch):
    A = sp.csc_array(np.array([[1.0, 0.0], [0.0, 1.0]]))
    args = (sp.csc_array(np.eye(2)), np.array([-4.0, -4.0]), A, np.array([1.0, 2.0]))
    start = (np.array([1.0, 1.0]), np.array([1.0, 0.0]), np.zeros(2, dtype=bool))
    monkeypatch.setattr(active_set_module, "ROUNDS", 1)  # cut at 1 / 3 of its way
    monkeypatch.setattr(active_set_module, "MIN_FRACTION", 0.5)
    assert active_set_step(*args, [("nonneg", 2)], *start) is None
    assert active_set_step(*args, [("soc", 2)], *start) is None


@pytest.fixture(scope="module")
def cart_ipopt():
    solution = shooting_nlp.solve_shooting(cart_pendulum.reference(100))
    assert solution.success
    return solution.cost


@pytest.mark.slow  # IPOPT's 157 iterations and seqcvx's 60 (4 s)
def test_the_cart_pendulums_least_time_converges_at_ipopts_optimum(cart_ipopt):
    result = seqcvx.solve(cart_pendulum.problem(100))
    assert result.success, result.message
    assert result.cost == pytest.approx(cart_ipopt, rel=1e-8)


@pytest.mark.slow  # the cart pendulum's 90-100 iterations (2 s)
def test_without_the_newton_steps_the_cart_pendulum_ends_its_hundred_iterations_above_the_optimum(monkeypatch,
                                                                                                   cart_ipopt):
    # (MAX_ITERATIONS at 2.7e-6 above IPOPT's optimum before the box about grown steps; with it, it stopped after 91
    # iterations 1.2e-6 above, its KKT residual below kkt_tol; with a second correction of a step the first left
    # rejected, after 91 at 4.0e-7 above: the creeping tail each time, where the Newton steps reach 1e-8.)
    monkeypatch.setattr(solve_module._Solve, "newton", lambda self, reference, candidate, best: best)
    result = seqcvx.solve(cart_pendulum.problem(100))
    assert result.iterations >= 85
    assert result.cost > cart_ipopt * (1.0 + 1e-7)


@pytest.mark.slow  # Goddard's rocket twice (4 s)
def test_goddards_singular_tail_is_shorter_with_the_newton_steps(monkeypatch):
    with_newton = seqcvx.solve(references.make_problem("goddard_rocket", 100))
    monkeypatch.setattr(solve_module._Solve, "newton", lambda self, reference, candidate, best: best)
    without = seqcvx.solve(references.make_problem("goddard_rocket", 100))
    assert with_newton.success and without.success
    assert with_newton.cost <= without.cost + 1e-9  # the same optimum or lower (-1.0128369 against -1.0128362)
    assert with_newton.iterations <= 30  # issue 18's target for Goddard (22; 39 with 4 rounds; 50 without)
    assert with_newton.iterations <= without.iterations - 20


def test_newton_points_far_outside_their_model_are_not_tried_again_at_once(monkeypatch):
    """Catalyst mixing's Newton points raise the merit far more than the program's steps lower it: letting the next
    log2(rise) chances pass leaves its iterates as they were with 1 attempt instead of 6.  (The rule was made for the
    ducted fan's 39 attempts; with the Newton steps' iterated corrections that tail is gone, 6 attempts either way.)"""
    attempts = []
    plain_step = subproblem_module.Subproblem.active_set_step

    def counted(self, *args, **kwargs):
        attempts.append(kwargs.get("start") is None)
        return plain_step(self, *args, **kwargs)

    monkeypatch.setattr(subproblem_module.Subproblem, "active_set_step", counted)
    waiting = seqcvx.solve(seqcvx.models.catalyst_mixing(100))
    waited = sum(attempts)
    attempts.clear()
    monkeypatch.setattr(solve_module, "NEWTON_WAIT", 0)
    eager = seqcvx.solve(seqcvx.models.catalyst_mixing(100))
    assert waiting.success and eager.success
    assert waiting.iterations == eager.iterations
    assert waiting.cost == pytest.approx(eager.cost, rel=1e-9)
    assert waited <= sum(attempts) / 2


def test_a_step_whose_model_held_at_the_floor_is_followed_by_a_newton_step(monkeypatch):
    """The hanging chain's tail at the trust weight's floor has ρ near 1, its steps held short by the proximal term
    alone: Newton steps from ρ >= 0.75 end it at IPOPT's optimum in 14 iterations, against 24 from ρ >= 1.2."""
    from published import hanging_chain

    ipopt = shooting_nlp.solve_shooting(hanging_chain.reference(100))
    assert ipopt.success
    result = seqcvx.solve(hanging_chain.problem(100))
    assert result.success and result.cost == pytest.approx(ipopt.cost, rel=1e-9)
    assert result.iterations <= 16
    monkeypatch.setattr(solve_module, "NEWTON_RHO", 1.2)
    later = seqcvx.solve(hanging_chain.problem(100))
    assert later.success and later.iterations >= result.iterations + 6


@pytest.mark.slow  # the ducted fan twice (55 and 18 iterations) and IPOPT once: 3 s
def test_corrections_from_the_point_the_last_reached_end_the_ducted_fans_creeping_tail(monkeypatch):
    """The ducted fan's tail crept 35 iterations at ρ = 2, its Newton points raising the merit: corrected once they
    still broke the dynamics by 1e-5 under weights of 1e3; corrected again from where the first correction ended
    (the dynamics' shift added to the defect there) they lower the merit 28 times as much as the program's step."""
    from published import ducted_fan

    ipopt = shooting_nlp.solve_shooting(ducted_fan.reference(100))
    assert ipopt.success
    corrected = seqcvx.solve(ducted_fan.problem(100))
    assert corrected.success and corrected.iterations <= 25  # 18
    assert corrected.cost == pytest.approx(ipopt.cost, rel=1e-7)
    monkeypatch.setattr(solve_module, "NEWTON_CORRECTIONS", 1)
    once = seqcvx.solve(ducted_fan.problem(100))
    assert once.success and once.iterations >= 40  # 55
    assert once.cost == pytest.approx(ipopt.cost, rel=1e-7)
