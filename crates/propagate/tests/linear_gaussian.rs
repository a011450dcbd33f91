//! Cases in which the unicycle is exactly linear-Gaussian, so the covariance is known in closed
//! form: heading fixed at 0 with no heading or turn-rate uncertainty, so $x$ is linear in $v$
//! and $y$ is constant. The EKF and the sigma-point propagator must reproduce the closed form
//! to round-off; Monte Carlo must agree within its sampling error.
//!
//! **Monte Carlo bound.** For $M$ Gaussian samples the sample covariance entry $(i, j)$ has
//! standard error $\sqrt{(\Sigma_{ii}\Sigma_{jj} + \Sigma_{ij}^2)/(M-1)}$ (Wishart; for a
//! variance it is the $\chi^2_{M-1}$ result $\sigma^2\sqrt{2/(M-1)}$), and the sample mean has
//! standard error $\sqrt{\Sigma_{ii}/M}$. Each comparison is allowed 5 standard errors
//! (two-sided probability $5.7\times10^{-7}$ of failing for a correct implementation); with
//! at most 31 steps × 9 entries per test the union bound keeps the chance that *some* seed
//! fails below $2\times10^{-4}$, so a failure means a wrong propagation, not bad luck.

mod common;

use common::gaussian_cov_se;
use fastslow_dynamics::{ActuatorModel, DT, Input, RobotModel, State, first_order_weights};
use fastslow_propagate::{
    Ekf, Feedback, Matrix5, MonteCarlo, PropagationInput, Propagator, SigmaPoint, Trajectory,
};
use nalgebra::{Matrix2, Matrix3, Vector3};

const MC_SAMPLES: usize = 20_000;
const Z: f64 = 5.0;

fn ramp_commands() -> Vec<Input> {
    (0..30)
        .map(|k| Input::new(0.5 + 0.05 * k as f64, 0.0))
        .collect()
}

/// Maximum absolute entry difference relative to the largest entry of `reference`.
fn rel_max_diff(a: &Matrix5, reference: &Matrix5) -> f64 {
    (a - reference).amax() / reference.amax()
}

/// Checks a Monte Carlo trajectory against the exact Gaussian trajectory with the 5-SE bound.
fn assert_mc_matches(mc: &Trajectory, exact_means: &[State], exact_covs: &[Matrix5], what: &str) {
    for k in 0..exact_covs.len() {
        let (c, m) = (&exact_covs[k], &exact_means[k]);
        for i in 0..5 {
            let se_mean = (c[(i, i)] / MC_SAMPLES as f64).sqrt();
            let dm = (mc.means()[k][i] - m[i]).abs();
            assert!(
                dm <= Z * se_mean + 1e-12,
                "{what}: mean {i} at step {k}: off by {dm:e}, bound {:e}",
                Z * se_mean
            );
            for j in 0..=i {
                let se = gaussian_cov_se(c, i, j, MC_SAMPLES);
                let d = (mc.covs()[k][(i, j)] - c[(i, j)]).abs();
                assert!(
                    d <= Z * se + 1e-15,
                    "{what}: cov ({i},{j}) at step {k}: off by {d:e}, bound {:e}",
                    Z * se
                );
            }
        }
    }
}

/// No weight uncertainty, straight line at $\theta = 0$: the exact covariance of $[x, y, v]$
/// is the iteration of $A P A^T + Q$ with $A = [[1,0,dt],[0,1,0],[0,0,1 + dt(w_1 + w_0K_v)]]$,
/// written out here by hand, with and without speed feedback.
#[test]
fn straight_line_without_weight_uncertainty_is_exact() {
    let wv = first_order_weights(1.0, 0.5);
    let sigma_v2 = 0.04;
    let model = RobotModel {
        v: ActuatorModel::certain(wv, sigma_v2),
        omega: ActuatorModel::certain(first_order_weights(0.9, 0.3), 0.0),
    };
    let mean0 = State::new(1.0, -2.0, 0.0, 0.5, 0.0);
    let mut cov0 = Matrix5::zeros();
    cov0[(0, 0)] = 0.04;
    cov0[(1, 1)] = 0.01;
    cov0[(3, 3)] = 0.09;
    cov0[(0, 3)] = 0.03;
    cov0[(3, 0)] = 0.03;
    let commands = ramp_commands();

    for feedback in [Feedback::NONE, Feedback::PAPER] {
        // Closed form over (x, y, v).
        let a_v = 1.0 + DT * (wv[1] + wv[0] * feedback.k_v);
        let a = Matrix3::new(1.0, 0.0, DT, 0.0, 1.0, 0.0, 0.0, 0.0, a_v);
        let q = Matrix3::from_diagonal(&Vector3::new(0.0, 0.0, DT * DT * sigma_v2));
        let idx = [0usize, 1, 3];
        let mut p = Matrix3::from_fn(|i, j| cov0[(idx[i], idx[j])]);
        let mut m = mean0;
        let mut exact_means = vec![m];
        let mut exact_covs = vec![cov0];
        for u in &commands {
            p = a * p * a.transpose() + q;
            m = State::new(
                m[0] + DT * m[3],
                m[1],
                0.0,
                m[3] + DT * (wv[0] * u[0] + wv[1] * m[3]),
                0.0,
            );
            let mut c = Matrix5::zeros();
            for i in 0..3 {
                for j in 0..3 {
                    c[(idx[i], idx[j])] = p[(i, j)];
                }
            }
            exact_means.push(m);
            exact_covs.push(c);
        }

        let input = PropagationInput::new(mean0, cov0, model, &commands).with_feedback(feedback);
        let ekf = Ekf::new().trajectory(&input).unwrap();
        let ut = SigmaPoint::default().trajectory(&input).unwrap();
        for k in 0..=30 {
            assert!(
                rel_max_diff(&ekf.covs()[k], &exact_covs[k]) < 1e-12,
                "EKF cov at step {k}, {feedback:?}"
            );
            assert!(
                rel_max_diff(&ut.covs()[k], &exact_covs[k]) < 1e-12,
                "UT cov at step {k}, {feedback:?}"
            );
            assert!((ekf.means()[k] - exact_means[k]).amax() < 1e-12);
            assert!((ut.means()[k] - exact_means[k]).amax() < 1e-12);
            // The feedback-error std is the speed and heading std.
            assert!((ekf.feedback_std()[k][0] - exact_covs[k][(3, 3)].sqrt()).abs() < 1e-12);
            assert_eq!(ekf.feedback_std()[k][1], 0.0);
        }
        let mc = MonteCarlo::new(MC_SAMPLES, 11)
            .unwrap()
            .trajectory(&input)
            .unwrap();
        assert_mc_matches(&mc, &exact_means, &exact_covs, "straight line");
        // Heading and turn rate are certain and stay exactly so in every sample.
        for c in mc.covs() {
            for j in 0..5 {
                assert_eq!(c[(2, j)], 0.0);
                assert_eq!(c[(4, j)], 0.0);
            }
        }
    }
}

