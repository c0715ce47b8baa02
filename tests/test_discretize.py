"""Discretisation: exact for linear systems, and the two derivative options against finite differences."""

import numpy as np
import pytest

import seqcvx
from seqcvx.transcription.discretize import discretize, flow
from seqcvx.transcription.flow_model import FlowModel

OMEGA, DT = 2.0, 0.1


def _oscillator(N=10, horizon=1.0):
    """Undamped harmonic oscillator x'' = -omega^2 x + u: ZOH matrices known in closed form."""
    A = np.array([[0.0, 1.0], [-OMEGA**2, 0.0]])
    B = np.array([[0.0], [1.0]])
    return seqcvx.Problem(
        lambda x, u: x @ A.T + u @ B.T, [1.0, 0.0], n_u=1, horizon=horizon, N=N,
        objective=lambda X, U: 0 * X[-1, 0],
        jacobians=lambda x, u: (np.broadcast_to(A, (len(x), 2, 2)), np.broadcast_to(B, (len(x), 2, 1))),
    )


def _closed_form(dt):
    c, s = np.cos(OMEGA * dt), np.sin(OMEGA * dt)
    Ad = np.array([[c, s / OMEGA], [-OMEGA * s, c]])
    Bd = np.array([[(1 - c) / OMEGA**2], [s / OMEGA]])
    return Ad, Bd


def _reference(problem, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(problem.N + 1, problem.n_x))
    u = rng.normal(size=(problem.N, problem.n_u))
    return x, u


def test_magnus_is_exact_for_a_linear_system():
    problem = _oscillator()
    x, u = _reference(problem)
    model = discretize(FlowModel(problem), x, u, derivatives="magnus")
    Ad, Bd = _closed_form(problem.dt)
    assert np.max(np.abs(model.A - Ad)) < 1e-12
    assert np.max(np.abs(model.B - Bd)) < 1e-12
    # The RK4 flow agrees with the exact ZOH map, so the defect is the closed-form one.
    exact_next = x[:-1] @ Ad.T + u @ Bd.T
    assert np.max(np.abs(model.flow - exact_next)) < 1e-10
    assert np.max(np.abs(model.defect - (exact_next - x[1:]))) < 1e-10


def test_variational_derivatives_of_a_linear_system_match_the_closed_form():
    problem = _oscillator()
    x, u = _reference(problem)
    model = discretize(FlowModel(problem), x, u, derivatives="variational")
    Ad, Bd = _closed_form(problem.dt)
    assert np.max(np.abs(model.A - Ad)) < 1e-10
    assert np.max(np.abs(model.B - Bd)) < 1e-10


def _car_fd_jacobian(problem, x, u, h=1e-6):
    """Central finite differences of the one-interval flow, shape (n_x, n_x + n_u)."""
    z = np.concatenate([x[0], u[0]])
    columns = []
    for j in range(z.size):
        e = np.zeros_like(z)
        e[j] = h * max(1.0, abs(z[j]))
        plus = flow(FlowModel(problem), (z + e)[None, :4], (z + e)[None, 4:])[0]
        minus = flow(FlowModel(problem), (z - e)[None, :4], (z - e)[None, 4:])[0]
        columns.append((plus - minus)[0] / (2 * e[j]))
    return np.array(columns).T


STATE = np.array([[120.0, 200.0, 30.0, 10.0]])
CONTROL = np.array([[0.4]])


def _one_interval_car(dt):
    """The car on one interval of ``dt`` seconds with 40 RK4 steps (steps of 5 ms at most), not the default 800
    for a whole horizon in one interval: the finite differences' 10 flows take 0.1 s instead of 2 s, and the
    Magnus errors below are the same to 6 digits."""
    return seqcvx.electric_car(1, duration=dt, substeps=40)


@pytest.mark.parametrize("dt", [0.2, 0.1, 0.05])
def test_variational_derivatives_are_the_flow_derivatives(dt):
    problem = _one_interval_car(dt)
    model = discretize(FlowModel(problem), np.vstack([STATE, STATE]), CONTROL, derivatives="variational")
    fd = _car_fd_jacobian(problem, STATE, CONTROL)
    exact = np.hstack([model.A[0], model.B[0]])
    assert np.max(np.abs(exact - fd) / (1.0 + np.abs(fd))) < 1e-7


def test_magnus_derivatives_approach_the_flow_derivatives_at_second_order():
    errors = []
    dts = [0.2, 0.1, 0.05]
    for dt in dts:
        problem = _one_interval_car(dt)
        model = discretize(FlowModel(problem), np.vstack([STATE, STATE]), CONTROL, derivatives="magnus")
        fd = _car_fd_jacobian(problem, STATE, CONTROL)
        errors.append(np.max(np.abs(np.hstack([model.A[0], model.B[0]]) - fd)))
    relative = np.array(errors) / np.array(dts)  # error relative to the O(dt) size of A_d - I, B_d
    orders = np.log2(relative[:-1] / relative[1:])
    assert np.all(orders > 1.8), orders
    assert np.all(orders < 2.6), orders


def test_complex_step_matches_the_analytic_car_jacobians():
    analytic = seqcvx.electric_car(10)
    complex_step = seqcvx.electric_car(10, analytic_jacobians=False)
    rng = np.random.default_rng(3)
    x = rng.uniform([-150, 0, 0, 0], [150, 400, 100, 30], size=(7, 4))
    u = rng.uniform(-1, 1, size=(7, 1))
    for a, c in zip(analytic.jac(x, u), complex_step.jac(x, u), strict=True):
        assert np.max(np.abs(a - c)) < 1e-12 * max(1.0, np.max(np.abs(a)))
