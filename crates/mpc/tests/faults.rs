//! Faults on the controller side (`input_faults = "fallback"`): a non-finite measurement is
//! bridged by the plan's prediction, a run of them ends in a stop within the rate limits, an
//! invalid model is replaced by the last valid one; the command is always finite and within the
//! limits, and every event is counted.

mod common;

use common::static_model;
use fastslow_dynamics::{Input, RobotModel, State};
use fastslow_mpc::{InputFaultPolicy, MpcConfig, MpcController, MpcError};
use fastslow_sim::{Course, Plant, PlantConfig};

fn config(max_predicted_steps: usize) -> MpcConfig {
    MpcConfig {
        input_faults: InputFaultPolicy::Fallback,
        max_predicted_steps,
        ..MpcConfig::default()
    }
}

fn assert_command_ok(cfg: &MpcConfig, u: &Input, prev: &Input, what: &str) {
    let lim = &cfg.limits;
    assert!(u.iter().all(|x| x.is_finite()), "{what}: {u:?}");
    assert!(u[0].abs() <= lim.v_max + 1e-12 && u[1].abs() <= lim.omega_max + 1e-12);
    assert!(
        (u[0] - prev[0]).abs() <= lim.v_rate_max * cfg.dt + 1e-12,
        "{what}"
    );
    assert!(
        (u[1] - prev[1]).abs() <= lim.omega_rate_max * cfg.dt + 1e-12,
        "{what}"
    );
}

/// A measurement with NaN (all of it, or one component) for a few steps mid-run is bridged by
/// the prediction: the QP is still solved, the robot stays on the path, the events are counted.
#[test]
fn nan_measurements_are_bridged_by_the_prediction() {
    let course = Course::circle();
    let cfg = config(5);
    let mut mpc = MpcController::new(cfg.clone(), course.path().clone()).unwrap();
    let model = static_model();
    let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
    let mut prev = Input::zeros();
    let mut worst: f64 = 0.0;
    for k in 0..200 {
        let mut s = plant.measure();
        match k {
            60..=62 => s = State::from_element(f64::NAN),
            100 | 101 => s[2] = f64::INFINITY,
            _ => {}
        }
        let out = mpc.step(&s, &model).unwrap();
        assert_command_ok(&cfg, &out.command, &prev, &format!("step {k}"));
        let bad = (60..=62).contains(&k) || k == 100 || k == 101;
        assert_eq!(out.measurement_predicted, bad, "step {k}");
        assert!(!out.fallback && out.status.is_usable(), "step {k}");
        prev = out.command;
        plant.step(out.command).unwrap();
        worst = worst.max(plant.lateral_error().abs());
    }
    assert_eq!(mpc.stats().predicted_steps, 5);
    assert_eq!(mpc.stats().stops, 0);
    assert!(worst < 0.3, "largest lateral error {worst}");
}

/// More consecutive bad measurements than `max_predicted_steps`: the controller stops, both
/// commands falling towards zero at their rate limits, and recovers when measurements return.
#[test]
fn a_run_of_bad_measurements_ends_in_a_stop() {
    let course = Course::circle();
    let cfg = config(3);
    let dv = cfg.limits.v_rate_max * cfg.dt;
    let mut mpc = MpcController::new(cfg.clone(), course.path().clone()).unwrap();
    let model = static_model();
    let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
    let mut prev = Input::zeros();
    for k in 0..80 {
        let bad = (40..52).contains(&k);
        let s = if bad {
            State::from_element(f64::NAN)
        } else {
            plant.measure()
        };
        let out = mpc.step(&s, &model).unwrap();
        assert_command_ok(&cfg, &out.command, &prev, &format!("step {k}"));
        if (43..52).contains(&k) {
            // Stopping: speed falls by the rate limit each step (or is already zero).
            assert!(out.fallback && out.statuses.is_empty(), "step {k}");
            let expect = (prev[0].abs() - dv).max(0.0);
            assert!((out.command[0].abs() - expect).abs() < 1e-12, "step {k}");
            assert!(out.e_c.is_nan());
        }
        if k >= 55 {
            assert!(
                !out.fallback && out.status.is_usable(),
                "recovered, step {k}"
            );
        }
        prev = out.command;
        plant.step(out.command).unwrap();
    }
    assert_eq!(mpc.stats().predicted_steps, 3);
    assert_eq!(mpc.stats().stops, 9);
}

/// With no plan to predict from (the very first step), a bad measurement is a stop at once.
#[test]
fn a_bad_first_measurement_stops() {
    let course = Course::circle();
    let cfg = config(5);
    let mut mpc = MpcController::new(cfg.clone(), course.path().clone()).unwrap();
    mpc.set_last_command(&Input::new(1.0, 0.3));
    let out = mpc
        .step(&State::from_element(f64::NAN), &static_model())
        .unwrap();
    assert_command_ok(&cfg, &out.command, &Input::new(1.0, 0.3), "first step");
    assert!((out.command[0] - 0.75).abs() < 1e-12 && (out.command[1] - 0.0).abs() < 1e-12);
    assert_eq!(mpc.stats().stops, 1);
}

