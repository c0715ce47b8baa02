"""Issue 20, item 3: several phases stacked into one problem (:class:`seqcvx.Phases`).

References, independent of seqcvx: the KKT system of the discrete linear-quadratic problem (numpy), SciPy's Brent
search over a free duration around it, the analytic least time of a rest-to-rest transfer, and for Dymos's two-burn
orbit raise IPOPT on the same stacked transcription and Dymos's published Δv.
"""

from __future__ import annotations

import sys
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

import seqcvx

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples"))
from published import two_burn_orbit_raise  # noqa: E402

N = 20


def _cart(x, u):
    """A cart pushed by u: position, speed and its mass (a state that only a link changes)."""
    return np.stack([x[:, 1], u[:, 0] / x[:, 2], 0.0 * x[:, 2]], axis=1)


def _drop(end, start):
    """Position and speed continuous, one kilogram left behind."""
    return [start[:2] == end[:2], start[2] == end[2] - 1.0]


def _phases(second_horizon=1.0, second_objective=None) -> seqcvx.Phases:
    heavy = seqcvx.Problem(_cart, [0.0, 0.0, 2.0], n_u=1, horizon=1.0, N=N, name="heavy",
                           objective=lambda X, U: cp.sum_squares(U) / N)
    light = seqcvx.Problem(_cart, [None, None, None], n_u=1, horizon=second_horizon, N=N, name="light",
                           objective=second_objective or (lambda X, U: cp.sum_squares(U) / N),
                           x_bounds=([-np.inf, -np.inf, 0.5], [np.inf, np.inf, 3.0]),
                           constraints=(lambda X, U, *T: [X[-1, :2] == np.array([1.0, 0.0])]))
    return seqcvx.Phases([heavy, light], [_drop], name="drop")


def _least_effort(second_duration: float) -> float:
    """Σ F² / N over both phases, the cart from rest at 0 to rest at 1, masses 2 then 1 (exact ZOH, KKT)."""
    dt = np.r_[np.full(N, 1.0 / N), np.full(N, second_duration / N)]
    mass = np.r_[np.full(N, 2.0), np.full(N, 1.0)]
    remaining = np.cumsum(dt[::-1])[::-1] - dt  # time after each interval
    gain_x = (dt * remaining + 0.5 * dt**2) / mass
    gain_v = dt / mass
    A = np.vstack([gain_x, gain_v])
    H = 2.0 * np.eye(2 * N) / N
    K = np.block([[H, A.T], [A, np.zeros((2, 2))]])
    F = np.linalg.solve(K, np.r_[np.zeros(2 * N), 1.0, 0.0])[: 2 * N]
    return float(np.sum(F**2) / N)


def test_a_mass_dropped_between_two_phases_at_the_least_effort():
    result = seqcvx.solve(_phases())
    assert result.success, result.message
    assert result.cost == pytest.approx(_least_effort(1.0), rel=1e-9)
    heavy, light = result.phases
    assert (heavy.start, heavy.duration, light.start, light.duration) == (0.0, 1.0, 1.0, 1.0)
    np.testing.assert_allclose(light.x[0, :2], heavy.x[-1, :2], atol=1e-10)  # continuous position and speed
    assert heavy.x[-1, 2] == pytest.approx(2.0) and light.x[0, 2] == pytest.approx(1.0)  # the jump
    assert light.t[0] == heavy.t[-1] and light.t_fine[-1] == pytest.approx(2.0)
    assert heavy.state_names == ("x[0]", "x[1]", "x[2]") and light.control_names == ("u[0]",)


