//! The MPCC controller: progress tracking, SQP over the allocated QP, tightening from the
//! propagated covariance, fallback.
//!
//! # One control step ([`MpcController::step`] = [`MpcController::prepare`] +
//! [`MpcController::feedback`])
//! 1. Progress $d_0$ from the forward-only [`ProgressTracker`]; the measured heading is moved
//!    onto the branch of the path heading at $d_0$.
//! 2. Initial guess: the previous plan's inputs shifted by one step (last one repeated), rolled
//!    out through (31) and (18) from the measured state with the learner's mean weights. Without a
//!    previous plan: hold the measured speed and turn rate (or the plan of
//!    [`MpcController::warm_up`]).
//! 3. `sqp_iterations` times: linearise (31), the lag/contouring errors and the heading error
//!    about the current iterate; propagate the covariance along it under the feedback (32) with the
//!    configured [`Propagator`]; tighten (24), (26); write the values into the QP (pattern fixed);
//!    solve; the solution becomes the next iterate. A fixed point ends the SQP early: from the
//!    second iteration on, a solve that returns its start (the last solution) unchanged, `Solved`
//!    in 0 iterations, with a backend that has
//!    [`fixed_point_repeats`](fastslow_qp::QpCapabilities::fixed_point_repeats) (riccati with
//!    its warm start) and a sound propagation. Every further iteration would linearise at
//!    the same point and repeat that solve (every propagator is a function of its input), so
//!    they are recorded as that solve (status `Solved`, 0 iterations) and every output is the
//!    bits of the full `sqp_iterations` (tested; only the backend's set-up counters,
//!    [`MpcController::backend_stats`], and the timing show the solves that did not run). On
//!    the circle at 2 m/s this skips the third SQP iteration in 122 of 408 steps
//!    (`step_profile riccati x 200`: 322.8 M → 305.6 M instructions).
//! 4. The command is the first input of the last usable solution, clamped to the actuator and
//!    rate limits. If no solve of this step was usable, the shifted previous plan is used
//!    (`fallback = true`); without any plan, a stop: both commands move towards zero at their rate
//!    limits.
//!
//! # Real-time iteration (`rti = true`)
//! As acados' RTI: one SQP iteration per step, split in two phases.
//! - [`MpcController::prepare`] (before the measurement arrives): shift the plan, roll it out from
//!   the state the previous plan predicted for now, $\bar s_0$, linearise about it, propagate
//!   the covariance along it and tighten; then assemble the whole QP (and translate it for the
//!   warm start) with $\bar s_0$, $\bar d_0$ in the initial-state rows, and let the backend
//!   prepare its solve ([`fastslow_qp::QpBackend::prepare`]: OSQP validates, updates its
//!   matrices, refactorises and warm-starts here; [`fastslow_qp::QpBackend::prepare_ocp`]:
//!   riccati validates, loads, warm-starts and factorises at the warm start). Everything that
//!   does not depend on the measurement.
//! - [`MpcController::feedback`] (when the measurement $s_0$ arrives): progress $d_0$ and the
//!   heading branch, fix the initial state — the stage-0 dynamics become
//!   $s_1 = f(\bar s_0, \bar u_0) + A_0 (s_0 - \bar s_0) + B_0 (u_0 - \bar u_0)$ — which
//!   rewrites only the six initial-state equalities of the QP (the stage-0 dynamics offset and
//!   the progress row: exactly the entries that depend on the measurement, see
//!   [`crate::assembly`]), solve the QP (through
//!   [`fastslow_qp::QpBackend::solve_prepared`], told that only those rows changed), the
//!   command. The QP solved is bit for bit the one a full assembly from the measured state
//!   gives (tested); if the last command was changed in between
//!   ([`MpcController::set_last_command`]), the feedback assembles it in full.
//!
//! Without a plan to prepare from (the first step of a run without [`MpcController::warm_up`], or
//! after a stop), the feedback phase runs the full `sqp_iterations` from the measured state.
//!
//! # Working memory
//! Everything a step writes besides the run state (progress, plan, last command, counters) lives
//! in one workspace allocated at construction and cleared as a unit by
//! [`MpcController::reset`]: the linearisation, the nominal states and commands, the propagated
//! trajectory, the QP translation and warm start, the plan buffers ([`MpcController::plan`],
//! [`MpcController::plan_inputs`], [`MpcController::plan_progress`]) and the per-iteration
//! statuses ([`MpcController::statuses`], [`MpcController::iterations`]). `prepare` and
//! `feedback` allocate nothing of their own, and with a backend that solves in place (the
//! Riccati backend, which writes into the workspace's [`QpSolution`] through
//! [`QpBackend::solve_ocp_into`]) nothing at all (both tested with a counting allocator; a
//! sparse backend's [`QpBackend::solve`] returns an owned solution); [`MpcController::step`]
//! copies the plan into the owned [`ControlOutput`].

use std::time::{Duration, Instant};

use fastslow_dynamics::{
    Input, PathGeometry, ProgressTracker, RobotModel, State, jacobian_input, jacobian_state,
    path::Path, step as model_step,
};
use fastslow_propagate::{Feedback, Matrix5, PropagationInput, Propagator, Trajectory};
use fastslow_qp::{QpBackend, QpSolution, QpStatus};

use crate::assembly::{
    AssemblySettings, Linearisation, NU, NX, QpAssembly, StageData, is, islack, iu,
};
use crate::config::{InputFaultPolicy, MpcConfig};
use crate::error::MpcError;
use crate::horizon_model::HorizonModel;
use crate::path_ref::{check_path, path_errors, unwrap_near};
use crate::start_memory::StartMemory;
use crate::uncertainty::sigma_along;

/// Wall-clock time of the parts of one control step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepTiming {
    /// The whole step: preparation plus feedback.
    pub total: Duration,
    /// The preparation phase ([`MpcController::prepare`]); with RTI it holds the linearisation,
    /// propagation, assembly and the backend's preparation of the step's QP, which then do not
    /// count in the feedback phase.
    pub prepare: Duration,
    /// The feedback phase ([`MpcController::feedback`]): from the measurement to the command.
    pub feedback: Duration,
    /// Linearisation (Jacobians, path errors, references), all SQP iterations.
    pub linearise: Duration,
    /// Covariance propagation, all SQP iterations.
    pub propagate: Duration,
    /// Writing values into the QP, all SQP iterations (with RTI: the assembly in the
    /// preparation plus the initial-state rows in the feedback).
    pub assemble: Duration,
    /// QP solves, all SQP iterations (with RTI: the backend's preparation plus the solve).
    pub solve: Duration,
}

/// What [`MpcController::feedback`] returns: the command and the step's scalars, without the
/// plan (read it from the controller's buffers: [`MpcController::plan`] and friends).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlSummary {
    /// The command to apply $[v^{cmd}, \omega^{cmd}]$: always finite and within the actuator and
    /// rate limits.
    pub command: Input,
    /// Status of the last QP solved in this step ([`QpStatus::NumericalError`] if the backend
    /// returned an error).
    pub status: QpStatus,
    /// SQP iterations that ran (QPs solved or attempted) in this step.
    pub sqp_iterations: usize,
    /// Largest contouring slack of the accepted solution (m); 0 when the tightened contouring
    /// constraint held over the whole horizon.
    pub slack_used: f64,
    /// Input bounds of the QP behind the command whose tightening (26) was relaxed so that the
    /// rate-limited input chain stays feasible (0 to $2N$: one per stage and input). 0 when the
    /// tightened limits were used as computed.
    pub tightening_relaxed: u32,
    /// The bounds on $\lvert v^{cmd}\_0\rvert$ and $\lvert\omega^{cmd}\_0\rvert$ of that QP: the
    /// actuator limits tightened by (26) with the covariance of the measured state
    /// (`initial_cov_diag`), after any relaxation.
    pub input_bound: [f64; 2],
    /// Predicted standard deviation of the contouring error one step ahead (m), from the
    /// covariance used by the last QP.
    pub sigma_ec: f64,
    /// Largest predicted standard deviation of the contouring error over the horizon (m).
    pub sigma_ec_max: f64,
    /// Contouring error of the measured position at $d_0$ (m, positive left of the path).
    pub e_c: f64,
    /// Lag error of the measured position at $d_0$ (m).
    pub e_lag: f64,
    /// Heading error $\theta - \varphi(d_0)$ (rad).
    pub e_heading: f64,
    /// Progress $d_0$ (m).
    pub progress: f64,
    /// True when $d_0$ is within 5 cm of the end of the path.
    pub finished: bool,
    /// True when no QP of this step was usable and the command came from the shifted previous
    /// plan (or the stop command).
    pub fallback: bool,
    /// True when a non-finite measurement was replaced by the plan's prediction
    /// (`input_faults = "fallback"`).
    pub measurement_predicted: bool,
    /// True when the model was not valid and the last valid one was used (`fallback` policy).
    pub model_replaced: bool,
    /// Time spent in this step.
    pub timing: StepTiming,
}

/// What one control step returns.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlOutput {
    /// The command to apply $[v^{cmd}, \omega^{cmd}]$: always finite and within the actuator and
    /// rate limits.
    pub command: Input,
    /// Status of the last QP solved in this step ([`QpStatus::NumericalError`] if the backend
    /// returned an error).
    pub status: QpStatus,
    /// Status of each SQP iteration that ran (a failed iteration ends the SQP loop).
    pub statuses: Vec<QpStatus>,
    /// Solver iterations of each SQP iteration.
    pub iterations: Vec<u32>,
    /// Largest contouring slack of the accepted solution (m); 0 when the tightened contouring
    /// constraint held over the whole horizon.
    pub slack_used: f64,
    /// See [`ControlSummary::tightening_relaxed`].
    pub tightening_relaxed: u32,
    /// See [`ControlSummary::input_bound`].
    pub input_bound: [f64; 2],
    /// Predicted standard deviation of the contouring error one step ahead (m), from the
    /// covariance used by the last QP.
    pub sigma_ec: f64,
    /// Largest predicted standard deviation of the contouring error over the horizon (m).
    pub sigma_ec_max: f64,
    /// Contouring error of the measured position at $d_0$ (m, positive left of the path).
    pub e_c: f64,
    /// Lag error of the measured position at $d_0$ (m).
    pub e_lag: f64,
    /// Heading error $\theta - \varphi(d_0)$ (rad).
    pub e_heading: f64,
    /// Progress $d_0$ (m).
    pub progress: f64,
    /// True when $d_0$ is within 5 cm of the end of the path.
    pub finished: bool,
    /// True when no QP of this step was usable and the command came from the shifted previous
    /// plan (or the stop command).
    pub fallback: bool,
    /// Predicted mean states $\bar s_1 \dots \bar s_N$ of the plan.
    pub plan: Vec<State>,
    /// Planned commands $u_0 \dots u_{N-1}$.
    pub plan_inputs: Vec<Input>,
    /// Planned progress $d_1 \dots d_N$.
    pub plan_progress: Vec<f64>,
    /// See [`ControlSummary::measurement_predicted`].
    pub measurement_predicted: bool,
    /// See [`ControlSummary::model_replaced`].
    pub model_replaced: bool,
    /// Time spent in this step.
    pub timing: StepTiming,
}

