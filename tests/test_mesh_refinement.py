"""Issue 21, items 2-4: the error estimate per interval, the costates it is weighed by, and ``seqcvx.refine``.

References are continuous optima from outside seqcvx: the cycloid's descent time, the least time ``2 sqrt(d / a)``
of the double integrator, Bryson and Denham's ``4 / (9 l)``, and the hyper-sensitive problem's optimum from its
Hamiltonian boundary-value problem solved by scipy's ``solve_bvp`` (collocation, tolerance 1e-10) and integrated by
``quad`` (``examples/mesh_refinement.py``, whose problems these tests share).
"""

from __future__ import annotations

import sys
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest

import seqcvx
from seqcvx.errors import ProblemDefinitionError
from seqcvx.models.brachistochrone import brachistochrone_time
from seqcvx.models.double_integrator import min_time_double_integrator

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
import mesh_refinement  # noqa: E402  (the problems, written once for the example and the tests)

HYPER_T = mesh_refinement.HYPER_T
_bryson_denham = mesh_refinement.bryson_denham
_hyper_sensitive = mesh_refinement.hyper_sensitive

@pytest.fixture(scope="module")
def hyper_sensitive_optimum():
    """The continuous optimum from the necessary conditions (the example's ``solve_bvp``)."""
    value = mesh_refinement.hyper_sensitive_optimum()
    # PSOPT publishes 1.330826 from Legendre meshes of 25 and 50 nodes: 1.9e-5 above the BVP value
    assert value == pytest.approx(1.330826, abs=3e-5)
    return value


def test_a_switch_inside_an_interval_is_found_and_put_on_a_node():
    result = seqcvx.solve(min_time_double_integrator(15))  # odd N: the switch at t = T / 2 lies inside interval 7
    errors = result.interval_errors()
    assert int(np.argmax(errors.total)) == 7 and errors.control[7] > 100 * np.delete(errors.control, 7).max()
    refinement = seqcvx.refine(min_time_double_integrator(15), 1e-6)
    assert refinement.converged and [mesh.N for mesh in refinement.meshes][:2] == [15, 24]
    final = refinement.result
    assert final.success and final.final_time == pytest.approx(2.0, rel=1e-9)
    assert np.min(np.abs(final.t - 1.0)) < 1e-9  # a node at the switch
    assert refinement.estimate <= 1e-6
    # then the bang arcs merged away: four intervals, two of them around the switch (a uniform grid needs 16)
    coarsened = [mesh for mesh in refinement.meshes if mesh.coarsened]
    assert [mesh.N for mesh in coarsened] == [12, 6, 4, 2] and final.problem.N == 4
    assert coarsened[-1].estimate > 1e-6 and "a coarser mesh of 2 intervals did not meet it" in refinement.message


def test_the_brachistochrone_reaches_the_cycloid_to_the_tolerance():
    refinement = seqcvx.refine(seqcvx.brachistochrone(10), 1e-5)
    optimum = brachistochrone_time()
    error = (refinement.result.final_time - optimum) / optimum
    assert refinement.converged and refinement.meshes[-1].measure == "cost"
    assert 0.0 < error <= 1e-5  # above the continuous optimum, as a ZOH transcription must be, within the tolerance
    assert refinement.estimate == pytest.approx(error, rel=0.5)  # the estimate tracks the error
    assert [mesh.N for mesh in refinement.meshes][0] == 10 and all(mesh.warm for mesh in refinement.meshes[1:])


def test_bryson_denham_reaches_four_and_thins_the_arc_on_the_bound():
    refinement = seqcvx.refine(_bryson_denham, 1e-5, N=10)
    result = refinement.result
    assert refinement.converged and result.success
    assert 0.0 < result.cost - 4.0 <= 1e-5 * 4.0
    lengths, middle = np.diff(result.t), 0.5 * (result.t[1:] + result.t[:-1])
    on_bound = (middle > 0.4) & (middle < 0.6)
    assert np.median(lengths[on_bound]) > 5 * np.median(lengths[middle < 0.25])  # u = 0 there: few nodes
    assert np.max(result.x[:, 0]) <= 1.0 / 9.0 + 1e-9


