//! Results of `closed_loop` and `timing` scenarios (Figs. 5-7, Sec. VI-A) and the figure inputs
//! built from them.
//!
//! The closed loop itself (learner inside the MPC on the simulated Grizzly) is driven elsewhere;
//! whatever drives it records each run as a [`ClosedLoopRun`] (plain, serialisable vectors), and
//! this module turns those records into the figure inputs and per-run summaries, so the figures
//! do not depend on how the loop was run.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

use crate::aggregate::{per_vertex_mean_std, percentile, rms};
use crate::error::{ExperimentError, Result};
use crate::plot::{
    Disturbance, Fig5Data, Fig5Series, Fig6Data, Fig6Series, Fig7Data, PathPoint, Traverse,
};
use crate::scenario::Scenario;

/// One closed-loop run, one entry per control step in every vector.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ClosedLoopRun {
    /// Run number (1-based).
    pub run: u32,
    /// Operating configuration.
    pub config: String,
    /// Nearest path vertex of the robot at each step.
    pub vertex: Vec<u32>,
    /// True lateral (contouring) error at each step (m), signed (left of the path positive).
    pub lateral_error: Vec<f64>,
    /// True x position (m).
    pub x: Vec<f64>,
    /// True y position (m).
    pub y: Vec<f64>,
    /// True speed (m/s).
    pub speed: Vec<f64>,
    /// Wall-clock time of each control step (s).
    pub step_time: Vec<f64>,
    /// Steps whose plan used contouring slack.
    pub slack_steps: usize,
    /// Steps that fell back to the shifted previous plan.
    pub fallbacks: usize,
    /// Count of the last QP status of each step, by status name.
    pub qp_status: BTreeMap<String, usize>,
    /// Whether the robot reached the end of the path.
    pub finished: bool,
    /// Steps whose learner failed (observe or model), so the static prior's model was used.
    #[serde(default)]
    pub learner_fallbacks: usize,
    /// Steps whose input tightening (26) was relaxed to keep the rate-limited chain feasible.
    #[serde(default)]
    pub relaxed_steps: usize,
    /// The per-step log of the run (what the controller saw and did); empty in records written
    /// before it existed.
    #[serde(default)]
    pub steps: StepLog,
    /// Steps on which each kind of fault acted, by kind name (`nan-measurement`, …,
    /// `payload-change` on the step it happened, `learner-error`; see [`crate::faults`]).
    #[serde(default)]
    pub fault_steps: BTreeMap<String, usize>,
    /// Steps whose non-finite (or missing) measurement the controller did not use
    /// (`controller.input_faults = "fallback"`): replaced by its plan's prediction, or, after
    /// `max_predicted_steps` of them, a stop (also counted in `stops`).
    #[serde(default)]
    pub predicted_steps: usize,
    /// Steps on which the controller commanded a stop (input faults it could not bridge).
    #[serde(default)]
    pub stops: usize,
    /// The controller's limits `[v_max, omega_max]` the commands are checked against; zeros in
    /// records written before they were recorded.
    #[serde(default)]
    pub command_limits: [f64; 2],
}

/// Seconds after the last faulty step from which a run counts as recovered when its lateral
/// error stays small ([`RunSummary::recovery_max_lateral`]).
pub const RECOVERY_S: f64 = 5.0;

