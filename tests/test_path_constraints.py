"""Nonconvex path constraints: the keep-out unicycle and the rocket's thrust lower bound against CasADi + IPOPT on
the same transcription, the messages that name a violated constraint, and the errors for bad path constraints."""

from __future__ import annotations

import importlib
import re
import sys
from dataclasses import replace
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest

import seqcvx
from seqcvx.models import KEEP_OUT_ZONES, ROCKET, rocket_landing, unicycle_keep_out

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
if str(EXAMPLES) not in sys.path:
    sys.path.insert(0, str(EXAMPLES))
references = importlib.import_module("references")
shooting_nlp = importlib.import_module("shooting_nlp")


def _ipopt_from(kind: str, result: seqcvx.Result):
    """IPOPT on the same transcription, started at seqcvx's answer: an independent check that it is a KKT point."""
    spec = references.reference_problem(kind, result.problem.N)
    spec = replace(spec, u_guess=result.u, T_guess=result.final_time if result.problem.free_final_time else None)
    return shooting_nlp.solve_shooting(spec)


def test_the_unicycle_keeps_out_of_both_zones_at_a_kkt_point_ipopt_confirms():
    problem = unicycle_keep_out(30)
    result = seqcvx.solve(problem)
    assert result.success, result.message
    assert result.iterations <= 40
    # Outside every zone at every node: the scaled violation is within the feasibility tolerance.
    distance = [np.hypot(result.x[:, 0] - cx, result.x[:, 1] - cy) - r for cx, cy, r in KEEP_OUT_ZONES]
    assert min(d.min() for d in distance) > -1e-7
    # The guess, the straight line y = 0, runs through both zones: the constraints had work to do.
    straight = np.stack([np.linspace(0.0, 12.0, 31), np.zeros(31), np.zeros(31)], axis=1)
    assert np.all(problem.path(straight, np.zeros((31, 1))).max(axis=0) > 0.5)
    # IPOPT from seqcvx's answer stays there: the same local optimum of the same NLP.
    confirmed = _ipopt_from("unicycle", result)
    assert confirmed.success
    assert confirmed.cost == pytest.approx(result.cost, rel=1e-6)
    # A nonconvex problem has several local optima (the obstacle-free arch, 1.1469 at N = 50, is another); from the
    # straight line seqcvx and IPOPT reach the same one here (2.2161574 at N = 30; 2.2044357 at N = 50).
    assert result.cost == pytest.approx(references.casadi_ipopt("unicycle", 30).cost, rel=1e-6)


@pytest.mark.slow  # seqcvx's 27 iterations and IPOPT's 93 at N = 50: 9 s
def test_the_rocket_lands_at_ipopts_optimum_with_the_lower_thrust_bound_active():
    problem = rocket_landing(50)
    result = seqcvx.solve(problem)
    assert result.success, result.message
    # Measured 47; its count follows the flows' last bits, 25 to 70 (see test_problem_set.MISSED).
    assert result.iterations <= 75
    reference = references.casadi_ipopt("rocket_landing", 50)
    assert reference.success
    assert result.cost == pytest.approx(reference.cost, rel=1e-5)
    assert result.final_time == pytest.approx(reference.final_time, rel=1e-2)  # a flat optimum in T
    thrust = np.linalg.norm(result.u, axis=1)
    assert np.all(thrust >= ROCKET["rho_1"] * (1 - 1e-7)) and np.all(thrust <= ROCKET["rho_2"] * (1 + 1e-7))
    assert np.sum(thrust <= ROCKET["rho_1"] * (1 + 1e-4)) >= 5   # the nonconvex bound holds the thrust down
    assert np.sum(thrust >= ROCKET["rho_2"] * (1 - 1e-4)) >= 3   # then full thrust to stop
    slope = np.tan(ROCKET["glide_slope"]) * np.hypot(result.x[:, 0], result.x[:, 1]) - result.x[:, 2]
    assert slope.max() <= 1e-6 and result.x[:, 6].min() >= ROCKET["dry_mass"] - 1e-6
    # The re-simulated landing: within a millimetre and a millimetre per second of the pad (the scaled tolerance).
    np.testing.assert_allclose(result.simulation.x[-1, :6], 0.0, atol=1e-3)


def _blocked_unicycle() -> seqcvx.Problem:
    """The unicycle asked to end inside a zone: infeasible."""
    return unicycle_keep_out(20, zones=((10.0, 0.0, 1.0),))


