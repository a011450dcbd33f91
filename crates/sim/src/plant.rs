//! The "true" simulated robot: what the controller drives and never sees inside.
//!
//! One [`Plant::step`] of $dt$ = [`DT`] does, in this order:
//! 1. **latency** (optional): the command applied is the one sent on the previous step (zero on
//!    the first step after a reset);
//! 2. **limits**: rate limits relative to the previously applied command, then magnitude limits
//!    ([`ActuatorLimits`]);
//!    **actuator faults** ([`Fault`]) then limit or hold it: the result is
//!    [`StepInfo::applied`];
//! 3. **configuration and disturbance**: the configuration in force (the configured one, or
//!    the latest [`PayloadChange`] that has happened) multiplies the turn-rate command by its
//!    steer factor (0.7 / 1.2); every [`DisturbancePatch`] whose vertex range holds the vertex
//!    multiplies the commands, gains and time constants by its factors (the legacy
//!    [`Disturbance`], the "ice patch": 0.5 on the turn rate from vertex 100, is one open-ended
//!    patch); the vertex is the one the robot is at when the step starts
//!    ([`Plant::current_vertex`]);
//! 4. **actuators**: exact zero-order-hold first-order lags with the gains and time constants of
//!    the configuration on the terrain under the robot, the yaw gain reduced with speed
//!    ([`DriveParams::omega_gain_at`]), plus process noise $dt\\,\eta$ with
//!    $\eta \sim N(0, (s(v)\sigma)^2)$, $\sigma$ from the terrain, $s(v) = 0.5 + 0.25|v|$;
//! 5. **pose**: exact unicycle arc with the step's mean speed and turn rate;
//! 6. **measurement**: a new measurement is drawn once (so [`Plant::measure`] is a pure read):
//!    the pose error is a first-order Gauss–Markov process (stereo VT&R errors are correlated
//!    in time), speed and turn-rate noise are white ([`MeasurementNoise`]); then the
//!    **measurement faults** decide what is delivered ([`Plant::measurement`], see
//!    [`faults`](crate::faults)).
//!
//! All noise comes from one `StdRng` seeded from [`PlantConfig::seed`];
//! [`Plant::reset_to_start`] re-seeds it, so a reset plant replays exactly the same run for the
//! same commands. The randomness of patches, payload changes and faults (a moving patch's
//! offset, a random change time, an intermittent fault) comes from separate streams, one per
//! entry, seeded from the same seed ([`event_seed`](crate::events::event_seed)): adding one
//! never changes the noise, so a run with a fault is the fault-free run until the fault acts.
//!
//! ## Measurements
//! [`Plant::measurement`] is what arrived this period: `None` when no measurement arrived (a
//! `missing-measurement` fault), otherwise a [`Measurement`] with the measured state (NaN
//! fields under a `nan-measurement` fault) and the time its reading was taken (older than
//! [`Plant::time`] when stale, under a `dropout`). [`Plant::measure`] stays a pure read of the
//! latest measurement that arrived (a NaN state if none has since the reset), so code written
//! for a fault-free plant runs unchanged.

use std::ops::Range;

use fastslow_dynamics::{DT, Input, State, VertexTracker};
use nalgebra::{Vector2, Vector3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

use crate::course::Course;
use crate::error::SimError;
use crate::events::{DisturbancePatch, MAX_PATCHES, PayloadChange, draw_offset, event_rng};
use crate::faults::{Fault, FaultFlags, Measurement};
use crate::params::{ActuatorLimits, Configuration, DriveParams, MeasurementNoise, Terrain};
use crate::robot::Robot;

/// Stream kinds of [`event_rng`].
const PATCH_STREAM: u64 = 0;
const PAYLOAD_STREAM: u64 = 1;
const FAULT_STREAM: u64 = 2;

/// A repeatable disturbance on the turn-rate commands from a vertex on (the paper's ice patch).
/// It is one open-ended [`DisturbancePatch`] (see `From<Disturbance>`); use
/// [`PlantConfig::patches`] for ranges, several patches, and factors on the gains.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Disturbance {
    /// First vertex at which the factor applies.
    pub from_vertex: usize,
    /// Factor on the turn-rate command at and after `from_vertex`.
    pub omega_factor: f64,
}

