//! Closed loop on the simulated Grizzly with the static nominal model.

mod common;

use common::{SimPlant, max_abs, rms, static_model};
use fastslow_mpc::{MpcConfig, MpcController, run_closed_loop};
use fastslow_qp::{OsqpBackend, QpBackend, QpSettings};
use fastslow_sim::{Course, Plant, PlantConfig};

fn circle_run(backend: &str) {
    let course = Course::circle();
    let plant = Plant::new(&course, PlantConfig::default()).unwrap();
    let mut sim = SimPlant::new(plant);
    let config = MpcConfig {
        backend: backend.into(),
        desired_speed: 2.0,
        ..MpcConfig::default()
    };
    let mut mpc = MpcController::new(config, course.path().clone()).unwrap();
    let model = static_model();
    // Two laps of 40 m at 2 m/s take 40 s: 600 steps is ample.
    let run = run_closed_loop(
        &mut mpc,
        &mut sim,
        |ctx| {
            assert_eq!(ctx.previous.is_some(), ctx.k > 0);
            assert_eq!(ctx.last_command.is_some(), ctx.k > 0);
            model
        },
        600,
    )
    .unwrap();
    let lat = &sim.true_lateral;
    let (t_med, t_max) = run.step_time_median_max();
    eprintln!(
        "{backend}: steps {}, finished {}, true lateral RMS {:.3} max {:.3}, measured e_c RMS {:.3}, \
         mean speed {:.2}, top {:.2}, fallbacks {}, slack steps {}, step time median {:.2} ms max {:.2} ms",
        run.records.len(),
        run.finished,
        rms(lat),
        max_abs(lat),
        run.rms_contouring(),
        run.mean_speed(),
        run.top_speed(),
        run.fallbacks(),
        run.slack_steps(),
        1e3 * t_med,
        1e3 * t_max
    );
    assert!(run.finished, "the controller finished both laps");
    assert!(sim.plant.finished() || sim.plant.progress() > course.path().length() - 0.5);
    assert!(
        max_abs(lat) < 2.0,
        "max true lateral error {}",
        max_abs(lat)
    );
    assert_eq!(run.fallbacks(), 0);
    // Past the start transient the robot holds close to the desired speed.
    let cruise: Vec<f64> = run.records[50..].iter().map(|r| r.state[3]).collect();
    let mean = cruise.iter().sum::<f64>() / cruise.len() as f64;
    assert!(mean > 1.7 && mean < 2.2, "cruise speed {mean}");
}

#[test]
fn circle_at_2_m_s_with_osqp() {
    circle_run("osqp");
}

#[test]
fn circle_at_2_m_s_with_clarabel() {
    circle_run("clarabel");
}

/// OSQP's warm start helps: SQP iterations 2 and 3 (warm-started from the previous iterate's
/// solution) take fewer ADMM iterations than a cold solve of the same QP.
#[test]
fn osqp_warm_start_cuts_iterations() {
    let course = Course::circle();
    let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
    let mut mpc = MpcController::new(MpcConfig::default(), course.path().clone()).unwrap();
    let model = static_model();
    let (mut warm, mut cold) = (0u64, 0u64);
    for k in 0..120 {
        let out = mpc.step(&plant.measure(), &model).unwrap();
        plant.step(out.command).unwrap();
        if k >= 20 && k % 10 == 0 {
            assert_eq!(out.iterations.len(), 3);
            // The controller's QP now is the one of SQP iteration 3.
            let mut fresh = OsqpBackend::new(QpSettings {
                warm_start: false,
                ..QpSettings::default()
            })
            .unwrap();
            let sol = fresh.solve(mpc.qp()).unwrap();
            assert!(sol.status.is_usable());
            warm += u64::from(out.iterations[2]);
            cold += u64::from(sol.iterations);
            eprintln!(
                "step {k}: SQP iterations {:?}, cold solve of the last QP {}",
                out.iterations, sol.iterations
            );
        }
    }
    assert!(
        warm * 2 <= cold,
        "warm {warm} vs cold {cold}: warm start should at least halve the work"
    );
}

