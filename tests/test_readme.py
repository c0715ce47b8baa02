"""The README against the code: its Python blocks run and print what their comments say, and its
tables of options, statuses, ready-made problems and command-line options match the library."""

from __future__ import annotations

import ast
import contextlib
import importlib
import inspect
import io
import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402

import seqcvx  # noqa: E402
from seqcvx.cli.main import build_parser  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
FENCE = re.compile(r"^```(\w*)\n(.*?)^```$", re.MULTILINE | re.DOTALL)
#: A ``print(...)`` line and the output its comment announces.
PRINT = re.compile(r"^print\(.*\)\s+# (?P<expected>.*)$")


def _blocks(language: str) -> list[str]:
    """The README's fenced code blocks in ``language``, in order."""
    return [body for lang, body in FENCE.findall(README) if lang == language]


def _sections() -> dict[str, str]:
    """Level-2 sections of the README: title -> text up to the next level-2 title."""
    parts = re.split(r"^## (.+)$", README, flags=re.MULTILINE)
    return {title.strip(): body for title, body in zip(parts[1::2], parts[2::2], strict=True)}


def _table(section: str) -> list[list[str]]:
    """The body rows of the (first) Markdown table in ``section``, cells stripped; ``\\|`` stays in its cell."""
    rows = [line for line in section.splitlines() if line.startswith("|")]
    assert len(rows) > 2, "no table"
    cells = [[cell.strip() for cell in re.split(r"(?<!\\)\|", row)[1:-1]] for row in rows]
    assert all(re.fullmatch(r"-+", cell) for cell in cells[1]), "the second row is not a separator"
    return cells[2:]


def _code(cell: str) -> str:
    """The text of a cell that is one inline-code span."""
    match = re.fullmatch(r"`([^`]+)`", cell)
    assert match, f"{cell!r} is not a single `code` span"
    return match.group(1)


PYTHON_BLOCKS = _blocks("python")
SECTIONS = _sections()
#: What the README's blocks of 4 s or more call: 29 car solves on local processes; a free final time around a disc
#: kept between the nodes, then the car with a free gear ratio.  Those blocks are slow tests.
SLOW_BLOCKS = ("seqcvx.sweep(", "gear_ratio_bounds=")


def test_readme_has_its_sections_in_order():
    titles = list(SECTIONS)
    expected = ["What it does", "Python API", "How to write your own problem", "Options of `seqcvx.solve`",
                "Statuses", "Command line", "Ready-made problems", "Results", "Tests and comparison scripts"]
    assert [title for title in titles if title in expected] == expected


def test_the_picture_is_committed():
    (path,) = re.findall(r"!\[[^]]*\]\(([^)]+)\)", SECTIONS["What it does"])
    assert (ROOT / path).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_test_commands_are_the_ci_script():
    """The README's second opening command is the steps of .ci/run (without its --quiet) up to its first pytest
    step, all but the slow tests; .ci/run's only other step, the slow tests (-m slow: together, every test), is the
    one the README's section on the tests gives."""
    steps = []
    for line in (ROOT / ".ci" / "run").read_text().splitlines():
        line = line.strip()
        if not line or line.startswith(("#", "set ", "cd ")):
            continue
        steps.append(line.replace("source ", ". ").replace(" --quiet", ""))
    *opening, slow = steps
    assert opening[-1] == 'python -m pytest -q -n auto -m "not slow"' and slow == "python -m pytest -q -n auto -m slow"
    assert any(block.strip() == " && ".join(opening) for block in _blocks("bash")), " && ".join(opening)
    assert slow in SECTIONS["Tests and comparison scripts"]


@pytest.mark.parametrize("index", [
    pytest.param(index, marks=[pytest.mark.slow] if any(call in block for call in SLOW_BLOCKS) else [])
    for index, block in enumerate(PYTHON_BLOCKS)])
def test_python_block_prints_what_its_comments_say(index, tmp_path, monkeypatch):
    """Run a ```python block (headless, in an empty directory); every print line's comment is its output."""
    block = PYTHON_BLOCKS[index]
    expected = []
    for line in block.splitlines():
        if line.startswith("print("):
            match = PRINT.match(line)
            assert match, f"print line without its output as a comment: {line!r}"
            expected.append(match.group("expected"))
    assert expected, "the block shows no output to check"
    monkeypatch.chdir(tmp_path)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(block, f"README.md python block {index + 1}", "exec"), {"__name__": "__readme__"})
    assert out.getvalue().splitlines() == expected


def test_python_blocks_exist():
    assert len(PYTHON_BLOCKS) >= 2  # the API in ten lines, and a problem of one's own
    assert len([line for line in PYTHON_BLOCKS[0].splitlines() if line.strip()]) <= 10