/// Per-step log of a closed-loop run, one entry per control step in every vector: the log format
/// of SPEC §6 (measured state, commands) plus the controller's view.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StepLog {
    /// Time since the start of the run (s).
    pub t: Vec<f64>,
    /// Commanded speed (m/s).
    pub v_cmd: Vec<f64>,
    /// Commanded turn rate (rad/s).
    pub omega_cmd: Vec<f64>,
    /// Measured x, y (m), heading (rad), speed (m/s), turn rate (rad/s).
    pub x: Vec<f64>,
    /// See `x`.
    pub y: Vec<f64>,
    /// See `x`.
    pub theta: Vec<f64>,
    /// See `x`.
    pub v: Vec<f64>,
    /// See `x`.
    pub omega: Vec<f64>,
    /// Predicted σ of the contouring error one step ahead (m).
    pub sigma_ec: Vec<f64>,
    /// Largest contouring slack of the plan (m).
    pub slack: Vec<f64>,
    /// Status of the step's last QP solve.
    pub qp_status: Vec<String>,
    /// Whether the step fell back to the shifted previous plan.
    pub fallback: Vec<bool>,
    /// Contouring error of the plan's first predicted mean state $\bar s_1$ (m, positive left),
    /// by the path geometry the plant reports with (`Path::project`, `Path::lag_contouring`):
    /// the controller's prediction of the next step's error, set against the true error after
    /// the step (`ClosedLoopRun::lateral_error` of the same step) by the tube calibration of
    /// [`crate::safety`]. NaN when the step has no plan; empty in records written before it
    /// existed.
    #[serde(default)]
    pub ec_pred: Vec<f64>,
    /// The controller's own contouring error of the measured position (`ControlOutput::e_c`,
    /// m); empty in records written before it existed.
    #[serde(default)]
    pub ec_measured: Vec<f64>,
    /// True turn rate after the step (rad/s); empty in records written before it existed.
    #[serde(default)]
    pub omega_true: Vec<f64>,
    /// The faults that acted on the step, comma separated (empty: none): measurement faults on
    /// the measurement the step used, actuator faults on its command, `payload-change` on the
    /// step the payload changed, `learner-error` when the learner was failed. Empty in records
    /// written before it existed.
    #[serde(default)]
    pub faults: Vec<String>,
}

/// One unit's closed-loop runs: a learner's sequence with one propagator and backend.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ClosedLoopUnit {
    /// Learner name.
    pub learner: String,
    /// Propagator name.
    pub propagator: String,
    /// QP backend name.
    pub backend: String,
    /// The runs in order.
    pub runs: Vec<ClosedLoopRun>,
}

/// Per-run summary (a row of a closed-loop table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Learner name.
    pub learner: String,
    /// Propagator name.
    pub propagator: String,
    /// QP backend name.
    pub backend: String,
    /// Run number.
    pub run: u32,
    /// Configuration.
    pub config: String,
    /// RMS lateral error (m).
    pub rms_lateral: f64,
    /// Largest |lateral error| (m).
    pub max_lateral: f64,
    /// Mean speed (m/s).
    pub mean_speed: f64,
    /// Top speed (m/s).
    pub top_speed: f64,
    /// Median control-step time (ms).
    pub step_ms_median: f64,
    /// 99th percentile of the control-step time (ms).
    pub step_ms_p99: f64,
    /// Steps that used slack.
    pub slack_steps: usize,
    /// Fallback steps.
    pub fallbacks: usize,
    /// Control steps.
    pub steps: usize,
    /// Whether the path was completed.
    pub finished: bool,
    /// Steps on which any fault acted.
    pub fault_steps: usize,
    /// Steps whose learner failed (the static prior's model was used).
    pub learner_fallbacks: usize,
    /// Steps whose measurement was not usable and was replaced (prediction or stop).
    pub predicted_steps: usize,
    /// Steps that commanded a stop.
    pub stops: usize,
    /// Largest $\lvert v^{cmd}\rvert$ (m/s; NaN if any command was not finite).
    pub max_abs_v_cmd: f64,
    /// Largest $\lvert\omega^{cmd}\rvert$ (rad/s; NaN if any command was not finite).
    pub max_abs_omega_cmd: f64,
    /// Every command finite and within the controller's limits (`command_limits`).
    pub commands_ok: bool,
    /// Largest |lateral error| (m) from [`RECOVERY_S`] after the last faulty step to the end
    /// of the run (the whole run without faults; NaN when the run ends before): small means
    /// the robot recovered.
    pub recovery_max_lateral: f64,
    /// True speed at the end of the run (m/s): near 0 for a robot that stopped.
    pub final_speed: f64,
}

