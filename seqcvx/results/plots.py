"""Matplotlib figures of simulations, solutions and convergence histories.

Every function returns a new :class:`matplotlib.figure.Figure`, created
without pyplot (so nothing is registered with a GUI backend, nothing needs
closing and ``plt.show()`` is never called); save it with ``fig.savefig(path)``.
The figures use matplotlib's constrained layout, which keeps the title, the axes'
labels and the legends beside the axes clear of each other at any figure size.

Angles: a state whose unit is an angle (:data:`ANGLE_UNITS`: ``"rad"`` or ``"deg"``) and
whose drawn range exceeds one turn (a wheel or a heading that turns several times) is
drawn wrapped into (−π, π] (or (−180, 180]), the line broken where it wraps instead of
joined by a vertical stroke across the panel; an angle that stays within a turn (a
pendulum swung up from 0 to π) is drawn as it is.  ``wrap_angles=`` of
:func:`plot_panels` and :func:`plot_result` chooses otherwise (see :func:`plot_panels`).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from matplotlib.ticker import MaxNLocator

if TYPE_CHECKING:
    from ..problem.problem import Problem
    from ..transcription.simulate import Simulation

__all__ = ["plot_panels", "plot_result", "plot_phases", "plot_convergence", "plot_path", "ANGLE_UNITS"]

#: The units of an angle, each with the size of one turn in it: a state in one of them may be drawn wrapped.
ANGLE_UNITS: dict[str, float] = {"rad": 2.0 * math.pi, "deg": 360.0}
#: Tick labels of a panel of wrapped angles, by unit: every quarter turn from -1/2 to 1/2 turn.
_ANGLE_TICKS = {"rad": ("−π", "−π/2", "0", "π/2", "π"), "deg": ("−180", "−90", "0", "90", "180")}

_BOUND_STYLE = {"color": "0.5", "linestyle": "--", "linewidth": 1.0}
#: Legends sit to the right of the axes so they never hide a curve.
_LEGEND = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "fontsize": "small", "borderaxespad": 0.0}
#: Diameter of the node (and iteration) markers [points].
_MARKER_SIZE = 3.0
#: Markers are drawn only if neighbouring ones are this many diameters apart along the axes' width
#: (on the default 10-inch figure: up to about 120 intervals).
_MARKER_SPACING = 1.5


class _Solution(Protocol):
    """What the figures read from a solution (a :class:`seqcvx.Result`, solved or loaded).

    Written out here so that this module does not import :mod:`seqcvx.results.result`, which imports it.
    """

    x: np.ndarray
    cost: float
    status: enum.Enum
    iterations: int
    history: Sequence
    simulation: Simulation
    solver: str


def _label(name: str, unit: str) -> str:
    return f"{name} [{unit}]" if unit else name


def _normalise_panels(panels: Sequence[Sequence[str]] | Sequence[str]) -> list[tuple[str, ...]]:
    """Turn ``panels`` into a list of name tuples; a bare string is a one-name panel."""
    if isinstance(panels, str):
        raise ValueError(f"'panels' must be a sequence of panels, e.g. [({panels!r},)], not a string.")
    result = []
    for k, panel in enumerate(panels):
        names = (panel,) if isinstance(panel, str) else tuple(panel)
        if not names:
            raise ValueError(f"panel {k} of 'panels' names nothing.")
        result.append(tuple(str(name) for name in names))
    if not result:
        raise ValueError("'panels' must contain at least one panel.")
    return result


def _markers_visible(ax: Axes, count: int) -> bool:
    """Whether ``count`` markers spread evenly over the width of ``ax`` can be told apart."""
    width = ax.get_position().width * ax.get_figure().get_figwidth() * 72.0  # points
    return count <= 1 or width / (count - 1) >= _MARKER_SPACING * _MARKER_SIZE


def _legend(ax: Axes) -> None:
    """The legend to the right of ``ax``, if anything in it has a label."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**_LEGEND)


def _draw_bounds(ax: Axes, name: str, lower: float, upper: float) -> None:
    """Dashed grey horizontal lines at the finite bounds (one legend entry per variable)."""
    first = True
    for value in (lower, upper):
        if math.isfinite(value):
            ax.axhline(value, label=f"{name} bounds" if first else f"_{name} bound", **_BOUND_STYLE)
            first = False


