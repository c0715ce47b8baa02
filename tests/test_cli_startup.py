"""The command line starts without the heavy libraries: ``seqcvx --help`` and ``seqcvx list`` import neither
cvxpy nor matplotlib (nor NumPy, SciPy or Dask), and ``import seqcvx`` loads its public names on first use."""

from __future__ import annotations

import subprocess
import sys

import pytest

import seqcvx
import seqcvx.models

HEAVY = ("cvxpy", "matplotlib", "numpy", "scipy", "dask")


def _imported_after(code: str) -> dict[str, bool]:
    """Run ``code`` in a fresh interpreter; which of :data:`HEAVY` it imported."""
    script = f"import sys\n{code}\nprint(','.join(name for name in {HEAVY!r} if name in sys.modules))"
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    loaded = run.stdout.strip().splitlines()[-1] if run.stdout.strip() else ""
    return {name: name in loaded.split(",") for name in HEAVY}


@pytest.mark.parametrize("argv", [["--help"], ["list"], ["--version"]])
def test_help_and_list_import_no_heavy_library(argv):
    code = ("from seqcvx.cli.main import main\n"
            f"try:\n    main({argv!r})\nexcept SystemExit as exit:\n    assert exit.code == 0, exit.code")
    assert _imported_after(code) == dict.fromkeys(HEAVY, False)


def test_solve_imports_cvxpy_when_it_runs():
    """The check above can fail: a command that solves does import cvxpy."""
    code = "from seqcvx.cli.main import build_parser\nbuild_parser(['solve'])"
    assert _imported_after(code)["cvxpy"] is True


def test_import_seqcvx_is_lazy_and_every_public_name_resolves():
    assert _imported_after("import seqcvx, seqcvx.models")["cvxpy"] is False
    code = ("import seqcvx\nfrom seqcvx import solve, Problem\n"
            "assert solve.__module__ == 'seqcvx.iteration.solve' and Problem.__name__ == 'Problem'")
    assert _imported_after(code)["cvxpy"] is True
    for module in (seqcvx, seqcvx.models):
        assert set(module.__all__) <= set(dir(module))
        for name in module.__all__:
            assert getattr(module, name) is not None
        with pytest.raises(AttributeError, match="has no attribute 'nope'"):
            module.nope  # noqa: B018


def test_builders_named_like_their_modules_stay_functions():
    """``seqcvx.models.robot_arm`` is the builder even after ``seqcvx.models.robot_arm``, the module, is imported
    (the import system binds a submodule to its package's attribute)."""
    code = ("import seqcvx.models.robot_arm, seqcvx.models.brachistochrone\nimport seqcvx.models as models\n"
            "import seqcvx\n"
            "assert callable(models.robot_arm) and models.robot_arm.__name__ == 'robot_arm'\n"
            "assert callable(seqcvx.brachistochrone) and seqcvx.brachistochrone.__module__.endswith('brachistochrone')")
    _imported_after(code)
