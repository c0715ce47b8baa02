"""The catalogue of bad input: each entry raises a specific exception, before any solve, whose
message names the argument and what was expected."""

from __future__ import annotations

import re

import cvxpy as cp
import numpy as np
import pytest

import seqcvx


def _integrator(**overrides):
    """x' = u from 0 to 1 in 1 s: the least-effort control is constant 1."""
    options = dict(n_u=1, horizon=1.0, N=10, objective=lambda X, U: cp.sum_squares(U),
                   constraints=lambda X, U: [X[-1, 0] == 1.0])
    options.update(overrides)
    dynamics = options.pop("dynamics", lambda x, u: u.copy())
    x0 = options.pop("x0", [0.0])
    return seqcvx.Problem(dynamics, x0, **options)


def _nan_beyond_half(x, u):
    """x' = u, but NaN once x exceeds 0.5 (reached only during the iteration)."""
    return np.where(x > 0.5, np.nan, u)


def _one_state_at_a_time(x, u):
    """The dynamics of a mass on a spring written for one state of shape (2,), not for a batch."""
    dx = np.zeros(2)
    dx[0] = x[1]
    dx[1] = -x[0] + u[0]
    return dx


_SQUARED = cp.Parameter(value=2.0)

CATALOGUE = {
    # -- the problem's size and time ------------------------------------------------------
    "N zero": (lambda: _integrator(N=0), seqcvx.ProblemDefinitionError, "'N' must be an integer >= 1"),
    "N not an integer": (lambda: _integrator(N=10.5), seqcvx.ProblemDefinitionError, "'N' must be an integer"),
    "horizon negative": (lambda: _integrator(horizon=-1.0), seqcvx.ProblemDefinitionError,
                         "'horizon' must be finite and positive"),
    "horizon infinite": (lambda: _integrator(horizon=np.inf), seqcvx.ProblemDefinitionError,
                         "'horizon' must be finite and positive"),
    "horizon not a number": (lambda: _integrator(horizon="ten"), seqcvx.ProblemDefinitionError,
                             "'horizon' must be a number"),
    "substeps odd": (lambda: _integrator(substeps=3), seqcvx.ProblemDefinitionError,
                     "'substeps' must be an even integer"),
    # -- shapes ----------------------------------------------------------------------------
    "x0 two-dimensional": (lambda: _integrator(x0=[[0.0]]), seqcvx.ProblemDefinitionError,
                           "'x0' must only have one dimension"),
    "x0 NaN": (lambda: _integrator(x0=[np.nan]), seqcvx.ProblemDefinitionError, "'x0' must be finite"),
    "guess of the wrong length": (lambda: seqcvx.solve(_integrator(), initial_guess=np.zeros((9, 1))),
                                  seqcvx.ProblemDefinitionError, r"'initial_guess' must have shape \(10, 1\)"),
    "guess with NaN": (lambda: seqcvx.solve(_integrator(), initial_guess=np.full((10, 1), np.nan)),
                       seqcvx.ProblemDefinitionError, "'initial_guess' must be finite"),
    "guess states of the wrong shape": (
        lambda: seqcvx.solve(_integrator(), initial_guess=(np.zeros((10, 1)), np.zeros((10, 1)))),
        seqcvx.ProblemDefinitionError, r"'initial_guess\[0\]' must have shape \(11, 1\)"),
    "guess states not starting at x0": (
        lambda: seqcvx.solve(_integrator(), initial_guess=(np.ones((11, 1)), np.zeros((10, 1)))),
        seqcvx.ProblemDefinitionError, r"'initial_guess\[0\]\[0\]' must equal x0"),
    "dynamics of the wrong shape": (lambda: _integrator(dynamics=lambda x, u: np.hstack([u, u])),
                                    seqcvx.DynamicsError, r"'dynamics' returned shape \(2, 2\)"),
    "jacobian A of the wrong shape": (
        lambda: _integrator(jacobians=lambda x, u: (np.zeros((len(x), 2, 2)), np.ones((len(x), 1, 1)))),
        seqcvx.DynamicsError, r"'jacobians' returned A of shape \(2, 2, 2\); expected \(2, 1, 1\)"),
    "jacobian B not finite": (
        lambda: _integrator(jacobians=lambda x, u: (np.zeros((len(x), 1, 1)), np.full((len(x), 1, 1), np.inf))),
        seqcvx.DynamicsError, "'jacobians' returned a non-finite entry in B"),
    # -- values coming out of the dynamics --------------------------------------------------
    "dynamics NaN at x0": (lambda: _integrator(dynamics=lambda x, u: np.full_like(x, np.nan)),
                           seqcvx.DynamicsError, r"'dynamics' returned nan for state 0 \('x\[0\]'\)"),
    "dynamics NaN later in the solve": (
        lambda: seqcvx.solve(_integrator(dynamics=_nan_beyond_half)),
        seqcvx.DynamicsError, r"returned nan for state 0 \('x\[0\]'\)(.|\n)*raised on interval \d+ \(node \d+, t = "),
    "dynamics written for one state": (
        lambda: _integrator(dynamics=lambda x, u: np.array([x[1], -x[0] + u[0]]), x0=[1.0, 0.0]),
        seqcvx.DynamicsError, r"'dynamics' is not vectorised: on one state \(x of shape \(2,\), u of shape \(1,\)\) "
                              r"it returns shape \(2,\), but on a batch of 3 .* it failed \(DynamicsError: 'dynamics' "
                              r"returned shape \(2, 2\) .* It must return shape \(3, 2\)"),
    "dynamics filling a vector for one state": (
        lambda: _integrator(dynamics=_one_state_at_a_time, x0=[1.0, 0.0]),
        seqcvx.DynamicsError, r"'dynamics' is not vectorised: .* it failed \(ValueError: setting an array element "
                              r"with a sequence\)\. It must return shape \(3, 2\): index the columns"),
    "jacobians written for one state": (
        lambda: _integrator(jacobians=lambda x, u: (np.zeros((1, 1)), np.ones((1, 1)))),
        seqcvx.DynamicsError, r"'jacobians' is not vectorised: on one state .* it returns A of shape \(1, 1\) "
                              r"and B of shape \(1, 1\), .* It must return A of shape \(2, 1, 1\) and B of shape "
                              r"\(2, 1, 1\)"),
    "dynamics returning a ragged list": (
        lambda: _integrator(dynamics=lambda x, u: [x[:, 1], 0.0], x0=[1.0, 0.0]),
        seqcvx.DynamicsError, r"'dynamics' returned a list numpy cannot make into one array of shape \(3, 2\) "
                              r"\(entries of shapes \[\(3,\), \(\)\]\)(.|\n)*seqcvx: raised while Problem\(\) checked "
                              r"'dynamics' on a batch of 3"),
    "dynamics raising while Problem() checks it": (
        lambda: _integrator(dynamics=lambda x, u: x @ np.ones((3, 2)), x0=[1.0, 0.0]),
        ValueError, r"matmul(.|\n)*\nseqcvx: raised while Problem\(\) checked 'dynamics' on a batch of 3: x of shape "
                    r"\(3, 2\), u of shape \(3, 1\) \(each row x0 and the default controls\), expecting shape "
                    r"\(3, 2\)"),
    "dynamics dropping the imaginary part": (
        lambda: _integrator(dynamics=lambda x, u: np.real(u).astype(float)),
        seqcvx.DynamicsError, "dropped the imaginary part"),
    # -- bounds and scales ---------------------------------------------------------------------
    "control bounds crossed": (lambda: _integrator(u_bounds=([1.0], [0.0])), seqcvx.ProblemDefinitionError,
                               "lower > upper"),
    "state bounds crossed": (lambda: _integrator(x_bounds=([2.0], [-2.0])), seqcvx.ProblemDefinitionError,
                             "lower > upper"),
    "state bounds of the wrong length": (
        lambda: _integrator(x_bounds=([0.0, 0.0], [1.0, 1.0])),
        seqcvx.ProblemDefinitionError, r"'x_bounds\[0\]' must have shape \(1,\), got \(2,\)"),
    "scale zero": (lambda: _integrator(x_scale=[0.0]), seqcvx.ProblemDefinitionError,
                   "'x_scale' must be finite and positive"),
    # -- solver and options ---------------------------------------------------------------------
    "unknown solver": (lambda: seqcvx.solve(_integrator(), solver="gurobi-xyz"), seqcvx.SolverUnavailableError,
                       "'solver' must be one of .*clarabel.*osqp"),
    "a linear-programming solver": (lambda: seqcvx.solve(_integrator(), solver="scipy"), seqcvx.SolverUnavailableError,
                                    r"installed solvers \['auto', 'piqp', 'clarabel', 'osqp'"),
    "solver not a string": (lambda: seqcvx.solve(_integrator(), solver=3), seqcvx.SolverUnavailableError,
                            "'solver' must be a string"),
    "OSQP on a cone program": (
        lambda: seqcvx.solve(_integrator(objective=lambda X, U: cp.norm(U, 2)), solver="osqp"),
        seqcvx.SolverUnavailableError, "solver 'osqp' handles only linear constraints"),
    "unknown option": (lambda: seqcvx.solve(_integrator(), max_iter=5), TypeError,
                       "unexpected keyword argument 'max_iter'"),
    "unknown problem option": (lambda: _integrator(substep=4), TypeError, "unexpected keyword argument 'substep'"),
    "iteration limit zero": (lambda: seqcvx.solve(_integrator(), max_iterations=0), seqcvx.ProblemDefinitionError,
                             "'max_iterations' must be an integer >= 1"),
    "tolerance negative": (lambda: seqcvx.solve(_integrator(), step_tol=-1e-6), seqcvx.ProblemDefinitionError,
                           "'step_tol' must be a finite positive number"),
    "trust bounds excluding the weight": (
        lambda: seqcvx.solve(_integrator(), trust_weight=10.0, trust_bounds=(100.0, 1000.0)),
        seqcvx.ProblemDefinitionError, "'trust_bounds' must satisfy"),
    "time limit zero": (lambda: seqcvx.solve(_integrator(), time_limit=0.0), seqcvx.ProblemDefinitionError,
                        "'time_limit' must be a positive number"),
    "callback not callable": (lambda: seqcvx.solve(_integrator(), callback="print"), seqcvx.ProblemDefinitionError,
                              "'callback' must be callable"),
    "unknown derivatives": (lambda: seqcvx.solve(_integrator(), derivatives="exact"), seqcvx.ProblemDefinitionError,
                            "'derivatives' must be one of"),
    # -- the user's objective and constraints ---------------------------------------------------
    "objective not convex": (lambda: seqcvx.solve(_integrator(objective=lambda X, U: -cp.sum_squares(U))),
                             seqcvx.ConstraintError, "'objective' is not convex"),
    "objective not DPP": (
        lambda: seqcvx.solve(_integrator(objective=lambda X, U: cp.square(_SQUARED) * cp.sum_squares(U))),
        seqcvx.ConstraintError, "'objective' is not DPP"),
    "objective not a scalar": (lambda: seqcvx.solve(_integrator(objective=lambda X, U: cp.square(U))),
                               seqcvx.ConstraintError, r"'objective' must return a scalar cvxpy expression"),
    "constraint not convex": (
        lambda: seqcvx.solve(_integrator(constraints=lambda X, U: [X[-1, 0] == 1.0, cp.square(X[-1, 0]) == 1.0])),
        seqcvx.ConstraintError, "'constraints' item 1 is not convex"),
    "constraint not a constraint": (lambda: seqcvx.solve(_integrator(constraints=lambda X, U: [X[-1, 0]])),
                                    seqcvx.ConstraintError, "'constraints' item 0 is index, not a cvxpy constraint"),
    "constraint on variables of the wrong shape": (
        lambda: seqcvx.solve(_integrator(constraints=lambda X, U: [X @ np.ones(3) == 0.0])),
        seqcvx.ConstraintError, r"'constraints' failed on X of shape \(11, 1\)"),
    "constraint indexing past the states": (
        lambda: seqcvx.solve(_integrator(constraints=lambda X, U: [X[-1, 2] == 1.0])),
        seqcvx.ConstraintError, r"'constraints' failed on X of shape \(11, 1\) \(N \+ 1, n_x\)"),
    # -- check_derivatives ------------------------------------------------------------------------
    "derivative check of something not a problem": (
        lambda: seqcvx.check_derivatives(seqcvx.solve), TypeError,
        "'problem' must be a seqcvx.Problem, got function"),
    "derivative check at a negative number of random points": (
        lambda: seqcvx.check_derivatives(_integrator(), random_points=-1), seqcvx.ProblemDefinitionError,
        "'random_points' must be an integer >= 0, got -1"),
    "derivative check with a zero tolerance": (
        lambda: seqcvx.check_derivatives(_integrator(), rtol=0.0), seqcvx.ProblemDefinitionError,
        "'rtol' must be a finite positive number, got 0.0"),
    "derivative check at a guess of the wrong shape": (
        lambda: seqcvx.check_derivatives(_integrator(), initial_guess=np.zeros((9, 1))),
        seqcvx.ProblemDefinitionError, r"'initial_guess' must have shape \(10, 1\)"),
    # -- a free final time, static parameters, path constraints (issue 9) ---------------------------
    "horizon pair starting at 0": (lambda: _integrator(horizon=(0.0, 1.0)), seqcvx.ProblemDefinitionError,
                                   r"'horizon\[0\]' must be finite and positive, got 0.0"),
    "horizon pair negative": (lambda: _integrator(horizon=(-1.0, 1.0)), seqcvx.ProblemDefinitionError,
                              r"'horizon\[0\]' must be finite and positive, got -1.0"),
    "horizon pair crossed": (lambda: _integrator(horizon=(2.0, 1.0)), seqcvx.ProblemDefinitionError,
                             r"'horizon' must satisfy T_min <= T_max, got \(2.0, 1.0\)"),
    "horizon of three values": (lambda: _integrator(horizon=(1.0, 2.0, 3.0)), seqcvx.ProblemDefinitionError,
                                r"'horizon' must be a duration T or a pair \(T_min, T_max\), got 3 values"),
    "horizon pair with NaN": (lambda: _integrator(horizon=(np.nan, 1.0)), seqcvx.ProblemDefinitionError,
                              r"'horizon\[0\]' must be finite and positive, got nan"),
    "horizon pair unbounded": (lambda: _integrator(horizon=(1.0, np.inf)), seqcvx.ProblemDefinitionError,
                               r"'horizon\[1\]' must be finite and positive, got inf"),
    "horizon pair of text": (lambda: _integrator(horizon=("one", 2.0)), seqcvx.ProblemDefinitionError,
                             r"'horizon\[0\]' must be a number, got 'one'"),
    "parameter count negative": (lambda: _integrator(n_p=-1), seqcvx.ProblemDefinitionError,
                                 "'n_p' must be an integer >= 0, got -1"),
    "parameter bounds crossed": (lambda: _integrator(n_p=1, p_bounds=([2.0], [1.0]), dynamics=lambda x, u, p: p * u),
                                 seqcvx.ProblemDefinitionError, "'p_bounds' has lower > upper at index 0: 2.0 > 1.0"),
    "parameter bounds with NaN": (
        lambda: _integrator(n_p=1, p_bounds=([np.nan], [1.0]), dynamics=lambda x, u, p: p * u),
        seqcvx.ProblemDefinitionError, "'p_bounds' must not contain NaN"),
    "parameter bounds of the wrong length": (
        lambda: _integrator(n_p=1, p_bounds=([0.0, 0.0], [1.0, 1.0]), dynamics=lambda x, u, p: p * u),
        seqcvx.ProblemDefinitionError, r"'p_bounds\[0\]' must have shape \(1,\), got \(2,\)"),
    "parameter scale zero": (lambda: _integrator(n_p=1, p_scale=[0.0], dynamics=lambda x, u, p: p * u),
                             seqcvx.ProblemDefinitionError, r"'p_scale' must be finite and positive, got \[0.\]"),
    "parameter scale negative": (lambda: _integrator(n_p=1, p_scale=[-2.0], dynamics=lambda x, u, p: p * u),
                                 seqcvx.ProblemDefinitionError, r"'p_scale' must be finite and positive, got \[-2.\]"),
    "parameter names too many": (
        lambda: _integrator(n_p=1, parameter_names=("a", "b"), dynamics=lambda x, u, p: p * u),
        seqcvx.ProblemDefinitionError, "'parameter_names' must have 1 entries, got 2"),
    "dynamics without the parameters": (
        lambda: _integrator(n_p=1), TypeError,
        r"takes 2 positional arguments but 3 were given(.|\n)*seqcvx: raised while Problem\(\) checked 'dynamics' on "
        r"a batch of 2: x of shape \(2, 1\), u of shape \(2, 1\), p of shape \(2, 1\)"),
    "path constraints without the parameters": (
        lambda: _integrator(n_p=1, dynamics=lambda x, u, p: p * u, path_constraints=lambda x, u: x - 1.0), TypeError,
        r"takes 2 positional arguments but 3 were given(.|\n)*seqcvx: raised while Problem\(\) checked "
        r"'path_constraints' on a batch of 2: x of shape \(2, 1\), u of shape \(2, 1\), p of shape \(2, 1\)"),
    "path constraints three-dimensional": (
        lambda: _integrator(path_constraints=lambda x, u: x[:, :, None]), seqcvx.DynamicsError,
        r"'path_constraints' returned shape \(2, 1, 1\) for x of shape \(2, 1\); expected \(2, n_g\)"),
    "path constraints returning NaN": (
        lambda: _integrator(path_constraints=lambda x, u: np.full((len(x), 1), np.nan)), seqcvx.DynamicsError,
        r"'path_constraints' returned nan for constraint 0 \('g\[0\]'\) at row 0 of the batch"),
    "path constraints not complex-step safe (astype)": (
        lambda: _integrator(path_constraints=lambda x, u: (x - 0.5).real.astype(float)), seqcvx.DynamicsError,
        r"'path_constraints' dropped the imaginary part \(avoid float\(\), .astype\(float\), np.abs and np.maximum\); "
        r"give its Jacobians instead"),
    "path constraints not complex-step safe (np.abs)": (
        lambda: _integrator(path_constraints=lambda x, u: np.abs(x) - 0.8), seqcvx.DynamicsError,
        r"'path_constraints' dropped the imaginary part"),
    "path constraints not callable": (lambda: _integrator(path_constraints=3), seqcvx.ProblemDefinitionError,
                                      "'path_constraints' must be callable, got 3"),
    "path jacobians without path constraints": (
        lambda: _integrator(path_jacobians=lambda x, u: (x, u)), seqcvx.ProblemDefinitionError,
        "'path_jacobians' needs 'path_constraints'"),
    "path jacobians with NaN": (
        lambda: _integrator(path_constraints=lambda x, u: x - 1.0,
                            path_jacobians=lambda x, u: (np.full((len(x), 1, 1), np.nan), np.zeros((len(x), 1, 1)))),
        seqcvx.DynamicsError, "'path_jacobians' returned a non-finite entry in G_x"),
    "path scale zero": (lambda: _integrator(path_constraints=lambda x, u: x - 1.0, path_scale=[0.0]),
                        seqcvx.ProblemDefinitionError, "'path_scale' must be finite and positive"),
    "path names too many": (lambda: _integrator(path_constraints=lambda x, u: x - 1.0, path_names=("a", "b")),
                            seqcvx.ProblemDefinitionError, "'path_names' must have 1 entries, got 2"),
    "between_nodes not a bool": (lambda: _integrator(between_nodes="yes"), seqcvx.ProblemDefinitionError,
                                 "'between_nodes' must be True or False, got 'yes'"),
    "final time simulated outside the horizon": (
        lambda: seqcvx.simulate(_integrator(), np.zeros((10, 1)), final_time=2.0), seqcvx.ProblemDefinitionError,
        "'final_time' must be the fixed horizon 1.0 s, got 2.0"),
    "final time simulated negative": (
        lambda: seqcvx.simulate(_integrator(horizon=(0.5, 2.0)), np.zeros((10, 1)), final_time=-1.0),
        seqcvx.ProblemDefinitionError, "'final_time' must be finite and positive, got -1.0"),
    "parameters simulated without any": (
        lambda: seqcvx.simulate(_integrator(), np.zeros((10, 1)), parameters=[1.0]), seqcvx.ProblemDefinitionError,
        r"'parameters' must have shape \(0,\), got \(1,\)"),
    "gear ratio bounds from zero": (lambda: seqcvx.electric_car(10, gear_ratio_bounds=(0.0, 20.0)),
                                    seqcvx.ProblemDefinitionError, "'gear_ratio_bounds' must satisfy 0 < low <= high"),
    "gear ratio bounds crossed": (lambda: seqcvx.electric_car(10, gear_ratio_bounds=(20.0, 5.0)),
                                  seqcvx.ProblemDefinitionError, "'gear_ratio_bounds' must satisfy 0 < low <= high"),
    "gear ratio bounds of three": (lambda: seqcvx.electric_car(10, gear_ratio_bounds=(1.0, 2.0, 3.0)),
                                   seqcvx.ProblemDefinitionError, r"'gear_ratio_bounds' must be a pair \(low, high\)"),
    "gear ratio outside its bounds": (lambda: seqcvx.electric_car(10, gear_ratio_bounds=(12.0, 20.0)),
                                      seqcvx.ProblemDefinitionError,
                                      r"the gear ratio K_r = 10.0 \(its guess\) must lie in 'gear_ratio_bounds'"),
    # -- the car's parameters -------------------------------------------------------------------
    "negative mass": (lambda: seqcvx.electric_car(10, M=-250.0), seqcvx.ProblemDefinitionError,
                      r"'M' \(mass\) must be > 0"),
    "zero inductance": (lambda: seqcvx.electric_car(10, L_m=0.0), seqcvx.ProblemDefinitionError, "'L_m'"),
    "current limit zero": (lambda: seqcvx.electric_car(10, current_limit=0.0), seqcvx.ProblemDefinitionError,
                           "'current_limit'"),
    "duration negative": (lambda: seqcvx.electric_car(10, duration=-10.0), seqcvx.ProblemDefinitionError,
                          "'duration'"),
    "unknown car parameter": (lambda: seqcvx.electric_car(10, mass=250.0), seqcvx.ProblemDefinitionError,
                              "unknown car parameter"),
}


