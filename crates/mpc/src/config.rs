//! Controller settings: cost weights, actuator limits, tube gains, chance-constraint levels.
//!
//! Every default is the paper's value (Sec. VI-A) where the paper gives one; the others are
//! marked as our choice.

use fastslow_qp::QpSettings;

use crate::error::MpcError;

/// Cost weights of the MPCC problem (paper Sec. VI-A). The stage cost is
/// $\tfrac12\sum_i w_i e_i^2$ summed over the horizon, with the errors listed per field.
///
/// | field | default | penalises |
/// |---|---|---|
/// | `lag` | 50 | lag error $e^l = \mathbf t(d)^T(\mathbf p - \mathbf p^{ref}(d))$ |
/// | `contouring` | 200 | contouring error $e^c = \mathbf n(d)^T(\mathbf p - \mathbf p^{ref}(d))$ |
/// | `heading` | 200 | $\theta - \varphi(d)$ |
/// | `speed` | 2 | $v - v^{ref}$ |
/// | `turn_rate` | 2 | $\omega - v^{ref}\kappa(d)$ |
/// | `v_cmd` | 1 | $v^{cmd} - v^{cmd,ref}$ |
/// | `omega_cmd` | 1 | $\omega^{cmd} - \omega^{cmd,ref}$ |
/// | `progress` | 50 | progress speed ${}^d u - v^{ref}$ |
/// | `v_cmd_rate` | 10 | $v^{cmd}\_k - v^{cmd}\_{k-1}$ |
/// | `omega_cmd_rate` | 15 (20 in the high-speed experiment) | $\omega^{cmd}\_k - \omega^{cmd}\_{k-1}$ |
/// | `progress_rate` | 5 | ${}^d u_k - {}^d u_{k-1}$ |
///
/// Rates are differences of consecutive inputs (not divided by $dt$); the first one is taken
/// against the last applied command.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcWeights {
    /// Lag error weight.
    pub lag: f64,
    /// Contouring (lateral) error weight.
    pub contouring: f64,
    /// Heading error weight.
    pub heading: f64,
    /// Speed error weight.
    pub speed: f64,
    /// Turn-rate error weight.
    pub turn_rate: f64,
    /// Commanded speed from its reference.
    pub v_cmd: f64,
    /// Commanded turn rate from its reference.
    pub omega_cmd: f64,
    /// Progress speed from the reference speed.
    pub progress: f64,
    /// Rate of change of the commanded speed.
    pub v_cmd_rate: f64,
    /// Rate of change of the commanded turn rate.
    pub omega_cmd_rate: f64,
    /// Rate of change of the progress speed.
    pub progress_rate: f64,
}

impl Default for MpcWeights {
    fn default() -> Self {
        Self {
            lag: 50.0,
            contouring: 200.0,
            heading: 200.0,
            speed: 2.0,
            turn_rate: 2.0,
            v_cmd: 1.0,
            omega_cmd: 1.0,
            progress: 50.0,
            v_cmd_rate: 10.0,
            omega_cmd_rate: 15.0,
            progress_rate: 5.0,
        }
    }
}

impl MpcWeights {
    /// The weights of the paper's high-speed experiment (Sec. VI-D): turn-rate command rate
    /// penalty 20 instead of 15.
    pub fn high_speed() -> Self {
        Self {
            omega_cmd_rate: 20.0,
            ..Self::default()
        }
    }

    fn check(&self) -> Result<(), MpcError> {
        let all = [
            ("lag", self.lag),
            ("contouring", self.contouring),
            ("heading", self.heading),
            ("speed", self.speed),
            ("turn_rate", self.turn_rate),
            ("v_cmd", self.v_cmd),
            ("omega_cmd", self.omega_cmd),
            ("progress", self.progress),
            ("v_cmd_rate", self.v_cmd_rate),
            ("omega_cmd_rate", self.omega_cmd_rate),
            ("progress_rate", self.progress_rate),
        ];
        for (name, w) in all {
            if !(w.is_finite() && w >= 0.0) {
                return Err(MpcError::Config(format!(
                    "weight {name} must be finite and non-negative, got {w}"
                )));
            }
        }
        // Without a positive weight on every input the QP Hessian can be singular in that
        // input; the solvers cope, but the command would be arbitrary.
        if self.v_cmd + self.v_cmd_rate <= 0.0
            || self.omega_cmd + self.omega_cmd_rate <= 0.0
            || self.progress + self.progress_rate <= 0.0
        {
            return Err(MpcError::Config(
                "each input needs a positive command or rate weight".into(),
            ));
        }
        Ok(())
    }
}

