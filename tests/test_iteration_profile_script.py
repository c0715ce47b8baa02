"""The profile script ``examples/iteration_profile.py`` accounts for a solve's time and leaves seqcvx as it was."""

import importlib.util
import re
from pathlib import Path

import seqcvx.transcription.discretize

SCRIPT = Path(__file__).resolve().parents[1] / "examples" / "iteration_profile.py"


def _module():
    spec = importlib.util.spec_from_file_location("example_iteration_profile", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_sections_cover_the_solve_and_the_patches_are_undone(tmp_path):
    module = _module()
    original = seqcvx.transcription.discretize._linearise
    sections, wall, iterations = module.profile("car", 20, repeat=2)
    assert seqcvx.transcription.discretize._linearise is original
    times = dict(sections)
    assert iterations >= 3 and wall > 0
    assert abs(sum(times.values()) - wall) < 1e-6 * wall
    assert times["not in a section"] < 0.25 * wall  # the sections are where the time goes
    for section in ("convex solver", "variational flows", "Riccati convexification", "program update",
                    "one-off: user's program canonicalised", "one-off: final re-simulation"):
        assert times[section] > 0, section


def test_the_script_writes_its_tables(tmp_path):
    module = _module()
    assert module.main(["--problems", "car", "--nodes", "20", "--repeat", "1", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "iteration_profile.md").read_text()
    assert "| convex solver |" in text
    outside = float(re.search(r"outside the convex solver: ([0-9.]+) ms per iteration", text).group(1))
    assert outside > 0
