//! A baseline path follower (pure pursuit with a speed set-point) that uses only measurements,
//! so data can be collected and the plant checked before any MPC exists.
//!
//! Each call: project the measured position onto the path near the follower's own forward-only
//! progress; aim at the path point a look-ahead distance $L = L_0 + T_L |v|$ further on; the
//! pure-pursuit curvature to that point is $\kappa = 2 y_b / (x_b^2 + y_b^2)$ in the body frame.
//! The speed command is the set-point, reduced so that the lateral acceleration on the sharpest
//! curvature within the next $2L$ stays below `lateral_accel`, and the turn-rate command is
//! $(\kappa \max(v, 0.3) + k_I I) / \hat K_\omega$, with $I$ a leaky integral of the contouring
//! error and $\hat K_\omega$ an online normalised-LMS estimate of the yaw-rate gain (measured
//! turn rate against the commands passed through a 0.4 s lag), so the follower stays on the path
//! in every configuration without knowing it. Varying path curvature makes
//! the turn-rate commands vary, which is what the learning experiments need.

use fastslow_dynamics::{DT, Input, Path, State};
use nalgebra::Vector2;

use crate::error::SimError;
use crate::params::ActuatorLimits;

/// Pure-pursuit follower with a speed set-point.
#[derive(Debug, Clone, PartialEq)]
pub struct PurePursuit {
    /// Speed set-point, m/s.
    pub speed: f64,
    /// Minimum look-ahead $L_0$, m.
    pub lookahead_min: f64,
    /// Look-ahead time $T_L$, s.
    pub lookahead_time: f64,
    /// Lateral acceleration allowed in curves, m/s².
    pub lateral_accel: f64,
    /// Initial estimate of the steady-state yaw-rate gain $\hat K_\omega$ (divides the
    /// turn-rate command); adapted online unless `yaw_gain_rate` is 0.
    pub yaw_gain: f64,
    /// Adaptation rate of $\hat K_\omega$ per step (normalised LMS; 0 disables).
    pub yaw_gain_rate: f64,
    /// Integral gain on the contouring error, rad/s per m·s.
    pub integral_gain: f64,
    /// Time constant of the lag the yaw-gain adaptation assumes for the actuator, s.
    pub yaw_lag: f64,
    /// Feedback gain on the measured turn-rate error, (rad/s) per (rad/s): adds
    /// $k (\omega^{des} - \omega)$ to the turn-rate command, which speeds up a slow yaw
    /// response (0 = none, the default; 8 in [`PurePursuit::for_slow_yaw`]).
    pub yaw_rate_gain: f64,
    /// Command limits the follower respects.
    pub limits: ActuatorLimits,
    progress: f64,
    integral: f64,
    last: Input,
    gain: f64,
    filtered: f64,
}

impl PurePursuit {
    /// A follower at `speed` m/s with defaults: look-ahead 1.5 m + 0.6 s·|v|, 1.2 m/s² lateral
    /// acceleration, initial yaw gain 0.8 adapted at rate 0.02, integral gain 0.1, default
    /// limits.
    pub fn new(speed: f64) -> Self {
        Self {
            speed,
            lookahead_min: 1.5,
            lookahead_time: 0.6,
            lateral_accel: 1.2,
            yaw_gain: 0.8,
            yaw_gain_rate: 0.02,
            integral_gain: 0.1,
            yaw_lag: 0.4,
            yaw_rate_gain: 0.0,
            limits: ActuatorLimits::default(),
            progress: 0.0,
            integral: 0.0,
            last: Input::zeros(),
            gain: 0.8,
            filtered: 0.0,
        }
    }

    /// A follower for a robot with a slow, weak yaw response such as the simulated Warthog
    /// ([`crate::Robot::Warthog`]: $K_\omega$ 0.4–0.6, $\tau_\omega$ 1.3–3.9 s), within
    /// `limits` (e.g. [`crate::WARTHOG_LIMITS`]): initial yaw gain 0.45, adaptation lag 2 s and
    /// a turn-rate feedback gain of 8, the rest as [`PurePursuit::new`]. Without the feedback
    /// the pure-pursuit loop around a 3 s yaw lag oscillates and loses the path. On the
    /// simulated Warthog it follows every course at 1 m/s, `fig4` at 1.5 m/s and `offroad` at
    /// 2 m/s with an RMS lateral error below 0.2 m (tested); faster (the circle at 1.5 m/s, fig4
    /// at 2 m/s) some seeds lose the path.
    pub fn for_slow_yaw(speed: f64, limits: ActuatorLimits) -> Self {
        Self {
            yaw_gain: 0.45,
            gain: 0.45,
            yaw_lag: 2.0,
            yaw_rate_gain: 8.0,
            limits,
            ..Self::new(speed)
        }
    }