def test_a_free_phase_duration_is_chosen_with_the_controls():
    # The second phase's duration free in [0.2, 3], its price 0.5 per second: effort against time.
    phases = _phases((0.2, 3.0), lambda X, U, T: cp.sum_squares(U) / N + 0.5 * T)
    result = seqcvx.solve(phases)
    assert result.success, result.message
    best = minimize_scalar(lambda T: _least_effort(T) + 0.5 * T, bounds=(0.2, 3.0), method="bounded",
                           options=dict(xatol=1e-10))
    assert result.cost == pytest.approx(best.fun, rel=1e-8)
    assert result.phases[1].duration == pytest.approx(best.x, rel=1e-4)  # (the cost is flat to second order)


def test_two_bang_bang_phases_in_the_least_time_with_the_first_order_iteration():
    # Accelerate with u in [0, 1], then brake with u in [-1, 0], rest to rest over 1: 1 s each (2 sqrt(d / a)).
    # With the second-order model (the default) the tail creeps at the trust weight's floor and stops 3.3e-4
    # above the optimum (README, the phases): the first-order iteration reaches it.
    def rates(x, u):
        return np.stack([x[:, 1], u[:, 0]], axis=1)

    accelerate = seqcvx.Problem(rates, [0.0, 0.0], n_u=1, horizon=(0.2, 3.0), N=N, objective=lambda X, U, T: T,
                                u_bounds=([0.0], [1.0]), name="accelerate")
    brake = seqcvx.Problem(rates, [None, None], n_u=1, horizon=(0.2, 3.0), N=N, objective=lambda X, U, T: T,
                           u_bounds=([-1.0], [0.0]), constraints=lambda X, U, T: [X[-1] == np.array([1.0, 0.0])],
                           name="brake")
    result = seqcvx.solve(seqcvx.Phases([accelerate, brake]), second_order=False)
    assert result.success, result.message
    assert result.cost == pytest.approx(2.0, rel=1e-8)
    assert [view.duration for view in result.phases] == pytest.approx([1.0, 1.0], rel=1e-7)


@pytest.mark.slow  # 22 iterations (4 s), IPOPT 10 (3 s)
def test_dymos_two_burn_orbit_raise_at_ipopts_and_the_published_delta_v():
    import shooting_nlp

    result = seqcvx.solve(two_burn_orbit_raise.phases())
    assert result.success, result.message
    reference = shooting_nlp.solve_shooting(two_burn_orbit_raise.reference())
    assert reference.success
    assert result.cost == pytest.approx(reference.cost, rel=1e-6)
    assert result.cost == pytest.approx(two_burn_orbit_raise.PUBLISHED, abs=2e-3)  # Dymos's own tolerance
    burn1, coast, burn2 = result.phases
    for before, after in ((burn1, coast), (coast, burn2)):
        np.testing.assert_allclose(after.x[0], before.x[-1], atol=1e-9)
        assert after.start == pytest.approx(before.start + before.duration)
    assert burn2.x[-1, 0] == pytest.approx(3.0, abs=1e-9)


def test_a_saved_multi_phase_result_keeps_its_phases(tmp_path):
    result = seqcvx.solve(_phases())
    loaded = seqcvx.load_result(result.save(tmp_path / "drop.npz"))
    assert [view.name for view in loaded.phases] == ["heavy", "light"]
    np.testing.assert_array_equal(loaded.phases[1].x, result.phases[1].x)
    figure = result.plot()
    assert len(figure.axes) == 4  # one panel per control and state name, the phases on one time axis
    lines = figure.axes[1].get_lines()
    assert min(np.min(line.get_xdata()) for line in lines) == 0.0
    assert max(np.max(line.get_xdata()) for line in lines) == pytest.approx(2.0)


