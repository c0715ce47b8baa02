"""Limits between the nodes (``between_nodes=True``): the car's current limit in continuous time against CasADi +
IPOPT with the limit at every RK4 substep, the re-simulation's report of where a limit is broken between nodes,
the status when it still is, and path constraints kept between nodes (the keep-out unicycle)."""

from __future__ import annotations

import functools
import importlib
import re
import sys
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest

import seqcvx
from seqcvx.models import KEEP_OUT_ZONES, unicycle_keep_out

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
if str(EXAMPLES) not in sys.path:
    sys.path.insert(0, str(EXAMPLES))
references = importlib.import_module("references")
shooting_nlp = importlib.import_module("shooting_nlp")

N = 100
LIMIT = 150.0  # [A]
SAMPLES = 50  # points per interval of the dense checks (issue 9: at least 50)


@functools.cache
def between_nodes() -> seqcvx.Result:
    return seqcvx.solve(seqcvx.electric_car(N, between_nodes=True))


@functools.cache
def substep_reference():
    """IPOPT on the same transcription with |i| <= 150 A at every node and RK4 substep (0.3 s here)."""
    reference = references.casadi_ipopt("car_between_nodes", N)
    assert reference.success, reference.message
    return reference


def _dense_current(result_u, final_time=10.0, parameters=()) -> float:
    """Largest |i| of DOP853 (CasADi's right-hand side, not seqcvx's) on SAMPLES points per interval."""
    spec = references.reference_problem("car", N)
    dense = shooting_nlp.dense_resimulation(spec, result_u, final_time, np.asarray(parameters),
                                            points_per_interval=SAMPLES)
    return float(np.abs(dense.x[..., 0]).max())


@pytest.mark.slow  # IPOPT's reference and three dense re-simulations: 3 s
def test_the_car_keeps_its_current_limit_between_the_nodes_at_the_between_node_optimum():
    result = between_nodes()
    assert result.success, result.message
    assert result.status is seqcvx.Status.CONVERGED and result.problem.between_nodes
    # The solve's own dense re-simulation: 50 points per interval, within 1 mA of the limit (measured 150.000067 A).
    simulation = result.simulation
    assert simulation.samples >= SAMPLES
    assert np.abs(simulation.x_fine[:, 0]).max() <= LIMIT + 1e-3
    # An independent one (DOP853 on CasADi's right-hand side) agrees, and so does a four times denser grid.
    assert _dense_current(result.u) <= LIMIT + 1e-3
    denser = seqcvx.simulate(result.problem, result.u, x_nodes=result.x, samples=4 * SAMPLES)
    assert np.abs(denser.x_fine[:, 0]).max() <= LIMIT + 1e-3  # measured 150.00024 A
    # The energy: within 0.1 % of IPOPT's optimum with the limit at the RK4 substeps alone (22.9046347 kJ), and
    # not below it: seqcvx's problem holds the same limit at those points and more (measured +7.5e-6 relative).
    reference = substep_reference()
    assert reference.cost == pytest.approx(22.904635, abs=5e-7)
    assert reference.cost - 1e-7 <= result.cost <= reference.cost * (1 + 1e-3)
    # ... whose controls break the limit between the substeps (150.0165 A): seqcvx's beat it by over 10 mA.
    assert _dense_current(reference.u) > np.abs(simulation.x_fine[:, 0]).max() + 0.01


def test_without_between_nodes_the_car_breaks_its_limit_between_the_nodes():
    result = seqcvx.solve(seqcvx.electric_car(N))
    assert result.success
    assert np.abs(result.x[:, 0]).max() <= LIMIT + 1e-6  # kept at the nodes ...
    assert _dense_current(result.u) > LIMIT + 0.05  # ... not between them (151.08 A, design.md)
    assert result.cost < between_nodes().cost - 0.01  # and the limit between nodes costs energy (13.7 J)


