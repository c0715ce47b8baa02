"""The evaluation engines (issue 19): CasADi's traced flows, Jacobians and second derivatives against numpy's and
against differences, the fallback where the dynamics do not trace, the compiled C and its cache, and the same
answers from both engines."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import cvxpy as cp
import numpy as np
import pytest

import seqcvx
from seqcvx import Status
from seqcvx.evaluation.casadi_flow import CasadiEngine
from seqcvx.evaluation.compiled import CompiledFunction, library_path
from seqcvx.evaluation.numpy_flow import NumpyEngine
from seqcvx.evaluation.tracing import trace
from seqcvx.iteration.curvature import (
    block_gradients,
    exact_hessians_apply,
    exact_lagrangian_curvature,
    lagrangian_curvature,
)
from seqcvx.iteration.guess import initial_reference
from seqcvx.models import particle_steering, robot_arm, rocket_landing, unicycle_keep_out
from seqcvx.transcription.discretize import _Unchecked, discretize, discretize_many
from seqcvx.transcription.flow_model import FlowModel
from seqcvx.transcription.path import ConstraintPoints, linearise_constraints

#: Problems with every kind of extended control: plain controls (the car, the robot arm), parameters (the car's
#: gear ratio), a free final time (particle steering), path constraints (the unicycle, the rocket).
BUILDERS = {
    "car": lambda: seqcvx.electric_car(20),
    "car_gear_ratio": lambda: seqcvx.electric_car(20, gear_ratio_bounds=(5.0, 15.0)),
    "robot_arm": lambda: robot_arm(20),
    "particle_steering": lambda: particle_steering(20),
    "unicycle_keep_out": lambda: unicycle_keep_out(20),
    "rocket_landing": lambda: rocket_landing(20),
}


#: Problems with rows between the nodes: the car's current bound and the unicycle's keep-out zones there.
BETWEEN = {
    "car_between_nodes": lambda: seqcvx.electric_car(12, between_nodes=True),
    "unicycle_between_nodes": lambda: unicycle_keep_out(12, between_nodes=True),
}


def _reference(problem: seqcvx.Problem, seed: int = 0) -> tuple[FlowModel, np.ndarray, np.ndarray]:
    """A point off any solution: node states and extended controls spread about the scales."""
    rng = np.random.default_rng(seed)
    model = FlowModel(problem)
    x = (0.3 + 0.2 * rng.standard_normal((problem.N + 1, problem.n_x))) * model.x_scale
    x[0] = problem.x0
    w = model.controls(problem.default_controls())
    w = w * (1.0 + 0.1 * rng.standard_normal(w.shape)) + 0.05 * model.w_scale * rng.standard_normal(w.shape)
    return model, x, w


@pytest.mark.parametrize("name", BUILDERS)
def test_casadi_flows_and_their_derivatives_are_numpys_to_rounding(name):
    problem = BUILDERS[name]()
    model, x, w = _reference(problem)
    h = model.dt / model.substeps
    numpy_values = NumpyEngine().variational_flow(_Unchecked(model), x[:-1], w, h, model.substeps, inner=True)
    casadi_values = CasadiEngine.for_problem(problem).variational_flow(model, x[:-1], w, h, model.substeps,
                                                                      inner=True)
    for ours, theirs in zip((*numpy_values[:3], *numpy_values[3]), (*casadi_values[:3], *casadi_values[3]),
                            strict=True):
        assert ours.shape == theirs.shape
        assert np.max(np.abs(ours - theirs)) <= 1e-12 * (1.0 + np.max(np.abs(ours)))
    # A step length per row (the points inside intervals): the same as numpy's too.
    fractions = np.linspace(0.1, 0.9, problem.N)[:, None] * h
    a = NumpyEngine().variational_flow(_Unchecked(model), x[:-1], w, fractions, model.substeps)
    b = CasadiEngine.for_problem(problem).variational_flow(model, x[:-1], w, fractions, model.substeps)
    assert all(np.allclose(p, q, rtol=1e-12, atol=1e-12) for p, q in zip(a, b, strict=True))


@pytest.mark.parametrize("name", ["robot_arm", "particle_steering"])
def test_a_flow_too_large_to_compile_takes_the_engines_jacobians_not_complex_step(name, tmp_path, monkeypatch):
    """Beyond COMPILE_LIMIT the flow is numpy's batched recursion, its stages' Jacobians the traced dynamics' (complex
    step's before): the same flows and derivatives to rounding, the user's dynamics never called on complex
    numbers."""
    import seqcvx.evaluation.compiled as compiled

    monkeypatch.setenv("SEQCVX_CACHE_DIR", str(tmp_path))  # (no library of an earlier run to load)
    monkeypatch.setattr(compiled, "COMPILE_LIMIT", 0)
    problem = BUILDERS[name]()
    model, x, w = _reference(problem)
    h = model.dt / model.substeps
    expected = NumpyEngine().variational_flow(_Unchecked(model), x[:-1], w, h, model.substeps, inner=True)
    engine = CasadiEngine(trace(problem), problem.free_final_time, problem.substeps)
    assert not engine.function("flow_inner").compilable
    user, complex_calls = problem.dynamics, []

    def watched(*args):
        complex_calls.extend(a for a in args if np.iscomplexobj(a))
        return user(*args)

    problem.dynamics = watched
    found = engine.variational_flow(FlowModel(problem), x[:-1], w, h, model.substeps, inner=True)
    assert not complex_calls
    for ours, theirs in zip((*expected[:3], *expected[3]), (*found[:3], *found[3]), strict=True):
        assert ours.shape == theirs.shape
        assert np.max(np.abs(ours - theirs)) <= 1e-12 * (1.0 + np.max(np.abs(ours)))


@pytest.mark.parametrize("name", BUILDERS)
def test_a_flow_hessian_too_large_to_compile_is_summed_over_its_stages_to_rounding(name, tmp_path, monkeypatch):
    """Beyond COMPILE_LIMIT the Hessians of λᵀΦ come from the stages' tangents and adjoints and the dynamics' own
    second derivatives (seqcvx.evaluation.adjoint_hessian): the whole flow's Hessian differentiated by CasADi to
    rounding, with plain controls, parameters and a free final time, one step length for all rows or one each."""
    import seqcvx.evaluation.compiled as compiled

    monkeypatch.setenv("SEQCVX_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(compiled, "COMPILE_LIMIT", 0)
    problem = BUILDERS[name]()
    model, x, w = _reference(problem)
    engine = CasadiEngine(trace(problem), problem.free_final_time, problem.substeps)
    assert not engine.function("dynamics_hessian").compilable
    support = engine._weighted_hessian_support()[1]  # the components f is not linear in: the contraction's rows
    assert np.all(np.diff(support) > 0) and support.size < problem.n_x + model.n_w
    if name == "car":
        assert support.tolist() == [0, 1, 4]  # i, ω and the voltage command: position and energy enter linearly
    lam = np.random.default_rng(3).standard_normal((problem.N, problem.n_x)) / model.x_scale
    for h in (model.dt / model.substeps, np.linspace(0.2, 1.0, problem.N)[:, None] * model.dt / model.substeps):
        whole = engine._hessians("dynamics_hessian", problem.N, x[:-1].T, w.T, np.reshape(h, (1, -1)), lam.T)
        # Its own forward sweep; the stages a flow from the same point recorded; a flow from elsewhere's, not used.
        fresh = engine.dynamics_hessians(x[:-1], w, h, lam)
        engine.variational_flow(FlowModel(problem), x[:-1], w, h, model.substeps)
        assert engine._recorded_stages(x[:-1], w, h) is not None
        recorded = engine.dynamics_hessians(x[:-1], w, h, lam)
        engine.variational_flow(FlowModel(problem), x[:-1] + 0.1 * model.x_scale, w, h, model.substeps)
        assert engine._recorded_stages(x[:-1], w, h) is None
        elsewhere = engine.dynamics_hessians(x[:-1], w, h, lam)
        for by_stages in (fresh, recorded, elsewhere):
            assert by_stages.shape == whole.shape
            assert np.max(np.abs(by_stages - whole)) <= 1e-12 * (1.0 + np.max(np.abs(whole)))


@pytest.mark.parametrize("name", BUILDERS)
def test_the_exact_hessians_are_central_differences_of_the_exact_jacobians(name):
    """d/dz_j of (λᵀ dΦ/dz) by central differences of the variational flow's Jacobians (exact themselves):
    agreement to 1e-6 relative; a Hessian made of the wrong weights or a transposed block would be off by O(1)."""
    problem = BUILDERS[name]()
    model, x, w = _reference(problem, seed=1)
    engine = CasadiEngine.for_problem(problem)
    h = model.dt / model.substeps
    lam = np.random.default_rng(2).standard_normal((problem.N, problem.n_x))
    H = engine.dynamics_hessians(x[:-1], w, h, lam)
    n, n_b = problem.n_x, problem.n_x + model.n_w
    z = np.concatenate([x[:-1], w], axis=1)
    scale = np.concatenate([model.x_scale, model.w_scale])
    differences = np.empty_like(H)
    for j in range(n_b):
        step = 1e-5 * scale[j]
        plus, minus = z.copy(), z.copy()
        plus[:, j] += step
        minus[:, j] -= step
        grads = []
        for point in (plus, minus):
            _, Sx, Sw = engine.variational_flow(model, point[:, :n], point[:, n:], h, model.substeps)
            grads.append(np.einsum("ki,kij->kj", lam, np.concatenate([Sx, Sw], axis=2)))
        differences[:, :, j] = (grads[0] - grads[1]) / (2 * step)
    size = np.max(np.abs(H), axis=(1, 2), keepdims=True)
    assert np.max(np.abs(H - differences) / (1.0 + size)) < 1e-6
    assert np.allclose(H, H.transpose(0, 2, 1), rtol=0, atol=1e-9 * (1.0 + np.max(np.abs(H))))
    if problem.n_g:
        eta = np.random.default_rng(3).standard_normal((problem.N + 1, problem.n_g))
        xs, ws = x, w[np.minimum(np.arange(problem.N + 1), problem.N - 1)]
        G = engine.path_hessians(xs, ws, eta)
        zs = np.concatenate([xs, ws], axis=1)
        path_differences = np.empty_like(G)
        for j in range(n_b):
            step = 1e-5 * scale[j]
            grads = []
            for sign in (1.0, -1.0):
                point = zs.copy()
                point[:, j] += sign * step
                u, p, _ = model.split(point[:, n:])
                Gx, Gu, *Gp = problem.path_jac(point[:, :n], u, p)
                full = np.zeros((len(point), problem.n_g, n_b))
                full[:, :, :n], full[:, :, n : n + problem.n_u] = Gx, Gu
                if Gp:
                    full[:, :, n + problem.n_u : n + problem.n_u + problem.n_p] = Gp[0]
                grads.append(np.einsum("ki,kij->kj", eta, full))
            path_differences[:, :, j] = (grads[0] - grads[1]) / (2 * step)
        assert np.max(np.abs(G - path_differences)) < 1e-5 * (1.0 + np.max(np.abs(G)))


#: Where the rows sit: the nodes only, and with the states inside the intervals and extra points.
INSIDE = ConstraintPoints(inner=True)
EXTRA = INSIDE.with_extra(np.array([2, 5, 5]), np.array([0.3, 0.77, 0.41]))


@pytest.mark.parametrize("name, points", [
    ("robot_arm", ConstraintPoints()), ("unicycle_keep_out", ConstraintPoints()),
    ("particle_steering", ConstraintPoints()),
    ("car_between_nodes", INSIDE), ("car_between_nodes", EXTRA), ("unicycle_between_nodes", EXTRA),
])
def test_the_exact_curvature_is_the_difference_curvature_to_its_truncation(name, points):
    """The whole convexified curvature, blocks and scales included, from the exact Hessians and from the forward
    differences the numpy engine uses: the same to the differences' O(FD_STEP) error, with rows at the nodes,
    inside the intervals (state bounds and path constraints at the Runge-Kutta steps) and at extra points."""
    problem = BETWEEN.get(name, BUILDERS.get(name))()
    model = FlowModel(problem, "casadi")
    x, w, _ = initial_reference(problem, model, None)  # the default guess's rollout: a point the iteration meets
    linear = discretize(model, x, w, inner=points.inner)
    rows = linearise_constraints(problem, model, x, w, linear, points)
    assert exact_hessians_apply(model, rows, points)
    rng = np.random.default_rng(5)
    lam = rng.standard_normal((problem.N, problem.n_x))
    mu = None if rows is None else np.abs(rng.standard_normal(rows.value.size))

    def gradients(xs, ws):
        linears = discretize_many(model, xs, ws, inner=points.inner)
        return np.stack([block_gradients(model, lin, linearise_constraints(problem, model, a, b, lin, points), lam, mu)
                         for a, b, lin in zip(xs, ws, linears, strict=True)])

    base = block_gradients(model, linear, rows, lam, mu)
    differences = lagrangian_curvature(model, x, w, base, gradients)
    exact = exact_lagrangian_curvature(model, x, w, lam, mu, points)
    size = np.max(np.abs(exact.raw))
    assert size > 1e-3  # something to compare
    assert np.max(np.abs(exact.raw - differences.raw)) < 1e-4 * (1.0 + size)
    assert np.max(np.abs(exact.blocks - differences.blocks)) < 1e-4 * (1.0 + size)
    if points.inner:  # the rows inside the intervals matter: without them the blocks differ
        nodes_only = exact_lagrangian_curvature(model, x, w, lam, None if mu is None else mu * (np.arange(mu.size)
                                                < (problem.N + 1) * problem.n_g), points)
        assert np.max(np.abs(nodes_only.raw - differences.raw)) > 1e-3 * (1.0 + size)


#: Problems both engines solve: the same cost to 1e-9, CasADi's exact curvature in at most one more iteration.
SAME_ANSWERS = ["car", "car_gear_ratio", "unicycle_keep_out", "particle_steering"]


@pytest.mark.parametrize("name", SAME_ANSWERS)
def test_both_engines_reach_the_same_optimum(name):
    problem = BUILDERS[name]()
    by_numpy = seqcvx.solve(problem, engine="numpy")
    by_casadi = seqcvx.solve(problem, engine="casadi")
    assert by_numpy.status is by_casadi.status is Status.CONVERGED
    assert (by_numpy.engine, by_casadi.engine) == ("numpy", "casadi")
    assert by_casadi.cost == pytest.approx(by_numpy.cost, rel=1e-9, abs=1e-12)
    assert by_casadi.iterations <= by_numpy.iterations + 1
    assert seqcvx.solve(problem).engine == "casadi"  # the default where the problem traces


def _where_dynamics(x, u):
    """A double integrator written with np.where (it does not trace: np.where needs a truth value)."""
    return np.stack([x[:, 1], np.where(u[:, 0] > 10.0, 10.0, u[:, 0])], axis=1)


def _integrator(dynamics) -> seqcvx.Problem:
    return seqcvx.Problem(dynamics, [0.0, 0.0], n_u=1, horizon=1.0, N=10,
                          objective=lambda X, U: cp.sum_squares(U),
                          constraints=lambda X, U: [X[-1] == np.array([1.0, 0.0])])


def test_dynamics_that_do_not_trace_are_evaluated_by_numpy_and_the_result_says_why():
    result = seqcvx.solve(_integrator(_where_dynamics))
    assert result.status is Status.CONVERGED and result.engine == "numpy"
    assert "evaluated with numpy: 'dynamics' raised" in result.message
    assert "'Dynamics that trace'" in result.message
    plain = seqcvx.solve(_integrator(lambda x, u: np.stack([x[:, 1], u[:, 0]], axis=1)))
    assert plain.engine == "casadi" and "numpy" not in plain.message
    # The least-norm controls of the exact ZOH double integrator (|u| stays below 10, where np.where does nothing).
    dt, N = 0.1, 10
    M = np.array([[dt**2 / 2 + dt * dt * (N - 1 - k) for k in range(N)], [dt] * N])  # x(T) = M u
    least = float(np.array([1.0, 0.0]) @ np.linalg.solve(M @ M.T, np.array([1.0, 0.0])))
    assert least == pytest.approx(121.2121212, rel=1e-8)
    assert result.cost == pytest.approx(least, rel=1e-8) and plain.cost == pytest.approx(least, rel=1e-8)
    with pytest.raises(seqcvx.TracingError, match="'dynamics' raised .* on CasADi symbols") as caught:
        seqcvx.solve(_integrator(_where_dynamics), engine="casadi")
    assert any("engine='auto' or 'numpy'" in note for note in caught.value.__notes__)
    with pytest.raises(seqcvx.ProblemDefinitionError, match=r"'engine' must be one of \('auto', 'casadi', "
                                                            r"'numpy'\), got 'jax'"):
        seqcvx.solve(_integrator(_where_dynamics), engine="jax")


def test_a_branch_on_a_symbols_value_does_not_trace_and_says_so():
    def guarded(x, u):
        if np.any(np.abs(u[:, 0]) > 1e3):  # a guard written for numbers: a symbol has no truth value
            raise ValueError("control out of range")
        return np.stack([x[:, 1], u[:, 0]], axis=1)

    with pytest.raises(seqcvx.TracingError, match="'dynamics' raised .* on CasADi symbols"):
        CasadiEngine.for_problem(_integrator(guarded))
    written = seqcvx.solve(_integrator(guarded))
    assert written.engine == "numpy" and written.success


def test_compiled_functions_give_the_virtual_machines_values_and_a_second_process_loads_them(tmp_path, monkeypatch):
    monkeypatch.setenv("SEQCVX_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("SEQCVX_COMPILE", "1")
    problem = unicycle_keep_out(12)
    model, x, w = _reference(problem)
    engine = CasadiEngine(trace(problem), problem.free_final_time, problem.substeps)
    compiled = engine.function("flow")
    vm = compiled.current()(x[:-1].T, w.T, model.dt / model.substeps)
    assert compiled.wait(), compiled.error
    assert compiled.current().name() != "" and compiled.compiled
    native = compiled.current()(x[:-1].T, w.T, model.dt / model.substeps)
    for a, b in zip(vm, native, strict=True):
        assert np.allclose(np.asarray(a), np.asarray(b), rtol=1e-14, atol=1e-14)
    libraries = sorted(p.name for p in tmp_path.glob("*.so"))
    assert len(libraries) == 1 and libraries[0].startswith("seqcvx_flow_")
    # Another process, compiling switched off: it finds the library at once.
    code = ("from seqcvx.models import unicycle_keep_out; from seqcvx.evaluation.casadi_flow import CasadiEngine; "
            "f = CasadiEngine.for_problem(unicycle_keep_out(12)).function('flow'); print(f.compiled)")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                            env={**os.environ, "SEQCVX_COMPILE": "0"})
    assert loaded.stdout.strip() == "True"
    # A damaged library is not loaded (the virtual machine evaluates) and says why.
    monkeypatch.setenv("SEQCVX_COMPILE", "0")
    hessian = engine._build("dynamics_hessian")
    library_path(hessian.name()).write_bytes(b"not a library")
    damaged = CompiledFunction(hessian.name(), lambda: hessian)
    assert not damaged.compiled and "could not load" in damaged.error


def test_a_process_that_ends_before_its_compiler_still_leaves_the_library(tmp_path):
    """A short script's first solve ends before gcc does: the compiler's own session finishes the library."""
    code = ("from seqcvx.models import particle_steering; from seqcvx.evaluation.casadi_flow import CasadiEngine; "
            "f = CasadiEngine.for_problem(particle_steering(6)).function('flow'); print(f.compiled)")
    env = {**os.environ, "SEQCVX_COMPILE": "1", "SEQCVX_CACHE_DIR": str(tmp_path)}
    started = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    assert started.stdout.strip() == "False"  # it exited with the compiling under way
    deadline = time.time() + 120
    while not list(tmp_path.glob("seqcvx_flow_*.so")) and time.time() < deadline:
        time.sleep(0.2)
    assert len(list(tmp_path.glob("seqcvx_flow_*.so"))) == 1
    while list(tmp_path.glob("*.lock")) and time.time() < deadline:  # the shell removes the lock last
        time.sleep(0.1)
    assert not list(tmp_path.glob("*.lock")) and not list(tmp_path.glob(".build-*"))
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, env=env)
    assert loaded.stdout.strip() == "True"


def test_no_compiler_leaves_the_virtual_machine(tmp_path, monkeypatch):
    monkeypatch.setenv("SEQCVX_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("SEQCVX_COMPILE", "1")
    monkeypatch.setenv("PATH", str(tmp_path))  # no cc, gcc or clang
    monkeypatch.delenv("CC", raising=False)
    problem = particle_steering(8)
    engine = CasadiEngine(trace(problem), problem.free_final_time, problem.substeps)
    function = engine.function("flow")
    assert not function.wait() and not list(tmp_path.glob("*.so"))
