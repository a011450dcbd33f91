//! Behaviour of the simulated plant: determinism, the follower on every course and
//! configuration, the disturbance vertex, limits, latency, and the committed pictures.

use fastslow_dynamics::{DT, Input};
use fastslow_sim::{
    ActuatorLimits, Configuration, Course, Disturbance, DriveParams, Plant, PlantConfig,
    PurePursuit, SimError, Terrain, course_svg, fig4_sequence, simulate_run, simulate_runs,
};

fn bits(samples: &[fastslow_sim::SimSample]) -> Vec<u64> {
    samples
        .iter()
        .flat_map(|s| {
            [s.t, s.v_cmd, s.omega_cmd, s.v, s.omega, s.x, s.y, s.theta]
                .map(f64::to_bits)
                .into_iter()
                .chain([s.vertex as u64, u64::from(s.run)])
        })
        .collect()
}

#[test]
fn same_seed_same_samples_bit_for_bit() {
    let course = Course::fig4();
    let configs = [Configuration::Nominal, Configuration::LoadedOversteer];
    let base = PlantConfig {
        seed: 42,
        ..PlantConfig::default()
    };
    let follower = PurePursuit::new(1.5);
    let a = simulate_runs(&course, &configs, &base, &follower, 200.0).unwrap();
    let b = simulate_runs(&course, &configs, &base, &follower, 200.0).unwrap();
    assert_eq!(a, b);
    assert_eq!(bits(&a), bits(&b));
    let other = PlantConfig {
        seed: 43,
        ..base.clone()
    };
    let c = simulate_runs(&course, &configs, &other, &follower, 200.0).unwrap();
    assert_ne!(bits(&a), bits(&c));
    // Runs are 1-based and labelled.
    assert_eq!(a[0].run, 1);
    assert_eq!(a.last().unwrap().run, 2);
    assert_eq!(a.last().unwrap().config, "loaded-oversteer");
    assert!(a.iter().any(|s| s.terrain == "sand"));
    // A reset plant replays the same run exactly.
    let mut plant = Plant::new(&course, base).unwrap();
    let first = simulate_run(&mut plant, &follower, 1, 200.0).unwrap();
    let again = simulate_run(&mut plant, &follower, 1, 200.0).unwrap();
    assert_eq!(bits(&first.samples), bits(&again.samples));
}

/// The follower finishes every course in every configuration at 1–2 m/s average speed with a
/// small lateral error (true position), using measurements only.
#[test]
fn follower_finishes_every_course_in_every_configuration() {
    for name in Course::NAMES {
        let course = Course::by_name(name).unwrap();
        let speed = if name == "offroad" { 2.0 } else { 1.5 };
        for (i, c) in Configuration::ALL.into_iter().enumerate() {
            let cfg = PlantConfig {
                configuration: c,
                seed: 100 + i as u64,
                ..PlantConfig::default()
            };
            let mut plant = Plant::new(&course, cfg).unwrap();
            let log = simulate_run(&mut plant, &PurePursuit::new(speed), 1, 400.0).unwrap();
            let what = format!(
                "{name}/{c}: {log:?}",
                log = (
                    log.finished,
                    log.mean_speed,
                    log.rms_lateral_error,
                    log.max_lateral_error
                )
            );
            assert!(log.finished, "{what}");
            assert!((1.0..=2.0).contains(&log.mean_speed), "{what}");
            assert!(log.rms_lateral_error < 0.3, "{what}");
            assert!(log.max_lateral_error < 1.0, "{what}");
        }
    }
}

