//! Scheduled faults: each acts exactly on its steps and nowhere else, what it delivers is what
//! the docs say, the true state stays finite, and the noise after a fault is the fault-free
//! run's (faults never draw from the noise stream).

use fastslow_dynamics::{DT, Input, State};
use fastslow_sim::{
    ActuatorLimits, Configuration, Course, Fault, Measurement, PayloadChange, Plant, PlantConfig,
    StepInfo,
};

/// A fixed command sequence (not fed back, so a faulty measurement cannot change it).
fn cmd(k: usize) -> Input {
    Input::new(
        1.5 + 0.8 * (k as f64 * 0.07).sin(),
        0.9 * (k as f64 * 0.11).cos(),
    )
}

/// One record per measurement $m_k$ ($k = 0$ after the reset): what `measurement()` and
/// `measure()` returned, the true state, and the info of the step that ended with it (`None`
/// for $m_0$).
struct Rec {
    got: Option<Measurement>,
    measure: State,
    truth: State,
    info: Option<StepInfo>,
}

fn drive(faults: Vec<Fault>, steps: usize) -> Vec<Rec> {
    let course = Course::offroad();
    let cfg = PlantConfig {
        faults,
        seed: 21,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&course, cfg).unwrap();
    let mut out = vec![Rec {
        got: plant.measurement(),
        measure: plant.measure(),
        truth: plant.true_state(),
        info: None,
    }];
    for k in 0..steps {
        let info = plant.step(cmd(k)).unwrap();
        out.push(Rec {
            got: plant.measurement(),
            measure: plant.measure(),
            truth: plant.true_state(),
            info: Some(info),
        });
    }
    for r in &out {
        assert!(
            r.truth.iter().all(|x| x.is_finite()),
            "the true state stays finite"
        );
    }
    out
}

const N: usize = 120;
/// Fault window of the tests: 3.0 s for 0.5 s = measurements/steps 30..35.
const WINDOW: std::ops::Range<usize> = 30..35;

fn bits(s: &State) -> [u64; 5] {
    [s[0], s[1], s[2], s[3], s[4]].map(f64::to_bits)
}

#[test]
fn no_fault_every_measurement_is_fresh() {
    let clean = drive(vec![], N);
    for (k, r) in clean.iter().enumerate() {
        let m = r.got.expect("a measurement every period");
        assert!(m.is_finite());
        assert!((m.stamp - k as f64 * DT).abs() < 1e-9);
        assert_eq!(m.state, r.measure);
        assert!(!r.info.is_some_and(|i| i.faults.any()));
    }
}

#[test]
fn nan_measurement_exactly_in_its_window() {
    let clean = drive(vec![], N);
    let faulty = drive(
        vec![Fault::NanMeasurement {
            at_s: 3.0,
            duration_s: 0.5,
            probability: 1.0,
        }],
        N,
    );
    for (k, (c, f)) in clean.iter().zip(&faulty).enumerate() {
        let m = f.got.unwrap();
        if WINDOW.contains(&k) {
            assert!(m.state.iter().all(|x| x.is_nan()), "m_{k}");
            assert!(!m.is_finite() && f.measure.iter().all(|x| x.is_nan()));
            assert!(f.info.unwrap().faults.nan_measurement);
        } else {
            assert_eq!(bits(&m.state), bits(&c.got.unwrap().state), "m_{k}");
            assert!(!f.info.is_some_and(|i| i.faults.any()), "m_{k}");
        }
        // The robot itself is unaffected (the commands are not fed back).
        assert_eq!(bits(&f.truth), bits(&c.truth));
    }
}

