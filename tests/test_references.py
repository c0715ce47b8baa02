"""The CasADi + IPOPT references of ``examples/references.py``, checked against answers from elsewhere.

Analytic optima (minimum-time double integrator, the cycloid), design.md's published values
(the car, the car with its current bounded between nodes), a different NLP that must agree
(the car with its gear ratio fixed at the optimum of the free-ratio problem), and an
independent DOP853 re-integration of every answer's controls.  Small N throughout.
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
from seqcvx.models import brachistochrone_time

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _load(name: str):
    """Import ``examples/<name>.py`` with ``examples/`` on ``sys.path``, as a user would."""
    if str(EXAMPLES) not in sys.path:
        sys.path.insert(0, str(EXAMPLES))
    return importlib.import_module(name)


references = _load("references")
shooting_nlp = _load("shooting_nlp")


@functools.cache
def solved(kind: str, N: int, **kw):
    """One IPOPT solve per kind, N and options for the whole module."""
    return references.casadi_ipopt(kind, N, **kw)


def dense(kind: str, result, points: int = 64, **kw):
    spec = references.reference_problem(kind, result.N, **kw)
    return shooting_nlp.dense_resimulation(spec, result.u, result.final_time, result.parameters,
                                           points_per_interval=points)


def test_car_is_design_value_and_breaks_the_limit_between_nodes():
    """Car, N = 100: 22.8911 kJ and 151.08 A between the nodes (design.md, issue 9); |i| <= 150 A at the nodes."""
    result = solved("car", 100)
    assert result.success and result.iterations > 0
    assert result.cost == pytest.approx(22.8911, abs=5e-5)
    assert result.violations["state_bounds"] < 2e-6          # IPOPT relaxes bounds by 1e-8 relative
    assert result.violations["state_bounds_substeps"] > 1.0   # not imposed inside the intervals
    assert np.abs(dense("car", result).x[..., 0]).max() == pytest.approx(151.08, abs=5e-3)
    assert result.simulation is not None and result.simulation.max_node_error < 1e-6


def test_car_between_nodes_is_design_value():
    """Car with |i| <= 150 A at every RK4 substep, N = 100: 22.904635 kJ and 150.0165 A on 50 points per interval."""
    result = solved("car_between_nodes", 100)
    assert result.success
    assert result.cost == pytest.approx(22.904635, abs=5e-7)
    assert result.violations["state_bounds_substeps"] < 2e-6
    assert np.abs(dense("car_between_nodes", result, points=50).x[..., 0]).max() == pytest.approx(150.0165, abs=5e-5)


def test_min_time_double_integrator_is_analytic():
    """|a| <= 1 over 1 m rest to rest: T = 2 s, bang-bang switching at the middle node (even N); odd N is slower."""
    result = solved("min_time_double_integrator", 20)
    assert result.success
    assert result.final_time == pytest.approx(2.0, abs=3e-8)
    assert result.cost == pytest.approx(result.final_time)
    np.testing.assert_allclose(result.u[:, 0], np.repeat([1.0, -1.0], 10), atol=1e-6)
    np.testing.assert_allclose(result.x[-1], [1.0, 0.0], atol=1e-12)
    odd = solved("min_time_double_integrator", 21)
    assert odd.success and 2.0 + 1e-4 < odd.final_time < 2.01


def test_brachistochrone_approaches_the_cycloid_from_above():
    """Free final time: above the cycloid time, the gap shrinking as 1 / N^2 (ratio 4 from N = 20 to 40)."""
    cycloid = brachistochrone_time(2.0, 1.0, 9.81)
    coarse, fine = solved("brachistochrone", 20), solved("brachistochrone", 40)
    assert coarse.success and fine.success
    assert 0 < fine.final_time - cycloid < 1e-4
    assert (coarse.final_time - cycloid) / (fine.final_time - cycloid) == pytest.approx(4.0, rel=0.02)


@pytest.mark.slow  # four IPOPT solves: 4 s
def test_gear_ratio_optimum_is_the_best_fixed_ratio():
    """The free-K_r optimum equals the car solved with K_r fixed there, beats K_r +- 0.5 and K_r = 10."""
    N = 50
    result = solved("car_gear_ratio", N)
    assert result.success and result.parameters.shape == (1,)
    ratio = float(result.parameters[0])
    assert 5.0 + 1e-3 < ratio < 20.0 - 1e-3  # interior optimum
    fixed = references.casadi_ipopt("car", N, K_r=ratio)
    assert fixed.success and fixed.cost == pytest.approx(result.cost, abs=1e-7)
    for step in (-0.5, 0.5):
        assert references.casadi_ipopt("car", N, K_r=ratio + step).cost > result.cost + 1e-3
    assert solved("car", N).cost > result.cost + 1.0  # several kJ saved against K_r = 10
    # seqcvx's model of the kind re-simulates the answer at its gear ratio, to the nodes.
    assert result.simulation.parameters == pytest.approx([ratio]) and result.simulation.max_node_error < 1e-6


def test_unicycle_goes_around_the_zones():
    """P1 as specified (x(T) = 10): below zone 1 touching it, above zone 2; and with x(T) free: touching both."""
    result = solved("unicycle", 50)
    assert result.success
    assert result.violations["path"] < 1e-7 and result.violations["max zone 1"] > -1e-6
    y_at = [np.interp(cx, result.x[:, 0], result.x[:, 1]) for cx, _, _ in references.UNICYCLE_ZONES]
    assert y_at[0] < 0.4 - 1.0 and y_at[1] > -0.4 + 1.0
    assert result.cost == pytest.approx(12.0 / 50 * np.sum(result.u**2))
    np.testing.assert_allclose(dense("unicycle", result).x_nodes[-1], [10.0, 0.0, 0.0], atol=1e-6)
    free = solved("unicycle", 50, final_x=None)
    assert free.success and free.violations["path"] < 1e-7
    assert free.violations["max zone 1"] > -1e-6 and free.violations["max zone 2"] > -1e-6


@pytest.mark.slow  # IPOPT on the rocket (shared with its dense re-simulation below): 3 s
def test_rocket_landing_uses_both_thrust_bounds():
    """P2: lands, the nonconvex lower thrust bound and the upper bound both active, glide slope and dry mass kept."""
    result = solved("rocket_landing", 20)
    assert result.success and 10.0 < result.final_time < 100.0
    c = references.ROCKET
    thrust = np.linalg.norm(result.u, axis=1)
    assert np.all(thrust >= c["rho_1"] - 1e-4) and np.all(thrust <= c["rho_2"] + 1e-4)
    assert np.sum(thrust < c["rho_1"] + 1e-3) >= 5 and np.sum(thrust > c["rho_2"] - 1e-3) >= 5
    r = result.x[:, :3]
    assert np.all(math.tan(c["glide_slope"]) * np.hypot(r[:, 0], r[:, 1]) <= r[:, 2] + 1e-6)
    assert result.x[-1, 6] >= c["dry_mass"] and result.cost == pytest.approx(c["wet_mass"] - result.x[-1, 6])
    np.testing.assert_allclose(dense("rocket_landing", result).x_nodes[-1, :6], 0.0, atol=1e-3)


@pytest.mark.parametrize("kind, N", [("car", 20), ("van_der_pol", 20), ("unicycle", 50),
                                     pytest.param("rocket_landing", 20, marks=pytest.mark.slow),  # 3 s, as above
                                     ("min_time_double_integrator", 20), ("car_gear_ratio", 50),
                                     ("car_between_nodes", 100), ("brachistochrone", 40)])
def test_dense_resimulation_meets_the_nodes(kind, N):
    """DOP853 from x0 under each answer's controls (not the RK4 flow) passes through its nodes."""
    result = solved(kind, N)
    scale = np.maximum(np.abs(result.x).max(axis=0), 1.0)
    error = np.abs(dense(kind, result).x_nodes - result.x) / scale
    assert error.max() < 1e-6, error.max()
    assert result.violations["defect"] < 1e-8 * scale.max()