/// With noise off and a constant turn command, the yaw actuator's input is scaled by exactly
/// 0.5 from the first step that starts at vertex 100, and never before.
#[test]
fn disturbance_applies_exactly_from_its_vertex() {
    let course = Course::circle();
    let cfg = PlantConfig {
        disturbance: Some(Disturbance::ice_patch()),
        process_noise_scale: 0.0,
        measurement_noise_scale: 0.0,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&course, cfg).unwrap();
    let mut follower = PurePursuit::new(2.0);
    let mut seen_before = false;
    let mut seen_after = false;
    while !plant.finished() && plant.time() < 200.0 {
        let vertex = plant.current_vertex();
        let cmd = follower.command(course.path(), &plant.measure());
        let before = plant.true_state();
        let info = plant.step(cmd).unwrap();
        assert_eq!(info.vertex, vertex);
        let expect = if vertex >= 100 { 0.5 } else { 1.0 };
        assert_eq!(info.omega_factor, expect, "at vertex {vertex}");
        seen_before |= vertex == 99;
        seen_after |= vertex == 100;
        // The yaw response is the exact lag with the scaled command (noise is off).
        let p = Configuration::Nominal.params(Terrain::Concrete);
        let a = (-DT / p.omega_tau).exp();
        let omega =
            a * before[4] + (1.0 - a) * p.omega_gain_at(before[3]) * expect * info.applied[1];
        assert!((plant.true_state()[4] - omega).abs() < 1e-12);
    }
    assert!(seen_before && seen_after && plant.finished());
}

/// Whatever is commanded (random, huge, oscillating), the applied command stays within the
/// magnitude and rate limits.
#[test]
fn limits_are_never_exceeded() {
    let course = Course::offroad();
    let limits = ActuatorLimits::default();
    let mut plant = Plant::new(
        &course,
        PlantConfig {
            configuration: Configuration::Oversteer,
            ..PlantConfig::default()
        },
    )
    .unwrap();
    let mut prev = Input::zeros();
    let mut clipped = 0;
    for k in 0..2000 {
        let big = if k % 7 < 3 { 10.0 } else { -10.0 };
        let cmd = Input::new(big * (k as f64 * 0.37).sin(), big * (k as f64 * 0.91).cos());
        let info = plant.step(cmd).unwrap();
        let u = info.applied;
        let eps = 1e-12;
        assert!(u[0].abs() <= limits.v_max + eps && u[1].abs() <= limits.omega_max + eps);
        assert!((u[0] - prev[0]).abs() <= limits.v_rate_max * DT + eps);
        assert!((u[1] - prev[1]).abs() <= limits.omega_rate_max * DT + eps);
        if u != cmd {
            clipped += 1;
        }
        prev = u;
    }
    assert!(clipped > 1000, "the test must actually hit the limits");
    assert!(matches!(
        plant.step(Input::new(f64::NAN, 0.0)),
        Err(SimError::NonFiniteCommand { .. })
    ));
}

/// With latency on, the applied command is the one sent on the previous step, and the whole
/// trajectory is the no-latency one delayed by one step.
#[test]
fn latency_delays_by_one_step() {
    let course = Course::fig4();
    let quiet = PlantConfig {
        process_noise_scale: 0.0,
        measurement_noise_scale: 0.0,
        ..PlantConfig::default()
    };
    let mut direct = Plant::new(&course, quiet.clone()).unwrap();
    let mut delayed = Plant::new(
        &course,
        PlantConfig {
            latency: true,
            ..quiet
        },
    )
    .unwrap();
    let cmds: Vec<Input> = (0..60)
        .map(|k| Input::new(0.02 * k as f64, 0.3 * (0.2 * k as f64).sin()))
        .collect();
    let first = delayed.step(cmds[0]).unwrap();
    assert_eq!(first.applied, Input::zeros());
    let mut direct_states = Vec::new();
    for (k, &c) in cmds.iter().enumerate() {
        let d = direct.step(c).unwrap();
        direct_states.push(direct.true_state());
        if k + 1 < cmds.len() {
            let l = delayed.step(cmds[k + 1]).unwrap();
            assert_eq!(l.applied, d.applied, "step {k}");
            assert_eq!(l.commanded, cmds[k + 1]);
        }
    }
    // After the idle first step (robot at rest), the delayed plant follows the same trajectory.
    assert_eq!(delayed.true_state(), direct_states[cmds.len() - 2]);
}

