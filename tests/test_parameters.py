"""Static design parameters (``n_p``, ``p_bounds``, ``p_scale``): the car with a free gear ratio against CasADi +
IPOPT on the same transcription, a user's problem with a parameter against its analytic optimum, and the car's
analytic Jacobian with respect to the parameter against complex step."""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest

import seqcvx
from seqcvx.results.result_json import result_to_dict

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
if str(EXAMPLES) not in sys.path:
    sys.path.insert(0, str(EXAMPLES))
references = importlib.import_module("references")

BOUNDS = (5.0, 20.0)


@pytest.mark.slow  # IPOPT's free gear ratio and three seqcvx solves: 2.3 s
def test_the_free_gear_ratio_is_ipopts_and_saves_a_fifth_of_the_energy():
    N = 100
    problem = seqcvx.electric_car(N, gear_ratio_bounds=BOUNDS)
    assert problem.n_p == 1 and problem.parameter_names == ("K_r",)
    result = seqcvx.solve(problem)
    assert result.success, result.message
    reference = references.casadi_ipopt("car_gear_ratio", N)  # IPOPT, the same NLP (0.25 s here)
    assert reference.success
    # Measured: seqcvx 18.4416232 kJ at K_r = 15.32643, IPOPT 18.4416231 kJ at K_r = 15.3264282.
    assert result.cost == pytest.approx(reference.cost, rel=1e-7)
    assert result.parameters == pytest.approx(reference.parameters, rel=1e-5)
    assert BOUNDS[0] + 1.0 < result.parameters[0] < BOUNDS[1] - 1.0  # an interior optimum, within p_bounds
    # The verification re-simulates at the optimal ratio.
    assert result.simulation.parameters == pytest.approx(result.parameters, rel=0)
    assert result.simulation.max_node_error <= 1e-6
    # Against the seed's ratio K_r = 10 (22.891 kJ, also IPOPT's): about 4.45 kJ, 19 %, less.
    fixed = seqcvx.solve(seqcvx.electric_car(N))
    ipopt_fixed = references.casadi_ipopt("car", N)
    assert fixed.success and fixed.cost == pytest.approx(ipopt_fixed.cost, rel=1e-7)
    saving = fixed.cost - result.cost
    assert saving == pytest.approx(ipopt_fixed.cost - reference.cost, abs=1e-5)
    assert saving == pytest.approx(4.4495, abs=1e-3)
    # The JSON names the parameter.
    data = json.loads(json.dumps(result_to_dict(result), allow_nan=False))
    assert data["parameters"] == {"K_r": result.parameters[0]}
    assert data["problem"]["parameter_bounds"] == [[BOUNDS[0]], [BOUNDS[1]]]


def _gain_problem(upper: float) -> seqcvx.Problem:
    """p'' = g a, |a| <= 1, rest to rest over 1 m, with a gain g in [0.5, upper]: minimise T + 0.1 g^2.

    For a given g the least time is 2 / sqrt(g) (bang-bang, exact on an even grid, and RK4 is exact on this
    flow, so two substeps suffice); the optimum is g* = 5^0.4 = 1.9037 where that is within the bounds.
    """
    return seqcvx.Problem(
        lambda x, u, p: np.stack([x[:, 1], p[:, 0] * u[:, 0]], axis=1), [0.0, 0.0], n_u=1, horizon=(0.5, 10.0),
        N=20, n_p=1, p_bounds=([0.5], [upper]), objective=lambda X, U, T, P: T + 0.1 * cp.square(P[0]),
        constraints=lambda X, U, T, P: [X[-1] == np.array([1.0, 0.0])], u_bounds=([-1.0], [1.0]), substeps=2,
        parameter_names=("gain",))


def _least(gain: float) -> float:
    return 2.0 / np.sqrt(gain) + 0.1 * gain**2


def test_a_users_parameter_reaches_the_analytic_optimum_inside_and_on_its_bounds():
    interior = seqcvx.solve(_gain_problem(4.0))
    assert interior.success, interior.message
    best = 5.0**0.4
    # The cost to 1e-7 (measured 9e-8 above); the gain, on this flat optimum (curvature 0.5), to about its square
    # root (measured 1.90422 against 1.90365); the final time is the least for the gain found, to 1e-7 s.
    assert interior.cost == pytest.approx(_least(best), abs=2e-7)
    assert interior.parameters[0] == pytest.approx(best, rel=1e-3)
    assert interior.final_time == pytest.approx(2.0 / np.sqrt(interior.parameters[0]), abs=1e-7)
    np.testing.assert_allclose(interior.simulation.x[-1], [1.0, 0.0], atol=1e-7)
    # With the bound below g*, the gain sits on it.
    bounded = seqcvx.solve(_gain_problem(1.5))
    assert bounded.success, bounded.message
    assert bounded.parameters[0] == pytest.approx(1.5, abs=1e-8)
    assert bounded.cost == pytest.approx(_least(1.5), abs=1e-7)
    # Started at the optimum, the solve stays there.
    start = {"u": np.repeat([1.0, -1.0], 10)[:, None], "final_time": 2.0 / np.sqrt(best), "parameters": [best]}
    warm = seqcvx.solve(_gain_problem(4.0), initial_guess=start)
    assert warm.success and warm.iterations <= 2 and warm.parameters[0] == pytest.approx(best, rel=1e-9)


def test_p_scale_defaults_from_the_bounds_and_can_be_given():
    assert _gain_problem(4.0).p_scale == pytest.approx([4.0])
    problem = seqcvx.Problem(lambda x, u, p: p * u, [0.0], n_u=1, horizon=1.0, N=4, n_p=1,
                             objective=lambda X, U, P: cp.sum_squares(U), p_scale=[3.0])
    assert problem.p_scale == pytest.approx([3.0]) and problem.p_bounds[0] == [-np.inf]
    assert problem.default_parameters() == pytest.approx([0.0])


def test_the_cars_analytic_jacobians_match_complex_step_with_the_gear_ratio_free():
    problem = seqcvx.electric_car(10, gear_ratio_bounds=BOUNDS)
    rng = np.random.default_rng(9)
    K = 7
    x = rng.uniform([-150.0, 0.0, 0.0, 0.0], [150.0, 400.0, 100.0, 30.0], size=(K, 4))
    u = rng.uniform(-1.0, 1.0, size=(K, 1))
    p = rng.uniform(*BOUNDS, size=(K, 1))
    A, B, C = problem.jac(x, u, p)
    h = 1e-20
    for analytic, argument in ((A, 0), (B, 1), (C, 2)):
        columns = []
        for j in range((x, u, p)[argument].shape[1]):
            z = [x.astype(complex), u.astype(complex), p.astype(complex)]
            z[argument][:, j] += 1j * h
            columns.append(problem.dynamics(*z).imag / h)
        np.testing.assert_allclose(analytic, np.stack(columns, axis=2), rtol=1e-12, atol=1e-12 * np.abs(analytic).max())
    assert np.abs(C).max() > 1.0  # the ratio matters: d(omega')/dK_r and d(x')/dK_r are not zero
