"""Issue 18, item 7 and the verification's own fixes: default scales derived from the guess (and again once the
iterate outgrows them), a default flow made finer until the re-simulation verifies it, a restoration judged by its
squared infeasibility, and central differences that do not blame a smooth function curving within their step.

The references are IPOPT's, on the same transcription (with the substeps seqcvx ended with) from the same guess.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest

import seqcvx
from seqcvx.iteration.scaling import OUTGROWN, guess_scales, outgrown_scales
from seqcvx.transcription.flow_model import FlowModel

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
import shooting_nlp  # noqa: E402
from published import hang_glider, hypersensitive  # noqa: E402


def _ipopt(module, N: int, substeps: int) -> float:
    """IPOPT's optimum of ``module``'s transcription on N intervals with ``substeps`` RK4 steps per interval."""
    solution = shooting_nlp.solve_shooting(replace(module.reference(N), substeps=substeps))
    assert solution.success, solution.status
    return solution.cost


def _drift(x0: float = 0.0, **options) -> seqcvx.Problem:
    """x' = (1, u): a clock that travels 40 over the horizon and a state the control drives (from x0)."""
    return seqcvx.Problem(lambda x, u: np.stack([np.ones(len(x)), u[:, 0]], axis=1), [0.0, x0], n_u=1,
                          horizon=40.0, N=10, objective=lambda X, U: cp.sum_squares(U), **options)


def test_default_scales_come_from_the_guess_given_ones_are_kept():
    problem = _drift(x0=0.5, x_bounds=([-np.inf, 0.001], [np.inf, np.inf]))
    model = FlowModel(problem)
    x = np.stack([np.linspace(0.0, 40.0, 11), np.full(11, 0.5)], axis=1)
    w = np.full((10, 1), 3.0)
    scaled = guess_scales(problem, model, x, w)
    # The clock: its largest magnitude along the guess (Problem's default was 1); the state bounded by 0.001: 0.5,
    # not the bound; the unbounded control: the guess's 3.
    assert np.array_equal(problem.x_scale, [1.0, 0.001]) and np.array_equal(problem.u_scale, [1.0])
    assert np.array_equal(scaled.x_scale, [40.0, 0.5]) and np.array_equal(scaled.u_scale, [3.0])
    given = _drift(x_scale=[2.0, 3.0], u_scale=[5.0])
    assert guess_scales(given, FlowModel(given), x, w) is given


def test_a_state_zero_along_the_guess_is_scaled_by_its_rate_over_the_horizon():
    problem = _drift()
    model = FlowModel(problem)
    scaled = guess_scales(problem, model, np.zeros((11, 2)), np.zeros((10, 1)))
    assert np.array_equal(scaled.x_scale, [40.0, 1.0])  # the clock moves at 1 for 40 s; the other does not move


def test_a_derived_scale_is_derived_anew_once_outgrown_and_a_given_one_never():
    problem = _drift().with_scales(np.array([2.0, 1.0]), np.array([1.0]))
    x = np.zeros((11, 2))
    x[:, 0] = np.linspace(0.0, 0.9 * OUTGROWN * 2.0, 11)
    assert outgrown_scales(problem, x, np.zeros((10, 1))) is None
    x[-1, 0], x[3, 1] = 50.0, -0.5
    assert np.array_equal(outgrown_scales(problem, x, np.zeros((10, 1))).x_scale, [50.0, 1.0])
    given = _drift(x_scale=[2.0, 1.0])
    assert outgrown_scales(given, x, np.full((10, 1), 20.0)).x_scale.tolist() == [2.0, 1.0]  # only u is derived
    assert outgrown_scales(given, x, np.full((10, 1), 20.0)).u_scale.tolist() == [20.0]


@pytest.mark.slow  # 38 iterations and IPOPT: 5 s
def test_the_hang_glider_reaches_ipopts_optimum_once_its_scales_follow_the_iterate():
    # Without auto_scale: 82 iterations (the x scale 1 for a range of 1248 m); with it 51 (38, to 1e-10 of IPOPT,
    # before the trust weight fell tenfold under exact models; now it stops 1.1e-7 short, within issue 18's 1e-6).
    result = seqcvx.solve(hang_glider.problem(100), auto_scale=True)
    assert result.success, result.message
    assert result.iterations <= 60
    assert result.problem.x_scale[0] > 100.0 and hang_glider.problem(100).x_scale[0] == 1.0
    assert result.cost == pytest.approx(_ipopt(hang_glider, 100, result.problem.substeps), rel=1e-6)


