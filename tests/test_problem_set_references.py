"""IPOPT references of issue 10's test set (``examples/references.py``), against published and analytic values.

Each reference kind is written in CasADi from the problem's source, independently of its seqcvx
model: its one-interval RK4 flow is checked against seqcvx's flow of the model at random points
(so both solve the same NLP), its starting guess against the model's, and its optimum

- for the four COPS 3.0 problems, against the value the COPS 3.0 report publishes (on COPS's own
  grid: trapezoidal rule, or collocation for catalyst mixing), within a tolerance made of the
  published value's own discretisation error and rounding plus ours at N = 100 (both estimated
  from the sequence N = 25 ... 400 of these references, see each test), and the nested-grid
  monotonicity: N = 50 and N = 100 share the same 800 RK4 steps, so every control of N = 50 is one
  of N = 100, and the optimum of N = 100 can only be lower;
- for the obstacle-free unicycle, against Euler's elastica (closed form), approached as C / N^2;
- for the pendulum, which has no published optimum, by second-order convergence of the same local
  optimum over N = 50, 100, 200 (its torque bound is inactive, the optimal torque smooth);
- for the feasibility problem, by reaching the target.

Every answer is also re-integrated by seqcvx's DOP853 re-simulation of the seqcvx model.
seqcvx's own convergence on these problems is not asserted here.
"""

from __future__ import annotations

import functools
import importlib
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import seqcvx
from seqcvx.models import (
    CATALYST_MIXING_VALUE,
    GODDARD_ALTITUDE,
    PARTICLE_STEERING_TIME,
    ROBOT_ARM_TIME,
    elastica_effort,
)
from seqcvx.transcription.discretize import flow
from seqcvx.transcription.flow_model import FlowModel

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
if str(EXAMPLES) not in sys.path:
    sys.path.insert(0, str(EXAMPLES))
references = importlib.import_module("references")
shooting_nlp = importlib.import_module("shooting_nlp")

#: The issue-10 kinds and the options of their two pendulum variants.
KINDS = ("robot_arm", "particle_steering", "goddard_rocket", "catalyst_mixing", "pendulum_swing_up",
         "obstacle_free_unicycle", "double_integrator_feasibility")
PENDULUMS = {"8 s, 3 N m": {}, "10 s, 2 N m": {"duration": 10.0, "torque_limit": 2.0}}


@functools.cache
def solved(kind: str, N: int, adaptive: bool = False, **kw):
    """One IPOPT solve per kind, N and options for the whole module (``adaptive``: IPOPT's adaptive barrier)."""
    options = {"mu_strategy": "adaptive"} if adaptive else None
    return references.casadi_ipopt(kind, N, ipopt_options=options, **kw)


def _checked(result, problem_bounds_tol: float = 1e-8, node_error: float = 1e-6):
    """IPOPT succeeded, its answer holds the state bounds at the nodes, and DOP853 reproduces its nodes."""
    assert result.success, result.message
    assert result.violations["defect"] < 1e-9
    assert result.violations["state_bounds"] < problem_bounds_tol
    assert result.simulation is not None and result.simulation.max_node_error < node_error
    return result


def _model_guess(problem: seqcvx.Problem) -> tuple[np.ndarray, float]:
    """The controls and final time seqcvx starts from: the problem's initial_guess, else its defaults."""
    guess = problem.initial_guess
    if guess is None:
        guess = {}
    elif not isinstance(guess, dict):
        guess = {"u": guess}
    u = guess.get("u", problem.default_controls())
    return np.asarray(u, dtype=float), float(guess.get("final_time", problem.default_final_time()))


@pytest.mark.parametrize("kind", KINDS)
def test_reference_starts_from_the_models_guess(kind):
    problem = references.make_problem(kind, 20)
    spec = references.reference_problem(kind, 20)
    u, T = _model_guess(problem)
    np.testing.assert_array_equal(spec.u_guess, u)
    assert spec.time_guess == T
    assert spec.horizon == problem.horizon and spec.N == problem.N and spec.substeps == problem.substeps
    np.testing.assert_array_equal(spec.x0, problem.x0)


