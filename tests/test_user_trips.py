"""What a new user tripped on (issue 17, section 4): the documentation, the errors and the figures they met."""

from __future__ import annotations

import dataclasses
import functools
import inspect
import re

import numpy as np
import pytest

import seqcvx
from seqcvx.iteration.guess import ROLLOUT_NOTE


def _parameters(doc: str) -> dict[str, tuple[str, str]]:
    """``name -> (type, description)`` of the Parameters section of a numpydoc docstring (the description on
    one line)."""
    section = inspect.cleandoc(doc).split("Parameters\n----------\n", 1)[1]
    section = re.split(r"\n\S[^\n]*\n-{3,}\n", section, maxsplit=1)[0]  # up to the next section's title
    entries = re.findall(r"^(\w+) : ([^\n]*)\n((?:[ ]{4}[^\n]*\n?)*)", section, flags=re.MULTILINE)
    return {name: (kind, " ".join(description.split())) for name, kind, description in entries}


def test_solve_says_what_none_does_for_every_parameter_that_defaults_to_it():
    documented = _parameters(seqcvx.solve.__doc__)
    signature = inspect.signature(seqcvx.solve).parameters
    assert list(documented) == list(signature)
    defaulting_to_none = [name for name, parameter in signature.items() if parameter.default is None]
    assert defaulting_to_none == ["initial_guess", "virtual_weight", "time_limit", "callback"]
    for name in defaulting_to_none:
        kind, description = documented[name]
        assert kind.endswith(" or None"), f"{name} : {kind}"
        assert re.search(r"None \(the default\): \S", description), f"{name}: {description}"
    # What a number does, for the weight the new user read as a lower bound only.
    _, weight = documented["virtual_weight"]
    assert "adapted from the subproblems' multipliers" in weight and "A number: that weight" in weight
    _, limit = documented["time_limit"]
    assert "the final re-simulation and the result included" in limit and "What can still exceed" in limit


# -- a guess that does not start at x0 is a validation error of the guess -------------------------------------


def _counted_car(N: int = 30) -> tuple[seqcvx.Problem, list[int]]:
    """The electric car, with a count of its dynamics' calls made after it was built."""
    problem = seqcvx.electric_car(N)
    calls = [0]
    dynamics = problem.dynamics

    def counted(*args):
        calls[0] += 1
        return dynamics(*args)

    problem.dynamics = counted
    return problem, calls


@pytest.fixture(scope="module")
def car_result() -> seqcvx.Result:
    return seqcvx.solve(seqcvx.electric_car(30))


@pytest.mark.parametrize("form", ["pair", "dict", "result"])
def test_a_guess_off_x0_is_named_with_the_components_before_anything_is_simulated(car_result, form):
    problem, calls = _counted_car()
    x = car_result.x.copy()
    x[0, 1], x[0, 3] = 5.0, -1.0  # omega and e
    guess, label = {
        "pair": ((x, car_result.u), r"'initial_guess\[0\]\[0\]'"),
        "dict": ({"x": x, "u": car_result.u}, r"'initial_guess\['x'\]\[0\]'"),
        "result": (dataclasses.replace(car_result, x=x), r"'initial_guess.x\[0\]'"),
    }[form]
    for call in (lambda: seqcvx.solve(problem, initial_guess=guess),
                 lambda: seqcvx.check_derivatives(problem, initial_guess=guess)):
        with pytest.raises(seqcvx.ProblemDefinitionError) as raised:
            call()
        assert re.fullmatch(label + r" must equal x0 = \[0.0, 0.0, 0.0, 0.0\] \(the states at the first node are "
                            r"fixed\): state 1 \('omega'\) is 5 instead of 0; state 3 \('e'\) is -1 instead of 0\.",
                            str(raised.value))
        assert not getattr(raised.value, "__notes__", [])  # not "raised while simulating the initial guess"
    assert calls == [0]


