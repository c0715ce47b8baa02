"""The subproblem assembly and the convex back-ends: same answers whichever way the QP is solved.

Every native back-end runs each test (osqp-python's style), with its own tolerance where ADMM's
differs: PIQP and Clarabel are interior-point methods solved to 1e-8; OSQP is polished.
"""

import cvxpy as cp
import numpy as np
import pytest

import seqcvx
from seqcvx.backends import available_solvers
from seqcvx.iteration.subproblem import Subproblem
from seqcvx.models import unicycle_keep_out
from seqcvx.transcription.discretize import discretize, rollout
from seqcvx.transcription.flow_model import FlowModel

WEIGHT, LAMBDA = 40.0, 300.0
NATIVE = ("piqp", "clarabel", "osqp")
#: How closely each back-end's subproblem solution matches an independent cvxpy + Clarabel solve.
STEP_TOL = {"piqp": 1e-6, "clarabel": 1e-6, "osqp": 1e-4}


def _reference_candidate(problem, x, u, model):
    """The same subproblem written directly in cvxpy (the module docstring's formulation)."""
    N, n = problem.N, problem.n_x
    sx, su = problem.x_scale, problem.u_scale
    Xh, Uh, V = cp.Variable((N + 1, n)), cp.Variable((N, problem.n_u)), cp.Variable((N, n))
    X, U = Xh @ np.diag(sx), Uh @ np.diag(su)
    A_hat = model.A * sx[None, None, :] / sx[None, :, None]
    B_hat = model.B * su[None, None, :] / sx[None, :, None]
    xs, us = x / sx, u / su
    constraints = [Xh[0] == problem.x0 / sx]
    for k in range(N):
        c_k = model.flow[k] / sx - A_hat[k] @ xs[k] - B_hat[k] @ us[k]
        constraints.append(Xh[k + 1] == A_hat[k] @ Xh[k] + B_hat[k] @ Uh[k] + c_k + V[k])
    lower, upper = problem.x_bounds
    for j in range(n):
        if np.isfinite(upper[j]):
            constraints += [X[1:, j] <= upper[j], X[1:, j] >= lower[j]]
    constraints += [U >= problem.u_bounds[0], U <= problem.u_bounds[1]]
    constraints += problem.constraints(X, U)
    objective = (problem.objective(X, U) + LAMBDA * cp.sum(cp.abs(V))
                 + WEIGHT / N * (cp.sum_squares(Xh - xs) + cp.sum_squares(Uh - us)))
    cp.Problem(cp.Minimize(objective), constraints).solve(solver=cp.CLARABEL)
    return X.value, U.value


@pytest.fixture(scope="module")
def car_iterate():
    problem = seqcvx.electric_car(40)
    u = seqcvx.seed_pulse(40)
    x = rollout(FlowModel(problem), u)
    return problem, x, u, discretize(FlowModel(problem), x, u)


@pytest.mark.parametrize("solver", NATIVE)
def test_assembled_subproblem_matches_a_direct_cvxpy_formulation(car_iterate, solver):
    tol = STEP_TOL[solver]
    problem, x, u, model = car_iterate
    expected_x, expected_u = _reference_candidate(problem, x, u, model)
    subproblem = Subproblem(problem, FlowModel(problem), solver=solver, virtual_weight=LAMBDA)
    candidate = subproblem.solve(x, u, model, None, WEIGHT)
    assert candidate.solved, candidate.status
    np.testing.assert_allclose(candidate.w, expected_u, atol=tol)
    np.testing.assert_allclose(candidate.x / problem.x_scale, expected_x / problem.x_scale, atol=tol)


@pytest.mark.parametrize("solver", ["piqp", "clarabel"])  # OSQP stops at the accuracy asked (here 1e-4)
def test_repeated_solves_reuse_the_workspace_and_stay_exact(car_iterate, solver):
    problem, x, u, model = car_iterate
    subproblem = Subproblem(problem, FlowModel(problem), solver=solver, virtual_weight=LAMBDA)
    first = subproblem.solve(x, u, model, None, WEIGHT)
    moved = discretize(FlowModel(problem), first.x, first.w)
    second = subproblem.solve(first.x, first.w, moved, None, WEIGHT)  # data updated in place
    fresh = Subproblem(problem, FlowModel(problem), solver=solver, virtual_weight=LAMBDA).solve(
        first.x, first.w, moved, None, WEIGHT)
    # Equal to the solver's tolerance; a stale value anywhere would show at O(1e-2).
    np.testing.assert_allclose(second.w, fresh.w, atol=STEP_TOL[solver])
    assert second.cost == pytest.approx(fresh.cost, rel=STEP_TOL[solver])


