"""Every public name of seqcvx has a numpydoc docstring that matches its signature.

Public names are those in the ``__all__`` of ``seqcvx`` and of every module below it
(found with :func:`pkgutil.walk_packages`, so new modules are covered without editing
this file), plus the public methods and properties of the public classes.  A module
without ``__all__`` fails: it has to say what it exports.  Names a module merely
re-exports are checked once, where they are defined.

The rules (:func:`docstring_problems`):

- modules, functions, methods, properties and classes have a docstring;
- a function or method with parameters (other than ``self``/``cls``) has a
  ``Parameters`` section listing each one as ``name : type`` (``*args`` and
  ``**options`` by their starred names, the type optional) and nothing else,
  each with a description below it (``problem : Problem`` alone says nothing);
- a parameter whose type is a set of choices (``{"variational", "magnus"}``)
  lists its default first;
- a function that returns something other than None (by its return annotation, else
  by a ``return value`` in its body) has a ``Returns`` section, a generator that yields
  values a ``Yields`` section;
- a class documents its constructor's parameters in a ``Parameters`` section of its own
  docstring or of ``__init__``'s; a dataclass lists every field, as ``name : type``, in
  an ``Attributes`` section instead, each described; an exception or an enum needs only its docstring;
- a constant (which cannot carry a docstring) has a ``#:`` comment on the line above
  its assignment, as Sphinx autodoc reads it.

Dunder methods (``__repr__``, ``__call__``, ...) are exempt; private names and private modules
(a leading underscore: ``seqcvx.__main__`` would run the command line on import) are not checked.
"""

from __future__ import annotations

import ast
import dataclasses
import enum
import functools
import importlib
import inspect
import itertools
import pkgutil
import re
import textwrap
from collections.abc import Iterator
from types import ModuleType

import pytest

import seqcvx


@dataclasses.dataclass(frozen=True)
class _Constant:
    """A name of a module's ``__all__`` that is data (or missing), not a function or class."""

    module: ModuleType
    name: str


def _modules() -> list[ModuleType]:
    """seqcvx and its public modules; private ones (``seqcvx.__main__`` runs the command line) are not imported."""
    names = [info.name for info in pkgutil.walk_packages(seqcvx.__path__, "seqcvx.")]
    return [seqcvx] + [importlib.import_module(name) for name in sorted(names)
                       if not name.rsplit(".", 1)[-1].startswith("_")]


@functools.cache
def _assigned_names(module: ModuleType) -> dict[str, int]:
    """Top-level names a module assigns (not imports), with the line number of the assignment."""
    tree = ast.parse(inspect.getsource(module))
    lines = {}
    for node in tree.body:
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, ast.AnnAssign):
            targets = [node.target]
        else:
            continue
        for target in targets:
            for name in ast.walk(target):
                if isinstance(name, ast.Name):
                    lines[name.id] = node.lineno
    return lines


def _public_names() -> dict[str, object]:
    """Qualified name -> object for every public name (modules, constants, functions, classes, members)."""
    found: dict[str, object] = {}
    for module in _modules():
        found[module.__name__] = module
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name, None)
            if inspect.isclass(obj) or inspect.isfunction(obj):
                found.setdefault(f"{obj.__module__}.{obj.__qualname__}", obj)
                if inspect.isclass(obj):
                    for member, value in vars(obj).items():
                        if not member.startswith("_") and (isinstance(value, property) or _function(value)):
                            found.setdefault(f"{obj.__module__}.{obj.__qualname__}.{member}", value)
            elif obj is None or name in _assigned_names(module):
                found[f"{module.__name__}.{name}"] = _Constant(module, name)
    return found


def _function(value: object) -> object | None:
    """The function behind a class attribute (plain, static or class method), else None."""
    if isinstance(value, (staticmethod, classmethod)):
        return value.__func__
    return value if inspect.isfunction(value) else None


def _is_title(line: str, underline: str) -> bool:
    """Whether ``line`` is a numpydoc section title: ``underline`` is a row of as many dashes."""
    dashes = underline.strip()
    return bool(line.strip() and re.fullmatch(r"-{3,}", dashes) and len(dashes) == len(line.strip()))


def _sections(doc: str) -> dict[str, list[str]]:
    """Numpydoc sections of a docstring: title -> the entry lines (those not indented)."""
    lines = textwrap.dedent("\n".join(doc.expandtabs().splitlines()[1:])).splitlines()
    sections: dict[str, list[str]] = {}
    current = None
    for line, underline in itertools.pairwise([*lines, ""]):
        if _is_title(line, underline):
            current = sections.setdefault(line.strip(), [])
        elif current is not None and line.strip() and not line[0].isspace() and not re.fullmatch(r"-+", line):
            current.append(line.rstrip())
    return sections


