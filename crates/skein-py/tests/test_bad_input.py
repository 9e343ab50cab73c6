"""Bad input: ValueError (or the scenario's own error) with the field named, never a crash or
a Rust panic, also when the extension module is called directly with garbage."""

import subprocess

import numpy as np
import pytest
import skein
from skein import _native

from conftest import SCENARIOS

ROOM = skein.Box([0, 0, 0], [4, 4, 2])
NAN = float("nan")

CASES = [
    (lambda: skein.iris([], [NAN, 1, 1], ROOM), "sample[0][0]: must be finite"),
    (lambda: skein.iris([], [[1, 1]], ROOM), "sample: points have 2 coordinates"),
    (lambda: skein.iris([], np.zeros((0, 3)), ROOM), "sample: is empty"),
    (lambda: skein.iris([np.zeros((0, 3))], [1, 1, 1], ROOM), "obstacles[0]: has no vertices"),
    (lambda: skein.iris([np.zeros((4, 2))], [1, 1, 1], ROOM), "obstacles[0]: vertices have 2 coordinates"),
    (lambda: skein.iris([[[0, 0, NAN]]], [1, 1, 1], ROOM), "obstacles[0][0][2]: must be finite"),
    (lambda: skein.iris([skein.Box([0, 0, 0, 0], [1, 1, 1, 1])], [1, 1, 1], ROOM), "obstacles[0]: a 4-D box"),
    (lambda: skein.iris([{"min": [1, 1, 1], "max": [2, 0, 2]}], [3, 3, 1], ROOM), "obstacles[0].max[1]: must exceed min[1]"),
    (lambda: skein.Box([0, 0, 0], [1, 1, 0]), "box.max[2]: must exceed min[2]"),
    (lambda: skein.Box([0, 0], [1, 1, 1]), "box: min has 2 coordinates"),
    (lambda: skein.iris([], [1, 1, 1], "a room"), "domain: expected a skein.Box"),
    (lambda: skein.iris([], [1, 1, 1], (np.eye(3), [1, 1])), "domain: A has shape (3, 3) and b (2,)"),
    (lambda: skein.iris([], [9, 1, 1], ROOM), "seed 0 lies outside the domain"),
    (lambda: skein.iris([skein.Box([0.5, 0.5, 0], [1.5, 1.5, 2])], [1, 1, 1], ROOM), "obstacle 0 contains or touches"),
    (lambda: skein.iris([], [1, 1, 1], ROOM, iteration_limit=0), "iteration_limit: must be in [1, 100000]"),
    (lambda: skein.iris([], [1, 1, 1], ROOM, initial_radius=-1), "initial_radius: must be finite and > 0"),
    (lambda: skein.iris([], [1, 1, 1], ROOM, termination_threshold=NAN), "termination_threshold: must be finite"),
    (lambda: skein.iris(np.zeros((2, 3)), [1, 1, 1], ROOM), "obstacles: expected a sequence"),
    (lambda: skein.mvie(np.eye(3), [1, 1]), "b: has 2 entries, A has 3 rows"),
    (lambda: skein.mvie([[1, 0, 0]], [1]), "the polytope has an empty interior or is unbounded"),
    (lambda: skein.mvie(np.zeros((6, 3)), np.ones(6)), "A[0]: is a zero normal"),
    (lambda: skein.mvie(np.eye(2), [1, 1]), "A: has 2 columns"),
    (lambda: skein.plan_leader([0, 0], [1, 0, 0], (1, 2, 4)), "start: has shape (2,)"),
    (lambda: skein.plan_leader([0, 0, 1], [1, 0, NAN], (1, 2, 4)), "target[2]: must be finite"),
    (lambda: skein.plan_leader([0, 0, 1], [1, 0, 1], (1, -2, 4)), "limits.a_max: must be > 0"),
    (lambda: skein.plan_leader([0, 0, 1], [1, 0, 1], {"v_max": 1}), "limits: missing a_max"),
    (lambda: skein.plan_leader([0, 0, 1], [1, 0, 1], (1, 2, 4), steps=0), "steps: must be in [1, 1000]"),
    (lambda: skein.plan_leader([0, 0, 1], [1, 0, 1], (1, 2, 4), horizon=-1.0), "settings:"),
    (lambda: skein.plan_leader([0, 0, 1], [1, 0, 1], (1, 2, 4), formulation="qp"), "formulation: must be"),
    (lambda: skein.plan_leader([0, 0, 1], [1, 0, 1], (1, 2, 4), (np.eye(5), np.ones(5))), "region.A: has 5 columns"),
    (lambda: skein.plan_leader([0, 0, 1], [1, 0, 1], (1, 2, 4)).sample(0.0), "dt: must be > 0"),
    (lambda: skein.plan_switch([0, 0, 1], [1, 0, 1], (1, 2, 4), neighbours=[(1, [0, 1, 1])]), "neighbours[0]: has this agent's own id"),
    (lambda: skein.plan_switch([0, 0, 1], [1, 0, 1], (1, 2, 4), neighbours=[3]), "neighbours[0]: expected (agent id"),
    (lambda: skein.plan_switch([0, 0, 1], [1, 0, 1], (1, 2, 4), neighbours=[(-1, [0, 1, 1])]), "neighbours[0]: the id"),
    (lambda: skein.plan_switch([0, 0, 1], [1, 0, 1], (1, 2, 4), radius=0.0), "radius: must be finite and > 0"),
    (lambda: skein.run({"name": 3}), "<dict>:1:8: name: invalid type"),
    (lambda: skein.run({"name": "x", "simulation": {"duration": NAN}}), "<dict>: Out of range float values"),
    (lambda: skein.run(["not", "a", "scenario"]), "expected str, bytes or os.PathLike"),
    (lambda: skein.load(SCENARIOS), "not a run folder written by skein"),
]


