"""Honest outcomes: statuses for failed solves, and clear errors for bad input."""

import cvxpy as cp
import numpy as np
import pytest

import seqcvx
from seqcvx.backends import available_solvers


def _integrator(**overrides):
    """x' = u from 0 to 1 in 1 s: the least-effort control is constant 1."""
    options = dict(n_u=1, horizon=1.0, N=10, objective=lambda X, U: cp.sum_squares(U),
                   constraints=lambda X, U: [X[-1, 0] == 1.0])
    options.update(overrides)
    return seqcvx.Problem(lambda x, u: u.copy(), [0.0], **options)


def test_a_linear_problem_is_solved_exactly():
    result = seqcvx.solve(_integrator())
    assert result.success, result.message
    np.testing.assert_allclose(result.u, 1.0, atol=1e-5)
    assert result.cost == pytest.approx(10.0, rel=1e-8)
    assert result.simulation.x[-1, 0] == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("solver", ["piqp", "clarabel", pytest.param("osqp", marks=pytest.mark.slow)])  # OSQP: 2.5 s
@pytest.mark.parametrize("overrides", [dict(duration=3.0), dict(current_limit=1.0)])
def test_out_of_reach_targets_are_reported_infeasible(overrides, solver):
    # Out of reach on any grid: 100 m in 3 s is 33 m/s on average, nearly twice the top speed (17.8 m/s); at 1 A
    # the motor's force at the wheel, K_m K_r / r = 8.2 N, is a ninth of the rolling friction M g K_f = 74 N.
    # N = 30, not 100: OSQP, an ADMM method, takes 2-4 s on these programs at N = 30 and 5-30 s at N = 100.
    # Issue 18's 40 iterations are for the default options; OSQP's ADMM answers, accurate to its tolerances only,
    # take the iteration another path (the 1 A car: INFEASIBLE after 32 or 47 iterations as the flows' last bits
    # differ between the evaluation engines), so it gets 60.
    result = seqcvx.solve(seqcvx.electric_car(30, **overrides), solver=solver,
                          max_iterations=60 if solver == "osqp" else 40)
    assert not result.success
    assert result.status is seqcvx.Status.INFEASIBLE
    # The residual virtual control is large (the restoration's stationary point spreads it over the intervals: a
    # scaled defect of order 1e-2 on every one; a solution's is 1e-8) and the message says how large and where it
    # sits in time, matching the result's own defect array.
    scaled = np.abs(result.defect / result.problem.x_scale)
    k, j = np.unravel_index(np.argmax(scaled), scaled.shape)
    assert scaled[k, j] > 1e-3 and scaled.sum() > 0.1
    assert f"largest {scaled[k, j]:.3g} (scaled) in state {result.problem.state_names[j]!r} on interval {k} " \
        in result.message
    assert "appears infeasible" in result.message and "between t = " in result.message
    solved = [record for record in result.history if np.isfinite(record.virtual_control)]
    assert solved[-1].virtual_control > 1e-3  # (the last subproblem solved: OSQP's last ones hit its limit)
    # Its diagnosis: a feasibility restoration stationary at a positive infeasibility, or (OSQP at 1 A, whose
    # subproblems hit its iteration limit before any restoration) the penalty weights at their ceiling in vain.
    assert "stopped where it is stationary" in result.message or "penalty weights had reached" in result.message


def test_the_iteration_limit_is_not_a_success():
    result = seqcvx.solve(seqcvx.electric_car(100), max_iterations=3)
    assert result.status is seqcvx.Status.MAX_ITERATIONS
    assert not result.success
    assert result.iterations == 3
    assert "residual virtual control" in result.message
    # The returned iterate is the last accepted one, re-simulated.
    last_accepted = max(h.iteration for h in result.history if h.accepted)
    assert result.cost == pytest.approx(result.history[last_accepted - 1].model_cost, rel=1e-12)
    assert result.simulation.node_error.shape == result.x.shape