#: Discrete optima on the default grids (800 RK4 steps over the horizon for the car and Van der
#: Pol), from CasADi + IPOPT on the identical transcription (examples/compare_solvers.py,
#: examples/references.py; the unicycle's keep-out zones are path constraints at the nodes).
IPOPT_OPTIMA = {("car", 100): 22.891071565, ("car", 1000): 22.771850892,
                ("van_der_pol", 100): 2.860467896, ("van_der_pol", 1000): 2.878027516,
                ("unicycle_keep_out", 40): 2.2065204946}
FACTORIES = {"car": seqcvx.electric_car, "van_der_pol": seqcvx.van_der_pol, "unicycle_keep_out": unicycle_keep_out}


#: N = 1000: OSQP takes 45 s on Van der Pol (13 iterations of ADMM programs with 6000 variables), 3 s on the car.
SLOW = {("van_der_pol", 1000), ("car", 1000)}


@pytest.mark.parametrize(("kind", "N"), [pytest.param(kind, N, marks=[pytest.mark.slow] if (kind, N) in SLOW else [])
                                         for kind, N in sorted(IPOPT_OPTIMA)])
def test_every_back_end_reaches_the_same_optimum(kind, N):
    costs = {}
    for solver in NATIVE:
        result = seqcvx.solve(FACTORIES[kind](N), solver=solver)
        assert result.success, (solver, result.message)
        assert result.solver == solver
        costs[solver] = result.cost
    for solver in NATIVE:
        assert costs[solver] == pytest.approx(costs["clarabel"], rel=1e-6), solver
        assert costs[solver] == pytest.approx(IPOPT_OPTIMA[kind, N], rel=1e-6), solver


@pytest.mark.parametrize("solver", NATIVE)
def test_repeated_solves_are_bit_identical(solver):
    first, second = (seqcvx.solve(seqcvx.electric_car(40), solver=solver) for _ in range(2))
    assert first.success and second.success
    np.testing.assert_array_equal(first.x, second.x)
    np.testing.assert_array_equal(first.u, second.u)
    assert first.cost == second.cost and first.iterations == second.iterations
    assert [h.model_cost for h in first.history] == [h.model_cost for h in second.history]


def test_another_installed_cvxpy_solver_can_be_named():
    assert "scs" in available_solvers()
    problem = seqcvx.van_der_pol(20)
    reference = seqcvx.solve(problem)
    result = seqcvx.solve(problem, solver="scs")
    assert result.success, result.message
    assert result.cost == pytest.approx(reference.cost, rel=1e-4)


def _cone_problem() -> seqcvx.Problem:
    """x' = u to x(1) = 1 with a second-order cone on the first control."""
    return seqcvx.Problem(
        lambda x, u: u.copy(), [0.0, 0.0], n_u=2, horizon=1.0, N=5,
        objective=lambda X, U: cp.sum_squares(U),
        constraints=lambda X, U: [X[-1] == 1.0, cp.norm(U[0]) <= 5.0],
    )


@pytest.mark.parametrize("solver", ["osqp", "piqp"])
def test_a_qp_solver_refuses_cone_constraints_with_a_clear_message(solver):
    with pytest.raises(seqcvx.SolverUnavailableError,
                       match=rf"solver '{solver}' handles only linear constraints, but the constraints need "
                             r"\['soc'\] cones; use solver='clarabel'"):
        seqcvx.solve(_cone_problem(), solver=solver)


def test_auto_takes_piqp_for_a_qp_and_clarabel_for_cones(caplog):
    with caplog.at_level("INFO", logger="seqcvx"):
        cones = seqcvx.solve(_cone_problem())
        qp = seqcvx.solve(seqcvx.electric_car(20))
    assert cones.success and cones.solver == "clarabel"
    assert qp.success and qp.solver == "piqp"
    headers = [r.getMessage() for r in caplog.records if r.getMessage().startswith("seqcvx: ")]
    assert headers[0].endswith("solver clarabel (auto: the constraints need soc cones)")
    assert headers[1].endswith("solver piqp (auto: the subproblems are QPs)")
    # Named explicitly, the back-end is the one asked for, in lower case, and the header says only its name.
    caplog.clear()
    with caplog.at_level("INFO", logger="seqcvx"):
        named = seqcvx.solve(seqcvx.electric_car(20), solver="CLARABEL")
    assert named.solver == "clarabel" and named.cost == pytest.approx(qp.cost, rel=1e-6)
    assert caplog.records[0].getMessage().endswith("solver clarabel")
