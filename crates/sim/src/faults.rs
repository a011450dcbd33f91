//! Scheduled faults of the robot's sensors and actuators (the plant side of fault injection):
//! what happens to the measurement and to the applied command, and when. What the controller
//! and the memory do about them is theirs (`crates/mpc`, `crates/learn`); the plant reports
//! every fault that acted in [`StepInfo::faults`](crate::StepInfo::faults).
//!
//! A fault acts on the control steps whose start time $t_k = k\\,dt$ lies in
//! [`at_s`, `at_s` + `duration_s`), both rounded to the nearest period
//! [`DT`](fastslow_dynamics::DT): a measurement fault on the measurements $m_k$ taken at those
//! times ($m_0$ is the one after the reset, $m_{k+1}$ the one at the end of step $k$), an
//! actuator fault on the commands applied during those steps. A sudden payload change is a
//! [`PayloadChange`](crate::PayloadChange) with a fixed time.
//!
//! Measurement faults never change the noise: the sensors' random stream is drawn as without the
//! fault, and a fault only changes what is *delivered* ([`Measurement`]), so the measurements
//! after a fault are bit-identical to the fault-free run's. Where several measurement faults
//! overlap, `missing-measurement` wins over `dropout`, which wins over `nan-measurement`, which
//! wins over `localisation-jump`.
//!
//! In a scenario (TOML, under `[plant]`), one table per fault, `kind` naming it:
//! ```toml
//! [[plant.faults]]
//! kind = "localisation-jump"   # measured pose offset by (dx, dy, dtheta), then recovers
//! at_s = 12.0
//! duration_s = 3.0
//! dx = 1.0
//!
//! [[plant.faults]]
//! kind = "missing-measurement" # no measurement arrives (also: "nan-measurement")
//! at_s = 20.0
//! duration_s = 2.0
//! probability = 0.3            # each measurement in the window independently (default 1)
//!
//! [[plant.faults]]
//! kind = "dropout"             # the last measurement is delivered again, stale
//! at_s = 25.0
//! duration_s = 0.5
//!
//! [[plant.faults]]
//! kind = "actuator-stuck"      # the applied command is held whatever is commanded
//! at_s = 30.0
//! duration_s = 1.0
//!
//! [[plant.faults]]
//! kind = "actuator-saturation" # the applied command is limited to ±v_max, ±omega_max
//! at_s = 40.0
//! duration_s = 5.0
//! v_max = 0.5
//! omega_max = 0.2
//! ```

use fastslow_dynamics::State;

use crate::error::SimError;
use crate::events::{MAX_EVENT_TIME_S, check_time, seconds_to_steps};

fn one() -> f64 {
    1.0
}

/// One scheduled fault. Every kind has `at_s` (start, s since the reset) and `duration_s`
/// (s, > 0); the measurement faults that can be intermittent have `probability`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Fault {
    /// Every field of the delivered measurement is NaN (a sensor driver that publishes garbage).
    NanMeasurement {
        /// Start, s.
        at_s: f64,
        /// Length, s.
        duration_s: f64,
        /// Chance that a measurement in the window is affected (from the fault's own stream).
        #[serde(default = "one")]
        probability: f64,
    },
    /// No measurement arrives: [`Plant::measurement`](crate::Plant::measurement) is `None` and
    /// [`Plant::measure`](crate::Plant::measure) keeps returning the last one that arrived.
    MissingMeasurement {
        /// Start, s.
        at_s: f64,
        /// Length, s.
        duration_s: f64,
        /// Chance that a measurement in the window is missing (from the fault's own stream).
        #[serde(default = "one")]
        probability: f64,
    },
    /// The last measurement delivered before the window is delivered again at every step of it,
    /// with its old [`Measurement::stamp`] (a frozen localiser).
    Dropout {
        /// Start, s.
        at_s: f64,
        /// Length, s.
        duration_s: f64,
    },
    /// The measured pose is offset by $(dx, dy, d\theta)$ in the world frame during the window
    /// and recovers at its end (a localisation failure, e.g. a wrong place match).
    LocalisationJump {
        /// Start, s.
        at_s: f64,
        /// Length, s.
        duration_s: f64,
        /// Offset of the measured x, m.
        #[serde(default)]
        dx: f64,
        /// Offset of the measured y, m.
        #[serde(default)]
        dy: f64,
        /// Offset of the measured heading, rad.
        #[serde(default)]
        dtheta: f64,
    },
    /// The applied command is held at the last command applied before the window, whatever is
    /// commanded (a stuck actuator or a frozen drive interface).
    ActuatorStuck {
        /// Start, s.
        at_s: f64,
        /// Length, s.
        duration_s: f64,
    },
    /// The applied command is limited to $|v| \le$ `v_max`, $|\omega| \le$ `omega_max` on top
    /// of the normal limits (an overheated or current-limited drive).
    ActuatorSaturation {
        /// Start, s.
        at_s: f64,
        /// Length, s.
        duration_s: f64,
        /// Speed limit during the fault, m/s (≥ 0).
        v_max: f64,
        /// Turn-rate limit during the fault, rad/s (≥ 0).
        omega_max: f64,
    },
}

