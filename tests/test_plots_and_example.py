"""Figures of :mod:`seqcvx.results.plots` (what is drawn, not how it looks) and the electric-car example."""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import math
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

import seqcvx  # noqa: E402
import seqcvx.results.plots  # noqa: E402
from seqcvx.cli.car import car_summary  # noqa: E402
from seqcvx.models import SEED_PANELS  # noqa: E402
from seqcvx.results.plots import plot_convergence, plot_panels, plot_path  # noqa: E402

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "electric_car.py"


@pytest.fixture(scope="module")
def car():
    problem = seqcvx.electric_car(30)
    result = seqcvx.solve(problem)
    assert result.success, result.message
    return problem, result


def _labels(ax) -> list[str]:
    return [line.get_label() for line in ax.get_lines()]


def _legend_texts(ax) -> list[str]:
    legend = ax.get_legend()
    assert legend is not None
    return [text.get_text() for text in legend.get_texts()]


def _bound_levels(ax) -> set[float]:
    """Levels of the dashed horizontal lines (the bounds) in an axes."""
    levels = set()
    for line in ax.get_lines():
        y = np.asarray(line.get_ydata(), dtype=float)
        if line.get_linestyle() == "--" and y.size and np.all(y == y[0]):
            levels.add(float(y[0]))
    return levels