/// Counters over the controller's life (since construction or [`MpcController::reset`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MpcStats {
    /// Control steps.
    pub steps: u64,
    /// Steps that used the fallback.
    pub fallbacks: u64,
    /// QP solves with a status that is not usable (or a non-finite solution).
    pub failed_solves: u64,
    /// QP solves where the backend returned an error.
    pub qp_errors: u64,
    /// Steps whose accepted plan used contouring slack (> 1 mm).
    pub slack_steps: u64,
    /// Propagations that failed (the tightening then uses the largest allowed values).
    pub propagation_failures: u64,
    /// Steps whose QP behind the command had a relaxed input tightening
    /// ([`ControlSummary::tightening_relaxed`] > 0).
    pub relaxed_steps: u64,
    /// Steps solved from the plan's prediction because the measurement had a non-finite entry
    /// (`input_faults = "fallback"`).
    pub predicted_steps: u64,
    /// Steps that commanded a stop without solving because of bad input (`fallback` policy).
    pub stops: u64,
    /// Steps whose model was not valid and was replaced by the last valid one (or a stop).
    pub bad_models: u64,
}

/// The controller's working memory: every buffer a control step writes, allocated once at
/// construction (sized by the horizon and the QP) and cleared as a unit by
/// [`Workspace::clear`], as OpEn's `PanocCache`.
///
/// Allocates, for horizon $N$ and a QP of $n = 10N$ variables and $m = 14N$ rows: the
/// linearisation ($3N$ stage records), $N + 1$ nominal states, $N$ commands, the propagated
/// trajectory ($N + 1$ means, covariances, feedback deviations), three vectors of length $n$
/// (translation, warm start, solution in $z$), one of length $m$, the plan ($N$ states, inputs,
/// progress values) and the per-iteration statuses and solver iterations (capacity
/// `sqp_iterations`).
#[derive(Debug, Clone)]
struct Workspace {
    /// The linearisation point (the iterate) and the stage data of the QP.
    lin: Linearisation,
    /// Nominal states $\bar s_0..\bar s_N$ of the iterate (without $d$).
    s_nom: Vec<State>,
    /// Nominal commands of the iterate, for the propagator.
    cmds: Vec<Input>,
    /// The propagated means and covariances along the iterate.
    traj: Trajectory,
    /// Translation $o$ of the QP variables in this step ($w = z - o$), see `warm_start_shift`.
    offset: Vec<f64>,
    /// The backend's warm start: its last usable solution, in its own (translated) variables.
    x_warm: Vec<f64>,
    /// Scratch of length $m$ for the translation.
    row_scratch: Vec<f64>,
    /// The linearisation and translation of the last QP, when its sparse form is still to be
    /// written ([`MpcController::qp`] writes it on demand; see `sparse_pending`).
    sparse_lin: Linearisation,
    sparse_offset: Vec<f64>,
    /// Status of each SQP iteration of the last step.
    statuses: Vec<QpStatus>,
    /// Solver iterations of each SQP iteration of the last step.
    iterations: Vec<u32>,
    /// The last QP solution (sparse layout), its vectors reused by every solve
    /// ([`QpAssembly::solve_into`]).
    solution: QpSolution,
    /// The plan of the last step: predicted states, commands, progress.
    plan: Vec<State>,
    plan_inputs: Vec<Input>,
    plan_progress: Vec<f64>,
    /// $(\sigma^c_1, \max_k\sigma^c_k)$ of the last propagation.
    sigma: (f64, f64),
    /// Relaxed input bounds of the last tightening.
    relaxed: u32,
    /// Timing of the step under way (the preparation is recorded before the feedback).
    timing: StepTiming,
    /// The model of each stage for the step under way (all equal for a single model).
    models: Vec<RobotModel>,
    /// True when `models` came from [`HorizonModel::PerStage`] (propagated per stage).
    per_stage: bool,
    /// The last valid model(s) seen: the `fallback` policy's substitute for an invalid one.
    last_models: Vec<RobotModel>,
    /// `per_stage` of `last_models`.
    last_per_stage: bool,
}

impl Workspace {
    fn new(horizon: usize, qp_n: usize, qp_m: usize, sqp_iterations: usize) -> Self {
        let n = horizon;
        Self {
            lin: Linearisation::zeros(n),
            s_nom: vec![State::zeros(); n + 1],
            cmds: vec![Input::zeros(); n],
            traj: Trajectory::new(n),
            offset: vec![0.0; qp_n],
            x_warm: vec![0.0; qp_n],
            row_scratch: vec![0.0; qp_m],
            sparse_lin: Linearisation::zeros(n),
            sparse_offset: vec![0.0; qp_n],
            statuses: Vec::with_capacity(sqp_iterations),
            iterations: Vec::with_capacity(sqp_iterations),
            solution: QpSolution {
                x: Vec::with_capacity(qp_n),
                y: Vec::with_capacity(qp_m),
                ..QpSolution::unsolved()
            },
            plan: vec![State::zeros(); n],
            plan_inputs: vec![Input::zeros(); n],
            plan_progress: vec![0.0; n],
            sigma: (0.0, 0.0),
            relaxed: 0,
            timing: StepTiming::default(),
            models: vec![placeholder_model(); n],
            per_stage: false,
            last_models: vec![placeholder_model(); n],
            last_per_stage: false,
        }
    }

    /// Back to the state after construction, without allocating.
    fn clear(&mut self) {
        let lin = &mut self.lin;
        lin.s0 = State::zeros();
        lin.d0 = 0.0;
        lin.u_prev = [0.0; NU];
        lin.z_state.iter_mut().for_each(|z| *z = [0.0; NX]);
        lin.z_input.iter_mut().for_each(|z| *z = [0.0; NU]);
        lin.stages.iter_mut().for_each(|s| *s = StageData::zero());
        self.s_nom.iter_mut().for_each(|s| *s = State::zeros());
        self.cmds.iter_mut().for_each(|u| *u = Input::zeros());
        // Shrinking then growing within the capacity zero-fills without allocating.
        self.traj.set_horizon(0);
        self.traj.set_horizon(self.cmds.len());
        self.offset.iter_mut().for_each(|v| *v = 0.0);
        self.x_warm.iter_mut().for_each(|v| *v = 0.0);
        self.row_scratch.iter_mut().for_each(|v| *v = 0.0);
        self.statuses.clear();
        self.iterations.clear();
        // As `QpSolution::unsolved`, keeping the vectors' capacity.
        let sol = &mut self.solution;
        sol.x.clear();
        sol.y.clear();
        (sol.status, sol.objective, sol.iterations) = (QpStatus::NumericalError, f64::NAN, 0);
        self.plan.iter_mut().for_each(|s| *s = State::zeros());
        self.plan_inputs
            .iter_mut()
            .for_each(|u| *u = Input::zeros());
        self.plan_progress.iter_mut().for_each(|d| *d = 0.0);
        self.sigma = (0.0, 0.0);
        self.relaxed = 0;
        self.timing = StepTiming::default();
        self.models
            .iter_mut()
            .for_each(|m| *m = placeholder_model());
        self.per_stage = false;
        self.last_models
            .iter_mut()
            .for_each(|m| *m = placeholder_model());
        self.last_per_stage = false;
    }

    /// Loads `model` into `models` (no allocation: the stage count was checked).
    fn load(&mut self, model: HorizonModel<'_>) {
        match model {
            HorizonModel::Single(m) => {
                self.models.iter_mut().for_each(|s| *s = *m);
                self.per_stage = false;
            }
            HorizonModel::PerStage(ms) => {
                self.models.copy_from_slice(ms);
                self.per_stage = true;
            }
        }
    }

    /// `models` becomes the last valid model.
    fn remember(&mut self) {
        self.last_models.copy_from_slice(&self.models);
        self.last_per_stage = self.per_stage;
    }

    /// The last valid model back into `models`.
    fn recall(&mut self) {
        self.models.copy_from_slice(&self.last_models);
        self.per_stage = self.last_per_stage;
    }
}

/// The zero model the model buffers hold before a model is given (never planned with).
fn placeholder_model() -> RobotModel {
    let a = fastslow_dynamics::ActuatorModel::certain(nalgebra::Vector2::zeros(), 0.0);
    RobotModel { v: a, omega: a }
}

/// Where the controller is between [`MpcController::prepare`] and
/// [`MpcController::feedback`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Nothing prepared: the next `feedback` prepares first.
    Idle,
    /// Prepared; `linearised` when the RTI preparation linearised about the predicted state,
    /// `assembled` when it also assembled the QP there and the backend accepted its
    /// preparation (the feedback then only rewrites the initial-state rows).
    Prepared { linearised: bool, assembled: bool },
}

/// The tube MPCC path-following controller. See the [module docs](self).
pub struct MpcController<P: PathGeometry = Path> {
    config: MpcConfig,
    path: P,
    settings: AssemblySettings,
    qp: QpAssembly,
    backend: Box<dyn QpBackend>,
    propagator: Box<dyn Propagator + Send>,
    tracker: ProgressTracker,
    cov0: Matrix5,
    ws: Workspace,
    shift: bool,
    /// The warm starts of the last run's first steps (see [`crate::start_memory`]).
    start_memory: StartMemory,
    /// The backend moves its own warm start one stage earlier when the plan is shifted
    /// (`warm_start_shift` with a backend that has [`QpCapabilities::time_shift`]).
    ///
    /// [`QpCapabilities::time_shift`]: fastslow_qp::QpCapabilities::time_shift
    time_shift: bool,
    /// True when the backend was made from `config.backend` (so `reset` can make a fresh one).
    backend_by_name: bool,
    has_plan: bool,
    /// The plan is for the current instant (made by `warm_up`): the next preparation does not
    /// shift it.
    plan_is_current: bool,
    phase: Phase,
    last_input: [f64; NU],
    /// A valid model was seen since the last reset (kept in the workspace's `last_models`).
    has_last_model: bool,
    /// Consecutive non-finite measurements.
    bad_streak: usize,
    stats: MpcStats,
    /// With RTI, assemble the QP and prepare the backend in the preparation phase (always on;
    /// off only in the test that compares the split with assembling everything in the
    /// feedback phase, the controller before the split).
    rti_split: bool,
    /// The sparse form of the last QP is not written yet: a stage-structured backend solved
    /// the stage-wise form, and only [`MpcController::qp`] reads the sparse one, so it is
    /// written from the workspace's `sparse_lin` and `sparse_offset` when asked for (2.3 % of
    /// the Riccati backend's step in instructions otherwise, at every step).
    sparse_pending: bool,
}

