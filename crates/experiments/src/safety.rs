//! Chance-constraint calibration (`reproduce safety`, issue #10 items 1 and 3): is the tube safe?
//!
//! A `safety` scenario (one whose `figures` name `"safety"`) drives the closed loop with a
//! contouring limit $e^c_{max}$ that binds and sweeps the quantile $r^c$ of the tightened
//! constraint (24),
//! $$\lvert \bar e^c_k \rvert \le e^c_{max} - r^c\,\sigma(e^c_k),$$
//! (and/or $r^\omega$ of the input constraint (26)) over the propagators. This module pools the
//! steps of every run and replicate of one (learner, propagator, setting) into one row of the
//! safety table ([`safety_rows`], [`safety_table`]), written as the experiment's `table.*` while
//! the per-run table moves to `runs.*` ([`write_safety_tables`]).
//!
//! # Violations and the nominal risk compared
//! A step violates when the **true** contouring error after it exceeds the limit,
//! $\lvert e^c_{k+1}\rvert > e^c_{max}$ (the plant's geometry, not the controller's noisy
//! measurement). `violation_rate` is the fraction of steps that violate, with a Wilson 95 % CI
//! (steps are not independent: the CI is a lower bound on the real uncertainty, and the
//! monotonicity check of [`monotonicity_breaks`] is therefore lenient, not strict).
//!
//! The nominal risk compared is the **one-sided** per-stage risk of (24),
//! $$\text{nominal\_risk} = 1 - \Phi(r^c),$$
//! against the **two-sided** empirical $\Pr(\lvert e^c\rvert > e^c_{max})$. Why: (24) is two
//! one-sided half-spaces, each tightened by $r^c\sigma$, and each has risk $1-\Phi(r^c)$ when
//! it is active under the Gaussian model. When the limit binds, it binds on one side (the mean is
//! pushed against the outer bound of a curve); the other side is $\approx 2e^c_{max}$ away,
//! many σ for every setting here, so the two-sided rate equals the active side's rate up to a
//! negligible term. $2(1-\Phi(r^c))$ (`nominal_risk_two_sided`, also in the table) would be the
//! bound only if both sides were active at once, which needs $e^c_{max} \lesssim r^c\sigma$,
//! i.e. an emptied band. Where the constraint is not active the true risk is below nominal, so
//! "empirical ≤ nominal" is the safe direction and the interesting failure is empirical >
//! nominal. `predicted_risk` is the model's own probability of the step's violation from the
//! logged one-step mean and σ,
//! $\Phi\big((-e^c_{max}-\hat e)/\sigma\big) + 1 - \Phi\big((e^c_{max}-\hat e)/\sigma\big)$
//! (an indicator when σ = 0), averaged over steps: what the controller believed, step by step.
//!
//! # Tube calibration
//! Per step the controller predicts the next contouring error $\hat e^c_{k+1}$ (the path error of
//! the plan's first mean state, `StepLog::ec_pred`) with the propagated σ of stage 1
//! (`StepLog::sigma_ec`). With the true error after the step, $z = (e^c_{k+1} - \hat
//! e^c_{k+1})/\sigma$ over the steps with σ > 0: a calibrated tube has `rms_z` ≈ 1 and
//! `z_coverage_95` ≈ 0.95 (σ below [`SIGMA_ZERO_M`] counts as 0). `rms_pred_error_m` is the RMS of the unscaled error over every step
//! with a prediction, `sigma_zero_steps` counts steps whose σ is 0 (e.g. `initial_cov_diag` = 0
//! and no model uncertainty on the first stage), which calibration cannot use.
//!
//! # Input constraint (26)
//! `omega_violations` counts steps whose true turn rate after the step exceeds the command limit,
//! $\lvert\omega_{k+1}\rvert > \omega_{max}$ (`controller.limits.omega_max`); the command itself
//! is always clamped to the limit, so the measurable exceedance is of the state, and the nominal
//! per-stage risk of (26) is `nominal_risk_omega` $= 1-\Phi(r^\omega)$.

use std::collections::BTreeMap;
use std::path::Path;

use fastslow_io::Table;