    /// Check the settings.
    ///
    /// # Errors
    /// [`SimError::InvalidSetting`] naming the first bad setting.
    pub fn validate(&self) -> Result<(), SimError> {
        self.limits.validate()?;
        for (name, value) in [
            ("follower.speed", self.speed),
            ("follower.lookahead_min", self.lookahead_min),
            ("follower.lateral_accel", self.lateral_accel),
            ("follower.yaw_gain", self.yaw_gain),
            ("follower.yaw_lag", self.yaw_lag),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(SimError::InvalidSetting {
                    name,
                    value,
                    reason: "must be positive and finite",
                });
            }
        }
        for (name, value) in [
            ("follower.lookahead_time", self.lookahead_time),
            ("follower.integral_gain", self.integral_gain),
            ("follower.yaw_gain_rate", self.yaw_gain_rate),
            ("follower.yaw_rate_gain", self.yaw_rate_gain),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(SimError::InvalidSetting {
                    name,
                    value,
                    reason: "must be non-negative and finite",
                });
            }
        }
        Ok(())
    }

    /// Forget the progress and the integral (call at the start of each run).
    pub fn reset(&mut self) {
        self.progress = 0.0;
        self.integral = 0.0;
        self.last = Input::zeros();
        self.gain = self.yaw_gain;
        self.filtered = 0.0;
    }

    /// The follower's own progress estimate along the path, m.
    pub fn progress(&self) -> f64 {
        self.progress
    }

    /// The command for measurement `meas` (call once per period [`DT`]); within the magnitude
    /// and rate limits of [`PurePursuit::limits`]. A measurement with a non-finite field (a
    /// `nan-measurement` fault) changes nothing: the previous command is sent again, so one bad
    /// measurement cannot poison the follower's progress, integral or gain estimate.
    pub fn command(&mut self, path: &Path, meas: &State) -> Input {
        if !meas.iter().all(|x| x.is_finite()) {
            return self.last;
        }
        let p = Vector2::new(meas[0], meas[1]);
        let (theta, v) = (meas[2], meas[3]);
        self.progress = path.project(&p, self.progress).max(self.progress);
        let lc = path.lag_contouring(&p, self.progress);
        let look = self.lookahead_min + self.lookahead_time * v.abs();
        let target = path.position(self.progress + look);
        let (s, c) = theta.sin_cos();
        let e = target - p;
        let (xb, yb) = (c * e.x + s * e.y, -s * e.x + c * e.y);
        let kappa = 2.0 * yb / (xb * xb + yb * yb).max(1e-6);

        let mut kmax: f64 = 0.0;
        let mut d = self.progress;
        while d <= self.progress + 2.0 * look {
            kmax = kmax.max(path.curvature(d).abs());
            d += path.mean_spacing();
        }
        let v_cmd = self
            .speed
            .min((self.lateral_accel / kmax.max(1e-6)).sqrt())
            .min(self.limits.v_max);

        // Yaw-gain adaptation: compare the measured turn rate with the previous commands passed
        // through a lag of `yaw_lag` (0.4 s, roughly the Grizzly's actuator), normalised LMS on
        // the ratio.
        self.filtered += DT / self.yaw_lag * (self.last[1] - self.filtered);
        let uf = self.filtered;
        if uf.abs() > 0.05 {
            let err = meas[4] - self.gain * uf;
            self.gain =
                (self.gain + self.yaw_gain_rate * err * uf / (uf * uf + 0.01)).clamp(0.2, 1.5);
        }

        // Leaky integral of −e_c (turn left when right of the path), bounded.
        self.integral = (0.995 * self.integral - DT * lc.e_c).clamp(-5.0, 5.0);
        let omega_des = kappa * v.max(0.3) + self.integral_gain * self.integral;
        let mut omega = omega_des / self.gain;
        if self.yaw_rate_gain > 0.0 {
            // Inner turn-rate loop (skipped at 0 so the default follower is bit-identical).
            omega += self.yaw_rate_gain * (omega_des - meas[4]);
        }
        // Respect the rate limits itself, so the logged command is the one applied.
        self.last = self.limits.apply(Input::new(v_cmd, omega), self.last, DT);
        self.last
    }
}