impl Fault {
    /// Kebab-case name of the kind, as in a scenario.
    pub fn name(&self) -> &'static str {
        match self {
            Fault::NanMeasurement { .. } => "nan-measurement",
            Fault::MissingMeasurement { .. } => "missing-measurement",
            Fault::Dropout { .. } => "dropout",
            Fault::LocalisationJump { .. } => "localisation-jump",
            Fault::ActuatorStuck { .. } => "actuator-stuck",
            Fault::ActuatorSaturation { .. } => "actuator-saturation",
        }
    }

    /// Start and length, s.
    pub fn window_s(&self) -> (f64, f64) {
        match *self {
            Fault::NanMeasurement {
                at_s, duration_s, ..
            }
            | Fault::MissingMeasurement {
                at_s, duration_s, ..
            }
            | Fault::Dropout { at_s, duration_s }
            | Fault::LocalisationJump {
                at_s, duration_s, ..
            }
            | Fault::ActuatorStuck { at_s, duration_s }
            | Fault::ActuatorSaturation {
                at_s, duration_s, ..
            } => (at_s, duration_s),
        }
    }

    /// The control steps $k$ it acts on: $[k_0, k_0 + n)$ with $k_0$ = `at_s`/dt and
    /// $n$ = `duration_s`/dt, both rounded (at least one step; saturating at `u64::MAX`).
    pub fn steps(&self) -> std::ops::Range<u64> {
        let (at, duration) = self.window_s();
        let k0 = seconds_to_steps(at);
        // Saturating: an unvalidated (huge or infinite) time must not overflow.
        k0..k0.saturating_add(seconds_to_steps(duration).max(1))
    }

    /// Whether it acts on the measurement (rather than on the actuators).
    pub fn is_measurement_fault(&self) -> bool {
        !matches!(
            self,
            Fault::ActuatorStuck { .. } | Fault::ActuatorSaturation { .. }
        )
    }

    /// Chance that a measurement in the window is affected (1 for the kinds without it).
    pub fn probability(&self) -> f64 {
        match *self {
            Fault::NanMeasurement { probability, .. }
            | Fault::MissingMeasurement { probability, .. } => probability,
            _ => 1.0,
        }
    }

    /// Check every field; `index` names the entry in errors.
    ///
    /// # Errors
    /// [`SimError::InvalidEntry`] naming the first bad field.
    pub fn validate(&self, index: usize) -> Result<(), SimError> {
        let bad = |field: &'static str, value: f64, reason: &'static str| SimError::InvalidEntry {
            list: "faults",
            index,
            field,
            value,
            reason,
        };
        let (at, duration) = self.window_s();
        check_time("faults", index, "at_s", at)?;
        if !(duration.is_finite() && duration > 0.0 && duration <= MAX_EVENT_TIME_S) {
            return Err(bad("duration_s", duration, "must be in (0, 1e6] s"));
        }
        let p = self.probability();
        if !(0.0..=1.0).contains(&p) {
            return Err(bad("probability", p, "must be in [0, 1]"));
        }
        match *self {
            Fault::LocalisationJump { dx, dy, dtheta, .. } => {
                for (field, value) in [("dx", dx), ("dy", dy), ("dtheta", dtheta)] {
                    if !value.is_finite() {
                        return Err(bad(field, value, "must be finite"));
                    }
                }
            }
            Fault::ActuatorSaturation {
                v_max, omega_max, ..
            } => {
                for (field, value) in [("v_max", v_max), ("omega_max", omega_max)] {
                    if !(value.is_finite() && value >= 0.0) {
                        return Err(bad(field, value, "must be finite and non-negative"));
                    }
                }
            }
            _ => {}
        }
        Ok(())
    }
}

/// Which faults acted in one [`Plant::step`](crate::Plant::step): the actuator faults on the
/// command applied during the step, the measurement faults on the measurement taken at its end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FaultFlags {
    /// The measurement's fields were NaN.
    pub nan_measurement: bool,
    /// No measurement arrived.
    pub missing_measurement: bool,
    /// The previous measurement was delivered again (stale).
    pub dropout: bool,
    /// The measured pose was offset.
    pub localisation_jump: bool,
    /// The applied command was held.
    pub actuator_stuck: bool,
    /// The applied command was limited by a saturation fault (whether or not it bound).
    pub actuator_saturated: bool,
}

impl FaultFlags {
    /// Whether any fault acted.
    pub fn any(&self) -> bool {
        self.nan_measurement
            || self.missing_measurement
            || self.dropout
            || self.localisation_jump
            || self.actuator_stuck
            || self.actuator_saturated
    }

    /// Whether a measurement fault acted.
    pub fn any_measurement(&self) -> bool {
        self.nan_measurement || self.missing_measurement || self.dropout || self.localisation_jump
    }
}

/// A delivered measurement: what the robot's sensors published, as a consumer receives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// The measured state $[x, y, \theta, v, \omega]$; NaN fields under a `nan-measurement`
    /// fault (check [`Measurement::is_finite`]).
    pub state: State,
    /// Time at which the sensors took this reading, s since the reset: earlier than
    /// [`Plant::time`](crate::Plant::time) when the measurement is stale (a `dropout`).
    pub stamp: f64,
}

impl Measurement {
    /// Whether every field of the state is finite.
    pub fn is_finite(&self) -> bool {
        self.state.iter().all(|x| x.is_finite())
    }

    /// Age of the reading at time `now`, s (0 for a fresh measurement).
    pub fn age(&self, now: f64) -> f64 {
        now - self.stamp
    }
}
