//! The "true" simulated robot: what the controller drives and never sees inside.
//!
//! One [`Plant::step`] of $dt$ = [`DT`] does, in this order:
//! 1. **latency** (optional): the command applied is the one sent on the previous step (zero on
//!    the first step after a reset);
//! 2. **limits**: rate limits relative to the previously applied command, then magnitude limits
//!    ([`ActuatorLimits`]); the result is [`StepInfo::applied`];
//! 3. **configuration and disturbance**: the turn-rate command is multiplied by the
//!    configuration's steer factor (0.7 / 1.2) and, at or after the disturbance vertex, by the
//!    disturbance factor (the "ice patch": 0.5 from vertex 100); the vertex is the one the robot
//!    is at when the step starts ([`Plant::current_vertex`]);
//! 4. **actuators**: exact zero-order-hold first-order lags with the gains and time constants of
//!    the configuration on the terrain under the robot, the yaw gain reduced with speed
//!    ([`DriveParams::omega_gain_at`]), plus process noise $dt\,\eta$ with
//!    $\eta \sim N(0, (s(v)\sigma)^2)$, $\sigma$ from the terrain, $s(v) = 0.5 + 0.25|v|$;
//! 5. **pose**: exact unicycle arc with the step's mean speed and turn rate;
//! 6. **measurement**: a new measurement is drawn once (so [`Plant::measure`] is a pure read):
//!    the pose error is a first-order Gauss–Markov process (stereo VT&R errors are correlated
//!    in time), speed and turn-rate noise are white ([`MeasurementNoise`]).
//!
//! All randomness comes from one `StdRng` seeded from [`PlantConfig::seed`];
//! [`Plant::reset_to_start`] re-seeds it, so a reset plant replays exactly the same run for the
//! same commands.

use fastslow_dynamics::{DT, Input, State, VertexTracker};
use nalgebra::{Vector2, Vector3};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

use crate::course::Course;
use crate::error::SimError;
use crate::params::{ActuatorLimits, Configuration, DriveParams, MeasurementNoise, Terrain};

/// A repeatable disturbance on the turn-rate commands from a vertex on (the paper's ice patch).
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
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    /// Operating configuration.
    pub configuration: Configuration,
    /// Optional turn-rate disturbance from a vertex on.
    pub disturbance: Option<Disturbance>,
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
    /// default.
    pub nominal: DriveParams,
}

impl Default for PlantConfig {
    /// Nominal, no disturbance, full noise, no latency, default limits, seed 0.
    fn default() -> Self {
        Self {
            configuration: Configuration::Nominal,
            disturbance: None,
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
        Ok(())
    }
}

/// What happened in one [`Plant::step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// The command that was sent to [`Plant::step`].
    pub commanded: Input,
    /// The command after latency and limits (what the robot's interface accepted).
    pub applied: Input,
    /// Total factor on the turn-rate command (configuration × disturbance): the yaw actuator's
    /// input was `applied[1] * omega_factor`.
    pub omega_factor: f64,
    /// Terrain under the robot during the step.
    pub terrain: Terrain,
    /// Vertex the robot was at during the step.
    pub vertex: usize,
    /// Time at the end of the step, s.
    pub t: f64,
}

/// The simulated Grizzly on a course.
#[derive(Debug)]
pub struct Plant {
    course: Course,
    config: PlantConfig,
    rng: StdRng,
    state: State,
    measured: State,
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
        let mut plant = Self {
            course: course.clone(),
            config,
            rng: StdRng::seed_from_u64(config.seed),
            state: State::zeros(),
            measured: State::zeros(),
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
    /// time 0, empty latency buffer, and the random stream re-seeded from the seed.
    pub fn reset_to_start(&mut self) {
        self.rng = StdRng::seed_from_u64(self.config.seed);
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
        self.measured = self.draw_measurement();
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

    /// The current measurement: pose with correlated localisation error, speed and turn rate
    /// with white noise. Calling it again returns the same value until the next step.
    pub fn measure(&self) -> State {
        self.measured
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
    pub fn true_params(&self) -> DriveParams {
        self.config
            .configuration
            .params_from(&self.config.nominal, self.current_terrain())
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
        let applied = self.config.limits.apply(sent, self.last_applied, DT);
        self.last_applied = applied;

        let vertex = self.current_vertex();
        let terrain = self.course.terrain_at(vertex);
        let configuration = self.config.configuration;
        let omega_factor = configuration.steer_factor()
            * self.config.disturbance.map_or(1.0, |d| d.factor_at(vertex));
        let p = configuration.params_from(&self.config.nominal, terrain);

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
        let v_next = a_v * v + (1.0 - a_v) * p.v_gain * applied[0] + DT * noise * p.sigma_v * xi_v;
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
        self.measured = self.draw_measurement();

        Ok(StepInfo {
            commanded: cmd,
            applied,
            omega_factor,
            terrain,
            vertex,
            t: self.t,
        })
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
