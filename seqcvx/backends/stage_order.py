"""A column order that lays a program's KKT matrix out stage by stage, its coupling columns last (an arrow).

A transcription's program couples each node's variables with its neighbours' only, through the dynamics,
the curvature blocks and the rows inside an interval; a free final time or a design parameter, one column in
every interval's rows, couples them all.  PIQP's ``sparse_multistage`` KKT solver factorises such a matrix
block by block with dense kernels (BLASFEO), which on large dense blocks is far faster than its general
sparse LDLᵀ (a 40-state chain's program: 155 ms against 30 ms a solve), but it reads the stages off the
column order.  :func:`stage_order` finds one without knowing the layout: the reverse Cuthill-McKee order of
the pattern of ``P + Pᵀ + |A|ᵀ|A|`` (:func:`kkt_pattern`) without its coupling columns (those far denser than
the median column), which follow last; :func:`median_reach` measures how wide the stages' blocks are (the
back-end's choice of solver, at the cost of one sparse product); :func:`permuted_columns` and
:func:`permuted_upper` apply an order to the program's matrices, keeping where each entry's value comes from.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["kkt_pattern", "median_reach", "stage_order", "permuted_columns", "permuted_upper", "COUPLING_DENSITY",
           "COUPLING_MINIMUM"]

#: A column of the KKT pattern with more than this many times the median column's entries couples the stages ...
COUPLING_DENSITY = 4.0
#: ... and more than this many.
COUPLING_MINIMUM = 40


def kkt_pattern(P: sp.csc_array, A: sp.csc_array) -> sp.csc_matrix:
    """The pattern of the program's KKT matrix with its constraints eliminated, ``P + Pᵀ + |A|ᵀ|A|`` (ones).

    Parameters
    ----------
    P : scipy.sparse.csc_array, shape (n, n)
        The quadratic cost's upper triangle (its pattern is used).
    A : scipy.sparse.csc_array, shape (m, n)
        The constraints' matrix (its pattern is used).

    Returns
    -------
    scipy.sparse.csc_matrix, shape (n, n)
    """
    P = sp.csc_matrix(P, copy=True)
    A = sp.csc_matrix(A, copy=True)
    P.data[:], A.data[:] = 1.0, 1.0
    pattern = sp.csc_matrix(P + P.T + A.T @ A)
    pattern.data[:] = 1.0
    return pattern


def median_reach(P: sp.csc_array, A: sp.csc_array) -> float:
    """The median over the columns of their *reach*: the entries of the rows of ``A`` a column appears in, plus its
    entries in ``P + Pᵀ`` (an upper bound on its entries in :func:`kkt_pattern`, by one sparse product).

    It grows with the width of a stage's dense block and the rows each variable is in: 36 on the car (5 variables a
    stage), 9 to 81 on most of the test set's other programs (quadrotor_ocp's exact one 169, the two-burn orbit
    raise's 502), 144 to 1764 on chains of 5 to 20 masses (11 to 41 variables a stage).

    Parameters
    ----------
    P : scipy.sparse.csc_array, shape (n, n)
        The program's ``P`` (an upper triangle), as :func:`kkt_pattern` takes it.
    A : scipy.sparse.csc_array, shape (m, n)
        The program's ``A``, likewise.

    Returns
    -------
    float
        The median reach.
    """
    ones = sp.csc_matrix((np.ones(A.indices.size), A.indices, A.indptr), shape=A.shape)
    row_lengths = np.bincount(A.indices, minlength=A.shape[0]).astype(float)
    P = sp.csc_matrix(P)
    reach = ones.T @ row_lengths + np.diff(P.indptr) + np.bincount(P.indices, minlength=P.shape[0])
    return float(np.median(reach))


def stage_order(pattern: sp.csc_matrix) -> np.ndarray:
    """A permutation of the columns that makes the KKT pattern block-banded, the coupling columns last.

    Parameters
    ----------
    pattern : scipy.sparse.csc_matrix, shape (n, n)
        A :func:`kkt_pattern`.

    Returns
    -------
    ndarray of int, shape (n,)
        The old column of each new column.
    """
    from scipy.sparse.csgraph import reverse_cuthill_mckee  # (only where the multistage solver is chosen: 8 ms)

    count = np.diff(pattern.indptr)
    coupling = count > max(COUPLING_DENSITY * float(np.median(count)), COUPLING_MINIMUM)
    rest = np.flatnonzero(~coupling)
    within = sp.csr_matrix(pattern[rest][:, rest])
    return np.concatenate([rest[np.asarray(reverse_cuthill_mckee(within, symmetric_mode=True))],
                           np.flatnonzero(coupling)]).astype(int)


def permuted_columns(matrix: sp.csc_matrix, order: np.ndarray) -> tuple[sp.csc_matrix, np.ndarray]:
    """``matrix[:, order]`` and, for each of its entries, the position in ``matrix.data`` it comes from.

    Parameters
    ----------
    matrix : scipy.sparse.csc_matrix, shape (m, n)
        Any matrix in compressed columns.
    order : ndarray of int, shape (n,)
        The old column of each new column.

    Returns
    -------
    permuted : scipy.sparse.csc_matrix, shape (m, n)
    positions : ndarray of int, shape (nnz,)
    """
    tags = sp.csc_matrix((np.arange(1, matrix.nnz + 1, dtype=float), matrix.indices, matrix.indptr),
                         shape=matrix.shape)[:, order]
    return _untagged(tags, matrix.data)


def permuted_upper(upper: sp.csc_matrix, order: np.ndarray) -> tuple[sp.csc_matrix, np.ndarray]:
    """The upper triangle of the symmetric matrix ``upper`` describes, its rows and columns in ``order``, and for
    each of its entries the position in ``upper.data`` it comes from.

    Parameters
    ----------
    upper : scipy.sparse.csc_matrix, shape (n, n)
        An upper triangle.
    order : ndarray of int, shape (n,)
        The old index of each new one.

    Returns
    -------
    permuted : scipy.sparse.csc_matrix, shape (n, n)
    positions : ndarray of int, shape (nnz,)
    """
    inverse = np.empty_like(order)
    inverse[order] = np.arange(order.size)
    coo = sp.coo_matrix(upper)
    rows, columns = inverse[coo.row], inverse[coo.col]
    first, second = np.minimum(rows, columns), np.maximum(rows, columns)
    # (COO entries follow the CSC data's order, so the tags are positions in upper.data)
    tags = sp.csc_matrix((np.arange(1, coo.nnz + 1, dtype=float), (first, second)), shape=upper.shape)
    return _untagged(tags, upper.data)


def _untagged(tags: sp.csc_matrix, data: np.ndarray) -> tuple[sp.csc_matrix, np.ndarray]:
    """``tags`` (each entry 1 + the position of its value in ``data``) with the values instead, its indices sorted,
    and those positions."""
    tags.sort_indices()
    positions = tags.data.astype(int) - 1
    return sp.csc_matrix((data[positions], tags.indices, tags.indptr), shape=tags.shape), positions