impl Disturbance {
    /// The paper's Sec. VI-C disturbance: turn-rate commands × 0.5 from vertex 100 (the start of
    /// the second lap of [`Course::circle`]).
    pub fn ice_patch() -> Self {
        Self {
            from_vertex: 100,
            omega_factor: 0.5,
        }
    }

    /// The factor at `vertex` (1 before `from_vertex`).
    pub fn factor_at(&self, vertex: usize) -> f64 {
        if vertex >= self.from_vertex {
            self.omega_factor
        } else {
            1.0
        }
    }
}

/// Everything that defines a plant besides its course.
///
/// As a serde type every field is optional (missing fields take the [`Default`] values) and
/// unknown fields are errors, so a scenario's `[plant]` table names only what it changes.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Operating configuration.
    pub configuration: Configuration,
    /// Optional turn-rate disturbance from a vertex on (legacy form of one open-ended patch,
    /// applied after [`PlantConfig::patches`]).
    pub disturbance: Option<Disturbance>,
    /// Location-dependent disturbances (repeatable, or moving from run to run), at most
    /// [`MAX_PATCHES`] with `disturbance`; `[[plant.patches]]` in a scenario.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub patches: Vec<DisturbancePatch>,
    /// Configuration changes during a run (a payload dropped or picked up) at a fixed or a
    /// random time; `[[plant.payload_changes]]` in a scenario.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub payload_changes: Vec<PayloadChange>,
    /// The robot: the Grizzly (default) or the Warthog identified from the DRIVE logs
    /// ([`Robot`]); `robot = "warthog"` in a scenario. Not serialised when it is the Grizzly,
    /// so the serialised default configuration is what it was before robots existed.
    #[serde(skip_serializing_if = "Robot::is_grizzly")]
    pub robot: Robot,
    /// Scheduled sensor and actuator faults; `[[plant.faults]]` in a scenario.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<Fault>,
    /// Multiplier on all process-noise standard deviations (0 = noise-free actuators).
    pub process_noise_scale: f64,
    /// Multiplier on all measurement-noise standard deviations (0 = perfect measurements).
    pub measurement_noise_scale: f64,
    /// Measurement-noise levels at scale 1.
    pub measurement_noise: MeasurementNoise,
    /// One-step command latency.
    pub latency: bool,
    /// Limits of the command interface.
    pub limits: ActuatorLimits,
    /// Seed of every random draw.
    pub seed: u64,
    /// The robot's own actuator parameters (unloaded, on concrete), which the configuration and
    /// the terrain then modify ([`Configuration::params_from`]); [`DriveParams::NOMINAL`] by
    /// default. For the Grizzly only: with `robot = warthog` it must stay at its default (the
    /// Warthog's parameters are its identified table, [`crate::WARTHOG`]).
    pub nominal: DriveParams,
}

impl Default for PlantConfig {
    /// Nominal, no disturbance, full noise, no latency, default limits, seed 0.
    fn default() -> Self {
        Self {
            configuration: Configuration::Nominal,
            disturbance: None,
            patches: Vec::new(),
            payload_changes: Vec::new(),
            faults: Vec::new(),
            robot: Robot::Grizzly,
            process_noise_scale: 1.0,
            measurement_noise_scale: 1.0,
            measurement_noise: MeasurementNoise::default(),
            latency: false,
            limits: ActuatorLimits::default(),
            seed: 0,
            nominal: DriveParams::NOMINAL,
        }
    }
}