#[test]
fn missing_measurement_exactly_in_its_window() {
    let clean = drive(vec![], N);
    let faulty = drive(
        vec![Fault::MissingMeasurement {
            at_s: 3.0,
            duration_s: 0.5,
            probability: 1.0,
        }],
        N,
    );
    let before = clean[WINDOW.start - 1].got.unwrap();
    for (k, (c, f)) in clean.iter().zip(&faulty).enumerate() {
        if WINDOW.contains(&k) {
            assert!(f.got.is_none(), "m_{k}");
            // `measure` keeps the last measurement that arrived.
            assert_eq!(bits(&f.measure), bits(&before.state));
            assert!(f.info.unwrap().faults.missing_measurement);
        } else {
            assert_eq!(f.got, c.got, "m_{k}");
        }
    }
}

/// An intermittent fault hits some measurements of its window, never one outside it, and the
/// same ones for the same seed.
#[test]
fn intermittent_missing_measurements_are_seeded() {
    let fault = Fault::MissingMeasurement {
        at_s: 2.0,
        duration_s: 6.0,
        probability: 0.5,
    };
    let a = drive(vec![fault], N);
    let b = drive(vec![fault], N);
    let missing: Vec<usize> = (0..a.len()).filter(|&k| a[k].got.is_none()).collect();
    let again: Vec<usize> = (0..b.len()).filter(|&k| b[k].got.is_none()).collect();
    assert_eq!(missing, again);
    assert!(missing.iter().all(|k| (20..80).contains(k)), "{missing:?}");
    assert!(
        (15..=45).contains(&missing.len()),
        "{} of 60",
        missing.len()
    );
}

#[test]
fn dropout_repeats_the_last_measurement_with_its_stamp() {
    let clean = drive(vec![], N);
    let faulty = drive(
        vec![Fault::Dropout {
            at_s: 3.0,
            duration_s: 0.5,
        }],
        N,
    );
    let last = clean[WINDOW.start - 1].got.unwrap();
    for (k, (c, f)) in clean.iter().zip(&faulty).enumerate() {
        let m = f.got.unwrap();
        if WINDOW.contains(&k) {
            assert_eq!(m, last, "m_{k} is the stale m_29");
            let age = m.age(k as f64 * DT);
            assert!(
                (age - (k + 1 - WINDOW.start) as f64 * DT).abs() < 1e-9,
                "{age}"
            );
            assert!(f.info.unwrap().faults.dropout);
        } else {
            assert_eq!(m, c.got.unwrap(), "m_{k}");
        }
    }
}

#[test]
fn localisation_jump_offsets_the_pose_then_recovers() {
    let clean = drive(vec![], N);
    let faulty = drive(
        vec![Fault::LocalisationJump {
            at_s: 3.0,
            duration_s: 0.5,
            dx: 1.0,
            dy: -0.5,
            dtheta: 0.1,
        }],
        N,
    );
    for (k, (c, f)) in clean.iter().zip(&faulty).enumerate() {
        let (m, r) = (f.got.unwrap().state, c.got.unwrap().state);
        if WINDOW.contains(&k) {
            assert_eq!(m[0], r[0] + 1.0, "m_{k}");
            assert_eq!(m[1], r[1] - 0.5);
            assert_eq!(m[2], r[2] + 0.1);
            assert_eq!((m[3], m[4]), (r[3], r[4]), "rates are not affected");
            assert!(f.info.unwrap().faults.localisation_jump);
        } else {
            assert_eq!(bits(&m), bits(&r), "m_{k}");
        }
    }
}

/// A stuck actuator holds the command applied just before the window whatever is commanded;
/// after it, the rate limits start from the held command.
#[test]
fn stuck_actuator_holds_the_command() {
    let clean = drive(vec![], N);
    let faulty = drive(
        vec![Fault::ActuatorStuck {
            at_s: 3.0,
            duration_s: 0.5,
        }],
        N,
    );
    // Step k ends with m_{k+1}.
    let held = clean[WINDOW.start].info.unwrap().applied; // applied on step 29
    for k in 0..N {
        let (c, f) = (clean[k + 1].info.unwrap(), faulty[k + 1].info.unwrap());
        if WINDOW.contains(&k) {
            assert_eq!(f.applied, held, "step {k}");
            assert_ne!(f.commanded, held);
            assert!(f.faults.actuator_stuck);
        } else if k < WINDOW.start {
            assert_eq!(f, c, "step {k}");
        } else {
            assert!(!f.faults.any());
        }
    }
    let l = ActuatorLimits::default();
    let after = faulty[WINDOW.end + 1].info.unwrap().applied;
    assert!((after[1] - held[1]).abs() <= l.omega_rate_max * DT + 1e-12);
}