impl<P: PathGeometry> std::fmt::Debug for MpcController<P> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MpcController")
            .field("config", &self.config)
            .field("backend", &self.backend.name())
            .field("propagator", &self.propagator.name())
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl<P: PathGeometry> MpcController<P> {
    /// Builds the controller: checks the configuration and the path, creates the backend and the
    /// propagator by name, and allocates the QP once.
    ///
    /// # Errors
    /// [`MpcError::Config`] for a bad field or an unknown propagator, [`MpcError::Path`] for a
    /// path that cannot be followed, [`MpcError::Qp`] for an unknown backend.
    pub fn new(config: MpcConfig, path: P) -> Result<Self, MpcError> {
        config.check()?;
        let backend = fastslow_qp::backend_by_name(&config.backend, config.qp)?;
        let mut mpc = Self::with_backend(config, path, backend)?;
        mpc.backend_by_name = true;
        Ok(mpc)
    }

    /// As [`MpcController::new`] with a backend supplied by the caller (`config.backend` and
    /// `config.qp` are then not used). The controller reads only the primal part of its
    /// solutions and tells the backend so ([`QpBackend::set_primal_only`]).
    ///
    /// # Errors
    /// As [`MpcController::new`].
    pub fn with_backend(
        config: MpcConfig,
        path: P,
        mut backend: Box<dyn QpBackend>,
    ) -> Result<Self, MpcError> {
        backend.set_primal_only(true);
        config.check()?;
        check_path(&path)?;
        let propagator =
            fastslow_propagate::propagator_by_name(&config.propagator, config.propagator_seed)
                .map_err(|e| MpcError::Config(format!("propagator: {e}")))?;
        let settings = AssemblySettings {
            dt: config.dt,
            weights: config.weights,
            e_c_max: config.e_c_max,
            dv_max: config.limits.v_rate_max * config.dt,
            domega_max: config.limits.omega_rate_max * config.dt,
            progress_max: config.limits.progress_max,
            slack_linear: config.slack_linear,
            slack_quadratic: config.slack_quadratic,
        };
        let n = config.horizon;
        let mut qp = QpAssembly::new(n, &settings)?;
        let (qp_n, qp_m) = (qp.problem().n(), qp.problem().m());
        let caps = backend.capabilities();
        qp.set_stagewise(caps.stage_structured);
        let shift = config.warm_start_shift && config.qp.warm_start && caps.warm_start;
        let time_shift = config.warm_start_shift && config.qp.warm_start && caps.time_shift;
        let cov0 = Matrix5::from_diagonal(&nalgebra::Vector5::from_column_slice(
            &config.initial_cov_diag,
        ));
        Ok(Self {
            tracker: ProgressTracker::new(config.progress_search),
            settings,
            qp,
            backend,
            propagator,
            cov0,
            ws: Workspace::new(n, qp_n, qp_m, config.sqp_iterations),
            shift,
            sparse_pending: false,
            start_memory: StartMemory::new(config.start_memory_steps),
            time_shift,
            backend_by_name: false,
            has_plan: false,
            plan_is_current: false,
            phase: Phase::Idle,
            last_input: [0.0; NU],
            has_last_model: false,
            bad_streak: 0,
            stats: MpcStats::default(),
            rti_split: true,
            config,
            path,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &MpcConfig {
        &self.config
    }

    /// The path being followed.
    pub fn path(&self) -> &P {
        &self.path
    }

    /// Counters since construction or the last reset.
    pub fn stats(&self) -> MpcStats {
        self.stats
    }

    /// The QP of the last SQP iteration as the backend saw it: in the translated variables
    /// $w = z - o$ when the warm-start shift is active (see [`MpcController::qp_offset`]).
    /// With a stage-structured backend its sparse form is written here, on the first call
    /// after the step (the backend solved the stage-wise form); hence `&mut self`.
    pub fn qp(&mut self) -> &fastslow_qp::QpProblem {
        if std::mem::take(&mut self.sparse_pending) {
            let ws = &mut self.ws;
            self.qp.update_sparse(&self.settings, &ws.sparse_lin);
            if self.shift {
                self.qp.translate(&ws.sparse_offset, &mut ws.row_scratch);
            }
        }
        self.qp.problem()
    }

    /// The translation $o$ of the last step's QP variables ($z = w + o$), or `None` when the
    /// warm-start shift is off (then the QP is in $z$ itself).
    pub fn qp_offset(&self) -> Option<&[f64]> {
        self.shift.then_some(&self.ws.offset[..])
    }

    /// The name of the QP backend.
    pub fn backend_name(&self) -> &'static str {
        self.backend.name()
    }

    /// Set-up counters of the QP backend (rebuilds versus in-place updates). They count the
    /// solves that ran: not the SQP iterations a fixed point skipped (see the module docs,
    /// step 3), which the step's `statuses` and `iterations` record.
    pub fn backend_stats(&self) -> fastslow_qp::QpStats {
        self.backend.stats()
    }

    /// Predicted mean states $\bar s_1 \dots \bar s_N$ of the last step's plan (a view of the
    /// controller's buffer; overwritten by the next step).
    pub fn plan(&self) -> &[State] {
        &self.ws.plan
    }

    /// Planned commands $u_0 \dots u_{N-1}$ of the last step.
    pub fn plan_inputs(&self) -> &[Input] {
        &self.ws.plan_inputs
    }

    /// Planned progress $d_1 \dots d_N$ of the last step.
    pub fn plan_progress(&self) -> &[f64] {
        &self.ws.plan_progress
    }

    /// Status of each SQP iteration of the last step.
    pub fn statuses(&self) -> &[QpStatus] {
        &self.ws.statuses
    }

    /// Solver iterations of each SQP iteration of the last step.
    pub fn iterations(&self) -> &[u32] {
        &self.ws.iterations
    }

    /// Starts a new run on the same path: forgets progress, plan, last command, counters and
    /// the solver's warm start, and clears the workspace as a unit. It keeps only the start
    /// memory (the backend's warm starts of the run's first steps, for the same steps of the
    /// next run: see `MpcConfig::start_memory_steps`), which moves where the next run's solves
    /// of those steps begin, not their answers; after [`MpcController::forget_runs`] too, or
    /// with a backend that saves no warm start, a run after `reset` is bit-for-bit the run of a
    /// fresh controller (tested). The QP stays allocated; a backend made
    /// by name is replaced by a fresh one (set up again on the next solve: call
    /// [`MpcController::warm_up`] to do that before the run); a backend given to
    /// [`MpcController::with_backend`] is kept, with whatever warm start it holds.
    pub fn reset(&mut self) {
        self.start_memory.next_run();
        self.tracker.reset();
        self.has_plan = false;
        self.plan_is_current = false;
        self.phase = Phase::Idle;
        self.last_input = [0.0; NU];
        self.has_last_model = false;
        self.bad_streak = 0;
        self.stats = MpcStats::default();
        let x_warm = std::mem::take(&mut self.ws.x_warm);
        self.ws.clear();
        self.ws.x_warm = x_warm;
        if self.backend_by_name
            && let Ok(b) = fastslow_qp::backend_by_name(&self.config.backend, self.config.qp)
        {
            self.backend = b;
            self.backend.set_primal_only(true);
            self.ws.x_warm.iter_mut().for_each(|v| *v = 0.0);
        }
    }

    /// Forgets the start memory of the runs so far (see [`MpcController::reset`]), the one
    /// under way too, which saves nothing more: with a `reset` after it, the next run is the
    /// run of a fresh controller (tested, also when called during a run).
    pub fn forget_runs(&mut self) {
        self.start_memory.forget();
    }

    /// Tells the controller which command is currently applied (e.g. the robot starts moving):
    /// the first rate constraint is taken against it. Clamped to the actuator limits.
    pub fn set_last_command(&mut self, u: &Input) {
        let lim = &self.config.limits;
        self.last_input[0] = finite_or(u[0], 0.0).clamp(-lim.v_max, lim.v_max);
        self.last_input[1] = finite_or(u[1], 0.0).clamp(-lim.omega_max, lim.omega_max);
    }

    /// Starts a run warm, before the first measurement: solves the control problem at the
    /// expected start state `start` (e.g. the start of the path at rest) as a step would, so
    /// that the QP backend is set up (its workspace allocated and factorised) and an initial plan
    /// exists; then forgets everything else of that step (progress, last command, counters), so
    /// the first [`MpcController::step`] starts from this plan, unshifted, instead of the cold
    /// "hold the measured rates" guess. Call after [`MpcController::reset`] (or construction)
    /// and [`MpcController::set_last_command`].
    ///
    /// Optional: a run without it is the run of today's controller; a run with it differs only
    /// in the first steps' initial guess and warm start (its commands are solutions of the same
    /// QPs to the solver's tolerance).
    ///
    /// # Errors
    /// As [`MpcController::step`].
    pub fn warm_up<'m>(
        &mut self,
        start: &State,
        model: impl Into<HorizonModel<'m>>,
    ) -> Result<(), MpcError> {
        let model = model.into();
        if let Some(i) = start.iter().position(|v| !v.is_finite()) {
            return Err(MpcError::Input(format!(
                "start state component {i} is {}",
                start[i]
            )));
        }
        check_horizon_model(model, self.config.horizon)?;
        let (last_input, stats) = (self.last_input, self.stats);
        self.phase = Phase::Idle;
        self.ws.load(model);
        let summary = self.control(start)?;
        self.tracker.reset();
        self.last_input = last_input;
        self.stats = stats;
        // A plan is kept only when the warm-up solve was usable.
        self.has_plan = !summary.fallback;
        self.plan_is_current = self.has_plan;
        self.phase = Phase::Idle;
        Ok(())
    }

    /// The preparation phase of a step, before the measurement arrives: shifts the previous plan
    /// by one step and, with `rti`, rolls it out from the state it predicted for now, linearises
    /// about it, propagates the covariance along it, assembles the QP and prepares the
    /// backend's solve (see the [module docs](self)). Idempotent
    /// until the next [`MpcController::feedback`]; [`MpcController::step`] calls both. With RTI
    /// the model given here is the one the step's QP is linearised with (the model given to
    /// `feedback` serves a cold start).
    ///
    /// # Errors
    /// [`MpcError::Input`] when a model is not valid (with `input_faults = "fallback"` the last
    /// valid model is used instead, and without one nothing is prepared).
    pub fn prepare<'m>(&mut self, model: impl Into<HorizonModel<'m>>) -> Result<(), MpcError> {
        if self.phase != Phase::Idle {
            return Ok(());
        }
        if self.screen_model(model.into())? {
            self.prepare_with()
        } else {
            self.phase = Phase::Prepared {
                linearised: false,
                assembled: false,
            };
            Ok(())
        }
    }

    /// Loads the model to use into the workspace: `model` when valid (a single model, or one
    /// valid model per stage); otherwise an error, or with the `fallback` policy the last valid
    /// model (`false` without one). Counts nothing, remembers nothing.
    fn screen_model(&mut self, model: HorizonModel<'_>) -> Result<bool, MpcError> {
        match check_horizon_model(model, self.config.horizon) {
            Ok(()) => {
                self.ws.load(model);
                Ok(true)
            }
            Err(e) if self.config.input_faults == InputFaultPolicy::Error => Err(e),
            Err(_) if self.has_last_model => {
                self.ws.recall();
                Ok(true)
            }
            Err(_) => Ok(false),
        }
    }

    /// [`MpcController::prepare`] with the checked model(s) in the workspace.
    fn prepare_with(&mut self) -> Result<(), MpcError> {
        if self.phase != Phase::Idle {
            return Ok(());
        }
        let t_start = Instant::now();
        self.ws.timing = StepTiming::default();
        let n = self.config.horizon;
        let (mut linearised, mut assembled) = (false, false);
        if self.has_plan && !self.plan_is_current {
            let predicted = self.ws.lin.z_state[0];
            let lin = &mut self.ws.lin;
            lin.z_input.rotate_left(1);
            lin.z_input[n - 1] = lin.z_input[n.saturating_sub(2)];
            if self.time_shift {
                self.backend.shift_warm_start();
            }
            // In a run's first steps the same step of the last run is the better start.
            // (`stats.steps` counts this run's steps so far: it is this step's index.) Not
            // for a backend started from a translation (`shift`), whose start it would not be.
            if !self.shift {
                self.start_memory
                    .load(self.stats.steps, self.backend.as_mut());
            }
            if self.config.rti && predicted.iter().all(|v| v.is_finite()) {
                lin.s0 = State::new(
                    predicted[0],
                    predicted[1],
                    predicted[2],
                    predicted[3],
                    predicted[4],
                );
                lin.d0 = predicted[5];
                lin.u_prev = self.last_input;
                self.rollout();
                let t = Instant::now();
                self.linearise();
                self.ws.timing.linearise += t.elapsed();
                let t = Instant::now();
                self.ws.sigma = self.tighten();
                self.ws.timing.propagate += t.elapsed();
                linearised = true;
                if self.rti_split {
                    // Everything of the QP but the initial-state rows (see the assembly's
                    // module docs); those hold the prediction until the measurement arrives.
                    let t = Instant::now();
                    self.set_offset();
                    self.sparse_pending = false;
                    self.qp.update(&self.settings, &self.ws.lin);
                    if self.shift {
                        self.qp.translate(&self.ws.offset, &mut self.ws.row_scratch);
                    }
                    self.ws.timing.assemble += t.elapsed();
                    // A refused preparation is not an error here: the feedback then assembles
                    // and solves in full, and the solve reports it.
                    let t = Instant::now();
                    assembled = self.qp.prepare_backend(self.backend.as_mut()).is_ok();
                    self.ws.timing.solve += t.elapsed();
                }
            }
        }
        self.plan_is_current = false;
        self.phase = Phase::Prepared {
            linearised,
            assembled,
        };
        self.ws.timing.prepare = t_start.elapsed();
        Ok(())
    }

    /// The translation $o$ of this step's QP variables (`warm_start_shift`): the backend's
    /// warm start (its last solution, in $w$) stands for the iterate in $z$.
    fn set_offset(&mut self) {
        let ws = &mut self.ws;
        for k in 0..self.config.horizon {
            for i in 0..NU {
                ws.offset[iu(k, i)] = ws.lin.z_input[k][i] - ws.x_warm[iu(k, i)];
            }
            for j in 0..NX {
                ws.offset[is(k, j)] = ws.lin.z_state[k][j] - ws.x_warm[is(k, j)];
            }
            ws.offset[islack(k)] = -ws.x_warm[islack(k)];
        }
    }

    /// The feedback phase of a step: from the measured state to the command (prepares first if
    /// [`MpcController::prepare`] was not called). Allocates nothing; the plan is in
    /// [`MpcController::plan`], [`MpcController::plan_inputs`], [`MpcController::plan_progress`].
    ///
    /// With `input_faults = "fallback"` bad input is never an error: see
    /// [`InputFaultPolicy`] (a non-finite measurement component is replaced by the plan's
    /// prediction for now, an invalid model by the last valid one, and otherwise the command is a
    /// stop within the rate limits; the command is finite and within the limits in every case).
    ///
    /// # Errors
    /// With the default `input_faults = "error"`: [`MpcError::Input`] when the state has a
    /// non-finite entry or a model is not valid
    /// ([`fastslow_dynamics::ActuatorModel::is_valid`]). Solver failures are not errors: see
    /// [`ControlSummary::fallback`].
    pub fn feedback<'m>(
        &mut self,
        measured: &State,
        model: impl Into<HorizonModel<'m>>,
    ) -> Result<ControlSummary, MpcError> {
        let model = model.into();
        let t_start = Instant::now();
        let fallback_policy = self.config.input_faults == InputFaultPolicy::Fallback;
        let model_replaced = check_horizon_model(model, self.config.horizon).is_err();
        if !self.screen_model(model)? {
            return Ok(self.stop(t_start, model_replaced, false));
        }
        if model_replaced {
            self.stats.bad_models += 1;
        } else {
            self.ws.remember();
            self.has_last_model = true;
        }
        let mut state = *measured;
        let predicted = state.iter().any(|v| !v.is_finite());
        if !predicted {
            self.bad_streak = 0;
        } else if !fallback_policy {
            let i = state.iter().position(|v| !v.is_finite()).unwrap_or(0);
            return Err(MpcError::Input(format!(
                "measured state component {i} is {}",
                measured[i]
            )));
        } else {
            self.bad_streak += 1;
            if !self.has_plan || self.bad_streak > self.config.max_predicted_steps {
                return Ok(self.stop(t_start, model_replaced, true));
            }
            // The plan of the last step predicted its first state for now.
            let prediction = self.ws.plan[0];
            for (s, p) in state.iter_mut().zip(prediction.iter()) {
                if !s.is_finite() {
                    *s = *p;
                }
            }
            if state.iter().any(|v| !v.is_finite()) {
                return Ok(self.stop(t_start, model_replaced, true));
            }
            self.stats.predicted_steps += 1;
        }
        self.prepare_with()?;
        let mut summary = self.control(&state)?;
        self.start_memory
            .save(self.stats.steps.saturating_sub(1), self.backend.as_ref());
        summary.measurement_predicted = predicted;
        summary.model_replaced = model_replaced;
        Ok(summary)
    }

    /// The stop of the `fallback` policy: both commands towards zero at their rate limits, no
    /// QP; the plan is dropped (the next good step starts cold). Errors of the state are NaN
    /// (not measured).
    fn stop(&mut self, t_start: Instant, model_replaced: bool, predicted: bool) -> ControlSummary {
        let mut timing = if self.phase == Phase::Idle {
            StepTiming::default()
        } else {
            self.ws.timing
        };
        self.phase = Phase::Idle;
        let (dv, dw) = (self.settings.dv_max, self.settings.domega_max);
        let raw = [
            toward_zero(self.last_input[0], dv),
            toward_zero(self.last_input[1], dw),
            0.0,
        ];
        let command = self.clamp_command(&raw);
        self.last_input = [command[0], command[1], 0.0];
        self.has_plan = false;
        self.plan_is_current = false;
        self.ws.statuses.clear();
        self.ws.iterations.clear();
        self.stats.steps += 1;
        self.stats.fallbacks += 1;
        self.stats.stops += 1;
        if model_replaced {
            self.stats.bad_models += 1;
        }
        let lim = &self.config.limits;
        timing.feedback = t_start.elapsed();
        timing.total = timing.prepare + timing.feedback;
        ControlSummary {
            command,
            status: QpStatus::NumericalError,
            sqp_iterations: 0,
            slack_used: 0.0,
            tightening_relaxed: 0,
            input_bound: [lim.v_max, lim.omega_max],
            sigma_ec: 0.0,
            sigma_ec_max: 0.0,
            e_c: f64::NAN,
            e_lag: f64::NAN,
            e_heading: f64::NAN,
            progress: self.tracker.progress().unwrap_or(0.0),
            finished: false,
            fallback: true,
            measurement_predicted: predicted,
            model_replaced,
            timing,
        }
    }

    /// One control step from the measured state and the learner's current model:
    /// [`MpcController::prepare`] then [`MpcController::feedback`], with the plan copied into
    /// the returned [`ControlOutput`] (allocates the output's vectors; see
    /// [`MpcController::step_into`] to reuse them).
    ///
    /// # Errors
    /// As [`MpcController::feedback`]: with the default `input_faults = "error"`,
    /// [`MpcError::Input`] when the state has a non-finite entry or a model is not valid
    /// ([`fastslow_dynamics::ActuatorModel::is_valid`]). Solver failures are not errors: see
    /// [`ControlOutput::fallback`].
    pub fn step<'m>(
        &mut self,
        measured: &State,
        model: impl Into<HorizonModel<'m>>,
    ) -> Result<ControlOutput, MpcError> {
        let s = self.feedback(measured, model)?;
        Ok(ControlOutput {
            command: s.command,
            status: s.status,
            statuses: self.ws.statuses.clone(),
            iterations: self.ws.iterations.clone(),
            slack_used: s.slack_used,
            tightening_relaxed: s.tightening_relaxed,
            input_bound: s.input_bound,
            sigma_ec: s.sigma_ec,
            sigma_ec_max: s.sigma_ec_max,
            e_c: s.e_c,
            e_lag: s.e_lag,
            e_heading: s.e_heading,
            progress: s.progress,
            finished: s.finished,
            fallback: s.fallback,
            plan: self.ws.plan.clone(),
            plan_inputs: self.ws.plan_inputs.clone(),
            plan_progress: self.ws.plan_progress.clone(),
            measurement_predicted: s.measurement_predicted,
            model_replaced: s.model_replaced,
            timing: s.timing,
        })
    }

    /// [`MpcController::step`] into a caller-lent output: the vectors of `out` are overwritten
    /// in place (no allocation once they have the capacity of one step's output, e.g. after the
    /// first call), everything else is replaced. On error `out` is unchanged.
    ///
    /// # Errors
    /// As [`MpcController::step`].
    pub fn step_into<'m>(
        &mut self,
        measured: &State,
        model: impl Into<HorizonModel<'m>>,
        out: &mut ControlOutput,
    ) -> Result<(), MpcError> {
        let s = self.feedback(measured, model)?;
        out.statuses.clone_from(&self.ws.statuses);
        out.iterations.clone_from(&self.ws.iterations);
        out.plan.clone_from(&self.ws.plan);
        out.plan_inputs.clone_from(&self.ws.plan_inputs);
        out.plan_progress.clone_from(&self.ws.plan_progress);
        out.command = s.command;
        out.status = s.status;
        out.slack_used = s.slack_used;
        out.tightening_relaxed = s.tightening_relaxed;
        out.input_bound = s.input_bound;
        out.sigma_ec = s.sigma_ec;
        out.sigma_ec_max = s.sigma_ec_max;
        out.e_c = s.e_c;
        out.e_lag = s.e_lag;
        out.e_heading = s.e_heading;
        out.progress = s.progress;
        out.finished = s.finished;
        out.fallback = s.fallback;
        out.measurement_predicted = s.measurement_predicted;
        out.model_replaced = s.model_replaced;
        out.timing = s.timing;
        Ok(())
    }

    /// The step after the preparation (inputs already checked): progress, initial guess, SQP,
    /// command, plan buffers.
    fn control(&mut self, measured: &State) -> Result<ControlSummary, MpcError> {
        self.prepare_with()?;
        let t_start = Instant::now();
        let (linearised, assembled) = match self.phase {
            Phase::Prepared {
                linearised,
                assembled,
            } => (linearised, assembled),
            Phase::Idle => (false, false),
        };
        self.phase = Phase::Idle;
        let n = self.config.horizon;
        let mut timing = self.ws.timing;

        // 1. Progress and heading branch.
        let d0 = self.tracker.update(&self.path, measured[0], measured[1]);
        let r0 = path_errors(&self.path, measured[0], measured[1], d0);
        let mut s0 = *measured;
        s0[2] = unwrap_near(measured[2], r0.reference.heading);
        let had_plan = self.has_plan;
        let rti_ready = self.config.rti && linearised;
        // The prepared QP holds everything but the initial-state rows, unless the last command
        // changed since (`set_last_command`): it enters the first rate term and rows, and the
        // preparation's tightening, so the QP is then assembled in full (as before the split).
        let qp_prepared = rti_ready && assembled && self.ws.lin.u_prev == self.last_input;
        if rti_ready {
            // RTI: the QP was linearised about the predicted state s̄_0; fix the measured one.
            let ds = s0 - self.ws.s_nom[0];
            let sd = &mut self.ws.lin.stages[0];
            sd.f += sd.a * ds;
        }
        self.ws.lin.s0 = s0;
        self.ws.lin.d0 = d0;
        self.ws.lin.u_prev = self.last_input;

        // 2. Initial guess: shifted previous plan (or hold the current rates), rolled out.
        if !rti_ready {
            if !had_plan {
                let lim = &self.config.limits;
                let guess = [
                    s0[3].clamp(-lim.v_max, lim.v_max),
                    s0[4].clamp(-lim.omega_max, lim.omega_max),
                    s0[3].clamp(0.0, lim.progress_max),
                ];
                self.ws.lin.z_input.iter_mut().for_each(|u| *u = guess);
            }
            self.rollout();
        }

        // 3. SQP. The QP is solved in w = z − o with o chosen so that the backend's warm start
        // (its last solution, in w) stands for this step's initial guess in z.
        // (A prepared QP is translated already.)
        if self.shift && !qp_prepared {
            self.set_offset();
        }
        self.ws.statuses.clear();
        self.ws.iterations.clear();
        let iterations = if rti_ready {
            1
        } else {
            self.config.sqp_iterations
        };
        let mut accepted = false;
        // See the loop's end: a fixed point ends the SQP.
        let fixed_point_repeats = self.backend.capabilities().fixed_point_repeats;
        let mut slack_used = 0.0;
        let (mut sigma_ec, mut sigma_ec_max) = self.ws.sigma;
        let mut relaxed = self.ws.relaxed;
        let mut input_bound = [
            self.ws.lin.stages[0].v_bound,
            self.ws.lin.stages[0].omega_bound,
        ];
        for it in 0..iterations {
            let propagation_failures = self.stats.propagation_failures;
            if !(rti_ready && it == 0) {
                let t = Instant::now();
                self.linearise();
                timing.linearise += t.elapsed();

                let t = Instant::now();
                (sigma_ec, sigma_ec_max) = self.tighten();
                timing.propagate += t.elapsed();
            }

            let prepared = qp_prepared && it == 0;
            // A stage-structured backend solves only the stage-wise form: the sparse form (what
            // `qp()` shows) is then written only for the last QP of the step, and only when
            // `qp()` asks for it, from a copy of what it is assembled from, taken after the
            // solve (the iterate changes only on acceptance, below).
            let sparse_later = !prepared && self.qp.stagewise();
            let t = Instant::now();
            if prepared {
                self.qp.update_initial(&self.ws.lin);
            } else if sparse_later {
                self.qp.update_stagewise(&self.settings, &self.ws.lin);
            } else {
                self.assemble_sparse();
            }
            timing.assemble += t.elapsed();

            let t = Instant::now();
            let result = if prepared {
                self.qp
                    .solve_prepared_into(self.backend.as_mut(), &mut self.ws.solution)
            } else {
                self.qp
                    .solve_into(self.backend.as_mut(), &mut self.ws.solution)
            };
            timing.solve += t.elapsed();
            let n_qp = self.qp.problem().n();
            let usable = |sol: &QpSolution| {
                sol.status.is_usable() && sol.x.len() == n_qp && sol.x.iter().all(|v| v.is_finite())
            };
            // A fixed point: a solve from the last one's solution (its warm start, from the
            // second SQP iteration on) that returned it unchanged, with this iteration's
            // propagation sound. The next iteration would linearise at the same point,
            // propagate and assemble the same QP and, with a backend that says so
            // (`QpCapabilities::fixed_point_repeats`), solve it to the same solution in 0
            // iterations again: the SQP stops, and records the iterations it skips as that
            // solve. Every output is the bits of the full `iterations` (tested).
            let fixed_point = fixed_point_repeats
                && it > 0
                && result.is_ok()
                && self.stats.propagation_failures == propagation_failures
                && self.ws.solution.status == QpStatus::Solved
                && self.ws.solution.iterations == 0
                && usable(&self.ws.solution)
                && self.iterate_is(&self.ws.solution.x);
            let last = it + 1 == iterations
                || fixed_point
                || !(result.is_ok() && usable(&self.ws.solution));
            if sparse_later && last {
                let t = Instant::now();
                let ws = &mut self.ws;
                ws.sparse_lin.copy_from(&ws.lin);
                ws.sparse_offset.copy_from_slice(&ws.offset);
                self.sparse_pending = true;
                timing.assemble += t.elapsed();
            }
            match result {
                Ok(()) => {
                    let ws = &mut self.ws;
                    let sol = &ws.solution;
                    ws.statuses.push(sol.status);
                    ws.iterations.push(sol.iterations);
                    if usable(sol) {
                        accepted = true;
                        slack_used = 0.0;
                        relaxed = ws.relaxed;
                        input_bound = [ws.lin.stages[0].v_bound, ws.lin.stages[0].omega_bound];
                        let z = untranslated(&sol.x, self.shift, &ws.offset);
                        for k in 0..n {
                            for i in 0..NU {
                                ws.lin.z_input[k][i] = z(iu(k, i));
                            }
                            for j in 0..NX {
                                ws.lin.z_state[k][j] = z(is(k, j));
                            }
                            slack_used = f64::max(slack_used, z(islack(k)).max(0.0));
                        }
                        ws.x_warm.copy_from_slice(&sol.x);
                    } else {
                        self.stats.failed_solves += 1;
                        break;
                    }
                }
                Err(_) => {
                    self.ws.statuses.push(QpStatus::NumericalError);
                    self.ws.iterations.push(0);
                    self.stats.qp_errors += 1;
                    break;
                }
            }
            if fixed_point {
                for _ in it + 1..iterations {
                    self.ws.statuses.push(QpStatus::Solved);
                    self.ws.iterations.push(0);
                }
                break;
            }
        }

        // 4. Command.
        let fallback = !accepted;
        let raw = if accepted || had_plan {
            // Accepted: the solution's first input. Fallback with a plan: the iterate still
            // holds the shifted previous plan (a failed solve does not overwrite it).
            self.has_plan = true;
            self.ws.lin.z_input[0]
        } else {
            // No plan at all: decelerate both commands towards zero at their rate limits.
            let (dv, dw) = (self.settings.dv_max, self.settings.domega_max);
            [
                toward_zero(self.last_input[0], dv),
                toward_zero(self.last_input[1], dw),
                0.0,
            ]
        };
        if fallback {
            // With a plan, the reported plan is the shifted previous plan as rolled out in 2.
            self.stats.fallbacks += 1;
        }
        let command = self.clamp_command(&raw);
        self.last_input = [command[0], command[1], finite_or(raw[2], 0.0).max(0.0)];
        if accepted && slack_used > 1e-3 {
            self.stats.slack_steps += 1;
        }
        if relaxed > 0 {
            self.stats.relaxed_steps += 1;
        }
        self.stats.steps += 1;

        let ws = &mut self.ws;
        for (k, z) in ws.lin.z_state.iter().enumerate() {
            ws.plan[k] = State::new(z[0], z[1], z[2], z[3], z[4]);
            ws.plan_progress[k] = z[5];
        }
        for (k, u) in ws.lin.z_input.iter().enumerate() {
            ws.plan_inputs[k] = Input::new(u[0], u[1]);
        }
        timing.feedback = t_start.elapsed();
        timing.total = timing.prepare + timing.feedback;
        Ok(ControlSummary {
            command,
            status: ws
                .statuses
                .last()
                .copied()
                .unwrap_or(QpStatus::NumericalError),
            sqp_iterations: ws.statuses.len(),
            slack_used,
            tightening_relaxed: relaxed,
            input_bound,
            sigma_ec,
            sigma_ec_max,
            e_c: r0.contouring,
            e_lag: r0.lag,
            e_heading: s0[2] - r0.reference.heading,
            progress: d0,
            finished: d0 >= self.path.length() - 0.05,
            fallback,
            measurement_predicted: false,
            model_replaced: false,
            timing,
        })
    }

    /// Writes the sparse form of the QP from the linearisation (translated by the offset when
    /// the warm-start shift is on).
    fn assemble_sparse(&mut self) {
        self.sparse_pending = false;
        self.qp.update_sparse(&self.settings, &self.ws.lin);
        if self.shift {
            self.qp.translate(&self.ws.offset, &mut self.ws.row_scratch);
        }
    }

    /// Rolls the iterate's inputs out from $s_0$, $d_0$ through (31) and (18), stage $k$ with
    /// its model's mean weights.
    fn rollout(&mut self) {
        let dt = self.config.dt;
        let mut s = self.ws.lin.s0;
        let mut d = self.ws.lin.d0;
        for k in 0..self.config.horizon {
            let w = self.ws.models[k].weights();
            let u = self.ws.lin.z_input[k];
            s = model_step(&s, &Input::new(u[0], u[1]), &w, dt);
            d += dt * u[2];
            let z = &mut self.ws.lin.z_state[k];
            z[..5].copy_from_slice(s.as_slice());
            z[5] = d;
        }
    }

    /// Is `x` (a QP solution, in the translated variables) exactly the current iterate, to the
    /// bit (so that a linearisation about it is the same numbers)?
    fn iterate_is(&self, x: &[f64]) -> bool {
        let z = untranslated(x, self.shift, &self.ws.offset);
        let lin = &self.ws.lin;
        let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
        (0..self.config.horizon).all(|k| {
            (0..NU).all(|i| same(z(iu(k, i)), lin.z_input[k][i]))
                && (0..NX).all(|j| same(z(is(k, j)), lin.z_state[k][j]))
        })
    }

    /// Jacobians, path errors and references of every stage at the current iterate, stage $k$
    /// with its model's mean weights and steady-state gains.
    fn linearise(&mut self) {
        let dt = self.config.dt;
        let cfg = &self.config;
        self.ws.s_nom[0] = self.ws.lin.s0;
        for k in 0..cfg.horizon {
            let z = self.ws.lin.z_state[k];
            self.ws.s_nom[k + 1] = State::new(z[0], z[1], z[2], z[3], z[4]);
        }
        for k in 0..cfg.horizon {
            let model = &self.ws.models[k];
            let w = model.weights();
            let k_v = steady_state_gain(model.v.w[0], model.v.w[1]);
            let k_w = steady_state_gain(model.omega.w[0], model.omega.w[1]);
            let sk = self.ws.s_nom[k];
            let ub = self.ws.lin.z_input[k];
            let uk = Input::new(ub[0], ub[1]);
            self.ws.cmds[k] = uk;
            let z = self.ws.lin.z_state[k];
            let e = path_errors(&self.path, z[0], z[1], z[5]);
            let kappa = e.reference.curvature;
            let v_ref = speed_reference(cfg, kappa);
            let omega_ref = v_ref * kappa;
            let sd = &mut self.ws.lin.stages[k];
            sd.a = jacobian_state(&sk, &uk, &w, dt);
            sd.b = jacobian_input(&sk, &uk, &w, dt);
            sd.f = model_step(&sk, &uk, &w, dt);
            sd.lag = e.lag;
            sd.d_lag = e.d_lag;
            sd.contouring = e.contouring;
            sd.d_contouring = e.d_contouring;
            sd.heading_ref = unwrap_near(e.reference.heading, z[2]);
            // The heading error is linearised in d with dφ/dd = σ κ.
            sd.curvature = kappa * e.reference.speed;
            sd.v_ref = v_ref;
            sd.omega_ref = omega_ref;
            sd.v_cmd_ref = v_ref / k_v;
            sd.omega_cmd_ref = omega_ref / k_w;
        }
    }

    /// Propagates the covariance along the iterate and writes the tightened bounds into the
    /// stages; counts the relaxed input bounds in the workspace. Returns
    /// $(\sigma^c_1, \max_k \sigma^c_k)$.
    fn tighten(&mut self) -> (f64, f64) {
        let cfg = &self.config;
        let feedback = Feedback {
            k_v: cfg.tube.k_v,
            k_theta: cfg.tube.k_theta,
        };
        let input = PropagationInput {
            mean: self.ws.lin.s0,
            cov: self.cov0,
            model: self.ws.models[0],
            // Per stage: one weight draw fully correlated along the horizon (see
            // `crate::horizon_model`); a single model keeps the single-model propagation.
            stage_models: self.ws.per_stage.then_some(&self.ws.models[..]),
            commands: &self.ws.cmds,
            feedback,
            dt: cfg.dt,
        };
        let ok = self.propagator.propagate(&input, &mut self.ws.traj).is_ok();
        if !ok {
            self.stats.propagation_failures += 1;
        }
        let lim = &cfg.limits;
        let (dv, dw) = (self.settings.dv_max, self.settings.domega_max);
        // Feasibility of the rate-limited chain: |u_k| ≤ b_k with |u_k − u_{k−1}| ≤ δ has a
        // solution when b_0 ≥ |u_prev| − δ and b_k ≥ b_{k−1} − δ. The tightening is relaxed
        // just enough to keep that (by 5 % of δ inside it, for solver tolerance).
        let mut chain_v = self.ws.lin.u_prev[0].abs().min(lim.v_max);
        let mut chain_w = self.ws.lin.u_prev[1].abs().min(lim.omega_max);
        let (mut s1, mut smax) = (0.0_f64, 0.0_f64);
        let mut relaxed = 0_u32;
        for k in 0..cfg.horizon {
            let (sig_v, sig_th, sig_c) = if ok {
                let fs = self.ws.traj.feedback_std()[k];
                let phi = self.ws.lin.stages[k].heading_ref;
                let nrm = [-phi.sin(), phi.cos()];
                (fs[0], fs[1], sigma_along(&self.ws.traj.covs()[k + 1], nrm))
            } else {
                (f64::INFINITY, f64::INFINITY, f64::INFINITY)
            };
            let tight_v = nonneg(lim.v_max - cfg.r_v * cfg.tube.k_v.abs() * sig_v);
            let tight_w = nonneg(lim.omega_max - cfg.r_omega * cfg.tube.k_theta.abs() * sig_th);
            let bv = tight_v.max(chain_v - 0.95 * dv).clamp(0.0, lim.v_max);
            let bw = tight_w.max(chain_w - 0.95 * dw).clamp(0.0, lim.omega_max);
            relaxed += u32::from(bv > tight_v) + u32::from(bw > tight_w);
            chain_v = bv;
            chain_w = bw;
            let sd = &mut self.ws.lin.stages[k];
            sd.v_bound = bv;
            sd.omega_bound = bw;
            // An infinite σ makes the tightened contouring band empty: the slack takes it.
            let tc = cfg.r_c * sig_c;
            sd.contour_tightening = if tc.is_finite() {
                tc
            } else {
                2.0 * cfg.e_c_max
            };
            if k == 0 {
                s1 = sig_c;
            }
            smax = smax.max(sig_c);
        }
        self.ws.relaxed = relaxed;
        (s1, smax)
    }

    /// Clamps to the actuator limits and to the rate limits around the last command; non-finite
    /// entries become the last command.
    fn clamp_command(&self, raw: &[f64; NU]) -> Input {
        let lim = &self.config.limits;
        let (dv, dw) = (self.settings.dv_max, self.settings.domega_max);
        let lv = self.last_input[0];
        let lw = self.last_input[1];
        let v = finite_or(raw[0], lv)
            .clamp(lv - dv, lv + dv)
            .clamp(-lim.v_max, lim.v_max);
        let w = finite_or(raw[1], lw)
            .clamp(lw - dw, lw + dw)
            .clamp(-lim.omega_max, lim.omega_max);
        Input::new(v, w)
    }
}