/// Measurement noise has the documented size; process noise is larger on gravel than on
/// concrete (heteroscedastic).
#[test]
fn noise_levels() {
    let course = Course::fig4();
    let mut plant = Plant::new(
        &course,
        PlantConfig {
            seed: 3,
            ..PlantConfig::default()
        },
    )
    .unwrap();
    let (mut sx, mut sv, mut n) = (0.0, 0.0, 0.0);
    for _ in 0..3000 {
        let m = plant.measure();
        let s = plant.true_state();
        sx += (m[0] - s[0]).powi(2);
        sv += (m[3] - s[3]).powi(2);
        n += 1.0;
        plant.step(Input::zeros()).unwrap();
    }
    let (sx, sv) = ((sx / n).sqrt(), (sv / n).sqrt());
    assert!((0.02..0.04).contains(&sx), "position noise {sx}");
    assert!((0.0085..0.0115).contains(&sv), "speed noise {sv}");
    let p = |t: Terrain| Configuration::Nominal.params(t);
    assert!(p(Terrain::Gravel).sigma_omega > 3.0 * p(Terrain::Concrete).sigma_omega);
    assert!((DriveParams::noise_scale_at(2.0) - 1.0).abs() < 1e-15);
}

#[test]
fn fig4_sequence_matches_the_paper() {
    let s = fig4_sequence();
    assert_eq!(s.len(), 20);
    let run = |r: usize| s[r - 1];
    for r in [1, 5, 6, 7, 8] {
        assert_eq!(run(r), Configuration::Nominal, "run {r}");
    }
    for r in 2..=4 {
        assert_eq!(run(r), Configuration::Loaded);
    }
    for r in 9..=12 {
        assert_eq!(run(r), Configuration::LoadedUndersteer);
    }
    for r in 13..=16 {
        assert_eq!(run(r), Configuration::LoadedOversteer);
    }
    for r in 17..=20 {
        assert_eq!(run(r), Configuration::Oversteer);
    }
}

#[test]
fn bad_settings_are_errors() {
    let course = Course::circle();
    let bad = PlantConfig {
        process_noise_scale: -1.0,
        ..PlantConfig::default()
    };
    assert!(matches!(
        Plant::new(&course, bad),
        Err(SimError::InvalidSetting {
            name: "process_noise_scale",
            ..
        })
    ));
    let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
    let mut follower = PurePursuit::new(1.0);
    follower.speed = f64::NAN;
    assert!(simulate_run(&mut plant, &follower, 1, 10.0).is_err());
    let slow = simulate_runs(
        &course,
        &[Configuration::Nominal],
        &PlantConfig::default(),
        &PurePursuit::new(1.0),
        5.0,
    );
    assert!(matches!(slow, Err(SimError::DidNotFinish { run: 1, .. })));
}

/// The committed pictures are what the code draws now (regenerate with
/// `cargo run -p fastslow-sim --example course_svgs`).
#[test]
fn committed_course_pictures_are_current() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs");
    for name in Course::NAMES {
        let file = dir.join(format!("{name}.svg"));
        let committed = std::fs::read_to_string(&file)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", file.display()));
        let now = course_svg(&Course::by_name(name).unwrap());
        assert!(
            committed == now,
            "{} is stale: run `cargo run -p fastslow-sim --example course_svgs`",
            file.display()
        );
    }
}

/// Process noise is heteroscedastic in the simulation itself: the one-step residual of the
/// yaw rate against the exact noise-free lag has the documented std on each terrain.
#[test]
fn process_noise_follows_the_terrain() {
    let course = Course::fig4();
    let cfg = PlantConfig {
        measurement_noise_scale: 0.0,
        seed: 11,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&course, cfg).unwrap();
    let mut follower = PurePursuit::new(1.5);
    let mut res: std::collections::HashMap<Terrain, (f64, f64, f64)> = Default::default();
    for _ in 0..4 {
        plant.reset_to_start();
        follower.reset();
        while !plant.finished() {
            let before = plant.true_state();
            let p = plant.true_params();
            let info = plant
                .step(follower.command(course.path(), &plant.measure()))
                .unwrap();
            let a = (-DT / p.omega_tau).exp();
            let mean = a * before[4]
                + (1.0 - a) * p.omega_gain_at(before[3]) * info.omega_factor * info.applied[1];
            // Residual normalised to the documented std of dt·η at this speed.
            let sd = DT * DriveParams::noise_scale_at(before[3]) * p.sigma_omega;
            let z = (plant.true_state()[4] - mean) / sd;
            let e = res.entry(info.terrain).or_default();
            e.0 += z * z;
            e.1 += 1.0;
            e.2 += sd;
        }
        // Different noise on each lap of the loop above.
        plant.reseed(plant.config().seed + 1);
    }
    let sd = |t: Terrain| res[&t].2 / res[&t].1;
    for (t, (zz, n, _)) in &res {
        let rms = (zz / n).sqrt();
        assert!(
            (rms - 1.0).abs() < 0.1,
            "{t}: normalised residual rms {rms} over {n}"
        );
    }
    assert!(sd(Terrain::Gravel) > 3.0 * sd(Terrain::Concrete));
    assert!(sd(Terrain::Sand) > 2.5 * sd(Terrain::Concrete));
}