impl PlantConfig {
    /// Check every setting.
    ///
    /// # Errors
    /// [`SimError::InvalidSetting`] naming the first bad setting.
    pub fn validate(&self) -> Result<(), SimError> {
        self.limits.validate()?;
        let non_negative = |name: &'static str, value: f64| {
            if value.is_finite() && value >= 0.0 {
                Ok(())
            } else {
                Err(SimError::InvalidSetting {
                    name,
                    value,
                    reason: "must be finite and non-negative",
                })
            }
        };
        non_negative("process_noise_scale", self.process_noise_scale)?;
        non_negative("measurement_noise_scale", self.measurement_noise_scale)?;
        let m = &self.measurement_noise;
        non_negative("measurement_noise.position", m.position)?;
        non_negative("measurement_noise.heading", m.heading)?;
        non_negative("measurement_noise.speed", m.speed)?;
        non_negative("measurement_noise.turn_rate", m.turn_rate)?;
        if !(m.pose_correlation_time.is_finite() && m.pose_correlation_time > 0.0) {
            return Err(SimError::InvalidSetting {
                name: "measurement_noise.pose_correlation_time",
                value: m.pose_correlation_time,
                reason: "must be positive and finite",
            });
        }
        if let Some(d) = self.disturbance {
            non_negative("disturbance.omega_factor", d.omega_factor)?;
        }
        let patches = self.patches.len() + usize::from(self.disturbance.is_some());
        if patches > MAX_PATCHES {
            return Err(SimError::InvalidSetting {
                name: "patches",
                value: patches as f64,
                reason: "at most 64 patches (counting `disturbance`)",
            });
        }
        for (i, p) in self.patches.iter().enumerate() {
            p.validate("patches", i)?;
        }
        for (i, c) in self.payload_changes.iter().enumerate() {
            c.validate(i)?;
        }
        for (i, f) in self.faults.iter().enumerate() {
            f.validate(i)?;
        }
        let n = &self.nominal;
        for (name, value) in [
            ("nominal.v_gain", n.v_gain),
            ("nominal.v_tau", n.v_tau),
            ("nominal.omega_gain", n.omega_gain),
            ("nominal.omega_tau", n.omega_tau),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(SimError::InvalidSetting {
                    name,
                    value,
                    reason: "must be positive and finite",
                });
            }
        }
        non_negative("nominal.sigma_v", n.sigma_v)?;
        non_negative("nominal.sigma_omega", n.sigma_omega)?;
        if self.robot == Robot::Warthog && self.nominal != DriveParams::NOMINAL {
            return Err(SimError::InvalidSetting {
                name: "nominal",
                value: self.nominal.omega_gain,
                reason: "sets the Grizzly's parameters; the warthog uses its identified table \
                         (leave `nominal` out)",
            });
        }
        Ok(())
    }

    /// The Warthog ([`Robot::Warthog`]) with its command limits ([`crate::WARTHOG_LIMITS`])
    /// and gyro noise ([`crate::WARTHOG_TURN_RATE_NOISE`]); everything else default.
    pub fn warthog() -> Self {
        Self {
            robot: Robot::Warthog,
            limits: crate::robot::WARTHOG_LIMITS,
            measurement_noise: MeasurementNoise {
                turn_rate: crate::robot::WARTHOG_TURN_RATE_NOISE,
                ..MeasurementNoise::default()
            },
            ..Self::default()
        }
    }

    /// Every patch in force: [`PlantConfig::patches`] in order, then the legacy
    /// [`PlantConfig::disturbance`] as an open-ended patch. Bit $i$ of
    /// [`StepInfo::patches`] refers to entry $i$ of this list.
    pub fn all_patches(&self) -> Vec<DisturbancePatch> {
        let mut all = self.patches.clone();
        all.extend(self.disturbance.map(DisturbancePatch::from));
        all
    }
}

/// What happened in one [`Plant::step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// The command that was sent to [`Plant::step`].
    pub commanded: Input,
    /// The command after latency, limits and actuator faults (what the robot's interface
    /// accepted and its actuators received).
    pub applied: Input,
    /// Total factor on the turn-rate command (configuration × patches): the yaw actuator's
    /// input was `applied[1] * omega_factor`.
    pub omega_factor: f64,
    /// Total factor on the speed command (patches): the speed actuator's input was
    /// `applied[0] * v_factor`.
    pub v_factor: f64,
    /// Patches in force during the step: bit $i$ set when entry $i$ of
    /// [`PlantConfig::all_patches`] held the vertex ([`StepInfo::patch_active`]).
    pub patches: u64,
    /// The configuration in force during the step (changed by a [`PayloadChange`]).
    pub configuration: Configuration,
    /// Index in [`PlantConfig::payload_changes`] of the change in force, if one has happened.
    pub payload_change: Option<usize>,
    /// The faults that acted: actuator faults on this step's command, measurement faults on the
    /// measurement taken at its end.
    pub faults: FaultFlags,
    /// Terrain under the robot during the step.
    pub terrain: Terrain,
    /// Vertex the robot was at during the step.
    pub vertex: usize,
    /// Time at the end of the step, s.
    pub t: f64,
}

