//! Disturbance patches and payload changes: factors exactly inside their vertex range, moving
//! patches that move with the seed and are reproducible, random payload-change times, the
//! legacy `Disturbance` as one patch, validation, and the serde (TOML) form.

use fastslow_dynamics::{DT, Input};
use fastslow_sim::{
    Configuration, Course, Disturbance, DisturbancePatch, Plant, PlantConfig, PurePursuit,
    SimError, StepInfo, Terrain,
};

fn quiet() -> PlantConfig {
    PlantConfig {
        process_noise_scale: 0.0,
        measurement_noise_scale: 0.0,
        ..PlantConfig::default()
    }
}

/// Drive the follower over the whole circle; per step the info and the true states before and
/// after.
fn follow(cfg: PlantConfig) -> Vec<(StepInfo, [f64; 5], [f64; 5])> {
    let course = Course::circle();
    let mut plant = Plant::new(&course, cfg).unwrap();
    let mut follower = PurePursuit::new(2.0);
    let mut out = Vec::new();
    while !plant.finished() && plant.time() < 200.0 {
        let cmd = follower.command(course.path(), &plant.measure());
        let before: [f64; 5] = plant.true_state().into();
        let info = plant.step(cmd).unwrap();
        out.push((info, before, plant.true_state().into()));
    }
    assert!(plant.finished());
    out
}

