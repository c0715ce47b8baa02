"""What a new user tripped on (issue 17, section 4): the documentation, the errors and the figures they met."""

from __future__ import annotations

import dataclasses
import functools
import inspect
import math
import re

import cvxpy as cp
import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg  # noqa: E402
from matplotlib.colors import to_rgba  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

import seqcvx  # noqa: E402
import seqcvx.models  # noqa: E402
from seqcvx.iteration.guess import ROLLOUT_NOTE  # noqa: E402
from seqcvx.results.plots import plot_panels  # noqa: E402
from seqcvx.sweeps.table import SweepRow, SweepTable  # noqa: E402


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


# -- the figures, measured on the rendered figure ----------------------------------------------------------------


def _drawn(figure: Figure) -> RendererAgg:
    """Draw ``figure`` (constrained layout settles the positions) and return its renderer."""
    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    return canvas.get_renderer()


@pytest.fixture(scope="module")
def car_simulation() -> tuple[seqcvx.Problem, seqcvx.Simulation]:
    problem = seqcvx.electric_car(30)
    return problem, seqcvx.simulate(problem, seqcvx.seed_pulse(30))


@pytest.mark.parametrize("count", [1, 4, 12])
def test_the_title_sits_above_the_top_panel_and_its_legend_however_tall_the_figure(car_simulation, count):
    problem, simulation = car_simulation
    names = ["p", *problem.state_names]
    fig = plot_panels(problem, simulation, panels=[(names[k % len(names)],) for k in range(count)],
                      x_nodes=simulation.x, title="a title long enough to reach over the top panel's frame")
    renderer = _drawn(fig)
    (title,) = fig.texts
    box = title.get_window_extent(renderer)
    top = fig.axes[0]
    assert fig.get_figheight() == pytest.approx(1.0 + 2.1 * count)
    assert box.y0 >= top.get_window_extent(renderer).y1  # clear of the frame
    assert box.y0 >= top.get_legend().get_window_extent(renderer).y1  # and of the legend beside it
    assert box.y1 <= fig.bbox.y1  # inside the figure


def _row(index: int, point: dict, status: str, cost: float) -> SweepRow:
    success = status == "CONVERGED"
    return SweepRow(index=index, point=point, status=status, success=success, cost=cost if success else math.nan,
                    final_time=1.0, iterations=3, wall_time=0.1, solver_time=0.05, max_node_error=0.0,
                    max_bound_violation=0.0, max_defect=0.0, warm_start_from=None, message="")


@pytest.fixture
def radius_table() -> SweepTable:
    """Two lines over the radius: at speed 1 only the first radius is solved (its label would sit on its left,
    beyond the axes), at speed 2 the first three; the rest INFEASIBLE, and one point of speed 2 MAX_ITERATIONS."""
    statuses = {1.0: ["CONVERGED", "INFEASIBLE", "INFEASIBLE", "INFEASIBLE"],
                2.0: ["CONVERGED", "CONVERGED", "CONVERGED", "MAX_ITERATIONS"]}
    rows = [_row(4 * g + k, {"speed": speed, "radius": radius}, status, 10.0 + radius + speed)
            for g, (speed, line) in enumerate(statuses.items())
            for k, (radius, status) in enumerate(zip([0.6, 0.8, 1.0, 1.2], line, strict=True))]
    return SweepTable(rows, names=["speed", "radius"], executor="serial", wall_time=1.0)


def test_the_sweeps_edge_labels_stay_inside_the_axes(radius_table):
    fig = radius_table.plot("radius", "cost", by="speed")
    renderer = _drawn(fig)
    (ax,) = fig.axes
    assert sorted(text.get_text() for text in ax.texts) == ["radius = 0.6", "radius = 1"]
    frame = ax.get_window_extent(renderer)
    for text in ax.texts:
        box = text.get_window_extent(renderer)
        assert fig.bbox.x0 <= box.x0 and box.x1 <= fig.bbox.x1 and fig.bbox.y0 <= box.y0 and box.y1 <= fig.bbox.y1
        assert frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1, text


