"""Issue 20, item 1: nonlinear boundary conditions ``h(x0, xN[, T][, p])``, equalities and inequalities.

References: IPOPT on the same transcription (CasADi multiple shooting, ``examples/shooting_nlp.py``) for Bryson
and Ho's orbit raising written in its own variables (the circular final orbit ``v = sqrt(1 / r)`` a nonlinear
equality), and analytic optima of the double integrator for the others.
"""

from __future__ import annotations

import sys
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest

import seqcvx
from seqcvx.iteration.curvature import boundary_hessian
from seqcvx.transcription.flow_model import FlowModel
from seqcvx.transcription.path import boundary_row_count, constraint_names

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))

from published import attitude_slew, orbit_raising_circular  # noqa: E402


def _orbit_problem(N: int = 60, **overrides) -> seqcvx.Problem:
    """Bryson & Ho's orbit transfer in (r, u, v, m), the circular orbit v = sqrt(1 / r) a boundary condition."""
    options = dict(boundary_constraints=orbit_raising_circular.circular, boundary_names=("circular",))
    options.update(overrides)
    return seqcvx.Problem(orbit_raising_circular.dynamics, np.array([1.0, 0.0, 1.0, 1.0]), n_u=1,
                          horizon=orbit_raising_circular.DURATION, N=N, objective=lambda X, U: -X[-1, 0],
                          constraints=lambda X, U: [X[-1, 1] == 0.0], state_names=("r", "u", "v", "m"), **options)


def _ipopt(spec) -> float:
    import shooting_nlp

    solution = shooting_nlp.solve_shooting(spec)
    assert solution.success, solution.status
    return float(solution.cost)


def _ipopt_orbit(problem: seqcvx.Problem) -> float:
    import casadi as ca
    from published.common import shooting_from

    return _ipopt(shooting_from(problem, lambda X, U, T, P: -X[0, -1], terminal={1: 0.0},
                                equalities=lambda X, U, T, P: [X[2, -1] - ca.sqrt(1.0 / X[0, -1])]))


def test_the_orbit_transfer_to_a_circular_orbit_reaches_ipopts_radius():
    problem = _orbit_problem()
    result = seqcvx.solve(problem)
    assert result.success, result.message
    assert result.cost == pytest.approx(_ipopt_orbit(problem), rel=1e-8)
    assert -result.cost == pytest.approx(1.5252, abs=2e-3)  # IPOPT's 1.52518 at N = 50, 1.52525 at N = 100
    x_final = result.simulation.x[-1]
    assert abs(x_final[2] - np.sqrt(1.0 / x_final[0])) <= 1e-7  # the re-simulated orbit is circular
    assert result.iterations <= 40


@pytest.mark.slow  # 22 iterations (2 s), IPOPT 63 (3 s)
def test_the_attitude_slew_turns_the_short_way_when_the_quaternion_is_free_in_sign():
    # The final attitude of a 270° rotation, either sign of its quaternion: the body turns 90° the other way.  (Before
    # "auto" fell back to Clarabel on the subproblems PIQP leaves at its iteration limit, from iteration 13 on here,
    # the solve ended MAX_ITERATIONS.)
    result = seqcvx.solve(attitude_slew.problem())
    assert result.success, result.message
    assert result.cost <= _ipopt(attitude_slew.reference()) * (1.0 + 1e-6)
    q = result.simulation.x[-1, :4]
    assert q @ attitude_slew.FINAL == pytest.approx(-1.0, abs=1e-6)  # -q_f: the short way round


def test_given_boundary_jacobians_give_the_complex_step_iterates():
    def jacobians(x0, xN):
        H_N = np.array([[0.5 * xN[0] ** -1.5, 0.0, 1.0, 0.0]])
        return np.zeros((1, 4)), H_N

    by_complex_step = seqcvx.solve(_orbit_problem(30))
    given = seqcvx.solve(_orbit_problem(30, boundary_jacobians=jacobians))
    assert given.success and by_complex_step.success
    assert given.iterations == by_complex_step.iterations
    assert given.cost == pytest.approx(by_complex_step.cost, rel=1e-10)


def _double_integrator(boundary, kinds, horizon=(0.5, 10.0), N=20, constraints=None, **options):
    return seqcvx.Problem(lambda x, u: np.stack([x[:, 1], u[:, 0]], axis=1), [0.0, 0.0], n_u=1, horizon=horizon,
                          N=N, objective=lambda X, U, T: T,
                          constraints=constraints or (lambda X, U, T: [X[-1, 1] == 0.0]),
                          u_bounds=([-1.0], [1.0]), boundary_constraints=boundary, boundary_kinds=kinds, **options)


def test_a_nonconvex_inequality_reaches_the_disc_at_rest_in_the_least_time():
    # Rest to rest out of the unit disc, |a| <= 1: the least time is 2 sqrt(1) = 2 (bang-bang, switch at T / 2).
    # From the default guess (at rest at the centre, where h's gradient is 0) no side is offered, and the
    # message says so; from a guess that moves, the optimum.
    problem = _double_integrator(lambda x0, xN, T: np.array([1.0 - xN[0] ** 2]), "le")
    stuck = seqcvx.solve(problem)
    assert not stuck.success and "initial_guess" in stuck.message
    result = seqcvx.solve(problem, initial_guess={"u": np.full((20, 1), 0.1)})
    assert result.success, result.message
    assert result.final_time == pytest.approx(2.0, rel=1e-6)
    assert abs(result.x[-1, 0]) == pytest.approx(1.0, rel=1e-6)