/// Actuator limits (hard constraints of the QP, tightened by eq. (26) for the tube feedback).
///
/// | field | default | unit | meaning |
/// |---|---|---|---|
/// | `v_max` | 3.0 | m/s | $\lvert v^{cmd}\rvert \le v_{max}$ |
/// | `omega_max` | 1.5 | rad/s | $\lvert\omega^{cmd}\rvert \le \omega_{max}$ |
/// | `v_rate_max` | 2.5 | m/s² | $\lvert v^{cmd}\_k - v^{cmd}\_{k-1}\rvert \le dt\\, a_{max}$ |
/// | `omega_rate_max` | 5.0 | rad/s² | same for $\omega^{cmd}$ |
/// | `progress_max` | 5.0 | m/s | $0 \le {}^d u \le$ this (progress never goes back) |
///
/// The paper gives no limits; the defaults are the simulated Grizzly's command-interface limits
/// (`fastslow_sim::ActuatorLimits::default()`), so the controller plans within what the plant
/// accepts.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Speed command magnitude limit (m/s).
    pub v_max: f64,
    /// Turn-rate command magnitude limit (rad/s).
    pub omega_max: f64,
    /// Speed command rate limit (m/s²).
    pub v_rate_max: f64,
    /// Turn-rate command rate limit (rad/s²).
    pub omega_rate_max: f64,
    /// Largest progress speed (m/s).
    pub progress_max: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            v_max: 3.0,
            omega_max: 1.5,
            v_rate_max: 2.5,
            omega_rate_max: 5.0,
            progress_max: 5.0,
        }
    }
}

impl Limits {
    fn check(&self) -> Result<(), MpcError> {
        let all = [
            ("v_max", self.v_max),
            ("omega_max", self.omega_max),
            ("v_rate_max", self.v_rate_max),
            ("omega_rate_max", self.omega_rate_max),
            ("progress_max", self.progress_max),
        ];
        for (name, v) in all {
            if !(v.is_finite() && v > 0.0) {
                return Err(MpcError::Config(format!(
                    "limit {name} must be finite and positive, got {v}"
                )));
            }
        }
        Ok(())
    }
}

/// Gains of the ancillary feedback (32): $v^{cmd} + K_v e^v$ and $\omega^{cmd} + K_\theta
/// e^\theta$, with $e$ the deviation of the state from the predicted mean. Paper: both $-5$.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TubeGains {
    /// $K_v$ (per second: m/s of command per m/s of speed error).
    pub k_v: f64,
    /// $K_\theta$ (rad/s of command per rad of heading error).
    pub k_theta: f64,
}

impl Default for TubeGains {
    fn default() -> Self {
        Self {
            k_v: -5.0,
            k_theta: -5.0,
        }
    }
}

/// What the controller does with a measurement that has a non-finite entry, or a learner model
/// that is not valid ([`fastslow_dynamics::ActuatorModel::is_valid`]).
///
/// | value | behaviour |
/// |---|---|
/// | `error` (default) | the step returns [`MpcError::Input`] (the caller decides) |
/// | `fallback` | the step never fails on such input: a non-finite measurement component is replaced by the state the last plan predicted for now (the step is solved from it, counted in [`crate::MpcStats::predicted_steps`]); after `max_predicted_steps` consecutive bad measurements, or with no plan to predict from, the command is a stop (both commands towards zero at their rate limits, no QP, counted in [`crate::MpcStats::stops`]). An invalid model is replaced by the last valid one (counted in [`crate::MpcStats::bad_models`]); without one, a stop |
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InputFaultPolicy {
    /// Bad input is an error.
    #[default]
    Error,
    /// Bad input falls back to the prediction, the last valid model, or a stop.
    Fallback,
}