def test_without_auto_scale_the_problems_scales_are_used():
    problem = _drift()
    result = seqcvx.solve(problem, initial_guess=np.full((10, 1), 3.0))
    assert result.success and np.array_equal(result.problem.x_scale, problem.x_scale)
    scaled = seqcvx.solve(problem, initial_guess=np.full((10, 1), 3.0), auto_scale=True)
    assert scaled.success and scaled.problem.x_scale[0] == pytest.approx(40.0)
    assert scaled.cost == pytest.approx(result.cost, abs=1e-9)
    with pytest.raises(seqcvx.ProblemDefinitionError, match="'auto_scale' must be True or False, got 1"):
        seqcvx.solve(problem, auto_scale=1)


def test_a_default_flow_too_coarse_for_the_dynamics_is_made_finer_until_it_verifies():
    problem = hypersensitive.problem(400)
    assert problem.substeps == 2 and not problem.substeps_given
    result = seqcvx.solve(problem)
    # With 2 substeps the converged nodes disagreed with the re-simulation by 1.2e-5 (SIMULATION_MISMATCH).
    assert result.success, result.message
    substeps = result.problem.substeps
    assert substeps > 2 and problem.substeps == 2
    assert f"substeps were raised from 2 to {substeps}" in result.message
    assert result.simulation.max_node_error < 1e-6
    assert result.cost == pytest.approx(_ipopt(hypersensitive, 400, substeps), rel=1e-8)
    assert result.cost != pytest.approx(_ipopt(hypersensitive, 400, 2), rel=1e-6)  # another transcription


def test_given_substeps_are_the_users_transcription_and_are_kept():
    result = seqcvx.solve(seqcvx.electric_car(10, substeps=2))
    assert result.status is seqcvx.Status.SIMULATION_MISMATCH
    assert result.problem.substeps == 2 and "raised" not in result.message


def test_a_smooth_function_curving_within_the_difference_step_is_not_called_unsafe():
    """A smoothed max(0, sin(t))² of width 1e-3 at t = 0 on a clock scaled by 200 s: the central difference's step
    (1.2e-3 s) spans the curve; complex step is right, and the finer difference agrees with it."""
    def f(x, u):
        s = np.sin(2 * np.pi * x[:, 1] / 10.0)
        return np.stack([0.5 * s * (s + np.sqrt(s * s + 1e-6)) - u[:, 0], np.ones(len(x))], axis=1)

    problem = seqcvx.Problem(f, [0.0, 0.0], n_u=1, horizon=200.0, N=20, objective=lambda X, U: cp.sum_squares(U),
                             x_scale=[1.0, 200.0])
    report = seqcvx.check_derivatives(problem, random_points=0)
    assert report.ok, report.message
    unsafe = seqcvx.Problem(lambda x, u: np.stack([np.abs(x[:, 1] - 1.0) + u[:, 0], np.ones(len(x))], axis=1),
                            [0.0, 0.0], n_u=1, horizon=20.0, N=20, objective=lambda X, U: cp.sum_squares(U),
                            x_scale=[1.0, 20.0])
    found = seqcvx.check_derivatives(unsafe, random_points=0)
    assert not found.ok and found.mismatches[0].comparison == "complex step vs central difference"


def test_a_step_to_where_the_dynamics_are_not_finite_is_rejected_and_the_next_is_shorter():
    """log(3 - x) is NaN beyond x = 3: steps end there (before, the solve raised a DynamicsError at the candidate);
    each is rejected, a rejected step's successor boxed to half of it, and the solve goes on from the last
    accepted iterate."""
    def f(x, u):
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.stack([u[:, 0], np.log(3.0 - x[:, 0])], axis=1)

    problem = seqcvx.Problem(f, [0.0, 0.0], n_u=1, horizon=1.0, N=20, u_bounds=([-20.0], [20.0]),
                             objective=lambda X, U: cp.square(X[-1, 0] - 5) + 0.01 * cp.sum_squares(U),
                             constraints=lambda X, U: [X[-1, 1] >= -1.0])
    result = seqcvx.solve(problem, max_iterations=6)
    outright = {h.iteration: h for h in result.history if h.merit == np.inf}
    assert len(outright) >= 2 and not any(h.accepted for h in outright.values())
    successive = [(outright[i], outright[i + 1]) for i in outright if i + 1 in outright]
    assert successive and all(second.step <= 0.5 * first.step * (1 + 1e-6) for first, second in successive)
    assert result.status is seqcvx.Status.MAX_ITERATIONS and np.all(result.x[:, 0] < 3.0)
