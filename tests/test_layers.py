"""The package's layers, as the README's layout table and each ``__init__`` docstring give them: a module imports
only from its own layer and the layers below it, never upwards (lazy imports inside functions included)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "seqcvx"
README = (PACKAGE.parent / "README.md").read_text(encoding="utf-8")

#: The layers from the bottom up: each may import those before it.
LAYERS = ["errors", "problem", "evaluation", "transcription", "backends", "results", "iteration", "sweeps",
          "refinement", "models", "cli"]


def _rank(module: str) -> int:
    """The layer's place of ``seqcvx.<module>`` in :data:`LAYERS` (``"iteration.solve"``: iteration's); the package
    itself (``""``: its lazy public names and ``__version__``) is the command line's, the only layer that may
    import it."""
    return LAYERS.index(module.split(".")[0] if module else "cli")


def _imports(path: Path) -> list[tuple[int, str]]:
    """The ``seqcvx`` modules ``path`` imports, relative to the package (``"problem.problem"``), with their lines."""
    package = list(path.relative_to(PACKAGE).parts[:-1])  # the folder, for a module and an ``__init__`` alike
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            elif node.module and node.module.split(".")[0] == "seqcvx":
                target = node.module.removeprefix("seqcvx").lstrip(".")
            else:
                continue
            if node.module is None:  # ``from .. import x``: x a module of that package, or a name of the package
                found += [(node.lineno, ".".join(filter(None, [target, alias.name])) if
                           (PACKAGE.joinpath(*target.split("."), alias.name).is_dir() or
                            PACKAGE.joinpath(*target.split("."), alias.name + ".py").is_file()) else target)
                          for alias in node.names]
            else:
                found.append((node.lineno, target))
        elif isinstance(node, ast.Import):
            found += [(node.lineno, alias.name.removeprefix("seqcvx").lstrip("."))
                      for alias in node.names if alias.name.split(".")[0] == "seqcvx"]
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "import_module" and node.args \
                and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
            name = node.args[0].value
            if name.startswith("."):
                level = len(name) - len(name.lstrip("."))
                base = package[: len(package) - (level - 1)]
                name = ".".join(base + [name.lstrip(".")])
            found.append((node.lineno, name.removeprefix("seqcvx").lstrip(".")))
    return found


MODULES = sorted(p for p in PACKAGE.rglob("*.py")
                 if p.relative_to(PACKAGE).parts[0] not in ("__init__.py", "__main__.py"))


def test_every_module_lives_in_a_listed_layer():
    layers = {p.relative_to(PACKAGE).parts[0].removesuffix(".py") for p in MODULES}
    assert layers == set(LAYERS)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_imports_a_layer_above_its_own(path):
    own = LAYERS.index(path.relative_to(PACKAGE).parts[0].removesuffix(".py"))
    upward = [(line, target) for line, target in _imports(path) if _rank(target) > own]
    assert not upward, f"{path.relative_to(PACKAGE)} imports upwards: {upward}"


def test_the_check_sees_lazy_and_relative_imports():
    """The parser finds what it must: a lazy relative import two levels up, and importlib's relative name."""
    assert "" in {t for _, t in _imports(PACKAGE / "cli" / "main.py")}  # ``from .. import __version__``
    sources = {t for _, t in _imports(PACKAGE / "iteration" / "solve.py")}
    assert {"problem.problem", "results.result", "backends"} <= sources
    assert _rank("") == LAYERS.index("cli") and _rank("results.plots") == LAYERS.index("results")


def test_the_readme_layout_table_lists_every_module_of_every_layer():
    section = README[README.index("## Layout"):]
    rows = {name.removesuffix(".py"): text
            for name, text in re.findall(r"^\| `([\w.]+?)/?` \| (.*) \|$", section, re.M)}
    assert list(rows) == LAYERS
    for path in MODULES:
        layer, *rest = path.relative_to(PACKAGE).parts
        if rest and rest[-1] != "__init__.py":
            assert f"`{rest[-1]}`" in rows[layer.removesuffix(".py")], f"the layout table does not name {path.name}"