/// Longest horizon [`MpcConfig::check`] accepts (steps; 1000 s at 10 Hz): the controller's
/// buffers are sized by it.
pub const MAX_HORIZON: usize = 10_000;

/// Most SQP iterations per step [`MpcConfig::check`] accepts.
pub const MAX_SQP_ITERATIONS: usize = 1_000;

/// Everything the controller needs besides the path.
///
/// | field | default | meaning |
/// |---|---|---|
/// | `horizon` | 30 | prediction steps $N$ (3 s at 10 Hz, paper VI-A) |
/// | `dt` | 0.1 s | step length |
/// | `sqp_iterations` | 3 | QP solves (re-linearisations) per control step (paper VI-A); fewer only at a fixed point of the SQP, with every output as if all ran ([`crate::controller`], step 3) |
/// | `weights` | [`MpcWeights::default`] | cost weights |
/// | `limits` | [`Limits::default`] | actuator limits |
/// | `tube` | $K_v = K_\theta = -5$ | ancillary feedback gains (32) |
/// | `r_c` | 1 | contouring chance-constraint quantile (24) |
/// | `r_v`, `r_omega` | 1 | input chance-constraint quantiles (26) (our choice: same as $r^c$) |
/// | `e_c_max` | 2 m | contouring limit |
/// | `desired_speed` | 2 m/s | speed reference |
/// | `curvature_speed_cap` | true | cap $v^{ref} \le 0.9\\,\omega_{max}/\lvert\kappa\rvert$ (our choice) |
/// | `max_lateral_accel` | `None` | optional cap $v^{ref} \le \sqrt{a/\lvert\kappa\rvert}$ |
/// | `slack_linear` | 1e4 | exact L1 penalty on the contouring slack |
/// | `slack_quadratic` | 100 | small quadratic slack penalty (keeps the QP strictly convex) |
/// | `backend` | `"osqp"` | QP backend name |
/// | `propagator` | `"ekf"` | propagator name (`fastslow_propagate::propagator_by_name`) |
/// | `propagator_seed` | 0 | seed of the Monte Carlo propagator |
/// | `qp` | [`QpSettings::default`] | backend settings: tolerances $10^{-6}$, 4000 iterations, no time limit, warm start on |
/// | `warm_start_shift` | true | solve the QP in variables translated so that the backend's warm start (its last solution) stands for the shifted previous plan (OSQP); with a backend that shifts its own warm start in time ([`fastslow_qp::QpCapabilities::time_shift`], riccati), have it shift when the plan does |
/// | `initial_cov_diag` | zeros | covariance $\Sigma_0$ of the measured state $[x, y, \theta, v, \omega]$ (localisation); zeros reproduce the paper's set-up, in which the first stage is never tightened although the simulated localisation is noisy (issue #10): a non-zero value tightens the first stage's input bounds (26) and, propagated, every contouring bound (24) |
/// | `input_faults` | `"error"` | what a non-finite measurement or an invalid model does ([`InputFaultPolicy`]) |
/// | `max_predicted_steps` | 5 | with `input_faults = "fallback"`: consecutive bad measurements bridged by the plan's prediction before a stop (then at most `horizon`; unused and unchecked with `"error"`) |
/// | `rti` | false | real-time iteration: one SQP iteration per step, linearised before the measurement ([`crate::MpcController::prepare`]) about the shifted plan, then [`crate::MpcController::feedback`] fixes the measured state and solves once (`sqp_iterations` then only counts for a cold start) |
/// | `progress_search` | 5 m | how far ahead of the last progress the projection searches |
/// | `start_memory_steps` | 12 (our choice, measured) | the first steps of a run whose QP starts from the backend's warm start of the same step of the last run (the start transient; riccati only); 0 turns it off, at most [`MAX_START_MEMORY_STEPS`] |
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcConfig {
    /// Prediction horizon $N$ (steps).
    pub horizon: usize,
    /// Step length (s).
    pub dt: f64,
    /// QP solves per control step (fewer only at a fixed point of the SQP, with every output as
    /// if all ran: see [`crate::controller`], step 3).
    pub sqp_iterations: usize,
    /// Cost weights.
    pub weights: MpcWeights,
    /// Actuator limits.
    pub limits: Limits,
    /// Ancillary feedback gains.
    pub tube: TubeGains,
    /// Contouring quantile $r^c$ (24).
    pub r_c: f64,
    /// Speed-command quantile $r^{v}$ (26).
    pub r_v: f64,
    /// Turn-rate-command quantile $r^{\omega}$ (26).
    pub r_omega: f64,
    /// Contouring error limit $e^{c,max}$ (m).
    pub e_c_max: f64,
    /// Desired speed (m/s).
    pub desired_speed: f64,
    /// Cap the speed reference so the turn-rate reference stays below 90 % of $\omega_{max}$.
    pub curvature_speed_cap: bool,
    /// Optional lateral-acceleration cap of the speed reference (m/s²).
    pub max_lateral_accel: Option<f64>,
    /// Linear (exact L1) slack penalty.
    pub slack_linear: f64,
    /// Quadratic slack penalty.
    pub slack_quadratic: f64,
    /// QP backend name (`"osqp"`, `"clarabel"` or `"riccati"`, see
    /// [`fastslow_qp::BACKEND_NAMES`]).
    pub backend: String,
    /// Uncertainty propagator name: `ekf`, `ekf-no-cross`, `sigma-point`, `monte-carlo`.
    pub propagator: String,
    /// Seed of the Monte Carlo propagator (unused by the others).
    pub propagator_seed: u64,
    /// QP backend settings (tolerances, iteration and time limits, warm start).
    pub qp: QpSettings,
    /// Translate the QP variables each step so that a warm-started backend (OSQP) starts from
    /// the shifted previous plan rather than from its unshifted last solution; a backend that
    /// shifts its own warm start in time (riccati, `QpCapabilities::time_shift`) is told to when
    /// the plan is shifted. Ignored by backends without warm start.
    pub warm_start_shift: bool,
    /// Diagonal of the measured state's covariance $[x, y, \theta, v, \omega]$ (default zeros, the
    /// paper's set-up: see the table above).
    pub initial_cov_diag: [f64; 5],
    /// Forward search window of the progress tracker (m).
    pub progress_search: f64,
    /// Real-time iteration (one SQP iteration per step, split into preparation and feedback);
    /// `false` (the default, and when absent from a scenario) runs `sqp_iterations` per step.
    #[serde(default)]
    pub rti: bool,
    /// What bad input (a non-finite measurement, an invalid model) does; default `error`.
    #[serde(default)]
    pub input_faults: InputFaultPolicy,
    /// Consecutive bad measurements bridged by prediction before a stop (`fallback` policy).
    #[serde(default = "default_max_predicted_steps")]
    pub max_predicted_steps: usize,
    /// How many first steps of a run start from the same step of the last run: the start
    /// memory (see `crates/mpc/src/start_memory.rs`; 0 turns it off). Only a backend that
    /// saves its warm start uses it (riccati).
    #[serde(default = "default_start_memory_steps")]
    pub start_memory_steps: usize,
}

