//! Which robot the plant is: the paper's Clearpath Grizzly (default) or a Clearpath Warthog
//! identified from the real DRIVE logs (`docs/warthog.md` has the procedure and the numbers).
//!
//! The robot decides the actuator parameters on each terrain. The Grizzly's are
//! [`PlantConfig::nominal`](crate::PlantConfig::nominal) × the terrain factors of the crate's
//! parameter table; the Warthog's are its own identified table per terrain ([`WARTHOG`]), since
//! the DRIVE data measured every terrain directly rather than relative to concrete. The
//! operating [`Configuration`] acts on either robot the same way (load factors on the gains and
//! time constants, steer factor on the turn-rate command); for the Warthog these are
//! extrapolations (DRIVE has no loaded runs). Choosing the Warthog changes only the
//! parameters; [`PlantConfig::warthog`](crate::PlantConfig::warthog) also sets its command
//! limits and gyro noise.
//!
//! In a scenario: `[plant] robot = "warthog"` (and, for the limits and gyro noise, the values of
//! [`WARTHOG_LIMITS`] and [`WARTHOG_TURN_RATE_NOISE`]).

use crate::error::SimError;
use crate::identify::{FirstOrderFit, fit_first_order};
use crate::params::{ActuatorLimits, Configuration, DriveParams, LOADED, Terrain};

/// The robot being simulated.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Robot {
    /// The 900 kg Clearpath Grizzly of the paper (parameters: the crate docs' table).
    #[default]
    Grizzly,
    /// The 470 kg Clearpath Warthog, identified from the DRIVE logs ([`WARTHOG`]).
    Warthog,
}

impl Robot {
    /// Whether this is the Grizzly (the default robot).
    pub fn is_grizzly(&self) -> bool {
        *self == Robot::Grizzly
    }

    /// Lower-case name (`grizzly`, `warthog`).
    pub fn name(self) -> &'static str {
        match self {
            Robot::Grizzly => "grizzly",
            Robot::Warthog => "warthog",
        }
    }

    /// The true actuator parameters of this robot in `configuration` on `terrain`, at zero
    /// speed (the turn-rate command factor is not folded in, as in
    /// [`Configuration::params_from`]). `nominal` is the Grizzly's own parameters; the Warthog
    /// does not use it.
    pub fn params(
        self,
        configuration: Configuration,
        nominal: &DriveParams,
        terrain: Terrain,
    ) -> DriveParams {
        match self {
            Robot::Grizzly => configuration.params_from(nominal, terrain),
            Robot::Warthog => {
                let mut p = warthog_params(terrain);
                if configuration.is_loaded() {
                    p.v_gain *= LOADED.v_gain;
                    p.v_tau *= LOADED.v_tau;
                    p.omega_gain *= LOADED.omega_gain;
                    p.omega_tau *= LOADED.omega_tau;
                }
                p
            }
        }
    }
}

/// One row of the Warthog's table: the terrain of the DRIVE file and the parameters identified
/// from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WarthogEntry {
    /// Terrain (`concrete` stands for the asphalt file).
    pub terrain: Terrain,
    /// Identified parameters ($K_\omega$ at zero speed; noise at 2 m/s).
    pub params: DriveParams,
}

/// The Warthog's parameters per terrain, identified from the DRIVE logs by
/// `cargo run --release -p fastslow-sim --example identify_warthog` (procedure and raw fits in
/// `docs/warthog.md`). Gravel has no DRIVE file: [`warthog_params`] uses the grass row for it.
pub const WARTHOG: [WarthogEntry; 4] = [
    WarthogEntry {
        terrain: Terrain::Concrete,
        params: DriveParams {
            v_gain: 1.170,
            v_tau: 0.437,
            omega_gain: 0.481,
            omega_tau: 3.334,
            sigma_v: 0.08,
            sigma_omega: 0.36,
        },
    },
    WarthogEntry {
        terrain: Terrain::Grass,
        params: DriveParams {
            v_gain: 0.962,
            v_tau: 0.402,
            omega_gain: 0.421,
            omega_tau: 1.288,
            sigma_v: 0.08,
            sigma_omega: 0.37,
        },
    },
    WarthogEntry {
        terrain: Terrain::Ice,
        params: DriveParams {
            v_gain: 0.474,
            v_tau: 0.974,
            omega_gain: 0.577,
            omega_tau: 3.902,
            sigma_v: 0.08,
            sigma_omega: 0.45,
        },
    },
    WarthogEntry {
        terrain: Terrain::Sand,
        params: DriveParams {
            v_gain: 0.601,
            v_tau: 0.415,
            omega_gain: 0.426,
            omega_tau: 1.490,
            sigma_v: 0.08,
            sigma_omega: 1.22,
        },
    },
];

