//! The input chance constraint (26) where it binds, its relaxation counted, and the covariance
//! of the measured state (`initial_cov_diag`) flowing into the first stage's tightening.

mod common;

use common::static_model;
use fastslow_dynamics::{ActuatorModel, Input, RobotModel, State};
use fastslow_mpc::{MpcConfig, MpcController};
use fastslow_sim::{Course, Plant, PlantConfig};
use nalgebra::Matrix2;

/// A model with a large weight covariance, so the propagated speed and heading deviations (and
/// with them the tightening (26)) grow quickly along the horizon.
fn uncertain_model() -> RobotModel {
    let mut m = static_model();
    for a in [&mut m.v, &mut m.omega] {
        *a = ActuatorModel {
            w_cov: Matrix2::new(0.5, 0.0, 0.0, 0.5),
            noise_var: 0.5,
            ..*a
        };
    }
    m
}

/// Driving at the speed limit with a tightening that grows faster along the horizon than the
/// rate limit lets the command come down: the bounds are relaxed (counted per step and in the
/// stats), the QP stays solvable and the command stays within the limits. Without tightening
/// ($r^v = r^\omega = 0$) nothing is relaxed.
#[test]
fn relaxation_of_the_input_tightening_is_counted() {
    let course = Course::offroad();
    let p = course.path().point(5.0);
    let s = State::new(p.position.x, p.position.y, p.heading, 2.9, 0.0);
    for (r, expect_relaxed) in [(2.0, true), (0.0, false)] {
        let cfg = MpcConfig {
            r_v: r,
            r_omega: r,
            desired_speed: 3.0,
            ..MpcConfig::default()
        };
        let v_max = cfg.limits.v_max;
        let mut mpc = MpcController::new(cfg, course.path().clone()).unwrap();
        mpc.set_last_command(&Input::new(v_max, 0.0));
        let out = mpc.step(&s, &uncertain_model()).unwrap();
        assert!(out.status.is_usable() && !out.fallback, "r = {r}");
        assert!(out.command[0] <= v_max && out.command[0] >= v_max - 0.25 - 1e-12);
        eprintln!(
            "r = {r}: {} bounds relaxed, stage-0 bound {:?}",
            out.tightening_relaxed, out.input_bound
        );
        if expect_relaxed {
            assert!(out.tightening_relaxed > 0, "r = {r}");
            assert_eq!(mpc.stats().relaxed_steps, 1);
        } else {
            assert_eq!(out.tightening_relaxed, 0);
            assert_eq!(mpc.stats().relaxed_steps, 0);
        }
    }
}

/// A speed limit below the desired speed binds: with a localisation covariance on the speed
/// (`initial_cov_diag`), the first stage's bound is $v_{max} - r^v\lvert K_v\rvert\sigma_v$ and
/// the applied command rides on it, never above; with the default zeros the first stage is not
/// tightened (the paper's set-up).
#[test]
fn a_binding_speed_limit_is_tightened_from_the_first_stage() {
    let course = Course::circle();
    let model = static_model();
    let sigma_v: f64 = 0.04;
    for (cov, expect_bound) in [
        ([0.0; 5], 1.5),
        (
            [1e-4, 1e-4, 1e-4, sigma_v * sigma_v, 1e-4],
            1.5 - 5.0 * sigma_v,
        ),
    ] {
        let mut cfg = MpcConfig {
            initial_cov_diag: cov,
            ..MpcConfig::default()
        };
        cfg.limits.v_max = 1.5;
        cfg.desired_speed = 2.0;
        let mut mpc = MpcController::new(cfg, course.path().clone()).unwrap();
        let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
        let mut top: f64 = 0.0;
        for k in 0..150 {
            let out = mpc.step(&plant.measure(), &model).unwrap();
            assert!(out.status.is_usable() && !out.fallback, "step {k}");
            assert_eq!(out.tightening_relaxed, 0, "step {k}");
            assert!(
                (out.input_bound[0] - expect_bound).abs() < 1e-9,
                "step {k}: bound {} expected {expect_bound}",
                out.input_bound[0]
            );
            assert!(
                out.command[0] <= out.input_bound[0] + 1e-4,
                "step {k}: command {} above the tightened bound {}",
                out.command[0],
                out.input_bound[0]
            );
            top = top.max(out.command[0]);
            plant.step(out.command).unwrap();
        }
        // The limit binds: the command reaches the (tightened) bound.
        assert!(top > expect_bound - 1e-3, "top command {top}");
    }
}

/// A non-zero `initial_cov_diag` reaches the first stage: the one-step contouring deviation and
/// the first stage's input bounds reflect it; zeros leave the first stage untightened.
#[test]
fn initial_covariance_flows_into_the_first_stage() {
    let course = Course::circle();
    let model = static_model();
    let p = course.path().point(3.0);
    let s = State::new(p.position.x, p.position.y, p.heading, 1.5, 0.2);
    let run = |cov: [f64; 5]| {
        let cfg = MpcConfig {
            initial_cov_diag: cov,
            ..MpcConfig::default()
        };
        let lim = cfg.limits;
        let mut mpc = MpcController::new(cfg, course.path().clone()).unwrap();
        mpc.set_last_command(&Input::new(1.5, 0.2));
        (mpc.step(&s, &model).unwrap(), lim)
    };
    let (zero, lim) = run([0.0; 5]);
    assert_eq!(zero.input_bound, [lim.v_max, lim.omega_max]);
    // Position σ 0.1 m, heading σ 0.05 rad, speed σ 0.05 m/s, turn-rate σ 0.05 rad/s.
    let (noisy, _) = run([0.01, 0.01, 0.0025, 0.0025, 0.0025]);
    assert!(noisy.status.is_usable());
    assert!(
        noisy.sigma_ec > 0.09 && noisy.sigma_ec > 10.0 * zero.sigma_ec,
        "σ(e_c) one step ahead: {} with vs {} without",
        noisy.sigma_ec,
        zero.sigma_ec
    );
    assert!((noisy.input_bound[0] - (lim.v_max - 5.0 * 0.05)).abs() < 1e-9);
    assert!((noisy.input_bound[1] - (lim.omega_max - 5.0 * 0.05)).abs() < 1e-9);
}
