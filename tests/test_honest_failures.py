"""Honest failures (issue 10): contradictory convex constraints named before any dynamics, an infeasible obstacle
problem that ends INFEASIBLE rather than SUBPROBLEM_FAILED, a hint when the iteration never left a symmetric
guess, a failed solve's summary that does not pass the last iterate off as a solution, and derivative checks."""

from __future__ import annotations

import re

import cvxpy as cp
import numpy as np
import pytest

import seqcvx
from seqcvx.iteration.convex_feasibility import contradiction
from seqcvx.iteration.failure import WINDOW, persistent_infeasibility, unmoved_controls
from seqcvx.iteration.penalty import Penalty
from seqcvx.iteration.user_program import UserProgram
from seqcvx.models import arch_guess, elastica_effort, unicycle_keep_out
from seqcvx.models.car import CarParameters
from seqcvx.results.result import Iterate

Status = seqcvx.Status


def _integrator(**overrides) -> seqcvx.Problem:
    """x' = u from x0 = 0 in 1 s on 10 intervals, least effort."""
    options = dict(n_u=1, horizon=1.0, N=10, objective=lambda X, U: cp.sum_squares(U),
                   constraints=lambda X, U: [X[-1, 0] == 1.0])
    options.update(overrides)
    return seqcvx.Problem(lambda x, u: u.copy(), [0.0], **options)


# -- contradictory convex constraints --------------------------------------------------------------------------

CONTRADICTIONS = {
    "two bounds on the final state": (
        dict(constraints=lambda X, U: [X[-1, 0] >= 1, X[-1, 0] <= 0]),
        "'constraints' item 0 (1.0 <= X[10, 0]) and 'constraints' item 1 (X[10, 0] <= 0.0) cannot hold together"),
    "a constraint on the fixed initial state": (
        dict(constraints=lambda X, U: [X[0, 0] == 1, X[-1, 0] == 1]),
        "'constraints' item 0 (X[0, 0] == 1.0) and x0[0] = 0 (state 'x[0]', X[0, 0] is fixed to it) cannot hold "
        "together"),
    "a target beyond the state bound": (
        dict(constraints=lambda X, U: [X[-1, 0] == 5.0], x_bounds=([-1.0], [1.0])),
        "'constraints' item 0 (X[10, 0] == 5.0) and the upper bound x_bounds[1][0] = 1 of 'x[0]' at node 10 cannot "
        "hold together"),
    "controls beyond their bound on three intervals": (
        dict(constraints=lambda X, U: [X[-1, 0] == 0.0, U[5:8, 0] <= -3.0], u_bounds=([-1.0], [1.0])),
        "'constraints' item 1 (U[5:8, 0] <= -3.0) and the lower bound u_bounds[0][0] = -1 of 'u[0]' at intervals 5, "
        "6, 7 cannot hold together"),
    "a constraint that cannot hold by itself": (
        dict(constraints=lambda X, U: [X[-1, 0] == 1.0, cp.norm(U, 2) <= -1.0]),
        "'constraints' item 1 (PnormApprox("),
    "a final time beyond its bounds": (
        dict(horizon=(0.5, 2.0), objective=lambda X, U, T: cp.sum_squares(U),
             constraints=lambda X, U, T: [X[-1, 0] == 1.0, T >= 3.0]),
        "'constraints' item 1 (3.0 <= T) and the final time's bounds horizon = (0.5, 2) cannot hold together"),
}


#: Every case under both back-ends, except the cone constraint, which OSQP does not take.
_CASES = [(case, solver) for case in sorted(CONTRADICTIONS) for solver in ("clarabel", "osqp")
          if not (solver == "osqp" and "by itself" in case)]


@pytest.mark.parametrize(("case", "solver"), _CASES)
def test_contradictory_convex_constraints_are_named_after_the_first_subproblem(case, solver):
    overrides, named = CONTRADICTIONS[case]
    result = seqcvx.solve(_integrator(**overrides), solver=solver)
    assert result.status is Status.INFEASIBLE_CONSTRAINTS and not result.success
    assert result.iterations == 1  # the first subproblem failed, the check ran, the solve ended
    assert result.message.startswith("the convex constraints contradict each other or x0, before any dynamics")
    assert named in result.message, result.message
    assert "solver" not in result.message  # no advice to try another solver: the solver is not at fault


