//! Real-time iteration and the warm start of a run: RTI (one SQP iteration per step, prepared
//! before the measurement) tracks the circle within a stated bound of three SQP iterations;
//! `prepare` + `feedback` is `step`; `warm_up` sets the solver up and gives the first step a plan.

mod common;

use common::{SimPlant, max_abs, rms, static_model};
use fastslow_dynamics::State;
use fastslow_mpc::{MpcConfig, MpcController, run_closed_loop};
use fastslow_sim::{Course, Disturbance, Plant, PlantConfig};

/// True lateral errors (RMS, max) and fallbacks of two laps of the circle with the paper's ice
/// patch from vertex 100.
fn circle(config: MpcConfig, seed: u64) -> (f64, f64, usize) {
    let course = Course::circle();
    let plant_cfg = PlantConfig {
        disturbance: Some(Disturbance::ice_patch()),
        seed,
        ..PlantConfig::default()
    };
    let mut sim = SimPlant::new(Plant::new(&course, plant_cfg).unwrap());
    let mut mpc = MpcController::new(config, course.path().clone()).unwrap();
    let model = static_model();
    let run = run_closed_loop(&mut mpc, &mut sim, |_| model, 600).unwrap();
    assert!(run.finished);
    (
        rms(&sim.true_lateral),
        max_abs(&sim.true_lateral),
        run.fallbacks(),
    )
}

/// RTI tracks the circle (ice from the second lap on) with an RMS true lateral error within
/// 5 % + 1 mm of three SQP iterations (largest error within 20 % + 5 mm), on three seeds, without
/// fallbacks.
#[test]
fn rti_tracks_the_circle_within_bound_of_sqp() {
    for seed in [1, 2, 3] {
        let (sqp_rms, sqp_max, sqp_fb) = circle(MpcConfig::default(), seed);
        let rti_cfg = MpcConfig {
            rti: true,
            ..MpcConfig::default()
        };
        let (rti_rms, rti_max, rti_fb) = circle(rti_cfg, seed);
        eprintln!(
            "seed {seed}: RMS lateral SQP {sqp_rms:.4} m, RTI {rti_rms:.4} m; max SQP {sqp_max:.3}, RTI {rti_max:.3}"
        );
        assert_eq!((sqp_fb, rti_fb), (0, 0));
        assert!(
            rti_rms <= 1.05 * sqp_rms + 0.001,
            "seed {seed}: RTI {rti_rms} vs SQP {sqp_rms}"
        );
        assert!(rti_max <= 1.2 * sqp_max + 0.005, "seed {seed}");
    }
}

/// With RTI one QP is solved per step once a plan exists; the first step (no plan) runs the
/// full SQP from the measured state; the preparation holds the linearisation.
#[test]
fn rti_solves_one_qp_per_step_after_the_first() {
    let course = Course::circle();
    let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
    let cfg = MpcConfig {
        rti: true,
        ..MpcConfig::default()
    };
    let mut mpc = MpcController::new(cfg, course.path().clone()).unwrap();
    let model = static_model();
    for k in 0..40 {
        mpc.prepare(&model).unwrap();
        let out = mpc.feedback(&plant.measure(), &model).unwrap();
        assert!(!out.fallback && out.status.is_usable());
        let expect = if k == 0 { 3 } else { 1 };
        assert_eq!(out.sqp_iterations, expect, "step {k}");
        assert_eq!(mpc.statuses().len(), expect);
        // After the first step the linearisation and propagation happen in the preparation.
        assert_eq!(out.timing.total, out.timing.prepare + out.timing.feedback);
        plant.step(out.command).unwrap();
    }
}

/// `prepare` then `feedback` is `step`, bit for bit, in both modes; the plan buffers are the
/// returned plan.
#[test]
fn prepare_and_feedback_are_step() {
    let course = Course::fig4();
    let model = static_model();
    for rti in [false, true] {
        let cfg = MpcConfig {
            rti,
            ..MpcConfig::default()
        };
        let mut a = MpcController::new(cfg.clone(), course.path().clone()).unwrap();
        let mut b = MpcController::new(cfg, course.path().clone()).unwrap();
        let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
        for _ in 0..60 {
            let s = plant.measure();
            let out = a.step(&s, &model).unwrap();
            b.prepare(&model).unwrap();
            let summary = b.feedback(&s, &model).unwrap();
            assert_eq!(out.command, summary.command);
            assert_eq!(out.plan, b.plan());
            assert_eq!(out.plan_inputs, b.plan_inputs());
            assert_eq!(out.plan_progress, b.plan_progress());
            assert_eq!(out.statuses, b.statuses());
            assert_eq!(out.iterations, b.iterations());
            assert_eq!(out.plan, a.plan());
            plant.step(out.command).unwrap();
        }
    }
}

/// `warm_up` at the start of the path sets the solver up before the run (the first step then
/// updates in place) and gives the first step a converged plan (fewer solver iterations than a
/// cold start); it leaves no trace in the counters, and a reset + warm-up repeats the run bit for
/// bit.
#[test]
fn warm_up_starts_the_run_warm() {
    let course = Course::circle();
    let model = static_model();
    let p0 = course.path().point(0.0);
    let start = State::new(p0.position.x, p0.position.y, p0.heading, 0.0, 0.0);
    let mut cold = MpcController::new(MpcConfig::default(), course.path().clone()).unwrap();
    let mut warm = MpcController::new(MpcConfig::default(), course.path().clone()).unwrap();
    warm.warm_up(&start, &model).unwrap();
    assert_eq!(warm.stats().steps, 0);
    assert_eq!(warm.backend_stats().rebuilds, 1);
    let plant = Plant::new(&course, PlantConfig::default()).unwrap();
    let c = cold.step(&plant.measure(), &model).unwrap();
    let w = warm.step(&plant.measure(), &model).unwrap();
    assert!(w.status.is_usable() && !w.fallback);
    assert_eq!(
        warm.backend_stats().rebuilds,
        1,
        "no set-up in the first step"
    );
    let (ci, wi): (u32, u32) = (c.iterations.iter().sum(), w.iterations.iter().sum());
    eprintln!("first step solver iterations: cold {ci}, warm {wi}");
    assert!(wi < ci, "warm {wi} vs cold {ci}");
    // Same QPs: the commands agree to the solver's tolerance.
    assert!((c.command - w.command).norm() < 1e-3);
    assert_eq!(warm.stats().steps, 1);

    let mut runs = Vec::new();
    for _ in 0..2 {
        warm.reset();
        warm.warm_up(&start, &model).unwrap();
        let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
        let mut cmds = Vec::new();
        for _ in 0..40 {
            let out = warm.step(&plant.measure(), &model).unwrap();
            cmds.push(out.command);
            plant.step(out.command).unwrap();
        }
        runs.push(cmds);
    }
    assert_eq!(runs[0], runs[1]);
}
