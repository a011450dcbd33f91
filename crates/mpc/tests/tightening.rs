//! The chance-constraint tightening (24), (26): a Gaussian error at the tightened bound violates
//! the true bound with probability $\epsilon = 1 - \Phi(r)$, checked by seeded Monte Carlo
//! within a binomial bound.

use fastslow_dynamics::{Input, State};
use fastslow_mpc::uncertainty::{sigma_along, violation_probability};
use fastslow_propagate::{Ekf, Feedback, Matrix5, PropagationInput, Propagator};
use nalgebra::{SMatrix, Vector5};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

const SAMPLES: usize = 40_000;

/// Allowed count: $N\epsilon \pm 4\sqrt{N\epsilon(1-\epsilon)}$ (a 4-sigma binomial band: a
/// correct tightening fails this with probability below $10^{-4}$).
fn band(eps: f64) -> (f64, f64) {
    let n = SAMPLES as f64;
    let sd = (n * eps * (1.0 - eps)).sqrt();
    (n * eps - 4.0 * sd, n * eps + 4.0 * sd)
}

#[test]
fn gaussian_quantiles() {
    // Φ(1) = 0.841344746, Φ(2) = 0.977249868, Φ(0) = 0.5.
    assert!((violation_probability(1.0) - (1.0 - 0.841_344_746)).abs() < 1e-7);
    assert!((violation_probability(2.0) - (1.0 - 0.977_249_868)).abs() < 1e-7);
    assert!((violation_probability(0.0) - 0.5).abs() < 1e-7);
}

/// Contouring (24): positions drawn from $\mathcal N(\bar p, \Sigma)$ with the mean's contouring
/// error at the tightened limit $e^{c,max} - r^c\sigma^c$; the fraction beyond $e^{c,max}$ is
/// $\epsilon_c$.
#[test]
fn contouring_tightening_has_the_stated_violation_rate() {
    let mut rng = StdRng::seed_from_u64(7);
    let normal = Normal::new(0.0, 1.0).unwrap();
    // A PSD covariance with correlated position block (as the propagation produces).
    let l = SMatrix::<f64, 5, 5>::from_fn(|i, j| {
        if j <= i {
            0.1 + 0.05 * ((i * 5 + j) as f64).sin()
        } else {
            0.0
        }
    });
    let cov: Matrix5 = l * l.transpose();
    let chol = cov.cholesky().unwrap().l();
    let phi = 0.7f64;
    let n = [-phi.sin(), phi.cos()];
    let e_max = 2.0;
    for r_c in [1.0, 2.0] {
        let sigma = sigma_along(&cov, n);
        let mean_ec = e_max - r_c * sigma;
        let mut violations = 0usize;
        for _ in 0..SAMPLES {
            let z = Vector5::from_fn(|_, _| normal.sample(&mut rng));
            let dp = chol * z;
            let ec = mean_ec + n[0] * dp[0] + n[1] * dp[1];
            if ec > e_max {
                violations += 1;
            }
        }
        let eps = violation_probability(r_c);
        let (lo, hi) = band(eps);
        let c = violations as f64;
        assert!(
            c <= hi,
            "r_c = {r_c}: {violations} violations, at most {hi:.0} allowed"
        );
        assert!(
            c >= lo,
            "r_c = {r_c}: {violations} violations, tightening too conservative (< {lo:.0})"
        );
    }
}

/// Inputs (26): the applied command $u^{ff} + K e$ with $e \sim \mathcal N(0, \sigma_e^2)$ from
/// the EKF under the feedback (32), the feed-forward at $u_{max} - r\lvert K\rvert\sigma_e$:
/// the fraction above $u_{max}$ is $\epsilon_u$.
#[test]
fn input_tightening_has_the_stated_violation_rate() {
    use fastslow_dynamics::{ActuatorModel, RobotModel, first_order_weights};
    use nalgebra::{Matrix2, Vector2};
    let act = ActuatorModel {
        w: first_order_weights(0.9, 0.4),
        w_cov: Matrix2::from_diagonal(&Vector2::new(0.02, 0.02)),
        noise_var: 0.05,
    };
    let model = RobotModel { v: act, omega: act };
    let cmds = vec![Input::new(2.0, 0.3); 30];
    let fb = Feedback::PAPER;
    let input = PropagationInput::new(
        State::new(0.0, 0.0, 0.0, 1.8, 0.2),
        Matrix5::zeros(),
        model,
        &cmds,
    )
    .with_feedback(fb);
    let traj = Ekf::new().trajectory(&input).unwrap();
    let mut rng = StdRng::seed_from_u64(11);
    let u_max = 3.0;
    for (k, r) in [(5usize, 1.0), (20, 1.0), (20, 2.0)] {
        let std = traj.command_std(k, &fb);
        for i in 0..2 {
            assert!(
                std[i] > 0.0,
                "step {k} input {i}: the feedback has uncertainty to act on"
            );
            let ff = u_max - r * std[i];
            let normal = Normal::new(0.0, std[i]).unwrap();
            let violations = (0..SAMPLES)
                .filter(|_| ff + normal.sample(&mut rng) > u_max)
                .count() as f64;
            let (lo, hi) = band(violation_probability(r));
            assert!(
                violations <= hi && violations >= lo,
                "k {k}, r {r}, input {i}: {violations} not in [{lo:.0}, {hi:.0}]"
            );
        }
    }
}