@pytest.mark.parametrize("kind", KINDS)
def test_reference_flow_is_the_models_flow(kind):
    """CasADi's RK4 flow of the kind and seqcvx's of the model agree at random points (same NLP)."""
    problem = references.make_problem(kind, 20)
    spec = references.reference_problem(kind, 20)
    rng = np.random.default_rng(10)
    x = np.clip(problem.x0 + 0.1 * problem.x_scale * rng.normal(size=(6, problem.n_x)), *problem.x_bounds)
    u_low, u_high = (np.where(np.isfinite(b), b, s) for b, s in zip(problem.u_bounds, (-1.0, 1.0), strict=True))
    u = rng.uniform(u_low, u_high, size=(6, problem.n_u))
    T = 0.7 * problem.final_time_bounds[0] + 0.3 * problem.final_time_bounds[1]
    model = FlowModel(problem)
    ours = flow(model, x, model.controls(u, None, T))[0]
    F = shooting_nlp.shooting_flow(spec)
    theirs = np.array([np.asarray(F(xk, uk, np.zeros(0), T)).ravel() for xk, uk in zip(x, u, strict=True)])
    np.testing.assert_allclose(theirs, ours, rtol=1e-12, atol=1e-12 * problem.x_scale.max())


# The COPS 3.0 problems: value = the objective (-h(T) for the rocket), published = the report's value, tolerance =
# |ours at N = 100 - limit| + |published - limit| + the published value's rounding, the limit (N -> inf) estimated
# from these references at N = 25, 50, 100, 200, 400 (differences falling 4-10 times per doubling):
# - robot arm: limit 9.140925; ours 9.1411877 (+2.6e-4), COPS's trapezoidal nh = 200 9.14138 (+4.6e-4), rounding
#   5e-6: 7.3e-4 of 9.14, 8e-5 relative; 1e-4 relative is COPSBenchmark.jl's own tolerance on these values;
# - particle steering: limit 0.5545709; ours 0.5545770 (+6.1e-6), COPS's 0.554577 (+6.1e-6), rounding 5e-7:
#   1.3e-5 of 0.5546, 2.3e-5 relative: 3e-5;
# - Goddard rocket: limit 1.0128369; ours 1.0128369 (-5e-8), COPS's 1.01283 (-6.9e-6: it has only six digits, and
#   does not round the limit up): one unit of its last digit, 1e-5;
# - catalyst mixing: limit -0.04805568; ours -0.04805562 (+6e-8), COPS's collocation nh = 100 -0.0480556
#   (+8e-8), rounding 5e-8: 2e-7 absolute.
COPS = {
    "robot_arm": (lambda r: r.final_time, ROBOT_ARM_TIME, 1e-4 * ROBOT_ARM_TIME),
    "particle_steering": (lambda r: r.final_time, PARTICLE_STEERING_TIME, 3e-5 * PARTICLE_STEERING_TIME),
    "goddard_rocket": (lambda r: r.x[-1, 0], GODDARD_ALTITUDE, 1e-5),
    "catalyst_mixing": (lambda r: r.cost, CATALYST_MIXING_VALUE, 2e-7),
}


@pytest.mark.parametrize("kind", COPS)
def test_cops_reference_reaches_the_published_value(kind):
    value, published, tolerance = COPS[kind]
    coarse, fine = _checked(solved(kind, 50)), _checked(solved(kind, 100))
    assert fine.cost <= coarse.cost + 1e-12            # nested grids: N = 100 can do all N = 50 can
    assert abs(value(fine) - published) <= tolerance
    assert abs(value(coarse) - published) <= 30 * tolerance  # and N = 50 is already near


