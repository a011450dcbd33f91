//! The controller never returns a non-finite or out-of-limit command: random states on and off
//! the path, random (valid, possibly poor) models, and forced solver failures.

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicU8, Ordering};

use fastslow_dynamics::{ActuatorModel, Input, RobotModel, State, step};
use fastslow_mpc::{MpcConfig, MpcController, MpcError};
use fastslow_qp::{QpBackend, QpError, QpProblem, QpSolution, QpStatus};
use fastslow_sim::Course;
use nalgebra::{Matrix2, Vector2};
use proptest::prelude::*;

fn check_command(cfg: &MpcConfig, u: &Input, prev: &Input) -> Result<(), TestCaseError> {
    let lim = &cfg.limits;
    prop_assert!(u.iter().all(|x| x.is_finite()), "non-finite command {u:?}");
    prop_assert!(u[0].abs() <= lim.v_max + 1e-12, "v_cmd {}", u[0]);
    prop_assert!(u[1].abs() <= lim.omega_max + 1e-12, "omega_cmd {}", u[1]);
    prop_assert!((u[0] - prev[0]).abs() <= lim.v_rate_max * cfg.dt + 1e-12);
    prop_assert!((u[1] - prev[1]).abs() <= lim.omega_rate_max * cfg.dt + 1e-12);
    Ok(())
}

/// A valid model whose weights may be far from any real robot (negative gain, unstable lag)
/// and whose covariance may be large.
fn arb_actuator() -> impl Strategy<Value = ActuatorModel> {
    (
        -2.0..12.0f64,
        -12.0..1.0f64,
        0.0..1.0f64,
        0.0..1.0f64,
        -0.9..0.9f64,
        0.0..0.5f64,
    )
        .prop_map(|(w0, w1, a, b, rho, noise)| {
            let off = rho * (a * b).sqrt();
            ActuatorModel {
                w: Vector2::new(w0, w1),
                w_cov: Matrix2::new(a, off, off, b),
                noise_var: noise,
            }
        })
}

fn arb_case() -> impl Strategy<Value = (f64, f64, f64, f64, f64, f64, f64, RobotModel)> {
    (
        0.0..80.0f64,
        -3.5..3.5f64,
        -3.2..3.2f64,
        -0.5..3.5f64,
        -2.0..2.0f64,
        -3.0..3.0f64,
        -1.5..1.5f64,
        arb_actuator(),
        arb_actuator(),
    )
        .prop_map(|(d, lat, dh, v, w, v_prev, w_prev, mv, mw)| {
            (
                d,
                lat,
                dh,
                v,
                w,
                v_prev,
                w_prev,
                RobotModel { v: mv, omega: mw },
            )
        })
}

