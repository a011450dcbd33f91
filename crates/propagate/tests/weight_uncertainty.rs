//! Speed dynamics with both weights uncertain, $v_{k+1} = v_k + dt\,(w_0(u_k + K_v(v_k -
//! \bar v_k)) + w_1 v_k) + dt\,\eta_k$, at heading 0 (so $x_{k+1} = x_k + dt\,v_k$). The state
//! is no longer Gaussian (it is a polynomial in $w_1$), but **given** $\mathbf w$ it is
//! linear-Gaussian, so the exact moments are a 2-D integral over $\mathbf w$ of the
//! conditional Kalman moments:
//! $\mathrm{Cov}[s_N] = E_w[C_N(\mathbf w)] + \mathrm{Cov}_w[m_N(\mathbf w)]$. The integral
//! is evaluated by the trapezoid rule on a $201\times201$ grid over $\pm10$ standard deviations
//! of the whitened weights, which is exact to round-off for these smooth, Gaussian-weighted
//! integrands (the trapezoid rule converges like $e^{-2\pi^2/h^2}$ here, $h = 0.1$).
//!
//! Bounds at the final step ($N = 30$, 3 s):
//! * Monte Carlo ($M = 20\,000$) within 5 standard errors of the exact values, the standard
//!   error estimated from the samples themselves ($\mathrm{sd}(d_i d_j)/\sqrt M$ for the
//!   centred products), since the state is not Gaussian and the Wishart formula does not apply.
//! * EKF and sigma-point within a stated relative error of the exact variances: their only
//!   error here is the neglected higher-order terms in the weight deviation, which for a 10 %
//!   weight standard deviation are a few per cent.

mod common;

use fastslow_dynamics::{ActuatorModel, DT, Input, RobotModel, State, first_order_weights};
use fastslow_propagate::{
    Ekf, Feedback, Matrix5, MonteCarlo, PropagationInput, Propagator, SigmaPoint,
};
use nalgebra::{Matrix2, Vector2};

const MC_SAMPLES: usize = 20_000;

struct Exact {
    mean: Vector2<f64>,
    cov: Matrix2<f64>,
}

