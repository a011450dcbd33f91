//! The true actuator parameters: operating configuration × terrain, the actuator limits, and the
//! noise levels. The numbers and the reasoning behind each are in the [crate docs](crate).

use std::fmt;
use std::str::FromStr;

use fastslow_dynamics::{ActuatorModel, ActuatorWeights, DT, RobotModel, first_order_weights};
use nalgebra::{Matrix2, Vector2};

use crate::error::SimError;

/// Surface under the robot. Changes the actuator gains and time constants and the process noise.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Terrain {
    /// Smooth, high friction: the reference surface of the nominal parameters.
    Concrete,
    /// Loose gravel: yaw slip and bumps.
    Gravel,
    /// Soft sand: sinkage and bulldozing, slow and lossy.
    Sand,
    /// Grass: moderate slip.
    Grass,
    /// Ice: very low friction, large yaw slip, smooth.
    Ice,
}

impl Terrain {
    /// All terrains.
    pub const ALL: [Terrain; 5] = [
        Terrain::Concrete,
        Terrain::Gravel,
        Terrain::Sand,
        Terrain::Grass,
        Terrain::Ice,
    ];

    /// Lower-case name (`concrete`, `gravel`, `sand`, `grass`, `ice`).
    pub fn name(self) -> &'static str {
        match self {
            Terrain::Concrete => "concrete",
            Terrain::Gravel => "gravel",
            Terrain::Sand => "sand",
            Terrain::Grass => "grass",
            Terrain::Ice => "ice",
        }
    }

    /// Multipliers of the terrain on the nominal parameters, and its noise levels.
    pub fn factors(self) -> TerrainFactors {
        let f = |v_gain, v_tau, omega_gain, omega_tau, sigma_v, sigma_omega| TerrainFactors {
            v_gain,
            v_tau,
            omega_gain,
            omega_tau,
            sigma_v,
            sigma_omega,
        };
        match self {
            Terrain::Concrete => f(1.00, 1.00, 1.00, 1.00, 0.08, 0.10),
            Terrain::Gravel => f(0.95, 1.15, 0.80, 1.30, 0.25, 0.35),
            Terrain::Sand => f(0.90, 1.40, 0.65, 1.60, 0.20, 0.30),
            Terrain::Grass => f(0.95, 1.10, 0.75, 1.20, 0.15, 0.20),
            Terrain::Ice => f(0.85, 1.20, 0.50, 1.00, 0.10, 0.12),
        }
    }
}

impl fmt::Display for Terrain {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Terrain {
    type Err = SimError;

    /// Case-insensitive name; `asphalt` is accepted as concrete.
    fn from_str(s: &str) -> Result<Self, SimError> {
        match s.trim().to_ascii_lowercase().as_str() {
            "concrete" | "asphalt" => Ok(Terrain::Concrete),
            "gravel" => Ok(Terrain::Gravel),
            "sand" => Ok(Terrain::Sand),
            "grass" => Ok(Terrain::Grass),
            "ice" => Ok(Terrain::Ice),
            _ => Err(SimError::UnknownTerrain(s.to_string())),
        }
    }
}

/// How a terrain scales the nominal actuator parameters, and its process-noise levels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerrainFactors {
    /// Multiplier on the speed gain $K_v$.
    pub v_gain: f64,
    /// Multiplier on the speed time constant $\tau_v$.
    pub v_tau: f64,
    /// Multiplier on the yaw-rate gain $K_\omega$.
    pub omega_gain: f64,
    /// Multiplier on the yaw-rate time constant $\tau_\omega$.
    pub omega_tau: f64,
    /// Process-noise standard deviation of the speed rate at 2 m/s, m/s².
    pub sigma_v: f64,
    /// Process-noise standard deviation of the yaw-rate rate at 2 m/s, rad/s².
    pub sigma_omega: f64,
}