def _entries(lines: list[str]) -> tuple[set[str], list[str]]:
    """Names listed in a Parameters/Attributes section, and the entries lacking ``name : type``."""
    names, untyped = set(), []
    for line in lines:
        head, colon, kind = line.partition(" : ")
        listed = {name.strip() for name in head.split(",")}
        names |= listed
        if not (colon and kind.strip()) and not all(name.startswith("*") for name in listed):
            untyped.append(line)
    return names, untyped


def _entries_with_descriptions(doc: str, section: str) -> list[tuple[str, list[str]]]:
    """Each entry line of a numpydoc section with the indented description lines below it."""
    lines = textwrap.dedent("\n".join(doc.expandtabs().splitlines()[1:])).splitlines()
    entries: list[tuple[str, list[str]]] = []
    current = None
    for line, underline in itertools.pairwise([*lines, ""]):
        if _is_title(line, underline):
            current = line.strip()
        elif current == section and line.strip() and not re.fullmatch(r"-+", line.strip()):
            if not line[0].isspace():
                entries.append((line, []))
            elif entries:
                entries[-1][1].append(line)
    return entries


def _undescribed(doc: str, section: str) -> list[str]:
    """The names of the entries of a Parameters/Attributes section that have no description."""
    return [line.partition(" : ")[0].strip() for line, description in _entries_with_descriptions(doc, section)
            if not description]


def _choices_problems(doc: str, func: object) -> list[str]:
    """A ``{"a", "b"}`` type must list the parameter's default first."""
    problems = []
    defaults = {p.name: p.default for p in inspect.signature(func).parameters.values()}
    for line in _sections(doc).get("Parameters", []):
        head, _, kind = line.partition(" : ")
        choices = re.findall(r'"([^"]*)"', kind) if kind.strip().startswith("{") else []
        for name in (name.strip() for name in head.split(",")):
            default = defaults.get(name)
            if choices and isinstance(default, str) and choices[0] != default:
                problems.append(f"'Parameters' entry {name!r} lists {choices[0]!r} first, not its default {default!r}")
    return problems


def _parameter_names(func: object) -> list[str]:
    """Parameter names of ``func`` as its docstring must list them: ``*args``, ``**options``, no self or cls."""
    stars = {inspect.Parameter.VAR_POSITIONAL: "*", inspect.Parameter.VAR_KEYWORD: "**"}
    names = [stars.get(p.kind, "") + p.name for p in inspect.signature(func).parameters.values()]
    return names[1:] if names[:1] in (["self"], ["cls"]) else names


def _body_nodes(func: object):
    """AST nodes of a function's body, not descending into nested functions, lambdas or classes."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(func))).body[0]
    stack = list(tree.body)
    while stack:
        node = stack.pop()
        yield node
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            stack.extend(ast.iter_child_nodes(node))


def _output_section(func: object) -> str | None:
    """"Returns", "Yields" or None: the section a function's docstring needs for what it gives back."""
    func = inspect.unwrap(func)
    annotation = inspect.signature(func).return_annotation
    generator = inspect.isgeneratorfunction(func)
    if annotation is not inspect.Signature.empty:
        text = annotation if isinstance(annotation, str) else inspect.formatannotation(annotation)
        if generator:  # Iterator[None] (a context manager's generator, say) gives nothing back
            text = re.sub(r"^(?:\w+\.)*(?:Iterator|Generator|Iterable)\[\s*([^,\]]+).*\]$", r"\1", text)
        gives = text.strip() != "None"
    else:
        kind = (ast.Yield, ast.YieldFrom) if generator else (ast.Return,)
        gives = any(isinstance(node, kind) and node.value is not None for node in _body_nodes(func))
    return ("Yields" if generator else "Returns") if gives else None


def _signature_problems(doc: str, func: object) -> list[str]:
    """What a function's docstring lacks for its parameters and its return value."""
    problems = []
    sections = _sections(doc)
    expected = _parameter_names(func)
    documented, untyped = _entries(sections.get("Parameters", []))
    if expected and "Parameters" not in sections:
        problems.append(f"no 'Parameters' section (parameters: {', '.join(expected)})")
    elif missing := [name for name in expected if name not in documented]:
        problems.append(f"'Parameters' does not list {', '.join(missing)}")
    if unknown := sorted(documented - set(expected)):
        problems.append(f"'Parameters' lists {', '.join(unknown)}, which the signature does not have")
    problems += [f"'Parameters' entry {line!r} is not 'name : type'" for line in untyped]
    problems += [f"'Parameters' entry {name!r} has no description" for name in _undescribed(doc, "Parameters")]
    problems += _choices_problems(doc, func)
    section = _output_section(func)
    if section and section not in sections:
        problems.append(f"no '{section}' section")
    return problems


