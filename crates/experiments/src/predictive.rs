//! `predictive` scenarios (paper Fig. 4): multi-step prediction of logged runs by each learner.
//!
//! The runs are simulated with the baseline pure-pursuit follower of `fastslow-sim` at the
//! scenario's speed, one run per entry of its configuration list, with the plant seeds of
//! [`Scenario::plant_seed`]; every learner of a replicate sees the same runs. Each unit (one
//! learner) then replays the runs in order through `fastslow_learn::evaluate_sequence`: at every
//! step the learner has seen only earlier runs and the current run's past, predicts the chosen
//! actuator over the horizon from the commands actually applied, and the run's M-RMSE / M-RMSZ
//! are the quartiles over steps of RMSE$_k$ / RMSZ$_k$ (SPEC §5).

use std::collections::BTreeMap;

use fastslow_learn::{Block, RunMetrics, evaluate_sequence};
use fastslow_sim::{Configuration, Course, PlantConfig, PurePursuit, simulate_runs};
use serde::{Deserialize, Serialize};

use crate::error::{ExperimentError, Result};
use crate::plot::{ConfigSpan, Fig4Data, Fig4Series, RunQuartiles};
use crate::scenario::{Axis, Kind, Scenario, UnitSpec};

/// Longest a simulated run may take before it counts as not finished (s).
pub const MAX_RUN_TIME: f64 = 600.0;

/// One run's predictive metrics for one learner (a row of the `fig4` table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PredictiveRun {
    /// Run number (1-based).
    pub run: u32,
    /// Configuration of the run.
    pub config: String,
    /// Learner name.
    pub learner: String,
    /// Prediction windows (steps $k$) evaluated.
    pub n_windows: usize,
    /// M-RMSE quartiles `[q25, median, q75]`, in units of the predicted actuator state (m/s for
    /// `v`, rad/s for `omega`).
    pub mrmse: [f64; 3],
    /// M-RMSZ quartiles `[q25, median, q75]` (dimensionless).
    pub mrmsz: [f64; 3],
    /// Mean number of accepted past runs per step (run selection; 0 without it).
    pub mean_accepted: f64,
}

/// Simulates the runs of `replicate` of a predictive scenario as learner input blocks, and
/// returns the configuration of each run id.
///
/// # Errors
/// [`ExperimentError::Sim`] for an unknown course or configuration or a run that does not finish
/// within [`MAX_RUN_TIME`]; [`ExperimentError::ScenarioInvalid`] for a scenario that is not
/// `predictive`.
pub fn simulate_blocks(
    scenario: &Scenario,
    setting: &crate::scenario::Setting,
    replicate: u32,
) -> Result<(Vec<Block>, BTreeMap<i64, String>)> {
    if scenario.kind != Kind::Predictive {
        return Err(ExperimentError::ScenarioInvalid {
            file: format!("scenarios/{}.toml", scenario.name).into(),
            field: "kind".into(),
            message: "the predictive harness needs kind = \"predictive\"".into(),
        });
    }
    let course = Course::by_name(&scenario.course)?;
    let configurations: Vec<Configuration> = scenario
        .configuration_per_run()?
        .iter()
        .map(|c| c.parse())
        .collect::<std::result::Result<_, _>>()?;
    let base = PlantConfig {
        seed: scenario.replicate_seed(replicate),
        disturbance: None,
        ..setting.plant.clone()
    };
    let samples = simulate_runs(
        &course,
        &configurations,
        &base,
        &PurePursuit::new(setting.desired_speed),
        MAX_RUN_TIME,
    )?;
    let mut blocks: Vec<Block> = Vec::new();
    let mut config = BTreeMap::new();
    for s in &samples {
        let run = i64::from(s.run);
        if blocks.last().is_none_or(|b| b.run != run) {
            blocks.push(Block {
                run,
                vertex: Some(Vec::new()),
                ..Block::default()
            });
            config.insert(run, s.config.clone());
        }
        if let Some(b) = blocks.last_mut() {
            if let Some(v) = b.vertex.as_mut() {
                v.push(s.vertex as u32);
            }
            b.v_cmd.push(s.v_cmd);
            b.omega_cmd.push(s.omega_cmd);
            b.v.push(s.v);
            b.omega.push(s.omega);
        }
    }
    Ok((blocks, config))
}

/// Runs one unit of a predictive scenario: simulates its replicate's runs and evaluates its
/// learner on them (default `LearnerConfig`: the nominal Grizzly prior, $N_0 = 100$).
///
/// # Errors
/// As [`simulate_blocks`], and [`ExperimentError::Learn`] from the evaluation.
pub fn run_predictive_unit(scenario: &Scenario, unit: &UnitSpec) -> Result<Vec<PredictiveRun>> {
    let setting = scenario.setting(unit);
    let (blocks, config) = simulate_blocks(scenario, setting, unit.replicate)?;
    let axis = match scenario.axis {
        Axis::V => fastslow_learn::Axis::V,
        Axis::Omega => fastslow_learn::Axis::Omega,
    };
    let metrics = evaluate_sequence(
        &blocks,
        &unit.learner,
        &setting.learner,
        axis,
        setting.horizon_steps(),
        fastslow_dynamics::DT,
    )?;
    Ok(metrics
        .iter()
        .map(|m: &RunMetrics| PredictiveRun {
            run: m.run as u32,
            config: config.get(&m.run).cloned().unwrap_or_default(),
            learner: m.learner.clone(),
            n_windows: m.n_windows,
            mrmse: [m.mrmse.q25, m.mrmse.median, m.mrmse.q75],
            mrmsz: [m.mrmsz.q25, m.mrmsz.median, m.mrmsz.q75],
            mean_accepted: m.mean_accepted,
        })
        .collect())
}

