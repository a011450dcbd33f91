//! Driving a plant with the controller for one run.
//!
//! The plant is anything that implements [`ClosedLoopPlant`] (the simulator's plant through a
//! thin wrapper, a real robot's interface); the model comes from a callback so that a learner
//! can update it from the data of each step.

use fastslow_dynamics::{Input, RobotModel, State};
use fastslow_qp::QpStatus;

use crate::controller::{ControlOutput, MpcController};
use crate::error::MpcError;
use fastslow_dynamics::PathGeometry;

/// A plant the closed loop can drive at the controller's period.
pub trait ClosedLoopPlant {
    /// The state as the controller sees it (after localisation noise, if any).
    fn measure(&mut self) -> State;

    /// Applies `command` for one control period.
    fn apply(&mut self, command: &Input);

    /// The true lateral (contouring) error now, if the plant knows it (a simulator does; a
    /// real robot does not). Recorded next to the measured one for metrics.
    fn true_lateral_error(&self) -> Option<f64> {
        None
    }
}

/// What the model callback of [`run_closed_loop`] sees at step `k`: enough for a learner to
/// add the last transition (previous measured state, the command applied, this measurement)
/// and to look up the path section ahead.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopContext {
    /// Step index.
    pub k: usize,
    /// The measurement at step `k`.
    pub measured: State,
    /// The measurement at step `k − 1` (`None` at the first step).
    pub previous: Option<State>,
    /// The command applied between `k − 1` and `k`.
    pub last_command: Option<Input>,
    /// The controller's progress at step `k − 1` (m).
    pub last_progress: Option<f64>,
}

/// One step of a closed-loop run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRecord {
    /// Step index.
    pub k: usize,
    /// The measured state the controller used.
    pub state: State,
    /// The command applied.
    pub command: Input,
    /// Progress $d_0$ (m).
    pub progress: f64,
    /// Contouring (lateral) error of the measured position (m).
    pub e_c: f64,
    /// True lateral error from [`ClosedLoopPlant::true_lateral_error`] (m), when known.
    pub true_e_c: Option<f64>,
    /// Lag error (m).
    pub e_lag: f64,
    /// Predicted σ of the contouring error one step ahead (m).
    pub sigma_ec: f64,
    /// Contouring slack used by the plan (m).
    pub slack_used: f64,
    /// Input bounds whose tightening (26) was relaxed in the QP behind the command
    /// ([`ControlOutput::tightening_relaxed`]).
    pub tightening_relaxed: u32,
    /// Status of the last QP of the step.
    pub status: QpStatus,
    /// Whether the step used the fallback.
    pub fallback: bool,
    /// Wall-clock time of the control step (s).
    pub step_time: f64,
}

impl StepRecord {
    fn from_output(k: usize, state: State, true_e_c: Option<f64>, out: &ControlOutput) -> Self {
        Self {
            k,
            state,
            command: out.command,
            progress: out.progress,
            e_c: out.e_c,
            true_e_c,
            e_lag: out.e_lag,
            sigma_ec: out.sigma_ec,
            slack_used: out.slack_used,
            tightening_relaxed: out.tightening_relaxed,
            status: out.status,
            fallback: out.fallback,
            step_time: out.timing.total.as_secs_f64(),
        }
    }
}

/// The record of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedLoopRun {
    /// One record per control step.
    pub records: Vec<StepRecord>,
    /// True when the controller reported the end of the path before the step limit.
    pub finished: bool,
}

impl ClosedLoopRun {
    /// RMS of the true lateral error over the run (m); `None` when the plant does not know it.
    pub fn rms_true_contouring(&self) -> Option<f64> {
        let v: Option<Vec<f64>> = self.records.iter().map(|r| r.true_e_c).collect();
        let v = v?;
        let n = v.len().max(1) as f64;
        Some((v.iter().map(|e| e * e).sum::<f64>() / n).sqrt())
    }

    /// Largest absolute true lateral error (m); `None` when the plant does not know it.
    pub fn max_true_contouring(&self) -> Option<f64> {
        self.records
            .iter()
            .map(|r| r.true_e_c.map(f64::abs))
            .try_fold(0.0, |m, e| e.map(|e| f64::max(m, e)))
    }

    /// RMS contouring error of the measured positions over the run (m).
    pub fn rms_contouring(&self) -> f64 {
        let n = self.records.len().max(1) as f64;
        (self.records.iter().map(|r| r.e_c * r.e_c).sum::<f64>() / n).sqrt()
    }

    /// Largest absolute contouring error (m).
    pub fn max_contouring(&self) -> f64 {
        self.records.iter().map(|r| r.e_c.abs()).fold(0.0, f64::max)
    }

    /// Mean measured speed (m/s).
    pub fn mean_speed(&self) -> f64 {
        let n = self.records.len().max(1) as f64;
        self.records.iter().map(|r| r.state[3]).sum::<f64>() / n
    }

    /// Largest measured speed (m/s).
    pub fn top_speed(&self) -> f64 {
        self.records.iter().map(|r| r.state[3]).fold(0.0, f64::max)
    }

    /// Steps that used the fallback.
    pub fn fallbacks(&self) -> usize {
        self.records.iter().filter(|r| r.fallback).count()
    }

    /// Steps whose plan used more than 1 mm of contouring slack.
    pub fn slack_steps(&self) -> usize {
        self.records.iter().filter(|r| r.slack_used > 1e-3).count()
    }

    /// Steps whose QP relaxed the input tightening (26) somewhere in the horizon.
    pub fn relaxed_steps(&self) -> usize {
        self.records
            .iter()
            .filter(|r| r.tightening_relaxed > 0)
            .count()
    }

    /// Median and largest control step time (s).
    pub fn step_time_median_max(&self) -> (f64, f64) {
        let mut t: Vec<f64> = self.records.iter().map(|r| r.step_time).collect();
        if t.is_empty() {
            return (0.0, 0.0);
        }
        t.sort_by(f64::total_cmp);
        (t[t.len() / 2], t[t.len() - 1])
    }
}

/// Runs the controller on `plant` until the end of the path or `max_steps` steps.
///
/// At each step: measure, ask `model_for` for the model (it sees a [`LoopContext`], so a
/// learner can update from the last transition), compute the command, apply it.
///
/// # Errors
/// Any [`MpcError`] from [`MpcController::step`] (bad state or model).
pub fn run_closed_loop<P, Pl, F>(
    controller: &mut MpcController<P>,
    plant: &mut Pl,
    mut model_for: F,
    max_steps: usize,
) -> Result<ClosedLoopRun, MpcError>
where
    P: PathGeometry,
    Pl: ClosedLoopPlant,
    F: FnMut(&LoopContext) -> RobotModel,
{
    let mut records: Vec<StepRecord> = Vec::with_capacity(max_steps.min(100_000));
    let mut finished = false;
    for k in 0..max_steps {
        let s = plant.measure();
        let last = records.last();
        let ctx = LoopContext {
            k,
            measured: s,
            previous: last.map(|r| r.state),
            last_command: last.map(|r| r.command),
            last_progress: last.map(|r| r.progress),
        };
        let model = model_for(&ctx);
        let out = controller.step(&s, &model)?;
        records.push(StepRecord::from_output(
            k,
            s,
            plant.true_lateral_error(),
            &out,
        ));
        if out.finished {
            finished = true;
            break;
        }
        plant.apply(&out.command);
    }
    Ok(ClosedLoopRun { records, finished })
}