def _legend_rows(ax, renderer) -> dict[str, list[tuple[str, tuple[float, ...]]]]:
    """Each legend entry's text, with the markers drawn in its row: (marker, colour as RGBA)."""
    legend = ax.get_legend()
    rows = {}
    for text in legend.get_texts():
        box = text.get_window_extent(renderer)
        rows[text.get_text()] = [
            (line.get_marker(), to_rgba(line.get_color())) for line in legend.findobj(Line2D)
            if line.get_marker() not in ("None", None, "")
            and box.y0 <= line.get_window_extent(renderer).intervaly.mean() <= box.y1]
    return rows


def test_the_sweeps_legend_shows_each_status_in_the_colours_of_the_lines_that_have_it(radius_table):
    fig = radius_table.plot("radius", "cost", by="speed")
    renderer = _drawn(fig)
    (ax,) = fig.axes
    lines = {line.get_label(): line for line in ax.lines}
    blue, orange = (to_rgba(lines[label].get_color()) for label in ("speed = 1", "speed = 2"))
    assert blue != orange
    marks = {(line.get_marker(), to_rgba(line.get_color())) for line in ax.lines if line.get_linestyle() == "None"
             and line.get_marker() in ("x", "+")}
    assert marks == {("x", blue), ("+", orange)}  # as plotted: INFEASIBLE at speed 1, MAX_ITERATIONS at speed 2
    rows = _legend_rows(ax, renderer)
    assert list(rows) == ["speed = 1", "speed = 2", "not solved: INFEASIBLE", "not solved: MAX_ITERATIONS"]
    assert rows["not solved: INFEASIBLE"] == [("x", blue)]
    assert rows["not solved: MAX_ITERATIONS"] == [("+", orange)]
    assert ("o", blue) in rows["speed = 1"] and ("o", orange) in rows["speed = 2"]


def test_a_status_on_several_lines_shows_each_lines_colour_in_the_legend(radius_table):
    rows = [row if row.point["speed"] == 1.0 or row.status == "CONVERGED" else
            dataclasses.replace(row, status="INFEASIBLE") for row in radius_table.rows]
    fig = SweepTable(rows, names=["speed", "radius"], executor="serial", wall_time=1.0).plot("radius", by="speed")
    renderer = _drawn(fig)
    (ax,) = fig.axes
    lines = {line.get_label(): line for line in ax.lines}
    colours = [to_rgba(lines[label].get_color()) for label in ("speed = 1", "speed = 2")]
    assert _legend_rows(ax, renderer)["not solved: INFEASIBLE"] == [("x", colour) for colour in colours]
    assert not any(to_rgba("0.3") == colour for _, colour in sum(_legend_rows(ax, renderer).values(), []))


def _spinning(N: int = 40, unit: str = "rad") -> seqcvx.Problem:
    """A wheel spun up from rest by a torque held near 1: its angle turns about six times in 10 s (37 rad), in
    radians or degrees."""
    size = 1.0 if unit == "rad" else 180.0 / math.pi
    return seqcvx.Problem(lambda x, u: np.stack([x[:, 1], size * u[:, 0] - 0.1 * x[:, 1]], axis=1), [0.0, 0.0], n_u=1,
                          horizon=10.0, N=N, objective=lambda X, U: cp.sum_squares(U - 1.0),
                          state_names=("theta", "omega"), state_units=(unit, f"{unit}/s"),
                          x_bounds=([-100.0 * size, -20.0 * size], [100.0 * size, 20.0 * size]),
                          u_bounds=([-2.0], [2.0]), name="spinning wheel")


@pytest.fixture(scope="module")
def spinning() -> seqcvx.Result:
    result = seqcvx.solve(_spinning())
    assert result.success and 36.0 < result.x[-1, 0] < 38.0
    return result


