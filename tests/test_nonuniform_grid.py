"""Issue 21, item 1: non-uniform grids, ``Problem(grid=...)``.

References are independent of seqcvx: the double integrator's exact zero-order-hold discretisation on each
interval (``x_{k+1} = x_k + h_k v_k + h_k² u_k / 2``, ``v_{k+1} = v_k + h_k u_k``) written directly in cvxpy and
solved by Clarabel, and, for a least time, the smallest horizon for which that linear program is feasible
(bisection).
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest
from scipy.optimize import linprog

import seqcvx
from seqcvx.errors import ProblemDefinitionError
from seqcvx.results.result_json import result_to_dict

#: A fixed random grid of 24 intervals (no node at the middle).
GRID = np.sort(np.r_[0.0, 1.0, np.random.default_rng(21).uniform(0.02, 0.98, 23)])


def _double_integrator(x, u):
    return np.stack([x[:, 1], u[:, 0]], axis=1)


def _zoh_program(fractions, T, *, v_max=np.inf):
    """The exact ZOH transcription of the double integrator to (1, 0): variables, constraints, lengths."""
    h = T * np.diff(fractions)
    X, U = cp.Variable((h.size + 1, 2)), cp.Variable(h.size)
    constraints = [X[0] == 0.0, X[-1] == np.array([1.0, 0.0])]
    constraints += [X[1:, 0] == X[:-1, 0] + cp.multiply(h, X[:-1, 1]) + cp.multiply(0.5 * h**2, U),
                    X[1:, 1] == X[:-1, 1] + cp.multiply(h, U)]
    if np.isfinite(v_max):
        constraints.append(X[:, 1] <= v_max)
    return X, U, constraints, h


def _least_effort(fractions, **bounds):
    X, U, constraints, h = _zoh_program(fractions, 1.0, **bounds)
    program = cp.Problem(cp.Minimize(cp.sum(cp.multiply(h, cp.square(U)))), constraints)
    program.solve(solver=cp.CLARABEL)
    return program.value


def _effort_problem(fractions, **options):
    lengths = np.diff(fractions)
    return seqcvx.Problem(_double_integrator, [0.0, 0.0], n_u=1, horizon=1.0, grid=fractions,
                          objective=lambda X, U: cp.sum(cp.multiply(lengths, cp.square(U[:, 0]))),
                          constraints=lambda X, U: [X[-1] == np.array([1.0, 0.0])], **options)


@pytest.mark.parametrize("derivatives", ["variational", "magnus"])
@pytest.mark.parametrize("engine", ["numpy", "casadi"])
def test_least_effort_on_a_random_grid_is_the_exact_zoh_optimum(derivatives, engine):
    problem = _effort_problem(GRID)
    result = seqcvx.solve(problem, derivatives=derivatives, engine=engine)
    assert result.success and result.status == seqcvx.Status.CONVERGED
    assert result.cost == pytest.approx(_least_effort(GRID), rel=1e-8)
    np.testing.assert_allclose(result.t, GRID, rtol=0, atol=1e-15)
    # the uniform grid's optimum is another number: the grid is used
    assert abs(result.cost - _least_effort(np.linspace(0.0, 1.0, GRID.size))) > 1e-3


def test_a_bound_between_nodes_holds_on_a_random_grid():
    problem = _effort_problem(GRID, x_bounds=([-np.inf, -np.inf], [np.inf, 1.3]), between_nodes=True)
    result = seqcvx.solve(problem)
    assert result.success
    # v is linear inside each interval, so the nodes carry the bound: the same optimum as the program's
    assert result.cost == pytest.approx(_least_effort(GRID, v_max=1.3), rel=1e-7)
    assert np.max(result.x[:, 1]) == pytest.approx(1.3, abs=1e-7)
    simulation = result.simulation
    samples = simulation.samples
    np.testing.assert_allclose(simulation.t_fine[::samples], result.t, rtol=0, atol=1e-14)
    inside = simulation.t_fine[1:samples]
    assert np.all((inside > result.t[0]) & (inside < result.t[1]))


def _least_time_reference(fractions):
    """The smallest T for which the ZOH transcription with |u| <= 1 reaches (1, 0), by bisection on T: the final
    state is linear in the controls, ``v_N = sum h_k u_k`` and ``x_N = sum (h_k (T - t_{k+1}) + h_k² / 2) u_k``, so
    each T is a linear feasibility program (scipy's HiGHS)."""
    def feasible(T):
        t, h = T * fractions, T * np.diff(fractions)
        rows = np.stack([h * (T - t[1:]) + 0.5 * h**2, h])
        found = linprog(np.zeros(h.size), A_eq=rows, b_eq=[1.0, 0.0], bounds=[(-1.0, 1.0)] * h.size,
                        method="highs")
        return found.status == 0

    low, high = 1.9, 2.6
    assert not feasible(low) and feasible(high)
    while high - low > 1e-11:
        middle = 0.5 * (low + high)
        low, high = (low, middle) if feasible(middle) else (middle, high)
    return high


def _least_time_problem(fractions, T_max):
    return seqcvx.Problem(_double_integrator, [0.0, 0.0], n_u=1, horizon=(0.5, T_max), grid=fractions,
                          u_bounds=([-1.0], [1.0]), objective=lambda X, U, T: T,
                          constraints=lambda X, U, T: [X[-1] == np.array([1.0, 0.0])])


def test_least_time_on_a_random_grid_is_the_zoh_programs_least_feasible_horizon():
    result = seqcvx.solve(_least_time_problem(GRID, 3.0))
    assert result.success
    reference = _least_time_reference(GRID)
    assert reference > 2.0 + 1e-4  # without a node at the switch the grid costs time
    assert result.final_time == pytest.approx(reference, rel=1e-7)
    np.testing.assert_allclose(result.t, result.final_time * GRID, rtol=1e-14)


def test_a_node_at_the_switch_gives_the_continuous_least_time():
    fractions = np.sort(np.r_[0.5, GRID])
    result = seqcvx.solve(_least_time_problem(fractions, 3.0))
    assert result.success and result.final_time == pytest.approx(2.0, rel=1e-8)


def test_a_horizon_too_short_for_the_grid_is_infeasible():
    result = seqcvx.solve(_least_time_problem(GRID, 2.0))  # 2 s is the continuous optimum, not this grid's
    assert result.status == seqcvx.Status.INFEASIBLE and not result.success


def test_time_varying_dynamics_see_the_grids_times():
    def drift(t, x, u):
        return (u[:, 0] + np.sin(t))[:, None]

    T, fractions = 3.0, GRID
    lengths = T * np.diff(fractions)
    problem = seqcvx.Problem(drift, [0.0], n_u=1, horizon=T, grid=fractions, time_varying=True,
                             objective=lambda X, U: cp.sum(cp.multiply(lengths, cp.square(U[:, 0]))),
                             constraints=lambda X, U: [X[-1] == 0.0])
    result = seqcvx.solve(problem)
    t = T * fractions
    U = cp.Variable(lengths.size)  # x_N = sum h_k u_k + sum (cos t_k - cos t_{k+1}) = 0
    reference = cp.Problem(cp.Minimize(cp.sum(cp.multiply(lengths, cp.square(U)))),
                           [cp.sum(cp.multiply(lengths, U)) + np.sum(np.cos(t[:-1]) - np.cos(t[1:])) == 0.0])
    reference.solve(solver=cp.CLARABEL)
    assert result.success and result.x.shape == (fractions.size, 1)
    assert result.cost == pytest.approx(reference.value, rel=1e-8)
    assert np.sqrt(np.sum(lengths * (result.u[:, 0] - U.value) ** 2)) < 1e-6  # (a 3 ms interval matters little)


def test_a_uniform_grid_given_is_the_default_grid_iterate_for_iterate():
    N = 20
    fractions = np.linspace(0.0, 1.0, N + 1)
    with_grid = _effort_problem(fractions, x_bounds=([-np.inf, -np.inf], [np.inf, 1.3]))
    lengths = np.diff(fractions)
    without = seqcvx.Problem(_double_integrator, [0.0, 0.0], n_u=1, horizon=1.0, N=N,
                             x_bounds=([-np.inf, -np.inf], [np.inf, 1.3]),
                             objective=lambda X, U: cp.sum(cp.multiply(lengths, cp.square(U[:, 0]))),
                             constraints=lambda X, U: [X[-1] == np.array([1.0, 0.0])])
    assert with_grid.uniform_grid and without.uniform_grid
    a, b = seqcvx.solve(with_grid), seqcvx.solve(without)
    assert [h.merit for h in a.history] == [h.merit for h in b.history]
    np.testing.assert_array_equal(a.x, b.x)


def test_the_grids_times_and_lengths():
    problem = _effort_problem(GRID)
    assert problem.N == GRID.size - 1 and not problem.uniform_grid
    np.testing.assert_array_equal(problem.node_times(), GRID)
    np.testing.assert_allclose(problem.interval_lengths(), np.diff(GRID), rtol=1e-15)
    with pytest.raises(ProblemDefinitionError, match="not uniform.*interval_lengths"):
        _ = problem.dt
    free = _least_time_problem(GRID, 3.0)
    np.testing.assert_allclose(free.node_times(2.5), 2.5 * GRID, rtol=1e-15)
    assert seqcvx.Problem(_double_integrator, [0.0, 0.0], n_u=1, horizon=2.0, N=4,
                          objective=lambda X, U: 0).dt == 0.5


@pytest.mark.parametrize(("grid", "N", "message"), [
    ([0.0, 0.5, 0.9], None, "from 0 to 1"),
    ([0.1, 0.5, 1.0], None, "from 0 to 1"),
    ([0.0, 0.6, 0.5, 1.0], None, r"increase strictly: s\[1\] = 0.6 >= s\[2\] = 0.5"),
    ([0.0, 0.5, 0.5, 1.0], None, "increase strictly"),
    ([0.0, 0.5, 1.0], 3, "so N must be 2, got N = 3"),
    ([[0.0, 1.0]], None, "at least 2 node fractions"),
    ([0.0, np.nan, 1.0], None, "from 0 to 1"),
    ("abc", None, "vector of node fractions"),
    (None, None, "'N'.*or 'grid'"),
])
def test_a_bad_grid_is_named(grid, N, message):
    with pytest.raises(ProblemDefinitionError, match=message):
        seqcvx.Problem(_double_integrator, [0.0, 0.0], n_u=1, horizon=1.0, N=N, grid=grid, objective=lambda X, U: 0)


def test_a_saved_result_keeps_its_grid(tmp_path):
    result = seqcvx.solve(_effort_problem(GRID))
    path = tmp_path / "grid.npz"
    result.save(path)
    loaded = seqcvx.load_result(path)
    np.testing.assert_array_equal(loaded.problem.grid, GRID)
    np.testing.assert_array_equal(loaded.problem.node_times(), result.t)
    np.testing.assert_allclose(loaded.problem.interval_lengths(), np.diff(GRID), rtol=1e-15)
    assert result_to_dict(result)["problem"]["grid"] == GRID.tolist()


def test_phases_on_grids_of_their_own_are_the_single_problem_on_the_joined_grid():
    # Two phases of the double integrator, each 1 s: the first on 6 uniform intervals, the second on the random grid
    # (24 intervals), the states continuous.  The same discrete problem is one phase on the joined grid of 30
    # intervals, whose exact ZOH program (cvxpy, Clarabel) gives the reference.
    first_grid, second_grid = np.linspace(0.0, 1.0, 7), GRID
    first = seqcvx.Problem(_double_integrator, [0.0, 0.0], n_u=1, horizon=1.0, grid=first_grid, name="first",
                           objective=lambda X, U: cp.sum(cp.multiply(np.diff(first_grid), cp.square(U[:, 0]))))
    second = seqcvx.Problem(_double_integrator, [None, None], n_u=1, horizon=1.0, grid=second_grid, name="second",
                            objective=lambda X, U: cp.sum(cp.multiply(np.diff(second_grid), cp.square(U[:, 0]))),
                            constraints=lambda X, U: [X[-1] == np.array([2.0, 0.0])])
    phases = seqcvx.Phases([first, second])
    assert phases.problem.N == 24 and phases.problem.n_u == 4  # two controls, two stretches
    result = seqcvx.solve(phases)
    joined = np.concatenate([0.5 * first_grid, 0.5 + 0.5 * second_grid[1:]])
    h = 2.0 * np.diff(joined)
    X, U = cp.Variable((h.size + 1, 2)), cp.Variable(h.size)
    program = cp.Problem(cp.Minimize(cp.sum(cp.multiply(h, cp.square(U)))), [
        X[0] == 0.0, X[-1] == np.array([2.0, 0.0]),
        X[1:, 0] == X[:-1, 0] + cp.multiply(h, X[:-1, 1]) + cp.multiply(0.5 * h**2, U),
        X[1:, 1] == X[:-1, 1] + cp.multiply(h, U)])
    program.solve(solver=cp.CLARABEL)
    assert result.success and result.cost == pytest.approx(program.value, rel=1e-8)
    views = result.phases
    assert [view.x.shape for view in views] == [(7, 2), (25, 2)] and [view.u.shape for view in views] == [(6, 1),
                                                                                                         (24, 1)]
    np.testing.assert_allclose(views[0].t, first_grid, atol=1e-15)
    np.testing.assert_allclose(views[1].t, 1.0 + second_grid, atol=1e-15)
    u = np.concatenate([views[0].u[:, 0], views[1].u[:, 0]])
    assert np.sqrt(np.sum(h * (u - U.value) ** 2)) < 1e-6  # (weighed by the lengths: one interval is 6 ms)
    assert result.iterations <= 12
    np.testing.assert_allclose(np.vstack([views[0].x, views[1].x[1:]]), X.value, atol=1e-7)
    assert views[0].t_fine[-1] == pytest.approx(1.0, abs=1e-12) and np.all(np.diff(views[1].t_fine) > 0)


@pytest.mark.parametrize("between_nodes", [False, True])
def test_the_iteration_goes_on_second_order_after_the_flow_is_made_finer(between_nodes):
    # Two long intervals in the middle of a fine grid: 2 RK4 substeps, the default for 404 intervals, are too
    # coarse there, so the solve raises them once converged; the step after it keeps the Lagrangian's curvature
    # (without it, 7 and 10 steps in a row were rejected at the trust weight's floor).
    grid = np.unique(np.r_[np.linspace(0.0, 0.4, 201), np.linspace(0.4, 0.6, 5), np.linspace(0.6, 1.0, 201)])
    problem = seqcvx.electric_car(20, between_nodes=between_nodes).with_grid(grid)
    assert problem.N == 404 and problem.substeps == 2
    result = seqcvx.solve(problem)
    assert result.success and "substeps were raised from 2 to 16" in result.message
    assert sum(not record.accepted for record in result.history) == 0
    assert result.iterations <= (13 if between_nodes else 9)


def test_free_durations_on_their_own_numbers_of_intervals_reach_the_least_time():
    # Full push then full braking over 1 m, each phase a free duration on its own N (8 and 20): the least time is 2 s
    # (the switch at the junction, on a node of both grids).
    def double_integrator(N, **options):
        return seqcvx.Problem(_double_integrator, options.pop("x0", [None, None]), n_u=1, horizon=(0.2, 3.0), N=N,
                              u_bounds=([-1.0], [1.0]), objective=lambda X, U, T: T, **options)

    push = double_integrator(8, x0=[0.0, 0.0], name="push")
    brake = double_integrator(20, name="brake", constraints=lambda X, U, T: [X[-1] == np.array([1.0, 0.0])])
    result = seqcvx.solve(seqcvx.Phases([push, brake]))
    assert result.success and result.cost == pytest.approx(2.0, rel=1e-8)
    assert sum(view.duration for view in result.phases) == pytest.approx(2.0, rel=1e-8)
    assert [view.u.shape[0] for view in result.phases] == [8, 20]
    assert result.phases[1].x[-1] == pytest.approx([1.0, 0.0], abs=1e-8)

