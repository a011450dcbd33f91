//! Scenario files in closed loop: [`fastslow_experiments::Scenario`] → its work units →
//! [`fastslow_experiments::drive::run_closed_loop_unit`], the function `fastslow run` uses, so
//! the tables here are the command's numbers.

use std::path::Path;

use fastslow_experiments::Scenario;
use fastslow_experiments::closed_loop::ClosedLoopUnit;
use fastslow_experiments::drive::run_closed_loop_unit;
use fastslow_experiments::scenario::{BUILTIN_NAMES, Kind, Overrides};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::detached;

/// A column of a result table.
enum Column {
    F(Vec<f64>),
    I(Vec<i64>),
    S(Vec<String>),
    B(Vec<bool>),
}

/// Named columns in order.
#[derive(Default)]
struct Table(Vec<(&'static str, Column)>);

impl Table {
    fn col(&mut self, name: &'static str, empty: Column) -> &mut Column {
        if let Some(i) = self.0.iter().position(|(n, _)| *n == name) {
            return &mut self.0[i].1;
        }
        self.0.push((name, empty));
        let last = self.0.len() - 1;
        &mut self.0[last].1
    }
    fn f(&mut self, name: &'static str, v: impl IntoIterator<Item = f64>) {
        if let Column::F(c) = self.col(name, Column::F(Vec::new())) {
            c.extend(v);
        }
    }
    fn i(&mut self, name: &'static str, v: impl IntoIterator<Item = i64>) {
        if let Column::I(c) = self.col(name, Column::I(Vec::new())) {
            c.extend(v);
        }
    }
    fn s(&mut self, name: &'static str, v: impl IntoIterator<Item = String>) {
        if let Column::S(c) = self.col(name, Column::S(Vec::new())) {
            c.extend(v);
        }
    }
    fn b(&mut self, name: &'static str, v: impl IntoIterator<Item = bool>) {
        if let Column::B(c) = self.col(name, Column::B(Vec::new())) {
            c.extend(v);
        }
    }

    fn into_dict(self, py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        let d = PyDict::new(py);
        for (name, c) in self.0 {
            match c {
                Column::F(v) => d.set_item(name, v)?,
                Column::I(v) => d.set_item(name, v)?,
                Column::S(v) => d.set_item(name, v)?,
                Column::B(v) => d.set_item(name, v)?,
            }
        }
        Ok(d)
    }
}

fn load(scenario: &str) -> Result<Scenario, String> {
    let p = Path::new(scenario);
    if p.exists() {
        Scenario::load(p).map_err(|e| e.to_string())
    } else if BUILTIN_NAMES.contains(&scenario) {
        Scenario::builtin(scenario).map_err(|e| e.to_string())
    } else {
        Err(format!(
            "`{scenario}` is neither a scenario file nor a built-in scenario ({})",
            BUILTIN_NAMES.join(", ")
        ))
    }
}

fn rms(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    (v.iter().map(|e| e * e).sum::<f64>() / v.len() as f64).sqrt()
}

fn tables(
    scenario: &Scenario,
    results: &[(fastslow_experiments::UnitSpec, ClosedLoopUnit)],
) -> (Table, Table) {
    let (mut runs, mut steps) = (Table::default(), Table::default());
    for (spec, unit) in results {
        for r in &unit.runs {
            let n = r.lateral_error.len();
            runs.s("unit", [spec.id.clone()]);
            runs.s("learner", [unit.learner.clone()]);
            runs.s("propagator", [unit.propagator.clone()]);
            runs.s("backend", [unit.backend.clone()]);
            runs.i("replicate", [i64::from(spec.replicate)]);
            runs.i("run", [i64::from(r.run)]);
            runs.s("config", [r.config.clone()]);
            // Seeds as i64 bit patterns would be confusing: they are < 2^63 in practice, but
            // keep them exact as text.
            runs.s(
                "plant_seed",
                [scenario.plant_seed(spec.replicate, r.run).to_string()],
            );
            runs.s("unit_seed", [spec.seed.to_string()]);
            runs.i("steps", [n as i64]);
            runs.b("finished", [r.finished]);
            runs.f("rms_lateral", [rms(&r.lateral_error)]);
            runs.f(
                "max_lateral",
                [r.lateral_error.iter().fold(0.0, |m: f64, e| m.max(e.abs()))],
            );
            runs.f(
                "mean_speed",
                [if n == 0 {
                    f64::NAN
                } else {
                    r.speed.iter().sum::<f64>() / n as f64
                }],
            );
            runs.i("slack_steps", [r.slack_steps as i64]);
            runs.i("fallbacks", [r.fallbacks as i64]);
            runs.i("learner_fallbacks", [r.learner_fallbacks as i64]);

            let s = &r.steps;
            steps.s("unit", std::iter::repeat_n(spec.id.clone(), n));
            steps.s("learner", std::iter::repeat_n(unit.learner.clone(), n));
            steps.i(
                "replicate",
                std::iter::repeat_n(i64::from(spec.replicate), n),
            );
            steps.i("run", std::iter::repeat_n(i64::from(r.run), n));
            steps.i("k", 0..n as i64);
            steps.f("t", s.t.iter().copied());
            steps.i("vertex", r.vertex.iter().map(|&v| i64::from(v)));
            steps.f("lateral_error", r.lateral_error.iter().copied());
            steps.f("x_true", r.x.iter().copied());
            steps.f("y_true", r.y.iter().copied());
            steps.f("speed_true", r.speed.iter().copied());
            steps.f("v_cmd", s.v_cmd.iter().copied());
            steps.f("omega_cmd", s.omega_cmd.iter().copied());
            steps.f("x", s.x.iter().copied());
            steps.f("y", s.y.iter().copied());
            steps.f("theta", s.theta.iter().copied());
            steps.f("v", s.v.iter().copied());
            steps.f("omega", s.omega.iter().copied());
            steps.f("sigma_ec", s.sigma_ec.iter().copied());
            steps.f("slack", s.slack.iter().copied());
            steps.s("qp_status", s.qp_status.iter().cloned());
            steps.b("fallback", s.fallback.iter().copied());
            steps.f("step_time", r.step_time.iter().copied());
        }
    }
    (runs, steps)
}

/// Runs a closed-loop or timing scenario (a file or a built-in name) with the overrides of
/// `fastslow run` (`--learner`, `--seed`, `--quick`) and returns the per-run and per-step
/// tables as dicts of columns.
#[pyfunction]
#[pyo3(signature = (scenario, learners=None, quick=false, seed=None))]
fn run_scenario<'py>(
    py: Python<'py>,
    scenario: &str,
    learners: Option<Vec<String>>,
    quick: bool,
    seed: Option<u64>,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let scenario = scenario.to_string();
    let (runs_t, steps_t) = detached(py, move || {
        let base = load(&scenario)?;
        let overrides = Overrides {
            learners,
            seed,
            quick,
            ..Overrides::default()
        };
        let s = base.with_overrides(&overrides).map_err(|e| e.to_string())?;
        if s.kind == Kind::Predictive {
            return Err(format!(
                "scenario `{}` is `predictive`: run_scenario runs closed-loop and timing \
                 scenarios (use fastslow.evaluate for predictive evaluation)",
                s.name
            ));
        }
        let mut results = Vec::new();
        for unit in s.units() {
            let r = run_closed_loop_unit(&s, &unit).map_err(|e| e.to_string())?;
            results.push((unit, r));
        }
        Ok(tables(&s, &results))
    })?;
    Ok((runs_t.into_dict(py)?, steps_t.into_dict(py)?))
}

/// Adds this module's classes and functions to the extension module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run_scenario, m)?)?;
    m.add("SCENARIO_NAMES", BUILTIN_NAMES.to_vec())?;
    Ok(())
}
