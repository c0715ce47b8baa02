"""Initial guesses (:mod:`seqcvx.iteration.guess`): a dict with states, controls, final time and parameters, a previous
Result as a warm start, and the named errors for a guess that does not fit, raised before anything is simulated."""

from __future__ import annotations

import functools

import cvxpy as cp
import numpy as np
import pytest

import seqcvx
from seqcvx.iteration.guess import GUESS_KEYS
from seqcvx.models import min_time_double_integrator

BOUNDS = (5.0, 20.0)


@functools.cache
def min_time() -> seqcvx.Result:
    result = seqcvx.solve(min_time_double_integrator(20))
    assert result.success
    return result


@functools.cache
def gear_car() -> seqcvx.Result:
    result = seqcvx.solve(seqcvx.electric_car(60, gear_ratio_bounds=BOUNDS))
    assert result.success
    return result


def test_a_dict_guess_uses_its_final_time_states_and_parameters():
    best = min_time()
    problem = min_time_double_integrator(20)
    # The optimal controls with the optimal final time: already the answer.
    exact = seqcvx.solve(problem, initial_guess={"u": best.u, "final_time": best.final_time})
    assert exact.success and exact.iterations <= 2 and exact.final_time == pytest.approx(2.0, abs=1e-6)
    # The same controls over the default final time (the middle of the horizon) are not: the final time counted.
    default_time = seqcvx.solve(problem, initial_guess={"u": best.u})
    assert default_time.success and default_time.iterations >= exact.iterations + 3
    # States as well: the optimal nodes with zero controls start nearer than zero controls alone.
    with_states = seqcvx.solve(problem, initial_guess={"x": best.x, "u": np.zeros((20, 1)), "final_time": 2.0})
    without = seqcvx.solve(problem, initial_guess={"u": np.zeros((20, 1)), "final_time": 2.0})
    assert with_states.success and without.success
    assert with_states.history[0].merit != without.history[0].merit  # a different first subproblem
    assert with_states.final_time == pytest.approx(2.0, abs=1e-6) and without.final_time == pytest.approx(2.0, abs=1e-6)
    # Parameters: the car's optimal ratio with its controls is the answer; the controls alone, from the middle of
    # the ratio's bounds, are not.
    car = gear_car()
    free = seqcvx.electric_car(60, gear_ratio_bounds=BOUNDS)
    at_ratio = seqcvx.solve(free, initial_guess={"u": car.u, "parameters": car.parameters})
    assert at_ratio.success and at_ratio.iterations <= 2
    # K_r sits where the energy is flat (it agrees to 1e-9): its own error is about the square root of that.
    assert at_ratio.parameters == pytest.approx(car.parameters, rel=1e-6)
    middle = seqcvx.solve(free, initial_guess={"u": car.u})
    assert middle.success and middle.iterations >= at_ratio.iterations + 3
    assert middle.cost == pytest.approx(car.cost, rel=1e-8)


def test_a_result_is_a_warm_start_with_its_final_time_and_parameters():
    for result, problem in ((gear_car(), seqcvx.electric_car(60, gear_ratio_bounds=BOUNDS)),
                            (min_time(), min_time_double_integrator(20))):
        warm = seqcvx.solve(problem, initial_guess=result)
        assert warm.success and warm.iterations <= 3, (problem.name, warm.iterations)
        assert warm.cost == pytest.approx(result.cost, rel=1e-9)
        assert warm.final_time == pytest.approx(result.final_time, rel=1e-9)
        np.testing.assert_allclose(warm.parameters, result.parameters, rtol=1e-6)  # flat in K_r: see above
    assert GUESS_KEYS == ("x", "u", "final_time", "parameters")


class _Counted:
    """x' = g u with a gain g (RK4 is exact on it: two substeps do): counts the calls made after the problem was
    built."""

    def __init__(self) -> None:
        self.calls = 0

    def __call__(self, x, u, p):
        self.calls += 1
        return p * u