/// Operating configuration of the robot (paper Fig. 4). The controller never sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Configuration {
    /// No modification.
    #[default]
    Nominal,
    /// Six gravel bags in the rear: heavier, slower response.
    Loaded,
    /// Turn-rate commands × 0.7.
    Understeer,
    /// Turn-rate commands × 1.2.
    Oversteer,
    /// Loaded and turn-rate commands × 0.7.
    LoadedUndersteer,
    /// Loaded and turn-rate commands × 1.2.
    LoadedOversteer,
}

impl Configuration {
    /// All six configurations.
    pub const ALL: [Configuration; 6] = [
        Configuration::Nominal,
        Configuration::Loaded,
        Configuration::Understeer,
        Configuration::Oversteer,
        Configuration::LoadedUndersteer,
        Configuration::LoadedOversteer,
    ];

    /// Multiplier of the turn-rate command applied between the controller and the robot.
    pub const UNDERSTEER_FACTOR: f64 = 0.7;
    /// Multiplier of the turn-rate command applied between the controller and the robot.
    pub const OVERSTEER_FACTOR: f64 = 1.2;

    /// Canonical name: `nominal`, `loaded`, `understeer`, `oversteer`, `loaded-understeer`,
    /// `loaded-oversteer`.
    pub fn name(self) -> &'static str {
        match self {
            Configuration::Nominal => "nominal",
            Configuration::Loaded => "loaded",
            Configuration::Understeer => "understeer",
            Configuration::Oversteer => "oversteer",
            Configuration::LoadedUndersteer => "loaded-understeer",
            Configuration::LoadedOversteer => "loaded-oversteer",
        }
    }

    /// Whether the six gravel bags are on board.
    pub fn is_loaded(self) -> bool {
        matches!(
            self,
            Configuration::Loaded
                | Configuration::LoadedUndersteer
                | Configuration::LoadedOversteer
        )
    }

    /// The factor on turn-rate commands (0.7 under-, 1.2 oversteer, else 1).
    pub fn steer_factor(self) -> f64 {
        match self {
            Configuration::Understeer | Configuration::LoadedUndersteer => Self::UNDERSTEER_FACTOR,
            Configuration::Oversteer | Configuration::LoadedOversteer => Self::OVERSTEER_FACTOR,
            _ => 1.0,
        }
    }

    /// The true actuator parameters in this configuration on `terrain`, at zero speed (the
    /// speed-dependent yaw gain loss is applied by [`DriveParams::omega_gain_at`]). The
    /// turn-rate command factor is **not** folded in: see [`Configuration::steer_factor`].
    pub fn params(self, terrain: Terrain) -> DriveParams {
        self.params_from(&DriveParams::NOMINAL, terrain)
    }

    /// As [`Configuration::params`], for a robot whose nominal parameters (on concrete, unloaded)
    /// are `nominal` instead of [`DriveParams::NOMINAL`]: the load and terrain factors multiply
    /// its gains and time constants; the process noise is the terrain's.
    pub fn params_from(self, nominal: &DriveParams, terrain: Terrain) -> DriveParams {
        let n = *nominal;
        let t = terrain.factors();
        let (lg_v, lt_v, lg_w, lt_w) = if self.is_loaded() {
            (
                LOADED.v_gain,
                LOADED.v_tau,
                LOADED.omega_gain,
                LOADED.omega_tau,
            )
        } else {
            (1.0, 1.0, 1.0, 1.0)
        };
        DriveParams {
            v_gain: n.v_gain * t.v_gain * lg_v,
            v_tau: n.v_tau * t.v_tau * lt_v,
            omega_gain: n.omega_gain * t.omega_gain * lg_w,
            omega_tau: n.omega_tau * t.omega_tau * lt_w,
            sigma_v: t.sigma_v,
            sigma_omega: t.sigma_omega,
        }
    }
}

impl fmt::Display for Configuration {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Configuration {
    type Err = SimError;

