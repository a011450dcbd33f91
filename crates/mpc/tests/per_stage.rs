//! Per-stage models (`HorizonModel::PerStage`): the controller rolls out, linearises and
//! propagates stage k with stage k's model.
//! - all stages equal: the plans of the single model, to round-off (60 closed-loop steps: EKF
//!   within 1e-12, measured 7e-18; sigma-point within 1e-9, measured 3e-11, from the Cholesky
//!   factor of the stacked covariance taken in other coordinates);
//! - later stages with another model: the plan changes on those stages (their commands, the
//!   tube's width) and hardly before them (the QP couples the stages only through the rate
//!   limits and the state where the model changes);
//! - a wrong number of stage models or an invalid one is an input error (or, with the `fallback`
//!   policy, replaced by the last valid model).

mod common;

use common::static_model;
use fastslow_dynamics::{RobotModel, first_order_weights};
use fastslow_mpc::{HorizonModel, InputFaultPolicy, MpcConfig, MpcController, MpcError};
use fastslow_sim::{Course, Plant, PlantConfig};

/// Largest difference between two plans (states, inputs, progress).
fn plan_diff(a: &MpcController, b: &MpcController) -> f64 {
    let mut d = 0.0_f64;
    for (x, y) in a.plan().iter().zip(b.plan()) {
        d = d.max((x - y).amax());
    }
    for (x, y) in a.plan_inputs().iter().zip(b.plan_inputs()) {
        d = d.max((x - y).amax());
    }
    for (x, y) in a.plan_progress().iter().zip(b.plan_progress()) {
        d = d.max((x - y).abs());
    }
    d
}

#[test]
fn equal_stages_give_the_single_models_plans() {
    let course = Course::circle();
    let model = static_model();
    for (propagator, rti, tol) in [
        ("ekf", false, 1e-12),
        ("ekf", true, 1e-12),
        ("sigma-point", false, 1e-9),
    ] {
        let cfg = MpcConfig {
            propagator: propagator.into(),
            rti,
            // Tightening active, so the propagated covariance reaches the plan.
            e_c_max: 0.3,
            initial_cov_diag: [1e-4, 1e-4, 1e-4, 1e-4, 1e-4],
            ..MpcConfig::default()
        };
        let stages = vec![model; cfg.horizon];
        let mut single = MpcController::new(cfg.clone(), course.path().clone()).unwrap();
        let mut staged = MpcController::new(cfg, course.path().clone()).unwrap();
        let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
        let mut worst = 0.0_f64;
        for _ in 0..60 {
            let s = plant.measure();
            let a = single.step(&s, &model).unwrap();
            let b = staged.step(&s, &stages).unwrap();
            assert!(a.status.is_usable() && b.status.is_usable());
            worst = worst.max((a.command - b.command).amax());
            worst = worst.max(plan_diff(&single, &staged));
            worst = worst.max((a.sigma_ec_max - b.sigma_ec_max).abs());
            // Drive with the single model's command so both see the same states.
            plant.step(a.command).unwrap();
        }
        assert!(
            worst < tol,
            "{propagator}, rti {rti}: per-stage (all equal) vs single differ by {worst:e}"
        );
    }
}

/// `base` with the turn-rate gain scaled by `factor` (an icy patch ahead) and a larger weight
/// uncertainty.
fn icy(base: &RobotModel, factor: f64) -> RobotModel {
    let mut m = *base;
    let (k, tau) = (-m.omega.w[0] / m.omega.w[1], 0.3);
    let w = first_order_weights(factor * k, tau);
    m.omega.w = w;
    m.omega.w_cov *= 4.0;
    m
}

#[test]
fn later_stages_with_another_model_change_the_later_plan() {
    let course = Course::circle();
    let model = static_model();
    let cfg = MpcConfig {
        e_c_max: 0.3,
        ..MpcConfig::default()
    };
    let n = cfg.horizon;
    let j = 20;
    let mut stages = vec![model; n];
    for m in &mut stages[j..] {
        *m = icy(&model, 0.5);
    }
    let mut single = MpcController::new(cfg.clone(), course.path().clone()).unwrap();
    let mut staged = MpcController::new(cfg, course.path().clone()).unwrap();
    let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
    // Get up to speed on the circle with the single model, the same for both.
    let mut last = None;
    for _ in 0..60 {
        let s = plant.measure();
        let a = single.step(&s, &model).unwrap();
        let b = staged.step(&s, &model).unwrap();
        assert_eq!(a.command, b.command);
        plant.step(a.command).unwrap();
        last = Some(s);
    }
    let s = last.map(|_| plant.measure()).unwrap();
    let a = single.step(&s, &model).unwrap();
    let b = staged.step(&s, &stages).unwrap();
    assert!(a.status.is_usable() && b.status.is_usable());
    // Where the gain is halved the plan commands about twice the turn rate for the same path.
    let mean_cmd = |o: &fastslow_mpc::ControlOutput, r: std::ops::Range<usize>| {
        let len = r.len() as f64;
        o.plan_inputs[r].iter().map(|u| u[1]).sum::<f64>() / len
    };
    let (early_a, early_b) = (mean_cmd(&a, 0..j - 5), mean_cmd(&b, 0..j - 5));
    let (late_a, late_b) = (mean_cmd(&a, j + 2..n), mean_cmd(&b, j + 2..n));
    assert!(
        late_b > 1.6 * late_a,
        "turn-rate commands on the icy stages {late_b} vs {late_a}"
    );
    // The stages before it keep (nearly) the single model's commands: the QP couples them only
    // through the rate limits and the state at stage j.
    assert!(
        (early_b - early_a).abs() < 0.1 * early_a.abs(),
        "turn-rate commands before the icy stages {early_b} vs {early_a}"
    );
    // And the planned turn rate itself (the model's output) stays on the path's reference.
    let rate = |o: &fastslow_mpc::ControlOutput| o.plan[n - 1][4];
    assert!((rate(&a) - rate(&b)).abs() < 0.1 * rate(&a).abs());
    // The larger weight uncertainty of the late stages widens the tube there.
    assert!(b.sigma_ec_max > a.sigma_ec_max);
}

#[test]
fn bad_stage_models_are_input_errors_or_replaced() {
    let course = Course::circle();
    let model = static_model();
    let cfg = MpcConfig::default();
    let n = cfg.horizon;
    let mut mpc = MpcController::new(cfg.clone(), course.path().clone()).unwrap();
    let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
    let s = plant.measure();
    let short = vec![model; n - 1];
    assert!(matches!(
        mpc.step(&s, &short),
        Err(MpcError::Input(m)) if m.contains("29 stage models")
    ));
    let mut bad = vec![model; n];
    bad[4].omega.w[0] = f64::NAN;
    assert!(matches!(
        mpc.step(&s, HorizonModel::PerStage(&bad)),
        Err(MpcError::Input(m)) if m.contains("stage 4")
    ));
    // The fallback policy uses the last valid model(s) instead.
    let cfg = MpcConfig {
        input_faults: InputFaultPolicy::Fallback,
        ..cfg
    };
    let good = vec![model; n];
    let mut mpc = MpcController::new(cfg, course.path().clone()).unwrap();
    let out = mpc.feedback(&s, &good).unwrap();
    assert!(!out.model_replaced && out.status.is_usable());
    plant.step(out.command).unwrap();
    let s = plant.measure();
    let out = mpc.feedback(&s, &bad).unwrap();
    assert!(out.model_replaced && !out.fallback && out.status.is_usable());
    assert_eq!(mpc.stats().bad_models, 1);
}