def _nodes(problem: Problem, x_nodes: np.ndarray | None) -> np.ndarray | None:
    """``x_nodes`` as a float array of shape (N + 1, n_x), or None; a ValueError for another shape."""
    if x_nodes is None:
        return None
    x_nodes = np.asarray(x_nodes, dtype=float)
    if x_nodes.shape != (problem.N + 1, problem.n_x):
        raise ValueError(f"'x_nodes' must have shape ({problem.N + 1}, {problem.n_x}), got {x_nodes.shape}.")
    return x_nodes


def _wrapped_states(problem: Problem, curves: np.ndarray, wrap_angles: bool | str | Sequence[str] | None,
                    ) -> dict[int, str]:
    """The states drawn wrapped, by index, with their angle unit.

    ``curves`` (M, n_x) are the drawn values (the dense curve, and the nodes where they are drawn); for
    ``wrap_angles`` see :func:`plot_panels`.
    """
    angles = {j: unit for j, unit in enumerate(problem.state_units) if unit in ANGLE_UNITS}
    if wrap_angles is None:
        return {j: unit for j, unit in angles.items() if np.ptp(curves[:, j]) > ANGLE_UNITS[unit]}
    if isinstance(wrap_angles, bool):
        return angles if wrap_angles else {}
    names = [wrap_angles] if isinstance(wrap_angles, str) else list(wrap_angles)
    chosen = {}
    for name in names:
        if name not in problem.state_names:
            raise ValueError(f"'wrap_angles' names {name!r}, not a state {list(problem.state_names)}.")
        j = problem.state_names.index(name)
        if j not in angles:
            raise ValueError(f"'wrap_angles' names {name!r}, whose unit {problem.state_units[j]!r} is not an angle "
                             f"({' or '.join(map(repr, ANGLE_UNITS))}).")
        chosen[j] = angles[j]
    return chosen


def _wrap(values: np.ndarray, unit: str) -> tuple[np.ndarray, np.ndarray]:
    """``values`` of an angle in ``unit`` wrapped into (−½ turn, ½ turn], and the number of turns taken off each."""
    turn = ANGLE_UNITS[unit]
    turns = np.ceil((values - 0.5 * turn) / turn)
    return values - turns * turn, turns


def _wrapped_curve(t: np.ndarray, values: np.ndarray, unit: str) -> tuple[np.ndarray, np.ndarray]:
    """The curve ``(t, values)`` of an angle wrapped into (−½ turn, ½ turn] and broken where it wraps: between
    two samples in different turns it runs to the edge it leaves by, a NaN breaks it, and it comes back in at
    the opposite edge (at the times, linearly interpolated, of the first and the last crossing)."""
    turn = ANGLE_UNITS[unit]
    wrapped, turns = _wrap(values, unit)
    jumps = np.flatnonzero(np.diff(turns))
    if not jumps.size:
        return t, wrapped
    t_parts, y_parts, start = [], [], 0
    for i in jumps:
        up = 1.0 if turns[i + 1] > turns[i] else -1.0
        leave, enter = (turns[i] + 0.5 * up) * turn, (turns[i + 1] - 0.5 * up) * turn  # the levels crossed
        at = t[i] + (np.array([leave, enter]) - values[i]) / (values[i + 1] - values[i]) * (t[i + 1] - t[i])
        t_parts += [t[start : i + 1], [at[0], at[0], at[1]]]
        y_parts += [wrapped[start : i + 1], [0.5 * up * turn, np.nan, -0.5 * up * turn]]
        start = i + 1
    return np.concatenate([*t_parts, t[start:]]), np.concatenate([*y_parts, wrapped[start:]])


def _angle_axis(ax: Axes, unit: str) -> None:
    """Ticks at every quarter turn from −½ to ½ turn, and the limits just beyond, for a wrapped angle's panel."""
    half = 0.5 * ANGLE_UNITS[unit]
    ax.set_yticks(np.linspace(-half, half, 5), _ANGLE_TICKS[unit])
    ax.set_ylim(-1.08 * half, 1.08 * half)