def test_the_simulation_reports_the_worst_violation_between_nodes_and_its_time():
    """Simulation.bound_violation(_time) is the largest excess on the fine grid, found where it is."""
    problem = seqcvx.electric_car(N)
    result = seqcvx.solve(problem)
    simulation = seqcvx.simulate(problem, result.u, x_nodes=result.x, samples=SAMPLES)
    current = simulation.x_fine[:, 0]
    k = int(np.argmax(np.abs(current)))
    assert simulation.bound_violation[0] == pytest.approx(abs(current[k]) - LIMIT, rel=1e-12)
    assert simulation.bound_violation_time[0] == simulation.t_fine[k]
    assert simulation.bound_violation[0] == pytest.approx(1.08, abs=0.01)
    assert 9.5 < simulation.bound_violation_time[0] < 10.0  # regenerative braking at -151.08 A near the end
    assert not (simulation.t_fine[k] / (10.0 / N)).is_integer()  # between nodes, not at one
    # The unbounded states have nothing to report; at the nodes themselves the limit holds.
    np.testing.assert_array_equal(simulation.bound_violation[1:], 0.0)
    assert np.isnan(simulation.bound_violation_time[1:]).all()
    assert simulation.node_bound_violation[0] <= 1e-6 and np.isnan(simulation.node_bound_violation_time[1:]).all()


def _first_stop(problem: seqcvx.Problem, most: int = 30) -> seqcvx.Result:
    """The solve cut off at the first iteration where it stops for a reason other than the iteration limit:
    there, the iteration has converged on the RK4 substeps and had no iteration left to add the dense
    re-simulation's worst points."""
    for limit in range(1, most + 1):
        result = seqcvx.solve(problem, max_iterations=limit)
        if result.status is not seqcvx.Status.MAX_ITERATIONS:
            return result
    raise AssertionError(f"no stop within {most} iterations")


@pytest.mark.slow  # solves cut off after 1, 2, ... iterations: 2.5 s
def test_a_limit_still_broken_between_the_nodes_is_not_a_success_and_is_named():
    result = _first_stop(seqcvx.electric_car(N, between_nodes=True))
    assert result.status is seqcvx.Status.VIOLATED_BETWEEN_NODES and not result.success
    assert result.iterations < between_nodes().iterations
    # Converged on the substeps alone: the optimum IPOPT finds with the limit at the same points.
    assert result.cost == pytest.approx(substep_reference().cost, rel=1e-6)
    assert result.simulation.max_node_error <= 1e-6  # the nodes verify; only the limit between them fails
    match = re.search(r"bound of 'i' by ([0-9.e+-]+) A at t = ([0-9.]+) s", result.message)
    assert match, result.message
    excess, when = float(match.group(1)), float(match.group(2))
    assert excess == pytest.approx(result.simulation.bound_violation[0], rel=1e-2)
    assert when == pytest.approx(result.simulation.bound_violation_time[0], abs=1e-5)
    assert excess == pytest.approx(0.0165, abs=1e-3)  # IPOPT's answer breaks it by as much (150.0165 A)
    assert excess > 1e-6 * LIMIT  # beyond verify_tol (scaled by the 150 A scale of i)


@pytest.mark.slow  # two unicycle solves and a dense re-simulation on 4 x 50 points per interval: 5 s
def test_keep_out_zones_hold_between_the_nodes_too():
    """At the nodes only, the path cuts into a zone between the nodes; with between_nodes it does not."""
    nodes_only = seqcvx.solve(unicycle_keep_out(20))
    assert nodes_only.success
    problem = nodes_only.problem
    at_nodes = problem.path(nodes_only.x, np.concatenate([nodes_only.u, nodes_only.u[-1:]])).max(axis=0).clip(min=0.0)
    np.testing.assert_array_equal(nodes_only.simulation.node_path_violation, at_nodes)  # the N + 1 points imposed
    assert np.all(at_nodes <= 1e-6 * problem.path_scale)
    assert nodes_only.simulation.path_violation.max() > 1e-2  # r^2 - distance^2 [m^2]: measured 0.034 in zone 1
    result = seqcvx.solve(unicycle_keep_out(20, between_nodes=True))
    assert result.success, result.message
    problem = result.problem
    dense = seqcvx.simulate(problem, result.u, x_nodes=result.x, samples=4 * SAMPLES)
    # Within the stated tolerance (verify_tol = 1e-6 in units of path_scale) on a grid 4 times the solve's.
    assert np.all(dense.path_violation <= 1e-6 * problem.path_scale), dense.path_violation / problem.path_scale
    x, y = dense.x_fine[:, 0], dense.x_fine[:, 1]
    clearance = min(np.min(np.hypot(x - cx, y - cy) - r) for cx, cy, r in KEEP_OUT_ZONES)
    # [m]: outside both discs in continuous time, to what that tolerance allows: r^2 - d^2 <= 1e-6 path_scale
    # means d >= r - 1e-6 path_scale / (2 r) (radii 1 m, path scales 70 and 130 m^2: 35 and 65 micrometres).
    allowed = min(1e-6 * problem.path_scale[j] / (2.0 * r) for j, (_, _, r) in enumerate(KEEP_OUT_ZONES))
    assert clearance >= -allowed, (clearance, allowed)