use crate::closed_loop::ClosedLoopUnit;
use crate::error::{ExperimentError, Result};
use crate::plot::{
    CalibrationData, CalibrationPoint, CalibrationSeries, FigureFiles, calibration_figure,
    risk_speed_figure,
};
use crate::scenario::{Scenario, UnitSpec};
use crate::stats::{normal_cdf, wilson_ci};

/// The name in a scenario's `figures` that makes it a safety scenario.
pub const SAFETY_FIGURE: &str = "safety";

/// Confidence level of the violation-rate intervals.
pub const CI_LEVEL: f64 = 0.95;

/// A predicted σ below this (m) counts as zero: with a zero initial covariance the propagators
/// return stage-1 σ of $e^c$ at round-off level (≈ 1e-15 m from `sigma-point`), which must not
/// be read as a (wildly over-confident) tube.
pub const SIGMA_ZERO_M: f64 = 1e-9;

/// $\lvert z\rvert$ within which 95 % of a standard normal lies.
const Z95: f64 = 1.959_963_984_540_054;

/// One row of the safety table: the pooled steps of one (learner, propagator, setting).
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyRow {
    /// Learner name.
    pub learner: String,
    /// Propagator name.
    pub propagator: String,
    /// The setting's label (its swept values).
    pub setting: String,
    /// The swept values other than the quantiles `controller.r_c` and `controller.r_omega`
    /// (empty when only a quantile is swept): rows with the same `others` form one line.
    pub others: String,
    /// Contouring quantile $r^c$ of (24).
    pub r_c: f64,
    /// Turn-rate quantile $r^\omega$ of (26).
    pub r_omega: f64,
    /// Contouring limit (m).
    pub e_c_max: f64,
    /// Turn-rate command limit (rad/s).
    pub omega_max: f64,
    /// Runs pooled (over replicates).
    pub runs: usize,
    /// Steps pooled.
    pub steps: usize,
    /// Steps with true $\lvert e^c\rvert > e^c_{max}$.
    pub violations: usize,
    /// `violations / steps`.
    pub violation_rate: f64,
    /// Wilson 95 % lower limit of the violation rate.
    pub violation_ci_low: f64,
    /// Wilson 95 % upper limit.
    pub violation_ci_high: f64,
    /// $1 - \Phi(r^c)$: the one-sided per-stage risk of (24) (see the [module docs](self)).
    pub nominal_risk: f64,
    /// $2(1 - \Phi(r^c))$.
    pub nominal_risk_two_sided: f64,
    /// Mean over steps of the model's own one-step violation probability.
    pub predicted_risk: f64,
    /// RMS true lateral error over the pooled steps (m).
    pub rms_lateral_m: f64,
    /// Mean true speed (m/s).
    pub mean_speed_mps: f64,
    /// Steps whose plan used contouring slack.
    pub slack_steps: usize,
    /// Steps on the fallback plan.
    pub fallbacks: usize,
    /// Steps with true $\lvert\omega\rvert > \omega_{max}$.
    pub omega_violations: usize,
    /// `omega_violations / steps` (NaN for records without the true turn rate).
    pub omega_violation_rate: f64,
    /// $1 - \Phi(r^\omega)$.
    pub nominal_risk_omega: f64,
    /// Steps with a prediction and σ ≥ [`SIGMA_ZERO_M`] (used by `rms_z`, `z_coverage_95`).
    pub calib_steps: usize,
    /// Steps with a prediction and σ < [`SIGMA_ZERO_M`].
    pub sigma_zero_steps: usize,
    /// Mean predicted one-step σ of $e^c$ (m) over the steps with a prediction.
    pub sigma_ec_mean: f64,
    /// RMS of the one-step prediction error of $e^c$ (m).
    pub rms_pred_error_m: f64,
    /// RMS of $z$ (1 when calibrated; NaN without usable steps).
    pub rms_z: f64,
    /// Fraction of usable steps with $\lvert z\rvert \le 1.96$ (0.95 when calibrated).
    pub z_coverage_95: f64,
}

fn bad(message: String) -> ExperimentError {
    ExperimentError::FigureData {
        figure: SAFETY_FIGURE.into(),
        message,
    }
}

/// Whether `scenario` asks for the safety table and figures.
pub fn is_safety(scenario: &Scenario) -> bool {
    scenario.figure_names().iter().any(|f| f == SAFETY_FIGURE)
}