def test_the_contradiction_check_finds_none_in_feasible_problems():
    for problem in (seqcvx.electric_car(50), seqcvx.electric_car(50, gear_ratio_bounds=(5.0, 20.0)),
                    seqcvx.brachistochrone(), unicycle_keep_out(20), _integrator()):
        assert contradiction(problem, UserProgram(problem)) == ""


def test_constraints_met_only_without_the_dynamics_are_not_called_contradictory():
    # x' = u with |u| <= 1 cannot reach 5 in 1 s, but X[-1] = 5 contradicts no convex constraint: the dynamics do.
    result = seqcvx.solve(_integrator(constraints=lambda X, U: [X[-1, 0] == 5.0], u_bounds=([-1.0], [1.0])))
    assert result.status is Status.INFEASIBLE
    assert "in state 'x[0]'" in result.message


# -- an infeasible obstacle problem ----------------------------------------------------------------------------

def _goal_in_a_zone(N: int) -> seqcvx.Problem:
    """The unicycle of unicycle_keep_out asked to end inside a disc of radius 1 around its goal (10, 0), with the
    disc kept out between the nodes too: infeasible."""
    model = unicycle_keep_out(N, zones=((10.0, 0.0, 1.0),))
    return seqcvx.Problem(model.dynamics, model.x0, n_u=1, horizon=12.0, N=N, objective=model.objective,
                          constraints=model.constraints, u_bounds=model.u_bounds, x_scale=model.x_scale,
                          path_constraints=model.path_constraints, path_names=model.path_names, between_nodes=True)


@pytest.mark.slow  # a unicycle solve to INFEASIBLE between the nodes: 2.5 s
def test_an_infeasible_obstacle_problem_ends_infeasible_not_in_a_failed_subproblem():
    """Before the adaptive penalty this ended SUBPROBLEM_FAILED after 100 iterations of 'optimal_inaccurate'
    subproblems with multipliers of 4e7; now the stalled buffers end it INFEASIBLE within a few iterations, the
    message naming the zone, by how much and where (a solver failing on the ill-conditioned programs once the
    weights reach their ceiling is told apart by persistent_infeasibility, tested below)."""
    result = seqcvx.solve(_goal_in_a_zone(10))
    assert result.status is Status.INFEASIBLE and not result.success
    assert result.iterations <= 40  # issue 18's target; 21 measured (11 of them the feasibility restoration's)
    assert "stopped where it is stationary" in result.message
    assert all(h.subproblem_status == "optimal" for h in result.history)
    # The goal lies at the zone's centre: r^2 = 1 m^2 of violation there, 0.005 in the constraint's scale.
    goal = result.problem.path(np.array([[10.0, 0.0, 0.0]]), np.zeros((1, 1)))[0, 0]
    assert goal == pytest.approx(1.0)
    found = re.search(r"violated constraint: largest ([0-9.e-]+) \(scaled\) of 'zone 1' at node 10 \(t = 12 s\)",
                      result.message)
    assert found, result.message
    assert float(found.group(1)) == pytest.approx(goal / result.problem.path_scale[0], rel=1e-3)


def _history(violations, buffers, statuses=None):
    statuses = statuses or ["optimal"] * len(violations)
    return [Iterate(iteration=k + 1, merit=1.0, model_cost=0.0, virtual_control=0.0, defect=0.0, step=0.1,
                    trust_weight=1.0, rho=0.5, accepted=True, solver_time=0.0, subproblem_status=status,
                    multiplier=1.0, constraint_violation=v, buffer=b)
            for k, (v, b, status) in enumerate(zip(violations, buffers, statuses, strict=True))]


def test_persistent_infeasibility_needs_the_weights_at_their_ceiling_buffers_and_a_stalled_violation():
    at_ceiling, below = Penalty(3, 1, None), Penalty(3, 1, None)
    at_ceiling.constraints[:] = at_ceiling.ceiling
    stuck = _history([0.02] * 8, [0.02] * 8)
    assert "stopped decreasing at 0.02" in persistent_infeasibility(stuck, at_ceiling, 1e-8)
    assert persistent_infeasibility(stuck, below, 1e-8) == ""  # the weights could still grow
    assert persistent_infeasibility(stuck, Penalty(3, 1, 300.0), 1e-8) == ""  # a fixed weight proves nothing
    falling = _history([0.4, 0.3, 0.2, 0.1, 0.05, 0.02, 0.01, 0.005], [0.02] * 8)
    assert persistent_infeasibility(falling, at_ceiling, 1e-8) == ""
    met = _history([0.02] * 8, [0.02] * 7 + [0.0])  # the last subproblem needed no buffer
    assert persistent_infeasibility(met, at_ceiling, 1e-8) == ""
    short = _history([0.02] * (WINDOW - 1), [0.02] * (WINDOW - 1))
    assert persistent_infeasibility(short, at_ceiling, 1e-8) == ""


