"""Honest outcomes: statuses for failed solves, and clear errors for bad input."""

import cvxpy as cp
import numpy as np
import pytest

import seqcvx
from seqcvx.backends import available_solvers


def _integrator(**overrides):
    """x' = u from 0 to 1 in 1 s: the least-effort control is constant 1."""
    options = dict(n_u=1, horizon=1.0, N=10, objective=lambda X, U: cp.sum_squares(U),
                   constraints=lambda X, U: [X[-1, 0] == 1.0])
    options.update(overrides)
    return seqcvx.Problem(lambda x, u: u.copy(), [0.0], **options)


def test_a_linear_problem_is_solved_exactly():
    result = seqcvx.solve(_integrator())
    assert result.success, result.message
    np.testing.assert_allclose(result.u, 1.0, atol=1e-5)
    assert result.cost == pytest.approx(10.0, rel=1e-8)
    assert result.simulation.x[-1, 0] == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("overrides", [dict(duration=3.0), dict(current_limit=1.0)])
def test_out_of_reach_targets_are_reported_infeasible(overrides):
    result = seqcvx.solve(seqcvx.electric_car(100, **overrides), max_iterations=30)
    assert not result.success
    assert result.status is seqcvx.Status.INFEASIBLE
    assert "appears infeasible" in result.message and "interval" in result.message
    assert result.history[-1].defect > 1e-2


def test_the_iteration_limit_is_not_a_success():
    result = seqcvx.solve(seqcvx.electric_car(100), max_iterations=3)
    assert result.status is seqcvx.Status.MAX_ITERATIONS
    assert not result.success
    assert result.iterations == 3
    assert "largest scaled defect" in result.message


def test_a_too_coarse_flow_is_caught_by_the_resimulation():
    problem = seqcvx.electric_car(10, substeps=2)
    result = seqcvx.solve(problem)
    assert result.status is seqcvx.Status.SIMULATION_MISMATCH
    assert not result.success
    assert result.simulation.max_node_error > 1e-6


def test_every_status_carries_a_message():
    for status in seqcvx.Status:
        assert status.message == status.value and len(status.message) > 20
    assert [s for s in seqcvx.Status if s is seqcvx.Status.CONVERGED] == [seqcvx.Status.CONVERGED]


def test_results_are_deterministic():
    first = seqcvx.solve(seqcvx.electric_car(50))
    second = seqcvx.solve(seqcvx.electric_car(50))
    np.testing.assert_array_equal(first.u, second.u)
    np.testing.assert_array_equal(first.x, second.x)


@pytest.mark.parametrize(
    ("call", "error", "match"),
    [
        (lambda: _integrator(N=0), seqcvx.ProblemDefinitionError, "'N' must be an integer >= 1"),
        (lambda: _integrator(horizon=-1.0), seqcvx.ProblemDefinitionError, "'horizon' must be finite and positive"),
        (lambda: _integrator(horizon=np.inf), seqcvx.ProblemDefinitionError, "'horizon'"),
        (lambda: seqcvx.Problem(lambda x, u: u, [[0.0]], n_u=1, horizon=1.0, N=3,
                                objective=lambda X, U: X[-1, 0]),
         seqcvx.ProblemDefinitionError, "'x0' must only have one dimension"),
        (lambda: _integrator(u_bounds=([1.0], [0.0])), seqcvx.ProblemDefinitionError, "lower > upper"),
        (lambda: _integrator(x_scale=[0.0]), seqcvx.ProblemDefinitionError, "'x_scale' must be finite and positive"),
        (lambda: _integrator(substeps=3), seqcvx.ProblemDefinitionError, "'substeps' must be an even integer"),
        (lambda: seqcvx.Problem(lambda x, u: np.hstack([u, u]), [0.0], n_u=1, horizon=1.0, N=3,
                                objective=lambda X, U: X[-1, 0]),
         seqcvx.DynamicsError, r"'dynamics' returned shape \(2, 2\)"),
        (lambda: seqcvx.Problem(lambda x, u: np.full_like(x, np.nan), [0.0], n_u=1, horizon=1.0, N=3,
                                objective=lambda X, U: X[-1, 0]),
         seqcvx.DynamicsError, "returned nan for state 0"),
        (lambda: seqcvx.solve(_integrator(), solver="gurobi-xyz"), seqcvx.SolverUnavailableError,
         "'solver' must be one of"),
        (lambda: seqcvx.solve(_integrator(objective=lambda X, U: -cp.sum_squares(U))),
         seqcvx.ConstraintError, "'objective' is not convex"),
        (lambda: seqcvx.solve(_integrator(constraints=lambda X, U: [cp.square(X[-1, 0]) == 1.0])),
         seqcvx.ConstraintError, "'constraints' item 0 is not convex"),
        (lambda: seqcvx.solve(_integrator(), initial_guess=np.zeros((9, 1))),
         seqcvx.ProblemDefinitionError, r"'initial_guess' must have shape \(10, 1\)"),
        (lambda: seqcvx.solve(_integrator(), max_iterations=0), seqcvx.ProblemDefinitionError,
         "'max_iterations'"),
        (lambda: seqcvx.solve(_integrator(), derivatives="exact"), seqcvx.ProblemDefinitionError,
         "'derivatives' must be one of"),
        (lambda: seqcvx.electric_car(10, M=-250.0), seqcvx.ProblemDefinitionError, "'M' \\(mass\\) must be > 0"),
        (lambda: seqcvx.electric_car(10, L_m=0.0), seqcvx.ProblemDefinitionError, "'L_m'"),
        (lambda: seqcvx.electric_car(10, current_limit=0.0), seqcvx.ProblemDefinitionError, "'current_limit'"),
        (lambda: seqcvx.electric_car(10, mass=250.0), seqcvx.ProblemDefinitionError, "unknown car parameter"),
    ],
)
def test_bad_input_gets_a_clear_error(call, error, match):
    with pytest.raises(error, match=match):
        call()


def test_both_back_ends_are_installed():
    assert {"clarabel", "osqp"} <= set(available_solvers())


def test_contradictory_constraints_end_in_a_failed_subproblem():
    # x' = u with |u| <= 1 cannot reach x = 5 in 1 s; the box makes every subproblem infeasible.
    problem = _integrator(constraints=lambda X, U: [X[-1, 0] == 5.0], x_bounds=([-1.0], [1.0]))
    result = seqcvx.solve(problem)
    assert result.status is seqcvx.Status.SUBPROBLEM_FAILED
    assert not result.success
    assert "infeasible" in result.message