def test_the_time_limit_ends_the_solve_and_is_reported():
    result = seqcvx.solve(seqcvx.electric_car(100), time_limit=0.02)
    assert result.status is seqcvx.Status.TIME_LIMIT
    assert not result.success
    assert 0 <= result.iterations < 20  # the full solve takes 20 iterations
    assert result.message.startswith("wall-clock time limit reached")


@pytest.mark.parametrize("solver", ["piqp", "clarabel", "osqp"])
def test_a_back_end_stops_at_its_time_limit(solver):
    from seqcvx.backends import make_backend
    from seqcvx.iteration.subproblem import Subproblem
    from seqcvx.transcription.discretize import discretize
    from seqcvx.transcription.flow_model import FlowModel
    from seqcvx.transcription.shooting import node_states

    problem = seqcvx.electric_car(1000)
    u = problem.default_controls()
    model = FlowModel(problem)
    x, _ = node_states(model, u)
    program = Subproblem(problem, model, solver=solver, virtual_weight=300.0).program(
        x, u, discretize(model, x, u), None, 10.0, virtual=False)
    outcome = make_backend(solver).solve(program, accuracy=1e-8, time_limit=1e-7)
    assert outcome.status == "time_limit" and outcome.z is None


def test_the_convex_solver_is_given_the_time_left(monkeypatch):
    limits = []

    class Spy(_Crashing):
        def solve(self, program, **options):
            limits.append(options["time_limit"])
            return self.inner.solve(program, **options)

    from seqcvx.backends import make_backend
    from seqcvx.iteration import subproblem

    monkeypatch.setattr(subproblem, "make_backend", lambda name: Spy(make_backend(name), set()))
    result = seqcvx.solve(seqcvx.electric_car(50), time_limit=100.0)
    assert result.success
    assert len(limits) >= result.iterations >= 5 and all(0.0 < t <= 100.0 for t in limits)
    assert limits == sorted(limits, reverse=True)  # the time left only shrinks
    limits.clear()
    assert seqcvx.solve(seqcvx.electric_car(50)).success
    assert limits and all(t == float("inf") for t in limits)


def test_the_callback_sees_every_iterate_and_can_stop_the_solve():
    seen = []

    def callback(iterate, x, u):
        seen.append((iterate.iteration, x.shape, u.shape, iterate.accepted))
        if iterate.iteration == 4:
            raise StopIteration

    result = seqcvx.solve(seqcvx.electric_car(50), callback=callback)
    assert result.status is seqcvx.Status.STOPPED_BY_CALLBACK
    assert not result.success
    assert [s[0] for s in seen] == [1, 2, 3, 4] and result.iterations == 4
    assert all(s[1] == (51, 4) and s[2] == (50, 1) for s in seen)
    assert [s[3] for s in seen] == [h.accepted for h in result.history]


def test_the_callback_is_called_on_every_iteration_of_a_full_solve():
    records = []
    result = seqcvx.solve(seqcvx.electric_car(50), callback=lambda it, x, u: records.append(it))
    assert result.success
    assert records == result.history


def test_an_exception_in_the_users_dynamics_names_iteration_and_interval():
    car = seqcvx.electric_car(40)

    def dynamics(x, u):
        if np.any(x[:, 2] > 60.0):  # the car passes 60 m only once the iteration is under way
            raise ZeroDivisionError("a bug in the user's model")
        return car.dynamics(x, u)

    problem = seqcvx.Problem(dynamics, car.x0, n_u=1, horizon=10.0, N=40, objective=car.objective,
                             constraints=car.constraints, jacobians=car.jacobians,
                             x_bounds=car.x_bounds, u_bounds=car.u_bounds)
    with pytest.raises(ZeroDivisionError, match="a bug in the user's model") as info:
        seqcvx.solve(problem)
    notes = "\n".join(info.value.__notes__)
    assert "raised on interval" in notes and "(node " in notes and "t = " in notes
    assert "iteration" in notes
    # The user's own frame is in the traceback.
    assert any(entry.name == "dynamics" for entry in info.traceback)