def test_bad_phases_are_named():
    def phase(**options):
        settings = dict(n_u=1, horizon=1.0, N=N, objective=lambda X, U: cp.sum_squares(U))
        settings.update(options)
        x0 = settings.pop("x0", [0.0])
        return seqcvx.Problem(lambda x, u: u.copy(), x0, **settings)

    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"phase 1 \('problem'\) is time_varying: phases whose "
                                                         r"dynamics take the time need one grid"):
        seqcvx.Phases([phase(), seqcvx.Problem(lambda t, x, u: u.copy(), [None], n_u=1, horizon=1.0, N=10,
                                               time_varying=True, objective=lambda X, U: cp.sum_squares(U))])
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"'links' must give one link per junction, 1, got 2"):
        seqcvx.Phases([phase(), phase()], [None, None])
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"phase 0 has 1 states and phase 1 2"):
        seqcvx.Phases([phase(), seqcvx.Problem(lambda x, u: np.concatenate([u, u], axis=1), [None, 0.0], n_u=1,
                                               horizon=1.0, N=N, objective=lambda X, U: cp.sum_squares(U))])
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"has design parameters \(n_p\): not supported"):
        seqcvx.Phases([seqcvx.Problem(lambda x, u, p: u * p, [0.0], n_u=1, horizon=1.0, N=N, n_p=1,
                                      p_bounds=([0.0], [1.0]), objective=lambda X, U, P: cp.sum_squares(U))])
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"'phases' must be a non-empty sequence"):
        seqcvx.Phases([])
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"link 0 must be None or callable"):
        seqcvx.Phases([phase(), phase()], ["continuous"])
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"'nonlinear_links' must give None or a callable"):
        seqcvx.Phases([phase(), phase()], nonlinear_links=[None, None])
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"'horizon\[1\]' must be finite and positive, got inf"):
        phase(horizon=(0.5, np.inf), objective=lambda X, U, T: T)  # a free duration needs its bounds


@pytest.mark.slow  # 41 iterations (2 s), IPOPT (2 s)
def test_two_least_time_phases_around_a_disc_at_ipopts_optimum():
    # A point mass, |a| <= 1: to x = 1 in a first phase, then around a disc (kept between the nodes too) to rest at
    # (2, 0) in a second.  Before the free start's negative curvature was mirrored only as much as the stages' (adapted
    # at the weight's floor), the second-order iteration crept at rho 0.2 and ended MAX_ITERATIONS at 3.21 (the
    # optimum: 2.995).  IPOPT's reference keeps the disc at the nodes only: a bound from below, within 1e-6.
    # (Without between_nodes the second-order iteration takes the far side and ends MAX_ITERATIONS at 5.2:
    # README, the phases.)
    import casadi as ca
    import shooting_nlp
    from published.common import shooting_from

    from seqcvx.transcription.phase_guess import phase_guess

    def rates(x, u):
        return np.concatenate([x[:, 2:], u], axis=1)

    def disc(x, u):
        return (0.3**2 - (x[:, 0] - 1.5) ** 2 - (x[:, 1] - 0.05) ** 2)[:, None]

    first = seqcvx.Problem(rates, [0.0] * 4, n_u=2, horizon=(0.5, 5.0), N=N, objective=lambda X, U, T: T,
                           constraints=lambda X, U, T: [cp.norm(U, 2, axis=1) <= 1.0, X[-1, 0] == 1.0], name="first")
    second = seqcvx.Problem(rates, [None] * 4, n_u=2, horizon=(0.5, 5.0), N=N, objective=lambda X, U, T: T,
                            constraints=lambda X, U, T: [cp.norm(U, 2, axis=1) <= 1.0,
                                                         X[-1] == np.array([2.0, 0.0, 0.0, 0.0])],
                            path_constraints=disc, name="second", between_nodes=True)
    phases = seqcvx.Phases([first, second])
    result = seqcvx.solve(phases)
    assert result.success, result.message
    assert np.max(result.simulation.path_violation) <= 1e-6
    at_nodes = seqcvx.Phases([first, seqcvx.Problem(rates, [None] * 4, n_u=2, horizon=(0.5, 5.0), N=N,
                                                    objective=second.objective, constraints=second.constraints,
                                                    path_constraints=disc, name="second")])
    stacked = at_nodes.problem
    stacked.initial_guess = phase_guess(at_nodes)

    def equalities(X, U, T, P):
        return [X[4:8, 0] - X[0:4, -1]]

    def inequalities(X, U, T, P):
        return [ca.sum1(U[0:2, :] ** 2) - 1.0, ca.sum1(U[2:4, :] ** 2) - 1.0]

    spec = shooting_from(stacked, lambda X, U, T, P: P[0] + P[1], terminal={0: 1.0, 4: 2.0, 5: 0.0, 6: 0.0, 7: 0.0},
                         equalities=equalities, inequalities=inequalities)
    reference = shooting_nlp.solve_shooting(spec)
    assert reference.success
    assert reference.cost * (1.0 - 1e-9) <= result.cost <= reference.cost * (1.0 + 1e-6)