impl ClosedLoopRun {
    /// Checks that the per-step vectors have one common, non-zero length and finite values.
    ///
    /// # Errors
    /// [`ExperimentError::FigureData`] (figure `closed-loop`) naming the run and the vector.
    pub fn check(&self) -> Result<()> {
        let err = |message: String| ExperimentError::FigureData {
            figure: "closed-loop".into(),
            message: format!("run {}: {message}", self.run),
        };
        let n = self.vertex.len();
        if n == 0 {
            return Err(err("has no steps".into()));
        }
        for (name, v) in [
            ("lateral_error", &self.lateral_error),
            ("x", &self.x),
            ("y", &self.y),
            ("speed", &self.speed),
            ("step_time", &self.step_time),
        ] {
            if v.len() != n {
                return Err(err(format!(
                    "`{name}` has {} entries, `vertex` {n}",
                    v.len()
                )));
            }
            if let Some(k) = v.iter().position(|x| !x.is_finite()) {
                return Err(err(format!("`{name}` is not finite at step {k}")));
            }
        }
        Ok(())
    }

    /// Whether every logged command is finite and within [`ClosedLoopRun::command_limits`]
    /// (false without a per-step log or limits: nothing shows it).
    pub fn commands_ok(&self) -> bool {
        let [v_max, w_max] = self.command_limits;
        let s = &self.steps;
        v_max > 0.0
            && !s.v_cmd.is_empty()
            && s.v_cmd.iter().all(|v| v.is_finite() && v.abs() <= v_max)
            && s.omega_cmd
                .iter()
                .all(|w| w.is_finite() && w.abs() <= w_max)
    }

    /// Largest |lateral error| from [`RECOVERY_S`] after the last step with a fault (per the
    /// per-step log) to the end; over the whole run without faults; NaN when the run ends
    /// before.
    pub fn recovery_max_lateral(&self) -> f64 {
        let dt = crate::scenario::DT;
        let from = match self.steps.faults.iter().rposition(|f| !f.is_empty()) {
            Some(k) => k + 1 + (RECOVERY_S / dt).round() as usize,
            None => 0,
        };
        match self.lateral_error.get(from..) {
            Some(tail) if !tail.is_empty() => tail.iter().map(|e| e.abs()).fold(0.0, f64::max),
            _ => f64::NAN,
        }
    }

    /// `(vertex, lateral error)` samples of the run.
    pub fn lateral_by_vertex(&self) -> Vec<(u32, f64)> {
        self.vertex
            .iter()
            .copied()
            .zip(self.lateral_error.iter().copied())
            .collect()
    }
}

/// Largest absolute value; NaN if any value is not finite (or there is none).
fn max_abs(v: &[f64]) -> f64 {
    if v.is_empty() || v.iter().any(|x| !x.is_finite()) {
        return f64::NAN;
    }
    v.iter().map(|x| x.abs()).fold(0.0, f64::max)
}

impl ClosedLoopUnit {
    /// One summary row per run.
    ///
    /// # Errors
    /// As [`ClosedLoopRun::check`].
    pub fn summaries(&self) -> Result<Vec<RunSummary>> {
        self.runs
            .iter()
            .map(|r| {
                r.check()?;
                let mut t: Vec<f64> = r.step_time.iter().map(|s| s * 1e3).collect();
                t.sort_by(f64::total_cmp);
                Ok(RunSummary {
                    learner: self.learner.clone(),
                    propagator: self.propagator.clone(),
                    backend: self.backend.clone(),
                    run: r.run,
                    config: r.config.clone(),
                    rms_lateral: rms(&r.lateral_error)?,
                    max_lateral: r.lateral_error.iter().map(|e| e.abs()).fold(0.0, f64::max),
                    mean_speed: r.speed.iter().sum::<f64>() / r.speed.len() as f64,
                    top_speed: r.speed.iter().copied().fold(f64::MIN, f64::max),
                    step_ms_median: percentile(&t, 0.5),
                    step_ms_p99: percentile(&t, 0.99),
                    slack_steps: r.slack_steps,
                    fallbacks: r.fallbacks,
                    steps: r.vertex.len(),
                    finished: r.finished,
                    fault_steps: r.steps.faults.iter().filter(|f| !f.is_empty()).count(),
                    learner_fallbacks: r.learner_fallbacks,
                    predicted_steps: r.predicted_steps,
                    stops: r.stops,
                    max_abs_v_cmd: max_abs(&r.steps.v_cmd),
                    max_abs_omega_cmd: max_abs(&r.steps.omega_cmd),
                    commands_ok: r.commands_ok(),
                    recovery_max_lateral: r.recovery_max_lateral(),
                    final_speed: r.speed.last().copied().unwrap_or(f64::NAN),
                })
            })
            .collect()
    }
}