/// The model's probability that $\lvert e\rvert > e_{max}$ for $e \sim N(\mu, \sigma^2)$
/// (an indicator for σ < [`SIGMA_ZERO_M`]).
pub fn two_sided_risk(mu: f64, sigma: f64, e_max: f64) -> f64 {
    if sigma >= SIGMA_ZERO_M {
        normal_cdf((-e_max - mu) / sigma) + 1.0 - normal_cdf((e_max - mu) / sigma)
    } else if mu.abs() > e_max {
        1.0
    } else {
        0.0
    }
}

#[derive(Default)]
struct Acc {
    runs: usize,
    steps: usize,
    violations: usize,
    sum_sq: f64,
    sum_speed: f64,
    slack_steps: usize,
    fallbacks: usize,
    omega_steps: usize,
    omega_violations: usize,
    risk_sum: f64,
    risk_n: usize,
    pred_n: usize,
    pred_sq: f64,
    sigma_sum: f64,
    sigma_zero: usize,
    z_n: usize,
    z_sq: f64,
    z_in: usize,
}

/// The safety table's rows: one per (learner, propagator, setting) of `units`, in the order
/// first seen, pooling every run and replicate.
///
/// # Errors
/// [`ExperimentError::FigureData`] (figure `safety`) for a run whose per-step vectors disagree
/// in length or are not finite (as [`crate::closed_loop::ClosedLoopRun::check`]), or whose
/// step log has a different length than its steps.
pub fn safety_rows(
    scenario: &Scenario,
    units: &[(UnitSpec, ClosedLoopUnit)],
) -> Result<Vec<SafetyRow>> {
    let mut order: Vec<(String, String, usize)> = Vec::new();
    let mut acc: BTreeMap<(String, String, usize), Acc> = BTreeMap::new();
    for (spec, unit) in units {
        let key = (unit.learner.clone(), unit.propagator.clone(), spec.setting);
        let c = &scenario.setting(spec).controller;
        let (e_max, w_max) = (c.e_c_max, c.limits.omega_max);
        if !acc.contains_key(&key) {
            order.push(key.clone());
        }
        let a = acc.entry(key).or_default();
        for r in &unit.runs {
            r.check()?;
            let n = r.vertex.len();
            let l = &r.steps;
            let logged = |name: &str, len: usize| -> Result<bool> {
                match len {
                    0 => Ok(false),
                    m if m == n => Ok(true),
                    m => Err(bad(format!(
                        "run {}: step log `{name}` has {m} entries, the run {n} steps",
                        r.run
                    ))),
                }
            };
            let has_pred =
                logged("ec_pred", l.ec_pred.len())? && logged("sigma_ec", l.sigma_ec.len())?;
            let has_omega = logged("omega_true", l.omega_true.len())?;
            a.runs += 1;
            a.steps += n;
            a.slack_steps += r.slack_steps;
            a.fallbacks += r.fallbacks;
            for k in 0..n {
                let e = r.lateral_error[k];
                a.violations += usize::from(e.abs() > e_max);
                a.sum_sq += e * e;
                a.sum_speed += r.speed[k];
                if has_omega {
                    a.omega_steps += 1;
                    a.omega_violations += usize::from(l.omega_true[k].abs() > w_max);
                }
                if has_pred {
                    let (mu, sigma) = (l.ec_pred[k], l.sigma_ec[k]);
                    if !(mu.is_finite() && sigma.is_finite() && sigma >= 0.0) {
                        continue;
                    }
                    a.risk_sum += two_sided_risk(mu, sigma, e_max);
                    a.risk_n += 1;
                    let err = e - mu;
                    a.pred_n += 1;
                    a.pred_sq += err * err;
                    a.sigma_sum += sigma;
                    if sigma >= SIGMA_ZERO_M {
                        let z = err / sigma;
                        a.z_n += 1;
                        a.z_sq += z * z;
                        a.z_in += usize::from(z.abs() <= Z95);
                    } else {
                        a.sigma_zero += 1;
                    }
                }
            }
        }
    }
    let ratio = |x: f64, n: usize| if n > 0 { x / n as f64 } else { f64::NAN };
    let mut rows = Vec::with_capacity(order.len());
    for key in order {
        let a = &acc[&key];
        let setting = &scenario.settings[key.2.min(scenario.settings.len() - 1)];
        let c = &setting.controller;
        let (low, high) = if a.steps > 0 {
            let ci = wilson_ci(a.violations, a.steps, CI_LEVEL).map_err(|e| bad(e.to_string()))?;
            (ci.low, ci.high)
        } else {
            (f64::NAN, f64::NAN)
        };
        let tail = 1.0 - normal_cdf(c.r_c);
        rows.push(SafetyRow {
            learner: key.0.clone(),
            propagator: key.1.clone(),
            setting: setting.label(),
            others: setting
                .assignment
                .iter()
                .filter(|(k, _)| k != "controller.r_c" && k != "controller.r_omega")
                .map(|(k, v)| format!("{k} = {}", crate::scenario::value_text(v)))
                .collect::<Vec<_>>()
                .join(", "),
            r_c: c.r_c,
            r_omega: c.r_omega,
            e_c_max: c.e_c_max,
            omega_max: c.limits.omega_max,
            runs: a.runs,
            steps: a.steps,
            violations: a.violations,
            violation_rate: ratio(a.violations as f64, a.steps),
            violation_ci_low: low,
            violation_ci_high: high,
            nominal_risk: tail,
            nominal_risk_two_sided: 2.0 * tail,
            predicted_risk: ratio(a.risk_sum, a.risk_n),
            rms_lateral_m: ratio(a.sum_sq, a.steps).sqrt(),
            mean_speed_mps: ratio(a.sum_speed, a.steps),
            slack_steps: a.slack_steps,
            fallbacks: a.fallbacks,
            omega_violations: a.omega_violations,
            omega_violation_rate: ratio(a.omega_violations as f64, a.omega_steps),
            nominal_risk_omega: 1.0 - normal_cdf(c.r_omega),
            calib_steps: a.z_n,
            sigma_zero_steps: a.sigma_zero,
            sigma_ec_mean: ratio(a.sigma_sum, a.pred_n),
            rms_pred_error_m: ratio(a.pred_sq, a.pred_n).sqrt(),
            rms_z: ratio(a.z_sq, a.z_n).sqrt(),
            z_coverage_95: ratio(a.z_in as f64, a.z_n),
        });
    }
    Ok(rows)
}

