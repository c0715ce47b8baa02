"""CasADi functions evaluated on numpy buffers of their own, without CasADi's argument conversion.

Calling a ``casadi.Function`` on numpy arrays converts every input to a ``DM`` and every output back: on the
small batches of one iteration that costs far more than the evaluation itself (the Riccati recursion's compiled
kernel at N = 100: 0.45 ms a call, 0.034 ms of it the recursion; the car's flows and Hessians likewise).
:class:`BufferedFunction` binds a ``casadi.FunctionBuffer`` (``Function.buffer()``) to numpy arrays it owns,
copies the inputs into them (broadcast to the inputs' shapes, as CasADi's own call broadcasts a row given for
all of a map's columns), evaluates, and returns the outputs as dense arrays of the outputs' shapes (a sparse
output, a Hessian's structural zeros, scattered into zeros).  Where CasADi has no ``buffer`` (before 3.6) or an
input is not dense, it calls the function as before.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["BufferedFunction"]


class BufferedFunction:
    """``function(*inputs)`` evaluated on buffers bound once.

    Parameters
    ----------
    function : casadi.Function
        The function (dense inputs for the buffered path).

    Attributes
    ----------
    function : casadi.Function
        The function evaluated.
    """

    def __init__(self, function: Any) -> None:
        self.function = function
        self._inputs = [function.size_in(i) for i in range(function.n_in())]
        self._outputs = [function.size_out(i) for i in range(function.n_out())]
        dense = all(function.sparsity_in(i).is_dense() for i in range(function.n_in()))
        self._buffer: Any = None
        if dense and hasattr(function, "buffer"):
            self._buffer, self._evaluate = function.buffer()
            self._in = [np.zeros(rows * cols) for rows, cols in self._inputs]
            self._out = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
            for i, values in enumerate(self._in):
                self._buffer.set_arg(i, memoryview(values))
            for i, values in enumerate(self._out):
                self._buffer.set_res(i, memoryview(values))
            # Where each output's nonzeros go in its dense array (None: dense already).
            self._scatter = []
            for i in range(function.n_out()):
                sparsity = function.sparsity_out(i)
                self._scatter.append(None if sparsity.is_dense() else
                                     tuple(np.asarray(index, dtype=np.intp) for index in sparsity.get_triplet()))

    def __call__(self, *inputs: Any) -> list[np.ndarray]:
        """The outputs at ``inputs``.

        Parameters
        ----------
        *inputs : array_like
            One per input of the function, each of its shape or broadcastable to it.

        Returns
        -------
        list of ndarray
            The outputs, dense, of the outputs' shapes (new arrays).
        """
        if self._buffer is None:
            return [np.asarray(output) for output in self._as_list(self.function(*inputs))]
        if len(inputs) != len(self._in):
            raise TypeError(f"{self.function.name()!r} takes {len(self._in)} inputs, got {len(inputs)}.")
        for values, (rows, cols), given in zip(self._in, self._inputs, inputs, strict=True):
            np.copyto(values.reshape((rows, cols), order="F"), np.asarray(given, dtype=float))
        self._evaluate()
        if self._buffer.ret():
            raise RuntimeError(f"CasADi's evaluation of {self.function.name()!r} failed "
                               f"(return code {self._buffer.ret()})")
        results = []
        for values, (rows, cols), scatter in zip(self._out, self._outputs, self._scatter, strict=True):
            if scatter is None:
                results.append(values.reshape((rows, cols), order="F").copy())
            else:
                dense = np.zeros((rows, cols))
                dense[scatter[0], scatter[1]] = values
                results.append(dense)
        return results

    @staticmethod
    def _as_list(outputs: Any) -> list[Any]:
        """CasADi's outputs as a list (a single output comes alone)."""
        return list(outputs) if isinstance(outputs, (list, tuple)) else [outputs]