def plot_panels(
    problem: Problem,
    simulation: Simulation,
    *,
    panels: Sequence[Sequence[str]],
    title: str | None = None,
    x_nodes: np.ndarray | None = None,
    wrap_angles: bool | str | Sequence[str] | None = None,
) -> Figure:
    """Stacked panels of states and controls against time.

    Controls are drawn as zero-order-hold steps; states as the dense curve of
    the re-simulation (``simulation.t_fine``, ``simulation.x_fine``), with
    markers at the nodes when ``x_nodes`` is given and the nodes are far enough
    apart to be seen (1.5 marker diameters along the axes: up to about N = 120;
    none at N = 1000, where they would merge into a band over the curve).  Finite
    bounds from ``problem.x_bounds`` and ``problem.u_bounds`` are dashed grey lines.
    An angle state may be drawn wrapped (see ``wrap_angles``): into (−π, π] for
    ``"rad"``, (−180, 180] for ``"deg"``, the curve broken by a gap where it wraps,
    its nodes wrapped too, its legend entry saying so; its bounds, which hold for the
    angle unwrapped, are then not drawn, and a panel of wrapped angles alone has its
    ticks at every quarter turn.

    Parameters
    ----------
    problem : Problem
        Supplies names, units, bounds and the node times.
    simulation : Simulation
        A re-simulation of ``problem`` (from :func:`~seqcvx.simulate`).
    panels : sequence of sequence of str
        One entry per panel, top to bottom, each naming the states and/or
        controls drawn in it, e.g. ``[("p",), ("i", "omega"), ("x",), ("e",)]``.
        A bare string is taken as a one-name panel.  Names are looked up among
        the states first, then the controls.
    title : str, optional
        Figure title; defaults to ``problem.name``.
    x_nodes : ndarray, shape (N + 1, n_x), optional
        Node states (for example a solution's ``x``) marked on the state curves
        where the markers can be seen; none by default.
    wrap_angles : bool, str, sequence of str or None
        Which angle states (unit in :data:`ANGLE_UNITS`) are drawn wrapped.  None (the
        default): those whose drawn range (the curve and the nodes) exceeds one turn;
        True: every angle state; False: none; a state's name or a sequence of names:
        those (each must be an angle state).

    Returns
    -------
    matplotlib.figure.Figure
        One axes per panel, sharing the time axis.

    Raises
    ------
    ValueError
        If a panel names something that is neither a state nor a control, if
        ``panels`` is empty, if the shapes of ``simulation`` or ``x_nodes``
        do not match ``problem``, or if ``wrap_angles`` names something that is
        not an angle state.
    """
    layout = _normalise_panels(panels)
    states = {name: j for j, name in enumerate(problem.state_names)}
    controls = {name: j for j, name in enumerate(problem.control_names)}
    for names in layout:
        for name in names:
            if name not in states and name not in controls:
                raise ValueError(
                    f"unknown name {name!r} in 'panels': not a state {list(problem.state_names)} "
                    f"nor a control {list(problem.control_names)}."
                )
    t = np.asarray(simulation.t, dtype=float)
    u = np.asarray(simulation.u, dtype=float)
    if t.shape != (problem.N + 1,) or u.shape != (problem.N, problem.n_u):
        raise ValueError(
            f"'simulation' does not match the problem: t {t.shape} and u {u.shape}, expected "
            f"({problem.N + 1},) and ({problem.N}, {problem.n_u})."
        )
    x_nodes = _nodes(problem, x_nodes)

    fig = Figure(figsize=(10.0, 1.0 + 2.1 * len(layout)), layout="constrained")
    axes = fig.subplots(len(layout), 1, sharex=True, squeeze=False)
    axes = axes[:, 0]
    if x_nodes is not None and not _markers_visible(axes[0], problem.N + 1):
        x_nodes = None
    x_fine = np.asarray(simulation.x_fine, dtype=float)
    wrapped = _wrapped_states(problem, x_fine if x_nodes is None else np.vstack([x_fine, x_nodes]), wrap_angles)
    u_step = np.vstack([u, u[-1:]])  # repeat the last value so the final interval is drawn
    for ax, names in zip(axes, layout, strict=True):
        labels = []
        for name in names:
            if name in states:
                j = states[name]
                unit = wrapped.get(j)
                label = _label(name, problem.state_units[j])
                labels.append(label if unit is None else f"{label} (wrapped)")
                curve = (simulation.t_fine, x_fine[:, j]) if unit is None else \
                    _wrapped_curve(simulation.t_fine, x_fine[:, j], unit)
                (line,) = ax.plot(*curve, label=label if unit is None else
                                  f"{label}, wrapped to ({_ANGLE_TICKS[unit][0]}, {_ANGLE_TICKS[unit][-1]}]")
                if x_nodes is not None:
                    nodes = x_nodes[:, j] if unit is None else _wrap(x_nodes[:, j], unit)[0]
                    ax.plot(t, nodes, "o", markersize=_MARKER_SIZE, color=line.get_color(), label=f"{label} (nodes)")
                if unit is None:
                    _draw_bounds(ax, name, problem.x_bounds[0][j], problem.x_bounds[1][j])
            else:
                j = controls[name]
                label = _label(name, problem.control_units[j])
                labels.append(label)
                ax.step(t, u_step[:, j], where="post", label=label)
                _draw_bounds(ax, name, problem.u_bounds[0][j], problem.u_bounds[1][j])
        units = {wrapped.get(states.get(name, -1)) for name in names}
        if len(units) == 1 and None not in units:  # wrapped angles of one unit alone
            _angle_axis(ax, units.pop())
        ax.set_ylabel(", ".join(labels))
        ax.grid(True, alpha=0.4)
        _legend(ax)
    axes[-1].set_xlabel("Time [s]")
    axes[-1].set_xlim(t[0], t[-1])
    fig.suptitle(problem.name if title is None else title)
    return fig