def _counted_problem(**options) -> tuple[seqcvx.Problem, _Counted]:
    dynamics = _Counted()
    problem = seqcvx.Problem(dynamics, [0.0], n_u=1, horizon=(0.5, 2.0), N=10, n_p=1, p_bounds=([0.5], [2.0]),
                             objective=lambda X, U, T, P: cp.sum_squares(U) + T,
                             constraints=lambda X, U, T, P: [X[-1, 0] == 1.0], parameter_names=("gain",), substeps=2,
                             **options)
    dynamics.calls = 0
    return problem, dynamics


@pytest.mark.parametrize(("guess", "match"), [
    ({"controls": np.zeros((10, 1))}, r"'initial_guess' has unknown keys \['controls'\]; known: \['x', 'u', "
                                      r"'final_time', 'parameters'\]"),
    ({"x": np.zeros((11, 1))}, r"'initial_guess' with states 'x' needs the controls 'u' too"),
    ({"parameters": [3.0]}, r"'initial_guess\['parameters'\]' violates 'p_bounds' at parameter 0 \('gain'\): 3.0 is "
                            r"outside \[0.5, 2.0\]"),
    ({"parameters": [0.4]}, r"'initial_guess\['parameters'\]' violates 'p_bounds'"),
    ({"parameters": [1.0, 1.0]}, r"'initial_guess\['parameters'\]' must have shape \(1,\), got \(2,\)"),
    ({"parameters": "fast"}, r"'initial_guess\['parameters'\]' must be 1 numbers, got 'fast'"),
    ({"parameters": [np.nan]}, r"'initial_guess\['parameters'\]' must be finite"),
    ({"final_time": 2.5}, r"'initial_guess\['final_time'\]' must lie in the horizon \[0.5, 2.0\] s, got 2.5"),
    ({"final_time": 0.1}, r"'initial_guess\['final_time'\]' must lie in the horizon"),
    ({"final_time": -1.0}, r"'initial_guess\['final_time'\]' must be finite and positive, got -1.0"),
    ({"final_time": np.nan}, r"'initial_guess\['final_time'\]' must be finite and positive, got nan"),
    ({"final_time": "late"}, r"'initial_guess\['final_time'\]' must be a number of seconds, got 'late'"),
    ({"u": np.zeros((9, 1))}, r"'initial_guess\['u'\]' must have shape \(10, 1\), got \(9, 1\)"),
    ({"x": np.zeros((10, 1)), "u": np.zeros((10, 1))}, r"'initial_guess\['x'\]' must have shape \(11, 1\)"),
    ({"x": np.ones((11, 1)), "u": np.zeros((10, 1))}, r"'initial_guess\['x'\]\[0\]' must equal x0"),
])
def test_a_guess_that_does_not_fit_is_named_before_anything_is_simulated(guess, match):
    problem, dynamics = _counted_problem()
    seen = []
    with pytest.raises(seqcvx.ProblemDefinitionError, match=match):
        seqcvx.solve(problem, initial_guess=guess, callback=lambda *args: seen.append(args))
    assert dynamics.calls == 0 and seen == []  # not even the guess was simulated


def test_the_problems_own_guess_is_checked_the_same_way():
    problem, dynamics = _counted_problem(initial_guess={"parameters": [3.0]})
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"'initial_guess\['parameters'\]' violates 'p_bounds'"):
        seqcvx.solve(problem)
    assert dynamics.calls == 0
    good, _ = _counted_problem(initial_guess={"parameters": [2.0], "final_time": 2.0})
    assert seqcvx.solve(good).success


def test_a_result_of_another_problem_is_named_as_such():
    fixed = seqcvx.solve(seqcvx.electric_car(20), max_iterations=1)  # any result of the fixed-ratio car
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"'initial_guess.u' must have shape \(60, 1\)"):
        seqcvx.solve(seqcvx.electric_car(60, gear_ratio_bounds=BOUNDS), initial_guess=fixed)
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"'initial_guess.parameters' must have shape \(1,\), "
                                                            r"got \(0,\)"):
        seqcvx.solve(seqcvx.electric_car(20, gear_ratio_bounds=BOUNDS), initial_guess=fixed)
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"'initial_guess\['final_time'\]' must be the fixed "
                                                            r"horizon 10.0 s, got 2.0"):
        seqcvx.solve(seqcvx.electric_car(20), initial_guess={"final_time": 2.0})
