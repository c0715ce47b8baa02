"""``seqcvx list`` and the catalogue of ready-made problems: every entry is a builder of seqcvx.models with the
size it says, and every builder of seqcvx.models is an entry."""

from __future__ import annotations

import inspect

import pytest

import seqcvx
import seqcvx.models
from seqcvx.cli.main import main
from seqcvx.models.catalogue import CATALOGUE


def _builders() -> set[str]:
    """The public functions of seqcvx.models annotated to return a Problem."""
    return {name for name in seqcvx.models.__all__ if inspect.isfunction(getattr(seqcvx.models, name))
            and inspect.signature(getattr(seqcvx.models, name)).return_annotation in ("Problem", seqcvx.Problem)}


def test_every_builder_is_in_the_catalogue():
    builders = _builders()
    assert {"electric_car", "robot_arm", "rocket_landing", "unicycle_keep_out"} <= builders
    assert set(CATALOGUE) == builders


@pytest.mark.parametrize("name", list(CATALOGUE))
def test_every_entry_builds_its_problem_at_the_size_it_says(name):
    entry = CATALOGUE[name]
    builder = entry.builder()
    assert builder is getattr(seqcvx.models, name)
    assert inspect.signature(builder).parameters["N"].default == entry.N
    problem = builder()
    assert isinstance(problem, seqcvx.Problem)
    assert (problem.N, problem.n_x, problem.n_u) == (entry.N, entry.n_x, entry.n_u)


def test_list_prints_one_line_per_problem(capsys):
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(CATALOGUE)
    robot = lines[list(CATALOGUE).index("robot_arm")]
    assert " N = 100, 6 states, 3 controls " in robot and "COPS 3.0 robot arm" in robot
    car = lines[0]
    assert " N = 100, 4 states, 1 control " in car
    # The columns line up: every size starts where the first does.
    assert len({line.index(" N = ") for line in lines}) == 1