# -- a symmetric guess -----------------------------------------------------------------------------------------

def test_infeasible_from_a_symmetric_guess_suggests_another_guess_which_then_solves_it():
    """A disc of radius 2 centred on the straight line from the start to the goal: from the straight line (the
    default guess, omega = 0) the linearisation has no side to pass on; from the arch the optimum is the
    obstacle-free one, whose arch clears the disc."""
    problem = unicycle_keep_out(32, zones=((5.0, 0.0, 2.0),))
    stuck = seqcvx.solve(problem)
    assert stuck.status is Status.INFEASIBLE
    assert "the control 'omega' never left the initial guess" in stuck.message
    assert "try another initial_guess" in stuck.message
    np.testing.assert_allclose(stuck.u, 0.0, rtol=0, atol=1e-12)  # (rounding of the boxed programs: 1e-20)
    solved = seqcvx.solve(problem, initial_guess=arch_guess(32))
    assert solved.success, solved.message
    # The discrete optimum lies above Euler's elastica by about 3.8 / N^2 (the obstacle-free problem's own rate).
    assert elastica_effort() < solved.cost < elastica_effort() + 4.0 / 32**2
    assert np.min(np.hypot(solved.x[:, 0] - 5.0, solved.x[:, 1])) > 2.0


def test_a_moved_control_gets_no_symmetry_hint():
    problem = _integrator()
    guess = np.zeros((10, 1))
    assert unmoved_controls(problem, guess, guess + 1e-3) == ""
    assert "'u[0]' never left" in unmoved_controls(problem, guess, guess)


def test_the_closing_block_of_a_failed_solve_does_not_pass_its_figures_off_as_a_solution(capsys):
    seqcvx.solve(seqcvx.electric_car(50, duration=3.0), max_iterations=40, verbose=True)
    lines = capsys.readouterr().out.splitlines()
    assert lines[-3].startswith("status: INFEASIBLE")
    assert re.match(r"no solution: \d+ iterations, .*; cost of the last iterate [0-9.]+ \(not a solution\)",
                    lines[-2]), lines[-2]
    assert lines[-1].startswith("re-simulation of the last iterate: ") and lines[-1].endswith(
        "does not confirm a solution")
    assert not any(line.startswith("cost:") for line in lines)
    seqcvx.solve(_integrator(constraints=lambda X, U: [X[-1, 0] >= 1, X[-1, 0] <= 0]), verbose=True)
    last = capsys.readouterr().out.splitlines()[-2:]
    assert "cost of the initial guess" in last[0] and last[1].startswith("re-simulation of the initial guess")


# -- derivative checks -----------------------------------------------------------------------------------------

def _car_with(jacobians, N=50):
    car = seqcvx.electric_car(N)
    return seqcvx.Problem(car.dynamics, car.x0, n_u=1, horizon=10.0, N=N, objective=car.objective,
                          constraints=car.constraints, jacobians=jacobians, x_bounds=car.x_bounds,
                          u_bounds=car.u_bounds, x_scale=car.x_scale, state_names=car.state_names,
                          control_names=car.control_names)


def _sign_error(x, u):
    """The car's Jacobians with the sign of d(omega')/di flipped."""
    A, B = seqcvx.electric_car(2).jacobians(x, u)
    A = A.copy()
    A[:, 1, 0] *= -1.0
    return A, B


#: The Newton shooting of the guess's states overflows on its way with the wrong Jacobians (and recovers).
_WRONG_JACOBIANS_OVERFLOW = pytest.mark.filterwarnings("ignore:overflow encountered in multiply:RuntimeWarning")