def plot_result(
    result: _Solution,
    problem: Problem,
    *,
    panels: Sequence[Sequence[str]] | None = None,
    title: str | None = None,
    wrap_angles: bool | str | Sequence[str] | None = None,
) -> Figure:
    """Plot a solution: its re-simulation, with the solution's nodes marked.

    Parameters
    ----------
    result : Result
        A solution from :func:`~seqcvx.solve`.
    problem : Problem
        The problem that was solved.
    panels : sequence of sequence of str, optional
        As in :func:`plot_panels`; by default one panel per control, then one
        per state.
    title : str, optional
        Figure title; defaults to the problem name, the cost and the status.
    wrap_angles : bool, str, sequence of str or None
        Which angle states are drawn wrapped into (−π, π] (or (−180, 180]); None (the default):
        those whose drawn range exceeds one turn (see :func:`plot_panels`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if panels is None:
        panels = [(name,) for name in problem.control_names] + [(name,) for name in problem.state_names]
    if title is None:
        title = f"{problem.name}: cost {float(result.cost):.6g} ({result.status.name.lower()})"
    return plot_panels(problem, result.simulation, panels=panels, title=title, x_nodes=result.x,
                       wrap_angles=wrap_angles)


def plot_phases(views: Sequence, *, title: str) -> Figure:
    """Every phase of a multi-phase solution on one time axis: a panel per control name, then per state name
    (the phases' own names: a state of the same name in several phases is one curve, broken at the junctions
    where a link makes it jump), each phase's re-simulated curve, nodes and controls over its own time span, the
    junctions dotted.

    Parameters
    ----------
    views : sequence of PhaseView
        The phases (:func:`seqcvx.results.phase_views.phase_views`).
    title : str
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    controls = list(dict.fromkeys(name for view in views for name in view.control_names))
    states = list(dict.fromkeys(name for view in views for name in view.state_names))
    names = [("u", name) for name in controls] + [("x", name) for name in states]
    fig = Figure(figsize=(10.0, 1.0 + 2.1 * len(names)), layout="constrained")
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    colours = [f"C{i % 10}" for i in range(len(views))]
    for ax, (kind, name) in zip(axes, names, strict=True):
        for view, colour in zip(views, colours, strict=True):
            own = view.control_names if kind == "u" else view.state_names
            if name not in own:
                continue
            j = own.index(name)
            if kind == "u":
                ax.step(view.t, np.append(view.u[:, j], view.u[-1, j]), where="post", color=colour, label=view.name)
            else:
                ax.plot(view.t_fine, view.x_fine[:, j], color=colour, label=view.name)
                if _markers_visible(ax, len(views) * view.t.size):
                    ax.plot(view.t, view.x[:, j], "o", markersize=_MARKER_SIZE, color=colour)
        for view in views[1:]:
            ax.axvline(view.start, color="0.6", linestyle=":", linewidth=1.0)
        units = {u for view in views for n, u in zip(view.control_names if kind == "u" else view.state_names,
                                                     view.control_units if kind == "u" else view.state_units,
                                                     strict=True) if n == name}
        ax.set_ylabel(_label(name, units.pop() if len(units) == 1 else ""))
        ax.grid(True, alpha=0.4)
        _legend(ax)
    axes[-1].set_xlabel("Time [s]")
    axes[-1].set_xlim(views[0].t[0], views[-1].t[-1])
    fig.suptitle(title)
    return fig