/// Exact final moments of $[x, v]$ by quadrature over the weights.
fn exact_moments(
    model: &RobotModel,
    m0: Vector2<f64>,
    c0: Matrix2<f64>,
    commands: &[Input],
    k_v: f64,
) -> Exact {
    let wbar = model.v.w;
    let lw = model.v.w_cov.cholesky().unwrap().l();
    let q = DT * DT * model.v.noise_var;
    // Nominal speed trajectory (the feedback reference).
    let mut nominal = vec![m0[1]];
    for u in commands {
        let v = *nominal.last().unwrap();
        nominal.push(v + DT * (wbar[0] * u[0] + wbar[1] * v));
    }
    let (h, half) = (0.1, 100i32);
    let phi = |z: f64| (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let (mut sw, mut s_m, mut s_mm, mut s_c) =
        (0.0, Vector2::zeros(), Matrix2::zeros(), Matrix2::zeros());
    for a in -half..=half {
        for b in -half..=half {
            let z = Vector2::new(a as f64 * h, b as f64 * h);
            let weight = phi(z[0]) * phi(z[1]) * h * h;
            let w = wbar + lw * z;
            let (mut m, mut c) = (m0, c0);
            for (k, u) in commands.iter().enumerate() {
                let f = Matrix2::new(1.0, DT, 0.0, 1.0 + DT * (w[1] + w[0] * k_v));
                let drive = Vector2::new(0.0, DT * w[0] * (u[0] - k_v * nominal[k]));
                m = f * m + drive;
                c = f * c * f.transpose() + Matrix2::new(0.0, 0.0, 0.0, q);
            }
            sw += weight;
            s_m += weight * m;
            s_mm += weight * m * m.transpose();
            s_c += weight * c;
        }
    }
    assert!((sw - 1.0).abs() < 1e-12, "quadrature weights sum to {sw}");
    Exact {
        mean: s_m,
        cov: s_c + s_mm - s_m * s_m.transpose(),
    }
}

fn model(rel_sd: f64) -> RobotModel {
    let wv = first_order_weights(1.0, 0.5);
    RobotModel {
        v: ActuatorModel {
            w: wv,
            w_cov: common::weight_cov(wv, rel_sd, -0.9),
            noise_var: 0.05 * 0.05,
        },
        omega: ActuatorModel::certain(first_order_weights(0.9, 0.3), 0.0),
    }
}

/// Sample standard error of covariance entry (i, j) from the final samples.
fn sample_cov_se(samples: &[State], i: usize, j: usize) -> f64 {
    let m = samples.len() as f64;
    let mean = samples.iter().fold(State::zeros(), |a, s| a + s) / m;
    let prods: Vec<f64> = samples
        .iter()
        .map(|s| (s[i] - mean[i]) * (s[j] - mean[j]))
        .collect();
    let pm = prods.iter().sum::<f64>() / m;
    let var = prods.iter().map(|p| (p - pm) * (p - pm)).sum::<f64>() / (m - 1.0);
    (var / m).sqrt()
}

/// Bound on the EKF and sigma-point relative error of the final variances for a weight
/// standard deviation of `rel_sd` (relative to the weights). The neglected terms are second
/// order in the weight deviation, so they shrink about tenfold from 10 % to 3 %: measured at
/// most 6.1 % (EKF) and 5.0 % (UT) at 10 %, 0.4 % at 3 %.
fn linearisation_bound(rel_sd: f64) -> f64 {
    if rel_sd <= 0.03 { 0.01 } else { 0.10 }
}

#[test]
fn uncertain_speed_weights_match_exact_moments() {
    let commands: Vec<Input> = (0..30)
        .map(|k| Input::new(1.0 + 0.5 * (k as f64 / 5.0).sin(), 0.0))
        .collect();
    let mean0 = State::new(0.0, 0.0, 0.0, 0.8, 0.0);
    let mut cov0 = Matrix5::zeros();
    cov0[(0, 0)] = 0.05 * 0.05;
    cov0[(3, 3)] = 0.1 * 0.1;
    for rel_sd in [0.03, 0.1] {
        for feedback in [Feedback::NONE, Feedback::PAPER] {
            let model = model(rel_sd);
            let exact = exact_moments(
                &model,
                Vector2::new(mean0[0], mean0[3]),
                Matrix2::new(cov0[(0, 0)], 0.0, 0.0, cov0[(3, 3)]),
                &commands,
                feedback.k_v,
            );
            let input =
                PropagationInput::new(mean0, cov0, model, &commands).with_feedback(feedback);
            let mut mc = MonteCarlo::new(MC_SAMPLES, 7).unwrap();
            let mc_traj = mc.trajectory(&input).unwrap();
            let ekf = Ekf::new().trajectory(&input).unwrap();
            let ut = SigmaPoint::default().trajectory(&input).unwrap();
            let (mc_c, ekf_c, ut_c) = (mc_traj.covs()[30], ekf.covs()[30], ut.covs()[30]);
            let idx = [0usize, 3];
            let tol = linearisation_bound(rel_sd);
            for (a, &i) in idx.iter().enumerate() {
                for (b, &j) in idx.iter().enumerate().take(a + 1) {
                    let e = exact.cov[(a, b)];
                    let se = sample_cov_se(mc.final_samples(), i, j);
                    let (ekf_err, ut_err) = ((ekf_c[(i, j)] - e) / e, (ut_c[(i, j)] - e) / e);
                    eprintln!(
                        "sd {rel_sd} K {}: ({i},{j}) exact {e:.5e}  mc {:+.2} se  ekf {:+.2}%  ut {:+.2}%",
                        feedback.k_v,
                        (mc_c[(i, j)] - e) / se,
                        100.0 * ekf_err,
                        100.0 * ut_err,
                    );
                    assert!(
                        (mc_c[(i, j)] - e).abs() <= 5.0 * se,
                        "MC ({i},{j}), sd {rel_sd}, {feedback:?}"
                    );
                    assert!(
                        ekf_err.abs() <= tol,
                        "EKF ({i},{j}), sd {rel_sd}, {feedback:?}: {ekf_err}"
                    );
                    assert!(
                        ut_err.abs() <= tol,
                        "UT ({i},{j}), sd {rel_sd}, {feedback:?}: {ut_err}"
                    );
                }
                let mc_se = (mc_c[(i, i)] / MC_SAMPLES as f64).sqrt();
                assert!((mc_traj.means()[30][i] - exact.mean[a]).abs() <= 5.0 * mc_se);
            }
        }
    }
}

/// With the paper's gain $K_v = -5$ and a 0.5 s speed lag the nominal closed-loop speed pole
/// is $1 + dt(w_1 + w_0K_v) = -0.2$: the feedback over-corrects each step. A 25 % weight
/// uncertainty (correlation -0.9) puts about 0.35 % of the weight draws beyond the stability limit
/// (pole $< -1$), where the deviation grows like $|{\rm pole}|^{k}$: the exact variance is
/// dominated by those rare draws and no Gaussian propagator (nor a 20,000-sample Monte Carlo)
/// captures it. This records that limit so nobody mistakes it for a propagation bug.
#[test]
fn large_gain_uncertainty_under_high_feedback_gain_is_heavy_tailed() {
    let commands: Vec<Input> = (0..30).map(|_| Input::new(1.0, 0.0)).collect();
    let model = model(0.25);
    let mut cov0 = Matrix5::zeros();
    cov0[(3, 3)] = 0.01;
    let mean0 = State::new(0.0, 0.0, 0.0, 0.8, 0.0);
    let exact = exact_moments(
        &model,
        Vector2::new(0.0, 0.8),
        Matrix2::new(0.0, 0.0, 0.0, 0.01),
        &commands,
        -5.0,
    );
    let input = PropagationInput::new(mean0, cov0, model, &commands).with_feedback(Feedback::PAPER);
    let ekf = Ekf::new().trajectory(&input).unwrap();
    assert!(exact.cov[(1, 1)] > 1e3 * ekf.covs()[30][(3, 3)]);
}
