"""evaluate(), default_config() and the tables' readability by pandas / pyarrow."""

import numpy as np
import pytest

import fastslow


@pytest.fixture(scope="module")
def log():
    """Two closed-loop runs with the static model: nominal, then loaded-understeer."""
    cols = {}
    for run, config in ((1, "nominal"), (2, "loaded-understeer")):
        sim = fastslow.Simulator("circle", config, seed=run)
        ctrl = fastslow.Controller("circle")
        t = fastslow.run_closed_loop(fastslow.Learner("static"), ctrl, sim)
        t["run"] = np.full(len(t["k"]), run)
        for k, v in t.items():
            cols.setdefault(k, []).append(v)
    return {k: np.concatenate(v) for k, v in cols.items()}


def test_evaluate_sees_the_wrong_prior(log):
    table = fastslow.evaluate(log, "static", axis="omega", horizon=1.5)
    assert list(table["run"]) == [1, 2]
    assert np.all(table["n_windows"] > 100)
    # The static prior is the nominal robot: its yaw predictions are worse on the loaded,
    # understeering one (turn-rate commands x 0.7, slower yaw).
    assert table["mrmse_median"][1] > 1.5 * table["mrmse_median"][0]
    assert np.all(table["mrmse_q25"] <= table["mrmse_median"])
    assert np.all(table["mrmse_median"] <= table["mrmse_q75"])
    # fast adaptation learns the yaw response within the run.
    fast = fastslow.evaluate(log, "fast", axis="omega", horizon=1.5)
    assert fast["mrmse_median"][1] < table["mrmse_median"][1]


def test_evaluate_reads_a_dataframe(log):
    pd = pytest.importorskip("pandas")
    df = pd.DataFrame({k: log[k] for k in ("run", "v_cmd", "omega_cmd", "v", "omega", "vertex")})
    a = fastslow.evaluate(df, "fastslow", axis="v", horizon=1.0)
    b = fastslow.evaluate({k: df[k].to_numpy() for k in df}, "fastslow", axis="v", horizon=1.0)
    np.testing.assert_array_equal(a["mrmse_median"], b["mrmse_median"])


def test_tables_load_in_pandas_and_pyarrow(log):
    pd = pytest.importorskip("pandas")
    pa = pytest.importorskip("pyarrow")
    df = pd.DataFrame(log)
    assert len(df) == len(log["k"])
    assert pd.api.types.is_string_dtype(df["qp_status"]) or df["qp_status"].dtype == object
    t = pa.table(log)
    assert t.num_rows == len(log["k"])
    assert pa.types.is_string(t.schema.field("qp_status").type)


def test_default_config_round_trips():
    for kind in ("learner", "controller", "simulator"):
        cfg = fastslow.default_config(kind)
        assert isinstance(cfg, dict) and cfg
    learner = fastslow.default_config("learner")
    assert learner["n0"] == 100.0
    fastslow.Learner("fastslow", **learner)  # every default key is accepted back
    ctrl = fastslow.default_config("controller")
    assert ctrl["horizon"] == 30
    fastslow.Controller("circle", **ctrl)
    fastslow.Controller("circle", weights={"contouring": 300.0})  # a nested table in part
    sim = fastslow.default_config("simulator")
    fastslow.Simulator("circle", sim)
    with pytest.raises(fastslow.FastslowError, match="kind"):
        fastslow.default_config("robot")