def test_the_hyper_sensitive_problem_needs_few_nodes_in_its_boundary_layers(hyper_sensitive_optimum):
    refinement = seqcvx.refine(_hyper_sensitive, 1e-5, N=20)
    result = refinement.result
    error = abs(result.cost - hyper_sensitive_optimum) / hyper_sensitive_optimum
    assert refinement.converged and error <= 1e-5
    # a uniform grid of 3200 intervals is 5.9e-5 off; the refined one has far fewer, crowded in the layers
    assert result.problem.N < 1200
    lengths = np.diff(result.t)
    assert np.max(lengths) > 50 * np.min(lengths)
    shortest = result.t[np.argmin(lengths)]
    assert shortest < 3.0 or shortest > HYPER_T - 3.0  # in a layer
    assert np.max(lengths[(result.t[:-1] > 10.0) & (result.t[1:] < 40.0)]) > 20 * np.min(lengths)


def test_the_cost_estimate_tracks_the_cost_error_on_uniform_grids():
    optimum = brachistochrone_time()
    for N in (20, 80):
        result = seqcvx.solve(seqcvx.brachistochrone(N))
        errors = result.interval_errors()
        actual = result.final_time - optimum
        assert errors.cost is not None and errors.cost.shape == (N,)
        assert 0.7 * actual <= np.sum(errors.cost) <= 2.0 * actual
        assert np.all(errors.flow < 1e-10)  # the default substeps integrate the slide far below that


def test_the_costates_are_the_multipliers_of_the_dynamics():
    N = 50
    problem = seqcvx.double_integrator(N)  # least ∫ a²: H = a² + λ_p v + λ_v a, so a = -λ_v / 2 at the optimum
    result = seqcvx.solve(problem)
    assert result.costates.shape == (N, 2)
    a_next = np.append(result.u[1:, 0], result.u[-1, 0])  # λ_k belongs to node k + 1
    np.testing.assert_allclose(np.abs(result.costates[:, 1]), 2.0 * np.abs(a_next), atol=0.7)
    # λ_p is constant (λ_p' = 0) and λ_v linear
    assert np.ptp(result.costates[:, 0]) < 1e-6 * np.max(np.abs(result.costates[:, 0]))
    assert np.max(np.abs(np.diff(result.costates[:, 1], 2))) < 1e-8


def test_refinement_stops_at_its_limits_and_says_why():
    capped = seqcvx.refine(_bryson_denham, 1e-8, N=10, max_intervals=500)
    assert not capped.converged and "above max_intervals = 500" in capped.message
    assert capped.meshes[-1].N <= 500
    short = seqcvx.refine(_bryson_denham, 1e-8, N=10, max_meshes=2)
    assert not short.converged and "max_meshes = 2 reached" in short.message and len(short.meshes) == 2
    failed = seqcvx.refine(_bryson_denham, 1e-6, N=10, max_iterations=1)
    assert not failed.converged and "did not solve: MAX_ITERATIONS" in failed.message
    assert not failed.result.success


def test_the_state_measure_and_the_plot(tmp_path):
    refinement = seqcvx.refine(seqcvx.brachistochrone(10), 1e-4, measure="state")
    assert refinement.converged and all(mesh.measure == "state" for mesh in refinement.meshes)
    assert refinement.estimate == pytest.approx(float(np.sum(refinement.errors.total)), rel=1e-12)
    path = tmp_path / "mesh.png"
    figure = refinement.plot(path)
    assert path.stat().st_size > 10_000 and len(figure.axes) == 3


def test_with_grid_moves_a_problem_onto_other_node_fractions():
    problem = seqcvx.electric_car(20)
    moved = problem.with_grid(np.array([0.0, 0.1, 0.5, 1.0]))
    assert moved.N == 3 and not moved.uniform_grid and moved.initial_guess is None
    assert moved.substeps == 2 * int(np.ceil(400 / 3))
    np.testing.assert_array_equal(moved.node_times(), [0.0, 1.0, 5.0, 10.0])
    assert problem.N == 20  # the original is unchanged


