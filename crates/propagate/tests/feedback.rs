//! The ancillary feedback (32) with the paper's gains $K_v = K_\theta = -5$ limits the growth
//! of the predicted lateral (and total position) uncertainty, in all three propagators.

mod common;

use common::{grizzly_model, initial_belief, lateral_var, weaving_commands};
use fastslow_propagate::{
    Ekf, Feedback, MonteCarlo, PropagationInput, Propagator, SigmaPoint, Trajectory,
};

fn propagators() -> Vec<Box<dyn Propagator>> {
    vec![
        Box::new(Ekf::new()),
        Box::new(SigmaPoint::default()),
        Box::new(MonteCarlo::new(20_000, 5).unwrap()),
    ]
}

/// Growth of the lateral variance over the horizon, measured normal to the final mean heading.
fn lateral_growth(t: &Trajectory) -> f64 {
    let theta = t.means()[30][2];
    lateral_var(&t.covs()[30], theta) - lateral_var(&t.covs()[0], theta)
}

/// Measured ratios (with / without feedback) at 10 % weight uncertainty: 0.007-0.008 for the
/// growth of the lateral variance (the heading loop nearly freezes it) and 0.13 for the final
/// position trace (the along-track spread is reduced less: the speed loop corrects the speed,
/// not the distance travelled). Required: a factor 20 on the lateral growth, 3 on the trace.
#[test]
fn paper_gains_reduce_lateral_uncertainty_growth() {
    let (mean, cov) = initial_belief();
    let commands = weaving_commands();
    let model = grizzly_model(0.1, 0.1);
    let open = PropagationInput::new(mean, cov, model, &commands);
    let closed = open.with_feedback(Feedback::PAPER);
    for mut p in propagators() {
        let a = p.trajectory(&open).unwrap();
        let b = p.trajectory(&closed).unwrap();
        let (ga, gb) = (lateral_growth(&a), lateral_growth(&b));
        let trace = |t: &Trajectory| t.covs()[30][(0, 0)] + t.covs()[30][(1, 1)];
        eprintln!(
            "{}: lateral growth {ga:.3e} -> {gb:.3e} ({:.3}), position trace ratio {:.3}",
            p.name(),
            gb / ga,
            trace(&b) / trace(&a)
        );
        assert!(ga > 0.0);
        assert!(gb < ga / 20.0, "{}: {gb} vs {ga}", p.name());
        assert!(trace(&b) < trace(&a) / 3.0, "{}", p.name());
        // The feedback keeps the heading and speed spread bounded: below the open-loop spread
        // at every step after the first few.
        for k in 5..=30 {
            assert!(
                b.feedback_std()[k][0] < a.feedback_std()[k][0],
                "{} speed at {k}",
                p.name()
            );
            assert!(
                b.feedback_std()[k][1] < a.feedback_std()[k][1],
                "{} heading at {k}",
                p.name()
            );
        }
    }
}

/// The error standard deviations for the input tightening (26): the speed and heading standard
/// deviations of the belief for the EKF, the RMS deviation from the nominal trajectory for
/// Monte Carlo, and `command_std` scales them by the gains.
#[test]
fn feedback_error_std_feeds_the_input_tightening() {
    let (mean, cov) = initial_belief();
    let commands = weaving_commands();
    let input = PropagationInput::new(mean, cov, grizzly_model(0.1, 0.1), &commands)
        .with_feedback(Feedback::PAPER);
    let ekf = Ekf::new().trajectory(&input).unwrap();
    let mc = MonteCarlo::new(20_000, 9)
        .unwrap()
        .trajectory(&input)
        .unwrap();
    for k in 0..=30 {
        let c = &ekf.covs()[k];
        assert!((ekf.feedback_std()[k][0] - c[(3, 3)].sqrt()).abs() < 1e-15);
        assert!((ekf.feedback_std()[k][1] - c[(2, 2)].sqrt()).abs() < 1e-15);
        let cs = ekf.command_std(k, &Feedback::PAPER);
        assert!((cs[0] - 5.0 * c[(3, 3)].sqrt()).abs() < 1e-14);
        assert!((cs[1] - 5.0 * c[(2, 2)].sqrt()).abs() < 1e-14);
        // RMS about the nominal is at least the sample std (up to the M-1 vs M convention).
        let m = &mc.covs()[k];
        assert!(mc.feedback_std()[k][0] >= (m[(3, 3)] * (1.0 - 1.0 / 20_000.0)).sqrt() - 1e-15);
        // And close to the EKF's value (10 % at the small uncertainty of this scenario).
        if k > 0 {
            let r = mc.feedback_std()[k][0] / ekf.feedback_std()[k][0];
            assert!((r - 1.0).abs() < 0.1, "speed error std ratio {r} at {k}");
        }
    }
}
