"""The stage order of a program's columns and PIQP's multistage KKT solver on it.

The permutations are checked entry by entry against the dense matrices; the multistage workspace against the
general one on the iteration's own programs (the recorded car's and unicycle's: the same optima, KKT conditions
that hold with the multipliers mapped back), and the whole iteration on a 16-state chain, which takes the
multistage solver, against the iteration with the general one alone.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

import seqcvx
from seqcvx.backends import make_backend
from seqcvx.backends.piqp_backend import PIQPBackend
from seqcvx.backends.stage_order import (
    COUPLING_MINIMUM,
    kkt_pattern,
    median_reach,
    permuted_columns,
    permuted_upper,
    stage_order,
)
from seqcvx.models import unicycle_keep_out

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
if str(EXAMPLES) not in sys.path:
    sys.path.insert(0, str(EXAMPLES))


def _shuffled_stages(stages: int = 60, width: int = 5, seed: int = 3):
    """A block-tridiagonal symmetric pattern (``stages`` blocks of ``width``) plus one column coupling them all,
    its columns shuffled: the upper triangle ``P``, a constraint matrix ``A`` linking neighbouring blocks, and the
    shuffle (the old column of each new one)."""
    rng = np.random.default_rng(seed)
    n = stages * width + 1
    dense = np.zeros((n, n))
    for k in range(stages):
        block = slice(k * width, (k + 1) * width)
        dense[block, block] = rng.normal(size=(width, width))
    dense[:, -1] = rng.normal(size=n)
    rows = []
    for k in range(stages - 1):
        row = np.zeros(n)
        row[k * width : (k + 2) * width] = rng.normal(size=2 * width)
        row[-1] = 1.0
        rows.append(row)
    shuffle = rng.permutation(n)
    symmetric = dense + dense.T
    P = sp.csc_matrix(np.triu(symmetric[np.ix_(shuffle, shuffle)]))
    A = sp.csc_matrix(np.array(rows)[:, shuffle])
    return P, A


def objective(program, z: np.ndarray) -> float:
    """``½ zᵀ P z + qᵀ z`` with ``P`` given by its upper triangle."""
    P = sp.triu(program.P) + sp.triu(program.P, 1).T
    return float(0.5 * z @ (P @ z) + program.q @ z)


def _kkt_residuals(program, z: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """The stationarity ``|P z + q + Aᵀ y|`` and, on the non-negative rows, ``|y (b - A z)|`` (largest entries)."""
    P = sp.triu(program.P) + sp.triu(program.P, 1).T
    first = program.cones[0][1]
    return (float(np.max(np.abs(P @ z + program.q + program.A.T @ y))),
            float(np.max(np.abs(y[first:] * (program.b[first:] - program.A[first:] @ z)))))


def _bandwidth(P: sp.csc_matrix, A: sp.csc_matrix, order: np.ndarray, without: int) -> int:
    """The bandwidth of the pattern of ``P + Pᵀ + |A|ᵀ|A|`` in ``order``, its last ``without`` columns left out."""
    pattern = abs(P + P.T) + abs(A).T @ abs(A)
    kept = order[: order.size - without]
    coo = sp.coo_matrix(sp.csr_matrix(pattern)[kept][:, kept])
    return int(np.abs(coo.row - coo.col).max())


def test_the_stage_order_makes_a_shuffled_stage_pattern_banded_with_its_coupling_column_last():
    P, A = _shuffled_stages()
    order = stage_order(kkt_pattern(sp.csc_array(P), sp.csc_array(A)))
    assert np.array_equal(np.sort(order), np.arange(P.shape[0]))
    coupling = int(np.flatnonzero(np.diff(sp.csc_matrix(abs(P + P.T) + abs(A).T @ abs(A)).indptr)
                                  > COUPLING_MINIMUM)[0])
    assert order[-1] == coupling
    # Neighbouring blocks of 5 overlap through A's rows: a band of about two blocks, against ~the whole shuffled.
    assert _bandwidth(P, A, order, 1) <= 15
    assert _bandwidth(P, A, np.arange(P.shape[0]), 1) > 200


def test_the_permutations_are_the_permuted_matrices_and_say_where_each_value_comes_from():
    P, A = _shuffled_stages(stages=8, width=3)
    order = np.random.default_rng(1).permutation(P.shape[0])
    upper, positions = permuted_upper(P, order)
    full = P.toarray() + np.triu(P.toarray(), 1).T
    np.testing.assert_array_equal(upper.toarray(), np.triu(full[np.ix_(order, order)]))
    np.testing.assert_array_equal(upper.data, P.data[positions])
    columns, moved = permuted_columns(A, order)
    np.testing.assert_array_equal(columns.toarray(), A.toarray()[:, order])
    np.testing.assert_array_equal(columns.data, A.data[moved])


@pytest.fixture(scope="module")
def recorded() -> dict[str, list]:
    script = importlib.import_module("backend_speed")
    return {"car": script.record(seqcvx.electric_car(40)), "unicycle": script.record(unicycle_keep_out(40))}


@pytest.mark.parametrize("kind", ["car", "unicycle"])
def test_the_multistage_workspace_gives_the_general_one_s_solution_and_multipliers(recorded, kind):
    programs = [item.program for item in recorded[kind]
                if make_backend("clarabel").solve(item.program, accuracy=1e-8).z is not None]
    assert len(programs) >= 8
    workspaces: dict[tuple, PIQPBackend] = {}  # one per pattern, its later programs by update as in the iteration
    for program in programs:
        pattern = (program.A.shape, program.A.nnz, program.P.nnz)
        staged = workspaces.get(pattern)
        if staged is None:
            staged = workspaces[pattern] = PIQPBackend()
            order = stage_order(kkt_pattern(program.P, program.A))
            assert not np.array_equal(order, np.arange(order.size))  # a real permutation
            staged._solver, staged._split = staged._workspace(program, order, "sparse_multistage")
        else:
            staged._solver.update(**staged._split.load(program))
        mine = staged._run(program, 0.0, np.inf)
        theirs = PIQPBackend().solve(program, accuracy=1e-8)
        assert mine.status == theirs.status == "optimal"
        # The same optimum, and KKT conditions that hold with the multipliers mapped back through the permutation
        # (a column or a bound's multiplier put in the wrong place would break the stationarity).  (Not the same
        # z entry by entry: where the cost is flat along virtual control the optimum is not unique.)
        assert objective(program, mine.z) == pytest.approx(objective(program, theirs.z), rel=1e-8, abs=1e-8)
        scale = max(1.0, float(np.max(np.abs(theirs.y))))
        assert max(_kkt_residuals(program, mine.z, mine.y)) <= 1e-6 * scale


def test_wide_stages_take_the_multistage_solver_with_the_same_iterates(monkeypatch):
    chain_speed = importlib.import_module("chain_speed")
    chosen: dict[int, str] = {}
    original = PIQPBackend.solve

    def recording(self, program, **options):
        outcome = original(self, program, **options)
        chosen[id(self)] = (self.kkt_solver, median_reach(program.P, program.A))
        return outcome

    monkeypatch.setattr(PIQPBackend, "solve", recording)
    staged = seqcvx.solve(chain_speed.chain(8), engine="casadi")
    # 16 states: every program's columns reach hundreds of entries (a dynamics row holds 2 n_x + n_w of them).
    assert chosen and all(solver == "sparse_multistage" and column >= PIQPBackend.MULTISTAGE_REACH
                          for solver, column in chosen.values())
    chosen.clear()
    car = seqcvx.solve(seqcvx.electric_car(50))
    assert car.success and all(solver == "sparse_ldlt" and column < PIQPBackend.MULTISTAGE_REACH
                               for solver, column in chosen.values())
    monkeypatch.setattr(PIQPBackend, "MULTISTAGE_REACH", np.inf)  # the general solver alone
    general = seqcvx.solve(chain_speed.chain(8), engine="casadi")
    assert general.success and staged.success
    assert staged.iterations == general.iterations
    assert staged.cost == pytest.approx(general.cost, rel=1e-9)
    np.testing.assert_allclose(staged.u, general.u, atol=1e-6)
