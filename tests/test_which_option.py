"""The README's "Which option do I change?" table, row by row: each remedy does what the table says.

The first remedy of the first row (the weight the message names) is shown by
``test_an_oversized_penalty_weight_is_named_in_the_message_with_a_weight_that_works`` in
``test_statuses_and_errors.py``; the rest is here.
"""

import inspect
import re
import sys
from pathlib import Path

import numpy as np
import pytest

import seqcvx
from seqcvx.iteration import outcome

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
SECTION = README.split("## Which option do I change?", 1)[1].split("\n## ", 1)[0]


def test_the_table_names_real_statuses_and_options():
    rows = [line for line in SECTION.splitlines() if line.startswith("| it ")]
    statuses = [re.search(r"`([A-Z_]+)`", row).group(1) for row in rows]
    assert statuses == ["MAX_ITERATIONS", "INFEASIBLE", "INFEASIBLE_CONSTRAINTS", "SIMULATION_MISMATCH",
                        "SUBPROBLEM_FAILED"]
    assert all(status in seqcvx.Status.__members__ for status in statuses)
    options = set(re.findall(r"`([a-z_]+)`", SECTION)) - {"x", "u"}
    solve_options = set(list(inspect.signature(seqcvx.solve).parameters)[1:])
    problem_options = set(inspect.signature(seqcvx.Problem).parameters)
    assert options <= solve_options | problem_options | {"result", "solve"}, options - solve_options - problem_options
    assert "over 20 times the largest multiplier" in SECTION and outcome.HEAVY_PENALTY == 20.0
    assert "four times the multiplier" in SECTION and "virtual_weight={4.0 * largest:.3g}" in \
        Path(outcome.__file__).read_text(encoding="utf-8")


@pytest.mark.slow  # the hang glider twice: 66 and 53 iterations, 4 s
def test_default_scales_far_below_the_states_hold_the_iteration_back_and_auto_scale_converges():
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
    from published import hang_glider

    held = seqcvx.solve(hang_glider.problem(100))
    assert held.success and held.problem.x_scale[0] == 1.0
    assert np.max(held.x[:, 0]) > 1000.0  # the range, on a scale of 1
    scaled = seqcvx.solve(hang_glider.problem(100), auto_scale=True)
    # (measured 53 against 66; 51 against 82 before the Newton steps on the active set and their corrections)
    assert scaled.success and scaled.iterations <= held.iterations - 10
    assert scaled.cost == pytest.approx(held.cost, rel=1e-6)  # the same optimum, reached sooner


@pytest.mark.slow  # 100 iterations held back: 3 s
def test_a_weight_below_the_multipliers_holds_the_iteration_back_and_raising_it_converges():
    held = seqcvx.solve(seqcvx.electric_car(50), virtual_weight=10.0)
    assert held.status is seqcvx.Status.MAX_ITERATIONS
    assert held.history[-1].multiplier > 10.0  # the weight is below the multipliers ...
    residual = float(re.search(r"residual virtual control \(nonlinear defect\) largest ([0-9.e+-]+)",
                               held.message).group(1))
    assert residual > 0.1  # ... and the message shows a large residual virtual control
    raised = seqcvx.solve(seqcvx.electric_car(50), virtual_weight=300.0)
    assert raised.success and raised.history[-1].multiplier < 300.0
    assert raised.cost == pytest.approx(23.1171166, rel=1e-6)


@pytest.mark.parametrize("options", [dict(max_iterations=40), dict(virtual_weight=3000.0, max_iterations=40),
                                     # OSQP's less accurate steps: its restoration is stationary after 43 (2.5 s)
                                     pytest.param(dict(solver="osqp", max_iterations=60), marks=pytest.mark.slow)])
def test_an_infeasible_car_stays_infeasible_under_other_options(options):
    result = seqcvx.solve(seqcvx.electric_car(50, duration=3.0), **options)
    assert result.status is seqcvx.Status.INFEASIBLE
    where = re.search(r"in state '(\w+)' on interval \d+ \(t = ", result.message)
    assert where and where.group(1) in result.problem.state_names
    # The restoration minimised the squared infeasibility: what remains is spread over the intervals.
    assert np.sum(np.abs(result.defect / result.problem.x_scale)) > 0.1
    assert "feasibility restoration" in result.message


def test_the_same_car_with_a_longer_horizon_is_solved():
    assert seqcvx.solve(seqcvx.electric_car(50, duration=10.0)).success


def test_a_too_coarse_flow_is_fixed_by_more_substeps_or_more_intervals():
    coarse = seqcvx.solve(seqcvx.electric_car(50, substeps=2))
    assert coarse.status is seqcvx.Status.SIMULATION_MISMATCH and coarse.simulation.max_node_error > 1e-6
    more_substeps = seqcvx.solve(seqcvx.electric_car(50, substeps=8))
    more_intervals = seqcvx.solve(seqcvx.electric_car(200, substeps=2))
    assert more_substeps.success and more_substeps.simulation.max_node_error < 1e-6
    assert more_intervals.success and more_intervals.simulation.max_node_error < 1e-6


def _contradictory():
    """x' = u cannot reach x = 5 in 1 s within the box |x| <= 1: the convex constraints alone contradict."""
    import cvxpy as cp

    return seqcvx.Problem(lambda x, u: u.copy(), [0.0], n_u=1, horizon=1.0, N=10,
                          objective=lambda X, U: cp.sum_squares(U), constraints=lambda X, U: [X[-1, 0] == 5.0],
                          x_bounds=([-1.0], [1.0]))


@pytest.mark.parametrize("solver", ["clarabel", "osqp"])
def test_contradictory_constraints_are_named_whichever_the_solver(solver):
    result = seqcvx.solve(_contradictory(), solver=solver)
    assert result.status is seqcvx.Status.INFEASIBLE_CONSTRAINTS
    assert "'constraints' item 0 (X[10, 0] == 5.0) and the upper bound x_bounds[1][0] = 1 of 'x[0]' at node 10 " \
           "cannot hold together" in result.message
    assert "solver" not in result.message


def test_a_failing_solver_is_replaced_by_the_other(monkeypatch):
    """Clarabel made to report a numerical error on every subproblem: SUBPROBLEM_FAILED naming it;
    OSQP then solves the same car to the optimum."""
    from seqcvx.backends import BackendSolution, make_backend
    from seqcvx.iteration import subproblem

    class Failing:
        name = "clarabel"

        def solve(self, program, **options):
            return BackendSolution("numerical_error", None, 0.0)

    real = make_backend
    monkeypatch.setattr(subproblem, "make_backend", lambda name: Failing() if name == "clarabel" else real(name))
    failed = seqcvx.solve(seqcvx.electric_car(50), solver="clarabel")
    assert failed.status is seqcvx.Status.SUBPROBLEM_FAILED
    assert "solver 'clarabel' returned ['numerical_error']" in failed.message
    other = seqcvx.solve(seqcvx.electric_car(50), solver="osqp")
    assert other.success and other.cost == pytest.approx(23.1171166, rel=1e-6)
