//! Per-stage models (`PropagationInput::stage_models`): one draw of the weights, fully
//! correlated along the horizon, $\mathbf w_k = \bar{\mathbf w}_k + L_k\boldsymbol\xi$.
//! Checked: equal stages reproduce the single model; a change from some stage on leaves the
//! steps before it untouched; the EKF agrees with a large Monte Carlo under weights that vary
//! along the horizon; bad stage models are errors.

mod common;

use common::{grizzly_model, initial_belief, position_rel_error, weaving_commands};
use fastslow_dynamics::{RobotModel, first_order_weights};
use fastslow_propagate::{
    Ekf, Feedback, MonteCarlo, PropagateError, PropagationInput, Propagator, SigmaPoint, Trajectory,
};

fn propagators() -> Vec<Box<dyn Propagator>> {
    vec![
        Box::new(Ekf::new()),
        Box::new(Ekf::without_cross_covariance()),
        Box::new(SigmaPoint::default()),
        Box::new(MonteCarlo::new(500, 11).unwrap()),
    ]
}

/// Largest entry-wise difference of means and covariances, relative to the entry's size.
fn rel_diff(a: &Trajectory, b: &Trajectory) -> f64 {
    let mut worst = 0.0_f64;
    for (x, y) in a.means().iter().zip(b.means()) {
        for (p, q) in x.iter().zip(y.iter()) {
            worst = worst.max((p - q).abs() / (1.0 + q.abs()));
        }
    }
    for (x, y) in a.covs().iter().zip(b.covs()) {
        let scale = y.amax().max(1e-300);
        worst = worst.max((x - y).amax() / scale);
    }
    worst
}

#[test]
fn equal_stages_reproduce_the_single_model() {
    let (mean, cov) = initial_belief();
    let commands = weaving_commands();
    let model = grizzly_model(0.1, 0.1);
    let stages = vec![model; commands.len()];
    let single = PropagationInput::new(mean, cov, model, &commands).with_feedback(Feedback::PAPER);
    let staged = single.with_stage_models(&stages);
    for mut p in propagators() {
        let a = p.trajectory(&single).unwrap();
        let b = p.trajectory(&staged).unwrap();
        let d = rel_diff(&b, &a);
        if p.name() == "monte-carlo" {
            // Same draws and the same arithmetic: bit for bit.
            assert_eq!(a, b, "monte-carlo");
        } else {
            assert!(d < 1e-12, "{}: relative difference {d:e}", p.name());
        }
        // The test can fail: the weight uncertainty matters here.
        assert!(a.covs()[30][(1, 1)] > 1e-4, "{}", p.name());
    }
}

/// A model that differs from `base` in the turn-rate gain (0.9 → `gain`) and its uncertainty.
fn icy(base: &RobotModel, gain: f64, rel_sd: f64) -> RobotModel {
    let mut m = *base;
    let w = first_order_weights(gain, 0.3);
    m.omega.w = w;
    m.omega.w_cov = common::weight_cov(w, rel_sd, -0.9);
    m.omega.noise_var *= 2.0;
    m
}

#[test]
fn a_change_from_stage_j_leaves_earlier_steps_unchanged() {
    let (mean, cov) = initial_belief();
    let commands = weaving_commands();
    let base = grizzly_model(0.1, 0.1);
    let j = 12;
    let mut stages = vec![base; commands.len()];
    for m in &mut stages[j..] {
        *m = icy(&base, 0.45, 0.2);
    }
    let single = PropagationInput::new(mean, cov, base, &commands).with_feedback(Feedback::PAPER);
    let staged = single.with_stage_models(&stages);
    for mut p in propagators() {
        let a = p.trajectory(&single).unwrap();
        let b = p.trajectory(&staged).unwrap();
        // Entries 0..=j are the belief before stage j's model acts.
        for k in 0..=j {
            let dm = (a.means()[k] - b.means()[k]).amax();
            let dc = (a.covs()[k] - b.covs()[k]).amax() / a.covs()[k].amax().max(1e-300);
            assert!(
                dm < 1e-12 && dc < 1e-12,
                "{} step {k}: {dm:e} {dc:e}",
                p.name()
            );
        }
        // From stage j on the lower gain slows the turn and the larger uncertainty widens the
        // heading spread.
        let k = commands.len();
        assert!(
            (a.means()[k] - b.means()[k]).amax() > 1e-3,
            "{}: the stage models had no effect on the mean",
            p.name()
        );
        assert!(
            b.covs()[k][(2, 2)] > 1.2 * a.covs()[k][(2, 2)],
            "{}: heading variance {} vs {}",
            p.name(),
            b.covs()[k][(2, 2)],
            a.covs()[k][(2, 2)]
        );
    }
}

/// Weights that drift along the horizon (the gain falls linearly 0.9 → 0.5, the uncertainty
/// grows): the EKF and the sigma-point propagator on $[s; \xi]$ agree with 50,000 Monte Carlo
/// samples of the same fully correlated draw.
#[test]
fn ekf_agrees_with_monte_carlo_under_drifting_stage_models() {
    let (mean, cov) = initial_belief();
    let commands = weaving_commands();
    let base = grizzly_model(0.05, 0.1);
    let n = commands.len();
    let stages: Vec<RobotModel> = (0..n)
        .map(|k| {
            let t = k as f64 / (n - 1) as f64;
            icy(&base, 0.9 - 0.4 * t, 0.05 + 0.05 * t)
        })
        .collect();
    let input = PropagationInput::new(mean, cov, base, &commands)
        .with_feedback(Feedback::PAPER)
        .with_stage_models(&stages);
    let reference = MonteCarlo::new(50_000, 7)
        .unwrap()
        .trajectory(&input)
        .unwrap();
    let ekf = Ekf::new().trajectory(&input).unwrap();
    let ut = SigmaPoint::default().trajectory(&input).unwrap();
    let e_ekf = position_rel_error(&ekf.covs()[n], &reference.covs()[n]);
    let e_ut = position_rel_error(&ut.covs()[n], &reference.covs()[n]);
    assert!(
        e_ekf < 0.03,
        "EKF position covariance {:.2} % off",
        100.0 * e_ekf
    );
    assert!(
        e_ut < 0.03,
        "sigma-point position covariance {:.2} % off",
        100.0 * e_ut
    );
    // Redrawing the weights per stage (no cross-covariance) is measurably further off.
    let nc = Ekf::without_cross_covariance().trajectory(&input).unwrap();
    let e_nc = position_rel_error(&nc.covs()[n], &reference.covs()[n]);
    assert!(e_nc > 2.0 * e_ekf, "ekf-no-cross {e_nc} vs ekf {e_ekf}");
}

#[test]
fn bad_stage_models_are_errors() {
    let (mean, cov) = initial_belief();
    let commands = weaving_commands();
    let model = grizzly_model(0.1, 0.1);
    let short = vec![model; commands.len() - 1];
    let input = PropagationInput::new(mean, cov, model, &commands).with_stage_models(&short);
    let mut bad = vec![model; commands.len()];
    bad[7].omega.w_cov[(0, 0)] = -1.0;
    let invalid = PropagationInput::new(mean, cov, model, &commands).with_stage_models(&bad);
    for mut p in propagators() {
        assert!(matches!(
            p.trajectory(&input),
            Err(PropagateError::StageModelsMismatch {
                models: 29,
                commands: 30
            })
        ));
        assert!(matches!(
            p.trajectory(&invalid),
            Err(PropagateError::InvalidStageModel {
                stage: 7,
                actuator: "omega"
            })
        ));
    }
}
