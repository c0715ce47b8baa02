"""A free final time (``horizon=(T_min, T_max)``): the minimum-time double integrator against its analytic
optimum and IPOPT, everything a result reports in physical seconds, and a user's objective and constraints
that receive the final time ``T`` as a cvxpy scalar in seconds."""

from __future__ import annotations

import importlib
import json
import logging
import sys
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest

import seqcvx
from seqcvx.models import min_time_double_integrator, minimum_time
from seqcvx.results.result_json import result_to_dict

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
if str(EXAMPLES) not in sys.path:
    sys.path.insert(0, str(EXAMPLES))
references = importlib.import_module("references")


def _zoh_double_integrator(u: np.ndarray, final_time: float) -> np.ndarray:
    """Exact node states of p' = v, v' = a from rest under the ZOH accelerations ``u`` (N, 1) over ``final_time``."""
    dt = final_time / len(u)
    x = np.zeros((len(u) + 1, 2))
    for k, (a,) in enumerate(u):
        x[k + 1] = [x[k, 0] + x[k, 1] * dt + 0.5 * a * dt**2, x[k, 1] + a * dt]
    return x


@pytest.mark.parametrize(("distance", "acceleration"), [(1.0, 1.0), (2.0, 0.5)])
def test_the_least_time_is_the_analytic_one_and_everything_is_in_seconds(distance, acceleration):
    N = 20
    problem = min_time_double_integrator(N, distance=distance, acceleration=acceleration)
    assert problem.free_final_time
    result = seqcvx.solve(problem)
    assert result.success, result.message
    best = 2.0 * np.sqrt(distance / acceleration)  # bang-bang; exact for a ZOH on an even N
    assert minimum_time(distance, acceleration) == best
    assert result.final_time == pytest.approx(best, abs=1e-6)  # measured 9e-9 s and 2e-8 s above it
    assert result.cost == pytest.approx(result.final_time, rel=1e-12)
    # Full acceleration, then full braking, switching at the middle node.
    np.testing.assert_allclose(result.u[:, 0], np.repeat([acceleration, -acceleration], N // 2), atol=1e-6)
    # Node times, re-simulation and its fine grid in physical seconds, ending at the final time.
    np.testing.assert_allclose(result.t, np.linspace(0.0, result.final_time, N + 1), rtol=1e-14)
    assert result.t[-1] == result.final_time
    simulation = result.simulation
    assert simulation.final_time == result.final_time
    np.testing.assert_array_equal(simulation.t, result.t)
    assert simulation.t_fine[-1] == pytest.approx(result.final_time, rel=1e-14)
    # The nodes are the exact ZOH motion over the physical final time, which arrives at rest at the goal.
    np.testing.assert_allclose(result.x, _zoh_double_integrator(result.u, result.final_time), atol=1e-9)
    np.testing.assert_allclose(simulation.x[-1], [distance, 0.0], atol=1e-7)
    # Re-simulated over another final time, the same controls miss: simulate() takes T in seconds too.
    late = seqcvx.simulate(problem, result.u, final_time=1.1 * result.final_time)
    assert late.x[-1, 0] == pytest.approx(1.21 * distance, rel=1e-6)


def test_an_odd_grid_is_slower_than_the_analytic_time_exactly_as_ipopt_finds():
    """With N odd the switch falls inside an interval: IPOPT on the same transcription gives the same T."""
    result = seqcvx.solve(min_time_double_integrator(21))
    reference = references.casadi_ipopt("min_time_double_integrator", 21)
    assert result.success and reference.success
    assert 2.0 + 1e-4 < result.final_time < 2.01  # measured 2.00227
    assert result.final_time == pytest.approx(reference.final_time, rel=1e-7)


def test_the_brachistochrone_takes_ipopts_final_time_on_the_same_transcription():
    """(tests/test_more_models.py checks it against the cycloid; this against IPOPT on the same NLP.)"""
    N = 20
    result = seqcvx.solve(seqcvx.brachistochrone(N))
    reference = references.casadi_ipopt("brachistochrone", N)
    assert result.success and reference.success
    assert result.final_time == pytest.approx(reference.final_time, rel=1e-9)  # measured 1e-13


def test_the_json_and_the_log_report_the_final_time(caplog):
    problem = min_time_double_integrator(10)
    with caplog.at_level(logging.INFO, logger="seqcvx.summary"):
        result = seqcvx.solve(problem)
    assert result.success
    data = json.loads(json.dumps(result_to_dict(result), allow_nan=False))
    assert data["final_time"] == result.final_time == data["t"][-1]
    assert data["problem"]["free_final_time"] is True
    assert data["problem"]["horizon"] == list(problem.final_time_bounds)
    assert data["parameters"] == {}
    (cost_line,) = [r.getMessage() for r in caplog.records if r.getMessage().startswith("cost:")]
    assert f"final time {result.final_time:.10g} s" in cost_line
    fixed = seqcvx.solve(seqcvx.double_integrator(10))
    assert result_to_dict(fixed)["final_time"] == 1.0 and result_to_dict(fixed)["problem"]["free_final_time"] is False


def _point_mass(objective, constraints) -> seqcvx.Problem:
    """p'' = a, |a| <= 1, rest to rest over 1 m, final time free in [0.5, 10] s: feasible for every T >= 2 s."""
    return seqcvx.Problem(lambda x, u: np.stack([x[:, 1], u[:, 0]], axis=1), [0.0, 0.0], n_u=1, horizon=(0.5, 10.0),
                          N=20, objective=objective, constraints=constraints, u_bounds=([-1.0], [1.0]))


def test_objective_and_constraints_receive_the_final_time_in_seconds():
    """Minimise (T - 3 s)^2 with T <= 2.5 s: T = 2.5 s (feasible from 2 s on), cost 0.25 s^2."""
    seen = []

    def objective(X, U, T):
        seen.append(T)
        return cp.square(T - 3.0)

    def constraints(X, U, T):
        return [X[-1] == np.array([1.0, 0.0]), T <= 2.5]

    result = seqcvx.solve(_point_mass(objective, constraints))
    assert result.success, result.message
    assert result.final_time == pytest.approx(2.5, abs=1e-6)
    assert result.cost == pytest.approx(0.25, abs=1e-6)
    assert all(isinstance(T, cp.Expression) and T.shape == () for T in seen)
    np.testing.assert_allclose(result.simulation.x[-1], [1.0, 0.0], atol=1e-7)
    # Unconstrained in T, the objective's own minimum, 3 s, is reached: to the cost tolerance (1e-8 absolute near a
    # zero cost), so T to its square root (measured 3.0000052 s, cost 2.7e-11 s^2).
    free = seqcvx.solve(_point_mass(objective, lambda X, U, T: [X[-1] == np.array([1.0, 0.0])]))
    assert free.success and free.cost <= 1e-8 and free.final_time == pytest.approx(3.0, abs=1e-4)


def test_a_fixed_horizon_problem_has_no_node_times_to_guess_but_a_free_one_asks_for_its_final_time():
    problem = min_time_double_integrator(10)
    for attribute in ("t", "dt"):
        with pytest.raises(seqcvx.ProblemDefinitionError, match="the final time of 'minimum-time double integrator' "
                                                               "is free"):
            getattr(problem, attribute)
    np.testing.assert_allclose(problem.node_times(3.0), np.linspace(0.0, 3.0, 11))