/// Speed reference at curvature `kappa`: the desired speed, capped (when configured) so that
/// $v^{ref}\lvert\kappa\rvert \le 0.9\\,\omega_{max}$ and $v^{ref\\,2}\lvert\kappa\rvert \le a_{lat}$.
pub fn speed_reference(cfg: &MpcConfig, kappa: f64) -> f64 {
    let mut v = cfg.desired_speed;
    let k = kappa.abs();
    if k > 1e-9 {
        if cfg.curvature_speed_cap {
            v = v.min(0.9 * cfg.limits.omega_max / k);
        }
        if let Some(a) = cfg.max_lateral_accel {
            v = v.min((a / k).sqrt());
        }
    }
    v
}

/// Steady-state gain $K = -w_0 / w_1$ of a first-order actuator $\dot y = w_0 u + w_1 y$, used
/// to turn an output reference into a command reference. For a model that is not a stable lag
/// ($w_1 \ge -10^{-3}$) or gives an implausible gain, the gain is clamped to $[0.2, 5]$ (1 if
/// undefined): the command reference then stays sane while the learner's model is poor.
pub fn steady_state_gain(w0: f64, w1: f64) -> f64 {
    if w1 < -1e-3 {
        let k = -w0 / w1;
        if k.is_finite() {
            return k.clamp(0.2, 5.0);
        }
    }
    1.0
}