/// Least-squares fit of $(\omega_{k+1} - \omega_k)/dt$ on $[\omega^{cmd}_k, \omega_k]$ from
/// logged rows (3 runs of the follower on fig4's path, all concrete), and the true discrete
/// weights at the mean logged speed.
fn fit_logged_yaw(c: Configuration, measurement_noise_scale: f64) -> ([f64; 2], [f64; 2]) {
    let fig4 = Course::fig4();
    let concrete = Course::new(
        "fig4-concrete",
        fig4.path().clone(),
        Terrain::Concrete,
        Vec::new(),
    )
    .unwrap();
    let base = PlantConfig {
        seed: 5,
        measurement_noise_scale,
        ..PlantConfig::default()
    };
    let rows = simulate_runs(&concrete, &[c; 3], &base, &PurePursuit::new(1.5), 200.0).unwrap();
    let (mut xtx, mut xty) = (
        nalgebra::Matrix2::<f64>::zeros(),
        nalgebra::Vector2::zeros(),
    );
    let mut speed = (0.0, 0.0);
    for w in rows.windows(2) {
        if w[0].run != w[1].run || w[0].v < 1.0 {
            continue;
        }
        let x = nalgebra::Vector2::new(w[0].omega_cmd, w[0].omega);
        let y = (w[1].omega - w[0].omega) / DT;
        xtx += x * x.transpose();
        xty += x * y;
        speed.0 += w[0].v;
        speed.1 += 1.0;
    }
    let w = xtx.try_inverse().unwrap() * xty;
    let truth = c
        .params(Terrain::Concrete)
        .discrete_weights(DT, speed.0 / speed.1, 1.0)
        .omega;
    ([w[0], w[1]], [truth[0], truth[1]])
}

/// What a learner sees in the log is learnable: with exact rate measurements the one-step fit
/// recovers the plant's discrete weights within 5 % and tells the loaded robot from the
/// nominal one. With the default measurement noise the steady-state gain $-w_0/w_1$ is still
/// recovered within 3 %, while both weights are biased large (errors in variables: the measured
/// $\omega_k$ is in both regressor and target), i.e. the response looks faster than it is.
#[test]
fn logged_rows_recover_the_true_yaw_weights() {
    let mut fits = Vec::new();
    for c in [Configuration::Nominal, Configuration::Loaded] {
        let (w, truth) = fit_logged_yaw(c, 0.0);
        for i in 0..2 {
            assert!(
                ((w[i] - truth[i]) / truth[i]).abs() < 0.05,
                "{c}: fitted {w:?}, true {truth:?}"
            );
        }
        fits.push(w);
        let (w, truth) = fit_logged_yaw(c, 1.0);
        let (gain, true_gain) = (-w[0] / w[1], -truth[0] / truth[1]);
        assert!(
            ((gain - true_gain) / true_gain).abs() < 0.03,
            "{c}: {w:?} vs {truth:?}"
        );
        assert!(
            w[1] < truth[1],
            "{c}: errors-in-variables bias should make w1 more negative"
        );
    }
    assert!((fits[0][1] - fits[1][1]).abs() > 0.2 * fits[0][1].abs());
}