@_WRONG_JACOBIANS_OVERFLOW
def test_a_sign_error_in_the_jacobians_is_named_with_both_values():
    report = seqcvx.check_derivatives(_car_with(_sign_error))
    assert not report.ok and len(report.mismatches) == 1
    worst = report.mismatches[0]
    assert (worst.function, worst.comparison, worst.entry) == ("dynamics", "jacobians vs complex step", "A[1, 0]")
    c = CarParameters()
    expected = c.K_r**2 / (c.M * c.r**2) * c.K_m  # d(omega')/di from design.md's equations: 0.9917 1/(A s^2)
    assert worst.reference == pytest.approx(expected, rel=1e-9)
    assert worst.value == pytest.approx(-expected, rel=1e-9)
    assert worst.count == 51 + 3  # every node of the guess and the three random points
    assert worst.where.startswith("node 0 of the guess (t = 0 s)")
    assert "'jacobians' disagrees with complex step: A[1, 0] = d f[1] ('omega') / d x[0] ('i') is -0.991736" \
        in report.message


def test_the_shipped_models_pass_the_check():
    for problem in (seqcvx.electric_car(50), seqcvx.electric_car(50, analytic_jacobians=False),
                    seqcvx.electric_car(50, gear_ratio_bounds=(5.0, 20.0)), seqcvx.van_der_pol(),
                    seqcvx.brachistochrone(), unicycle_keep_out(20), seqcvx.models.rocket_landing(20)):
        report = seqcvx.check_derivatives(problem)
        assert report.ok, (problem.name, report.message)
        assert report.points == problem.N + 1 + 3


NOT_ANALYTIC = {
    "np.abs": lambda x, u: np.stack([x[:, 1], -np.abs(x[:, 0]) * x[:, 0] + u[:, 0]], axis=1),
    "np.real": lambda x, u: np.stack([x[:, 1], -np.real(x[:, 0]) * x[:, 0] * x[:, 0] + u[:, 0]], axis=1),
    ".astype(float)": lambda x, u: np.stack([x[:, 1], -x[:, 0].real.astype(float) ** 2 * x[:, 0] + u[:, 0]],
                                            axis=1),
}
#: The true d f[1] / d x[0] of each, and what complex step makes of it (the non-analytic factor held constant).
TRUE_DERIVATIVE = {"np.abs": lambda x0: -2.0 * abs(x0), "np.real": lambda x0: -3.0 * x0**2,
                   ".astype(float)": lambda x0: -3.0 * x0**2}
COMPLEX_STEP = {"np.abs": lambda x0: -abs(x0), "np.real": lambda x0: -2.0 * x0**2, ".astype(float)": lambda x0: -x0**2}


@pytest.mark.parametrize("name", sorted(NOT_ANALYTIC))
def test_non_analytic_dynamics_are_reported_as_not_complex_step_safe(name):
    problem = seqcvx.Problem(NOT_ANALYTIC[name], [1.0, 0.0], n_u=1, horizon=1.0, N=10,
                             objective=lambda X, U: cp.sum_squares(U), u_bounds=([-1.0], [1.0]))
    report = seqcvx.check_derivatives(problem)
    assert not report.ok
    worst = report.mismatches[0]
    assert (worst.comparison, worst.entry) == ("complex step vs central difference", "A[1, 0]")
    x0 = worst.point["x"][0]
    assert worst.reference == pytest.approx(TRUE_DERIVATIVE[name](x0), rel=1e-6)  # the central difference is right
    assert worst.value == pytest.approx(COMPLEX_STEP[name](x0), rel=1e-9)
    assert report.message.startswith("the dynamics are not complex-step safe: A[1, 0] = d f[1] ('x[1]') / d x[0]")
    assert "np.abs, np.real (or .real), np.linalg.norm and casts to float" in report.message
    assert "np.sqrt(x * x) for |x|" in report.message and "give its Jacobians" in report.message


def test_wrong_path_jacobians_are_named():
    stepped = unicycle_keep_out(20)

    def wrong(x, u):
        G_x, G_u = stepped.path_jac(x, u)
        return -G_x, G_u

    problem = seqcvx.Problem(stepped.dynamics, stepped.x0, n_u=1, horizon=12.0, N=20, objective=stepped.objective,
                             constraints=stepped.constraints, u_bounds=stepped.u_bounds, x_scale=stepped.x_scale,
                             path_constraints=stepped.path_constraints, path_jacobians=wrong,
                             path_names=stepped.path_names)
    report = seqcvx.check_derivatives(problem, random_points=0)
    worst = report.mismatches[0]
    assert worst.function == "path_constraints" and worst.comparison == "path_jacobians vs complex step"
    assert re.fullmatch(r"G_x\[[01], [01]\]", worst.entry)
    assert worst.value == pytest.approx(-worst.reference, rel=1e-12) and worst.reference != 0.0
    assert report.points == 21