/// Column names of the safety table, in order.
pub const SAFETY_COLUMNS: [&str; 31] = [
    "learner",
    "propagator",
    "setting",
    "others",
    "r_c",
    "r_omega",
    "e_c_max",
    "omega_max",
    "runs",
    "steps",
    "violations",
    "violation_rate",
    "violation_ci_low",
    "violation_ci_high",
    "nominal_risk",
    "nominal_risk_two_sided",
    "predicted_risk",
    "rms_lateral_m",
    "mean_speed_mps",
    "slack_steps",
    "fallbacks",
    "omega_violations",
    "omega_violation_rate",
    "nominal_risk_omega",
    "calib_steps",
    "sigma_zero_steps",
    "sigma_ec_mean",
    "rms_pred_error_m",
    "rms_z",
    "z_coverage_95",
    "slack_rate",
];

/// The safety table of `rows` (columns [`SAFETY_COLUMNS`]; `slack_rate` = slack steps / steps).
///
/// # Errors
/// [`ExperimentError::Table`] if a column cannot be built (never for consistent rows).
pub fn safety_table(rows: &[SafetyRow]) -> Result<Table> {
    let s = |g: fn(&SafetyRow) -> String| rows.iter().map(g).collect::<Vec<String>>();
    let f = |g: fn(&SafetyRow) -> f64| rows.iter().map(g).collect::<Vec<f64>>();
    let i = |g: fn(&SafetyRow) -> usize| rows.iter().map(|r| g(r) as i64).collect::<Vec<i64>>();
    Ok(Table::new()
        .with_column("learner", s(|r| r.learner.clone()))?
        .with_column("propagator", s(|r| r.propagator.clone()))?
        .with_column("setting", s(|r| r.setting.clone()))?
        .with_column("others", s(|r| r.others.clone()))?
        .with_column("r_c", f(|r| r.r_c))?
        .with_column("r_omega", f(|r| r.r_omega))?
        .with_column("e_c_max", f(|r| r.e_c_max))?
        .with_column("omega_max", f(|r| r.omega_max))?
        .with_column("runs", i(|r| r.runs))?
        .with_column("steps", i(|r| r.steps))?
        .with_column("violations", i(|r| r.violations))?
        .with_column("violation_rate", f(|r| r.violation_rate))?
        .with_column("violation_ci_low", f(|r| r.violation_ci_low))?
        .with_column("violation_ci_high", f(|r| r.violation_ci_high))?
        .with_column("nominal_risk", f(|r| r.nominal_risk))?
        .with_column("nominal_risk_two_sided", f(|r| r.nominal_risk_two_sided))?
        .with_column("predicted_risk", f(|r| r.predicted_risk))?
        .with_column("rms_lateral_m", f(|r| r.rms_lateral_m))?
        .with_column("mean_speed_mps", f(|r| r.mean_speed_mps))?
        .with_column("slack_steps", i(|r| r.slack_steps))?
        .with_column("fallbacks", i(|r| r.fallbacks))?
        .with_column("omega_violations", i(|r| r.omega_violations))?
        .with_column("omega_violation_rate", f(|r| r.omega_violation_rate))?
        .with_column("nominal_risk_omega", f(|r| r.nominal_risk_omega))?
        .with_column("calib_steps", i(|r| r.calib_steps))?
        .with_column("sigma_zero_steps", i(|r| r.sigma_zero_steps))?
        .with_column("sigma_ec_mean", f(|r| r.sigma_ec_mean))?
        .with_column("rms_pred_error_m", f(|r| r.rms_pred_error_m))?
        .with_column("rms_z", f(|r| r.rms_z))?
        .with_column("z_coverage_95", f(|r| r.z_coverage_95))?
        .with_column(
            "slack_rate",
            f(|r| {
                if r.steps > 0 {
                    r.slack_steps as f64 / r.steps as f64
                } else {
                    f64::NAN
                }
            }),
        )?)
}