impl StepInfo {
    /// Whether entry `index` of [`PlantConfig::all_patches`] was in force.
    pub fn patch_active(&self, index: usize) -> bool {
        index < 64 && self.patches & (1 << index) != 0
    }
}

/// The simulated Grizzly on a course.
#[derive(Debug)]
pub struct Plant {
    course: Course,
    config: PlantConfig,
    rng: StdRng,
    state: State,
    /// Latest measurement that arrived, and whether one arrived this period.
    latest: Measurement,
    received: bool,
    /// Faults that acted on the latest measurement.
    measurement_faults: FaultFlags,
    /// Steps since the reset (the index $k$ of fault windows and payload changes).
    steps: u64,
    /// [`PlantConfig::all_patches`] and their vertex ranges this run (moved by their offsets).
    patch_list: Vec<DisturbancePatch>,
    patch_ranges: Vec<Range<usize>>,
    /// Step of each payload change this run.
    payload_steps: Vec<u64>,
    /// One stream per fault (intermittent faults draw from it).
    fault_rngs: Vec<StdRng>,
    /// Command held by a stuck actuator.
    stuck_hold: Option<Input>,
    /// Gauss–Markov pose error [x, y, θ].
    pose_error: Vector3<f64>,
    tracker: VertexTracker,
    progress: f64,
    /// Command sent on the previous step (for latency).
    pending: Input,
    /// Command applied on the previous step (for rate limits).
    last_applied: Input,
    t: f64,
}

impl Plant {
    /// A plant on `course` (cloned), reset to the start.
    ///
    /// # Errors
    /// [`SimError::InvalidSetting`] for a bad setting of `config`.
    pub fn new(course: &Course, config: PlantConfig) -> Result<Self, SimError> {
        config.validate()?;
        let patch_list = config.all_patches();
        let mut plant = Self {
            course: course.clone(),
            rng: StdRng::seed_from_u64(config.seed),
            config,
            state: State::zeros(),
            latest: Measurement {
                state: State::repeat(f64::NAN),
                stamp: f64::NEG_INFINITY,
            },
            received: false,
            measurement_faults: FaultFlags::default(),
            steps: 0,
            patch_list,
            patch_ranges: Vec::new(),
            payload_steps: Vec::new(),
            fault_rngs: Vec::new(),
            stuck_hold: None,
            pose_error: Vector3::zeros(),
            tracker: VertexTracker::default(),
            progress: 0.0,
            pending: Input::zeros(),
            last_applied: Input::zeros(),
            t: 0.0,
        };
        plant.reset_to_start();
        Ok(plant)
    }