@pytest.mark.parametrize(("arguments", "message"), [
    (dict(tolerance=0.0), "'tolerance' must be a positive number"),
    (dict(tolerance=float("nan")), "'tolerance' must be a positive number"),
    (dict(tolerance=1e-6, measure="energy"), "'measure' must be one of"),
    (dict(tolerance=1e-6, max_meshes=0), "'max_meshes' must be an integer >= 1"),
    (dict(tolerance=1e-6, N=0), "'N' must be an integer >= 1"),
    (dict(tolerance=1e-6, solver="PIQP", initial_guess=None, extra=True), None),
])
def test_bad_refinement_input_is_named(arguments, message):
    if message is None:  # an unknown solve option reaches solve, which names it
        with pytest.raises(TypeError, match="extra"):
            seqcvx.refine(_bryson_denham, **arguments)
        return
    with pytest.raises(ProblemDefinitionError, match=message):
        seqcvx.refine(_bryson_denham, **arguments)


def test_a_build_function_must_return_a_problem_on_its_grid():
    with pytest.raises(ProblemDefinitionError, match="on the grid it is given"):
        seqcvx.refine(lambda grid: _bryson_denham(np.linspace(0.0, 1.0, 5)), 1e-6, N=10)
    with pytest.raises(ProblemDefinitionError, match="a seqcvx.Problem or a function"):
        seqcvx.refine("car", 1e-6)



def test_euler_elastica_reaches_its_least_extremal_and_its_extrema_are_estimated():
    optimum = mesh_refinement.elastica_optimum()
    assert optimum == pytest.approx(10.0296558782, rel=1e-9)  # every start's extremal of that energy agrees
    coarse = seqcvx.solve(mesh_refinement.elastica(np.linspace(0.0, 1.0, 11)))
    turning = np.flatnonzero(np.diff(np.sign(np.diff(coarse.u[:, 0]))) != 0) + 1  # where the curvature turns
    assert turning.size >= 1
    assert np.all(coarse.interval_errors().cost[turning] > 1e-4)  # not read as 0, as a minmod slope would
    refinement = seqcvx.refine(mesh_refinement.elastica, 1e-5, N=10)
    error = (refinement.result.cost - optimum) / optimum
    assert refinement.converged and 0.0 < error <= 1e-5


def test_a_problem_whose_objective_depends_on_the_grid_is_refused():
    problem = seqcvx.double_integrator(10)  # (T / N) sum a_k²: the N of its own grid
    with pytest.raises(ProblemDefinitionError, match=r"depends on the grid: at the solution on 10 intervals it is "
                                                     r"12\.12\d+, at the same trajectory on the next mesh's"):
        seqcvx.refine(problem, 1e-6)


def test_an_objective_built_for_the_first_grids_shapes_is_refused():
    weights = np.linspace(1.0, 2.0, 11)  # one per node of N = 10

    problem = seqcvx.Problem(lambda x, u: u.copy(), [0.0], n_u=1, horizon=1.0, N=10, u_bounds=([-1.0], [1.0]),
                             objective=lambda X, U: cp.sum(cp.multiply(weights, cp.square(X[:, 0] - 0.5))))
    with pytest.raises(ProblemDefinitionError, match=r"depends on the grid: called on the next mesh's \d+ intervals "
                                                     r"it raised ValueError"):
        seqcvx.refine(problem, 1e-9)


def test_phases_on_one_grid_are_refined_together():
    # Rest to rest over 2 m in two phases of 1 s, the effort a state carried through the junction: the least
    # ∫ u² is 12 d² / T³ = 6, the one-phase double integrator's.
    def f(x, u):
        return np.stack([x[:, 1], u[:, 0], u[:, 0] ** 2], axis=1)

    first = seqcvx.Problem(f, [0.0, 0.0, 0.0], n_u=1, horizon=1.0, N=6, objective=lambda X, U: 0 * X[-1, 2],
                           name="first")
    second = seqcvx.Problem(f, [None, None, None], n_u=1, horizon=1.0, N=6, objective=lambda X, U: X[-1, 2],
                            name="second", constraints=lambda X, U: [X[-1, :2] == np.array([2.0, 0.0])])
    refinement = seqcvx.refine(seqcvx.Phases([first, second]), 1e-5)
    assert refinement.converged and len(refinement.meshes) >= 2
    assert 0.0 < (refinement.result.cost - 6.0) / 6.0 <= 1e-5
    views = refinement.result.phases
    assert views[0].x.shape == views[1].x.shape == (refinement.result.problem.N + 1, 3)
    with pytest.raises(ProblemDefinitionError, match="Phases on one grid for all"):
        seqcvx.refine(seqcvx.Phases([first, second.with_grid(np.linspace(0.0, 1.0, 9))]), 1e-5)
