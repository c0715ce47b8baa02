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


def test_the_squared_infeasibility_and_its_model():
    measure = SquaredInfeasibility(2, 1)
    defect = np.array([[3.0, -4.0], [0.0, 1.0]])
    rows = ElasticRows(node=np.array([0, 1]), interval=np.array([0, 1]), name=np.array([0, 0]),
                       coefficients=np.zeros((2, 3)), value=np.array([2.0, -5.0]), position=np.zeros(2))
    assert measure.merit(defect, rows) == pytest.approx(0.5 * (9 + 16 + 1) + 0.5 * 4)
    assert measure.model(defect, rows, np.array([1.0, 0.0])) == pytest.approx(0.5 * 26 + 0.5)
    assert measure.squared and not measure.update(None, True, rows, None, np.zeros(2))


def test_a_convex_solver_failing_about_an_infeasible_reference_starts_a_restoration_not_a_failure():
    """The car over 100 m in 7.4 s on 20 intervals (out of reach: its edge lies near 7.6 s there) drives PIQP to its
    iteration limit about the optimality phase's infeasible reference at every trust weight; at the ceiling the
    restoration's program takes over (before: SUBPROBLEM_FAILED after 27 iterations) and finds the infeasibility
    stationary."""
    result = seqcvx.solve(seqcvx.electric_car(20, duration=7.4), engine="casadi")
    assert result.status is seqcvx.Status.INFEASIBLE, result.message
    assert "a feasibility restoration (iterations" in result.message
    failed = [record.iteration for record in result.history if record.subproblem_status == "max_iterations"]
    first = int(result.message.split("a feasibility restoration (iterations ")[1].split("-")[0])
    assert failed and max(failed) < first  # the failures came first, at the weight's ceiling, then the restoration
    assert result.history[first - 2].trust_weight >= 1e6