def _render(fig: Figure) -> None:
    """Draw ``fig`` with Agg and check that something other than the background was painted."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    pixels = np.asarray(canvas.buffer_rgba())
    assert np.any(pixels[..., :3] != pixels[0, 0, :3])


def test_seed_panels_constant():
    assert SEED_PANELS == (("p",), ("i", "omega"), ("x",), ("e",))


def test_plot_panels_draws_named_lines_and_bounds(car):
    problem, result = car
    fig = plot_panels(problem, result.simulation, panels=SEED_PANELS, title="car", x_nodes=result.x)
    assert isinstance(fig, Figure)
    _render(fig)
    axes = fig.get_axes()
    assert len(axes) == len(SEED_PANELS)
    p_ax, iw_ax, x_ax, e_ax = axes

    for ax, expected in ((p_ax, ["p [-]"]), (iw_ax, ["i [A]", "omega [rad/s]"]),
                         (x_ax, ["x [m]"]), (e_ax, ["e [kJ]"])):
        for label in expected:
            assert label in _labels(ax)
            assert label in _legend_texts(ax)
        assert ax.xaxis.get_gridlines()[0].get_visible()

    # Bounds: +-150 A on the current panel, +-1 on p, none on x and e.
    assert _bound_levels(iw_ax) == {-150.0, 150.0}
    assert _bound_levels(p_ax) == {-1.0, 1.0}
    assert _bound_levels(x_ax) == set() and _bound_levels(e_ax) == set()

    # States: the dense re-simulated curve plus node markers; controls: a post-step.
    lines = {line.get_label(): line for line in iw_ax.get_lines()}
    np.testing.assert_allclose(lines["i [A]"].get_xdata(), result.simulation.t_fine)
    np.testing.assert_allclose(lines["i [A]"].get_ydata(), result.simulation.x_fine[:, 0])
    np.testing.assert_allclose(lines["i [A] (nodes)"].get_ydata(), result.x[:, 0])
    step = {line.get_label(): line for line in p_ax.get_lines()}["p [-]"]
    assert step.get_drawstyle() == "steps-post"
    np.testing.assert_allclose(step.get_ydata()[:-1], result.u[:, 0])

    assert axes[-1].get_xlabel() == "Time [s]"
    assert fig.get_suptitle() == "car"


def test_plot_panels_without_nodes_has_no_markers(car):
    problem, result = car
    fig = plot_panels(problem, seqcvx.simulate(problem, result.u), panels=[("i",), "p"])
    assert len(fig.get_axes()) == 2
    assert not any("(nodes)" in label for ax in fig.get_axes() for label in _labels(ax))


@pytest.mark.parametrize("panels", [[("p",), ("i", "speed")], [("nope",)]])
def test_plot_panels_unknown_name(car, panels):
    problem, result = car
    bad = [name for panel in panels for name in panel if name not in ("p", "i")][0]
    with pytest.raises(ValueError, match=bad):
        plot_panels(problem, result.simulation, panels=panels)


def test_plot_panels_rejects_empty_and_bad_nodes(car):
    problem, result = car
    with pytest.raises(ValueError):
        plot_panels(problem, result.simulation, panels=[])
    with pytest.raises(ValueError):
        plot_panels(problem, result.simulation, panels=[()])
    with pytest.raises(ValueError, match="x_nodes"):
        plot_panels(problem, result.simulation, panels=SEED_PANELS, x_nodes=result.x[:-1])


def test_result_plot_draws_every_control_and_state(car):
    """One panel per control, then per state; curves, nodes and finite bounds in each; units in the labels."""
    problem, result = car
    fig = result.plot()
    _render(fig)
    axes = fig.get_axes()
    assert [ax.get_ylabel() for ax in axes] == ["p [-]", "i [A]", "omega [rad/s]", "x [m]", "e [kJ]"]
    # p: the step and its two bounds; i: curve, nodes and +-150 A; omega, x, e: curve and nodes.
    assert [len(ax.get_lines()) for ax in axes] == [3, 4, 2, 2, 2]
    assert [_bound_levels(ax) for ax in axes] == [{-1.0, 1.0}, {-150.0, 150.0}, set(), set(), set()]

    step = axes[0].get_lines()[0]
    assert step.get_drawstyle() == "steps-post"
    np.testing.assert_allclose(step.get_xdata(), result.t)
    np.testing.assert_allclose(step.get_ydata()[:-1], result.u[:, 0])
    simulation = result.simulation
    assert len(simulation.t_fine) > 5 * len(result.t)  # the curve runs between the nodes
    for j, ax in enumerate(axes[1:]):
        curve, nodes = ax.get_lines()[:2]
        np.testing.assert_allclose(curve.get_xdata(), simulation.t_fine)
        np.testing.assert_allclose(curve.get_ydata(), simulation.x_fine[:, j])
        assert nodes.get_linestyle() == "None" and nodes.get_marker() == "o"
        np.testing.assert_allclose(nodes.get_xdata(), result.t)
        np.testing.assert_allclose(nodes.get_ydata(), result.x[:, j])

    assert all(ax.get_xlabel() == "" for ax in axes[:-1]) and axes[-1].get_xlabel() == "Time [s]"
    assert axes[-1].get_xlim() == (0.0, problem.horizon)
    assert fig.get_suptitle() == f"electric car: cost {result.cost:.6g} (converged)"


def test_result_plot_passes_panels_and_title(car):
    _, result = car
    fig = result.plot(panels=SEED_PANELS, title="car")
    assert [ax.get_ylabel() for ax in fig.get_axes()] == ["p [-]", "i [A], omega [rad/s]", "x [m]", "e [kJ]"]
    assert fig.get_suptitle() == "car"
    with pytest.raises(TypeError):
        result.plot(colour="red")


def test_plot_convergence_one_point_per_iteration():
    # The pendulum's swing-up, far from its guess, has steps too long for the model, rejected.
    result = seqcvx.solve(seqcvx.models.pendulum_swing_up(40))
    assert result.success, result.message
    fig = plot_convergence(result)
    axes = fig.get_axes()
    assert len(axes) == 4
    rejected = [h.iteration for h in result.history if not h.accepted]
    assert rejected, "the fixture's solve is expected to reject some steps"
    for ax in axes:
        main = ax.get_lines()[0]
        np.testing.assert_array_equal(main.get_xdata(), np.arange(1, result.iterations + 1))
        assert ax.get_yscale() == "log"
        marks = {line.get_label(): line for line in ax.get_lines()}["rejected"]
        np.testing.assert_array_equal(marks.get_xdata(), rejected)
    assert axes[-1].get_xlabel() == "Iteration"
    np.testing.assert_allclose(axes[-1].get_lines()[0].get_ydata(),
                               [h.trust_weight for h in result.history])


def test_plot_convergence_panels_show_the_history(car):
    """Merit gap, virtual control with the defect, step and trust weight, each axis labelled."""
    _, result = car
    fig = plot_convergence(result)
    _render(fig)
    axes = fig.get_axes()
    assert [ax.get_ylabel() for ax in axes] == [
        "|merit - final merit|", "virtual control,\ndefect (scaled)", "step (scaled)", "trust weight"]

    def history(name):
        return np.array([getattr(h, name) for h in result.history], dtype=float)

    final = [h.merit for h in result.history if h.accepted][-1]
    panels = [
        {"merit gap": np.abs(history("merit") - final)},
        {"virtual control": history("virtual_control"), "nonlinear defect": history("defect")},
        {"step": history("step")},
        {"trust weight": history("trust_weight")},
    ]
    assert np.all(history("virtual_control") == 0)  # the car's subproblems all met the linearised dynamics
    for ax, expected in zip(axes, panels, strict=True):
        silent = [name for name, values in expected.items() if np.all(values == 0)]
        drawn = {name: values for name, values in expected.items() if name not in silent}
        curves = [line for line in ax.get_lines() if line.get_label() != "rejected"]
        assert len(curves) == len(drawn)
        for line, (name, values) in zip(curves, drawn.items(), strict=True):
            zeros = int(np.sum(values == 0))  # off the log scale: gaps, counted in the legend
            assert line.get_label() == (f"{name} (0 at {zeros} of {result.iterations}, not drawn)"
                                        if zeros else name)
            assert line.get_label() in _legend_texts(ax)
            np.testing.assert_allclose(line.get_ydata(), np.where(values > 0, values, np.nan))
        # A series that is zero throughout has no legend entry; the panel's title says it is 0.
        assert not any(name in text for name in silent for text in _legend_texts(ax))
        assert ax.get_title(loc="left") == (f"{', '.join(silent)}: 0 at every iteration (not drawn)"
                                            if silent else "")
    assert axes[1].get_title(loc="left") == "virtual control: 0 at every iteration (not drawn)"


@pytest.mark.parametrize("iterations", [3, 20])
def test_plot_convergence_has_integer_iteration_ticks(car, iterations):
    """matplotlib's own ticks would be 0.5, 1, 1.5, ... for 3 iterations and 2.5, 7.5, ... for 20 (the car at
    N = 100 takes 20)."""
    _, result = car
    first = dataclasses.replace(result, history=result.history[:iterations], iterations=iterations)
    fig = plot_convergence(first)
    _render(fig)
    ticks = [t for t in fig.get_axes()[-1].get_xticks() if 0.5 <= t <= iterations + 0.5]
    assert len(ticks) >= 3 and all(float(t).is_integer() for t in ticks), ticks


def test_a_virtual_control_that_is_not_zero_throughout_is_drawn():
    """Van der Pol's first subproblems need virtual control: its curve and legend entry are there."""
    result = seqcvx.solve(seqcvx.van_der_pol(50))
    assert 0 < max(h.virtual_control for h in result.history)
    ax = plot_convergence(result).get_axes()[1]
    assert any(text.startswith("virtual control") for text in _legend_texts(ax))
    assert ax.get_title(loc="left") == ""


