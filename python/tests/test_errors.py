"""Bad input raises FastslowError (a ValueError) with the library's message, never a crash."""

import math

import numpy as np
import pytest

import fastslow
from fastslow import FastslowError


def test_error_is_a_value_error():
    assert issubclass(FastslowError, ValueError)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: fastslow.fit(np.ones((3, 2)), np.ones(4)), "rows"),
        (lambda: fastslow.fit(np.ones((3, 2)), np.ones(3), weights=[1.0, 2.0, 0.5]), "outside"),
        (lambda: fastslow.fit([[1.0, math.nan]], [1.0]), "non-finite"),
        (lambda: fastslow.fit(np.ones((3, 7)), np.ones(3)), "dimension"),
        (lambda: fastslow.fit([[1.0, 0.0], [2.0, 0.0]], [1.0, 2.0]), "positive definite"),
        (lambda: fastslow.fit([["a", "b"]], [1.0]), "not an array"),
        (lambda: fastslow.Nig([0.0, 0.0], [[1.0, 2.0], [2.0, 1.0]], 1.0, 1.0), "positive definite"),
        (lambda: fastslow.Nig([0.0], [[1.0]], -1.0, 1.0), "must be positive"),
        (lambda: fastslow.Learner("nope"), "unknown learner"),
        (lambda: fastslow.Learner("fast", no_such_key=1), "no_such_key"),
        (lambda: fastslow.Learner("fast", n0=-1.0), "n0"),
        (lambda: fastslow.Simulator(course="moon"), "unknown course"),
        (lambda: fastslow.Simulator(config="flying"), "unknown configuration"),
        (lambda: fastslow.Simulator(config={"colour": "red"}), "colour"),
        (lambda: fastslow.Controller("circle", horizon=0), "horizon"),
        (lambda: fastslow.Controller("circle", not_a_key=3), "not_a_key"),
        (lambda: fastslow.Controller(), "exactly one"),
        (lambda: fastslow.Controller(path=[[0.0, 0.0]]), "vertices"),
        (lambda: fastslow.run_scenario("no/such/scenario.toml"), "neither"),
        (lambda: fastslow.evaluate({"run": [1, 1]}, "static"), "missing column"),
    ],
)
def test_bad_input_raises(call, match):
    with pytest.raises(FastslowError, match=match):
        call()


def test_bad_step_inputs_raise_and_leave_objects_usable():
    sim = fastslow.Simulator("circle", seed=1)
    with pytest.raises(FastslowError, match="not finite"):
        sim.step(math.nan, 0.0)
    sim.step(0.5, 0.0)  # still usable

    ctrl = fastslow.Controller("circle")
    model = fastslow.Learner("static").model()
    with pytest.raises(FastslowError, match="measurement"):
        ctrl.step([0.0, 0.0, 0.0], model)
    with pytest.raises(FastslowError):
        ctrl.step([math.nan, 0.0, 0.0, 0.0, 0.0], model)
    bad = {"v": dict(model["v"]), "omega": model["omega"]}
    bad["v"]["noise_var"] = -1.0
    with pytest.raises(FastslowError, match="model"):
        ctrl.step(sim.measurement, bad)
    with pytest.raises(FastslowError, match="model"):
        ctrl.step(sim.measurement, {"v": model["v"]})
    out = ctrl.step(sim.measurement, model)  # still usable
    assert np.all(np.isfinite(out["command"]))

    learner = fastslow.Learner("fast")
    learner.start_run()
    with pytest.raises(FastslowError, match="non-finite"):
        learner.observe(1.0, math.inf, 1.0, 0.0, 0.0, 0.0)
    learner.observe(1.0, 0.5, 0.6, 0.0, 0.0, 0.0)


def test_predictive_scenario_is_refused():
    with pytest.raises(FastslowError, match="predictive"):
        fastslow.run_scenario("fig4", quick=True)