/// With noise off, every step's speed and yaw response is the exact lag with the factors of
/// the patches holding the vertex, and with no factor outside them.
#[test]
fn patch_factors_apply_exactly_inside_the_range_and_nowhere_else() {
    let first = DisturbancePatch {
        from: 30,
        to: Some(60),
        v_factor: 0.8,
        omega_factor: 0.6,
        v_gain: 0.95,
        omega_gain: 0.9,
        v_tau: 1.2,
        omega_tau: 1.5,
        shift: 0,
    };
    let second = DisturbancePatch {
        from: 120,
        to: Some(140),
        omega_factor: 0.5,
        ..DisturbancePatch::default()
    };
    let steps = follow(PlantConfig {
        patches: vec![first, second],
        ..quiet()
    });
    let p = Configuration::Nominal.params(Terrain::Concrete);
    let (mut inside, mut outside) = ([0usize; 2], 0usize);
    for (info, before, after) in &steps {
        let vx = info.vertex;
        let in0 = (30..60).contains(&vx);
        let in1 = (120..140).contains(&vx);
        assert_eq!(info.patch_active(0), in0, "vertex {vx}");
        assert_eq!(info.patch_active(1), in1, "vertex {vx}");
        assert_eq!(info.patches >> 2, 0);
        inside[0] += usize::from(in0);
        inside[1] += usize::from(in1);
        outside += usize::from(!in0 && !in1);
        let (fv, fw, gv, gw, tv, tw) = if in0 {
            (0.8, 0.6, 0.95, 0.9, 1.2, 1.5)
        } else if in1 {
            (1.0, 0.5, 1.0, 1.0, 1.0, 1.0)
        } else {
            (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
        };
        assert_eq!(info.v_factor, fv);
        assert_eq!(info.omega_factor, fw);
        let a_v = (-DT / (p.v_tau * tv)).exp();
        let a_w = (-DT / (p.omega_tau * tw)).exp();
        let v = a_v * before[3] + (1.0 - a_v) * p.v_gain * gv * fv * info.applied[0];
        let w =
            a_w * before[4] + (1.0 - a_w) * p.omega_gain_at(before[3]) * gw * fw * info.applied[1];
        assert!((after[3] - v).abs() < 1e-12, "speed at vertex {vx}");
        assert!((after[4] - w).abs() < 1e-12, "yaw rate at vertex {vx}");
    }
    assert!(
        inside[0] > 20 && inside[1] > 15 && outside > 200,
        "{inside:?} {outside}"
    );
}

/// The legacy `Disturbance` is exactly one open-ended patch: the same run bit for bit, as the
/// last entry of `all_patches`.
#[test]
fn legacy_disturbance_is_one_open_ended_patch() {
    let legacy = PlantConfig {
        disturbance: Some(Disturbance::ice_patch()),
        seed: 5,
        ..PlantConfig::default()
    };
    let as_patch = PlantConfig {
        patches: vec![Disturbance::ice_patch().into()],
        seed: 5,
        ..PlantConfig::default()
    };
    let a = follow(legacy.clone());
    let b = follow(as_patch);
    assert_eq!(a.len(), b.len());
    for ((ia, _, sa), (ib, _, sb)) in a.iter().zip(&b) {
        assert_eq!(ia, ib);
        assert_eq!(sa.map(f64::to_bits), sb.map(f64::to_bits));
        assert_eq!(ia.patch_active(0), ia.vertex >= 100);
    }
    let all = legacy.all_patches();
    assert_eq!(all.len(), 1);
    assert_eq!(
        (all[0].from, all[0].to, all[0].omega_factor),
        (100, None, 0.5)
    );
}

/// A moving patch moves with the seed (within ±shift, several distinct places over seeds), is
/// the same for the same seed and after a reset, and adding it (with factors 1) changes no
/// noise draw.
#[test]
fn moving_patch_moves_with_the_seed_and_is_reproducible() {
    let course = Course::circle();
    let moving = DisturbancePatch {
        from: 100,
        to: Some(130),
        omega_factor: 0.5,
        shift: 20,
        ..DisturbancePatch::default()
    };
    let fixed = DisturbancePatch {
        from: 10,
        to: Some(20),
        ..DisturbancePatch::default()
    };
    let mut starts = std::collections::BTreeSet::new();
    for seed in 0..30 {
        let cfg = PlantConfig {
            patches: vec![fixed, moving],
            seed,
            ..PlantConfig::default()
        };
        let mut plant = Plant::new(&course, cfg.clone()).unwrap();
        let r = plant.patch_ranges()[1].clone();
        assert_eq!(
            plant.patch_ranges()[0],
            10..20,
            "a patch without shift stays put"
        );
        assert!((80..=120).contains(&r.start), "seed {seed}: {r:?}");
        assert_eq!(r.end - r.start, 30, "the patch keeps its length");
        starts.insert(r.start);
        // Same seed: same place, also after a reset; another plant agrees.
        plant.step(Input::new(1.0, 0.0)).unwrap();
        plant.reset_to_start();
        assert_eq!(plant.patch_ranges()[1], r);
        assert_eq!(Plant::new(&course, cfg).unwrap().patch_ranges()[1], r);
    }
    assert!(
        starts.len() >= 10,
        "the patch moves between seeds: {starts:?}"
    );

    // A neutral moving patch: the noise streams are those of the plant without it.
    let neutral = DisturbancePatch {
        shift: 50,
        ..DisturbancePatch::default()
    };
    let base = PlantConfig {
        seed: 3,
        ..PlantConfig::default()
    };
    let with = PlantConfig {
        patches: vec![neutral],
        ..base.clone()
    };
    let mut a = Plant::new(&course, base).unwrap();
    let mut b = Plant::new(&course, with).unwrap();
    for k in 0..300 {
        let cmd = Input::new(1.5, 0.4 * (k as f64 * 0.1).sin());
        a.step(cmd).unwrap();
        b.step(cmd).unwrap();
        assert_eq!(a.measure(), b.measure());
        assert_eq!(a.true_state(), b.true_state());
    }
}

/// A payload dropped at a random time: the time lies in the window, differs between seeds,
/// is the same for the same seed, and the configuration switches on exactly that step.
#[test]
fn random_payload_drop_happens_once_at_a_seeded_time() {
    let course = Course::offroad();
    let drop = fastslow_sim::PayloadChange {
        at_s: 5.0,
        latest_s: Some(15.0),
        configuration: Configuration::Nominal,
    };
    let mut times = std::collections::BTreeSet::new();
    for seed in 0..20 {
        let cfg = PlantConfig {
            configuration: Configuration::Loaded,
            payload_changes: vec![drop],
            seed,
            ..PlantConfig::default()
        };
        let mut plant = Plant::new(&course, cfg.clone()).unwrap();
        let t = plant.payload_change_times()[0];
        assert!((5.0..=15.0).contains(&t), "{t}");
        assert_eq!(
            Plant::new(&course, cfg).unwrap().payload_change_times(),
            vec![t]
        );
        times.insert((t / DT).round() as u64);
        let change_step = (t / DT).round() as u64;
        for k in 0..200u64 {
            assert_eq!(plant.steps(), k);
            let expect = if k >= change_step {
                Configuration::Nominal
            } else {
                Configuration::Loaded
            };
            assert_eq!(plant.configuration(), expect);
            assert_eq!(
                plant.true_params(),
                expect.params(plant.current_terrain()),
                "oracle parameters follow the change"
            );
            let info = plant.step(Input::new(1.0, 0.2)).unwrap();
            assert_eq!(info.configuration, expect, "seed {seed} step {k}");
            assert_eq!(info.payload_change, (k >= change_step).then_some(0));
            assert!(plant.true_state().iter().all(|x| x.is_finite()));
        }
    }
    assert!(times.len() >= 10, "{times:?}");
}

/// Same configuration, same run: patches, payload changes and faults are deterministic.
#[test]
fn events_are_deterministic() {
    let cfg = PlantConfig {
        configuration: Configuration::Loaded,
        patches: vec![DisturbancePatch {
            from: 50,
            to: Some(90),
            omega_gain: 0.7,
            shift: 10,
            ..DisturbancePatch::default()
        }],
        payload_changes: vec![fastslow_sim::PayloadChange {
            at_s: 3.0,
            latest_s: Some(20.0),
            configuration: Configuration::Oversteer,
        }],
        faults: vec![fastslow_sim::Fault::MissingMeasurement {
            at_s: 4.0,
            duration_s: 6.0,
            probability: 0.3,
        }],
        seed: 17,
        ..PlantConfig::default()
    };
    let a = follow(cfg.clone());
    let b = follow(cfg);
    assert_eq!(a, b);
}

#[test]
fn bad_event_settings_are_errors_naming_the_field() {
    let course = Course::circle();
    let check =
        |cfg: PlantConfig, list: &str, index: usize, field: &str| match Plant::new(&course, cfg) {
            Err(SimError::InvalidEntry {
                list: l,
                index: i,
                field: f,
                ..
            }) => assert_eq!((l, i, f), (list, index, field)),
            other => panic!("expected {list}[{index}].{field}: {other:?}"),
        };
    let ok = DisturbancePatch {
        from: 5,
        to: Some(9),
        ..DisturbancePatch::default()
    };
    let patches = |p: DisturbancePatch| PlantConfig {
        patches: vec![ok, p],
        ..PlantConfig::default()
    };
    check(
        patches(DisturbancePatch { to: Some(5), ..ok }),
        "patches",
        1,
        "to",
    );
    check(
        patches(DisturbancePatch {
            omega_factor: -0.1,
            ..ok
        }),
        "patches",
        1,
        "omega_factor",
    );
    check(
        patches(DisturbancePatch { v_tau: 0.0, ..ok }),
        "patches",
        1,
        "v_tau",
    );
    check(
        patches(DisturbancePatch {
            omega_gain: f64::NAN,
            ..ok
        }),
        "patches",
        1,
        "omega_gain",
    );
    check(
        patches(DisturbancePatch {
            shift: usize::MAX,
            ..ok
        }),
        "patches",
        1,
        "shift",
    );
    let change = |at_s: f64, latest_s: Option<f64>| PlantConfig {
        payload_changes: vec![fastslow_sim::PayloadChange {
            at_s,
            latest_s,
            configuration: Configuration::Nominal,
        }],
        ..PlantConfig::default()
    };
    check(change(f64::NAN, None), "payload_changes", 0, "at_s");
    check(change(-1.0, None), "payload_changes", 0, "at_s");
    check(change(5.0, Some(4.0)), "payload_changes", 0, "latest_s");
    let too_many = PlantConfig {
        patches: vec![ok; 64],
        disturbance: Some(Disturbance::ice_patch()),
        ..PlantConfig::default()
    };
    assert!(matches!(
        Plant::new(&course, too_many),
        Err(SimError::InvalidSetting {
            name: "patches",
            ..
        })
    ));
}

/// The TOML forms of the module docs parse; omitted fields take their defaults; unknown fields
/// and unknown fault kinds are errors; a config round-trips.
#[test]
fn scenario_toml_forms_parse() {
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Scenario {
        plant: PlantConfig,
    }
    let text = r#"
        [plant]
        latency = true
        configuration = "loaded"

        [[plant.patches]]
        from = 40
        to = 60
        omega_factor = 0.5
        omega_gain = 0.8
        omega_tau = 1.5

        [[plant.patches]]
        from = 120
        to = 140
        v_factor = 0.8
        shift = 30

        [[plant.payload_changes]]
        at_s = 10.0
        latest_s = 40.0
        configuration = "nominal"

        [[plant.faults]]
        kind = "localisation-jump"
        at_s = 12.0
        duration_s = 3.0
        dx = 1.0

        [[plant.faults]]
        kind = "missing-measurement"
        at_s = 20.0
        duration_s = 2.0
        probability = 0.3

        [[plant.faults]]
        kind = "actuator-saturation"
        at_s = 40.0
        duration_s = 5.0
        v_max = 0.5
        omega_max = 0.2
    "#;
    let s: Scenario = toml::from_str(text).unwrap();
    let p = &s.plant;
    assert!(p.latency && p.configuration == Configuration::Loaded);
    assert_eq!(p.seed, 0, "omitted fields keep their defaults");
    assert_eq!(p.patches.len(), 2);
    assert_eq!(p.patches[0].to, Some(60));
    assert_eq!((p.patches[0].v_factor, p.patches[0].omega_tau), (1.0, 1.5));
    assert_eq!((p.patches[1].shift, p.patches[1].to), (30, Some(140)));
    assert_eq!(p.payload_changes[0].latest_s, Some(40.0));
    assert_eq!(
        p.faults[0],
        fastslow_sim::Fault::LocalisationJump {
            at_s: 12.0,
            duration_s: 3.0,
            dx: 1.0,
            dy: 0.0,
            dtheta: 0.0
        }
    );
    assert_eq!(p.faults[1].probability(), 0.3);
    assert_eq!(p.faults[2].name(), "actuator-saturation");
    assert!(Plant::new(&Course::circle(), p.clone()).is_ok());
    let back: PlantConfig = toml::from_str(&toml::to_string(p).unwrap()).unwrap();
    assert_eq!(&back, p);
    // The default serialises to the fields that existed before patches, faults and robots.
    let default = toml::to_string(&PlantConfig::default()).unwrap();
    for new in ["patches", "payload_changes", "faults", "robot"] {
        assert!(!default.contains(new), "{default}");
    }
    let warthog = PlantConfig::warthog();
    let text = toml::to_string(&warthog).unwrap();
    assert!(text.contains("robot = \"warthog\""), "{text}");
    assert_eq!(toml::from_str::<PlantConfig>(&text).unwrap(), warthog);

    let bad = [
        "[plant]\nlatncy = true",
        "[[plant.patches]]\nfrom = 1\nfactor = 0.5",
        "[[plant.patches]]\nto = 5",
        "[[plant.faults]]\nkind = \"dropout\"\nat_s = 1.0\nduration_s = 1.0\ndx = 1.0",
        "[[plant.faults]]\nkind = \"gremlins\"\nat_s = 1.0\nduration_s = 1.0",
        "[[plant.faults]]\nkind = \"dropout\"\nat_s = 1.0",
    ];
    for text in bad {
        assert!(toml::from_str::<Scenario>(text).is_err(), "{text}");
    }
}
