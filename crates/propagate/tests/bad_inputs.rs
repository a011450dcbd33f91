//! Bad inputs are errors naming what is wrong, never panics, for every propagator.

mod common;

use common::{grizzly_model, initial_belief, weaving_commands};
use fastslow_dynamics::Input;
use fastslow_propagate::{
    Ekf, Feedback, MonteCarlo, PropagateError, PropagationInput, Propagator, SigmaPoint,
    Trajectory, propagator_by_name,
};

fn all() -> Vec<Box<dyn Propagator>> {
    vec![
        Box::new(Ekf::new()),
        Box::new(Ekf::without_cross_covariance()),
        Box::new(SigmaPoint::default()),
        Box::new(MonteCarlo::new(50, 1).unwrap()),
    ]
}

fn expect(input: &PropagationInput<'_>, horizon: usize, check: impl Fn(&PropagateError) -> bool) {
    for mut p in all() {
        let mut out = Trajectory::new(horizon);
        let err = p.propagate(input, &mut out).expect_err(p.name());
        assert!(check(&err), "{}: unexpected error {err:?}", p.name());
        assert!(!err.to_string().is_empty());
    }
}

#[test]
fn non_finite_mean_is_an_error() {
    let (mut mean, cov) = initial_belief();
    mean[2] = f64::NAN;
    let c = weaving_commands();
    let input = PropagationInput::new(mean, cov, grizzly_model(0.1, 0.1), &c);
    expect(&input, 30, |e| {
        matches!(e, PropagateError::NonFiniteMean { index: 2, .. })
    });
    mean[2] = f64::INFINITY;
    let input = PropagationInput::new(mean, cov, grizzly_model(0.1, 0.1), &c);
    expect(&input, 30, |e| {
        matches!(e, PropagateError::NonFiniteMean { index: 2, .. })
    });
}

#[test]
fn bad_covariances_are_errors() {
    let (mean, cov) = initial_belief();
    let c = weaving_commands();
    let m = grizzly_model(0.1, 0.1);
    let mut nan = cov;
    nan[(1, 3)] = f64::NAN;
    expect(&PropagationInput::new(mean, nan, m, &c), 30, |e| {
        matches!(
            e,
            PropagateError::NonFiniteCovariance { row: 1, col: 3, .. }
        )
    });
    let mut asym = cov;
    asym[(0, 1)] = 1e-4;
    expect(&PropagationInput::new(mean, asym, m, &c), 30, |e| {
        matches!(
            e,
            PropagateError::AsymmetricCovariance { row: 0, col: 1, .. }
        )
    });
    let mut negative = cov;
    negative[(4, 4)] = -1e-3;
    expect(&PropagationInput::new(mean, negative, m, &c), 30, |e| {
        matches!(e, PropagateError::NotPositiveSemiDefinite { index: 4, .. })
    });
    // Symmetric, positive diagonal, but a correlation above one.
    let mut indefinite = cov;
    indefinite[(0, 1)] = 2.0 * cov[(0, 0)];
    indefinite[(1, 0)] = 2.0 * cov[(0, 0)];
    expect(&PropagationInput::new(mean, indefinite, m, &c), 30, |e| {
        matches!(e, PropagateError::NotPositiveSemiDefinite { .. })
    });
}

#[test]
fn bad_models_are_errors() {
    let (mean, cov) = initial_belief();
    let c = weaving_commands();
    let mut m = grizzly_model(0.1, 0.1);
    m.v.noise_var = -1.0;
    expect(&PropagationInput::new(mean, cov, m, &c), 30, |e| {
        matches!(e, PropagateError::InvalidModel { actuator: "v" })
    });
    let mut m = grizzly_model(0.1, 0.1);
    m.omega.w[0] = f64::NAN;
    expect(&PropagationInput::new(mean, cov, m, &c), 30, |e| {
        matches!(e, PropagateError::InvalidModel { actuator: "omega" })
    });
    let mut m = grizzly_model(0.1, 0.1);
    m.omega.w_cov[(0, 0)] = -0.1;
    expect(&PropagationInput::new(mean, cov, m, &c), 30, |e| {
        matches!(e, PropagateError::InvalidModel { actuator: "omega" })
    });
}

#[test]
fn bad_commands_gains_and_time_steps_are_errors() {
    let (mean, cov) = initial_belief();
    let m = grizzly_model(0.1, 0.1);
    let mut c = weaving_commands();
    c[17] = Input::new(1.0, f64::NAN);
    expect(&PropagationInput::new(mean, cov, m, &c), 30, |e| {
        matches!(e, PropagateError::NonFiniteCommand { step: 17 })
    });
    let c = weaving_commands();
    let fb = Feedback {
        k_v: f64::NAN,
        k_theta: -5.0,
    };
    expect(
        &PropagationInput::new(mean, cov, m, &c).with_feedback(fb),
        30,
        |e| matches!(e, PropagateError::NonFiniteGain { .. }),
    );
    for dt in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        expect(
            &PropagationInput::new(mean, cov, m, &c).with_dt(dt),
            30,
            |e| matches!(e, PropagateError::InvalidTimeStep(_)),
        );
    }
}

#[test]
fn mismatched_lengths_are_errors() {
    let (mean, cov) = initial_belief();
    let c = weaving_commands();
    let input = PropagationInput::new(mean, cov, grizzly_model(0.1, 0.1), &c);
    for horizon in [0, 29, 31] {
        expect(&input, horizon, |e| {
            matches!(e, PropagateError::HorizonMismatch { commands: 30, .. })
        });
    }
}

/// An absurd gain makes the closed loop overflow: reported, not passed on as infinities.
#[test]
fn overflow_is_an_error_not_a_nan() {
    let (mean, cov) = initial_belief();
    let c = weaving_commands();
    let fb = Feedback {
        k_v: -1e200,
        k_theta: -5.0,
    };
    let input = PropagationInput::new(mean, cov, grizzly_model(0.1, 0.1), &c).with_feedback(fb);
    expect(&input, 30, |e| {
        matches!(
            e,
            PropagateError::NonFiniteResult { .. }
                | PropagateError::LostPositiveDefiniteness { .. }
        )
    });
}

#[test]
fn bad_constructors_are_errors() {
    assert_eq!(
        MonteCarlo::new(1, 0).unwrap_err(),
        PropagateError::TooFewSamples(1)
    );
    assert_eq!(
        MonteCarlo::new(0, 0).unwrap_err(),
        PropagateError::TooFewSamples(0)
    );
    assert!(matches!(
        propagator_by_name("kalman", 0),
        Err(PropagateError::UnknownPropagator(_))
    ));
    for name in ["ekf", "ekf-no-cross", "sigma-point", "monte-carlo"] {
        assert_eq!(propagator_by_name(name, 0).unwrap().name(), name);
    }
}

/// An empty command sequence is valid: the trajectory is the initial belief alone.
#[test]
fn empty_horizon_returns_the_initial_belief() {
    let (mean, cov) = initial_belief();
    let input = PropagationInput::new(mean, cov, grizzly_model(0.1, 0.1), &[]);
    for mut p in all() {
        let t = p.trajectory(&input).unwrap();
        assert_eq!(t.horizon(), 0);
        // Monte Carlo reports sample statistics at step 0 too.
        if p.name() == "monte-carlo" {
            assert!((t.means()[0] - mean).amax() < 0.05);
        } else {
            assert_eq!(t.means()[0], mean);
            assert_eq!(t.covs()[0], cov);
        }
    }
}