/// Command limits of the simulated Warthog: the largest commands in the DRIVE files it drove
/// (|v_cmd| up to 4.9 m/s, |ω_cmd| up to 3.9 rad/s on ice), with the Grizzly's rate limits
/// (DRIVE's commands are steps, so its logs do not show the drive's slew limits).
pub const WARTHOG_LIMITS: ActuatorLimits = ActuatorLimits {
    v_max: 5.0,
    omega_max: 4.0,
    v_rate_max: 2.5,
    omega_rate_max: 5.0,
};

/// Std of the Warthog's measured turn rate (IMU gyro at 20 Hz, from the asphalt and grass
/// logs), rad/s.
pub const WARTHOG_TURN_RATE_NOISE: f64 = 0.015;

/// The Warthog's parameters on `terrain` ([`WARTHOG`]; gravel, which DRIVE did not drive,
/// takes the grass row).
pub fn warthog_params(terrain: Terrain) -> DriveParams {
    let wanted = if terrain == Terrain::Gravel {
        Terrain::Grass
    } else {
        terrain
    };
    WARTHOG
        .iter()
        .find(|e| e.terrain == wanted)
        .map_or(WARTHOG[0].params, |e| e.params)
}

/// Sample period of the DRIVE logs, s.
pub const DRIVE_DT: f64 = 0.05;

/// Lag of the speed fit, samples (0.5 s): the DRIVE speed is lidar odometry held between its
/// 4–10 Hz updates, so one-step differences of it are mostly zeros and jumps.
pub const DRIVE_SPEED_LAG: usize = 10;

/// What [`identify_drive_log`] finds in one DRIVE file.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveLogFit {
    /// The file's `terrain` label (first data row).
    pub terrain: String,
    /// Yaw rate on the BLR regressors $[\omega^{cmd}_k, \omega_k]$, lag 1 at 0.05 s.
    pub omega: FirstOrderFit,
    /// Yaw rate at lag 2 (0.1 s, the simulator's period), for the process noise.
    pub omega_at_sim_period: FirstOrderFit,
    /// Speed at lag [`DRIVE_SPEED_LAG`].
    pub v: FirstOrderFit,
    /// Gyro noise: std of one-sample yaw-rate differences / √2, rad/s (an upper bound: it
    /// includes the process noise of 0.05 s).
    pub gyro_noise: f64,
    /// Mean |v| over the file, m/s.
    pub mean_speed: f64,
    /// Contiguous segments (`run`, and `segment` where present).
    pub segments: usize,
}

impl DriveLogFit {
    /// The simulator's parameters from this fit:
    /// - $K_\omega$ at zero speed: the fitted gain divided by $1 - c\\,\overline{|v|}$ (the
    ///   simulator's speed-dependent yaw-gain loss, [`crate::YAW_GAIN_LOSS_PER_SPEED`]), so the
    ///   simulated robot has the fitted gain at the log's mean speed;
    /// - $\tau_\omega$, $K_v$, $\tau_v$: as fitted;
    /// - $\sigma_\omega$ (at 2 m/s): the 0.1 s residual less the gyro's share,
    ///   $\sqrt{\max(0, s_r^2 - 2\sigma_g^2/0.1^2)}$, divided by the simulator's speed scale
    ///   $0.5 + 0.25\overline{|v|}$;
    /// - $\sigma_v$: not identifiable from a held speed signal; the Grizzly's 0.08 m/s².
    pub fn params(&self) -> DriveParams {
        let h = 2.0 * DRIVE_DT;
        let r = self.omega_at_sim_period.residual_std;
        let process = (r * r - 2.0 * self.gyro_noise.powi(2) / (h * h))
            .max(0.0)
            .sqrt();
        DriveParams {
            v_gain: self.v.gain,
            v_tau: self.v.tau,
            omega_gain: self.omega.gain
                / (1.0 - crate::YAW_GAIN_LOSS_PER_SPEED * self.mean_speed).max(0.5),
            omega_tau: self.omega.tau,
            sigma_v: DriveParams::NOMINAL.sigma_v,
            sigma_omega: process / DriveParams::noise_scale_at(self.mean_speed),
        }
    }
}