    /// Case-insensitive; `-`, `_`, spaces and `&` between the words are equivalent, so
    /// `loaded-understeer`, `Loaded_Understeer` and `Loaded & Understeer` all parse.
    fn from_str(s: &str) -> Result<Self, SimError> {
        let words: Vec<String> = s
            .split(|c: char| c == '-' || c == '_' || c == '&' || c.is_whitespace())
            .filter(|w| !w.is_empty())
            .map(|w| w.to_ascii_lowercase())
            .collect();
        let words: Vec<&str> = words.iter().map(String::as_str).collect();
        match words.as_slice() {
            ["nominal"] => Ok(Configuration::Nominal),
            ["loaded"] => Ok(Configuration::Loaded),
            ["understeer"] => Ok(Configuration::Understeer),
            ["oversteer"] => Ok(Configuration::Oversteer),
            ["loaded", "understeer"] => Ok(Configuration::LoadedUndersteer),
            ["loaded", "oversteer"] => Ok(Configuration::LoadedOversteer),
            _ => Err(SimError::UnknownConfiguration(s.to_string())),
        }
    }
}

impl serde::Serialize for Configuration {
    /// As its canonical [`name`](Configuration::name).
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for Configuration {
    /// From any spelling [`FromStr`] accepts.
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

/// Multipliers of the load (six gravel bags, about 150 kg at the rear) on the nominal parameters.
pub const LOADED: TerrainFactors = TerrainFactors {
    v_gain: 0.97,
    v_tau: 1.30,
    omega_gain: 0.85,
    omega_tau: 1.60,
    sigma_v: 0.0,
    sigma_omega: 0.0,
};

/// Fractional yaw-rate gain lost per m/s of forward speed (skid-steer yaw slip grows with
/// lateral acceleration): $K_\omega(v) = K_\omega (1 - c|v|)$, $c$ = this.
pub const YAW_GAIN_LOSS_PER_SPEED: f64 = 0.04;

/// First-order actuator parameters: $\dot y = (K u - y)/\tau$ for $y \in \\{v, \omega\\}$.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveParams {
    /// Speed gain $K_v$.
    pub v_gain: f64,
    /// Speed time constant $\tau_v$, s.
    pub v_tau: f64,
    /// Yaw-rate gain $K_\omega$ at zero speed.
    pub omega_gain: f64,
    /// Yaw-rate time constant $\tau_\omega$, s.
    pub omega_tau: f64,
    /// Process-noise std of the speed rate at 2 m/s, m/s².
    pub sigma_v: f64,
    /// Process-noise std of the yaw-rate rate at 2 m/s, rad/s².
    pub sigma_omega: f64,
}

impl DriveParams {
    /// Nominal configuration on concrete.
    pub const NOMINAL: DriveParams = DriveParams {
        v_gain: 0.98,
        v_tau: 0.50,
        omega_gain: 0.85,
        omega_tau: 0.30,
        sigma_v: 0.08,
        sigma_omega: 0.10,
    };

    /// Yaw-rate gain at forward speed `v`: $K_\omega (1 - c|v|)$ (never below half of it).
    pub fn omega_gain_at(&self, v: f64) -> f64 {
        self.omega_gain * (1.0 - YAW_GAIN_LOSS_PER_SPEED * v.abs()).max(0.5)
    }

    /// Process-noise scale at speed `v`: $0.5 + 0.25|v|$ (1 at 2 m/s; rougher ride when faster).
    pub fn noise_scale_at(v: f64) -> f64 {
        0.5 + 0.25 * v.abs()
    }

    /// The weights of eq. (31) that reproduce this plant's exact zero-order-hold discretisation
    /// at period `dt` and speed `v` (for the yaw gain): with $a = e^{-dt/\tau}$,
    /// $y_{k+1} = a y_k + (1-a) K u_k$, i.e. $\mathbf w = [(1-a)K/dt,\\; -(1-a)/dt]$.
    /// The turn-rate command factor `steer` multiplies the yaw input weight.
    pub fn discrete_weights(&self, dt: f64, v: f64, steer: f64) -> ActuatorWeights {
        let zoh = |gain: f64, tau: f64| {
            let one_minus_a = 1.0 - (-dt / tau).exp();
            Vector2::new(one_minus_a * gain / dt, -one_minus_a / dt)
        };
        ActuatorWeights {
            v: zoh(self.v_gain, self.v_tau),
            omega: zoh(self.omega_gain_at(v) * steer, self.omega_tau),
        }
    }

