"""The choice of evaluation engine: CasADi's generated derivatives where the problem traces, numpy otherwise.

Both engines evaluate the same Runge-Kutta flow and its exact first derivatives; only the CasADi engine
(:mod:`seqcvx.evaluation.casadi_flow`) gives exact second derivatives, so with it the curvature of the
Lagrangian costs one evaluation instead of ``n_x + n_w`` more flows.  :func:`engine_for` settles the
``engine`` option of :func:`~seqcvx.solve`:

``"auto"`` (the default)
    CasADi where the problem's functions trace into its expressions, else numpy with a note saying why.
``"casadi"``
    CasADi; a problem that does not trace raises :class:`~seqcvx.TracingError`.
``"numpy"``
    numpy (:mod:`seqcvx.evaluation.numpy_flow`), the user's Jacobians or complex step at every stage.
"""

from __future__ import annotations

from typing import Any, Literal

from ..errors import ProblemDefinitionError, TracingError
from .casadi_flow import CasadiEngine
from .numpy_flow import NumpyEngine

__all__ = ["ENGINES", "EngineChoice", "check_engine", "engine_for"]

#: The accepted values of ``engine``.
ENGINES = ("auto", "casadi", "numpy")
#: The type of an ``engine`` option.
EngineChoice = Literal["auto", "casadi", "numpy"]


def check_engine(choice: Any) -> None:
    """Raise unless ``choice`` is one of :data:`ENGINES` (the ``engine`` option of ``solve`` and ``simulate``).

    Parameters
    ----------
    choice : str
        The option's value.

    Raises
    ------
    ProblemDefinitionError
        If it is not one of :data:`ENGINES` (a ``ValueError``).
    """
    if choice not in ENGINES:
        raise ProblemDefinitionError(f"'engine' must be one of {ENGINES}, got {choice!r}.")


def engine_for(problem: Any, choice: EngineChoice = "auto") -> CasadiEngine | NumpyEngine:
    """The engine that evaluates ``problem``'s flows under the option ``choice``.

    Parameters
    ----------
    problem : Problem
        The problem (traced for CasADi, once per dynamics, sizes and substeps).
    choice : {"auto", "casadi", "numpy"}
        See the module docstring.

    Returns
    -------
    CasadiEngine or NumpyEngine
        A numpy engine that stands in for CasADi carries the reason in its ``note``.

    Raises
    ------
    ProblemDefinitionError
        If ``choice`` is not one of :data:`ENGINES` (a ``ValueError``).
    TracingError
        With ``choice="casadi"``, if the problem's functions do not trace.
    """
    check_engine(choice)
    if choice == "numpy":
        return NumpyEngine()
    try:
        return CasadiEngine.for_problem(problem)
    except TracingError as exc:
        if choice == "casadi":
            exc.add_note("seqcvx: engine='casadi' needs dynamics that trace (see the README's 'Dynamics that "
                         "trace'); engine='auto' or 'numpy' evaluates them with numpy")
            raise
        return NumpyEngine(note=f"evaluated with numpy: {exc} (see the README's 'Dynamics that trace')")
