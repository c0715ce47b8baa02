"""The penalty weights: what a subproblem's program sees of them, and no subproblem solved twice for nothing."""

import numpy as np
import pytest

import seqcvx
from seqcvx.models import unicycle_keep_out
from seqcvx.path import ElasticRows
from seqcvx.penalty import Penalty
from seqcvx.subproblem import Subproblem


def _rows(names: list[int]) -> ElasticRows:
    R = len(names)
    return ElasticRows(node=np.zeros(R, dtype=int), interval=np.zeros(R, dtype=int), coefficients=np.zeros((R, 3)),
                       value=np.zeros(R), name=np.array(names), position=np.zeros(R))


def test_exact_dynamics_program_ignores_the_dynamics_weights() -> None:
    before = Penalty(n_x=2, n_constraints=2, fixed=None)
    after = Penalty(n_x=2, n_constraints=2, fixed=None)
    after.dynamics = after.dynamics * 3.0
    assert not after.weighs_differently(before, virtual=False, rows=None)
    assert not after.weighs_differently(before, virtual=False, rows=_rows([0, 1]))
    assert after.weighs_differently(before, virtual=True, rows=None)


def test_only_the_weights_of_the_programs_rows_count() -> None:
    before = Penalty(n_x=2, n_constraints=2, fixed=None)
    after = Penalty(n_x=2, n_constraints=2, fixed=None)
    after.constraints = np.array([before.constraints[0], 5.0 * before.constraints[1]])
    assert not after.weighs_differently(before, virtual=False, rows=_rows([0, 0]))
    assert after.weighs_differently(before, virtual=False, rows=_rows([0, 1]))
    assert not after.weighs_differently(before, virtual=True, rows=_rows([0]))  # the dynamics weights are equal
    assert after.weighs_differently(before, virtual=True, rows=_rows([1]))


@pytest.mark.parametrize("kind", ["car", "keep_out"])
def test_no_subproblem_is_solved_twice_in_a_row(monkeypatch: pytest.MonkeyPatch, kind: str) -> None:
    """A penalty change the program cannot see must not cost a second, identical solve."""
    programs: list[tuple] = []
    original = Subproblem.program

    def recording(self, *args, **kwargs):
        program = original(self, *args, **kwargs)
        programs.append((program.P.data.copy(), program.q.copy(), program.A.data.copy(), program.b.copy()))
        return program

    monkeypatch.setattr(Subproblem, "program", recording)
    if kind == "car":
        problem = seqcvx.electric_car(N=40)
    else:
        problem = unicycle_keep_out(N=30)
    result = seqcvx.solve(problem)
    assert result.success
    repeats = [k for k in range(1, len(programs)) if all(
        a.shape == b.shape and np.array_equal(a, b) for a, b in zip(programs[k - 1], programs[k], strict=True))]
    assert repeats == []
    assert len(programs) >= result.iterations
