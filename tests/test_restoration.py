"""Issue 18, item 1: feasibility restoration.

When the iteration stalls on infeasibility it minimises the squared scaled infeasibility alone
(:class:`~seqcvx.iteration.penalty.SquaredInfeasibility`), the first time from the guess, and returns to the
objective once feasible; INFEASIBLE only where that restoration is stationary at a positive infeasibility.
The references are IPOPT's, on the same transcription from the same guess (``examples/published``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

import seqcvx
from seqcvx.iteration.penalty import SquaredInfeasibility
from seqcvx.transcription.path import ElasticRows

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from published import planar_quadrotor, zermelo  # noqa: E402

#: IPOPT on the quadrotor's transcription from the default guess (examples/published/planar_quadrotor.py).
QUADROTOR_IPOPT = 203.40752158262663


@pytest.mark.slow  # 52 iterations: 8 s
def test_the_quadrotor_from_the_default_guess_reaches_ipopts_optimum():
    # Before the restoration: INFEASIBLE after 10 iterations (and, restored from where it stalled, a stationary
    # squared infeasibility of 0.11 with the path through the disc).
    result = seqcvx.solve(planar_quadrotor.problem(50))
    assert result.success, result.message
    assert result.cost == pytest.approx(QUADROTOR_IPOPT, rel=1e-8)
    keep_out = planar_quadrotor.keep_out(result.x, np.zeros((51, 2)))
    assert np.max(keep_out) <= 1e-7


@pytest.mark.parametrize("problem, where", [
    (lambda: zermelo.problem(50, latest=4.0), "Zermelo within T <= 4 (it needs 5.46)"),
    (lambda: seqcvx.electric_car(50, duration=3.0), "the car over 100 m in 3 s"),
])
def test_an_infeasible_problem_ends_at_a_stationary_infeasibility_within_forty_iterations(problem, where):
    result = seqcvx.solve(problem(), max_iterations=40)
    assert result.status is seqcvx.Status.INFEASIBLE, where
    assert "a feasibility restoration (iterations" in result.message
    assert "stopped where it is stationary" in result.message
    assert np.max(np.abs(result.defect / result.problem.x_scale)) > 1e-3


def test_a_restoration_its_model_sees_through_is_not_declared_infeasible():
    """The electrical vehicle (feasible: IPOPT's 1228.70) with its current scaled by 30 A: its restoration creeps,
    and at the trust weight's floor the Gauss-Newton model removes all of the squared infeasibility, though only a
    thousandth of that step confirms a reduction (0.1 % of it, ρ = 0.53).  Judged by that step's 0.1 % it was
    declared INFEASIBLE after 59 iterations; the model, not yet stationary, keeps the restoration going: the
    iteration limit is what ends it."""
    from published import electrical_vehicle

    vehicle = electrical_vehicle.problem(100)
    scaled = seqcvx.Problem(vehicle.dynamics, vehicle.x0, n_u=1, horizon=1.0, N=100, objective=vehicle.objective,
                            constraints=vehicle.constraints, initial_guess=np.full((100, 1), 0.1), u_scale=[30.0])
    result = seqcvx.solve(scaled)
    assert result.status is seqcvx.Status.MAX_ITERATIONS, result.message
    assert not result.success and "infeasible" not in result.message


def test_the_squared_infeasibility_and_its_model():
    measure = SquaredInfeasibility(2, 1)
    defect = np.array([[3.0, -4.0], [0.0, 1.0]])
    rows = ElasticRows(node=np.array([0, 1]), interval=np.array([0, 1]), name=np.array([0, 0]),
                       coefficients=np.zeros((2, 3)), value=np.array([2.0, -5.0]), position=np.zeros(2))
    assert measure.merit(defect, rows) == pytest.approx(0.5 * (9 + 16 + 1) + 0.5 * 4)
    assert measure.model(defect, rows, np.array([1.0, 0.0])) == pytest.approx(0.5 * 26 + 0.5)
    assert measure.squared and not measure.update(None, True, rows, None, np.zeros(2))


def test_a_convex_solver_failing_about_an_infeasible_reference_starts_a_restoration_not_a_failure(monkeypatch):
    """About an infeasible reference the penalties' program can defeat the convex solver at every trust weight (PIQP
    at its iteration limit on the car in 7.4 s at N = 20, before the terminal equalities joined the Riccati
    recursion); at the weight's ceiling the restoration's program takes over instead of SUBPROBLEM_FAILED.  Here a
    back-end fails every optimality-phase program after the fifth, and the car in 7.4 s (out of reach: its edge
    lies near 7.6 s at N = 20) ends INFEASIBLE from its restoration."""
    from seqcvx.backends import BackendSolution, make_backend
    from seqcvx.iteration import solve as solve_module
    from seqcvx.iteration import subproblem

    restoring = [False]
    calls = [0]

    class FailingOutsideRestorations:
        def __init__(self, inner):
            self.inner, self.name = inner, inner.name

        def solve(self, program, **options):
            calls[0] += 1
            if calls[0] > 5 and not restoring[0]:
                return BackendSolution(status="max_iterations", z=None, solver_time=0.0)
            return self.inner.solve(program, **options)

    begin = solve_module._Solve.begin_restoration

    def begin_restoration(self, reference, iteration):
        restoring[0] = True
        return begin(self, reference, iteration)

    monkeypatch.setattr(subproblem, "make_backend", lambda name: FailingOutsideRestorations(make_backend(name)))
    monkeypatch.setattr(solve_module._Solve, "begin_restoration", begin_restoration)
    result = seqcvx.solve(seqcvx.electric_car(20, duration=7.4), max_iterations=60)
    assert result.status is seqcvx.Status.INFEASIBLE, result.message
    assert "a feasibility restoration (iterations" in result.message
    failed = [record.iteration for record in result.history if record.subproblem_status == "max_iterations"]
    first = int(result.message.split("a feasibility restoration (iterations ")[1].split("-")[0])
    assert failed and max(failed) < first  # the failures came first, at the weight's ceiling, then the restoration
    assert result.history[first - 2].trust_weight >= 1e6
