"""What ``seqcvx solve TARGET`` solves: the function TARGET names, called with the ``--set`` values, and the
check of what it returned.

TARGET is one of

``FILE.py``
    A Python file: its function ``problem`` or, when it has none, the one function it defines (imported
    functions do not count); with none or several, an error lists them.
``FILE.py:FUNCTION``
    The function ``FUNCTION`` of that file.
``MODULE:FUNCTION``
    The function of an importable module (``mypackage.problems:glider``), looked up from the current
    directory first, as ``python -m`` does.
``NAME``
    A ready-made problem of :data:`seqcvx.models.catalogue.CATALOGUE` (``robot_arm``; ``seqcvx list``).

A file is run as a script's module is: its directory goes first on ``sys.path``, so that it imports its
neighbours.  What the function returns must be a :class:`~seqcvx.Problem` (:data:`PROBLEM_TYPES`).
"""

from __future__ import annotations

import ast
import importlib
import importlib.util
import inspect
import os
import sys
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..models.catalogue import CATALOGUE
from ..problem.problem import Problem
from .running import INPUT_ERRORS

__all__ = ["PROBLEM_TYPES", "LoadError", "find_function", "parse_settings", "build_problem"]

#: What a problem function may return: the kinds :func:`~seqcvx.solve` takes (Phases, once they exist, go here).
PROBLEM_TYPES: tuple[type, ...] = (Problem,)


class LoadError(ValueError):
    """TARGET or a ``--set`` value names no function, or the function cannot be loaded, called or
    returns something other than a problem; the message says which and why."""


def _where(exc: BaseException, path: Path) -> str:
    """`` (FILE, line N)``: the last line of ``path`` in ``exc``'s traceback, or nothing."""
    if isinstance(exc, SyntaxError) and exc.lineno is not None:
        return ""  # its message says where already
    lines = [frame.lineno for frame in traceback.extract_tb(exc.__traceback__)
             if Path(frame.filename).resolve() == path.resolve()]
    return f" ({path}, line {lines[-1]})" if lines else ""


def _run_file(path: Path) -> Any:
    """The module of the Python file ``path``, run with its directory first on ``sys.path``."""
    if not path.is_file():
        raise LoadError(f"no such file: '{path}'")
    name = f"seqcvx_problem_file_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise LoadError(f"cannot load '{path}': not a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses and pickling look a class's module up there
    sys.path.insert(0, str(path.resolve().parent))
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[name]
        raise LoadError(f"cannot load '{path}': {type(exc).__name__}: {exc}{_where(exc, path)}") from exc
    return module


def _import(module_name: str) -> Any:
    """The module ``module_name``, imported with the current directory first on ``sys.path``."""
    sys.path.insert(0, os.getcwd())
    try:
        return importlib.import_module(module_name)
    except Exception as exc:
        raise LoadError(f"cannot import module '{module_name}': {type(exc).__name__}: {exc}") from exc
    finally:
        sys.path.remove(os.getcwd())


def _functions(module: Any) -> list[str]:
    """The public functions ``module`` defines itself (not those it imports), in the order of definition."""
    return [name for name, value in vars(module).items()
            if inspect.isfunction(value) and value.__module__ == module.__name__ and not name.startswith("_")]


def _attribute(module: Any, name: str, where: str) -> Callable[..., Any]:
    """The function ``name`` of ``module``; an error listing the module's functions otherwise."""
    function = getattr(module, name, None)
    if not callable(function):
        found = ", ".join(_functions(module)) or "none"
        raise LoadError(f"{where} has no function '{name}' (its functions: {found})")
    return function


