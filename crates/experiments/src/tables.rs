//! Result tables (`fastslow_io::Table`) of each scenario kind, one row per (unit, run).
//!
//! Every table starts with the [`UNIT_COLUMN`] so that [`merge`](crate::output::merge) can put
//! the rows of a sharded sweep back into unit order.

use fastslow_io::Table;

use crate::closed_loop::ClosedLoopUnit;
use crate::error::Result;
use crate::output::UNIT_COLUMN;
use crate::predictive::PredictiveRun;

/// The `predictive` (Fig. 4) table: per unit and run, the M-RMSE and M-RMSZ quartiles.
///
/// Columns: `unit`, `learner`, `run`, `config`, `n_windows`, `mrmse_q25`, `mrmse_median`,
/// `mrmse_q75`, `mrmsz_q25`, `mrmsz_median`, `mrmsz_q75`, `mean_accepted`.
///
/// # Errors
/// [`ExperimentError::Table`](crate::ExperimentError::Table) if the columns cannot be built
/// (never for consistent input).
pub fn predictive_table(units: &[(String, Vec<PredictiveRun>)]) -> Result<Table> {
    let rows: Vec<(&str, &PredictiveRun)> = units
        .iter()
        .flat_map(|(id, runs)| runs.iter().map(move |r| (id.as_str(), r)))
        .collect();
    let f = |g: fn(&PredictiveRun) -> f64| rows.iter().map(|(_, r)| g(r)).collect::<Vec<f64>>();
    Ok(Table::new()
        .with_column(
            UNIT_COLUMN,
            rows.iter().map(|(u, _)| u.to_string()).collect::<Vec<_>>(),
        )?
        .with_column(
            "learner",
            rows.iter()
                .map(|(_, r)| r.learner.clone())
                .collect::<Vec<_>>(),
        )?
        .with_column(
            "run",
            rows.iter()
                .map(|(_, r)| i64::from(r.run))
                .collect::<Vec<_>>(),
        )?
        .with_column(
            "config",
            rows.iter()
                .map(|(_, r)| r.config.clone())
                .collect::<Vec<_>>(),
        )?
        .with_column(
            "n_windows",
            rows.iter()
                .map(|(_, r)| r.n_windows as i64)
                .collect::<Vec<_>>(),
        )?
        .with_column("mrmse_q25", f(|r| r.mrmse[0]))?
        .with_column("mrmse_median", f(|r| r.mrmse[1]))?
        .with_column("mrmse_q75", f(|r| r.mrmse[2]))?
        .with_column("mrmsz_q25", f(|r| r.mrmsz[0]))?
        .with_column("mrmsz_median", f(|r| r.mrmsz[1]))?
        .with_column("mrmsz_q75", f(|r| r.mrmsz[2]))?
        .with_column("mean_accepted", f(|r| r.mean_accepted))?)
}

/// The `closed_loop` / `timing` table: per unit and run, the [`RunSummary`](crate::closed_loop::RunSummary).
///
/// Columns: `unit`, `learner`, `propagator`, `backend`, `run`, `config`, `rms_lateral_m`,
/// `max_lateral_m`, `mean_speed_mps`, `top_speed_mps`, `step_ms_median`, `step_ms_p99`,
/// `slack_steps`, `fallbacks`, `steps`, `finished` (0/1).
///
/// # Errors
/// As [`ClosedLoopUnit::summaries`].
pub fn closed_loop_table(units: &[(String, ClosedLoopUnit)]) -> Result<Table> {
    let mut rows = Vec::new();
    for (id, u) in units {
        for s in u.summaries()? {
            rows.push((id.as_str(), s));
        }
    }
    let s = |g: fn(&crate::closed_loop::RunSummary) -> String| {
        rows.iter().map(|(_, r)| g(r)).collect::<Vec<String>>()
    };
    let f = |g: fn(&crate::closed_loop::RunSummary) -> f64| {
        rows.iter().map(|(_, r)| g(r)).collect::<Vec<f64>>()
    };
    let i = |g: fn(&crate::closed_loop::RunSummary) -> i64| {
        rows.iter().map(|(_, r)| g(r)).collect::<Vec<i64>>()
    };
    Ok(Table::new()
        .with_column(
            UNIT_COLUMN,
            rows.iter().map(|(u, _)| u.to_string()).collect::<Vec<_>>(),
        )?
        .with_column("learner", s(|r| r.learner.clone()))?
        .with_column("propagator", s(|r| r.propagator.clone()))?
        .with_column("backend", s(|r| r.backend.clone()))?
        .with_column("run", i(|r| i64::from(r.run)))?
        .with_column("config", s(|r| r.config.clone()))?
        .with_column("rms_lateral_m", f(|r| r.rms_lateral))?
        .with_column("max_lateral_m", f(|r| r.max_lateral))?
        .with_column("mean_speed_mps", f(|r| r.mean_speed))?
        .with_column("top_speed_mps", f(|r| r.top_speed))?
        .with_column("step_ms_median", f(|r| r.step_ms_median))?
        .with_column("step_ms_p99", f(|r| r.step_ms_p99))?
        .with_column("slack_steps", i(|r| r.slack_steps as i64))?
        .with_column("fallbacks", i(|r| r.fallbacks as i64))?
        .with_column("steps", i(|r| r.steps as i64))?
        .with_column("finished", i(|r| i64::from(r.finished)))?)
}
