"""The user's objective as a quadratic in the node variables alone (``ConicForm.node_quadratic``): cvxpy's
auxiliary variables of ``sum_squares`` eliminated, checked against the quadratic written out by hand."""

from __future__ import annotations

import cvxpy as cp
import numpy as np

import seqcvx
from seqcvx.iteration.user_program import UserProgram

N = 4


def _form(objective):
    problem = seqcvx.Problem(lambda x, u: u, [0.0], n_u=1, horizon=1.0, N=N, substeps=2, objective=objective,
                             x_scale=[2.0], u_scale=[0.5])
    form = UserProgram(problem).form
    x_cols, u_cols = form.columns["X"] + np.arange(N + 1), form.columns["U"] + np.arange(N)
    original = np.zeros(form.width, dtype=bool)
    original[x_cols] = original[u_cols] = True
    return form, original, x_cols, u_cols


def test_sum_squares_become_the_quadratic_of_the_scaled_node_variables():
    # U = 0.5 u and X = 2 x (scaled): |U|^2 + 3 |X - 1|^2 = 0.25 u^2 + 12 x^2 - 12 x + 3 per node.
    form, original, x_cols, u_cols = _form(lambda X, U: cp.sum_squares(U) + 3 * cp.sum_squares(X[:, 0] - 1.0))
    P, linear = form.node_quadratic(original)
    P = P.toarray()
    expected = np.zeros(form.width)
    expected[x_cols], expected[u_cols] = 24.0, 0.5
    np.testing.assert_allclose(P, np.diag(expected), atol=1e-12)
    np.testing.assert_allclose(linear[x_cols] + form.q[x_cols], -12.0, rtol=1e-12)
    np.testing.assert_allclose(linear[u_cols] + form.q[u_cols], 0.0, atol=1e-12)


def test_a_coupled_sum_of_squares_keeps_its_cross_terms():
    # (U_k - U_{k+1})^2 = 0.25 (u_k - u_{k+1})^2: the second-difference matrix times 0.5.
    form, original, _, u_cols = _form(lambda X, U: cp.sum_squares(U[1:] - U[:-1]))
    P = form.node_quadratic(original)[0].toarray()[np.ix_(u_cols, u_cols)]
    D = np.diff(np.eye(N), axis=0)
    np.testing.assert_allclose(P, 0.5 * D.T @ D, atol=1e-12)