def test_options_table_is_the_signature_of_solve():
    """Same keyword options, in the same order, with the same defaults (value and type)."""
    parameters = list(inspect.signature(seqcvx.solve).parameters.values())
    assert parameters[0].name == "problem"
    options = parameters[1:]
    assert all(p.kind is inspect.Parameter.KEYWORD_ONLY for p in options)
    rows = _table(SECTIONS["Options of `seqcvx.solve`"])
    assert [_code(row[0]) for row in rows] == [p.name for p in options]
    for row, parameter in zip(rows, options, strict=True):
        documented = ast.literal_eval(_code(row[1]))
        assert documented == parameter.default and type(documented) is type(parameter.default), parameter.name
        assert row[2], f"no meaning given for {parameter.name}"


def test_statuses_section_lists_every_member_with_its_message():
    section = SECTIONS["Statuses"]
    rows = {_code(row[0]): row[1] for row in _table(section)}
    assert list(rows) == [status.name for status in seqcvx.Status]
    for status in seqcvx.Status:
        assert rows[status.name] == status.message, status.name


def _call(name: str) -> str:
    """``name(a=1, *, b=2, **c)``: the signature of a model as the README writes it, without annotations."""
    parts, star = [], False
    for p in inspect.signature(getattr(seqcvx, name)).parameters.values():
        if p.kind is inspect.Parameter.KEYWORD_ONLY and not star:
            parts.append("*")
            star = True
        if p.kind is inspect.Parameter.VAR_KEYWORD:
            parts.append(f"**{p.name}")
        else:
            parts.append(p.name if p.default is inspect.Parameter.empty else f"{p.name}={p.default!r}")
    return f"{name}({', '.join(parts)})"


def test_ready_made_problems_are_listed_with_their_signatures():
    rows = _table(SECTIONS["Ready-made problems"])
    listed = [_code(row[0]) for row in rows]
    assert listed == [_call(name) for name in ("electric_car", "van_der_pol", "double_integrator", "brachistochrone")]
    for row in rows:
        for command in re.findall(r"`python (examples/[\w/]+\.py)", row[2]):
            assert (ROOT / command).is_file(), command


def _subparser(parser, name: str):
    (commands,) = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
    return commands.choices[name]


def test_command_line_section_names_every_option_and_only_real_ones():
    """Every option of ``seqcvx`` and of its commands but ``sweep`` (whose options the Sweeps section gives)."""
    parser = build_parser()
    commands = [_subparser(parser, name) for name in ("car", "solve", "list", "show")]
    accepted = {s for action in [*parser._actions, *(a for c in commands for a in c._actions)]
                for s in action.option_strings}
    section = SECTIONS["Command line"]
    mentioned = set(re.findall(r"(?<![\w-])(--[A-Za-z][\w-]*)", section))
    assert mentioned <= accepted, f"not options of seqcvx car, solve, list or show: {sorted(mentioned - accepted)}"
    long_options = {s for s in accepted if s.startswith("--")}
    assert long_options <= mentioned, f"undocumented: {sorted(long_options - mentioned)}"
    short_options = {s for s in accepted if re.fullmatch(r"-\w", s)} - {"-h"}
    assert all(f"`{option}`" in section for option in short_options), short_options


def _commands() -> list[list[str]]:
    """Every command line of the README's bash blocks, continuation lines joined, comments dropped."""
    commands = []
    for block in _blocks("bash"):
        for line in block.replace("\\\n", " ").splitlines():
            for command in line.split("#", 1)[0].split("&&"):
                if command.strip():
                    commands.append(shlex.split(command))
    return commands


#: Runs each script named on its command line as ``python SCRIPT --help`` does (as ``__main__``, its folder first on
#: ``sys.path``), all in one fresh interpreter (one start-up and one import of seqcvx, cvxpy and matplotlib, not one
#: per script), and prints ``{script: [exit status, what it printed]}`` as JSON; the status is None for a script
#: that did not exit.
HELP_OF_EACH = """
import contextlib, io, json, os, runpy, sys
helps = {}
for script in sys.argv[1:]:
    sys.argv, out, status = [script, "--help"], io.StringIO(), None
    sys.path.insert(0, os.path.dirname(os.path.abspath(script)))
    with contextlib.redirect_stdout(out):
        try:
            runpy.run_path(script, run_name="__main__")
        except SystemExit as stop:
            status = stop.code
    sys.path.pop(0)
    helps[script] = [status, out.getvalue()]
print(json.dumps(helps))
"""


