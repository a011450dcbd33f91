//! Multi-step predictive evaluation (paper VI-B, Fig. 4): M-RMSE and M-RMSZ of a learner on a
//! sequence of runs.
//!
//! At each step $k$ of a run the learner's model (queried after it observed everything up to
//! and including the sample of step $k-1$, never later) predicts the actuator output over the
//! next $H$ steps from the measured output at $k$ and the commands actually applied at
//! $k..k+H-1$. With $e_j$ = predicted − measured and $z_j = e_j/\sigma_j$ at $k+j$,
//! $j = 1..H$: $\mathrm{RMSE}\_k = \sqrt{\tfrac1H\sum_j e_j^2}$,
//! $\mathrm{RMSZ}\_k = \sqrt{\tfrac1H\sum_j z_j^2}$. A run's M-RMSE / M-RMSZ are the median and
//! the 25th / 75th percentiles of these over its steps $k$ ([`Quantiles::of`]).
//!
//! A window is used only if it lies inside one block (one run and segment) and every output
//! and command it needs is present (not NaN); windows are never stitched across gaps.
//!
//! Propagation:
//! - *Linear* models ([`Predictor::Linear`]): the EKF of eqs. (20)-(22) on the stacked state
//!   $[y; \mathbf w]$ of one actuator. Mean $\bar y_{j+1} = \bar y_j + dt\\,\bar{\mathbf w}^T
//!   [u_j, \bar y_j]$ with the weights constant; covariance $P \leftarrow JPJ^T + \mathrm{diag}
//!   (dt^2\sigma^2, 0, 0)$ with $J = \begin{bmatrix}1 + dt\\,\bar w_1 & dt\\,u_j & dt\\,\bar y_j\\\\
//!   0 & I\end{bmatrix}$ and $P_0 = \mathrm{diag}(0, \Sigma_{ww})$ (the output at $k$ is the
//!   measured one). Weight uncertainty thus grows the output variance along the horizon.
//! - *GP* ([`Predictor::Gp`]): the mean through the GP, $\bar y_{j+1} = \bar y_j +
//!   dt\\,\mu([u_j, \bar y_j])$; the variance $P \leftarrow (1 + dt\\,\partial\mu/\partial y)^2 P +
//!   dt^2\sigma^2_{GP}([u_j, \bar y_j])$: first-order propagation through the GP mean plus
//!   the GP's predictive variance (which includes $\sigma_n^2$) accumulated at each step, as
//!   if its model error were white noise. With `gp_uncertainty = "weights"`
//!   ([`crate::GpUncertainty`]) the model error is instead correlated along the horizon, as BLR's
//!   weight uncertainty is: the GP's joint posterior over the horizon's regressors, propagated
//!   through the same linearisation ([`crate::gp::Gp::horizon_variances`]).

use crate::learner::{
    ActuatorLearner, ActuatorSample, Axis, ModelQuery, Predictor, learner_by_name,
};
use crate::{GpUncertainty, LearnError, LearnerConfig};
use nalgebra::Vector2;

/// A contiguous block of samples of one run and segment (NaN = missing value).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Block {
    /// Run id.
    pub run: i64,
    /// Segment id (samples are contiguous only within one run and segment).
    pub segment: i64,
    /// Path vertex per sample, if the log has them.
    pub vertex: Option<Vec<u32>>,
    /// Commanded speed (m/s).
    pub v_cmd: Vec<f64>,
    /// Commanded turn rate (rad/s).
    pub omega_cmd: Vec<f64>,
    /// Measured speed (m/s).
    pub v: Vec<f64>,
    /// Measured turn rate (rad/s).
    pub omega: Vec<f64>,
}