@pytest.mark.parametrize(("kind", "note"), [
    ("rejects complex input", "compared with central differences only"),
    ("drops the imaginary part", "not complex-step safe, but unused: 'jacobians' is given"),
])
def test_right_jacobians_of_dynamics_complex_step_cannot_handle_pass_against_central_differences(kind, note):
    def f(x, u):  # a pendulum, written with code complex step cannot differentiate
        if kind == "rejects complex input" and np.iscomplexobj(x):
            raise TypeError("real input only (as some libraries' special functions)")
        angle = np.real(x[:, 0]) if kind == "drops the imaginary part" else x[:, 0]
        return np.stack([x[:, 1], -np.sin(angle) + u[:, 0]], axis=1)

    def jacobians(x, u):
        A = np.zeros((len(x), 2, 2))
        A[:, 0, 1] = 1.0
        A[:, 1, 0] = -np.cos(x[:, 0])
        return A, np.tile([[[0.0], [1.0]]], (len(x), 1, 1))

    problem = seqcvx.Problem(f, [1.0, 0.0], n_u=1, horizon=1.0, N=10, objective=lambda X, U: cp.sum_squares(U),
                             jacobians=jacobians, u_bounds=([-1.0], [1.0]))
    report = seqcvx.check_derivatives(problem)
    assert report.ok, report.message
    assert len(report.notes) == 1 and note in report.notes[0]
    wrong = seqcvx.Problem(f, [1.0, 0.0], n_u=1, horizon=1.0, N=10, objective=lambda X, U: cp.sum_squares(U),
                           jacobians=lambda x, u: (-jacobians(x, u)[0], jacobians(x, u)[1]), u_bounds=([-1.0], [1.0]))
    worst = seqcvx.check_derivatives(wrong).mismatches[0]
    assert worst.comparison == "jacobians vs central difference" and worst.entry in ("A[0, 1]", "A[1, 0]")
    assert worst.value == pytest.approx(-worst.reference, rel=1e-6)


def test_check_derivatives_prints_only_when_asked(capsys):
    seqcvx.check_derivatives(seqcvx.double_integrator())
    assert capsys.readouterr().out == ""
    report = seqcvx.check_derivatives(seqcvx.double_integrator(), random_points=0, verbose=True)
    assert capsys.readouterr().out == f"{report.message}\n" == "the derivatives agree at 21 points\n"


@_WRONG_JACOBIANS_OVERFLOW
def test_wrong_jacobians_stop_the_solve_before_it_iterates_naming_the_entry_and_both_values(monkeypatch):
    """Issue 18, item 6: no iterations on derivatives known to be wrong; the message names the entry, both values,
    the point and the option that solves with them anyway."""
    calls = []
    original = seqcvx.iteration.subproblem.Subproblem.solve
    monkeypatch.setattr(seqcvx.iteration.subproblem.Subproblem, "solve",
                        lambda self, *a, **k: calls.append(1) or original(self, *a, **k))
    result = seqcvx.solve(_car_with(_sign_error))
    assert result.status is Status.WRONG_JACOBIANS and not result.success
    assert result.iterations == 0 and result.history == [] and calls == []
    c = CarParameters()
    expected = c.K_r**2 / (c.M * c.r**2) * c.K_m  # d(omega')/di, 0.991736 1/(A s^2)
    assert result.message.startswith(f"{Status.WRONG_JACOBIANS.message}: 'jacobians' disagrees with complex step: "
                                     f"A[1, 0] = d f[1] ('omega') / d x[0] ('i') is {-expected:.6g} by 'jacobians' "
                                     f"but {expected:.6g} by complex step at node 0 of the guess (t = 0 s)")
    assert "check_jacobians=False" in result.message
    assert np.array_equal(result.x[0], seqcvx.electric_car(50).x0)  # the guess (re-simulated, as every result)
    assert result.simulation.x.shape == (51, 4)
    with pytest.raises(seqcvx.ProblemDefinitionError, match="'check_jacobians' must be True or False, got 1"):
        seqcvx.solve(_car_with(_sign_error), check_jacobians=1)