    /// This plant as the continuous first-order lags of eq. (31) ($K$, $\tau$ of each
    /// actuator, the yaw gain at speed `v`), each weight vector with covariance `weight_var`·I,
    /// and the unscaled process-noise variances $\sigma_v^2$, $\sigma_\omega^2$: the "static"
    /// model of the controller's examples, tests and benches (`weight_var` = 1e-3 there).
    pub fn first_order_model(&self, v: f64, weight_var: f64) -> RobotModel {
        let w_cov = Matrix2::from_diagonal(&Vector2::new(weight_var, weight_var));
        RobotModel {
            v: ActuatorModel {
                w: first_order_weights(self.v_gain, self.v_tau),
                w_cov,
                noise_var: self.sigma_v * self.sigma_v,
            },
            omega: ActuatorModel {
                w: first_order_weights(self.omega_gain_at(v), self.omega_tau),
                w_cov,
                noise_var: self.sigma_omega * self.sigma_omega,
            },
        }
    }

    /// A certain (zero weight covariance) [`RobotModel`] of this plant at speed `v`, with the
    /// process-noise variance at that speed: a convenient "oracle" or nominal prior for tests.
    pub fn robot_model(&self, v: f64, steer: f64) -> RobotModel {
        let w = self.discrete_weights(DT, v, steer);
        let s = Self::noise_scale_at(v);
        RobotModel {
            v: ActuatorModel::certain(w.v, (s * self.sigma_v).powi(2)),
            omega: ActuatorModel::certain(w.omega, (s * self.sigma_omega).powi(2)),
        }
    }
}

/// Limits of the robot's command interface, enforced by the plant on every command.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorLimits {
    /// $|v^{cmd}| \le$ this, m/s.
    pub v_max: f64,
    /// $|\omega^{cmd}| \le$ this, rad/s.
    pub omega_max: f64,
    /// $|v^{cmd}\_k - v^{cmd}\_{k-1}| / dt \le$ this, m/s².
    pub v_rate_max: f64,
    /// $|\omega^{cmd}\_k - \omega^{cmd}\_{k-1}| / dt \le$ this, rad/s².
    pub omega_rate_max: f64,
}

impl Default for ActuatorLimits {
    /// 3 m/s, 1.5 rad/s, 2.5 m/s², 5 rad/s² (see the crate docs).
    fn default() -> Self {
        Self {
            v_max: 3.0,
            omega_max: 1.5,
            v_rate_max: 2.5,
            omega_rate_max: 5.0,
        }
    }
}

impl ActuatorLimits {
    /// Check every limit is positive and finite.
    ///
    /// # Errors
    /// [`SimError::InvalidSetting`] naming the first bad limit.
    pub fn validate(&self) -> Result<(), SimError> {
        for (name, value) in [
            ("limits.v_max", self.v_max),
            ("limits.omega_max", self.omega_max),
            ("limits.v_rate_max", self.v_rate_max),
            ("limits.omega_rate_max", self.omega_rate_max),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(SimError::InvalidSetting {
                    name,
                    value,
                    reason: "limits must be positive and finite",
                });
            }
        }
        Ok(())
    }

    /// Clamp `cmd` to the magnitude limits and to the rate limits relative to `previous`
    /// (the previously applied command), rate limit first.
    pub fn apply(&self, cmd: Vector2<f64>, previous: Vector2<f64>, dt: f64) -> Vector2<f64> {
        let clamp = |x: f64, prev: f64, rate: f64, max: f64| {
            x.clamp(prev - rate * dt, prev + rate * dt).clamp(-max, max)
        };
        Vector2::new(
            clamp(cmd[0], previous[0], self.v_rate_max, self.v_max),
            clamp(cmd[1], previous[1], self.omega_rate_max, self.omega_max),
        )
    }
}