impl Block {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.v.len()
    }

    /// True without samples.
    pub fn is_empty(&self) -> bool {
        self.v.is_empty()
    }

    fn check(&self, index: usize) -> Result<(), LearnError> {
        let n = self.v.len();
        let bad = |reason: String| LearnError::InvalidBlock {
            index,
            run: self.run,
            segment: self.segment,
            reason,
        };
        for (name, len) in [
            ("v_cmd", self.v_cmd.len()),
            ("omega_cmd", self.omega_cmd.len()),
            ("omega", self.omega.len()),
        ] {
            if len != n {
                return Err(bad(format!(
                    "column `{name}` has {len} samples, `v` has {n}"
                )));
            }
        }
        if let Some(vx) = &self.vertex
            && vx.len() != n
        {
            return Err(bad(format!(
                "column `vertex` has {} samples, `v` has {n}",
                vx.len()
            )));
        }
        for (name, col) in [
            ("v_cmd", &self.v_cmd),
            ("omega_cmd", &self.omega_cmd),
            ("v", &self.v),
            ("omega", &self.omega),
        ] {
            if let Some(i) = col.iter().position(|x| x.is_infinite()) {
                return Err(bad(format!("column `{name}` is infinite at sample {i}")));
            }
        }
        Ok(())
    }

    fn cmd(&self, axis: Axis) -> &[f64] {
        match axis {
            Axis::V => &self.v_cmd,
            Axis::Omega => &self.omega_cmd,
        }
    }

    fn out(&self, axis: Axis) -> &[f64] {
        match axis {
            Axis::V => &self.v,
            Axis::Omega => &self.omega,
        }
    }
}

/// 25th, 50th and 75th percentiles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quantiles {
    /// 25th percentile.
    pub q25: f64,
    /// Median.
    pub median: f64,
    /// 75th percentile.
    pub q75: f64,
}

impl Quantiles {
    /// Quartiles of `values` (sorted in place) with linear interpolation between order
    /// statistics, numpy's default: the $p$-quantile of sorted $x_0..x_{n-1}$ is
    /// $x_{\lfloor h\rfloor} + (h - \lfloor h\rfloor)(x_{\lfloor h\rfloor+1} - x_{\lfloor
    /// h\rfloor})$ with $h = (n-1)p$.
    ///
    /// # Errors
    /// [`LearnError::InvalidArgument`] for an empty slice or a NaN value.
    pub fn of(values: &mut [f64]) -> Result<Self, LearnError> {
        if values.is_empty() {
            return Err(LearnError::InvalidArgument {
                name: "values",
                reason: "no values to take quantiles of".into(),
            });
        }
        if values.iter().any(|v| v.is_nan()) {
            return Err(LearnError::InvalidArgument {
                name: "values",
                reason: "NaN among the values".into(),
            });
        }
        values.sort_by(f64::total_cmp);
        Ok(Self {
            q25: percentile_sorted(values, 0.25),
            median: percentile_sorted(values, 0.5),
            q75: percentile_sorted(values, 0.75),
        })
    }
}

/// The $p$-quantile ($0 \le p \le 1$) of sorted, non-empty `xs` (see [`Quantiles::of`]).
pub fn percentile_sorted(xs: &[f64], p: f64) -> f64 {
    let h = (xs.len() - 1) as f64 * p.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(xs.len() - 1);
    xs[lo] + (h - lo as f64) * (xs[hi] - xs[lo])
}

/// The predictive metrics of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunMetrics {
    /// Run id.
    pub run: i64,
    /// Learner name.
    pub learner: String,
    /// Number of prediction windows (steps $k$) evaluated.
    pub n_windows: usize,
    /// M-RMSE: quantiles of RMSE$_k$ (units of the output).
    pub mrmse: Quantiles,
    /// M-RMSZ: quantiles of RMSZ$_k$ (dimensionless).
    pub mrmsz: Quantiles,
    /// Mean number of accepted past runs per step (0 for learners without run selection).
    pub mean_accepted: f64,
    /// Mean sum of accepted-run weights per step (0 for learners without run selection).
    pub mean_total_weight: f64,
}