/// Uncertain command gain $w^v_0$ only ($w^v_1$ certain), no feedback: $v$ is linear in $w^v_0$,
/// so $[x, v, w^v_0]$ is exactly linear-Gaussian with
/// $F_k = [[1, dt, 0], [0, 1 + dt\,w_1, dt\,u_k], [0, 0, 1]]$. The same weight acts at every
/// step, so the variance it causes grows like $k^2$; carrying $\Sigma^{sw}$ reproduces that
/// exactly, the literal (22) (cross-covariance dropped each step) falls far short.
#[test]
fn uncertain_gain_is_exact_only_with_cross_covariance() {
    let wv = first_order_weights(1.0, 0.5);
    let (var_w0, sigma_v2) = (0.2_f64.powi(2), 0.01);
    let model = RobotModel {
        v: ActuatorModel {
            w: wv,
            w_cov: Matrix2::new(var_w0, 0.0, 0.0, 0.0),
            noise_var: sigma_v2,
        },
        omega: ActuatorModel::certain(first_order_weights(0.9, 0.3), 0.0),
    };
    let mean0 = State::new(0.0, 0.0, 0.0, 0.5, 0.0);
    let mut cov0 = Matrix5::zeros();
    cov0[(3, 3)] = 0.01;
    let commands = ramp_commands();

    let mut p = Matrix3::from_diagonal(&Vector3::new(0.0, 0.01, var_w0));
    let mut m = mean0;
    let mut exact_means = vec![m];
    let mut exact_covs = vec![cov0];
    for u in &commands {
        let f = Matrix3::new(
            1.0,
            DT,
            0.0,
            0.0,
            1.0 + DT * wv[1],
            DT * u[0],
            0.0,
            0.0,
            1.0,
        );
        let q = Matrix3::from_diagonal(&Vector3::new(0.0, DT * DT * sigma_v2, 0.0));
        p = f * p * f.transpose() + q;
        m = State::new(
            m[0] + DT * m[3],
            0.0,
            0.0,
            m[3] + DT * (wv[0] * u[0] + wv[1] * m[3]),
            0.0,
        );
        let mut c = Matrix5::zeros();
        let idx = [0usize, 3];
        for i in 0..2 {
            for j in 0..2 {
                c[(idx[i], idx[j])] = p[(i, j)];
            }
        }
        exact_means.push(m);
        exact_covs.push(c);
    }

    let input = PropagationInput::new(mean0, cov0, model, &commands);
    let ekf = Ekf::new().trajectory(&input).unwrap();
    let ut = SigmaPoint::default().trajectory(&input).unwrap();
    for k in 0..=30 {
        assert!(
            rel_max_diff(&ekf.covs()[k], &exact_covs[k]) < 1e-12,
            "EKF cov at step {k}"
        );
        assert!(
            rel_max_diff(&ut.covs()[k], &exact_covs[k]) < 1e-12,
            "UT cov at step {k}"
        );
        assert!((ut.means()[k] - exact_means[k]).amax() < 1e-12);
    }
    let mc = MonteCarlo::new(MC_SAMPLES, 12)
        .unwrap()
        .trajectory(&input)
        .unwrap();
    assert_mc_matches(&mc, &exact_means, &exact_covs, "uncertain gain");

    let literal = Ekf::without_cross_covariance().trajectory(&input).unwrap();
    let (exact_vx, literal_vx) = (exact_covs[30][(0, 0)], literal.covs()[30][(0, 0)]);
    let (exact_vv, literal_vv) = (exact_covs[30][(3, 3)], literal.covs()[30][(3, 3)]);
    eprintln!(
        "final var(x): exact {exact_vx:.4e}, literal (22) {literal_vx:.4e}; var(v): exact {exact_vv:.4e}, literal {literal_vv:.4e}"
    );
    assert!(
        literal_vx < 0.5 * exact_vx,
        "dropping the cross-covariance should underestimate var(x) badly"
    );
    assert!(literal_vv < exact_vv);
}