def test_cops_references_hold_their_boundary_conditions():
    arm = solved("robot_arm", 100)
    np.testing.assert_allclose(arm.simulation.x[-1], [4.5, 2 * math.pi / 3, math.pi / 4, 0, 0, 0], atol=1e-8)
    steer = solved("particle_steering", 100)
    np.testing.assert_allclose(steer.simulation.x[-1, 1:], [5.0, 45.0, 0.0], atol=1e-7)
    rocket = solved("goddard_rocket", 100)
    assert rocket.simulation.x[-1, 2] == pytest.approx(0.6, abs=1e-9)
    assert rocket.cost == pytest.approx(-rocket.x[-1, 0], abs=1e-15)
    assert 0.19 < rocket.final_time < 0.21  # full thrust, a singular arc, a coast to the apex
    assert rocket.u[0, 0] == pytest.approx(3.5, abs=1e-6) and rocket.u[-1, 0] == pytest.approx(0.0, abs=1e-6)


def test_unicycle_reference_approaches_the_elastica_as_one_over_n_squared():
    exact = elastica_effort()
    errors = [_checked(solved("obstacle_free_unicycle", N)).cost - exact for N in (50, 100)]
    assert 0 < errors[1] < errors[0] < 1.6e-3           # a ZOH control is a special control: J_N > J*
    assert errors[0] / errors[1] == pytest.approx(4.0, abs=0.1)
    answer = solved("obstacle_free_unicycle", 100)
    assert np.abs(answer.u).max() == pytest.approx(0.442, abs=2e-3)  # the elastica's peak: the bound is inactive
    assert np.abs(answer.x[:, 1]).max() == pytest.approx(2.95, abs=0.01)


@pytest.mark.slow  # IPOPT at N = 50, 100 and 200: 2-2.5 s a variant
@pytest.mark.parametrize("variant", PENDULUMS)
def test_pendulum_reference_converges_at_second_order(variant):
    kw = PENDULUMS[variant]
    limit = kw.get("torque_limit", 3.0)
    results = [_checked(solved("pendulum_swing_up", N, adaptive=True, **kw), node_error=2e-5) for N in (50, 100, 200)]
    for result in results:
        np.testing.assert_allclose(result.simulation.x[-1], [math.pi, 0.0], atol=2e-5)
        assert np.abs(result.u).max() < 0.8 * limit      # the bound is inactive: a smooth optimal torque
        assert result.cost == pytest.approx(result.final_time / result.N * float(np.sum(result.u**2)), rel=1e-12)
    costs = [r.cost for r in results]
    assert costs[0] > costs[1] > costs[2]
    assert (costs[0] - costs[1]) / (costs[1] - costs[2]) == pytest.approx(4.0, abs=0.3)


@pytest.mark.slow  # IPOPT on the pendulum twice: 2 s
def test_pendulum_reference_is_the_same_with_ipopts_default_barrier():
    """IPOPT's default (monotone) barrier takes another path to the same optimum (79 iterations against 48)."""
    kw = PENDULUMS["10 s, 2 N m"]
    default, adaptive = solved("pendulum_swing_up", 50, **kw), solved("pendulum_swing_up", 50, adaptive=True, **kw)
    assert default.success and default.iterations != adaptive.iterations
    assert default.cost == pytest.approx(adaptive.cost, rel=1e-9)


def test_feasibility_reference_reaches_the_target():
    result = _checked(solved("double_integrator_feasibility", 20))
    assert result.cost == 0.0
    np.testing.assert_allclose(result.simulation.x[-1], [1.0, 0.0], atol=1e-9)
    assert np.abs(result.u).max() <= 1.0 + 1e-8


def test_problem_set_script_prints_its_table(capsys):
    """The table script on a small scale: a row per problem asked for, exit 0; bad options exit 2."""
    script = importlib.import_module("problem_set_references")
    assert {entry.kind for entry in script.PROBLEM_SET} == set(KINDS)
    assert script.main(["--only", "catalyst_mixing", "feasibility", "--nodes", "10"]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| ")][1:]
    assert [row.split(" | ")[0:3] for row in rows] == [["| catalyst_mixing", "10", "u = 0.5 (default)"],
                                                       ["| feasibility", "10", "a = 0 (default)"]]
    assert all("Solve_Succeeded" in row for row in rows)
    with pytest.raises(SystemExit) as stop:
        script.main(["--repeat", "0"])
    assert stop.value.code == 2