def test_a_condition_on_the_final_time_is_linearised_in_it():
    # Stop at x = T (a target moving at unit speed): rest to rest over d takes 2 sqrt(d), so T = 2 sqrt(T), T = 4.
    problem = _double_integrator(lambda x0, xN, T: np.array([xN[0] - T]), "eq", horizon=(3.0, 10.0))
    result = seqcvx.solve(problem)
    assert result.success, result.message
    assert result.final_time == pytest.approx(4.0, rel=1e-6)
    assert result.x[-1, 0] == pytest.approx(result.final_time, abs=1e-7)


def test_an_unreachable_boundary_condition_is_infeasible_and_named():
    # In 1 s from rest, |a| <= 1, the position cannot exceed 0.5: x_N^2 >= 4 cannot hold.
    problem = seqcvx.Problem(lambda x, u: np.stack([x[:, 1], u[:, 0]], axis=1), [0.0, 0.0], n_u=1, horizon=1.0,
                             N=20, objective=lambda X, U: cp.sum_squares(U), u_bounds=([-1.0], [1.0]),
                             boundary_constraints=lambda x0, xN: np.array([4.0 - xN[0] ** 2]),
                             boundary_kinds=["le"], boundary_names=["far enough"])
    result = seqcvx.solve(problem)
    assert result.status is seqcvx.Status.INFEASIBLE, result.message
    assert "far enough" in result.message
    assert result.iterations <= 40


def test_boundary_rows_their_names_and_their_curvature():
    problem = _double_integrator(lambda x0, xN, T: np.array([xN[0] ** 2 * T, xN[1] ** 3]), ["le", "eq"])
    assert problem.n_h == 2
    assert boundary_row_count(problem) == 3  # the equality twice
    assert constraint_names(problem)[-2:] == ["boundary condition h[0]", "boundary condition h[1]"]
    model = FlowModel(problem)
    xN, T = np.array([0.7, -0.4]), 3.0
    w = np.tile([0.2, T], (problem.N, 1))
    mu = np.array([2.0, 0.5, 1.5])  # h0 <= 0, h1 <= 0, -h1 <= 0
    hessian, start = boundary_hessian(model, problem.x0, xN, w, mu)
    assert not np.any(start)  # a fixed start feels no curvature
    s0, s1 = problem.boundary.scale
    # Σ μ c = 2 h0 / s0 + (0.5 - 1.5) h1 / s1, h0 = x² T, h1 = v³: exact second derivatives
    expected = np.zeros((4, 4))
    expected[0, 0], expected[0, 3] = 2.0 * 2.0 * T / s0, 2.0 * 2.0 * xN[0] / s0
    expected[3, 0] = expected[0, 3]
    expected[1, 1] = -1.0 * 6.0 * xN[1] / s1
    np.testing.assert_allclose(hessian, expected, rtol=1e-6, atol=1e-8)


@pytest.mark.filterwarnings("ignore:Casting complex values to real")
@pytest.mark.parametrize("overrides, pattern", [
    (dict(boundary_constraints=lambda x0, xN: np.zeros((2, 2))), r"'boundary_constraints' must return a vector"),
    (dict(boundary_constraints=lambda x0, xN: 1.0), r"'boundary_constraints' must return a vector"),
    (dict(boundary_constraints=lambda x0, xN: np.array([xN[0] - 1.0]), boundary_kinds=["eq", "le"]),
     r"'boundary_kinds' must give 1 of \('eq', 'le'\)"),
    (dict(boundary_constraints=lambda x0, xN: np.array([xN[0] - 1.0]), boundary_kinds="ge"),
     r"'boundary_kinds' must give 1"),
    (dict(boundary_constraints=lambda x0, xN: np.array([xN[0] - 1.0]), boundary_names=["a", "b"]),
     r"'boundary_names' must give 1 names"),
    (dict(boundary_constraints=lambda x0, xN: np.array([xN[0] - 1.0]), boundary_scale=[0.0]),
     r"'boundary_scale' must be 1 finite positive"),
    (dict(boundary_kinds="eq"), r"'boundary_kinds' needs 'boundary_constraints'"),
    (dict(boundary_constraints="h"), r"'boundary_constraints' must be callable"),
    (dict(boundary_constraints=lambda x0, xN: np.array([float(xN[0]) - 1.0])), r"dropped the imaginary part"),
    (dict(boundary_constraints=lambda x0, xN: np.array([xN[0] - 1.0]),
          boundary_jacobians=lambda x0, xN: (np.zeros((1, 1)), np.zeros(1))), r"'boundary_jacobians' must return"),
    (dict(boundary_constraints=lambda x0, xN: np.array([np.nan * xN[0]])), r"non-finite value in component 0"),
    (dict(boundary_constraints=lambda x0, xN: np.array([xN[0] ** 2 + 2.0 * xN[0]]),
          boundary_jacobians=lambda x0, xN: (np.zeros((1, 1)), np.array([[-2.0]]))),
     r"'boundary_jacobians' disagrees with complex step at xN = x0: H_N\[0, 0\] is -2, complex step gives 2"),
])
def test_bad_boundary_conditions_are_named(overrides, pattern):
    with pytest.raises(seqcvx.ProblemDefinitionError, match=pattern):
        seqcvx.Problem(lambda x, u: u.copy(), [0.0], n_u=1, horizon=1.0, N=10,
                       objective=lambda X, U: cp.sum_squares(U), **overrides)


def test_a_missing_final_time_argument_is_named():
    # With a free final time h is called as h(x0, xN, T): a function of two arguments is told so.
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"called as h\(x0, xN, T\)"):
        _double_integrator(lambda x0, xN: np.array([xN[0] - 1.0]), "eq")