/// The monotonicity check of the safety sweep: within each (learner, propagator, other swept
/// values, $e^c_{max}$, $r^\omega$, $\omega_{max}$), for every pair $r^{c\prime} > r^c$ the
/// violation rate must not increase **beyond its CI**: the lower Wilson limit at $r^{c\prime}$
/// must not exceed the upper limit at $r^c$ (the two intervals overlap or the rate falls).
/// Why the intervals and not the point rate against one interval: the steps of a run are
/// autocorrelated, so a Wilson interval over steps is narrower than the rate's real uncertainty;
/// an increase counts only when both intervals say so. Returns one line per break.
pub fn monotonicity_breaks(rows: &[SafetyRow]) -> Vec<String> {
    let mut out = Vec::new();
    for a in rows {
        for b in rows {
            let same = a.learner == b.learner
                && a.propagator == b.propagator
                && a.others == b.others
                && a.e_c_max == b.e_c_max
                && a.r_omega == b.r_omega
                && a.omega_max == b.omega_max;
            if same && b.r_c > a.r_c && b.violation_ci_low > a.violation_ci_high {
                out.push(format!(
                    "{} {}: violation rate CI [{:.4}, {:.4}] at r_c = {} lies above the CI high {:.4} at r_c = {}",
                    a.learner,
                    a.propagator,
                    b.violation_ci_low,
                    b.violation_ci_high,
                    b.r_c,
                    a.violation_ci_high,
                    a.r_c
                ));
            }
        }
    }
    out
}

/// Writes the safety table as `dir/table.parquet` and `dir/table.csv`, and the per-run table
/// `runs` as `dir/runs.parquet` and `dir/runs.csv`.
///
/// # Errors
/// As [`safety_rows`] and [`Table::write_parquet`] / [`Table::write_csv`].
pub fn write_safety_tables(
    dir: &Path,
    scenario: &Scenario,
    units: &[(UnitSpec, ClosedLoopUnit)],
    runs: &Table,
) -> Result<Table> {
    let table = safety_table(&safety_rows(scenario, units)?)?;
    std::fs::create_dir_all(dir)
        .map_err(|e| ExperimentError::io("cannot create directory", dir, e))?;
    runs.write_parquet(dir.join("runs.parquet"))?;
    runs.write_csv(dir.join("runs.csv"))?;
    Ok(table)
}