/// Standard deviations of the measurement noise (a stereo visual teach-and-repeat system for
/// the pose, wheel odometry and a gyro for the rates).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasurementNoise {
    /// Stationary std of each position coordinate, m.
    pub position: f64,
    /// Stationary std of the heading, rad.
    pub heading: f64,
    /// Correlation time of the pose error (first-order Gauss–Markov), s.
    pub pose_correlation_time: f64,
    /// White-noise std of the measured speed, m/s.
    pub speed: f64,
    /// White-noise std of the measured turn rate, rad/s.
    pub turn_rate: f64,
}

impl Default for MeasurementNoise {
    /// 3 cm, 0.5° (0.0087 rad), 1 s, 0.01 m/s, 0.005 rad/s.
    fn default() -> Self {
        Self {
            position: 0.03,
            heading: 0.5_f64.to_radians(),
            pose_correlation_time: 1.0,
            speed: 0.01,
            turn_rate: 0.005,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn configuration_names_round_trip() {
        for c in Configuration::ALL {
            assert_eq!(c.name().parse::<Configuration>().unwrap(), c);
            assert_eq!(c.to_string(), c.name());
        }
        assert_eq!(
            "Loaded & Understeer".parse::<Configuration>().unwrap(),
            Configuration::LoadedUndersteer
        );
        assert_eq!(
            "LOADED_oversteer".parse::<Configuration>().unwrap(),
            Configuration::LoadedOversteer
        );
        assert!(matches!(
            "understeer-loaded".parse::<Configuration>(),
            Err(SimError::UnknownConfiguration(_))
        ));
        for t in Terrain::ALL {
            assert_eq!(t.name().parse::<Terrain>().unwrap(), t);
        }
        assert!("mud".parse::<Terrain>().is_err());
    }

    /// The parameters stay physical: time constants 0.2–2 s (the Warthog data's range), gains
    /// in (0, 1], loaded is slower with less yaw gain than unloaded on every terrain.
    #[test]
    fn parameters_are_physical() {
        for c in Configuration::ALL {
            for t in Terrain::ALL {
                let p = c.params(t);
                assert!((0.2..=2.0).contains(&p.v_tau) && (0.2..=2.0).contains(&p.omega_tau));
                assert!(p.v_gain > 0.5 && p.v_gain <= 1.0);
                assert!(p.omega_gain > 0.3 && p.omega_gain <= 1.0);
                if c.is_loaded() {
                    let u = Configuration::Nominal.params(t);
                    assert!(p.omega_tau > u.omega_tau && p.omega_gain < u.omega_gain);
                    assert!(p.v_tau > u.v_tau);
                }
            }
        }
    }

    /// The ZOH weights reproduce the exact lag: stepping eq. (31) with them matches
    /// $y_{k+1} = a y_k + (1-a) K u$.
    #[test]
    fn discrete_weights_match_zoh() {
        let p = Configuration::Loaded.params(Terrain::Sand);
        let w = p.discrete_weights(DT, 1.5, 1.2);
        let (u, y) = (0.8, 0.3);
        let a = (-DT / p.omega_tau).exp();
        let exact = a * y + (1.0 - a) * p.omega_gain_at(1.5) * 1.2 * u;
        let model = y + DT * (w.omega[0] * u + w.omega[1] * y);
        assert!((exact - model).abs() < 1e-14);
    }

    #[test]
    fn limits_clamp_magnitude_and_rate() {
        let l = ActuatorLimits::default();
        let out = l.apply(Vector2::new(10.0, -10.0), Vector2::new(2.9, -1.0), DT);
        assert_eq!(out, Vector2::new(3.0, -1.5));
        let out = l.apply(Vector2::new(2.0, 1.0), Vector2::new(0.0, 0.0), DT);
        assert!((out[0] - 0.25).abs() < 1e-15 && (out[1] - 0.5).abs() < 1e-15);
        assert!(ActuatorLimits { v_max: -1.0, ..l }.validate().is_err());
    }
}