@pytest.mark.parametrize("call,message", CASES, ids=[m for _, m in CASES])
def test_bad_input_names_the_field(call, message):
    with pytest.raises((ValueError, TypeError)) as e:
        call()
    assert message in str(e.value)


def test_a_scenario_error_is_the_clis_one_line_message(cli, tmp_path):
    text = (SCENARIOS / "paper.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("duration = ", "duration = -", 1))
    cli_run = subprocess.run([str(cli), "run", str(bad), "--out", str(tmp_path / "o"), "--quiet"], capture_output=True, text=True)
    assert cli_run.returncode == 2
    line = cli_run.stderr.strip()
    assert line.startswith("error: ") and "\n" not in line
    with pytest.raises(skein.ScenarioError) as e:
        skein.run(bad)
    assert str(e.value) == line[len("error: ") :]
    assert isinstance(e.value, ValueError) and isinstance(e.value, skein.ScenarioError)
    with pytest.raises(OSError, match="cannot read"):
        skein.run(tmp_path / "missing.toml")


def garbage(rng, ndim):
    shape = tuple(int(rng.integers(0, 6)) for _ in range(ndim))
    pool = np.array([0.0, 1.0, -1.0, NAN, np.inf, -np.inf, 1e308, -1e308, 1e-308, 2.0, 0.5])
    a = rng.choice(pool, size=shape) if rng.random() < 0.5 else rng.normal(size=shape) * 10.0 ** rng.integers(-3, 4)
    return np.ascontiguousarray(a, dtype=np.float64)


def test_the_native_module_survives_garbage():
    """Direct calls with random shapes and values: a result or ValueError/TypeError, never a
    panic (pyo3's PanicException is not an Exception, so it would fail this test)."""
    rng = np.random.default_rng(2026)
    calls = [
        lambda: _native.iris([garbage(rng, 2) for _ in range(int(rng.integers(0, 4)))], garbage(rng, 2), garbage(rng, 2), garbage(rng, 1)),
        lambda: _native.mvie(garbage(rng, 2), garbage(rng, 1)),
        lambda: _native.plan_leader(garbage(rng, 2), garbage(rng, 1), garbage(rng, 1), garbage(rng, 2), garbage(rng, 1)),
        lambda: _native.plan_switch(garbage(rng, 2), garbage(rng, 1), garbage(rng, 1), None, None, neighbours=[(2, _native.Plan.hold(0.0, np.zeros(3)))]),
        lambda: _native.run("x = [", "f.toml"),
        lambda: _native.run("[[[", "f.json", json=True),
    ]
    outcomes = {"ok": 0, "error": 0}
    for i in range(600):
        try:
            calls[i % len(calls)]()
            outcomes["ok"] += 1
        except (ValueError, TypeError):
            outcomes["error"] += 1
    assert outcomes["error"] > 100, outcomes