/// Whether the rows sweep $r^\omega$ (input constraint (26)) rather than $r^c$: more than one
/// distinct $r^\omega$ and a single $r^c$.
fn sweeps_omega(rows: &[SafetyRow]) -> bool {
    let distinct = |g: fn(&SafetyRow) -> f64| {
        let mut v: Vec<f64> = rows.iter().map(g).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v.len()
    };
    distinct(|r| r.r_omega) > 1 && distinct(|r| r.r_c) == 1
}

/// The figure input of the rows: one series per (learner, propagator), nominal risk $1-\Phi(r)$
/// of the swept quantile against the matching violation rate (contouring (24), or the turn
/// rate (26) when the rows sweep $r^\omega$); the floor is half of one violation in the
/// largest step count.
pub fn calibration_data(scenario: &Scenario, rows: &[SafetyRow]) -> CalibrationData {
    let omega = sweeps_omega(rows);
    let mut series: Vec<CalibrationSeries> = Vec::new();
    for r in rows {
        let label = if r.others.is_empty() {
            format!("{}, {}", r.learner, r.propagator)
        } else {
            format!("{}, {}, {}", r.learner, r.propagator, r.others)
        };
        let (nominal, k) = if omega {
            (r.nominal_risk_omega, r.omega_violations)
        } else {
            (r.nominal_risk, r.violations)
        };
        let (empirical, ci_low, ci_high) = match wilson_ci(k, r.steps, CI_LEVEL) {
            Ok(ci) => (k as f64 / r.steps as f64, ci.low, ci.high),
            Err(_) => continue, // no steps: nothing to draw
        };
        let point = CalibrationPoint {
            nominal,
            empirical,
            ci_low,
            ci_high,
            speed: r.mean_speed_mps,
        };
        match series.iter_mut().find(|s| s.label == label) {
            Some(s) => s.points.push(point),
            None => series.push(CalibrationSeries {
                label,
                points: vec![point],
            }),
        }
    }
    let most = rows.iter().map(|r| r.steps).max().unwrap_or(1).max(1);
    let (what, limit) = if omega {
        (
            "|ω| > ω_max",
            format!(
                "ω_max = {} rad/s",
                rows.first().map_or(f64::NAN, |r| r.omega_max)
            ),
        )
    } else {
        (
            "|e_c| > e_c_max",
            format!(
                "e_c_max = {} m",
                rows.first().map_or(f64::NAN, |r| r.e_c_max)
            ),
        )
    };
    CalibrationData {
        title: format!("{}: true {what} per step, {limit}", scenario.name),
        nominal_label: if omega {
            "nominal per-stage risk 1 − Φ(r_ω)".into()
        } else {
            "nominal per-stage risk 1 − Φ(r_c)".into()
        },
        empirical_label: format!("empirical rate of {what}"),
        floor: 0.5 / most as f64,
        series,
    }
}