/// Fig. 5 input: per learner, the lateral error per vertex as mean ± 1 sample std over the
/// unit's runs; the disturbance line from the scenario.
///
/// # Errors
/// As [`ClosedLoopRun::check`] and [`per_vertex_mean_std`].
pub fn fig5_data(scenario: &Scenario, units: &[ClosedLoopUnit]) -> Result<Fig5Data> {
    let mut series = Vec::with_capacity(units.len());
    for u in units {
        let runs: Vec<Vec<(u32, f64)>> = u
            .runs
            .iter()
            .map(|r| r.check().map(|()| r.lateral_by_vertex()))
            .collect::<Result<_>>()?;
        series.push(Fig5Series {
            learner: u.learner.clone(),
            points: per_vertex_mean_std(&runs)?,
        });
    }
    Ok(Fig5Data {
        title: format!(
            "Lateral error along the path, mean ± 1 std over {} runs ({} m/s)",
            scenario.runs,
            scenario.desired_speed()
        ),
        series,
        disturbance: scenario.disturbance().map(|d| Disturbance {
            vertex: d.from_vertex,
            label: format!(
                "turn-rate commands × {} from vertex {}",
                d.factor, d.from_vertex
            ),
        }),
    })
}

/// Fig. 6 input: per learner, the RMS lateral error of every run.
///
/// # Errors
/// As [`ClosedLoopRun::check`].
pub fn fig6_data(scenario: &Scenario, units: &[ClosedLoopUnit]) -> Result<Fig6Data> {
    let mut series = Vec::with_capacity(units.len());
    for u in units {
        let points = u
            .runs
            .iter()
            .map(|r| {
                r.check()?;
                Ok((r.run, rms(&r.lateral_error)?))
            })
            .collect::<Result<_>>()?;
        series.push(Fig6Series {
            learner: u.learner.clone(),
            points,
        });
    }
    let what = match scenario.disturbance() {
        Some(d) => format!(", turn rate × {} from vertex {}", d.factor, d.from_vertex),
        None => String::new(),
    };
    Ok(Fig6Data {
        title: format!("RMS lateral error per run{what}"),
        series,
    })
}