/// Predicts one actuator's output over `commands.len()` steps from `y0` (see the module docs
/// for the propagation); writes means and variances of steps $1..=H$.
pub fn predict_horizon(
    pred: &Predictor<'_>,
    y0: f64,
    commands: &[f64],
    dt: f64,
    mean: &mut Vec<f64>,
    var: &mut Vec<f64>,
) {
    mean.clear();
    var.clear();
    let mut y = y0;
    match pred {
        Predictor::Linear(m) => {
            let (w0, w1) = (m.w[0], m.w[1]);
            let sww = m.w_cov;
            let q = dt * dt * m.noise_var;
            let mut pyy = 0.0;
            let mut pwy = Vector2::zeros();
            for &u in commands {
                let a = 1.0 + dt * w1;
                let b = Vector2::new(dt * u, dt * y);
                let sb = sww * b;
                let new_pyy = a * a * pyy + 2.0 * a * b.dot(&pwy) + b.dot(&sb) + q;
                pwy = pwy * a + sb;
                pyy = new_pyy;
                y += dt * (w0 * u + w1 * y);
                mean.push(y);
                var.push(pyy);
            }
        }
        Predictor::Gp(gp) if gp.uncertainty() == GpUncertainty::Weights => {
            // Correlated model error (see the module docs): the mean path first, then the
            // variances from the joint posterior along it.
            let mut xs = Vec::with_capacity(commands.len());
            let mut a = Vec::with_capacity(commands.len());
            for &u in commands {
                let x = Vector2::new(u, y);
                a.push(1.0 + dt * gp.mean_grad(&x)[1]);
                y += dt * gp.predict_mean(&x);
                mean.push(y);
                xs.push(x);
            }
            gp.horizon_variances(&xs, &a, dt, var);
        }
        Predictor::Gp(gp) => {
            let mut p = 0.0;
            for &u in commands {
                let x = Vector2::new(u, y);
                let (mu, s2) = gp.predict(&x);
                let a = 1.0 + dt * gp.mean_grad(&x)[1];
                p = a * a * p + dt * dt * s2;
                y += dt * mu;
                mean.push(y);
                var.push(p);
            }
        }
    }
}

/// Runs the learner `learner_name` (built from `cfg`) over `blocks` and returns the metrics of
/// every run with at least one window; see [`evaluate_with`].
///
/// # Errors
/// As [`learner_by_name`] and [`evaluate_with`].
pub fn evaluate_sequence(
    blocks: &[Block],
    learner_name: &str,
    cfg: &LearnerConfig,
    axis: Axis,
    horizon_steps: usize,
    dt: f64,
) -> Result<Vec<RunMetrics>, LearnError> {
    let mut learner = learner_by_name(learner_name, cfg)?;
    evaluate_with(blocks, learner.as_mut(), axis, horizon_steps, dt)
}