/// The figures of a safety scenario: `calibration` (empirical against nominal risk) and
/// `risk-speed` (empirical risk against mean speed).
///
/// # Errors
/// As [`safety_rows`], [`calibration_figure`] and [`risk_speed_figure`].
pub fn safety_figures(
    dir: &Path,
    scenario: &Scenario,
    units: &[(UnitSpec, ClosedLoopUnit)],
) -> Result<Vec<FigureFiles>> {
    let rows = safety_rows(scenario, units)?;
    let data = calibration_data(scenario, &rows);
    Ok(vec![
        calibration_figure(dir, "calibration", &data)?,
        risk_speed_figure(dir, "risk-speed", &data)?,
    ])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::ClosedLoopRun;

    /// A synthetic run: `n` steps, lateral error `e(k)`, prediction `mu(k)` with σ `sigma`.
    fn run(
        n: usize,
        e: impl Fn(usize) -> f64,
        mu: impl Fn(usize) -> f64,
        sigma: f64,
    ) -> ClosedLoopRun {
        let mut r = ClosedLoopRun {
            run: 1,
            config: "nominal".into(),
            ..ClosedLoopRun::default()
        };
        for k in 0..n {
            r.vertex.push(k as u32);
            r.lateral_error.push(e(k));
            r.x.push(0.0);
            r.y.push(0.0);
            r.speed.push(1.0 + (k % 2) as f64);
            r.step_time.push(0.001);
            r.steps.ec_pred.push(mu(k));
            r.steps.sigma_ec.push(sigma);
            r.steps
                .omega_true
                .push(if k.is_multiple_of(10) { 2.0 } else { 0.1 });
        }
        r.slack_steps = 3;
        r
    }

    fn scenario() -> Scenario {
        Scenario::builtin("safety").unwrap()
    }

    fn units(s: &Scenario, runs: Vec<(usize, ClosedLoopRun)>) -> Vec<(UnitSpec, ClosedLoopUnit)> {
        let all = s.units();
        runs.into_iter()
            .map(|(setting, r)| {
                let spec = all
                    .iter()
                    .find(|u| {
                        u.setting == setting && u.learner == "static" && u.propagator == "ekf"
                    })
                    .unwrap()
                    .clone();
                let u = ClosedLoopUnit {
                    learner: "static".into(),
                    propagator: "ekf".into(),
                    backend: "osqp".into(),
                    runs: vec![r],
                };
                (spec, u)
            })
            .collect()
    }

    #[test]
    fn counts_rates_and_calibration() {
        let s = scenario();
        let e_max = s.settings[0].controller.e_c_max;
        // 100 steps: every 4th step violates by 1 cm; the prediction is off by exactly 2σ on
        // even steps and 0 on odd ones, σ = 1 cm.
        let sigma = 0.01;
        let e = move |k: usize| {
            if k.is_multiple_of(4) {
                e_max + 0.01
            } else {
                0.0
            }
        };
        let mu = move |k: usize| {
            e(k) - if k.is_multiple_of(2) {
                2.0 * sigma
            } else {
                0.0
            }
        };
        let u = units(
            &s,
            vec![(0, run(100, e, mu, sigma)), (0, run(100, e, mu, sigma))],
        );
        let rows = safety_rows(&s, &u).unwrap();
        assert_eq!(rows.len(), 1);
        let r = &rows[0];
        assert_eq!((r.runs, r.steps, r.violations), (2, 200, 50));
        assert!((r.violation_rate - 0.25).abs() < 1e-12);
        let ci = wilson_ci(50, 200, 0.95).unwrap();
        assert_eq!((r.violation_ci_low, r.violation_ci_high), (ci.low, ci.high));
        assert!(r.violation_ci_low < 0.25 && 0.25 < r.violation_ci_high);
        assert!((r.nominal_risk - (1.0 - normal_cdf(r.r_c))).abs() < 1e-15);
        assert!((r.nominal_risk_two_sided - 2.0 * r.nominal_risk).abs() < 1e-15);
        // z = 2 on half the steps, 0 on the others: RMS z = sqrt(2), none of the z = 2 covered.
        assert_eq!((r.calib_steps, r.sigma_zero_steps), (200, 0));
        assert!((r.rms_z - 2f64.sqrt()).abs() < 1e-9);
        assert!((r.z_coverage_95 - 0.5).abs() < 1e-12);
        assert!((r.rms_pred_error_m - (0.5f64 * 4.0 * sigma * sigma).sqrt()).abs() < 1e-12);
        assert!((r.sigma_ec_mean - sigma).abs() < 1e-15);
        assert!((r.mean_speed_mps - 1.5).abs() < 1e-12);
        assert_eq!((r.slack_steps, r.omega_violations), (6, 20));
        assert!((r.omega_violation_rate - 0.1).abs() < 1e-12);
        let rms = (50.0 * (e_max + 0.01).powi(2) / 200.0).sqrt();
        assert!((r.rms_lateral_m - rms).abs() < 1e-12);
        // The table has the documented columns in order, one row.
        let t = safety_table(&rows).unwrap();
        assert_eq!(t.names(), SAFETY_COLUMNS.map(String::from).as_slice());
        assert_eq!(t.n_rows(), 1);
        // The figures draw from the same rows.
        let d = calibration_data(&s, &rows);
        assert_eq!(d.series.len(), 1);
        assert!((d.series[0].points[0].empirical - 0.25).abs() < 1e-12);
        let dir = crate::testutil::scratch_dir("safety-figs");
        let figs = safety_figures(&dir, &s, &u).unwrap();
        assert!(figs.iter().all(|f| f.png.exists() && f.svg.exists()));
    }

    #[test]
    fn sigma_zero_and_old_records() {
        let s = scenario();
        let e_max = s.settings[0].controller.e_c_max;
        // σ = 0: the predicted risk is the indicator of the predicted mean being outside.
        let r0 = run(
            10,
            |_| 0.0,
            move |k| if k < 3 { 2.0 * e_max } else { 0.0 },
            0.0,
        );
        let mut old = run(10, |_| 0.0, |_| 0.0, 0.0);
        old.steps = Default::default(); // a record from before the step log had predictions
        let rows = safety_rows(&s, &units(&s, vec![(0, r0), (1, old)])).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!((rows[0].calib_steps, rows[0].sigma_zero_steps), (0, 10));
        assert!((rows[0].predicted_risk - 0.3).abs() < 1e-12);
        assert!(rows[0].rms_z.is_nan());
        assert!(rows[1].predicted_risk.is_nan() && rows[1].omega_violation_rate.is_nan());
        assert_eq!(rows[1].steps, 10);
        // A log of the wrong length is an error naming it, not a panic.
        let mut bad = run(10, |_| 0.0, |_| 0.0, 0.01);
        bad.steps.ec_pred.pop();
        let e = safety_rows(&s, &units(&s, vec![(0, bad)]))
            .unwrap_err()
            .to_string();
        assert!(e.contains("`ec_pred` has 9 entries"), "{e}");
    }

    #[test]
    fn two_sided_risk_matches_the_normal_tails() {
        assert!((two_sided_risk(0.0, 1.0, 1.0) - 2.0 * (1.0 - normal_cdf(1.0))).abs() < 1e-15);
        // Mean on the bound: half the mass outside plus the far tail.
        let r = two_sided_risk(0.1, 0.01, 0.1);
        assert!((r - 0.5).abs() < 1e-12, "{r}");
        assert_eq!(two_sided_risk(0.2, 0.0, 0.1), 1.0);
        assert_eq!(two_sided_risk(-0.05, 0.0, 0.1), 0.0);
        // Round-off σ is no tube.
        assert_eq!(two_sided_risk(0.05, 3e-15, 0.1), 0.0);
    }

    fn row(propagator: &str, r_c: f64, violations: usize, steps: usize) -> SafetyRow {
        let ci = wilson_ci(violations, steps, 0.95).unwrap();
        SafetyRow {
            learner: "static".into(),
            propagator: propagator.into(),
            setting: String::new(),
            others: String::new(),
            r_c,
            r_omega: 1.0,
            e_c_max: 0.1,
            omega_max: 1.5,
            runs: 1,
            steps,
            violations,
            violation_rate: violations as f64 / steps as f64,
            violation_ci_low: ci.low,
            violation_ci_high: ci.high,
            nominal_risk: 1.0 - normal_cdf(r_c),
            nominal_risk_two_sided: 2.0 * (1.0 - normal_cdf(r_c)),
            predicted_risk: f64::NAN,
            rms_lateral_m: 0.0,
            mean_speed_mps: 1.0,
            slack_steps: 0,
            fallbacks: 0,
            omega_violations: 0,
            omega_violation_rate: 0.0,
            nominal_risk_omega: 0.0,
            calib_steps: 0,
            sigma_zero_steps: 0,
            sigma_ec_mean: 0.0,
            rms_pred_error_m: 0.0,
            rms_z: f64::NAN,
            z_coverage_95: f64::NAN,
        }
    }

    #[test]
    fn monotonicity_is_judged_against_the_ci() {
        // Decreasing, and a small increase within the CI: no break.
        let ok = [
            row("ekf", 0.0, 100, 1000),
            row("ekf", 1.0, 50, 1000),
            row("ekf", 2.0, 55, 1000),
        ];
        assert!(monotonicity_breaks(&ok).is_empty());
        // An increase beyond the CI of a smaller r_c is named; other propagators are separate.
        let worse = [
            row("ekf", 0.0, 10, 1000),
            row("ekf", 2.0, 60, 1000),
            row("monte-carlo", 0.0, 90, 1000),
        ];
        let b = monotonicity_breaks(&worse);
        assert_eq!(b.len(), 1, "{b:?}");
        assert!(b[0].contains("ekf") && b[0].contains("r_c = 2"), "{b:?}");
    }
}