def _marked(fig) -> bool:
    """Whether any line of the figure is drawn with markers only (the nodes)."""
    return any(line.get_linestyle() == "None" and line.get_marker() not in (None, "None", "", "x")
               and len(line.get_xdata()) > 2 for ax in fig.get_axes() for line in ax.get_lines())


@pytest.mark.parametrize(("N", "marked"), [(30, True), (100, True), (200, False), (1000, False)])
def test_node_markers_only_where_they_can_be_told_apart(N, marked):
    """Markers 3 points wide need 4.5 points between nodes: the 10-inch figure's axes (558 points) hold
    N = 100 of them, not 200; at N = 1000 they would be a solid band over the curve."""
    problem = seqcvx.double_integrator(N)
    u = seqcvx.models.double_integrator_control(problem.t[:-1] + 0.5 * problem.dt, 1.0, 1.0)[:, None]
    simulation = seqcvx.simulate(problem, u, samples=2)
    fig = plot_panels(problem, simulation, panels=[("p",), ("v",), ("a",)], x_nodes=simulation.x)
    assert _marked(fig) is marked
    labels = [label for ax in fig.get_axes() for label in _labels(ax)]
    assert ("p [m] (nodes)" in labels) is marked
    # The curves themselves are always drawn.
    assert "p [m]" in labels and "v [m/s]" in labels