fn default_max_predicted_steps() -> usize {
    5
}

fn default_start_memory_steps() -> usize {
    12
}

/// Most steps the start memory may keep (a run of 100 s at the 0.1 s step): two runs' warm
/// starts of that many steps are about 17 MB with riccati on the default horizon (about a
/// thousand numbers a step).
pub const MAX_START_MEMORY_STEPS: usize = 1000;

impl Default for MpcConfig {
    fn default() -> Self {
        Self {
            horizon: 30,
            dt: fastslow_dynamics::DT,
            sqp_iterations: 3,
            weights: MpcWeights::default(),
            limits: Limits::default(),
            tube: TubeGains::default(),
            r_c: 1.0,
            r_v: 1.0,
            r_omega: 1.0,
            e_c_max: 2.0,
            desired_speed: 2.0,
            curvature_speed_cap: true,
            max_lateral_accel: None,
            slack_linear: 1e4,
            slack_quadratic: 100.0,
            backend: "osqp".into(),
            propagator: "ekf".into(),
            propagator_seed: 0,
            qp: QpSettings::default(),
            warm_start_shift: true,
            initial_cov_diag: [0.0; 5],
            progress_search: 5.0,
            rti: false,
            input_faults: InputFaultPolicy::Error,
            max_predicted_steps: default_max_predicted_steps(),
            start_memory_steps: default_start_memory_steps(),
        }
    }
}