def _check_wrapped(line: Line2D, t: np.ndarray, angle: np.ndarray, turn: float) -> None:
    """``line`` draws ``angle(t)`` (increasing) wrapped into (-turn/2, turn/2], broken by a NaN at each wrap."""
    x, y = np.asarray(line.get_xdata(), dtype=float), np.asarray(line.get_ydata(), dtype=float)
    breaks = np.flatnonzero(np.isnan(y))
    half = turn / 2
    expected = [k for k in range(1, 20) if angle[0] < (2 * k - 1) * half < angle[-1]]  # crossings of pi, 3 pi, ...
    assert breaks.size == len(expected) == round(angle[-1] / turn)
    drawn = y[np.isfinite(y)]
    assert np.all((drawn >= -half) & (drawn <= half))
    np.testing.assert_allclose(y[breaks - 1], half)  # each piece runs up to the edge ...
    np.testing.assert_allclose(y[breaks + 1], -half)  # ... and the next comes in at the other
    assert np.all(np.abs(np.diff(y)[np.isfinite(np.diff(y))]) < 0.2 * turn)  # no stroke across the panel
    # Away from the edges, the wrapped curve is the angle less whole turns at the same times.
    inside = np.isfinite(y) & (np.abs(y) < half)
    turns = (np.interp(x[inside], t, angle) - y[inside]) / turn
    np.testing.assert_allclose(turns, np.round(turns), atol=1e-9)
    np.testing.assert_allclose(x[breaks], np.interp([(2 * k - 1) * half for k in expected], angle, t), rtol=1e-3)


def test_an_angle_that_turns_several_times_is_drawn_wrapped_and_broken_at_each_wrap(spinning):
    fig = spinning.plot()
    theta_axes = fig.axes[1]  # the control, then theta, then omega
    line, nodes = theta_axes.lines[:2]
    assert line.get_label() == "theta [rad], wrapped to (−π, π]" and theta_axes.get_ylabel() == "theta [rad] (wrapped)"
    _check_wrapped(line, spinning.simulation.t_fine, spinning.simulation.x_fine[:, 0], 2 * math.pi)
    node_values = np.asarray(nodes.get_ydata(), dtype=float)
    assert np.all((node_values > -math.pi) & (node_values <= math.pi))
    np.testing.assert_allclose(np.exp(1j * node_values), np.exp(1j * spinning.x[:, 0]), atol=1e-12)
    assert [label.get_text() for label in theta_axes.get_yticklabels()] == ["−π", "−π/2", "0", "π/2", "π"]
    assert not any("bounds" in line.get_label() for line in theta_axes.lines)  # they hold for the angle unwrapped
    omega_axes = fig.axes[2]  # rad/s is not an angle: drawn as it is, with its bounds
    np.testing.assert_array_equal(omega_axes.lines[0].get_ydata(), spinning.simulation.x_fine[:, 1])
    assert "omega bounds" in [line.get_label() for line in omega_axes.lines]


def test_wrap_angles_overrides_the_choice(spinning):
    unwrapped = spinning.plot(wrap_angles=False).axes[1].lines[0]
    np.testing.assert_array_equal(unwrapped.get_ydata(), spinning.simulation.x_fine[:, 0])  # the long ramp
    assert np.nanmax(unwrapped.get_ydata()) > 36.0
    for choice in (True, ["theta"], "theta"):
        line = spinning.plot(wrap_angles=choice).axes[1].lines[0]
        _check_wrapped(line, spinning.simulation.t_fine, spinning.simulation.x_fine[:, 0], 2 * math.pi)
    with pytest.raises(ValueError, match=r"'wrap_angles' names 'omega', whose unit 'rad/s' is not an angle"):
        spinning.plot(wrap_angles=["omega"])
    with pytest.raises(ValueError, match=r"'wrap_angles' names 'phi', not a state \['theta', 'omega'\]"):
        spinning.plot(wrap_angles=["phi"])


def test_degrees_wrap_into_a_half_turn_either_way():
    problem = _spinning(unit="deg")
    simulation = seqcvx.simulate(problem, np.ones((problem.N, 1)))  # 2108 deg: nearly six turns
    fig = plot_panels(problem, simulation, panels=[("theta",)])
    (line,) = fig.axes[0].lines
    assert line.get_label() == "theta [deg], wrapped to (−180, 180]"
    _check_wrapped(line, simulation.t_fine, simulation.x_fine[:, 0], 360.0)


def test_an_angle_within_one_turn_stays_as_it_is():
    result = seqcvx.solve(seqcvx.models.pendulum_swing_up())
    theta = result.simulation.x_fine[:, 0]
    assert result.success and theta[-1] == pytest.approx(math.pi, abs=1e-6) and np.ptp(theta) < 2 * math.pi
    line = result.plot().axes[1].lines[0]
    assert line.get_label() == "theta [rad]"
    np.testing.assert_array_equal(line.get_ydata(), theta)