def _state_index(problem: Problem, state: str | int, name: str) -> int:
    """The index of ``state`` (a state's name or index) among the problem's states; a ValueError otherwise."""
    if isinstance(state, (int, np.integer)) and not isinstance(state, bool):
        if 0 <= state < problem.n_x:
            return int(state)
    elif state in problem.state_names:
        return problem.state_names.index(state)
    raise ValueError(f"'{name}' must be a state's name {list(problem.state_names)} or an index below "
                     f"{problem.n_x}, got {state!r}.")


def _circles(keep_out: Sequence[Sequence[float]]) -> list[tuple[float, float, float]]:
    """``keep_out`` as (cx, cy, r) triples of finite numbers with r > 0; a ValueError naming the bad item."""
    circles = []
    for k, zone in enumerate(keep_out):
        try:
            cx, cy, r = (float(value) for value in zone)
        except (TypeError, ValueError):
            raise ValueError(f"'keep_out' item {k} must be a triple (cx, cy, r), got {zone!r}.") from None
        if not (math.isfinite(cx) and math.isfinite(cy) and math.isfinite(r) and r > 0):
            raise ValueError(f"'keep_out' item {k} must have a finite centre and a radius > 0, got {zone!r}.")
        circles.append((cx, cy, r))
    return circles


def plot_path(
    problem: Problem,
    simulation: Simulation,
    x: str | int,
    y: str | int,
    *,
    x_nodes: np.ndarray | None = None,
    keep_out: Sequence[Sequence[float]] = (),
    goal: Sequence[float] | None = None,
    title: str | None = None,
) -> Figure:
    """One state against another, e.g. the x-y path of a vehicle, with keep-out zones drawn as circles.

    The path is the dense curve of the re-simulation (``simulation.x_fine``), on
    equal scales; its start and end are marked, the nodes too when ``x_nodes`` is
    given and they can be told apart (as in :func:`plot_panels`).

    Parameters
    ----------
    problem : Problem
        Supplies the states' names and units.
    simulation : Simulation
        A re-simulation of ``problem`` (from :func:`~seqcvx.simulate`, or a result's ``simulation``).
    x : str or int
        The state on the horizontal axis: its name or its index.
    y : str or int
        The state on the vertical axis: its name or its index.
    x_nodes : ndarray, shape (N + 1, n_x), optional
        Node states (for example a solution's ``x``) marked on the path; none by default.
    keep_out : sequence of (float, float, float)
        Circular zones ``(cx, cy, r)`` in the units of ``x`` and ``y``, drawn as shaded discs;
        none by default.
    goal : (float, float), optional
        A target point ``(x, y)`` to mark, so that one sees whether the path ends there; none by default.
    title : str, optional
        Figure title; defaults to ``problem.name``.

    Returns
    -------
    matplotlib.figure.Figure
        One axes with the path as its first line.

    Raises
    ------
    ValueError
        If ``x`` or ``y`` is not a state, a zone of ``keep_out`` is not ``(cx, cy, r)`` with
        ``r > 0``, ``goal`` is not a pair, or ``x_nodes`` does not have the problem's shape.
    """
    jx, jy = _state_index(problem, x, "x"), _state_index(problem, y, "y")
    zones = _circles(keep_out)
    if goal is not None:
        goal = np.asarray(goal, dtype=float)
        if goal.shape != (2,) or not np.all(np.isfinite(goal)):
            raise ValueError(f"'goal' must be a finite pair (x, y), got {goal!r}.")
    x_nodes = _nodes(problem, x_nodes)
    fine = np.asarray(simulation.x_fine, dtype=float)
    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    ax = fig.subplots()
    (line,) = ax.plot(fine[:, jx], fine[:, jy], label="path (re-simulated)")
    if x_nodes is not None and _markers_visible(ax, problem.N + 1):
        ax.plot(x_nodes[:, jx], x_nodes[:, jy], "o", markersize=_MARKER_SIZE, color=line.get_color(),
                label="nodes")
    for k, (cx, cy, r) in enumerate(zones):
        ax.add_patch(Circle((cx, cy), r, facecolor="tab:red", edgecolor="tab:red", alpha=0.25,
                            label="keep-out zone" if k == 0 else "_zone"))
    ax.plot(*fine[0, [jx, jy]], "o", color="tab:green", markersize=8, label="start", linestyle="none")
    ax.plot(*fine[-1, [jx, jy]], "s", color="black", markersize=7, label="end", linestyle="none")
    if goal is not None:
        ax.plot(*goal, "*", color="tab:orange", markersize=12, markeredgecolor="black", label="goal",
                linestyle="none")
    ax.set_xlabel(_label(problem.state_names[jx], problem.state_units[jx]))
    ax.set_ylabel(_label(problem.state_names[jy], problem.state_units[jy]))
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.4)
    _legend(ax)
    fig.suptitle(problem.name if title is None else title)
    return fig