    /// Back to the start of the course at rest (on vertex 0, heading along the path, $v=\omega=0$),
    /// time 0, empty latency buffer, and the random streams re-seeded from the seed (which
    /// places the moving patches and draws the random payload-change times of this run).
    pub fn reset_to_start(&mut self) {
        self.rng = StdRng::seed_from_u64(self.config.seed);
        let seed = self.config.seed;
        self.patch_ranges = self
            .patch_list
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let offset = draw_offset(p.shift, &mut event_rng(seed, PATCH_STREAM, i));
                p.range_shifted(offset)
            })
            .collect();
        self.payload_steps = self
            .config
            .payload_changes
            .iter()
            .enumerate()
            .map(|(i, c)| c.draw_step(&mut event_rng(seed, PAYLOAD_STREAM, i)))
            .collect();
        self.fault_rngs = (0..self.config.faults.len())
            .map(|i| event_rng(seed, FAULT_STREAM, i))
            .collect();
        self.stuck_hold = None;
        self.steps = 0;
        self.latest = Measurement {
            state: State::repeat(f64::NAN),
            stamp: f64::NEG_INFINITY,
        };
        let start = self.course.path().point(0.0);
        self.state = State::new(start.position.x, start.position.y, start.heading, 0.0, 0.0);
        self.tracker = VertexTracker::default();
        self.progress = 0.0;
        self.pending = Input::zeros();
        self.last_applied = Input::zeros();
        self.t = 0.0;
        // Stationary draw of the correlated pose error.
        let m = self.noise();
        self.pose_error = Vector3::new(
            m.position * self.normal(),
            m.position * self.normal(),
            m.heading * self.normal(),
        );
        let raw = self.draw_measurement();
        self.deliver(raw);
    }

    /// Change the seed and reset (a new traverse with independent noise).
    pub fn reseed(&mut self, seed: u64) {
        self.config.seed = seed;
        self.reset_to_start();
    }

    /// The course.
    pub fn course(&self) -> &Course {
        &self.course
    }

    /// The settings.
    pub fn config(&self) -> &PlantConfig {
        &self.config
    }

    /// The true state $[x, y, \theta, v, \omega]$ (for metrics; a controller must use
    /// [`Plant::measure`]).
    pub fn true_state(&self) -> State {
        self.state
    }

    /// The latest measurement that arrived: pose with correlated localisation error, speed and
    /// turn rate with white noise. Calling it again returns the same value until the next step.
    /// Under faults it is what the sensors delivered (NaN fields, a stale or offset pose) and,
    /// when no measurement arrived this period, the previous one (a NaN state if none has
    /// arrived since the reset); [`Plant::measurement`] tells these cases apart.
    pub fn measure(&self) -> State {
        self.latest.state
    }

    /// The measurement that arrived this period, `None` if none did (a `missing-measurement`
    /// fault). A pure read, like [`Plant::measure`].
    pub fn measurement(&self) -> Option<Measurement> {
        self.received.then_some(self.latest)
    }

    /// The faults that acted on the latest measurement (including the one after the reset).
    pub fn measurement_faults(&self) -> FaultFlags {
        self.measurement_faults
    }

    /// Control steps since the reset.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The vertex range of each entry of [`PlantConfig::all_patches`] in this run (after the
    /// moving patches' offsets); an open-ended patch ends at `usize::MAX`.
    pub fn patch_ranges(&self) -> &[Range<usize>] {
        &self.patch_ranges
    }

    /// The time of each [`PlantConfig::payload_changes`] entry in this run, s (the drawn time
    /// for a random change, rounded to the control period).
    pub fn payload_change_times(&self) -> Vec<f64> {
        self.payload_steps.iter().map(|&k| k as f64 * DT).collect()
    }

    /// The configuration in force now (the configured one, or that of the latest payload
    /// change that has happened).
    pub fn configuration(&self) -> Configuration {
        self.configuration_at(self.steps).0
    }

    /// Configuration in force on step `k` and the index of the payload change that set it: the
    /// change with the latest step not after `k` (on a tie, the later entry).
    fn configuration_at(&self, k: u64) -> (Configuration, Option<usize>) {
        let mut best: Option<(u64, usize)> = None;
        for (i, &step) in self.payload_steps.iter().enumerate() {
            if step <= k && best.is_none_or(|(b, _)| step >= b) {
                best = Some((step, i));
            }
        }
        match best {
            Some((_, i)) => (self.config.payload_changes[i].configuration, Some(i)),
            None => (self.config.configuration, None),
        }
    }

    /// Time since the reset, s.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// The vertex the robot is at (nearest vertex, forward-only tracking of the true position).
    pub fn current_vertex(&self) -> usize {
        self.tracker.vertex()
    }

    /// Terrain under the robot.
    pub fn current_terrain(&self) -> Terrain {
        self.course.terrain_at(self.current_vertex())
    }

    /// The true arc-length progress $d$ of the robot (projection onto the path).
    pub fn progress(&self) -> f64 {
        self.progress
    }

    /// The true lateral (contouring) error, m, positive left of the path.
    pub fn lateral_error(&self) -> f64 {
        let p = Vector2::new(self.state[0], self.state[1]);
        self.course.path().lag_contouring(&p, self.progress).e_c
    }

    /// Whether the robot has reached (or passed) the end of the course.
    pub fn finished(&self) -> bool {
        self.progress >= self.course.path().length()
    }

    /// The true actuator parameters under the robot now (oracle for tests and reports).
    /// Patches are not included (see [`StepInfo`] for what they did).
    pub fn true_params(&self) -> DriveParams {
        self.config.robot.params(
            self.configuration(),
            &self.config.nominal,
            self.current_terrain(),
        )
    }

    /// Apply `cmd` for one period [`DT`] (see the [module docs](self) for the order of effects).
    ///
    /// # Errors
    /// [`SimError::NonFiniteCommand`] if a component of `cmd` is NaN or infinite; the plant is
    /// left unchanged.
    pub fn step(&mut self, cmd: Input) -> Result<StepInfo, SimError> {
        if !(cmd[0].is_finite() && cmd[1].is_finite()) {
            return Err(SimError::NonFiniteCommand {
                v_cmd: cmd[0],
                omega_cmd: cmd[1],
            });
        }
        let sent = if self.config.latency {
            std::mem::replace(&mut self.pending, cmd)
        } else {
            cmd
        };
        let k = self.steps;
        let mut applied = self.config.limits.apply(sent, self.last_applied, DT);
        let mut faults = FaultFlags::default();
        for fault in &self.config.faults {
            if !fault.steps().contains(&k) {
                continue;
            }
            match *fault {
                Fault::ActuatorSaturation {
                    v_max, omega_max, ..
                } => {
                    applied = Input::new(
                        applied[0].clamp(-v_max, v_max),
                        applied[1].clamp(-omega_max, omega_max),
                    );
                    faults.actuator_saturated = true;
                }
                Fault::ActuatorStuck { .. } => faults.actuator_stuck = true,
                _ => {}
            }
        }
        if faults.actuator_stuck {
            // Held at what was applied just before the fault began, for the whole window.
            applied = *self.stuck_hold.get_or_insert(self.last_applied);
        } else {
            self.stuck_hold = None;
        }
        self.last_applied = applied;

        let vertex = self.current_vertex();
        let terrain = self.course.terrain_at(vertex);
        let (configuration, payload_change) = self.configuration_at(k);
        // Factors multiply from exactly 1.0, so a step outside every patch is bit-identical
        // to a plant without patches.
        let (mut v_factor, mut w_factor) = (1.0, 1.0);
        let (mut v_gain, mut w_gain, mut v_tau, mut w_tau) = (1.0, 1.0, 1.0, 1.0);
        let mut patches = 0u64;
        for (i, (patch, range)) in self.patch_list.iter().zip(&self.patch_ranges).enumerate() {
            if range.contains(&vertex) {
                patches |= 1 << i;
                v_factor *= patch.v_factor;
                w_factor *= patch.omega_factor;
                v_gain *= patch.v_gain;
                w_gain *= patch.omega_gain;
                v_tau *= patch.v_tau;
                w_tau *= patch.omega_tau;
            }
        }
        let omega_factor = configuration.steer_factor() * w_factor;
        let mut p = self
            .config
            .robot
            .params(configuration, &self.config.nominal, terrain);
        p.v_gain *= v_gain;
        p.omega_gain *= w_gain;
        p.v_tau *= v_tau;
        p.omega_tau *= w_tau;

        let (x, y, theta, v, omega) = (
            self.state[0],
            self.state[1],
            self.state[2],
            self.state[3],
            self.state[4],
        );
        let noise = self.config.process_noise_scale * DriveParams::noise_scale_at(v);
        let (xi_v, xi_w) = (self.normal(), self.normal());
        let a_v = (-DT / p.v_tau).exp();
        let a_w = (-DT / p.omega_tau).exp();
        let v_next = a_v * v
            + (1.0 - a_v) * p.v_gain * v_factor * applied[0]
            + DT * noise * p.sigma_v * xi_v;
        let omega_next = a_w * omega
            + (1.0 - a_w) * p.omega_gain_at(v) * omega_factor * applied[1]
            + DT * noise * p.sigma_omega * xi_w;

        // Exact arc with the step's mean rates.
        let (vm, wm) = (0.5 * (v + v_next), 0.5 * (omega + omega_next));
        let dtheta = wm * DT;
        let (dx, dy) = if dtheta.abs() > 1e-9 {
            let r = vm / wm;
            (
                r * ((theta + dtheta).sin() - theta.sin()),
                -r * ((theta + dtheta).cos() - theta.cos()),
            )
        } else {
            let mid = theta + 0.5 * dtheta;
            (vm * DT * mid.cos(), vm * DT * mid.sin())
        };
        self.state = State::new(x + dx, y + dy, theta + dtheta, v_next, omega_next);
        self.t += DT;

        let pos = Vector2::new(self.state[0], self.state[1]);
        let path = self.course.path();
        self.tracker.update(path, &pos);
        // Continuous projection from the previous progress: local, so it cannot jump laps.
        self.progress = path.project(&pos, self.progress);

        // Pose error: first-order Gauss–Markov with stationary std σ: e ← ρe + σ√(1−ρ²)ξ.
        let m = self.noise();
        let rho = (-DT / m.pose_correlation_time).exp();
        let innov = (1.0 - rho * rho).sqrt();
        let sig = Vector3::new(m.position, m.position, m.heading);
        for i in 0..3 {
            self.pose_error[i] = rho * self.pose_error[i] + sig[i] * innov * self.normal();
        }
        self.steps += 1;
        let raw = self.draw_measurement();
        let m = self.deliver(raw);
        faults.nan_measurement = m.nan_measurement;
        faults.missing_measurement = m.missing_measurement;
        faults.dropout = m.dropout;
        faults.localisation_jump = m.localisation_jump;

        Ok(StepInfo {
            commanded: cmd,
            applied,
            omega_factor,
            v_factor,
            patches,
            configuration,
            payload_change,
            faults,
            terrain,
            vertex,
            t: self.t,
        })
    }

    /// Apply the measurement faults of step `self.steps` to the sensors' reading `raw` and
    /// deliver the result (see [`crate::faults`] for the precedence); returns the faults that
    /// acted.
    fn deliver(&mut self, raw: State) -> FaultFlags {
        let k = self.steps;
        let mut flags = FaultFlags::default();
        let mut offset = Vector3::zeros();
        for (fault, rng) in self.config.faults.iter().zip(&mut self.fault_rngs) {
            if !(fault.is_measurement_fault() && fault.steps().contains(&k)) {
                continue;
            }
            let p = fault.probability();
            // Only intermittent faults draw, from their own stream.
            let hit = p >= 1.0 || rng.random::<f64>() < p;
            match *fault {
                Fault::NanMeasurement { .. } => flags.nan_measurement |= hit,
                Fault::MissingMeasurement { .. } => flags.missing_measurement |= hit,
                Fault::Dropout { .. } => flags.dropout = true,
                Fault::LocalisationJump { dx, dy, dtheta, .. } => {
                    flags.localisation_jump = true;
                    offset += Vector3::new(dx, dy, dtheta);
                }
                _ => {}
            }
        }
        if flags.missing_measurement {
            self.received = false;
        } else if flags.dropout {
            // The last delivered measurement again, with its old stamp.
            self.received = true;
        } else {
            let mut state = raw;
            if flags.localisation_jump {
                for i in 0..3 {
                    state[i] += offset[i];
                }
            }
            if flags.nan_measurement {
                state = State::repeat(f64::NAN);
            }
            self.latest = Measurement {
                state,
                stamp: self.t,
            };
            self.received = true;
        }
        self.measurement_faults = flags;
        flags
    }

    fn noise(&self) -> MeasurementNoise {
        let s = self.config.measurement_noise_scale;
        let m = self.config.measurement_noise;
        MeasurementNoise {
            position: s * m.position,
            heading: s * m.heading,
            pose_correlation_time: m.pose_correlation_time,
            speed: s * m.speed,
            turn_rate: s * m.turn_rate,
        }
    }

    fn normal(&mut self) -> f64 {
        StandardNormal.sample(&mut self.rng)
    }

    fn draw_measurement(&mut self) -> State {
        let m = self.noise();
        let (nv, nw) = (self.normal(), self.normal());
        State::new(
            self.state[0] + self.pose_error[0],
            self.state[1] + self.pose_error[1],
            self.state[2] + self.pose_error[2],
            self.state[3] + m.speed * nv,
            self.state[4] + m.turn_rate * nw,
        )
    }
}