def test_the_catalogue_is_large():
    assert len(CATALOGUE) >= 20


@pytest.mark.parametrize("name", sorted(CATALOGUE))
def test_bad_input_gets_a_clear_error(name):
    call, error, match = CATALOGUE[name]
    with pytest.raises(error, match=match):
        call()


def test_a_non_vectorised_dynamics_error_is_chained_to_the_original():
    with pytest.raises(seqcvx.DynamicsError) as caught:
        _integrator(dynamics=_one_state_at_a_time, x0=[1.0, 0.0])
    assert isinstance(caught.value.__cause__, ValueError)
    assert "setting an array element with a sequence" in str(caught.value.__cause__)


def test_vectorised_dynamics_pass_the_check():
    """The same spring, vectorised, is accepted and solved: x'' = -x + u from (1, 0) back to rest at 0."""
    problem = _integrator(dynamics=lambda x, u: np.stack([x[:, 1], -x[:, 0] + u[:, 0]], axis=1), x0=[1.0, 0.0],
                          constraints=lambda X, U: [X[-1] == 0.0])
    assert seqcvx.solve(problem).success


def _out_of_reach(**names):
    """x'' = u, |u| <= 1, from rest: 0.5 m in 1 s at most, asked for 1 m (INFEASIBLE)."""
    return seqcvx.solve(_integrator(dynamics=lambda x, u: np.stack([x[:, 1], u[:, 0]], axis=1), x0=[0.0, 0.0],
                                    u_bounds=([-1.0], [1.0]), **names))


def test_default_names_cannot_be_read_as_the_initial_state():
    result = _out_of_reach()
    assert result.problem.state_names == ("x[0]", "x[1]") and result.problem.control_names == ("u[0]",)
    assert result.status is seqcvx.Status.INFEASIBLE
    assert re.search(r"in state 'x\[[01]\]' on interval \d+ ", result.message), result.message
    assert "x0" not in result.message


def test_the_users_names_are_the_ones_in_messages():
    result = _out_of_reach(state_names=("p", "v"), control_names=("a",))
    assert result.problem.state_names == ("p", "v") and result.problem.control_names == ("a",)
    assert re.search(r"in state '[pv]' on interval \d+ ", result.message), result.message