#[test]
fn saturated_actuator_is_limited_in_its_window() {
    let faulty = drive(
        vec![Fault::ActuatorSaturation {
            at_s: 3.0,
            duration_s: 0.5,
            v_max: 0.5,
            omega_max: 0.1,
        }],
        N,
    );
    let mut bound = 0;
    for k in 0..N {
        let f = faulty[k + 1].info.unwrap();
        if WINDOW.contains(&k) {
            assert!(
                f.applied[0].abs() <= 0.5 && f.applied[1].abs() <= 0.1,
                "step {k}"
            );
            assert!(f.faults.actuator_saturated);
            bound += usize::from(f.applied != f.commanded);
        } else {
            assert!(!f.faults.actuator_saturated);
        }
    }
    assert_eq!(
        bound,
        WINDOW.len(),
        "the fault must actually limit the command"
    );
}

/// A sudden payload change at a given time acts on exactly that step and stays.
#[test]
fn sudden_payload_change_at_its_time() {
    let course = Course::fig4();
    let cfg = PlantConfig {
        configuration: Configuration::Nominal,
        payload_changes: vec![PayloadChange {
            at_s: 4.2,
            latest_s: None,
            configuration: Configuration::LoadedOversteer,
        }],
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&course, cfg).unwrap();
    assert_eq!(plant.payload_change_times(), vec![42.0 * DT]);
    for k in 0..100 {
        let info = plant.step(cmd(k)).unwrap();
        let loaded = k >= 42;
        assert_eq!(info.configuration.is_loaded(), loaded, "step {k}");
        let steer = if loaded {
            Configuration::OVERSTEER_FACTOR
        } else {
            1.0
        };
        assert_eq!(info.omega_factor, steer);
        assert!(plant.true_state().iter().all(|x| x.is_finite()));
    }
}

/// Faults at the start: with no earlier measurement a dropout delivers the NaN "nothing yet"
/// measurement and a missing one leaves `measure` NaN; the plant still steps.
#[test]
fn faults_from_time_zero() {
    let missing = drive(
        vec![Fault::MissingMeasurement {
            at_s: 0.0,
            duration_s: 0.3,
            probability: 1.0,
        }],
        10,
    );
    assert!(missing[0].got.is_none() && missing[0].measure.iter().all(|x| x.is_nan()));
    assert!(missing[2].got.is_none() && missing[3].got.is_some());
    let dropout = drive(
        vec![Fault::Dropout {
            at_s: 0.0,
            duration_s: 0.2,
        }],
        10,
    );
    let m = dropout[1].got.unwrap();
    assert!(!m.is_finite() && m.stamp == f64::NEG_INFINITY);
    assert!(dropout[2].got.unwrap().is_finite());
}

#[test]
fn bad_fault_settings_are_errors_naming_the_field() {
    let course = Course::circle();
    let field = |f: Fault| match Plant::new(
        &course,
        PlantConfig {
            faults: vec![
                Fault::Dropout {
                    at_s: 1.0,
                    duration_s: 1.0,
                },
                f,
            ],
            ..PlantConfig::default()
        },
    ) {
        Err(fastslow_sim::SimError::InvalidEntry {
            list: "faults",
            index: 1,
            field,
            ..
        }) => field,
        other => panic!("{other:?}"),
    };
    assert_eq!(
        field(Fault::Dropout {
            at_s: -1.0,
            duration_s: 1.0
        }),
        "at_s"
    );
    assert_eq!(
        field(Fault::ActuatorStuck {
            at_s: 1.0,
            duration_s: 0.0
        }),
        "duration_s"
    );
    assert_eq!(
        field(Fault::MissingMeasurement {
            at_s: 1.0,
            duration_s: 1.0,
            probability: 1.5
        }),
        "probability"
    );
    assert_eq!(
        field(Fault::LocalisationJump {
            at_s: 1.0,
            duration_s: 1.0,
            dx: f64::INFINITY,
            dy: 0.0,
            dtheta: 0.0
        }),
        "dx"
    );
    assert_eq!(
        field(Fault::ActuatorSaturation {
            at_s: 1.0,
            duration_s: 1.0,
            v_max: -1.0,
            omega_max: 1.0
        }),
        "v_max"
    );
}