def test_an_unreachable_path_constraint_is_named_with_its_node_and_time():
    result = seqcvx.solve(_blocked_unicycle(), max_iterations=60)
    assert not result.success
    assert result.status is seqcvx.Status.INFEASIBLE
    match = re.search(r"violated constraint: largest ([0-9.e+-]+) \(scaled\) of 'zone 1' at node (\d+) "
                      r"\(t = ([0-9.]+) s\)", result.message)
    assert match, result.message
    node, t = int(match.group(2)), float(match.group(3))
    assert t == pytest.approx(node * 12.0 / 20)
    assert node >= 15  # near the goal, which sits inside the zone
    assert float(match.group(1)) > 1e-3


def test_a_nonconvex_cvxpy_constraint_points_to_path_constraints_in_the_users_terms():
    def constraints(X, U):
        return [X[-1] == np.array([10.0, 0.0, 0.0]), cp.square(X[:, 0] - 3.5) + cp.square(X[:, 1]) >= 1.0]

    problem = seqcvx.Problem(lambda x, u: np.stack([np.cos(x[:, 2]), np.sin(x[:, 2]), u[:, 0]], axis=1),
                             np.zeros(3), n_u=1, horizon=12.0, N=10, objective=lambda X, U: cp.sum_squares(U),
                             constraints=constraints)
    with pytest.raises(seqcvx.ConstraintError, match=r"'constraints' item 1 is not convex") as error:
        seqcvx.solve(problem)
    text = str(error.value)
    assert "path_constraints" in text and "X[" in text and "X_scaled" not in text


@pytest.mark.parametrize(("path", "error", "match"), [
    (lambda x, u: x[:, 0] - 1.0, seqcvx.DynamicsError, r"'path_constraints' returned shape \(\d+,\)"),
    (lambda x, u: np.full((len(x), 1), np.nan), seqcvx.DynamicsError, "returned nan for constraint 0"),
    (lambda x, u: np.real(x[:, :1]).astype(float), seqcvx.DynamicsError, "dropped the imaginary part"),
    (lambda x, u: np.abs(x[:, :1]) - 1.0 + 0j * x[:, :1], None, None),  # complex-safe enough to build
])
def test_bad_path_constraints_are_named_before_any_solve(path, error, match):
    def make():
        return seqcvx.Problem(lambda x, u: u.copy(), [0.0], n_u=1, horizon=1.0, N=5,
                              objective=lambda X, U: cp.sum_squares(U), path_constraints=path)

    if error is None:
        assert make().n_g == 1
        return
    with pytest.raises(error, match=match):
        make()


def test_path_jacobians_of_the_wrong_shape_are_named():
    with pytest.raises(seqcvx.DynamicsError, match=r"'path_jacobians' returned G_x of shape"):
        seqcvx.Problem(lambda x, u: u.copy(), [0.0], n_u=1, horizon=1.0, N=5,
                       objective=lambda X, U: cp.sum_squares(U), path_constraints=lambda x, u: x - 1.0,
                       path_jacobians=lambda x, u: (np.zeros((len(x), 2, 1)), np.zeros((len(x), 1, 1))))


@pytest.mark.slow  # two unicycle solves: 3 s
def test_given_path_jacobians_give_the_same_optimum_as_complex_step():
    zones = KEEP_OUT_ZONES

    def jacobians(x, u):
        Gx = np.zeros((len(x), len(zones), 3))
        for j, (cx, cy, _) in enumerate(zones):
            Gx[:, j, 0], Gx[:, j, 1] = -2.0 * (x[:, 0] - cx), -2.0 * (x[:, 1] - cy)
        return Gx, np.zeros((len(x), len(zones), 1))

    stepped = unicycle_keep_out(20)
    given = seqcvx.Problem(stepped.dynamics, stepped.x0, n_u=1, horizon=12.0, N=20, objective=stepped.objective,
                           constraints=stepped.constraints, u_bounds=stepped.u_bounds, x_scale=stepped.x_scale,
                           path_constraints=stepped.path_constraints, path_jacobians=jacobians)
    np.testing.assert_allclose(given.path_scale, stepped.path_scale, rtol=1e-12)
    a, b = seqcvx.solve(stepped), seqcvx.solve(given)
    assert a.success and b.success
    assert a.cost == pytest.approx(b.cost, rel=1e-8)
