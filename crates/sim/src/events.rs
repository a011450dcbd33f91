//! What changes under the robot besides the terrain: location-dependent **disturbance patches**
//! (repeatable, or moving from run to run) and **payload changes** (a configuration switch at a
//! fixed or a random time). Both are set in [`PlantConfig`](crate::PlantConfig) (`patches`,
//! `payload_changes`) and applied by [`Plant::step`](crate::Plant::step).
//!
//! Randomness (a moving patch's offset, a random payload-change time) is drawn at every
//! [`Plant::reset_to_start`](crate::Plant::reset_to_start) from streams of its own, seeded by
//! [`event_seed`] from the plant seed and the entry's index, never from the noise stream: adding
//! or removing an entry changes neither the process and measurement noise nor the draws of the
//! other entries.
//!
//! In a scenario (TOML, under `[plant]`):
//! ```toml
//! [[plant.patches]]        # repeatable: the same vertices every run
//! from = 40                # first vertex
//! to = 60                  # one past the last vertex (omit: open-ended)
//! omega_factor = 0.5       # × turn-rate command
//! omega_gain = 0.8         # × yaw gain K_ω
//! omega_tau = 1.5          # × yaw time constant τ_ω
//!
//! [[plant.patches]]        # non-repeatable: moves by up to ±30 vertices from run to run
//! from = 120
//! to = 140
//! v_factor = 0.8
//! shift = 30
//!
//! [[plant.payload_changes]]  # the gravel bags fall off between 10 s and 40 s (per run)
//! at_s = 10.0
//! latest_s = 40.0
//! configuration = "nominal"
//! ```

use std::ops::Range;

use fastslow_dynamics::DT;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use crate::error::SimError;
use crate::params::Configuration;
use crate::plant::Disturbance;
use crate::runs::run_seed;

fn one() -> f64 {
    1.0
}

/// A disturbance on the vertex range $[\text{from}, \text{to})$: factors on the commands (as
/// [`Disturbance`] has on the turn-rate command) and on the actuator gains and time constants.
/// Every factor defaults to 1 (no effect). Where patches overlap their factors multiply.
///
/// | field | default | effect inside the range |
/// |---|---|---|
/// | `from` | required | first vertex |
/// | `to` | open-ended | one past the last vertex |
/// | `v_factor` | 1 | speed command × this (after the limits) |
/// | `omega_factor` | 1 | turn-rate command × this (after the limits) |
/// | `v_gain`, `omega_gain` | 1 | $K_v$, $K_\omega$ × this |
/// | `v_tau`, `omega_tau` | 1 | $\tau_v$, $\tau_\omega$ × this |
/// | `shift` | 0 | the range moves by an offset drawn uniformly in $\\{-s, …, s\\}$ vertices per run |
///
/// A command factor and a gain factor have the same effect on the response ($K u$); both exist
/// so a scenario can say which it means (a command scaled in software, as in the paper's
/// Sec. VI-C, or a physical loss of traction).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbancePatch {
    /// First vertex of the patch.
    pub from: usize,
    /// One past the last vertex; `None` = to the end of the course.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub to: Option<usize>,
    /// Factor on the applied speed command.
    #[serde(default = "one")]
    pub v_factor: f64,
    /// Factor on the applied turn-rate command.
    #[serde(default = "one")]
    pub omega_factor: f64,
    /// Factor on the speed gain $K_v$.
    #[serde(default = "one")]
    pub v_gain: f64,
    /// Factor on the yaw-rate gain $K_\omega$.
    #[serde(default = "one")]
    pub omega_gain: f64,
    /// Factor on the speed time constant $\tau_v$.
    #[serde(default = "one")]
    pub v_tau: f64,
    /// Factor on the yaw-rate time constant $\tau_\omega$.
    #[serde(default = "one")]
    pub omega_tau: f64,
    /// Largest shift of the range per run, vertices (0 = repeatable).
    #[serde(default)]
    pub shift: usize,
}

impl Default for DisturbancePatch {
    /// An open-ended patch from vertex 0 with every factor 1 (no effect).
    fn default() -> Self {
        Self {
            from: 0,
            to: None,
            v_factor: 1.0,
            omega_factor: 1.0,
            v_gain: 1.0,
            omega_gain: 1.0,
            v_tau: 1.0,
            omega_tau: 1.0,
            shift: 0,
        }
    }
}

impl From<Disturbance> for DisturbancePatch {
    /// The legacy single disturbance is one open-ended patch on the turn-rate command.
    fn from(d: Disturbance) -> Self {
        Self {
            from: d.from_vertex,
            omega_factor: d.omega_factor,
            ..Self::default()
        }
    }
}

/// Most patches a plant accepts ([`StepInfo::patches`](crate::StepInfo::patches) is a 64-bit
/// mask), counting the legacy `disturbance`.
pub const MAX_PATCHES: usize = 64;

/// Largest `shift` of a patch, vertices (a bound on unchecked input, far above any course).
pub const MAX_SHIFT: usize = 1_000_000;

/// Latest time of a scheduled event, s (about 11.6 days: a bound on unchecked input).
pub const MAX_EVENT_TIME_S: f64 = 1.0e6;