def find_function(target: str) -> tuple[Callable[..., Any], str]:
    """The function ``seqcvx solve TARGET`` calls (see the module's docstring for the forms of TARGET).

    Parameters
    ----------
    target : str
        ``FILE.py``, ``FILE.py:FUNCTION``, ``MODULE:FUNCTION`` or the name of a ready-made problem.

    Returns
    -------
    function : callable
        The function.
    label : str
        How messages name it: ``"problem() of my_problem.py"``, ``"seqcvx.models.robot_arm()"``.

    Raises
    ------
    LoadError
        If TARGET names no function, or its file or module cannot be loaded (the message says why).
    """
    where, _, name = target.rpartition(":")
    if where and name.isidentifier():
        if where.endswith(".py") or os.sep in where or "/" in where:
            return _attribute(_run_file(Path(where)), name, f"'{where}'"), f"{name}() of {where}"
        return _attribute(_import(where), name, f"module '{where}'"), f"{where}.{name}()"
    if target.endswith(".py") or Path(target).is_file():
        module = _run_file(Path(target))
        if callable(getattr(module, "problem", None)):
            return module.problem, f"problem() of {target}"
        functions = _functions(module)
        if len(functions) == 1:
            return getattr(module, functions[0]), f"{functions[0]}() of {target}"
        found = f"its functions: {', '.join(functions)}" if functions else "it defines none"
        raise LoadError(f"'{target}' has no function 'problem' and not exactly one function ({found}); "
                        f"name the function that returns the problem: {target}:FUNCTION")
    if target in CATALOGUE:
        return CATALOGUE[target].builder(), f"seqcvx.models.{target}()"
    raise LoadError(f"'{target}' is not a Python file, FILE.py:FUNCTION, MODULE:FUNCTION or a ready-made problem "
                    f"({', '.join(CATALOGUE)}; see seqcvx list)")


def parse_settings(texts: Sequence[str]) -> dict[str, Any]:
    """The keyword arguments of ``--set NAME=VALUE`` options.

    Parameters
    ----------
    texts : sequence of str
        The ``NAME=VALUE`` texts, in order (a later one for the same name wins).

    Returns
    -------
    dict
        NAME -> VALUE, the value read as a Python literal (``50``, ``0.5``, ``(1, 2)``, ``True``, ``None``,
        ``'text'``) and otherwise kept as the text itself (``--set method=fast``).

    Raises
    ------
    LoadError
        If a text has no ``=`` or its NAME is not an identifier.
    """
    settings = {}
    for text in texts:
        name, equals, value = text.partition("=")
        name = name.strip()
        if not equals or not name.isidentifier():
            raise LoadError(f"argument --set: expected NAME=VALUE with NAME a Python identifier, got {text!r}")
        try:
            settings[name] = ast.literal_eval(value.strip())
        except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
            settings[name] = value
    return settings


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def build_problem(function: Callable[..., Any], label: str, settings: dict[str, Any]) -> Any:
    """Call the problem function with the ``--set`` values and check what it returned.

    Parameters
    ----------
    function : callable
        The function :func:`find_function` found.
    label : str
        How messages name it.
    settings : dict
        Its keyword arguments (:func:`parse_settings`).

    Returns
    -------
    Problem
        What the function returned.

    Raises
    ------
    LoadError
        If a setting names no parameter of the function or a parameter without a default is not set
        (the message gives its parameters), or the call raises an error that is not the library's
        rejection of the problem, or the function returns something other than a problem.
    """
    try:
        signature = inspect.signature(function)
    except (TypeError, ValueError):
        signature = None
    if signature is not None:
        accepted = {name for name, parameter in signature.parameters.items()
                    if parameter.kind in (parameter.POSITIONAL_OR_KEYWORD, parameter.KEYWORD_ONLY)}
        takes_any = any(parameter.kind is parameter.VAR_KEYWORD for parameter in signature.parameters.values())
        unknown = [name for name in settings if name not in accepted and not takes_any]
        bare = signature.replace(parameters=[parameter.replace(annotation=parameter.empty)
                                             for parameter in signature.parameters.values()],
                                 return_annotation=signature.empty)
        parameters = str(bare)[1:-1] or "none"
        if unknown:
            raise LoadError(f"argument --set: {label} has no parameter {', '.join(map(repr, unknown))}; "
                            f"its parameters: {parameters}")
        try:
            signature.bind(**settings)
        except TypeError as exc:
            raise LoadError(f"argument --set: {label}: {exc}; its parameters: {parameters}") from None
    try:
        value = function(**settings)
    except INPUT_ERRORS:
        raise
    except Exception as exc:
        raise LoadError(f"{label} raised {type(exc).__name__}: {exc}") from exc
    if not isinstance(value, PROBLEM_TYPES):
        kinds = " or ".join(f"seqcvx.{kind.__name__}" for kind in PROBLEM_TYPES)
        raise LoadError(f"{label} returned {type(value).__name__} {_short(value)}, not a {kinds}")
    return value