@pytest.mark.slow  # the car iterated with wrong Jacobians, then the right ones: 6 s (the fail-fast test above is quick)
@_WRONG_JACOBIANS_OVERFLOW
def test_a_failure_from_wrong_jacobians_says_so():
    # (The feasibility restoration's wrong model neither reaches feasibility nor a stationary point: no INFEASIBLE.)
    result = seqcvx.solve(_car_with(_sign_error), check_jacobians=False, max_iterations=40, engine="numpy")
    assert result.status is Status.MAX_ITERATIONS
    assert "the derivatives seqcvx uses are wrong, which alone can cause this: 'jacobians' disagrees with complex " \
           "step: A[1, 0]" in result.message
    right = seqcvx.solve(_car_with(seqcvx.electric_car(2).jacobians))
    assert right.success and "derivatives" not in right.message
    assert right.cost == pytest.approx(23.1171166, rel=1e-6)  # the car's N = 50 optimum, as in the other tests


def test_a_convergence_with_wrong_jacobians_is_flagged_as_possibly_not_optimal():
    vdp = seqcvx.van_der_pol(50)

    def off_by_a_little(x, u):  # d f[1] / d x[1] = 1 - x0^2, given as 1.3 - x0^2
        A = np.zeros((len(x), 2, 2))
        A[:, 0, 1] = 1.0
        A[:, 1, 0] = -2.0 * x[:, 0] * x[:, 1] - 1.0
        A[:, 1, 1] = 1.3 - x[:, 0] ** 2
        return A, np.tile([[[0.0], [1.0]]], (len(x), 1, 1))

    wrong = seqcvx.Problem(vdp.dynamics, vdp.x0, n_u=1, horizon=4.0, N=50, objective=vdp.objective,
                           constraints=vdp.constraints, u_bounds=vdp.u_bounds, jacobians=off_by_a_little)
    assert seqcvx.solve(wrong).status is Status.WRONG_JACOBIANS
    result = seqcvx.solve(wrong, check_jacobians=False, engine="numpy")  # the engine that uses them
    optimum = seqcvx.solve(vdp)
    assert result.status is Status.CONVERGED  # a feasible point, verified by the re-simulation ...
    assert result.cost > optimum.cost * (1 + 1e-3)  # ... but not the optimum
    assert "but the derivatives seqcvx uses are wrong, so the iterate may not be optimal: 'jacobians' disagrees " \
           "with complex step: A[1, 1]" in result.message
    assert "derivatives" not in optimum.message
    # CasADi differentiates the traced dynamics and never calls the Jacobians given: the optimum, and the message
    # says the Jacobians disagree without blaming the iterate on them.
    traced = seqcvx.solve(wrong, check_jacobians=False, engine="casadi")
    assert traced.status is Status.CONVERGED and traced.engine == "casadi"
    assert traced.cost == pytest.approx(optimum.cost, rel=1e-9)
    assert "but the solve did not use them (CasADi differentiated the traced dynamics): 'jacobians' disagrees " \
           "with complex step: A[1, 1]" in traced.message


def test_every_iteration_line_keeps_its_columns_apart(caplog):
    """A ratio beyond the eight columns of ρ (-2952.329) and a subproblem solved only inaccurately: each field of the
    logged line still stands apart (they had run into the weight's and the KKT residual's)."""
    import logging

    from seqcvx.results.iteration_log import log_iterate
    from seqcvx.results.result import Iterate

    record = Iterate(iteration=16, merit=3.976e-2, model_cost=-6.57e-2, virtual_control=8.9e-5, defect=1.2e-1,
                     step=4.9e-1, trust_weight=1e-7, rho=-2952.329, accepted=False, solver_time=4e-3,
                     subproblem_status="optimal_inaccurate", kkt=1.0)
    with caplog.at_level(logging.INFO, logger="seqcvx"):
        log_iterate(record)
    fields = caplog.records[-1].getMessage().split()
    assert fields[:7] == ["16", "3.97600000e-02", "-6.57000000e-02", "8.9e-05", "1.2e-01", "4.9e-01", "1.0e-07"]
    assert float(fields[7]) == pytest.approx(-2952.329, rel=0.05)
    assert fields[8:] == ["1.0e+00", "no", "(optimal_inaccurate)", "4.0"]