def test_an_exception_in_the_users_constraints_surfaces_unchanged():
    def constraints(X, U):
        raise KeyError("missing table entry")

    problem = seqcvx.Problem(lambda x, u: u.copy(), [0.0], n_u=1, horizon=1.0, N=5,
                             objective=lambda X, U: cp.sum_squares(U), constraints=constraints)
    with pytest.raises(KeyError, match="missing table entry") as info:
        seqcvx.solve(problem)
    assert "raised by 'constraints' while building the convex subproblem" in "\n".join(info.value.__notes__)


class _Crashing:
    """A back-end that raises on chosen calls (counted over every back-end created) and
    otherwise delegates to the real one."""

    calls = 0

    def __init__(self, inner, crash_on):
        self.inner, self.crash_on, self.name = inner, crash_on, inner.name

    def solve(self, program, **options):
        _Crashing.calls += 1
        if _Crashing.calls in self.crash_on:
            raise RuntimeError("solver crashed")
        return self.inner.solve(program, **options)


def _crash_on(monkeypatch, calls):
    from seqcvx.backends import make_backend
    from seqcvx.iteration import subproblem

    monkeypatch.setattr(_Crashing, "calls", 0)
    monkeypatch.setattr(subproblem, "make_backend", lambda name: _Crashing(make_backend(name), calls))


def test_a_solver_exception_is_a_failed_subproblem_and_the_loop_recovers(monkeypatch):
    # Call 1 is iteration 1's program; calls 2 (iteration 2's exact-dynamics program) and 3 (its virtual-control
    # fallback) crash, then call 6 (a later exact-dynamics program: its fallback to the virtual control absorbs it).
    _crash_on(monkeypatch, {2, 3, 6})
    result = seqcvx.solve(seqcvx.electric_car(50))
    assert result.success, result.message
    assert result.cost == pytest.approx(23.1171166, rel=1e-6)  # the optimum, as without the crashes
    failed = [h for h in result.history if h.subproblem_status.startswith("error: RuntimeError")]
    assert [h.iteration for h in failed] == [2] and not failed[0].accepted


def test_a_solver_that_always_crashes_ends_in_subproblem_failed(monkeypatch):
    _crash_on(monkeypatch, set(range(1, 1000)))
    result = seqcvx.solve(seqcvx.electric_car(20), max_iterations=20)
    assert result.status is seqcvx.Status.SUBPROBLEM_FAILED
    assert not result.success
    assert "RuntimeError: solver crashed" in result.message


def test_a_too_coarse_flow_is_caught_by_the_resimulation():
    problem = seqcvx.electric_car(10, substeps=2)
    result = seqcvx.solve(problem)
    assert result.status is seqcvx.Status.SIMULATION_MISMATCH
    assert not result.success
    assert result.simulation.max_node_error > 1e-6


def test_every_status_carries_a_message():
    for status in seqcvx.Status:
        assert status.message == status.value and len(status.message) > 20
    assert [s for s in seqcvx.Status if s is seqcvx.Status.CONVERGED] == [seqcvx.Status.CONVERGED]


def test_both_back_ends_are_installed():
    assert {"clarabel", "osqp"} <= set(available_solvers())


def test_contradictory_constraints_end_at_once_naming_the_contradiction():
    # x(T) = 5 with |x| <= 1 at the nodes: every subproblem is infeasible whatever the dynamics, and the
    # convex constraints alone say why (see tests/test_honest_failures.py for more).
    problem = _integrator(constraints=lambda X, U: [X[-1, 0] == 5.0], x_bounds=([-1.0], [1.0]))
    result = seqcvx.solve(problem)
    assert result.status is seqcvx.Status.INFEASIBLE_CONSTRAINTS
    assert not result.success and result.iterations == 1
    assert "'constraints' item 0 (X[10, 0] == 5.0) and the upper bound x_bounds[1][0] = 1 of 'x[0]' at node 10" \
        in result.message


class _Refusing(_Crashing):
    """A back-end that reports a chosen solver status on chosen calls."""

    def __init__(self, inner, refuse_on, status):
        super().__init__(inner, refuse_on)
        self.status = status

    def solve(self, program, **options):
        from seqcvx.backends import BackendSolution

        _Crashing.calls += 1
        if _Crashing.calls in self.crash_on:
            return BackendSolution(self.status, None, 0.0)
        return self.inner.solve(program, **options)