/// Fig. 7 input: the scenario's course and every run of `unit` as a traverse.
///
/// # Errors
/// [`ExperimentError::Sim`] for an unknown course; as [`ClosedLoopRun::check`].
pub fn fig7_data(scenario: &Scenario, unit: &ClosedLoopUnit) -> Result<Fig7Data> {
    let course = fastslow_sim::Course::by_name(&scenario.course)?;
    let reference = course
        .path()
        .vertices()
        .iter()
        .map(|v| (v.x, v.y))
        .collect();
    let mut traverses = Vec::with_capacity(unit.runs.len());
    for r in &unit.runs {
        r.check()?;
        traverses.push(Traverse {
            label: format!("traverse {}", r.run),
            points: (0..r.x.len())
                .map(|k| PathPoint {
                    x: r.x[k],
                    y: r.y[k],
                    lateral_error: r.lateral_error[k],
                })
                .collect(),
        });
    }
    Ok(Fig7Data {
        title: format!(
            "{} traverses of the {:.0} m {} course, {} m/s desired, learner {}",
            unit.runs.len(),
            course.path().length(),
            scenario.course,
            scenario.desired_speed(),
            unit.learner
        ),
        reference,
        traverses,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic run on the circle: error decaying after vertex 100 by `gain` per run.
    fn run(r: u32, amp: f64) -> ClosedLoopRun {
        let n = 400;
        let course = fastslow_sim::Course::circle();
        let vs = course.path().vertices();
        let mut c = ClosedLoopRun {
            run: r,
            config: "nominal".into(),
            ..ClosedLoopRun::default()
        };
        for k in 0..n {
            let v = (k / 2) as u32;
            let e = if v >= 100 {
                amp * (-((v - 100) as f64) / 10.0).exp()
            } else {
                0.01
            };
            c.vertex.push(v);
            c.lateral_error.push(e);
            c.x.push(vs[v as usize].x);
            c.y.push(vs[v as usize].y + e);
            c.speed.push(2.0);
            c.step_time.push(0.004 + 1e-5 * k as f64);
        }
        c.finished = true;
        c
    }

    fn unit(learner: &str, amps: &[f64]) -> ClosedLoopUnit {
        ClosedLoopUnit {
            learner: learner.into(),
            propagator: "ekf".into(),
            backend: "osqp".into(),
            runs: amps
                .iter()
                .enumerate()
                .map(|(i, &a)| run(i as u32 + 1, a))
                .collect(),
        }
    }

    #[test]
    fn figure_inputs_and_summaries() {
        let s = Scenario::builtin("fig5").unwrap();
        let units = vec![unit("static", &[0.8, 0.8]), unit("fastslow", &[0.6, 0.2])];
        let f5 = fig5_data(&s, &units).unwrap();
        assert_eq!(f5.disturbance.as_ref().unwrap().vertex, 100);
        let at100 = f5.series[1]
            .points
            .iter()
            .find(|p| p.vertex == 100)
            .unwrap();
        // Runs 0.6 and 0.2 at vertex 100: mean 0.4, sample std sqrt(0.08) = 0.2828.
        assert!((at100.mean - 0.4).abs() < 1e-12);
        assert!((at100.std - 0.08f64.sqrt()).abs() < 1e-12);
        let f6 = fig6_data(&s, &units).unwrap();
        assert!(f6.series[1].points[1].1 < f6.series[1].points[0].1);
        let sums = units[1].summaries().unwrap();
        assert_eq!(sums.len(), 2);
        assert!((sums[0].max_lateral - 0.6).abs() < 1e-12);
        assert_eq!(sums[0].mean_speed, 2.0);
        assert!(sums[0].step_ms_median > 4.0 && sums[0].step_ms_p99 > sums[0].step_ms_median);
        let f7 = fig7_data(&Scenario::builtin("fig7").unwrap(), &units[0]).unwrap();
        assert_eq!(f7.traverses.len(), 2);
        assert!(f7.reference.len() > 400); // the offroad course: 438 vertices
        // The figures render from these inputs.
        let dir = crate::testutil::scratch_dir("closed-loop-figs");
        crate::plot::fig5_lateral_error(&dir, "fig5", &f5).unwrap();
        crate::plot::fig6_rms_per_run(&dir, "fig6", &f6).unwrap();
    }

    #[test]
    fn inconsistent_runs_are_named() {
        let mut u = unit("fast", &[0.5]);
        u.runs[0].speed.pop();
        let e = u.summaries().unwrap_err().to_string();
        assert!(e.contains("run 1") && e.contains("`speed`"), "{e}");
        let mut u = unit("fast", &[0.5]);
        u.runs[0].lateral_error[3] = f64::NAN;
        let e = fig6_data(&Scenario::builtin("fig6").unwrap(), &[u])
            .unwrap_err()
            .to_string();
        assert!(e.contains("`lateral_error` is not finite at step 3"), "{e}");
    }
}