fn run_case(
    backend: &str,
    case: (f64, f64, f64, f64, f64, f64, f64, RobotModel),
) -> Result<(), TestCaseError> {
    let (d, lat, dh, v, w, v_prev, w_prev, model) = case;
    let course = Course::circle();
    let path = course.path().clone();
    let r = path.point(d);
    let s = State::new(
        r.position.x - lat * r.heading.sin(),
        r.position.y + lat * r.heading.cos(),
        r.heading + dh,
        v,
        w,
    );
    let cfg = MpcConfig {
        backend: backend.into(),
        ..MpcConfig::default()
    };
    let mut mpc = MpcController::new(cfg.clone(), path).unwrap();
    let mut prev = Input::new(v_prev, w_prev);
    mpc.set_last_command(&prev);
    let mut s = s;
    for _ in 0..3 {
        let out = mpc.step(&s, &model).unwrap();
        check_command(&cfg, &out.command, &prev)?;
        prop_assert!(out.slack_used.is_finite() && out.sigma_ec.is_finite() || out.fallback);
        prev = out.command;
        s = step(&s, &out.command, &model.weights(), cfg.dt);
        if !s.iter().all(|x| x.is_finite() && x.abs() < 1e6) {
            break;
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn commands_are_finite_and_within_limits_osqp(case in arb_case()) {
        run_case("osqp", case)?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    #[test]
    fn commands_are_finite_and_within_limits_clarabel(case in arb_case()) {
        run_case("clarabel", case)?;
    }
}

/// A backend that solves normally (mode 0), reports a failed solve (mode 1) or returns an
/// error (mode 2).
struct Flaky {
    inner: Box<dyn QpBackend>,
    mode: Arc<AtomicU8>,
}

impl QpBackend for Flaky {
    fn name(&self) -> &'static str {
        "flaky"
    }
    fn solve(&mut self, problem: &QpProblem) -> Result<QpSolution, QpError> {
        match self.mode.load(Ordering::SeqCst) {
            0 => self.inner.solve(problem),
            1 => Ok(QpSolution {
                status: QpStatus::MaxIterations,
                x: vec![f64::NAN; problem.n()],
                y: vec![f64::NAN; problem.m()],
                objective: f64::NAN,
                iterations: 4000,
            }),
            _ => Err(QpError::Data("injected failure".into())),
        }
    }
}

fn flaky_controller(mode: &Arc<AtomicU8>) -> MpcController {
    let inner = fastslow_qp::backend_by_name("osqp", Default::default()).unwrap();
    MpcController::with_backend(
        MpcConfig::default(),
        Course::circle().path().clone(),
        Box::new(Flaky {
            inner,
            mode: Arc::clone(mode),
        }),
    )
    .unwrap()
}

/// With a plan: a failed solve or a backend error gives the shifted previous plan's first
/// command, flagged and counted; the controller recovers when the solver works again.
#[test]
fn failed_solves_fall_back_to_the_shifted_plan() {
    let mode = Arc::new(AtomicU8::new(0));
    let mut mpc = flaky_controller(&mode);
    let model = common::static_model();
    let cfg = mpc.config().clone();
    let mut s = State::new(0.0, 0.1, 0.05, 1.5, 0.2);
    let mut out = mpc.step(&s, &model).unwrap();
    assert!(!out.fallback);
    for (k, m) in [1u8, 2, 1].into_iter().enumerate() {
        let expected = out.plan_inputs[1];
        let prev = out.command;
        s = step(&s, &out.command, &model.weights(), cfg.dt);
        mode.store(m, Ordering::SeqCst);
        out = mpc.step(&s, &model).unwrap();
        assert!(out.fallback, "step {k}");
        let lim = &cfg.limits;
        let clamp = |x: f64, p: f64, r: f64, max: f64| x.clamp(p - r, p + r).clamp(-max, max);
        let want = Input::new(
            clamp(expected[0], prev[0], lim.v_rate_max * cfg.dt, lim.v_max),
            clamp(
                expected[1],
                prev[1],
                lim.omega_rate_max * cfg.dt,
                lim.omega_max,
            ),
        );
        assert!(
            (out.command - want).norm() < 1e-12,
            "step {k}: {:?} vs {want:?}",
            out.command
        );
    }
    assert_eq!(mpc.stats().fallbacks, 3);
    assert_eq!(mpc.stats().qp_errors, 1);
    assert_eq!(mpc.stats().failed_solves, 2);
    mode.store(0, Ordering::SeqCst);
    s = step(&s, &out.command, &model.weights(), cfg.dt);
    let out = mpc.step(&s, &model).unwrap();
    assert!(!out.fallback && out.status.is_usable());
}

/// Without any plan, a failure gives the stop command: both commands move towards zero at
/// their rate limits.
#[test]
fn failure_without_plan_decelerates() {
    let mode = Arc::new(AtomicU8::new(1));
    let mut mpc = flaky_controller(&mode);
    let cfg = mpc.config().clone();
    mpc.set_last_command(&Input::new(2.0, -0.3));
    let out = mpc
        .step(
            &State::new(0.0, 0.0, 0.0, 2.0, -0.3),
            &common::static_model(),
        )
        .unwrap();
    assert!(out.fallback);
    let want = Input::new(
        2.0 - cfg.limits.v_rate_max * cfg.dt,
        (-0.3 + cfg.limits.omega_rate_max * cfg.dt).min(0.0),
    );
    assert!((out.command - want).norm() < 1e-12, "{:?}", out.command);
}

/// Bad inputs are errors naming the problem, not panics or NaN commands.
#[test]
fn bad_inputs_are_errors() {
    let mut mpc =
        MpcController::new(MpcConfig::default(), Course::circle().path().clone()).unwrap();
    let model = common::static_model();
    let mut s = State::zeros();
    s[3] = f64::NAN;
    assert!(matches!(mpc.step(&s, &model), Err(MpcError::Input(_))));
    let mut bad = model;
    bad.omega.w_cov = Matrix2::new(1.0, 0.0, 0.0, -1.0);
    assert!(matches!(
        mpc.step(&State::zeros(), &bad),
        Err(MpcError::Input(_))
    ));
    let cfg = MpcConfig {
        horizon: 0,
        ..MpcConfig::default()
    };
    assert!(matches!(
        MpcController::new(cfg, Course::circle().path().clone()),
        Err(MpcError::Config(_))
    ));
    let cfg = MpcConfig {
        start_memory_steps: fastslow_mpc::config::MAX_START_MEMORY_STEPS + 1,
        ..MpcConfig::default()
    };
    assert!(matches!(
        MpcController::new(cfg, Course::circle().path().clone()),
        Err(MpcError::Config(m)) if m.contains("start_memory_steps")
    ));
    let cfg = MpcConfig {
        backend: "gurobi".into(),
        ..MpcConfig::default()
    };
    assert!(matches!(
        MpcController::new(cfg, Course::circle().path().clone()),
        Err(MpcError::Qp(_))
    ));
}

/// Every propagator of `fastslow_propagate::propagator_by_name` drives the controller.
#[test]
fn every_propagator_works() {
    let model = common::static_model();
    for name in ["ekf", "ekf-no-cross", "sigma-point", "monte-carlo"] {
        let cfg = MpcConfig {
            propagator: name.into(),
            ..MpcConfig::default()
        };
        let mut mpc = MpcController::new(cfg, Course::circle().path().clone()).unwrap();
        let out = mpc
            .step(&State::new(0.0, 0.2, 0.1, 1.0, 0.0), &model)
            .unwrap();
        assert!(!out.fallback && out.status.is_usable(), "{name}");
        assert!(
            out.sigma_ec_max > 0.0 && out.sigma_ec_max < 1.0,
            "{name}: {}",
            out.sigma_ec_max
        );
        assert_eq!(mpc.stats().propagation_failures, 0, "{name}");
    }
    let cfg = MpcConfig {
        propagator: "particle".into(),
        ..MpcConfig::default()
    };
    assert!(matches!(
        MpcController::new(cfg, Course::circle().path().clone()),
        Err(MpcError::Config(_))
    ));
}

/// The controller can move to a worker thread (rayon over independent runs).
#[test]
fn controller_is_send() {
    fn assert_send<T: Send>() {}
    assert_send::<MpcController>();
    assert_send::<fastslow_mpc::ControlOutput>();
}

/// A real solver time-out (a 100 ns limit) is a fallback with a valid command, not an error.
#[test]
fn solver_time_limit_falls_back() {
    for backend in ["osqp", "clarabel"] {
        let mut cfg = MpcConfig {
            backend: backend.into(),
            ..MpcConfig::default()
        };
        cfg.qp.time_limit = Some(1e-7);
        let mut mpc = MpcController::new(cfg.clone(), Course::circle().path().clone()).unwrap();
        let prev = Input::new(1.0, 0.1);
        mpc.set_last_command(&prev);
        let out = mpc
            .step(
                &State::new(0.0, 0.3, 0.1, 1.0, 0.1),
                &common::static_model(),
            )
            .unwrap();
        assert!(
            out.statuses.iter().any(|s| !s.is_usable()),
            "{backend}: {:?}",
            out.statuses
        );
        if out.fallback {
            assert_eq!(mpc.stats().fallbacks, 1);
        }
        check_command(&cfg, &out.command, &prev).unwrap();
    }
}