/// [`MpcError::Input`] unless the model(s) are valid: a single model, or exactly one model per
/// stage, each valid.
fn check_horizon_model(model: HorizonModel<'_>, horizon: usize) -> Result<(), MpcError> {
    match model {
        HorizonModel::Single(m) => check_model(m),
        HorizonModel::PerStage(ms) => {
            if ms.len() != horizon {
                return Err(MpcError::Input(format!(
                    "{} stage models for a horizon of {horizon} stages",
                    ms.len()
                )));
            }
            for (k, m) in ms.iter().enumerate() {
                check_model(m).map_err(|e| match e {
                    MpcError::Input(msg) => MpcError::Input(format!("stage {k}: {msg}")),
                    other => other,
                })?;
            }
            Ok(())
        }
    }
}

/// [`MpcError::Input`] unless both actuator models are valid.
fn check_model(model: &RobotModel) -> Result<(), MpcError> {
    if !model.v.is_valid() {
        return Err(MpcError::Input(
            "speed actuator model is not valid (non-finite, or covariance not PSD)".into(),
        ));
    }
    if !model.omega.is_valid() {
        return Err(MpcError::Input(
            "turn-rate actuator model is not valid (non-finite, or covariance not PSD)".into(),
        ));
    }
    Ok(())
}

/// Variable `i` of the iterate from a QP solution `x` in this step's translated variables, as
/// a function of `i`: `x[i]` plus the translation `offset` with the warm-start shift (none
/// without it).
fn untranslated<'a>(x: &'a [f64], shift: bool, offset: &'a [f64]) -> impl Fn(usize) -> f64 + 'a {
    let o = if shift { offset } else { &[][..] };
    move |i| x[i] + o.get(i).copied().unwrap_or(0.0)
}

