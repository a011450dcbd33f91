"""A closed loop driven from Python (learner + controller + simulator) reproduces the Rust
closed loop of `fastslow run` (crates/experiments/src/drive.rs, through run_scenario).

The comparison is bit-identical (exact float equality), not within a tolerance: both loops run
the same Rust code in the same order with the same seeds, and every value crossing into Python
(measurements, commands, model weights and covariances) is an f64 carried exactly by a Python
float, so no rounding happens anywhere. A tolerance would hide a real divergence (e.g. a
different vertex or seed), which after a few hundred steps of a closed loop shows up as a
visible difference anyway.
"""

import numpy as np
import pytest

import fastslow

SCENARIO = """
name = "pytiny"
description = "Two runs of fastslow on the circle with the ice patch (Python binding test)"
kind = "closed_loop"
course = "circle"
desired_speed = 2.0
runs = 2
replicates = 1
learners = ["fastslow"]
propagators = ["ekf"]
backends = ["osqp"]
axis = "omega"
timing_steps = 0

[seeds]
base = 11

[[configurations]]
runs = "1-2"
config = "nominal"

[disturbance]
factor = 0.5
from_vertex = 100

[controller]
horizon_s = 3.0
"""


@pytest.fixture(scope="module")
def rust_tables(tmp_path_factory):
    path = tmp_path_factory.mktemp("scenario") / "pytiny.toml"
    path.write_text(SCENARIO)
    return fastslow.run_scenario(str(path))


def test_run_scenario_tables(rust_tables):
    runs, steps = rust_tables
    assert list(runs["run"]) == [1, 2]
    assert all(runs["finished"])
    n = len(steps["k"])
    assert n == runs["steps"].sum()
    assert all(len(c) == n for c in steps.values())
    assert np.all(np.isfinite(steps["lateral_error"]))
    # The ice patch makes the second lap harder for the first run; fastslow learns.
    assert runs["rms_lateral"][0] > 0.0


def test_python_loop_equals_rust_loop(rust_tables):
    runs, steps = rust_tables
    unit_seed = int(runs["unit_seed"][0])
    learner = fastslow.Learner("fastslow")
    controller = fastslow.Controller(
        "circle", horizon=30, desired_speed=2.0, backend="osqp", propagator="ekf",
        propagator_seed=unit_seed,
    )
    for run in (1, 2):
        seed = fastslow.run_seed(11, run)
        assert str(seed) == runs["plant_seed"][run - 1]
        sim = fastslow.Simulator(
            "circle",
            {"configuration": "nominal", "disturbance": {"from_vertex": 100, "omega_factor": 0.5}},
            seed=seed,
        )
        py = fastslow.run_closed_loop(learner, controller, sim, desired_speed=2.0)
        mask = steps["run"] == run
        assert len(py["k"]) == mask.sum()
        for col in ("lateral_error", "v_cmd", "omega_cmd", "sigma_ec", "vertex", "x", "theta"):
            np.testing.assert_array_equal(py[col], steps[col][mask], err_msg=f"run {run}: {col}")
        assert not py["learner_fallback"].any()