def test_convergence_markers_follow_the_same_rule(car):
    """One marker per iteration on the trust weight's curve at 25 iterations; none at 400."""
    _, result = car
    assert plot_convergence(result).get_axes()[-1].get_lines()[0].get_marker() == "o"
    long = dataclasses.replace(result, history=[dataclasses.replace(result.history[-1], iteration=k)
                                                for k in range(1, 401)], iterations=400)
    trust = plot_convergence(long).get_axes()[-1].get_lines()[0]
    assert trust.get_marker() in (None, "None", "") and len(trust.get_xdata()) == 400


def test_plot_convergence_handles_failed_subproblems(car):
    _, result = car
    history = list(result.history)
    history[1] = dataclasses.replace(history[1], merit=math.nan, virtual_control=math.nan,
                                     defect=math.nan, rho=math.nan, accepted=False)
    broken = dataclasses.replace(result, history=history)
    fig = plot_convergence(broken)
    for ax in fig.get_axes():
        assert len(ax.get_lines()[0].get_xdata()) == result.iterations
        assert "subproblem failed" in _legend_texts(ax)
    merit = fig.get_axes()[0].get_lines()[0].get_ydata()
    assert np.isnan(merit[1])
    _render(fig)


def _example():
    spec = importlib.util.spec_from_file_location("example_electric_car", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_example_main(tmp_path, capsys):
    """The example prints the pulse, the command line's summary and the fresh check, and saves three PNGs."""
    assert _example().main(["--nodes", "50", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for name in ("electric_car_pulse.png", "electric_car_optimum.png", "electric_car_convergence.png"):
        path = tmp_path / name
        assert path.is_file() and path.stat().st_size > 0
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"  {path}\n" in out

    result = seqcvx.solve(seqcvx.electric_car(50))
    summary = "\n".join(car_summary(result, distance=100.0))
    # The summary block is the command line's, line for line (the wall times differ from run to run).
    timeless = re.compile(r"wall time .*")
    assert timeless.sub("", summary) in timeless.sub("", out)
    assert out.startswith("Seed pulse (N = 50):\n") and "CONVERGED" in out
    assert out.rstrip().splitlines()[-1].startswith("OK: optimum confirmed by a fresh re-simulation")


@pytest.mark.slow  # the example's solve and three figures again: 3 s
def test_example_fails_when_the_fresh_re_simulation_disagrees(tmp_path, capsys, monkeypatch):
    """Exit 1 when a fresh re-simulation does not confirm the energy, even after a successful solve."""
    module = _example()
    simulate = seqcvx.simulate

    calls = []

    def off_by_a_millijoule(problem, u, **options):
        simulation = simulate(problem, u, **options)
        calls.append(u)
        if len(calls) == 2:  # the fresh check of the optimum (the first call simulates the seed pulse)
            simulation.x[-1, 3] += 1e-3
        return simulation

    monkeypatch.setattr(module.seqcvx, "simulate", off_by_a_millijoule)
    assert module.main(["--nodes", "20", "--out", str(tmp_path)]) == 1
    assert len(calls) == 2
    assert "FAILED: a fresh re-simulation's energy differs from the nodes by 1.000e-03 kJ" in capsys.readouterr().out


@pytest.fixture(scope="module")
def swing():
    """The double integrator re-simulated under its exact optimal control (no solve): a path in (p, v)."""
    problem = seqcvx.double_integrator(30)
    u = seqcvx.models.double_integrator_control(problem.t[:-1] + 0.5 * problem.dt, 1.0, 1.0)[:, None]
    return problem, seqcvx.simulate(problem, u)


def test_plot_path_draws_the_path_its_ends_the_zones_and_the_goal(swing):
    problem, simulation = swing
    zones = [(0.3, 1.2, 0.2), (0.7, 0.4, 0.1)]
    fig = plot_path(problem, simulation, "p", "v", x_nodes=simulation.x, keep_out=zones, goal=(1.0, 0.0))
    _render(fig)
    (ax,) = fig.get_axes()
    lines = {line.get_label(): line for line in ax.get_lines()}
    np.testing.assert_allclose(lines["path (re-simulated)"].get_xdata(), simulation.x_fine[:, 0])
    np.testing.assert_allclose(lines["path (re-simulated)"].get_ydata(), simulation.x_fine[:, 1])
    np.testing.assert_allclose(lines["nodes"].get_xydata(), simulation.x)
    np.testing.assert_allclose(lines["start"].get_xydata(), [problem.x0])
    np.testing.assert_allclose(lines["end"].get_xydata(), [simulation.x_fine[-1]])
    np.testing.assert_allclose(lines["goal"].get_xydata(), [[1.0, 0.0]])
    circles = [patch for patch in ax.patches if isinstance(patch, Circle)]
    assert [(*c.center, c.radius) for c in circles] == zones
    assert _legend_texts(ax).count("keep-out zone") == 1
    assert ax.get_xlabel() == "p [m]" and ax.get_ylabel() == "v [m/s]"
    assert ax.get_aspect() == 1.0  # equal scales: the zones are round
    # The zones are inside the view even where the path does not reach.
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    assert x0 <= 0.1 and x1 >= 1.0 and y0 <= 0.0 and y1 >= 1.4


def test_plot_path_takes_indices_too_and_checks_its_arguments(swing):
    problem, simulation = swing
    by_index = plot_path(problem, simulation, 0, 1).get_axes()[0].get_lines()[0]
    np.testing.assert_allclose(by_index.get_xydata(), simulation.x_fine[:, :2])
    for bad, match in [(dict(x="q"), r"'x' must be a state's name \['p', 'v'\] or an index below 2, got 'q'"),
                       (dict(y=2), "'y' must be a state's name"),
                       (dict(keep_out=[(1.0, 2.0)]), r"'keep_out' item 0 must be a triple \(cx, cy, r\)"),
                       (dict(keep_out=[(0.0, 0.0, 1.0), (1.0, 2.0, -1.0)]), "'keep_out' item 1 must have a finite "
                                                                            "centre and a radius > 0"),
                       (dict(goal=(1.0, 2.0, 3.0)), r"'goal' must be a finite pair \(x, y\)"),
                       (dict(x_nodes=simulation.x[:-1]), "'x_nodes' must have shape")]:
        arguments = dict(x="p", y="v") | bad
        with pytest.raises(ValueError, match=match):
            plot_path(problem, simulation, arguments.pop("x"), arguments.pop("y"), **arguments)


@pytest.mark.parametrize(("N", "marked"), [(30, True), (1000, False)])
def test_result_plot_path_marks_the_nodes_while_they_can_be_seen(N, marked):
    result = seqcvx.solve(seqcvx.double_integrator(N))
    fig = result.plot_path("p", "v", keep_out=[(0.5, 1.0, 0.1)])
    labels = _labels(fig.get_axes()[0])
    assert ("nodes" in labels) is marked and "start" in labels and "end" in labels
    np.testing.assert_allclose(fig.get_axes()[0].get_lines()[0].get_ydata(), result.simulation.x_fine[:, 1])


def test_plots_does_not_import_result():
    """result.py imports plots (for Result.plot and Result.plot_path), so plots must not import result."""
    import ast

    tree = ast.parse(Path(seqcvx.results.plots.__file__).read_text(encoding="utf-8"))
    imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    imported |= {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
    assert not {"result", "seqcvx.results.result"} & imported, imported