def _one_bounded_state(samples: int, curve) -> tuple[seqcvx.Problem, object]:
    """A one-state problem, x <= 1 with scale 1, N = 2, 4 substeps (inner points at 1/4, 1/2, 3/4), and a dense
    "re-simulation" whose state is ``1 + curve(k, s)`` at fraction ``s`` of interval ``k``."""
    from types import SimpleNamespace

    problem = seqcvx.Problem(lambda x, u: u, [0.0], n_u=1, horizon=1.0, N=2, substeps=4,
                             x_bounds=([-10.0], [1.0]), x_scale=[1.0], objective=lambda X, U: cp.sum(U))
    s = np.arange(samples + 1) / samples
    fine = np.concatenate([1.0 + curve(0, s)[:-1], 1.0 + curve(1, s)])[:, None]
    return problem, SimpleNamespace(samples=samples, x_fine=fine, u=np.zeros((2, 1)), parameters=np.zeros(0))


def test_an_active_arc_s_hump_is_cut_into_pieces_at_once_and_a_lone_peak_gets_one_point():
    from seqcvx.transcription.path import MAX_PIECES, SAME_POINT, SPLIT_MARGIN, ConstraintPoints, worst_points

    tolerance, hump = 1e-6, 1e-4

    def curve(k, s):
        if k == 0:  # touching the bound at 1/4 and 1/2, a parabola of height `hump` between them
            return np.where((s > 0.25) & (s < 0.5), hump * 64.0 * (s - 0.25) * (0.5 - s), -1e-3)
        # a narrow peak of 1e-3 at 0.6, positive on 0.6 +- 0.0045: one point
        return np.maximum(1e-3 - 50.0 * (s - 0.6) ** 2, -1e-3)

    problem, simulation = _one_bounded_state(200, curve)
    interval, fraction = worst_points(problem, simulation, tolerance, ConstraintPoints(inner=True))
    arc = np.sort(fraction[interval == 0])
    pieces = int(np.ceil(np.sqrt(hump / (SPLIT_MARGIN * tolerance))))  # 15: each piece's hump 1e-4 / 225
    assert 2 < pieces <= MAX_PIECES
    assert arc.size == pieces - 1 and arc[0] > 0.25 and arc[-1] < 0.5
    assert np.diff(np.r_[0.25, arc, 0.5]).max() <= 1.5 * 0.25 / pieces  # about equal pieces, the peak among them
    assert np.abs(arc - 0.375).min() <= 1e-9
    assert fraction[interval == 1] == pytest.approx([0.6], abs=1e-3)
    # Below the tolerance nothing is added; nothing within SAME_POINT of a point already imposed is added again.
    quiet, _ = worst_points(problem, simulation, 2e-3, ConstraintPoints(inner=True))
    assert quiet.size == 0
    again_interval, again_fraction = worst_points(problem, simulation, tolerance,
                                                  ConstraintPoints(True, interval, fraction))
    imposed = np.r_[fraction[interval == 0], 0.25, 0.5]
    assert np.all(again_interval == 0)
    assert np.abs(again_fraction[:, None] - imposed[None, :]).min() >= SAME_POINT


def test_the_car_s_limit_between_nodes_is_met_in_one_refinement():
    # The arc where the current rides its limit first broke it by 9.8e-5 (scaled) between the RK4 substeps; points
    # added one per interval and round took four rounds (14 iterations), cut into pieces at once one (8).
    result = between_nodes()
    assert result.status is seqcvx.Status.CONVERGED
    assert result.iterations <= 9