def _positive(values: np.ndarray) -> np.ndarray:
    """Values for a log axis: non-positive and non-finite entries become NaN (gaps)."""
    return np.where(np.isfinite(values) & (values > 0), values, np.nan)


def plot_convergence(result: _Solution) -> Figure:
    """Convergence history of a solve, one point per iteration, on log scales.

    Four panels against the iteration number (integer ticks): the merit's distance
    to the final merit ``|merit - final merit|`` (the final merit is that of the
    last accepted iterate, so its own point is a gap), the largest virtual control
    together with the largest nonlinear defect, the step, and the proximal trust
    weight.  Zeros cannot be drawn on a log scale: they are gaps too, and a curve's
    legend entry says at how many iterations it is 0.  A series that is 0 at every
    iteration (the virtual control, when every subproblem met the linearised
    dynamics exactly) is not drawn and has no legend entry: the panel's title says
    so.  Rejected iterations are marked with red crosses on the panel's first curve;
    iterations whose subproblem failed (NaN entries) are gaps in the curves and
    marked by dotted vertical lines.  Markers sit on the curves while they can be
    told apart (as for the nodes in :func:`plot_panels`).

    Parameters
    ----------
    result : Result
        A result from :func:`~seqcvx.solve` (or :func:`~seqcvx.load_result`).

    Returns
    -------
    matplotlib.figure.Figure
        Four axes; in each, every curve holds one point per iteration.
    """
    history = result.history
    it = np.array([h.iteration for h in history], dtype=float)
    merit = np.array([h.merit for h in history], dtype=float)
    accepted = np.array([h.accepted for h in history], dtype=bool)
    failed = ~np.isfinite(merit)
    good = accepted & ~failed
    final = merit[good][-1] if good.any() else (np.nanmin(merit) if (~failed).any() else np.nan)
    series = [
        ("|merit - final merit|", [("merit gap", np.abs(merit - final))]),
        ("virtual control,\ndefect (scaled)", [
            ("virtual control", np.array([h.virtual_control for h in history], dtype=float)),
            ("nonlinear defect", np.array([h.defect for h in history], dtype=float)),
        ]),
        ("step (scaled)", [("step", np.array([h.step for h in history], dtype=float))]),
        ("trust weight", [("trust weight", np.array([h.trust_weight for h in history], dtype=float))]),
    ]
    fig = Figure(figsize=(10.0, 9.0), layout="constrained")
    axes = fig.subplots(len(series), 1, sharex=True)
    rejected = ~accepted & ~failed
    markers = _markers_visible(axes[0], len(it))
    for ax, (ylabel, lines) in zip(axes, series, strict=True):
        silent = [label for label, values in lines if len(values) and np.all(values == 0)]
        drawn = [(label, values) for label, values in lines if label not in silent]
        if silent:
            ax.set_title(f"{', '.join(silent)}: 0 at every iteration (not drawn)", loc="left", fontsize="small")
        for k, (label, values) in enumerate(drawn):
            shown = _positive(values)
            zeros = int(np.count_nonzero(values == 0))
            if zeros:
                label = f"{label} (0 at {zeros} of {len(values)}, not drawn)"
            ax.plot(it, shown, marker=("o" if k == 0 else "s") if markers else None, markersize=_MARKER_SIZE,
                    linestyle="-" if k == 0 else ":", label=label)
            if k == 0 and rejected.any():
                ax.plot(it[rejected], shown[rejected], "x", color="tab:red", markersize=7,
                        markeredgewidth=1.5, label="rejected")
        first_failure = True
        for x in it[failed]:
            ax.axvline(x, color="tab:red", linestyle=":", linewidth=1.0,
                       label="subproblem failed" if first_failure else "_failed")
            first_failure = False
        if np.any(np.isfinite(np.concatenate([_positive(v) for _, v in lines]))):
            ax.set_yscale("log")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.4)
        _legend(ax)
    axes[-1].set_xlabel("Iteration")
    axes[-1].xaxis.set_major_locator(MaxNLocator(integer=True))
    if len(it):
        axes[-1].set_xlim(0.5, it[-1] + 0.5)
    fig.suptitle(f"Convergence ({result.solver}): {result.status.name.lower()}, "
                 f"{result.iterations} iterations")
    return fig