fn toward_zero(x: f64, step: f64) -> f64 {
    let x = finite_or(x, 0.0);
    x.signum() * (x.abs() - step).max(0.0)
}

fn finite_or(x: f64, fallback: f64) -> f64 {
    if x.is_finite() { x } else { fallback }
}

fn nonneg(x: f64) -> f64 {
    if x.is_finite() { x.max(0.0) } else { 0.0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use fastslow_dynamics::PathPoint;
    use fastslow_dynamics::{ActuatorModel, first_order_weights};
    use fastslow_qp::objective_value;

    /// Counter-clockwise circle of radius `r` through $(r, 0)$, two laps.
    struct Circle(f64);

    impl PathGeometry for Circle {
        fn length(&self) -> f64 {
            2.0 * std::f64::consts::TAU * self.0
        }
        fn point_within(&self, d: f64) -> PathPoint {
            let a = d / self.0;
            PathPoint::from_heading(
                d,
                self.0 * a.cos(),
                self.0 * a.sin(),
                a + std::f64::consts::FRAC_PI_2,
                1.0 / self.0,
                1.0,
            )
        }
    }

    fn model() -> RobotModel {
        RobotModel {
            v: ActuatorModel {
                w: first_order_weights(0.95, 0.5),
                w_cov: nalgebra::Matrix2::from_diagonal(&nalgebra::Vector2::new(1e-3, 1e-3)),
                noise_var: 0.01,
            },
            omega: ActuatorModel {
                w: first_order_weights(0.9, 0.3),
                w_cov: nalgebra::Matrix2::from_diagonal(&nalgebra::Vector2::new(1e-3, 1e-3)),
                noise_var: 0.01,
            },
        }
    }

    /// Asserts `a` and `b` equal bit for bit, naming the first entry that differs.
    fn same_bits(a: &[f64], b: &[f64], what: &str) {
        assert_eq!(a.len(), b.len(), "{what}: lengths");
        if let Some(i) = (0..a.len()).find(|&i| a[i].to_bits() != b[i].to_bits()) {
            panic!("{what}: entry {i} differs: {:e} vs {:e}", a[i], b[i]);
        }
    }

    /// The RTI split — the QP assembled (and translated) and the backend prepared before the
    /// measurement, only the initial-state rows written after it — solves the QP that
    /// assembling everything in the feedback phase (the controller before the split,
    /// `rti_split = false`) solves. Closed loop on the circle with the simulated plant's noisy
    /// measurements, for osqp (translated sparse form, prepared backend), riccati (stage-wise
    /// form) and clarabel (the default preparation): at every step the sparse QP bit for bit,
    /// the stage-wise QP, the command, the plan and the solver iterations are equal. Every
    /// fifth step the last command is changed between `prepare` and `feedback` (the split
    /// then assembles in full), and the split must have run on the other steps.
    #[test]
    fn rti_split_solves_the_qp_of_the_full_assembly() {
        let course = fastslow_sim::Course::circle();
        let m = model();
        for backend in ["osqp", "riccati", "clarabel"] {
            let cfg = MpcConfig {
                rti: true,
                backend: backend.into(),
                ..MpcConfig::default()
            };
            let mut split = MpcController::new(cfg.clone(), course.path().clone()).unwrap();
            let mut full = MpcController::new(cfg, course.path().clone()).unwrap();
            full.rti_split = false;
            let mut plant =
                fastslow_sim::Plant::new(&course, fastslow_sim::PlantConfig::default()).unwrap();
            let (steps, mut split_steps) = (60, 0);
            for k in 0..steps {
                split.prepare(&m).unwrap();
                full.prepare(&m).unwrap();
                if k % 5 == 4 {
                    let u = Input::new(0.9 * split.last_input[0], 0.5 * split.last_input[1]);
                    split.set_last_command(&u);
                    full.set_last_command(&u);
                } else if matches!(
                    split.phase,
                    Phase::Prepared {
                        assembled: true,
                        ..
                    }
                ) {
                    split_steps += 1;
                }
                let s = plant.measure();
                let a = split.feedback(&s, &m).unwrap();
                let b = full.feedback(&s, &m).unwrap();
                let what = format!("{backend} step {k}");
                assert!(!a.fallback && a.status.is_usable(), "{what}");
                let (pa, pb) = (split.qp(), full.qp());
                same_bits(&pa.q, &pb.q, &format!("{what}: q"));
                same_bits(&pa.l, &pb.l, &format!("{what}: l"));
                same_bits(&pa.u, &pb.u, &format!("{what}: u"));
                same_bits(&pa.p.nzval, &pb.p.nzval, &format!("{what}: P"));
                same_bits(&pa.a.nzval, &pb.a.nzval, &format!("{what}: A"));
                for (j, (sa, sb)) in split
                    .qp
                    .ocp()
                    .stages
                    .iter()
                    .zip(&full.qp.ocp().stages)
                    .enumerate()
                {
                    assert!(sa == sb, "{what}: stage {j} of the stage-wise form differs");
                }
                same_bits(
                    a.command.as_slice(),
                    b.command.as_slice(),
                    &format!("{what}: command"),
                );
                assert_eq!(split.plan(), full.plan(), "{what}: plan");
                assert_eq!(split.plan_inputs(), full.plan_inputs(), "{what}");
                assert_eq!(split.iterations(), full.iterations(), "{what}");
                plant.step(a.command).unwrap();
            }
            // All steps but the first (cold, full SQP) and the changed-command ones.
            assert_eq!(split_steps, steps - 1 - steps / 5, "{backend}");
        }
    }

    /// A controller linearised about a rollout of arbitrary (non-optimal) inputs from a state off
    /// the path.
    fn linearised() -> (MpcController<Circle>, RobotModel) {
        let mut mpc = MpcController::new(MpcConfig::default(), Circle(8.0)).unwrap();
        let m = model();
        mpc.ws.lin.s0 = State::new(8.3, 0.4, 1.4, 1.2, 0.1);
        mpc.ws.lin.d0 = 0.3;
        mpc.ws.lin.u_prev = [1.1, 0.2, 1.0];
        for k in 0..mpc.config.horizon {
            let t = k as f64 * 0.1;
            mpc.ws.lin.z_input[k] = [1.5 + 0.3 * t.sin(), 0.25 - 0.05 * t, 1.8 + 0.1 * t];
        }
        mpc.ws.load(HorizonModel::Single(&m));
        mpc.rollout();
        mpc.linearise();
        mpc.tighten();
        mpc.qp.update(&mpc.settings, &mpc.ws.lin);
        (mpc, m)
    }

    fn z_bar<P: PathGeometry>(mpc: &MpcController<P>) -> Vec<f64> {
        let mut z = vec![0.0; mpc.qp.problem().n()];
        for k in 0..mpc.config.horizon {
            for i in 0..NU {
                z[iu(k, i)] = mpc.ws.lin.z_input[k][i];
            }
            for j in 0..NX {
                z[is(k, j)] = mpc.ws.lin.z_state[k][j];
            }
        }
        z
    }

    /// The nonlinear cost (19) plus the input terms, evaluated directly from the path.
    fn true_cost(mpc: &MpcController<Circle>, z: &[f64]) -> f64 {
        let w = &mpc.config.weights;
        let mut j = 0.0;
        let mut prev = mpc.ws.lin.u_prev;
        for k in 0..mpc.config.horizon {
            let (x, y, th, v, om, d) = (
                z[is(k, 0)],
                z[is(k, 1)],
                z[is(k, 2)],
                z[is(k, 3)],
                z[is(k, 4)],
                z[is(k, 5)],
            );
            let e = path_errors(&mpc.path, x, y, d);
            let phi = unwrap_near(e.reference.heading, th);
            let kappa = e.reference.curvature;
            let vr = speed_reference(&mpc.config, kappa);
            let gv = steady_state_gain(mpc_model().v.w[0], mpc_model().v.w[1]);
            let gw = steady_state_gain(mpc_model().omega.w[0], mpc_model().omega.w[1]);
            let u = [z[iu(k, 0)], z[iu(k, 1)], z[iu(k, 2)]];
            j += 0.5
                * (w.lag * e.lag.powi(2)
                    + w.contouring * e.contouring.powi(2)
                    + w.heading * (th - phi).powi(2)
                    + w.speed * (v - vr).powi(2)
                    + w.turn_rate * (om - vr * kappa).powi(2)
                    + w.v_cmd * (u[0] - vr / gv).powi(2)
                    + w.omega_cmd * (u[1] - vr * kappa / gw).powi(2)
                    + w.progress * (u[2] - vr).powi(2)
                    + w.v_cmd_rate * (u[0] - prev[0]).powi(2)
                    + w.omega_cmd_rate * (u[1] - prev[1]).powi(2)
                    + w.progress_rate * (u[2] - prev[2]).powi(2));
            let sl = z[islack(k)];
            j += 0.5 * mpc.config.slack_quadratic * sl * sl + mpc.config.slack_linear * sl;
            prev = u;
        }
        j
    }

    fn mpc_model() -> RobotModel {
        model()
    }

    /// The QP's gradient $Pz + q$ at the linearisation point equals the gradient of the true
    /// nonlinear cost there (Gauss–Newton keeps value and gradient of each squared error).
    #[test]
    fn qp_gradient_matches_true_cost_gradient() {
        let (mpc, _) = linearised();
        let z = z_bar(&mpc);
        let qp = mpc.qp.problem();
        // Pz with P symmetric from its upper triangle.
        let mut g = qp.q.clone();
        for c in 0..qp.p.ncols {
            for t in qp.p.colptr[c]..qp.p.colptr[c + 1] {
                let r = qp.p.rowval[t];
                g[r] += qp.p.nzval[t] * z[c];
                if r != c {
                    g[c] += qp.p.nzval[t] * z[r];
                }
            }
        }
        let h = 1e-6;
        for i in 0..z.len() {
            let (mut zp, mut zm) = (z.clone(), z.clone());
            zp[i] += h;
            zm[i] -= h;
            let fd = (true_cost(&mpc, &zp) - true_cost(&mpc, &zm)) / (2.0 * h);
            assert!(
                (fd - g[i]).abs() < 1e-4 * (1.0 + fd.abs()),
                "variable {i}: finite difference {fd}, QP gradient {}",
                g[i]
            );
        }
        // And the QP objective differs from the true cost by a constant only: compare the
        // change along a small step.
        let dz: Vec<f64> = (0..z.len())
            .map(|i| 1e-4 * ((i % 7) as f64 - 3.0))
            .collect();
        let z2: Vec<f64> = z.iter().zip(&dz).map(|(a, b)| a + b).collect();
        let dq = objective_value(&qp.p, &qp.q, &z2) - objective_value(&qp.p, &qp.q, &z);
        let dt = true_cost(&mpc, &z2) - true_cost(&mpc, &z);
        assert!((dq - dt).abs() < 1e-3 * dt.abs().max(1e-3), "{dq} vs {dt}");
    }

    /// Every row has its intended meaning at the linearisation point: the dynamics rows hold
    /// with equality (the point is a rollout of (31) and (18)), the contouring rows read the
    /// contouring error, the input rows read the inputs and their differences.
    #[test]
    fn constraint_rows_have_their_meaning() {
        let (mpc, _) = linearised();
        let z = z_bar(&mpc);
        let qp = mpc.qp.problem();
        let az = qp.a.mul_vec(&z);
        let emax = mpc.config.e_c_max;
        for k in 0..mpc.config.horizon {
            let r = crate::assembly::row(k);
            for j in 0..6 {
                assert!(
                    (az[r + j] - qp.l[r + j]).abs() < 1e-9 && qp.l[r + j] == qp.u[r + j],
                    "dynamics row {j} of stage {k}"
                );
            }
            let zi = mpc.ws.lin.z_input[k];
            assert!((az[r + 6] - zi[0]).abs() < 1e-12);
            assert!((az[r + 7] - zi[1]).abs() < 1e-12);
            assert!((az[r + 8] - zi[2]).abs() < 1e-12);
            let prev = if k == 0 {
                [0.0, 0.0]
            } else {
                [mpc.ws.lin.z_input[k - 1][0], mpc.ws.lin.z_input[k - 1][1]]
            };
            assert!((az[r + 9] - (zi[0] - prev[0])).abs() < 1e-12);
            assert!((az[r + 10] - (zi[1] - prev[1])).abs() < 1e-12);
            let sd = &mpc.ws.lin.stages[k];
            let zs = mpc.ws.lin.z_state[k];
            let ec = path_errors(&mpc.path, zs[0], zs[1], zs[5]).contouring;
            // Row 11: e_c ≤ e_max − r σ  ⇔  az − u = e_c − (e_max − r σ).
            let lhs = az[r + 11] - qp.u[r + 11];
            assert!((lhs - (ec - (emax - sd.contour_tightening))).abs() < 1e-9);
            let lhs = az[r + 12] - qp.l[r + 12];
            assert!((lhs - (ec + (emax - sd.contour_tightening))).abs() < 1e-9);
            // Σ_0 = 0 and the weights act on v, ω first: position uncertainty appears at s_2,
            // speed and heading uncertainty (which tighten u_k) at s_1 and s_2.
            if k >= 1 {
                assert!(
                    sd.contour_tightening > 0.0,
                    "the covariance grew, stage {k}"
                );
                assert!(sd.v_bound < mpc.config.limits.v_max, "stage {k}");
            } else {
                assert_eq!(sd.contour_tightening, 0.0);
                assert_eq!(sd.v_bound, mpc.config.limits.v_max);
            }
            if k >= 2 {
                assert!(sd.omega_bound < mpc.config.limits.omega_max, "stage {k}");
            }
            assert!(sd.v_bound >= 0.0 && sd.omega_bound >= 0.0);
        }
        // The first rate row is bounded around the last applied command.
        let dv = mpc.config.limits.v_rate_max * mpc.config.dt;
        assert!((qp.l[9] - (1.1 - dv)).abs() < 1e-12 && (qp.u[9] - (1.1 + dv)).abs() < 1e-12);
        qp.validate().unwrap();
    }

    /// Updating the values keeps the sparsity pattern (so backends update in place).
    #[test]
    fn update_keeps_pattern() {
        let (mut mpc, m) = linearised();
        let before = mpc.qp.problem().clone();
        mpc.ws.lin.z_input[3][1] = -0.7;
        mpc.ws.load(HorizonModel::Single(&m));
        mpc.rollout();
        mpc.linearise();
        mpc.tighten();
        mpc.qp.update(&mpc.settings, &mpc.ws.lin);
        let after = mpc.qp.problem();
        assert!(before.p.same_pattern(&after.p) && before.a.same_pattern(&after.a));
        assert_ne!(before.a.nzval, after.a.nzval);
    }

    /// Straight path along +x.
    struct Line;

    impl PathGeometry for Line {
        fn length(&self) -> f64 {
            100.0
        }
        fn point_within(&self, d: f64) -> PathPoint {
            PathPoint::from_heading(d, d, 0.0, 0.0, 0.0, 1.0)
        }
    }

    /// When the linearisation point has zero cost and satisfies every constraint (on the path,
    /// at the reference speed, inputs at their references, no uncertainty), the QP's solution
    /// is that point, with both backends.
    #[test]
    fn zero_cost_point_is_reproduced_by_both_backends() {
        for backend in ["osqp", "clarabel"] {
            let cfg = MpcConfig {
                backend: backend.into(),
                ..MpcConfig::default()
            };
            let v = cfg.desired_speed;
            let mut mpc = MpcController::new(cfg, Line).unwrap();
            let mut m = model();
            m.v.w_cov = nalgebra::Matrix2::zeros();
            m.omega.w_cov = nalgebra::Matrix2::zeros();
            m.v.noise_var = 0.0;
            m.omega.noise_var = 0.0;
            let gain = steady_state_gain(m.v.w[0], m.v.w[1]);
            let u = [v / gain, 0.0, v];
            mpc.ws.lin.s0 = State::new(3.0, 0.0, 0.0, v, 0.0);
            mpc.ws.lin.d0 = 3.0;
            mpc.ws.lin.u_prev = u;
            mpc.ws.lin.z_input.iter_mut().for_each(|z| *z = u);
            mpc.ws.load(HorizonModel::Single(&m));
            mpc.rollout();
            mpc.linearise();
            mpc.tighten();
            mpc.qp.update(&mpc.settings, &mpc.ws.lin);
            let z = z_bar(&mpc);
            let sol = mpc.backend.solve(mpc.qp.problem()).unwrap();
            assert!(sol.status.is_usable(), "{backend}: {:?}", sol.status);
            let err = sol
                .x
                .iter()
                .zip(&z)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-3, "{backend}: largest deviation {err}");
            let qp = mpc.qp.problem();
            let at_bar = objective_value(&qp.p, &qp.q, &z);
            assert!(
                (sol.objective - at_bar).abs() < 1e-4 * (1.0 + at_bar.abs()),
                "{backend}: objective {} vs {at_bar} at the linearisation point",
                sol.objective
            );
        }
    }

    /// Per-stage models change the linearisation only where they should: with the models of
    /// stages `j..` replaced, stages `< j` keep their dynamics and references bit for bit and
    /// their tightening to round-off, the later stages have their own dynamics and command
    /// references, and the contouring tightening widens from where the changed turn-rate model
    /// reaches the position.
    #[test]
    fn per_stage_models_change_only_their_stages() {
        let (mut mpc, m) = linearised();
        let n = mpc.config.horizon;
        let before = mpc.ws.lin.stages.clone();
        let states = mpc.ws.lin.z_state.clone();
        let j = 17;
        let mut icy = m;
        icy.omega.w = first_order_weights(0.45, 0.3);
        icy.omega.w_cov *= 4.0;
        let mut stages = vec![m; n];
        stages[j..].iter_mut().for_each(|s| *s = icy);
        mpc.ws.load(HorizonModel::PerStage(&stages));
        mpc.rollout();
        mpc.linearise();
        mpc.tighten();
        let after = &mpc.ws.lin.stages;
        for k in 0..n {
            let (a, b) = (&before[k], &after[k]);
            let same_dynamics = a.a == b.a && a.b == b.b && a.f == b.f;
            let same_refs = a.omega_cmd_ref == b.omega_cmd_ref && a.heading_ref == b.heading_ref;
            if k < j {
                assert!(same_dynamics && same_refs, "stage {k} changed");
                assert_eq!(mpc.ws.lin.z_state[k], states[k], "rolled-out state {k}");
                // Tightening from Σ_{k+1}: to round-off, as the ξ coordinates of the per-stage
                // propagation differ from the single model's w coordinates.
                let d = (a.contour_tightening - b.contour_tightening).abs();
                assert!(
                    d <= 1e-12 * a.contour_tightening.abs().max(1e-9),
                    "stage {k}: {d}"
                );
            } else {
                assert!(!same_dynamics, "stage {k} kept the single model's dynamics");
                assert!(b.omega_cmd_ref > 1.5 * a.omega_cmd_ref, "stage {k}");
                // The turn-rate model of stage j acts on ω of s_{j+1}, the heading of s_{j+2}
                // and the position from s_{j+2} on: stage k's contouring tightening (from
                // Σ_{k+1}) widens from k = j + 2 on.
                let (ta, tb) = (a.contour_tightening, b.contour_tightening);
                if k >= j + 2 {
                    assert!(tb > ta, "stage {k}: {tb} vs {ta}");
                } else {
                    assert!((tb - ta).abs() <= 1e-12 * ta, "stage {k}: {tb} vs {ta}");
                }
            }
        }
    }

    #[test]
    fn steady_state_gain_is_sane() {
        let w = first_order_weights(0.8, 0.4);
        assert!((steady_state_gain(w[0], w[1]) - 0.8).abs() < 1e-12);
        assert_eq!(steady_state_gain(1.0, 0.5), 1.0);
        assert_eq!(steady_state_gain(100.0, -1.0), 5.0);
    }
}