/// Runs `learner` over `blocks` in order. Consecutive blocks with the same run id form one run
/// (`start_run` before its first block, `finish_run` after its last), so each run sees only the
/// earlier runs and its own past. At step $k$ of a block the learner first observes the sample
/// of step $k-1$ (built from steps $k-1$ and $k$ of the same block), then is queried with the
/// vertex at $k$ and `upcoming` = the largest vertex of steps $k..=k+H$ minus the vertex at $k$
/// (the path position the horizon reaches, which the controller's plan knows; no measured
/// dynamics of the future enter). Runs without any valid window are left out of the result.
///
/// # Errors
/// [`LearnError::InvalidBlock`] (column lengths differ, infinite values, a run's blocks not
/// contiguous), [`LearnError::InvalidArgument`] (`horizon_steps` = 0, `dt` not positive), or
/// the learner's errors.
pub fn evaluate_with(
    blocks: &[Block],
    learner: &mut dyn ActuatorLearner,
    axis: Axis,
    horizon_steps: usize,
    dt: f64,
) -> Result<Vec<RunMetrics>, LearnError> {
    if horizon_steps == 0 {
        return Err(LearnError::InvalidArgument {
            name: "horizon_steps",
            reason: "must be at least 1".into(),
        });
    }
    if !(dt.is_finite() && dt > 0.0) {
        return Err(LearnError::InvalidArgument {
            name: "dt",
            reason: format!("must be positive, got {dt}"),
        });
    }
    let mut seen = std::collections::HashSet::new();
    for (i, b) in blocks.iter().enumerate() {
        b.check(i)?;
        let continues = i > 0 && blocks[i - 1].run == b.run;
        if !continues && !seen.insert(b.run) {
            return Err(LearnError::InvalidBlock {
                index: i,
                run: b.run,
                segment: b.segment,
                reason: "the run's blocks are not contiguous in the input".into(),
            });
        }
    }
    let h = horizon_steps;
    let name = learner.name().to_string();
    let mut results = Vec::new();
    // No window is longer than the longest block: never reserve more (h comes from the caller).
    let longest = blocks.iter().map(Block::len).max().unwrap_or(0);
    let (mut mean, mut var) = (
        Vec::with_capacity(h.min(longest)),
        Vec::with_capacity(h.min(longest)),
    );
    let mut i = 0;
    while i < blocks.len() {
        let run = blocks[i].run;
        let mut end = i;
        while end < blocks.len() && blocks[end].run == run {
            end += 1;
        }
        learner.start_run();
        let (mut rmse, mut rmsz) = (Vec::new(), Vec::new());
        let (mut acc_sum, mut weight_sum, mut n_queries) = (0.0, 0.0, 0usize);
        for b in &blocks[i..end] {
            let n = b.len();
            let (cmd, out) = (b.cmd(axis), b.out(axis));
            let vertex = |k: usize| b.vertex.as_ref().map(|v| v[k]);
            for k in 0..n {
                if k >= 1 {
                    let s = ActuatorSample::from_measurements(
                        vertex(k - 1),
                        b.v_cmd[k - 1],
                        b.v[k - 1],
                        b.v[k],
                        b.omega_cmd[k - 1],
                        b.omega[k - 1],
                        b.omega[k],
                        dt,
                    );
                    learner.observe(&s)?;
                }
                // `saturating_add`: `h` comes from the caller and may be near usize::MAX.
                if k.saturating_add(h) >= n
                    || out[k..=k + h].iter().any(|x| x.is_nan())
                    || cmd[k..k + h].iter().any(|x| x.is_nan())
                {
                    continue;
                }
                let query = match &b.vertex {
                    Some(v) => {
                        let ahead = v[k..=k + h].iter().copied().max().unwrap_or(v[k]);
                        ModelQuery {
                            vertex: Some(v[k]),
                            upcoming: ahead.saturating_sub(v[k]),
                        }
                    }
                    None => ModelQuery {
                        vertex: None,
                        upcoming: 0,
                    },
                };
                let pred = learner.predictor(&query, axis)?;
                predict_horizon(&pred, out[k], &cmd[k..k + h], dt, &mut mean, &mut var);
                let (mut se, mut sz) = (0.0, 0.0);
                for j in 0..h {
                    let e = mean[j] - out[k + 1 + j];
                    se += e * e;
                    sz += e * e / var[j];
                }
                if !(se.is_finite() && sz.is_finite()) {
                    return Err(LearnError::NonFinite {
                        what: "prediction error (model or data overflowed)",
                    });
                }
                rmse.push((se / h as f64).sqrt());
                rmsz.push((sz / h as f64).sqrt());
                if let Some(sel) = learner.selection() {
                    let s = match axis {
                        Axis::V => &sel.v,
                        Axis::Omega => &sel.omega,
                    };
                    acc_sum += s.n_accepted() as f64;
                    weight_sum += s.total_weight();
                }
                n_queries += 1;
            }
        }
        learner.finish_run();
        if n_queries > 0 {
            results.push(RunMetrics {
                run,
                learner: name.clone(),
                n_windows: n_queries,
                mrmse: Quantiles::of(&mut rmse)?,
                mrmsz: Quantiles::of(&mut rmsz)?,
                mean_accepted: acc_sum / n_queries as f64,
                mean_total_weight: weight_sum / n_queries as f64,
            });
        }
        i = end;
    }
    Ok(results)
}