impl DisturbancePatch {
    /// Check the factors and the range; `index` names the entry in errors.
    ///
    /// # Errors
    /// [`SimError::InvalidEntry`] naming the first bad field.
    pub fn validate(&self, list: &'static str, index: usize) -> Result<(), SimError> {
        let bad = |field: &'static str, value: f64, reason: &'static str| SimError::InvalidEntry {
            list,
            index,
            field,
            value,
            reason,
        };
        for (field, value) in [
            ("v_factor", self.v_factor),
            ("omega_factor", self.omega_factor),
            ("v_gain", self.v_gain),
            ("omega_gain", self.omega_gain),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(bad(field, value, "must be finite and non-negative"));
            }
        }
        for (field, value) in [("v_tau", self.v_tau), ("omega_tau", self.omega_tau)] {
            if !(value.is_finite() && value > 0.0) {
                return Err(bad(field, value, "must be positive and finite"));
            }
        }
        if let Some(to) = self.to
            && to <= self.from
        {
            return Err(bad("to", to as f64, "must be greater than `from`"));
        }
        if self.shift > MAX_SHIFT {
            return Err(bad(
                "shift",
                self.shift as f64,
                "must be at most 1000000 vertices",
            ));
        }
        Ok(())
    }

    /// The vertex range of this patch moved by `offset` vertices (clamped at vertex 0; an
    /// open-ended patch ends at `usize::MAX`).
    pub fn range_shifted(&self, offset: i64) -> Range<usize> {
        let move_by = |v: usize| {
            let moved = v as i128 + i128::from(offset);
            moved.clamp(0, usize::MAX as i128) as usize
        };
        move_by(self.from)..self.to.map_or(usize::MAX, move_by)
    }
}

/// A sudden change of the operating configuration (a payload dropped or picked up): from the
/// control step nearest to the change time on, the plant behaves as `configuration`.
///
/// With `latest_s` unset the change happens at `at_s` every run (a scheduled fault); with it,
/// at a time drawn uniformly in [`at_s`, `latest_s`] for each run (a
/// non-repeatable change that a long-term memory must learn to reject). Times are rounded to
/// the nearest control period [`DT`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadChange {
    /// Time of the change (earliest time if `latest_s` is set), s since the reset.
    pub at_s: f64,
    /// Latest time of a random change, s; `None` = exactly at `at_s`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latest_s: Option<f64>,
    /// The configuration from the change on.
    pub configuration: Configuration,
}

impl PayloadChange {
    /// Check the times; `index` names the entry in errors.
    ///
    /// # Errors
    /// [`SimError::InvalidEntry`] naming the first bad field.
    pub fn validate(&self, index: usize) -> Result<(), SimError> {
        check_time("payload_changes", index, "at_s", self.at_s)?;
        if let Some(latest) = self.latest_s {
            check_time("payload_changes", index, "latest_s", latest)?;
            if latest < self.at_s {
                return Err(SimError::InvalidEntry {
                    list: "payload_changes",
                    index,
                    field: "latest_s",
                    value: latest,
                    reason: "must not be earlier than `at_s`",
                });
            }
        }
        Ok(())
    }

    /// The control step at which the change takes effect, drawing the time from `rng` when it
    /// is random.
    pub(crate) fn draw_step(&self, rng: &mut StdRng) -> u64 {
        let t = match self.latest_s {
            Some(latest) if latest > self.at_s => rng.random_range(self.at_s..=latest),
            _ => self.at_s,
        };
        seconds_to_steps(t)
    }
}

/// Check a scheduled time: finite, non-negative, at most [`MAX_EVENT_TIME_S`].
pub(crate) fn check_time(
    list: &'static str,
    index: usize,
    field: &'static str,
    value: f64,
) -> Result<(), SimError> {
    if value.is_finite() && (0.0..=MAX_EVENT_TIME_S).contains(&value) {
        Ok(())
    } else {
        Err(SimError::InvalidEntry {
            list,
            index,
            field,
            value,
            reason: "must be a time in [0, 1e6] s",
        })
    }
}

/// A time in seconds as a number of control periods (nearest; `as` saturates, so an
/// unvalidated time cannot overflow: NaN gives 0, +∞ gives `u64::MAX`).
pub(crate) fn seconds_to_steps(t: f64) -> u64 {
    (t / DT).round() as u64
}

/// Seed of the random stream of event `index` of kind `kind` (0 = patches, 1 = payload changes,
/// 2 = faults) for a plant seeded with `seed`: SplitMix64 of both, salted so that it never
/// coincides with the noise stream's seed or with [`run_seed`] of the same numbers.
pub fn event_seed(seed: u64, kind: u64, index: usize) -> u64 {
    const SALT: u64 = 0x5EED_FA17_D157_0000;
    run_seed(
        run_seed(seed ^ SALT, kind as u32) ^ SALT.rotate_left(17),
        index as u32,
    )
}

/// The per-run offset of a patch with the given largest shift, from its own stream.
pub(crate) fn draw_offset(shift: usize, rng: &mut StdRng) -> i64 {
    if shift == 0 {
        0
    } else {
        let s = shift as i64;
        rng.random_range(-s..=s)
    }
}

/// The stream of one event.
pub(crate) fn event_rng(seed: u64, kind: u64, index: usize) -> StdRng {
    StdRng::seed_from_u64(event_seed(seed, kind, index))
}