/// The 175 m off-road course at a desired 3 m/s with the high-speed weights and the static
/// nominal model (no learning: the grass, gravel and sand patches make that model wrong).
#[test]
fn offroad_at_3_m_s_static_model() {
    let course = Course::offroad();
    let plant = Plant::new(&course, PlantConfig::default()).unwrap();
    let mut sim = SimPlant::new(plant);
    let config = MpcConfig::paper_high_speed();
    let mut mpc = MpcController::new(config, course.path().clone()).unwrap();
    let model = static_model();
    let run = run_closed_loop(&mut mpc, &mut sim, |_| model, 2000).unwrap();
    let lat = &sim.true_lateral;
    eprintln!(
        "offroad: steps {}, finished {}, true lateral RMS {:.3} max {:.3}, mean speed {:.2}, top {:.2}, \
         fallbacks {}, slack steps {}",
        run.records.len(),
        run.finished,
        rms(lat),
        max_abs(lat),
        run.mean_speed(),
        run.top_speed(),
        run.fallbacks(),
        run.slack_steps()
    );
    assert!(run.finished);
    assert!(max_abs(lat) < 2.0, "max lateral error {}", max_abs(lat));
    assert_eq!(run.fallbacks(), 0);
}

/// Starting 2.6 m beside the path (outside the 2 m contouring band), the QP stays feasible
/// through the slack, the slack is reported, and the robot is brought back inside the band,
/// after which no slack is used.
#[test]
fn slack_recovers_from_outside_the_band() {
    use fastslow_dynamics::{State, step};
    let course = Course::circle();
    let path = course.path().clone();
    let r = path.point(2.0);
    // 2.6 m to the right (outside the circle), heading along the path.
    let mut s = State::new(
        r.position.x + 2.6 * r.heading.sin(),
        r.position.y - 2.6 * r.heading.cos(),
        r.heading,
        1.0,
        0.0,
    );
    let mut mpc = MpcController::new(MpcConfig::default(), path).unwrap();
    let model = static_model();
    let first = mpc.step(&s, &model).unwrap();
    assert!(!first.fallback && first.status.is_usable());
    assert!((first.e_c + 2.6).abs() < 0.05, "e_c = {}", first.e_c);
    assert!(first.slack_used > 0.5, "slack {}", first.slack_used);
    let mut out = first;
    let mut inside_at = None;
    for k in 0..150 {
        s = step(&s, &out.command, &model.weights(), 0.1);
        out = mpc.step(&s, &model).unwrap();
        assert!(!out.fallback, "step {k}");
        if inside_at.is_none() && out.e_c.abs() < 1.0 {
            inside_at = Some(k);
        }
    }
    assert!(
        inside_at.is_some_and(|k| k < 60),
        "back inside after {inside_at:?} steps"
    );
    assert!(
        out.e_c.abs() < 0.1 && out.slack_used < 1e-3,
        "e_c {} slack {}",
        out.e_c,
        out.slack_used
    );
    assert!(mpc.stats().slack_steps > 0);
}

/// The paper's Fig. 5 disturbance (turn-rate commands × 0.5 from the start of lap 2) with the
/// static model, which is then wrong: the controller keeps solving (no fallback), stays on the
/// course, and the lateral error grows after the disturbance, as the paper's non-learning
/// controller does. With the oracle model of the disturbed plant the error stays small: the
/// error comes from the model, not from the controller.
#[test]
fn circle_ice_patch_static_versus_oracle_model() {
    use fastslow_sim::{Disturbance, DriveParams};
    let course = Course::circle();
    let lap2 = course.path().arc_length_at(100);
    let mut results = Vec::new();
    for oracle in [false, true] {
        let cfg = PlantConfig {
            disturbance: Some(Disturbance::ice_patch()),
            ..PlantConfig::default()
        };
        let mut sim = SimPlant::new(Plant::new(&course, cfg).unwrap());
        let mut mpc = MpcController::new(MpcConfig::default(), course.path().clone()).unwrap();
        let nominal = static_model();
        let mut disturbed = nominal;
        disturbed.omega.w = DriveParams::NOMINAL.discrete_weights(0.1, 2.0, 0.5).omega;
        // Drive by hand so the model can switch at the disturbance for the oracle.
        let mut records = Vec::new();
        for _ in 0..600 {
            let s = sim.plant.measure();
            let after = sim.plant.current_vertex() >= 100;
            let m = if oracle && after { disturbed } else { nominal };
            let out = mpc.step(&s, &m).unwrap();
            assert!(!out.fallback);
            records.push((out.progress, sim.plant.lateral_error()));
            if out.finished {
                break;
            }
            sim.plant.step(out.command).unwrap();
        }
        assert!(records.last().unwrap().0 > course.path().length() - 0.1);
        let lap1: Vec<f64> = records.iter().filter(|r| r.0 < lap2).map(|r| r.1).collect();
        let lap2e: Vec<f64> = records
            .iter()
            .filter(|r| r.0 >= lap2)
            .map(|r| r.1)
            .collect();
        eprintln!(
            "ice patch, {} model: lap 1 RMS {:.3} max {:.3}; lap 2 RMS {:.3} max {:.3}",
            if oracle { "oracle" } else { "static" },
            rms(&lap1),
            max_abs(&lap1),
            rms(&lap2e),
            max_abs(&lap2e)
        );
        results.push((rms(&lap1), rms(&lap2e), max_abs(&lap2e)));
    }
    let (stat, orac) = (results[0], results[1]);
    assert!(
        stat.1 > 2.0 * stat.0,
        "static model: the disturbance shows in lap 2"
    );
    assert!(
        orac.1 < stat.1,
        "the oracle model tracks better after the disturbance"
    );
    assert!(stat.2 < 2.0, "still inside the contouring band");
}

