//! Getting started with `fastslow-blr`: fit one actuator model by weighted Bayesian linear
//! regression, read its Student-t predictive, then update it point by point and adapt it fast.
//!
//! `cargo run --release -p fastslow-blr --example blr_getting_started`

use fastslow_blr::{Nig, SuffStats};
use nalgebra::{Matrix2, Vector2};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // The model of one actuator: rate y = w^T x + noise, with x = [command, measured speed].
    // A first-order lag with gain 0.9 and time constant 0.5 s has w = [0.9/0.5, -1/0.5].
    let w_true = Vector2::new(1.8, -2.0);
    // Deterministic "measurements" (no RNG needed): a slowly varying command and speed.
    let data: Vec<(Vector2<f64>, f64)> = (0..200)
        .map(|i| {
            let t = i as f64 * 0.1;
            // A command that steps between levels and a speed that lags behind it would be
            // collinear; vary both independently so that each weight is identifiable.
            let x = Vector2::new(1.5 + (0.7 * t).sin(), 1.2 + 0.8 * (0.23 * t + 1.0).cos());
            let noise = 0.05 * (7.3 * t).sin(); // stands in for sensor noise
            (x, w_true.dot(&x) + noise)
        })
        .collect();

    // The prior: nominal weights w0 (a gain of 1.0, tau 0.4 s), noise variance 0.01, worth
    // N0 = 20 points whose regressors have second moment M (so V0^-1 = N0 M).
    let m = Matrix2::new(2.5, 2.2, 2.2, 2.5);
    let prior = Nig::from_strength(Vector2::new(2.5, -2.5), 0.01, 20.0, m)?;

    // A weighted fit, eqs. (8)-(11): the older half counts half (weight l = 0.5).
    let stats = SuffStats::from_points(
        data.iter()
            .enumerate()
            .map(|(i, (x, y))| (x, *y, if i < 100 { 0.5 } else { 1.0 })),
    )?;
    let post = prior.posterior(&stats)?;
    println!(
        "prior mean      w0 = [{:.3}, {:.3}]",
        prior.mean()[0],
        prior.mean()[1]
    );
    println!(
        "posterior mean  wN = [{:.3}, {:.3}]  (true [1.8, -2.0])",
        post.mean()[0],
        post.mean()[1]
    );
    println!("noise variance  bN/aN = {:.5}", post.noise_var());

    // The Student-t posterior predictive (13) of the rate at a new regressor.
    let x_new = Vector2::new(2.0, 1.0);
    let pred = post.predictive(&x_new);
    println!(
        "predictive at x = [2, 1]: mean {:.3}, std {:.3}, dof {:.0} (true mean {:.3})",
        pred.loc,
        pred.std_dev(),
        pred.dof,
        w_true.dot(&x_new)
    );

    // The same posterior, recursively: one rank-one update per point gives the batch answer.
    let mut rec = prior;
    for (i, (x, y)) in data.iter().enumerate() {
        rec.update(x, *y, if i < 100 { 0.5 } else { 1.0 })?;
    }
    println!(
        "recursive == batch: max |dw| = {:.1e}",
        (rec.mean() - post.mean()).amax()
    );

    // Fast adaptation (Sec. IV-B.1): update with the newest point, then re-weight (14)-(15) so
    // the model always counts as N0 points and forgets old data. The actuator changes half-way
    // (the gain drops to 0.6: w = [1.2, -2.0]); the fast model follows it.
    let w_changed = Vector2::new(1.2, -2.0);
    let mut fast = prior;
    for (i, (x, _)) in data.iter().enumerate() {
        let w = if i < 100 { w_true } else { w_changed };
        fast.adapt(x, w.dot(x), 20.0)?;
        if i == 99 || i == 199 {
            let w = fast.mean();
            // 2a stays at about N0: the model never counts more than N0 points.
            println!(
                "fast model after {:3} points: w = [{:.3}, {:.3}], 2a = {:.1}",
                i + 1,
                w[0],
                w[1],
                fast.dof()
            );
        }
    }
    Ok(())
}
