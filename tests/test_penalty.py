"""The penalty weights: what a subproblem's program sees of them."""

import numpy as np

from seqcvx.iteration.penalty import Penalty
from seqcvx.transcription.path import ElasticRows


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