/// An invalid model (NaN weights, a covariance that is not PSD) is replaced by the last valid
/// one; with no valid model yet, the controller stops. The default policy still refuses both.
#[test]
fn invalid_models_are_replaced_or_stop() {
    let course = Course::circle();
    let cfg = config(5);
    let good = static_model();
    let mut nan = good;
    nan.v.w[0] = f64::NAN;
    let mut not_psd: RobotModel = good;
    not_psd.omega.w_cov[(1, 1)] = -1.0;

    let mut mpc = MpcController::new(cfg.clone(), course.path().clone()).unwrap();
    let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
    let first = mpc.step(&plant.measure(), &nan).unwrap();
    assert!(first.fallback && first.model_replaced && first.command.iter().all(|v| v.is_finite()));
    assert_eq!(mpc.stats().stops, 1);
    let mut prev = first.command;
    plant.step(first.command).unwrap();
    for k in 0..60 {
        let model = match k {
            20..=24 => nan,
            30 => not_psd,
            _ => good,
        };
        let out = mpc.step(&plant.measure(), &model).unwrap();
        assert_command_ok(&cfg, &out.command, &prev, &format!("step {k}"));
        assert_eq!(out.model_replaced, (20..=24).contains(&k) || k == 30);
        assert!(!out.fallback && out.status.is_usable(), "step {k}");
        prev = out.command;
        plant.step(out.command).unwrap();
    }
    assert_eq!(mpc.stats().bad_models, 7);

    let mut strict = MpcController::new(MpcConfig::default(), course.path().clone()).unwrap();
    assert!(matches!(
        strict.step(&plant.measure(), &nan),
        Err(MpcError::Input(_))
    ));
    assert!(matches!(
        strict.step(&State::from_element(f64::NAN), &good),
        Err(MpcError::Input(_))
    ));
}

/// The configuration names a prediction window longer than the horizon.
#[test]
fn max_predicted_steps_is_checked() {
    let cfg = MpcConfig {
        max_predicted_steps: 31,
        ..config(5)
    };
    let err = cfg.check().unwrap_err().to_string();
    assert!(err.contains("max_predicted_steps"), "{err}");
    // Unused (and so not checked) with the default policy: short horizons stay valid.
    let short = MpcConfig {
        horizon: 3,
        ..MpcConfig::default()
    };
    short.check().unwrap();
}

mod random_faults {
    use super::*;
    use proptest::prelude::*;

    /// One step's fault: which measurement components are replaced (bit mask), by what
    /// (NaN, +∞, −∞), and whether the model is corrupted.
    fn arb_fault() -> impl Strategy<Value = (u8, u8, bool)> {
        (0u8..32, 0u8..3, proptest::bool::weighted(0.2))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]

        /// Random bursts of non-finite measurement components and invalid models over a run:
        /// with the fallback policy every step returns `Ok` with a finite command within the
        /// actuator and rate limits.
        #[test]
        fn random_bad_input_never_fails(
            faults in proptest::collection::vec(proptest::option::weighted(0.3, arb_fault()), 40),
            max_predicted in 0usize..6,
        ) {
            let course = Course::circle();
            let cfg = config(max_predicted);
            let mut mpc = MpcController::new(cfg.clone(), course.path().clone()).unwrap();
            let good = static_model();
            let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
            let mut prev = Input::zeros();
            for fault in &faults {
                let mut s = plant.measure();
                let mut model = good;
                if let Some((mask, kind, bad_model)) = *fault {
                    let v = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY][kind as usize];
                    for i in 0..5 {
                        if mask & (1 << i) != 0 {
                            s[i] = v;
                        }
                    }
                    if bad_model {
                        model.omega.w[1] = v;
                    }
                }
                let out = mpc.step(&s, &model);
                prop_assert!(out.is_ok(), "{:?}", out.err());
                let out = out.unwrap();
                let lim = &cfg.limits;
                let u = out.command;
                prop_assert!(u.iter().all(|x| x.is_finite()));
                prop_assert!(u[0].abs() <= lim.v_max + 1e-12 && u[1].abs() <= lim.omega_max + 1e-12);
                prop_assert!((u[0] - prev[0]).abs() <= lim.v_rate_max * cfg.dt + 1e-12);
                prop_assert!((u[1] - prev[1]).abs() <= lim.omega_rate_max * cfg.dt + 1e-12);
                prev = u;
                plant.step(u).unwrap();
            }
        }
    }
}