def _class_problems(cls: type) -> list[str]:
    """What a class's docstring lacks: its dataclass fields, or its constructor's parameters."""
    doc = cls.__doc__
    if issubclass(cls, BaseException) or issubclass(cls, enum.Enum):
        return []
    if dataclasses.is_dataclass(cls):
        documented, untyped = _entries(_sections(doc).get("Attributes", []))
        missing = [field.name for field in dataclasses.fields(cls) if field.name not in documented]
        problems = [f"'Attributes' does not list the field(s) {', '.join(missing)}"] if missing else []
        problems += [f"'Attributes' entry {name!r} has no description" for name in _undescribed(doc, "Attributes")]
        return problems + [f"'Attributes' entry {line!r} is not 'name : type'" for line in untyped]
    init = vars(cls).get("__init__")
    if init is None:
        return []
    init_doc = init.__doc__ or ""
    owner = doc if "Parameters" in _sections(doc) or "Parameters" not in _sections(init_doc) else init_doc
    return _signature_problems(owner, init)


def docstring_problems(obj: object) -> list[str]:
    """Everything wrong with the documentation of one public name (empty if nothing)."""
    if isinstance(obj, _Constant):
        line = _assigned_names(obj.module).get(obj.name)
        if line is None:
            return [f"listed in {obj.module.__name__}.__all__ but not defined there"]
        above = inspect.getsource(obj.module).splitlines()[line - 2] if line > 1 else ""
        return [] if above.strip().startswith("#:") else ["no '#:' comment on the line above its assignment"]
    target = obj.fget if isinstance(obj, property) else _function(obj) or obj
    doc = target.__doc__
    generated = dataclasses.is_dataclass(obj) and doc is not None and doc.startswith(f"{obj.__name__}(")
    if not doc or not doc.strip() or generated:
        return ["no docstring"]
    if inspect.isclass(obj):
        return _class_problems(obj)
    if isinstance(obj, property) or inspect.ismodule(obj):
        return []
    return _signature_problems(doc, target)


PUBLIC = _public_names()


def test_public_names_are_found():
    """The walk reaches the package, the models subpackage and the names re-exported by seqcvx."""
    assert {"seqcvx", "seqcvx.models", "seqcvx.models.car", "seqcvx.problem.problem.Problem.f",
            "seqcvx.iteration.solve.solve", "seqcvx.results.result.Status.message"} <= set(PUBLIC)
    objects = [obj for obj in PUBLIC.values() if not isinstance(obj, _Constant)]
    assert all(any(getattr(seqcvx, name) is obj for obj in objects) for name in seqcvx.__all__)


@pytest.mark.parametrize("module", _modules(), ids=lambda module: module.__name__)
def test_module_declares_all(module):
    assert isinstance(getattr(module, "__all__", None), list), f"{module.__name__} has no __all__ list"


@pytest.mark.parametrize("qualified", sorted(PUBLIC))
def test_docstring(qualified):
    problems = docstring_problems(PUBLIC[qualified])
    assert not problems, f"{qualified}:\n  " + "\n  ".join(problems)


def _untyped(a, *args, **options):
    """Summary.

    Parameters
    ----------
    a
        Without a type.
    args : int
        Without its star.
    """
    return a


def _documented(a: int, **options: object) -> int:
    """Summary.

    Parameters
    ----------
    a : int
        A number.
    **options
        Ignored.

    Returns
    -------
    int
    """
    return a


def _counts(n: int) -> Iterator[int]:
    """Count to ``n``.

    Parameters
    ----------
    n : int
        How far.
    """
    yield from range(n)


class _Sized:
    """Summary only."""

    def __init__(self, size: int) -> None:
        self.size = size


@dataclasses.dataclass
class _Record:
    """Summary.

    Attributes
    ----------
    x : float
        A number.
    """

    x: float
    y: float


@dataclasses.dataclass
class _Terse:
    """Summary.

    Attributes
    ----------
    x : float
        A number.
    y : float
    """

    x: float
    y: float


def _undescribed_and_out_of_order(problem: object, method: str = "fast") -> None:
    """Summary.

    Parameters
    ----------
    problem : Problem
    method : {"slow", "fast"}
        The second choice is the default but comes last.
    """


@dataclasses.dataclass
class _Bare:
    x: float


@pytest.mark.parametrize(("obj", "expected"), [
    (_untyped, ["'Parameters' does not list *args, **options",
                "'Parameters' lists args, which the signature does not have",
                "'Parameters' entry 'a' is not 'name : type'", "no 'Returns' section"]),
    (_documented, []),
    (_counts, ["no 'Yields' section"]),
    (_Sized, ["no 'Parameters' section (parameters: size)"]),
    (_Record, ["'Attributes' does not list the field(s) y"]),
    (_Terse, ["'Attributes' entry 'y' has no description"]),
    (_undescribed_and_out_of_order, ["'Parameters' entry 'problem' has no description",
                                     "'Parameters' entry 'method' lists 'slow' first, not its default 'fast'"]),
    (_Bare, ["no docstring"]),
], ids=lambda value: getattr(value, "__name__", ""))
def test_checker_flags_what_is_missing(obj, expected):
    assert docstring_problems(obj) == expected