def test_a_nonlinear_link_keeps_the_momentum_through_the_drop():
    # The dropped kilogram leaves the cart's momentum m v unchanged (2 v_end = 1 v_start): a nonlinear link on the
    # masses and speeds, besides the linear one on positions and masses; the reference is the LQ problem with the
    # known jump v_start = 2 v_end.
    def momentum(end, start):
        return np.array([start[1] * start[2] - end[1] * end[2]])

    def positions_and_mass(end, start):
        return [start[0] == end[0], start[2] == end[2] - 1.0]

    heavy, light = _phases().phases
    result = seqcvx.solve(seqcvx.Phases([heavy, light], [positions_and_mass], nonlinear_links=[momentum]))
    assert result.success, result.message
    first, second = result.phases
    assert second.x[0, 1] == pytest.approx(2.0 * first.x[-1, 1], rel=1e-9)
    dt = 1.0 / N
    remaining = (N - np.arange(N) - 0.5) * dt * dt
    # x_N = Σ_heavy F (dt² (N - k - 1/2) + 2 T2 dt) / 2 + Σ_light F dt² (N - k - 1/2) / 1 with the doubled speed kept
    # over the second phase (T2 = 1), v_N = 2 Σ_heavy F dt / 2 + Σ_light F dt.
    gain_x = np.r_[(remaining + 2.0 * dt) / 2.0, remaining]
    gain_v = np.r_[np.full(N, dt), np.full(N, dt)]
    A = np.vstack([gain_x, gain_v])
    K = np.block([[2.0 * np.eye(2 * N) / N, A.T], [A, np.zeros((2, 2))]])
    F = np.linalg.solve(K, np.r_[np.zeros(2 * N), 1.0, 0.0])[: 2 * N]
    assert result.cost == pytest.approx(np.sum(F**2) / N, rel=1e-8)


def test_phases_with_dynamics_in_time_see_their_physical_time():
    # x' = u + sin t over [0, 1] then over [1, 2], min Σ u² to x(2) = 1: the single problem on [0, 2], whose optimum is
    # the constant u = cos(2) / 2 (the drift brings 1 - cos 2), in both phases; the second phase's time starts at 1.
    def drift(t, x, u):
        return u + np.sin(t)[:, None]

    first = seqcvx.Problem(drift, [0.0], n_u=1, horizon=1.0, N=N, objective=lambda X, U: cp.sum_squares(U) / N,
                           time_varying=True, name="first")
    second = seqcvx.Problem(drift, [None], n_u=1, horizon=1.0, N=N, objective=lambda X, U: cp.sum_squares(U) / N,
                            constraints=lambda X, U: [X[-1, 0] == 1.0], time_varying=True, name="second")
    result = seqcvx.solve(seqcvx.Phases([first, second]))
    assert result.success, result.message
    u = np.cos(2.0) / 2.0
    assert result.cost == pytest.approx(2.0 * u**2, rel=1e-7)  # (RK4 on sin t: 1e-9 from the continuous value)
    for view in result.phases:  # (the cost flat to second order in the controls)
        np.testing.assert_allclose(view.u, u, rtol=1e-6)
        np.testing.assert_allclose(view.x[:, 0], view.t * u + 1.0 - np.cos(view.t), atol=1e-6)
    assert result.x.shape == (N + 1, 2)