def plot_refinement(refinement: object, path: object = None) -> Figure:
    """A mesh refinement (:class:`~seqcvx.refinement.refine.Refinement`): the last mesh's controls over its nodes,
    its node density (intervals per second, against the first mesh's), and each mesh's intervals and estimate.

    Parameters
    ----------
    refinement : Refinement
        What :func:`~seqcvx.refine` returned.
    path : str or Path, optional
        Where to save the figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    result, meshes = refinement.result, refinement.meshes  # type: ignore[attr-defined]
    problem = result.problem
    fig = Figure(figsize=(10.0, 8.0), layout="constrained")
    top, middle, bottom = fig.subplots(3, 1)
    for j, name in enumerate(problem.control_names):
        top.step(result.t, np.append(result.u[:, j], result.u[-1, j]), where="post", label=name)
    for t in result.t:
        top.axvline(t, color="0.85", linewidth=0.5, zorder=0)
    top.set_ylabel("controls")
    top.set_xlim(result.t[0], result.t[-1])
    _legend(top)
    first = meshes[0].grid * result.t[-1]
    for times, style, label in ((first, "--", f"first mesh, N = {meshes[0].N}"),
                                (result.t, "-", f"last mesh, N = {meshes[-1].N}")):
        middle.step(times, np.append(1.0 / np.diff(times), 1.0 / (times[-1] - times[-2])), where="post",
                    linestyle=style, label=label)
    middle.set_yscale("log")
    middle.set_ylabel("intervals per second")
    middle.set_xlabel("Time [s]")
    middle.set_xlim(result.t[0], result.t[-1])
    middle.grid(True, alpha=0.4)
    _legend(middle)
    number = np.arange(1, len(meshes) + 1)
    bottom.plot(number, [mesh.N for mesh in meshes], "o-", label="intervals N")
    bottom.plot(number, [mesh.estimate for mesh in meshes], "s-", label="estimate")
    bottom.axhline(refinement.tolerance, color="0.5", linestyle=":", label="tolerance")  # type: ignore[attr-defined]
    bottom.set_yscale("log")
    bottom.set_xlabel("mesh")
    bottom.xaxis.set_major_locator(MaxNLocator(integer=True))
    bottom.grid(True, alpha=0.4)
    _legend(bottom)
    fig.suptitle(f"{problem.name}: mesh refinement, cost {float(result.cost):.10g}")
    if path is not None:
        fig.savefig(path)
    return fig