impl MpcConfig {
    /// The paper's set-up of the closed-loop comparison (Sec. VI-A, VI-C): the defaults, desired
    /// speed 2 m/s.
    pub fn paper() -> Self {
        Self::default()
    }

    /// The paper's high-speed set-up (Sec. VI-D): desired speed 3 m/s and turn-rate command
    /// rate penalty 20 ([`MpcWeights::high_speed`]).
    pub fn paper_high_speed() -> Self {
        Self {
            desired_speed: 3.0,
            weights: MpcWeights::high_speed(),
            ..Self::default()
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`MpcError::Config`] naming the first bad field.
    pub fn check(&self) -> Result<(), MpcError> {
        let bad = |what: String| Err(MpcError::Config(what));
        if self.horizon == 0 {
            return bad("horizon must be at least 1".into());
        }
        // Buffers are sized by the horizon and the SQP iterations: bound them before allocating.
        if self.horizon > MAX_HORIZON {
            return bad(format!(
                "horizon must be at most {MAX_HORIZON} steps, got {}",
                self.horizon
            ));
        }
        if self.sqp_iterations > MAX_SQP_ITERATIONS {
            return bad(format!(
                "sqp_iterations must be at most {MAX_SQP_ITERATIONS}, got {}",
                self.sqp_iterations
            ));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return bad(format!("dt must be positive, got {}", self.dt));
        }
        if self.sqp_iterations == 0 {
            return bad("sqp_iterations must be at least 1".into());
        }
        self.weights.check()?;
        self.limits.check()?;
        for (name, v) in [
            ("tube.k_v", self.tube.k_v),
            ("tube.k_theta", self.tube.k_theta),
        ] {
            if !v.is_finite() {
                return bad(format!("{name} must be finite, got {v}"));
            }
        }
        for (name, v) in [
            ("r_c", self.r_c),
            ("r_v", self.r_v),
            ("r_omega", self.r_omega),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{name} must be finite and non-negative, got {v}"));
            }
        }
        if !(self.e_c_max.is_finite() && self.e_c_max > 0.0) {
            return bad(format!("e_c_max must be positive, got {}", self.e_c_max));
        }
        if !(self.desired_speed.is_finite()
            && self.desired_speed > 0.0
            && self.desired_speed <= self.limits.progress_max)
        {
            return bad(format!(
                "desired_speed must be in (0, limits.progress_max = {}], got {}",
                self.limits.progress_max, self.desired_speed
            ));
        }
        if let Some(a) = self.max_lateral_accel
            && !(a.is_finite() && a > 0.0)
        {
            return bad(format!("max_lateral_accel must be positive, got {a}"));
        }
        if !(self.slack_linear.is_finite() && self.slack_linear > 0.0) {
            return bad("slack_linear must be positive".into());
        }
        if !(self.slack_quadratic.is_finite() && self.slack_quadratic > 0.0) {
            return bad("slack_quadratic must be positive".into());
        }
        self.qp
            .validate()
            .map_err(|e| MpcError::Config(format!("qp settings: {e}")))?;
        if self
            .initial_cov_diag
            .iter()
            .any(|v| !(v.is_finite() && *v >= 0.0))
        {
            return bad("initial_cov_diag must be finite and non-negative".into());
        }
        if !(self.progress_search.is_finite() && self.progress_search > 0.0) {
            return bad("progress_search must be positive".into());
        }
        if self.start_memory_steps > MAX_START_MEMORY_STEPS {
            return bad(format!(
                "start_memory_steps must be at most {MAX_START_MEMORY_STEPS} (the memory keeps a warm start per step, about 8 kB each with riccati on the default horizon), got {}",
                self.start_memory_steps
            ));
        }
        if self.input_faults == InputFaultPolicy::Fallback
            && self.max_predicted_steps > self.horizon
        {
            return bad(format!(
                "max_predicted_steps must be at most horizon = {}, got {}",
                self.horizon, self.max_predicted_steps
            ));
        }
        Ok(())
    }
}
