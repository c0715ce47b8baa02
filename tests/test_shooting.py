"""Batched forward simulation (:mod:`seqcvx.transcription.shooting`) against stepping the intervals in turn."""

from __future__ import annotations

import numpy as np
import pytest

import seqcvx
from seqcvx.transcription.discretize import rollout
from seqcvx.transcription.flow_model import FlowModel
from seqcvx.transcription.shooting import propagate, shooting_simulation, transcription_rollout


def test_propagate_matches_the_loop():
    rng = np.random.default_rng(3)
    A = 0.6 * rng.normal(size=(37, 3, 3))
    r = rng.normal(size=(37, 3))
    delta, expected = np.zeros(3), []
    for k in range(37):
        delta = A[k] @ delta + r[k]
        expected.append(delta)
    np.testing.assert_allclose(propagate(A, r), np.array(expected), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("N", [30, 300])
def test_transcription_rollout_equals_stepping_in_turn(N):
    problem = seqcvx.electric_car(N)
    rng = np.random.default_rng(N)
    for u in (seqcvx.seed_pulse(N), rng.uniform(-1.0, 1.0, (N, 1))):
        found = transcription_rollout(FlowModel(problem), u)
        assert found is not None
        x, linear = found
        np.testing.assert_array_equal(linear.defect, linear.flow - x[1:])
        assert np.max(np.abs(linear.defect) / problem.x_scale) < 1e-9
        expected = rollout(FlowModel(problem), u, substeps=problem.substeps)
        assert np.max(np.abs(x - expected) / problem.x_scale) < 1e-9


def test_shooting_simulation_equals_solve_ivp_interval_by_interval():
    problem = seqcvx.electric_car(60)
    u = seqcvx.seed_pulse(60)
    batched = seqcvx.simulate(problem, u)
    sequential = seqcvx.simulate(problem, u, method="sequential")
    np.testing.assert_allclose(batched.t_fine, sequential.t_fine, rtol=0, atol=1e-12)
    assert np.max(np.abs(batched.x - sequential.x) / problem.x_scale) < 1e-9
    # Between nodes solve_ivp's dense output (not its steps) is compared: accurate to about 1e-9.
    assert np.max(np.abs(batched.x_fine - sequential.x_fine) / problem.x_scale) < 1e-8
    # On this grid the pulse covers 1-2 s: 11.0590 m on 140.4645 kJ.
    assert batched.x[-1, 2] == pytest.approx(11.059035, abs=1e-5)
    assert batched.x[-1, 3] == pytest.approx(140.464468, abs=1e-5)


def test_shooting_gives_up_on_an_unreachable_tolerance():
    problem = seqcvx.electric_car(20)
    u = seqcvx.seed_pulse(20)
    guess = rollout(FlowModel(problem), u)
    assert shooting_simulation(FlowModel(problem), u, guess, rtol=0.0, atol=1e-30, samples=5) is None


def test_simulate_rejects_an_unknown_method():
    problem = seqcvx.electric_car(10)
    with pytest.raises(seqcvx.ProblemDefinitionError, match="'method' must be one of"):
        seqcvx.simulate(problem, seqcvx.seed_pulse(10), method="euler")


def test_the_engine_only_steers_the_shooting_the_states_are_dop853s():
    """CasADi's Jacobians in place of complex step at every Runge-Kutta stage (the Van der Pol oscillator has no
    analytic ones) steer the Newton shooting to the same DOP853 trajectory, to its tolerance, from the nodes of a
    solution and from none."""
    problem = seqcvx.van_der_pol(N=40)
    result = seqcvx.solve(problem)
    assert result.success
    for nodes in (result.x, None):
        by_numpy = seqcvx.simulate(problem, result.u, x_nodes=nodes)
        by_casadi = seqcvx.simulate(problem, result.u, x_nodes=nodes, engine="casadi")
        assert np.max(np.abs(by_casadi.x - by_numpy.x) / problem.x_scale) < 1e-9
        assert np.max(np.abs(by_casadi.x_fine - by_numpy.x_fine) / problem.x_scale) < 1e-9
    assert result.simulation.max_node_error < 1e-6  # solve's own, steered by its CasADi engine
    np.testing.assert_allclose(result.simulation.x, by_numpy.x, rtol=0, atol=1e-9)
    with pytest.raises(seqcvx.ProblemDefinitionError, match="'engine' must be one of"):
        seqcvx.simulate(problem, result.u, engine="jax")


def test_known_node_jacobians_steer_the_shooting_to_the_same_trajectory():
    """The flow's Jacobians about the nodes given (a solve's last linearisation) steer the first Newton correction in
    place of a linearisation computed anew: the same DOP853 trajectory to its tolerance; one computation fewer."""
    from seqcvx.transcription import shooting
    from seqcvx.transcription.discretize import discretize

    problem = seqcvx.van_der_pol(N=40)
    result = seqcvx.solve(problem)
    assert result.success
    A = discretize(FlowModel(problem), result.x, result.u).A
    # Nodes 1e-5 off the trajectory (a solve's are within the tolerance already, and need no correction).
    nodes = result.x + 1e-5 * np.random.default_rng(0).standard_normal(result.x.shape) * problem.x_scale
    plain = seqcvx.simulate(problem, result.u, x_nodes=nodes)
    calls = []
    original = shooting.discretize

    def counting(*args, **kwargs):
        calls.append(1)
        return original(*args, **kwargs)

    shooting.discretize = counting
    try:
        steered = seqcvx.simulate(problem, result.u, x_nodes=nodes, node_jacobians=A)
        steering = len(calls)
        again = seqcvx.simulate(problem, result.u, x_nodes=nodes)
    finally:
        shooting.discretize = original
    assert np.max(np.abs(steered.x - plain.x) / problem.x_scale) < 1e-9
    assert np.max(np.abs(steered.x_fine - plain.x_fine) / problem.x_scale) < 1e-9
    assert np.max(np.abs(again.x - plain.x)) == 0.0
    assert steering < len(calls) - steering  # one linearisation fewer than without the Jacobians
    with pytest.raises(seqcvx.ProblemDefinitionError, match="'node_jacobians' must have shape"):
        seqcvx.simulate(problem, result.u, x_nodes=result.x, node_jacobians=A[:, :1])
    with pytest.raises(seqcvx.ProblemDefinitionError, match="give both"):
        seqcvx.simulate(problem, result.u, node_jacobians=A)