/// Closed loop: the follower, fed the jumped pose, steers the robot off the path during a 1 m
/// localisation jump and brings it back after the jump ends; the robot finishes the course.
#[test]
fn follower_recovers_from_a_localisation_jump() {
    let course = Course::circle();
    let cfg = PlantConfig {
        faults: vec![Fault::LocalisationJump {
            at_s: 10.0,
            duration_s: 2.0,
            dx: 1.0,
            dy: 0.0,
            dtheta: 0.0,
        }],
        seed: 4,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&course, cfg).unwrap();
    let mut follower = fastslow_sim::PurePursuit::new(2.0);
    let (mut before, mut during, mut late) = (0.0_f64, 0.0_f64, 0.0_f64);
    while !plant.finished() && plant.time() < 200.0 {
        let c = follower.command(course.path(), &plant.measure());
        plant.step(c).unwrap();
        assert!(plant.true_state().iter().all(|x| x.is_finite()));
        let e = plant.lateral_error().abs();
        let t = plant.time();
        if (5.0..10.0).contains(&t) {
            // After the start-up transient.
            before = before.max(e);
        } else if t < 15.0 {
            during = during.max(e);
        } else if t > 22.0 {
            late = late.max(e);
        }
    }
    eprintln!("max |e_c|: before {before:.3}, jump {during:.3}, after {late:.3}");
    assert!(plant.finished());
    assert!(during > 3.0 * before, "the jump must throw the robot off");
    assert!(
        late < 0.5 * during,
        "the robot comes back once the pose is right"
    );
}

/// A logged follower run through NaN and missing measurements: the follower holds its last
/// command on a NaN measurement (so the run does not fail with a non-finite command), every
/// command stays finite, and the run finishes.
#[test]
fn follower_run_survives_nan_and_missing_measurements() {
    let course = Course::circle();
    let cfg = PlantConfig {
        faults: vec![
            Fault::NanMeasurement {
                at_s: 5.0,
                duration_s: 1.0,
                probability: 1.0,
            },
            Fault::MissingMeasurement {
                at_s: 8.0,
                duration_s: 1.0,
                probability: 1.0,
            },
        ],
        seed: 6,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&course, cfg).unwrap();
    let log =
        fastslow_sim::simulate_run(&mut plant, &fastslow_sim::PurePursuit::new(2.0), 1, 200.0)
            .unwrap();
    assert!(log.finished);
    assert!(
        log.samples
            .iter()
            .all(|s| s.v_cmd.is_finite() && s.omega_cmd.is_finite())
    );
    // The NaN measurements are logged as delivered, with the command held across them.
    let nan: Vec<_> = log.samples.iter().filter(|s| s.x.is_nan()).collect();
    assert_eq!(nan.len(), 10);
    assert!(nan.windows(2).all(|w| w[0].v_cmd == w[1].v_cmd));
}

/// `Fault::steps` of unvalidated times does not overflow (no panic on bad input).
#[test]
fn fault_steps_saturate() {
    let f = Fault::Dropout {
        at_s: f64::INFINITY,
        duration_s: 1e300,
    };
    assert_eq!(f.steps(), u64::MAX..u64::MAX);
    let f = Fault::ActuatorStuck {
        at_s: 0.26,
        duration_s: 0.01,
    };
    assert_eq!(f.steps(), 3..4, "rounded to the nearest step, at least one");
}