/// The warm-start shift (QP solved in $w = z - o$) changes where OSQP starts, not the answer:
/// the same run with and without it gives the same commands (to solver tolerance), and the
/// first SQP iteration of a step takes fewer iterations with it.
#[test]
fn warm_start_shift_keeps_the_answer_and_saves_iterations() {
    let course = Course::circle();
    let model = static_model();
    let mut runs = Vec::new();
    for shift in [false, true] {
        let cfg = PlantConfig {
            process_noise_scale: 0.0,
            measurement_noise_scale: 0.0,
            ..PlantConfig::default()
        };
        let mut plant = Plant::new(&course, cfg).unwrap();
        let config = MpcConfig {
            warm_start_shift: shift,
            ..MpcConfig::default()
        };
        let mut mpc = MpcController::new(config, course.path().clone()).unwrap();
        assert_eq!(mpc.qp_offset().is_some(), shift);
        let (mut cmds, mut first_iters) = (Vec::new(), 0u64);
        for _ in 0..150 {
            let out = mpc.step(&plant.measure(), &model).unwrap();
            first_iters += u64::from(out.iterations[0]);
            cmds.push(out.command);
            plant.step(out.command).unwrap();
        }
        // Allocated once: one set-up, every other solve an in-place update.
        assert_eq!(mpc.backend_stats().rebuilds, 1);
        runs.push((cmds, first_iters));
    }
    let dev = runs[0]
        .0
        .iter()
        .zip(&runs[1].0)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    eprintln!(
        "first-iteration OSQP iterations over 150 steps: without shift {}, with {}; largest command difference {dev:.2e}",
        runs[0].1, runs[1].1
    );
    assert!(dev < 1e-2, "commands differ by {dev}");
    assert!(runs[1].1 < runs[0].1);
}

/// Other horizons and SQP iteration counts work too (the layout is generic in N).
#[test]
fn other_horizons_and_sqp_counts() {
    let course = Course::circle();
    let model = static_model();
    for (horizon, sqp) in [(5, 1), (10, 2), (60, 3)] {
        let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
        let config = MpcConfig {
            horizon,
            sqp_iterations: sqp,
            ..MpcConfig::default()
        };
        let mut mpc = MpcController::new(config, course.path().clone()).unwrap();
        let mut worst: f64 = 0.0;
        for _ in 0..150 {
            let out = mpc.step(&plant.measure(), &model).unwrap();
            assert!(!out.fallback, "N = {horizon}");
            assert_eq!(out.plan.len(), horizon);
            assert_eq!(out.statuses.len(), sqp);
            plant.step(out.command).unwrap();
            worst = worst.max(plant.lateral_error().abs());
        }
        assert!(
            worst < 0.5,
            "N = {horizon}, SQP {sqp}: max lateral error {worst}"
        );
        assert!(
            plant.progress() > 20.0,
            "N = {horizon}: progress {}",
            plant.progress()
        );
    }
}

/// Same seed, same run: a fresh controller and a reset one give bit-identical commands.
#[test]
fn reset_gives_a_bit_identical_run() {
    let course = Course::circle();
    let model = static_model();
    let mut mpc = MpcController::new(MpcConfig::default(), course.path().clone()).unwrap();
    let mut runs = Vec::new();
    for run in 0..2 {
        if run == 1 {
            mpc.reset();
        }
        let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
        let mut cmds = Vec::new();
        for _ in 0..80 {
            let out = mpc.step(&plant.measure(), &model).unwrap();
            cmds.push(out.command);
            plant.step(out.command).unwrap();
        }
        runs.push(cmds);
    }
    assert_eq!(runs[0], runs[1]);
}