def test_path_constraint_points():
    """A control-only constraint holds on every interval (the last once); a state-only one violated at x0 is refused."""
    ca = references.ca
    common = dict(x0=[0.0], n_u=1, N=4, horizon=1.0, dynamics=lambda x, u, p: u[0],
                  objective=lambda X, U, T, P: ca.sumsqr(U))
    spec = shooting_nlp.ShootingProblem(name="control only", path=lambda x, u, p: 0.5 - u[0], **common)
    solution = shooting_nlp.solve_shooting(spec)
    assert solution.success
    np.testing.assert_allclose(solution.u[:, 0], 0.5, atol=1e-7)  # active on every interval
    bad = shooting_nlp.ShootingProblem(name="state only", path=lambda x, u, p: 0.5 - x[0], **common)
    with pytest.raises(ValueError, match="'path' is violated at the fixed initial state"):
        shooting_nlp.solve_shooting(bad)


@pytest.mark.parametrize("change, message", [
    ({"horizon": (0.0, 1.0)}, "'horizon'"),
    ({"horizon": (2.0, 1.0)}, "'horizon'"),
    ({"horizon": (1.0, 2.0), "T_guess": 3.0}, "'T_guess'"),
    ({"u_guess": np.zeros((3, 1))}, "'u_guess'"),
    ({"n_p": 1, "p_bounds": ([0.0], [1.0]), "p_guess": [2.0]}, "'p_guess'"),
    ({"substeps": 3}, "'substeps'"),
    ({"x_bounds": ([1.0], [0.0])}, "'x_bounds'"),
])
def test_bad_problem_description(change, message):
    common = dict(name="bad", x0=[0.0], n_u=1, N=4, horizon=1.0, dynamics=lambda x, u, p: u[0],
                  objective=lambda X, U, T, P: 0)
    with pytest.raises(ValueError, match=message):
        shooting_nlp.ShootingProblem(**{**common, **change})


def test_kinds_and_models():
    """Every kind has a reference; only those with a seqcvx model are compare_solvers.py's problems."""
    assert set(references.PROBLEMS) == {"car", "van_der_pol"} <= set(references.KINDS)
    assert all(isinstance(references.make_problem(kind, 10), seqcvx.Problem) for kind in references.KINDS)
    assert references.make_problem("unicycle", 10, final_x=None) is None  # a variant the model does not have
    with pytest.raises(ValueError, match="'problem_kind'"):
        references.casadi_ipopt("bicycle", 10)
    with pytest.raises(ValueError, match="'K_r'"):
        references.reference_problem("car_gear_ratio", 10, K_r=12.0)


def test_reference_solutions_script(capsys):
    """The report script on a small scale: its checks pass and it exits 0."""
    script = _load("reference_solutions")
    assert script.main(["--kinds", "min_time_double_integrator", "brachistochrone", "--nodes", "20"]) == 0
    out = capsys.readouterr().out
    assert out.count("[ok]") == 4 and "FAILED" not in out
    assert "T = 2.0000000" in out or "T = 1.9999999" in out
