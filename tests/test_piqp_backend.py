"""PIQP's back-end on the iteration's own subproblems: Clarabel's optimum and multipliers, row by row.

The programs are recorded from Clarabel solves (``examples/backend_speed.py``): the car's (bounds
on the current and the control, virtual control) and the unicycle's around keep-out zones (elastic
rows of the linearised path constraints, which stay general inequalities).
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import numpy as np
import piqp
import pytest
import scipy.sparse as sp

import seqcvx
from seqcvx.backends import BackendSolution, ConicProgram, make_backend
from seqcvx.backends.piqp_backend import PIQPBackend
from seqcvx.models import unicycle_keep_out

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _speed_script():
    if str(EXAMPLES) not in sys.path:
        sys.path.insert(0, str(EXAMPLES))
    return importlib.import_module("backend_speed")


@pytest.fixture(scope="module")
def recorded() -> dict[str, list]:
    script = _speed_script()
    return {"car": script.record(seqcvx.electric_car(40)), "unicycle": script.record(unicycle_keep_out(40))}


def _solved(program: ConicProgram, solver: str) -> BackendSolution:
    outcome = make_backend(solver).solve(program, accuracy=1e-8)
    assert outcome.status == "optimal", (solver, outcome.status)
    return outcome


def _solvable(items: list) -> list:
    """The recorded programs Clarabel solved (the exact-dynamics attempts may be infeasible)."""
    return [item for item in items if make_backend("clarabel").solve(item.program, accuracy=1e-8).z is not None]


#: The KKT conditions hold to this, relative to the largest multiplier, with PIQP's multipliers mapped back to
#: the program's rows.  (Where the multipliers are unique they agree with Clarabel's to about 1e-9 on the car and
#: 3e-6 on the unicycle's first subproblems; two of the car's subproblems at small trust weights have a bound
#: active with the dynamics, where both solvers' multipliers meet the KKT conditions to 1e-11 and differ by 1e-5:
#: the multipliers are not unique, so the conditions, not Clarabel's values, are what is tested.)
DUAL_RTOL = {"car": 1e-6, "unicycle": 1e-5}


def _kkt_residuals(program: ConicProgram, z: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """The stationarity ``|P z + q + Aᵀ y|`` and the complementarity ``|y (b - A z)|`` on the non-negative rows
    (largest entries) of a solution of ``program``, its upper-triangular ``P`` made whole."""
    P = sp.triu(program.P) + sp.triu(program.P, 1).T
    stationarity = np.max(np.abs(P @ z + program.q + program.A.T @ y))
    first = program.cones[0][1]
    slack = program.b[first:] - program.A[first:] @ z
    return float(stationarity), float(np.max(np.abs(y[first:] * slack)))


@pytest.mark.parametrize("kind", sorted(DUAL_RTOL))
def test_piqp_reaches_clarabels_optimum_and_multipliers_on_every_recorded_subproblem(recorded, kind):
    items = _solvable(recorded[kind])
    assert len(items) >= 8
    script = _speed_script()
    bound_multipliers = []
    for item in items:
        program = item.program
        backend = PIQPBackend()
        mine, theirs = backend.solve(program, accuracy=1e-8), _solved(program, "clarabel")
        assert mine.status == "optimal"
        ours, reference = script.objective(program, mine.z), script.objective(program, theirs.z)
        assert ours == pytest.approx(reference, rel=1e-6, abs=1e-6)
        scale = max(1.0, float(np.max(np.abs(theirs.y))))
        # The rows passed to PIQP as variable bounds get their multipliers back, in Clarabel's sign: with them the
        # KKT conditions hold (a wrong sign or row would break the stationarity), as with Clarabel's.
        rows = backend._split.bound_rows
        assert rows.size > 0
        stationarity, complementarity = _kkt_residuals(program, mine.z, mine.y)
        assert stationarity <= DUAL_RTOL[kind] * scale and complementarity <= DUAL_RTOL[kind] * scale
        assert max(_kkt_residuals(program, theirs.z, theirs.y)) <= DUAL_RTOL[kind] * scale
        bound_multipliers.append(float(np.max(mine.y[rows])))
        assert np.min(mine.y[program.cones[0][1]:]) >= -1e-9  # y >= 0 on the non-negative rows
    assert max(bound_multipliers) > 1.0  # some bound is active: the comparison is not of zeros


def test_the_car_bounds_are_variable_bounds_and_the_unicycles_elastic_rows_stay_inequalities(recorded):
    car, unicycle = PIQPBackend(), PIQPBackend()
    car.solve(recorded["car"][0].program, accuracy=1e-8)
    program = _solvable(recorded["unicycle"])[0].program
    unicycle.solve(program, accuracy=1e-8)
    # The car at N = 40: every non-negative row has one entry (|i| <= 150 at 40 nodes, |p| <= 1, nu >= 0).
    assert car._split.inequalities.size == 0 and car._split.bound_rows.size == recorded["car"][0].program.cones[1][1]
    # The unicycle: two zones at 41 nodes, each row linking the position to its buffer.
    assert unicycle._split.inequalities.size == 2 * 41
    entries = np.bincount(program.A.indices, minlength=program.A.shape[0])
    assert np.all(entries[unicycle._split.inequalities] > 1)


def _tied_program() -> ConicProgram:
    """min ½|z - c|^2, z1 + z2 + z3 = 1, with z1 <= 0.5 twice (once scaled by 2), z1 <= 0.8, z2 >= 0,
    z2 >= -0.1 (scaled by 3) and z2 + z3 <= 0.9: the bounds on z1 tie, those on z2 combine."""
    A = np.array([[1, 1, 1], [1, 0, 0], [2, 0, 0], [1, 0, 0], [0, -1, 0], [0, -3, 0], [0, 1, 1]], dtype=float)
    b = np.array([1, 0.5, 1, 0.8, 0, 0.3, 0.9])
    return ConicProgram(P=sp.csc_array(sp.eye(3)), q=-np.array([2.0, -1.0, 1.0]), A=sp.csc_array(A), b=b,
                        cones=[("zero", 1), ("nonneg", 6)])


def test_tied_bounds_share_their_multiplier_and_combined_bounds_give_it_to_the_tighter():
    program = _tied_program()
    mine, theirs = _solved(program, "piqp"), _solved(program, "clarabel")
    np.testing.assert_allclose(mine.z, [0.5, 0.0, 0.5], atol=1e-8)
    np.testing.assert_allclose(theirs.z, [0.5, 0.0, 0.5], atol=1e-8)
    # Stationarity: y_eq = 0.5 (from z3), z2's bound takes 1 + y_eq = 1.5, and the bound on z1 takes
    # 2 - 0.5 - y_eq = 1 in z-space, split equally between the tied rows (1 = 1 * y1 + 2 * y2, y1 = 2 * y2),
    # as on the central path Clarabel follows (to its 1e-4 here); the looser rows get nothing.
    np.testing.assert_allclose(mine.y, [0.5, 0.5, 0.25, 0.0, 1.5, 0.0, 0.0], atol=1e-8)
    np.testing.assert_allclose(theirs.y, mine.y, atol=2e-4)
    assert theirs.y[1] + 2 * theirs.y[2] == pytest.approx(1.0, abs=1e-8)


def test_a_vanishing_bound_coefficient_is_refused_clearly():
    program = _tied_program()
    backend = PIQPBackend()
    backend.solve(program, accuracy=1e-8)
    program.A.data[program.A.indices == 3] = 0.0  # the row z1 <= 0.8 loses its coefficient
    with pytest.raises(ValueError, match=r"single entry of non-negative rows \[3\] is zero"):
        backend.solve(program, accuracy=1e-8)


def test_statuses_are_mapped():
    assert set(PIQPBackend.STATUS_MAP) <= set(piqp.Status.__members__)
    infeasible = ConicProgram(P=sp.csc_array((1, 1)), q=np.zeros(1), A=sp.csc_array(np.array([[1.0], [-1.0]])),
                              b=np.array([-1.0, -1.0]), cones=[("nonneg", 2)])  # z <= -1 and z >= 1
    assert make_backend("piqp").solve(infeasible, accuracy=1e-8).status == "infeasible"
    unbounded = ConicProgram(P=sp.csc_array((1, 1)), q=np.ones(1), A=sp.csc_array(np.array([[1.0]])),
                             b=np.array([1.0]), cones=[("nonneg", 1)])  # min z with z <= 1 only
    assert make_backend("piqp").solve(unbounded, accuracy=1e-8).status == "unbounded"


def test_the_iteration_limit_is_reported(monkeypatch, recorded):
    monkeypatch.setattr(PIQPBackend, "MAX_ITERATIONS", 2)
    outcome = PIQPBackend().solve(recorded["car"][1].program, accuracy=1e-8)
    assert outcome.status == "max_iterations" and outcome.z is None and outcome.iterations == 2


def test_the_time_limit_caps_the_iterations_at_the_speed_of_the_last_solve(recorded):
    program = recorded["car"][1].program
    backend, twin = PIQPBackend(), PIQPBackend()
    for solver in (backend, twin):
        assert solver.solve(program, accuracy=1e-8).iterations > 3
    # A limit far above the need changes nothing, to the last bit.
    unlimited = twin.solve(program, accuracy=1e-8)
    generous = backend.solve(program, accuracy=1e-8, time_limit=1e3)
    np.testing.assert_array_equal(generous.z, unlimited.z)
    # With one iteration's worth of time left per second, a 2.5 s limit allows two iterations.
    backend._seconds_per_iteration = 1.0
    capped = backend.solve(program, accuracy=1e-8, time_limit=2.5)
    assert capped.status == "time_limit" and capped.z is None and capped.iterations == 2
    # No time for one iteration: nothing is solved.
    assert backend.solve(program, accuracy=1e-8, time_limit=1e-9).status == "time_limit"


def test_auto_falls_back_to_clarabel_on_a_subproblem_piqp_leaves_at_its_iteration_limit(monkeypatch):
    # With PIQP allowed 2 iterations no subproblem is solved by it: "auto" then solves each with Clarabel, at the
    # car's optimum; the solver the user names is used alone.
    reference = seqcvx.solve(seqcvx.electric_car(50), solver="clarabel")
    monkeypatch.setattr(PIQPBackend, "MAX_ITERATIONS", 2)
    monkeypatch.setattr(PIQPBackend, "BEFORE_FALLBACK", 2)
    fallen_back = seqcvx.solve(seqcvx.electric_car(50))
    assert fallen_back.success and fallen_back.solver == "piqp"
    assert fallen_back.cost == pytest.approx(reference.cost, rel=1e-9)
    alone = seqcvx.solve(seqcvx.electric_car(50), solver="piqp")
    assert alone.status is seqcvx.Status.SUBPROBLEM_FAILED
    assert "max_iterations" in alone.message


def test_piqp_stops_sooner_where_a_fallback_takes_what_it_leaves(recorded):
    # PIQP's own limit when it is alone (solver="piqp"), fewer iterations before "auto" hands the program to Clarabel.
    from seqcvx.iteration.subproblem import Subproblem
    from seqcvx.transcription.flow_model import FlowModel

    problem = seqcvx.electric_car(20)
    model = FlowModel(problem, "numpy")
    auto = Subproblem(problem, model, solver="auto", virtual_weight=1e3)
    alone = Subproblem(problem, model, solver="piqp", virtual_weight=1e3)
    assert auto.choice.fallback == "clarabel" and auto.backend.max_iterations == PIQPBackend.BEFORE_FALLBACK == 100
    assert not alone.choice.fallback and alone.backend.max_iterations == PIQPBackend.MAX_ITERATIONS == 250
    capped = make_backend("piqp")
    capped.max_iterations = 3
    outcome = capped.solve(recorded["car"][1].program, accuracy=1e-8)
    assert outcome.status == "max_iterations" and outcome.iterations == 3
