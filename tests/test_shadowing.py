"""The README's warning about folders named ``seqcvx``: which ones hide the installed package, and its check."""

import re
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
#: The check the README gives: ``python -c "import seqcvx; print(seqcvx.__file__)"``.
CHECK = re.search(r'`python -c "(import seqcvx; print\(seqcvx\.__file__\))"`', README).group(1)


def _python(cwd: Path, *arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *arguments], cwd=cwd, capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The ``__init__.py`` Python imports as seqcvx from an empty directory: the installed package."""
    run = _python(tmp_path_factory.mktemp("empty"), "-c", CHECK)
    assert run.returncode == 0, run.stderr
    return Path(run.stdout.strip())


@pytest.fixture(scope="module")
def editable(installed) -> bool:
    """Whether the install is editable (``pip install -e .``): the package is then not in site-packages."""
    return not installed.is_relative_to(sysconfig.get_paths()["purelib"])


@pytest.fixture
def bare(tmp_path):
    """A directory holding a folder ``seqcvx`` without ``__init__.py`` (a user's own project folder)."""
    (tmp_path / "bare" / "seqcvx").mkdir(parents=True)
    (tmp_path / "bare" / "seqcvx" / "my_problem.py").write_text("")
    return tmp_path / "bare"


def test_the_check_prints_the_installed_package_from_an_empty_directory(installed):
    assert installed.name == "__init__.py" and (installed.parent / "problem" / "problem.py").is_file()


def test_a_bare_folder_hides_an_editable_install_only(bare, installed, editable):
    check, use = _python(bare, "-c", CHECK), _python(bare, "-c", "import seqcvx; seqcvx.Problem")
    if editable:
        assert check.stdout.strip() == "None"  # the README: "None: a bare folder"
        assert "AttributeError: module 'seqcvx' has no attribute 'Problem'" in use.stderr
    else:
        assert Path(check.stdout.strip()) == installed and use.returncode == 0, use.stderr


def test_a_folder_with_an_init_hides_any_install(tmp_path):
    (tmp_path / "copy" / "seqcvx").mkdir(parents=True)
    (tmp_path / "copy" / "seqcvx" / "__init__.py").write_text("")
    run = _python(tmp_path / "copy", "-c", CHECK)
    assert Path(run.stdout.strip()) == tmp_path / "copy" / "seqcvx" / "__init__.py"


def test_a_script_looks_in_its_own_directory_not_the_current_one(tmp_path, bare, installed, editable):
    """``python run.py`` next to the folder is fooled from anywhere; a script elsewhere is not, even run from it."""
    (bare / "run.py").write_text(CHECK + "\n")
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "elsewhere" / "run.py").write_text(CHECK + "\n")
    beside = _python(tmp_path, str(bare / "run.py")).stdout.strip()
    assert (beside == "None") is editable
    assert Path(_python(bare, str(tmp_path / "elsewhere" / "run.py")).stdout.strip()) == installed