@pytest.mark.parametrize("status", ["unbounded", "max_iterations", "numerical_error"])
def test_a_subproblem_the_solver_cannot_solve_is_retried_with_a_tighter_trust_region(monkeypatch, status):
    from seqcvx.backends import BackendSolution, make_backend
    from seqcvx.iteration import subproblem

    iteration = [1]

    class Refusing(_Crashing):
        """Reports ``status`` for every subproblem of iteration 2 (its exact program and its fallback)."""

        def solve(self, program, **options):
            if iteration[0] == 2:
                return BackendSolution(status, None, 0.0)
            return self.inner.solve(program, **options)

    def callback(record, x, u):
        iteration[0] = record.iteration + 1

    monkeypatch.setattr(subproblem, "make_backend", lambda name: Refusing(make_backend(name), set()))
    result = seqcvx.solve(seqcvx.electric_car(50), callback=callback)
    assert result.success, result.message
    assert result.cost == pytest.approx(23.1171166, rel=1e-6)
    refused = [h for h in result.history if h.subproblem_status == status]
    assert [h.iteration for h in refused] == [2] and not refused[0].accepted
    following = result.history[refused[0].iteration]  # the next iteration
    assert following.trust_weight == pytest.approx(10.0 * refused[0].trust_weight)


def _pendulum():
    """A damped-free pendulum pulled to rest with a small quadratic cost: its dynamics'
    multipliers (about 3.7) are two orders below a virtual_weight of 300."""
    def dynamics(x, u):
        return np.stack([x[:, 1], -np.sin(x[:, 0]) + u[:, 0]], axis=1)

    return seqcvx.Problem(dynamics, [1.0, 0.0], n_u=1, horizon=5.0, N=50,
                          objective=lambda X, U: 0.1 * cp.sum_squares(X) + 0.1 * cp.sum_squares(U))


def test_an_oversized_fixed_penalty_weight_is_named_in_the_message_with_a_weight_that_works():
    import re

    # The first-order iteration with a fixed weight 80 times the multipliers creeps to the limit ...
    result = seqcvx.solve(_pendulum(), max_iterations=40, second_order=False, virtual_weight=300.0)
    assert result.status is seqcvx.Status.MAX_ITERATIONS
    multiplier = result.history[-1].multiplier
    assert 3.0 < multiplier < 4.5
    match = re.search(r"virtual_weight = 300 is (\d+) times the largest multiplier .* virtual_weight=([0-9.]+)\)",
                      result.message)
    assert match, result.message
    assert int(match.group(1)) == round(300 / multiplier)
    # ... and converges with the weight the message advises.
    advised = seqcvx.solve(_pendulum(), second_order=False, virtual_weight=float(match.group(2)))
    assert advised.success and advised.iterations <= 15
    # The default (second-order steps, weights from the multipliers) needs no advice: the same optimum.
    default = seqcvx.solve(_pendulum())
    assert default.success and default.iterations <= 10
    assert advised.cost == pytest.approx(default.cost, rel=1e-9)


def test_no_hint_with_adaptive_weights_or_a_weight_that_suits_the_multipliers():
    result = seqcvx.solve(seqcvx.electric_car(100), max_iterations=3)
    assert result.status is seqcvx.Status.MAX_ITERATIONS
    assert "times the largest multiplier" not in result.message
    fixed = seqcvx.solve(seqcvx.electric_car(100), max_iterations=3, virtual_weight=300.0)
    assert fixed.status is seqcvx.Status.MAX_ITERATIONS
    assert 300.0 / 20 < fixed.history[-1].multiplier < 300.0
    assert "times the largest multiplier" not in fixed.message


@pytest.mark.parametrize("solver", ["piqp", "clarabel", "osqp"])
def test_both_native_back_ends_report_the_same_multipliers(solver):
    result = seqcvx.solve(seqcvx.electric_car(60), solver=solver)
    assert result.success
    # At the optimum the largest multiplier is the speed equation's, about 71.7 in scaled units.
    assert result.history[-1].multiplier == pytest.approx(71.7, rel=0.02)