def test_scripts_in_the_readme_accept_the_options_it_gives_them():
    scripts = {}
    for words in _commands():
        if words[:1] == ["python"] and len(words) > 1 and words[1].startswith("examples/"):
            scripts.setdefault(words[1], set()).update(w for w in words[2:] if w.startswith("--"))
    assert {"examples/electric_car.py", "examples/compare_solvers.py", "examples/scaling.py"} <= set(scripts)
    run = subprocess.run([sys.executable, "-c", HELP_OF_EACH, *sorted(scripts)], cwd=ROOT, capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    helps = json.loads(run.stdout)
    assert sorted(helps) == sorted(scripts)
    for script, options in sorted(scripts.items()):
        status, text = helps[script]
        assert status == 0, f"{script} --help: exit status {status}, {run.stderr}"
        unknown = {option for option in options if not re.search(rf"(?<![\w-]){option}(?![\w-])", text)}
        assert not unknown, f"{script} has no option {sorted(unknown)}"


def _command_parser(parser, argv: list[str]):
    """The (sub)parser that reads the options of ``argv``: ``car`` or ``sweep car``."""
    return _subparser(_subparser(parser, "sweep"), argv[1]) if argv[0] == "sweep" else _subparser(parser, argv[0])


def test_seqcvx_commands_in_the_readme_parse(tmp_path, monkeypatch):
    # The README's commands write under out/ after 'mkdir -p out': parse them where out/ exists.
    monkeypatch.chdir(tmp_path)
    (tmp_path / "out").mkdir()
    parser = build_parser()
    commands = [words[1:] for words in _commands() if words[:1] == ["seqcvx"] and "--help" not in words]
    assert len(commands) >= 5 and any(argv[0] == "sweep" for argv in commands)
    for argv in commands:
        accepted = {s for action in _command_parser(parser, argv)._actions for s in action.option_strings}
        assert {word for word in argv if word.startswith("-")} <= accepted, argv  # no abbreviations either
        parser.parse_args(argv)  # SystemExit(2) for a bad value


def test_sweeps_section_names_the_options_of_sweep_car_and_only_real_ones():
    """The options of ``seqcvx sweep car`` that ``seqcvx car`` lacks are all named there; every option
    it names is one of ``seqcvx sweep car``."""
    parser = build_parser()
    options = {s for action in _command_parser(parser, ["sweep", "car"])._actions for s in action.option_strings}
    own = options - {s for action in _subparser(parser, "car")._actions for s in action.option_strings}
    section = SECTIONS["Sweeps"]
    mentioned = set(re.findall(r"(?<![\w-])(--?[A-Za-z][\w-]*)(?=[` ])", section))
    assert {s for s in mentioned if s.startswith("--")} <= options, sorted(mentioned - options)
    assert own - {"-h"} <= mentioned, f"undocumented: {sorted(own - mentioned)}"


def test_the_sweeps_pictures_are_committed():
    paths = re.findall(r"!\[[^]]*\]\(([^)]+)\)", SECTIONS["Sweeps"])
    assert len(paths) == 2
    for path in paths:
        assert (ROOT / path).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", path


def test_logging_is_as_documented(capsys, caplog):
    """verbose=True prints the header, one line per iteration and the closing block, which goes to
    'seqcvx.summary'; without it nothing is printed and the records go to 'seqcvx' and its child."""
    problem = seqcvx.double_integrator()
    result = seqcvx.solve(problem, verbose=True)
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(f"seqcvx: {problem.name}, N = {problem.N}")
    assert len(lines) == 2 + result.iterations + 3
    assert lines[-3].startswith(f"status: {result.status.name}") and lines[-1].startswith("re-simulation:")

    with caplog.at_level("INFO", logger="seqcvx"):
        quiet = seqcvx.solve(problem)
    assert capsys.readouterr().out == ""
    names = [record.name for record in caplog.records]
    assert names == ["seqcvx"] * (2 + quiet.iterations) + ["seqcvx.summary"] * 3
    assert "`\"seqcvx\"`" in SECTIONS["Python API"] and "`\"seqcvx.summary\"`" in SECTIONS["Python API"]


def test_every_dotted_name_the_readme_gives_exists():
    """``seqcvx.models.CarParameters``, ``seqcvx.backends.available_solvers``, ...: each resolves (logger
    names in quotes are not Python names)."""
    names = set(re.findall(r"(?<![\w\"./])seqcvx((?:\.\w+)+)(?![\w\"])", README))
    assert {".solve", ".Status", ".models.CarParameters"} <= names
    for dotted in sorted(names):
        obj, path = seqcvx, "seqcvx"
        for part in dotted.lstrip(".").split("."):
            path += f".{part}"
            try:
                obj = getattr(obj, part) if hasattr(obj, part) else importlib.import_module(path)
            except ImportError:
                pytest.fail(f"the README names {path}, which does not exist")