def test_no_validation_error_of_the_guess_carries_the_simulation_note():
    problem, calls = _counted_car()
    bad = {
        "controls of the wrong shape": (np.zeros((29, 1)), "'initial_guess' must have shape (30, 1), got (29, 1)."),
        "states of the wrong shape": ((np.zeros((30, 4)), np.zeros((30, 1))),
                                      "'initial_guess[0]' must have shape (31, 4), got (30, 4)."),
        "non-finite controls": (np.full((30, 1), np.nan), "'initial_guess' must be finite."),
        "an unknown key": ({"z": 1}, "'initial_guess' has unknown keys ['z']; known: ['x', 'u', 'final_time', "
                                     "'parameters']."),
    }
    for guess, message in bad.values():
        with pytest.raises(seqcvx.ProblemDefinitionError) as raised:
            seqcvx.solve(problem, initial_guess=guess)
        assert str(raised.value) == message
        assert not getattr(raised.value, "__notes__", [])
    assert calls == [0]
    seqcvx.simulate(problem, problem.default_controls())
    assert calls[0] > 0  # the count sees the dynamics' calls


def test_an_error_of_the_dynamics_while_the_guess_is_simulated_keeps_its_note():
    problem = seqcvx.electric_car(30)
    problem.dynamics = lambda x, u, p=None: (_ for _ in ()).throw(ZeroDivisionError("in the user's dynamics"))
    with pytest.raises(ZeroDivisionError) as raised:
        seqcvx.solve(problem)
    assert ROLLOUT_NOTE in raised.value.__notes__


# -- a loaded result's problem is data, not code ---------------------------------------------------------------


@pytest.fixture(scope="module")
def loaded(car_result, tmp_path_factory) -> seqcvx.Result:
    return seqcvx.load_result(car_result.save(tmp_path_factory.mktemp("saved") / "car.npz"))


def _says_what_to_do(message: str) -> None:
    assert "got SavedProblem: this is a SavedProblem, the data of the problem 'electric car' read back with " \
           "seqcvx.load_result" in message
    assert "it has no dynamics to simulate and no objective to solve" in message
    assert "e.g. seqcvx.electric_car(30) for the electric car" in message
    assert "seqcvx.simulate(problem, result.u, final_time=result.final_time, parameters=result.parameters)" in message
    assert "seqcvx.solve(problem, initial_guess=result)" in message
    assert "default_parameters" not in message


@pytest.mark.parametrize("call", ["simulate", "solve", "check_derivatives"])
def test_simulating_solving_or_checking_a_loaded_problem_says_it_has_no_dynamics(loaded, call):
    calls = {"simulate": lambda: seqcvx.simulate(loaded.problem, loaded.u),
             "solve": lambda: seqcvx.solve(loaded.problem, initial_guess=loaded),
             "check_derivatives": lambda: seqcvx.check_derivatives(loaded.problem)}
    with pytest.raises(TypeError, match=r"^'problem' must be a seqcvx.Problem, got SavedProblem: ") as raised:
        calls[call]()
    _says_what_to_do(str(raised.value))


def test_a_sweep_whose_build_returns_a_loaded_problem_says_so_in_the_row(loaded):
    table = seqcvx.sweep(functools.partial(_loaded_problem, loaded), {"duration": [10.0]}, executor="serial")
    (row,) = table.rows
    assert row.status == "ERROR"
    assert row.message.startswith("TypeError: 'build' must return a seqcvx.Problem, got SavedProblem: ")
    _says_what_to_do(row.message)


def _loaded_problem(loaded: seqcvx.Result, duration: float) -> object:
    return loaded.problem


def test_the_remedy_the_message_names_works(loaded):
    problem = seqcvx.electric_car(30)
    simulation = seqcvx.simulate(problem, loaded.u, final_time=loaded.final_time, parameters=loaded.parameters,
                                 x_nodes=loaded.x)
    assert simulation.max_node_error < 1e-6
    again = seqcvx.solve(problem, initial_guess=loaded)
    assert again.success and again.cost == pytest.approx(loaded.cost, rel=1e-9)
