"""CasADi functions on buffers of their own (``seqcvx/evaluation/buffered.py``) against CasADi's own call."""

from __future__ import annotations

import casadi
import numpy as np
import pytest

from seqcvx.evaluation.buffered import BufferedFunction


def _mapped_flow(count):
    x, w, h = casadi.SX.sym("x", 2), casadi.SX.sym("w", 1), casadi.SX.sym("h")
    end = x + h * casadi.vertcat(x[1], casadi.sin(x[0]) * w[0])
    z = casadi.vertcat(x, w)
    lam = casadi.SX.sym("lam", 2)
    one = casadi.Function("one", [x, w, h, lam], [end, casadi.jacobian(end, z),
                                                  casadi.hessian(casadi.dot(lam, end), z)[0]])
    return one.map(count)


def test_the_outputs_are_casadis_own_dense_and_sparse_alike():
    rng = np.random.default_rng(4)
    mapped = _mapped_flow(7)
    args = (rng.normal(size=(2, 7)), rng.normal(size=(1, 7)), rng.uniform(0.1, 0.2, size=(1, 7)),
            rng.normal(size=(2, 7)))
    expected = [np.asarray(value) for value in mapped(*args)]
    assert not mapped.sparsity_out(2).is_dense()  # the Hessian has structural zeros
    found = BufferedFunction(mapped)(*args)
    assert len(found) == 3
    for value, reference in zip(found, expected, strict=True):
        assert value.shape == reference.shape
        np.testing.assert_array_equal(value, reference)


def test_a_row_given_for_all_columns_is_broadcast_as_casadi_does():
    rng = np.random.default_rng(5)
    mapped = _mapped_flow(5)
    x, w, lam = rng.normal(size=(2, 5)), rng.normal(size=(1, 5)), rng.normal(size=(2, 5))
    expected = [np.asarray(value) for value in mapped(x, w, np.array([[0.1]]), lam)]
    for step in (np.array([[0.1]]), 0.1):
        found = BufferedFunction(mapped)(x, w, step, lam)
        for value, reference in zip(found, expected, strict=True):
            np.testing.assert_array_equal(value, reference)


def test_each_call_returns_new_arrays_from_its_own_inputs():
    mapped = _mapped_flow(3)
    buffered = BufferedFunction(mapped)
    first = buffered(np.ones((2, 3)), np.ones((1, 3)), 0.1, np.ones((2, 3)))
    kept = [value.copy() for value in first]
    second = buffered(np.zeros((2, 3)), np.ones((1, 3)), 0.1, np.ones((2, 3)))
    for value, copy in zip(first, kept, strict=True):
        np.testing.assert_array_equal(value, copy)  # not overwritten by the second call
    np.testing.assert_array_equal(second[0], np.zeros((2, 3)))


def test_a_wrong_number_of_inputs_is_named():
    with pytest.raises(TypeError, match="takes 4 inputs, got 2"):
        BufferedFunction(_mapped_flow(3))(np.ones((2, 3)), np.ones((1, 3)))


def test_a_sparse_input_is_left_to_casadis_call():
    x = casadi.SX.sym("x", casadi.Sparsity.diag(3))
    f = casadi.Function("f", [x], [casadi.sum1(casadi.sum2(x)) * 2])
    buffered = BufferedFunction(f)
    (value,) = buffered(casadi.DM(np.diag([1.0, 2.0, 3.0])))
    assert value.item() == pytest.approx(12.0)