def test_simulate_takes_the_phases_as_their_stacked_problem():
    phases = _phases()
    result = seqcvx.solve(phases)
    again = seqcvx.simulate(phases, result.u, x_nodes=result.x)
    assert again.max_node_error <= 1e-8
    np.testing.assert_allclose(again.x, result.simulation.x, atol=1e-10)


def _dropping(dropped: float) -> seqcvx.Phases:
    """The two cart phases, ``dropped`` kilograms left behind between them."""
    heavy, light = _phases().phases
    return seqcvx.Phases([heavy, light], [lambda end, start: [start[:2] == end[:2], start[2] == end[2] - dropped]])


def test_a_sweep_over_phases_warm_starts_from_the_stacked_neighbour():
    table = seqcvx.sweep(_dropping, {"dropped": [0.5, 1.0, 1.5]}, executor="serial", keep_results=True)
    assert [row.status for row in table.rows] == ["CONVERGED"] * 3
    assert table.rows[1].warm_start_from == 0 and table.rows[1].start == "warm"
    assert table.rows[1].cost == pytest.approx(_least_effort(1.0), rel=1e-9)
    assert [view.name for view in table.rows[2].result.phases] == ["heavy", "light"]


def test_a_phases_analytic_jacobians_make_the_stacked_ones():
    # The dropped-mass cart (the test above) with the heavy phase's Jacobians and a keep-below path constraint
    # given analytically on the light one: the same optimum as by complex step, and the stacked Jacobians agree with
    # complex step of the stacked dynamics.
    def cart(x, u):
        return np.stack([x[:, 1], u[:, 0] / x[:, 2], 0 * x[:, 2]], axis=1)

    def cart_jacobians(x, u):
        K = x.shape[0]
        A, B = np.zeros((K, 3, 3)), np.zeros((K, 3, 1))
        A[:, 0, 1] = 1.0
        A[:, 1, 2] = -u[:, 0] / x[:, 2] ** 2
        B[:, 1, 0] = 1.0 / x[:, 2]
        return A, B

    def slow(x, u):
        return (x[:, 1] - 1.2)[:, None]

    def slow_jacobians(x, u):
        G_x = np.zeros((x.shape[0], 1, 3))
        G_x[:, 0, 1] = 1.0
        return G_x, np.zeros((x.shape[0], 1, 1))

    def build(analytic):
        effort = lambda X, U: cp.sum_squares(U) / 20  # noqa: E731
        heavy = seqcvx.Problem(cart, [0.0, 0.0, 2.0], n_u=1, horizon=1.0, N=20, objective=effort, name="heavy",
                               jacobians=cart_jacobians if analytic else None)
        light = seqcvx.Problem(cart, [None, None, None], n_u=1, horizon=(0.5, 2.0), N=30, name="light",
                               objective=lambda X, U, T: cp.sum_squares(U) / 30 + T,
                               x_bounds=([-np.inf, -np.inf, 0.5], [np.inf, np.inf, 3.0]),
                               constraints=lambda X, U, T: [X[-1, :2] == np.array([2.0, 0.0])],
                               path_constraints=slow, path_jacobians=slow_jacobians if analytic else None)
        return seqcvx.Phases([heavy, light], [lambda end, start: [start[:2] == end[:2], start[2] == end[2] - 1.0]])

    analytic, by_complex_step = build(True), build(False)
    assert analytic.problem.jacobians is not None and by_complex_step.problem.jacobians is None
    report = seqcvx.check_derivatives(analytic.problem)
    assert report.ok, report
    a, b = seqcvx.solve(analytic), seqcvx.solve(by_complex_step)
    assert a.success and b.success and a.cost == pytest.approx(b.cost, rel=1e-9)
    assert np.max(a.phases[1].x[:, 1]) <= 1.2 + 1e-7