/// Display name of a configuration for figures: `loaded-understeer` → `Loaded & Understeer`.
pub fn config_display(name: &str) -> String {
    name.split('-')
        .map(|w| {
            let mut c = w.chars();
            match c.next() {
                Some(f) => f.to_uppercase().collect::<String>() + c.as_str(),
                None => String::new(),
            }
        })
        .collect::<Vec<_>>()
        .join(" & ")
}

/// The Fig. 4 input from the units' results (one `Vec<PredictiveRun>` per learner, in the
/// scenario's learner order).
pub fn fig4_data(scenario: &Scenario, results: &[Vec<PredictiveRun>]) -> Result<Fig4Data> {
    let series = |pick: fn(&PredictiveRun) -> [f64; 3]| -> Vec<Fig4Series> {
        results
            .iter()
            .filter(|r| !r.is_empty())
            .map(|runs| Fig4Series {
                learner: runs[0].learner.clone(),
                points: runs
                    .iter()
                    .map(|r| {
                        let q = pick(r);
                        RunQuartiles::from((r.run, q[0], q[1], q[2]))
                    })
                    .collect(),
            })
            .collect()
    };
    let configs: Vec<String> = scenario
        .configuration_per_run()?
        .iter()
        .map(|c| config_display(c))
        .collect();
    let (what, unit) = match scenario.axis {
        Axis::Omega => ("turn rate", "rad/s"),
        Axis::V => ("speed", "m/s"),
    };
    Ok(Fig4Data {
        title: format!(
            "Multi-step prediction of the {what} ({} s horizon), {} runs",
            scenario.horizon_s(),
            scenario.runs
        ),
        rmse: series(|r| r.mrmse),
        rmsz: series(|r| r.mrmsz),
        spans: ConfigSpan::from_sequence(&configs),
        rmse_unit: unit.into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_display_names() {
        assert_eq!(config_display("loaded-understeer"), "Loaded & Understeer");
        assert_eq!(config_display("nominal"), "Nominal");
    }

    #[test]
    fn quick_fig4_unit_evaluates_every_run_deterministically() {
        let s = Scenario::builtin("fig4").unwrap().quick().unwrap();
        let unit = &s.units()[1]; // fastslow
        assert_eq!(unit.learner, "fastslow");
        let a = run_predictive_unit(&s, unit).unwrap();
        assert_eq!(
            a.iter().map(|r| r.run).collect::<Vec<_>>(),
            vec![1, 2, 3, 4, 5]
        );
        assert_eq!(a[1].config, "loaded");
        for r in &a {
            assert!(
                r.n_windows > 100,
                "run {} has {} windows",
                r.run,
                r.n_windows
            );
            assert!(r.mrmse[0] <= r.mrmse[1] && r.mrmse[1] <= r.mrmse[2]);
            // A calibrated learner: M-RMSZ near 1, far from a broken scale.
            assert!(
                r.mrmsz[1] > 0.3 && r.mrmsz[1] < 2.0,
                "run {}: {:?}",
                r.run,
                r.mrmsz
            );
        }
        assert_eq!(run_predictive_unit(&s, unit).unwrap(), a);
        let d = fig4_data(&s, &[a]).unwrap();
        assert_eq!(d.spans.len(), 3);
        assert_eq!(d.spans[1].name, "Loaded");
    }

    #[test]
    fn sharded_quick_fig4_merges_into_the_unsharded_result() {
        let s = Scenario::builtin("fig4").unwrap().quick().unwrap();
        let root = crate::testutil::scratch_dir("fig4-e2e");
        let whole =
            crate::report::run_experiment(&s, &root.join("whole"), crate::Shard::ALL, 2).unwrap();
        assert_eq!(whole.computed, s.units().len());
        assert!(whole.dir.join("fig4.png").is_file());
        let md = std::fs::read_to_string(whole.dir.join("summary.md")).unwrap();
        assert!(
            md.contains("![fig4](fig4.png)") && md.contains("Quick mode"),
            "{md}"
        );
        let mut dirs = Vec::new();
        for k in 1..=2 {
            let shard = crate::Shard { index: k, count: 2 };
            let dir = root.join(format!("shards/{k}"));
            let part = crate::report::run_experiment(&s, &dir, shard, 1).unwrap();
            assert!(!part.complete);
            assert!(!part.dir.join("fig4.png").exists());
            dirs.push(dir);
        }
        let merged = crate::output::merge(&dirs, &root.join("merged"), false).unwrap();
        let table = |d: &std::path::Path| {
            fastslow_io::Table::read_parquet(d.join("table.parquet")).unwrap()
        };
        assert_eq!(merged[0].table, table(&whole.dir));
        // Rerunning a finished sweep computes nothing.
        let again =
            crate::report::run_experiment(&s, &root.join("whole"), crate::Shard::ALL, 2).unwrap();
        assert_eq!(again.computed, 0);
        assert_eq!(table(&again.dir), table(&whole.dir));
    }

    #[test]
    fn closed_loop_scenarios_are_refused() {
        let s = Scenario::builtin("fig5").unwrap();
        let e = simulate_blocks(&s, s.base_setting(), 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("kind"), "{e}");
    }
}