/// Identify one DRIVE file (its CSV text; see the dataset's README for the columns): split it
/// into contiguous segments, fit the yaw rate and the speed ([`fit_first_order`]) and estimate
/// the noise. Empty fields are missing values (skipped by the fits, counted in
/// [`FirstOrderFit::skipped`]).
///
/// # Errors
/// [`SimError::BadLog`] for a missing column or an unreadable number; [`SimError::Identification`]
/// as [`fit_first_order`].
pub fn identify_drive_log(text: &str) -> Result<DriveLogFit, SimError> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or(SimError::BadLog {
            line: 1,
            reason: "empty file".into(),
        })?
        .split(',')
        .map(str::trim)
        .collect();
    let column = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| SimError::BadLog {
                line: 1,
                reason: format!("no column {name:?}"),
            })
    };
    let (c_run, c_vc, c_wc, c_v, c_w, c_terrain) = (
        column("run")?,
        column("v_cmd")?,
        column("omega_cmd")?,
        column("v")?,
        column("omega")?,
        column("terrain")?,
    );
    let c_seg = column("segment").ok();
    let mut terrain = String::new();
    // Per segment: v_cmd, omega_cmd, v, omega.
    let mut segments: Vec<[Vec<f64>; 4]> = Vec::new();
    let mut key: Option<(String, String)> = None;
    for (i, line) in lines.enumerate() {
        let line_no = i + 2;
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != header.len() {
            return Err(SimError::BadLog {
                line: line_no,
                reason: format!("{} fields, header has {}", fields.len(), header.len()),
            });
        }
        let num = |c: usize| -> Result<f64, SimError> {
            let f = fields[c].trim();
            if f.is_empty() {
                return Ok(f64::NAN);
            }
            f.parse().map_err(|_| SimError::BadLog {
                line: line_no,
                reason: format!("{}: not a number: {f:?}", header[c]),
            })
        };
        if terrain.is_empty() {
            terrain = fields[c_terrain].trim().to_string();
        }
        let k = (
            fields[c_run].trim().to_string(),
            c_seg.map_or(String::new(), |c| fields[c].trim().to_string()),
        );
        if key.as_ref() != Some(&k) {
            segments.push(Default::default());
            key = Some(k);
        }
        let seg = segments.last_mut().expect("pushed above");
        for (j, c) in [c_vc, c_wc, c_v, c_w].into_iter().enumerate() {
            seg[j].push(num(c)?);
        }
    }
    let pick = |u: usize, y: usize| -> Vec<(&[f64], &[f64])> {
        segments
            .iter()
            .map(|s| (s[u].as_slice(), s[y].as_slice()))
            .collect()
    };
    let omega_pairs = pick(1, 3);
    let omega = fit_first_order(&omega_pairs, DRIVE_DT, 1)?;
    let omega_at_sim_period = fit_first_order(&omega_pairs, DRIVE_DT, 2)?;
    let v = fit_first_order(&pick(0, 2), DRIVE_DT, DRIVE_SPEED_LAG)?;
    let (mut sd, mut nd, mut sv, mut nv) = (0.0, 0usize, 0.0, 0usize);
    for s in &segments {
        for w in s[3].windows(2) {
            let d = w[1] - w[0];
            if d.is_finite() {
                sd += d * d;
                nd += 1;
            }
        }
        for &x in &s[2] {
            if x.is_finite() {
                sv += x.abs();
                nv += 1;
            }
        }
    }
    Ok(DriveLogFit {
        terrain,
        omega,
        omega_at_sim_period,
        v,
        gyro_noise: (sd / nd.max(1) as f64 / 2.0).sqrt(),
        mean_speed: sv / nv.max(1) as f64,
        segments: segments.len(),
    })
}
