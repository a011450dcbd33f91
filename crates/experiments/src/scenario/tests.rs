use super::*;

fn inline_err(text: &str) -> String {
    Scenario::from_toml_str(text, Path::new("bad.toml"))
        .unwrap_err()
        .to_string()
}

fn fig5_text() -> &'static str {
    Scenario::builtin_text("fig5").unwrap()
}

/// The shipped fig5 scenario text with the first `key = value` line replaced.
fn fig5_with(key: &str, value: &str) -> String {
    let mut found = false;
    let out: Vec<String> = fig5_text()
        .lines()
        .map(|l| {
            if l.split('=').next().map(str::trim) == Some(key) && !found {
                found = true;
                format!("{key} = {value}")
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(found, "no `{key}` line in fig5.toml");
    out.join("\n")
}

/// A small user scenario on the circle (the evidence issue's acceptance scenario).
const USER: &str = r#"
name = "mini"
description = "n0 sweep"
kind = "closed_loop"
course = "circle"
desired_speed = 2.0
runs = 2
replicates = 3
learners = ["fast", "fastslow"]
propagators = ["ekf"]
backends = ["osqp"]

[seeds]
base = 11

[[configurations]]
runs = "1-2"
config = "nominal"

[learner]
n0 = 50

[sweep]
"learner.n0" = [30, 300]
"#;

fn user_with(extra: &str) -> std::result::Result<Scenario, String> {
    Scenario::from_toml_str(&format!("{USER}\n{extra}"), Path::new("user.toml"))
        .map_err(|e| e.to_string())
}

#[test]
fn every_shipped_scenario_parses_and_checks() {
    for name in BUILTIN_NAMES
        .iter()
        .chain(ABLATION_NAMES.iter())
        .chain(SCIENCE_NAMES.iter())
        .chain(RELIABILITY_NAMES.iter())
    {
        let s = Scenario::builtin(name).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(s.name, *name);
        let q = s.quick().unwrap_or_else(|e| panic!("{name} --quick: {e}"));
        assert!(q.units().len() <= s.units().len(), "{name}");
        assert!(q.is_quick());
    }
    // The files on disk are the embedded ones.
    for name in BUILTIN_NAMES.iter().chain(RELIABILITY_NAMES.iter()) {
        let on_disk = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/{name}.toml"));
        assert_eq!(
            Scenario::load(&on_disk).unwrap().document,
            Scenario::builtin(name).unwrap().document
        );
    }
    for name in SCIENCE_NAMES {
        let on_disk =
            Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/science/{name}.toml"));
        assert_eq!(
            Scenario::load(&on_disk).unwrap().document,
            Scenario::builtin(name).unwrap().document
        );
    }
}

#[test]
fn fig4_matches_the_paper() {
    let s = Scenario::builtin("fig4").unwrap();
    assert_eq!(s.kind, Kind::Predictive);
    assert_eq!(s.axis, Axis::Omega);
    assert_eq!(s.horizon_steps(), 30);
    assert_eq!(s.learners, ["gp", "fast", "longterm", "fastslow"]);
    let c = s.configuration_per_run().unwrap();
    assert_eq!(c.len(), 20);
    let at = |r: usize| c[r - 1].as_str();
    assert_eq!((at(1), at(5)), ("nominal", "nominal"));
    assert!((2..=4).all(|r| at(r) == "loaded"));
    assert!((6..=8).all(|r| at(r) == "nominal"));
    assert!((9..=12).all(|r| at(r) == "loaded-understeer"));
    assert!((13..=16).all(|r| at(r) == "loaded-oversteer"));
    assert!((17..=20).all(|r| at(r) == "oversteer"));
    // Predictive: one unit per learner and replicate.
    assert_eq!(s.units().len(), 4 * s.replicates as usize);
    // The defaults are the crates' own.
    assert_eq!(s.base_setting().learner, LearnerConfig::default());
    assert!(s.claims.len() >= 3);
}

#[test]
fn closed_loop_scenarios_match_the_paper() {
    for name in ["fig5", "fig6"] {
        let s = Scenario::builtin(name).unwrap();
        assert_eq!(
            (s.course.as_str(), s.desired_speed(), s.runs),
            ("circle", 2.0, 8)
        );
        assert_eq!(
            s.disturbance(),
            Some(DisturbanceSpec {
                factor: 0.5,
                from_vertex: 100
            })
        );
        assert_eq!(s.learners, ["static", "longterm", "fast", "fastslow"]);
        let mut paper = MpcConfig::paper();
        paper.desired_speed = 2.0;
        assert_eq!(s.base_setting().controller, paper);
        assert_eq!(s.base_setting().plant, PlantConfig::default());
    }
    // fig5 and fig6 are the same runs: same plant seeds and the same unit fingerprints.
    let (a, b) = (
        Scenario::builtin("fig5").unwrap(),
        Scenario::builtin("fig6").unwrap(),
    );
    assert_eq!(a.plant_seed(0, 3), b.plant_seed(0, 3));
    let fa: Vec<String> = a.units().into_iter().map(|u| u.fingerprint).collect();
    let fb: Vec<String> = b.units().into_iter().map(|u| u.fingerprint).collect();
    assert_eq!(fa, fb);
    let s = Scenario::builtin("fig7").unwrap();
    assert_eq!(
        (s.course.as_str(), s.desired_speed(), s.runs),
        ("offroad", 3.0, 5)
    );
    assert_eq!(s.base_setting().controller.weights.omega_cmd_rate, 20.0);
    assert_eq!(
        s.base_setting().controller.weights.lag,
        MpcConfig::paper().weights.lag
    );
    let t = Scenario::builtin("timing").unwrap();
    let per_replicate = t.learners.len() * t.propagators.len() * t.backends.len();
    assert_eq!(t.units().len(), t.replicates as usize * per_replicate);
    assert_eq!(t.quick().unwrap().units().len(), per_replicate);
}

#[test]
fn quick_mode_truncates_configurations() {
    let s = Scenario::builtin("fig4").unwrap().quick().unwrap();
    assert_eq!(s.runs, 5);
    assert_eq!(
        s.configuration_per_run().unwrap(),
        ["nominal", "loaded", "loaded", "loaded", "nominal"]
    );
    assert_eq!(s.learners, ["fast", "fastslow"]);
    assert_eq!(s.quick, QuickMode::default());
    // Claims about learners quick mode removed are dropped, the others kept.
    assert!(s.claims.iter().all(|c| c.id != "mrmse-below-gp"));
    assert!(s.claims.iter().any(|c| c.id == "mrmsz-below-1"));
}

#[test]
fn overrides_compose_with_quick_mode() {
    // `fastslow run timing.toml --learner static --quick`: quick's learner list is intersected.
    let t = Scenario::builtin("timing").unwrap();
    let o = Overrides {
        learners: Some(vec!["static".into()]),
        quick: true,
        ..Overrides::default()
    };
    let q = t.with_overrides(&o).unwrap();
    assert_eq!(q.learners, ["static"]);
    assert!(
        q.reproduce_command().contains("--learner static")
            && q.reproduce_command().contains("--quick")
    );
    let f = Scenario::builtin("fig4").unwrap();
    let q = f
        .with_overrides(&Overrides {
            learners: Some(vec!["gp".into()]),
            quick: true,
            ..Overrides::default()
        })
        .unwrap();
    assert_eq!(
        q.learners,
        ["gp"],
        "an empty intersection keeps the override"
    );
    let e = t
        .with_overrides(&Overrides {
            learners: Some(vec!["magic".into()]),
            ..Overrides::default()
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("field `learners`") && e.contains("magic"), "{e}");
    let seeded = t
        .with_overrides(&Overrides {
            seed: Some(9),
            backends: Some(vec!["osqp".into()]),
            ..Overrides::default()
        })
        .unwrap();
    assert_eq!(
        (seeded.seeds.base, seeded.backends.clone()),
        (9, vec!["osqp".to_string()])
    );
    assert_eq!(
        seeded.reproduce_command(),
        "fastslow reproduce timing --backend osqp --seed 9"
    );
    let user = user_with("").unwrap();
    assert_eq!(user.reproduce_command(), "fastslow run user.toml");
}

#[test]
fn bad_values_name_the_file_and_field() {
    for (key, value, field, needle) in [
        ("runs", "0", "runs", "at least 1"),
        ("runs", "20000", "runs", "at most"),
        ("replicates", "5000", "replicates", "at most"),
        ("desired_speed", "-2.0", "desired_speed", "positive speed"),
        ("desired_speed", "nan", "desired_speed", "positive speed"),
        ("desired_speed", "100.0", "desired_speed", "speed limit"),
        ("course", "\"moon\"", "course", "`moon` is unknown"),
        (
            "learners",
            "[\"static\", \"magic\"]",
            "learners",
            "`magic` is unknown",
        ),
        ("learners", "[]", "learners", "is empty"),
        (
            "learners",
            "[\"fast\", \"fast\"]",
            "learners",
            "listed twice",
        ),
        (
            "backends",
            "[\"gurobi\"]",
            "backends",
            "`gurobi` is unknown",
        ),
        (
            "propagators",
            "[\"kalman\"]",
            "propagators",
            "`kalman` is unknown",
        ),
        ("horizon_s", "3.05", "controller.horizon_s", "whole number"),
        ("horizon_s", "0.0", "controller.horizon_s", "positive time"),
        ("horizon_s", "1e9", "controller.horizon_s", "limit"),
        ("timing_steps", "5", "timing_steps", "must be 0"),
        ("name", "\"Fig 5\"", "name", "lower-case"),
        ("factor", "-0.5", "disturbance.factor", ">= 0"),
        (
            "config",
            "\"icy\"",
            "configurations[0].config",
            "`icy` is unknown",
        ),
    ] {
        let e = inline_err(&fig5_with(key, value));
        assert!(
            e.contains("bad.toml") && e.contains(&format!("field `{field}`")) && e.contains(needle),
            "{key} = {value}: {e}"
        );
    }
}

#[test]
fn every_section_is_settable_by_its_owners_names() {
    let s = user_with(
        "gp_omega.length_scales = [0.2, 0.4]\n\n[controller]\nr_c = 1.5\nhorizon_s = 2.0\nweights.lag = 60.0\nqp.eps_abs = 1e-5\n\n[plant]\nlatency = true\nnominal.omega_gain = 0.5\nmeasurement_noise.position = 0.05\n",
    );
    // `gp_omega...` after [sweep] lands in the sweep table: it must be refused there.
    let e = s.unwrap_err();
    assert!(e.contains("sweep.gp_omega"), "{e}");
    let text = USER.replace(
        "[learner]\nn0 = 50",
        "[learner]\nn0 = 50\ngp_omega.length_scales = [0.2, 0.4]\n\n[learner.prior_omega]\nnoise_var = 0.05",
    );
    let s = Scenario::from_toml_str(
        &format!(
            "{text}\n[controller]\nr_c = 1.5\nhorizon_s = 2.0\nweights.lag = 60.0\nqp.eps_abs = 1e-5\n\n[plant]\nlatency = true\nnominal.omega_gain = 0.5\nmeasurement_noise.position = 0.05\n"
        ),
        Path::new("user.toml"),
    )
    .unwrap();
    let st = s.base_setting();
    assert_eq!(st.learner.gp_omega.length_scales, [0.2, 0.4]);
    // A partial sub-table keeps the other fields of the *same* default (prior_omega's w0).
    assert_eq!(st.learner.prior_omega.noise_var, 0.05);
    assert_eq!(
        st.learner.prior_omega.w0,
        LearnerConfig::default().prior_omega.w0
    );
    assert_eq!(st.controller.r_c, 1.5);
    assert_eq!(st.controller.horizon, 20);
    assert_eq!(st.controller.weights.lag, 60.0);
    assert_eq!(
        st.controller.weights.contouring,
        MpcConfig::paper().weights.contouring
    );
    assert_eq!(st.controller.qp.eps_abs, 1e-5);
    assert!(st.plant.latency);
    assert_eq!(st.plant.nominal.omega_gain, 0.5);
    assert_eq!(
        st.plant.nominal.v_gain,
        fastslow_sim::DriveParams::NOMINAL.v_gain
    );
    assert_eq!(st.plant.measurement_noise.position, 0.05);
}

#[test]
fn bad_section_values_are_named_before_any_unit_runs() {
    for (section, extra, field, needle) in [
        ("controller", "r_c = -1.0", "controller.r_c", "non-negative"),
        ("controller", "foo = 1", "controller", "foo"),
        (
            "controller",
            "horizon = 30",
            "controller.horizon",
            "horizon_s",
        ),
        (
            "controller",
            "backend = \"osqp\"",
            "controller.backend",
            "backends",
        ),
        (
            "controller",
            "weights.lagg = 1.0",
            "controller.weights",
            "lagg",
        ),
        (
            "controller",
            "r_c = \"high\"",
            "controller.r_c",
            "invalid type",
        ),
        ("plant", "seed = 3", "plant.seed", "[seeds]"),
        (
            "plant",
            "limits.v_max = -1.0",
            "plant.limits.v_max",
            "positive",
        ),
        (
            "plant",
            "nominal.omega_tau = 0.0",
            "plant.nominal.omega_tau",
            "positive",
        ),
        ("plant", "lattency = true", "plant", "lattency"),
    ] {
        let e = user_with(&format!("[{section}]\n{extra}")).unwrap_err();
        assert!(
            e.contains("user.toml") && e.contains(&format!("field `{field}")) && e.contains(needle),
            "[{section}] {extra}: {e}"
        );
    }
    let bad_learner = USER.replace("n0 = 50", "n0 = -5.0");
    let e = Scenario::from_toml_str(&bad_learner, Path::new("user.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("field `learner.n0`"), "{e}");
    // A bad value inside a sweep is named too, before anything runs.
    let bad_sweep = USER.replace("[30, 300]", "[30, -1]");
    let e = Scenario::from_toml_str(&bad_sweep, Path::new("user.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("field `learner.n0`"), "{e}");
    let e = user_with("[sweep2]\nx = 1").unwrap_err();
    assert!(e.contains("sweep2"), "{e}");
    // Keys that moved say where to.
    let e = inline_err(&format!("horizon_s = 3.0\n{}", fig5_text()));
    assert!(
        e.contains("field `horizon_s`") && e.contains("[controller] horizon_s"),
        "{e}"
    );
}

#[test]
fn sweeps_expand_into_settings_and_units() {
    let s = user_with("").unwrap();
    assert_eq!(s.settings.len(), 2);
    assert_eq!(s.settings[0].learner.n0, 30.0);
    assert_eq!(s.settings[1].learner.n0, 300.0);
    assert_eq!(s.settings[0].id, "learner.n0=30");
    let units = s.units();
    assert_eq!(units.len(), 3 * 2 * 2);
    assert!(units[0].id.contains("learner.n0=30") && units[0].id.ends_with("-r0"));
    // Common random numbers: the same replicate has the same plant seeds and unit seed under
    // every setting and learner.
    let seeds: BTreeSet<u64> = units
        .iter()
        .filter(|u| u.replicate == 1)
        .map(|u| u.seed)
        .collect();
    assert_eq!(seeds.len(), 1);
    // Fingerprints differ by setting, learner and replicate; ids are unique.
    let fps: BTreeSet<&str> = units.iter().map(|u| u.fingerprint.as_str()).collect();
    assert_eq!(fps.len(), units.len());
    let ids: BTreeSet<&str> = units.iter().map(|u| u.id.as_str()).collect();
    assert_eq!(ids.len(), units.len());
    // Zip mode pairs the lists.
    let z = user_with("\"learner.alpha\" = [0.01, 0.1]\nmode = \"zip\"").unwrap();
    assert_eq!(z.settings.len(), 2);
    assert_eq!(
        (z.settings[1].learner.alpha, z.settings[1].learner.n0),
        (0.1, 300.0)
    );
    let p = user_with("\"controller.r_c\" = [0.0, 1.0, 2.0]").unwrap();
    assert_eq!(p.settings.len(), 6);
    let e = user_with("\"learner.alpha\" = [0.01]\nmode = \"zip\"").unwrap_err();
    assert!(e.contains("one length"), "{e}");
}

#[test]
fn fingerprints_change_with_everything_that_changes_a_result() {
    let s = Scenario::builtin("fig5").unwrap();
    let u = &s.units()[0];
    let fp = |sc: &Scenario| sc.units()[0].fingerprint.clone();
    let quick = s.quick().unwrap();
    assert_ne!(fp(&quick), u.fingerprint, "--quick");
    let seeded = s
        .with_overrides(&Overrides {
            seed: Some(77),
            ..Overrides::default()
        })
        .unwrap();
    assert_ne!(fp(&seeded), u.fingerprint, "--seed");
    let edited = Scenario::from_toml_str(
        &fig5_text().replace(
            "[controller]\nhorizon_s = 3.0",
            "[controller]\nhorizon_s = 3.0\nr_c = 2.0",
        ),
        Path::new("x.toml"),
    )
    .unwrap();
    assert_ne!(fp(&edited), u.fingerprint, "an edited scenario");
    let same = Scenario::from_toml_str(fig5_text(), Path::new("copy.toml")).unwrap();
    assert_eq!(
        fp(&same),
        u.fingerprint,
        "the same content from another file"
    );
}

#[test]
fn configuration_gaps_and_overlaps_are_errors() {
    let text = fig5_text();
    let gap_text = text.replace("runs = \"1-8\"", "runs = \"1-7\"");
    let e = inline_err(&gap_text);
    assert!(e.contains("run 8 has no configuration"), "{e}");
    let overlap = text.replace(
        "runs = \"1-8\"\nconfig = \"nominal\"",
        "runs = \"1-8\"\nconfig = \"nominal\"\n\n[[configurations]]\nruns = \"8\"\nconfig = \"loaded\"",
    );
    let e = inline_err(&overlap);
    assert!(
        e.contains("configurations[1].runs") && e.contains("run 8 is already"),
        "{e}"
    );
    let e = inline_err(&text.replace("runs = \"1-8\"", "runs = \"1-9\""));
    assert!(
        e.contains("configurations[0].runs") && e.contains("goes past runs = 8"),
        "{e}"
    );
    for bad_range in ["\"0-3\"", "\"5-2\"", "\"two\""] {
        let e = inline_err(&text.replace("runs = \"1-8\"", &format!("runs = {bad_range}")));
        assert!(e.contains("configurations[0].runs"), "{bad_range}: {e}");
    }
}

#[test]
fn unknown_and_missing_keys_are_parse_errors() {
    let text = fig5_text();
    let e = inline_err(&text.replace("desired_speed = 2.0", "desired_sped = 2.0"));
    assert!(e.contains("bad.toml") && e.contains("desired_sped"), "{e}");
    let e = inline_err(&text.replace("kind = \"closed_loop\"", "kind = \"open_loop\""));
    assert!(e.contains("open_loop"), "{e}");
    let e = inline_err(&text.replace("from_vertex = 100", "from_vertex = 100\nfromvertex = 1"));
    assert!(e.contains("fromvertex"), "{e}");
    let e = inline_err(&text.replacen("replicates = 6", "", 1));
    assert!(e.contains("replicates"), "{e}");
}

#[test]
fn claims_are_checked() {
    let with_claim = |c: &str| user_with(&format!("\n[[claims]]\n{c}"));
    let ok = "id = \"x\"\npaper = \"p\"\nmetric = \"rms_lateral_m\"\na = { learner = \"fast\" }\nb = { learner = \"fastslow\" }\ndirection = \"less\"";
    // [[claims]] after [sweep] is a new table: fine.
    assert!(with_claim(ok).is_ok(), "{:?}", with_claim(ok).err());
    for (c, needle) in [
        (ok.replace("rms_lateral_m", "happiness"), "happiness"),
        (
            ok.replace("learner = \"fast\"", "learner = \"gp\""),
            "claims[0].a.learner",
        ),
        (
            ok.replace("b = { learner = \"fastslow\" }\n", ""),
            "claims[0].b",
        ),
        (
            ok.replace("direction = \"less\"", "direction = \"equivalent\""),
            "claims[0].margin",
        ),
        (ok.replace("metric", "metricc"), "metricc"),
    ] {
        let e = with_claim(&c).unwrap_err();
        assert!(e.contains(needle), "{c}: {e}");
    }
}

#[test]
fn quick_mode_may_not_enlarge() {
    let text = fig5_text();
    let e = inline_err(&text.replace("[quick]\nruns = 3", "[quick]\nruns = 9"));
    assert!(e.contains("field `quick.runs`"), "{e}");
    let e = inline_err(&text.replace("[quick]\nruns = 3", "[quick]\nlearners = [\"gp\"]"));
    assert!(
        e.contains("field `quick.learners`") && e.contains("not one of"),
        "{e}"
    );
}

#[test]
fn load_names_a_missing_file() {
    let e = Scenario::load(Path::new("/nonexistent/x.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("/nonexistent/x.toml"), "{e}");
    let e = Scenario::builtin("fig9").unwrap_err().to_string();
    assert!(e.contains("fig9") && e.contains("fig4, fig5"), "{e}");
}

#[test]
fn seeds_are_deterministic_and_shared_where_comparisons_are_paired() {
    // Pinned values: the derivation is part of the reproducibility contract.
    assert_eq!(derive_seed(0, &[], &[]), splitmix64(0));
    assert_eq!(splitmix64(0), 0xE220_A839_7B1D_CDAF);
    assert_ne!(
        derive_seed(1, &["ab", "c"], &[]),
        derive_seed(1, &["a", "bc"], &[])
    );
    assert_ne!(
        derive_seed(1, &["x"], &[1, 2]),
        derive_seed(1, &["x"], &[2, 1])
    );
    let s = Scenario::builtin("timing").unwrap();
    let units = s.units();
    assert_eq!(s.units(), units, "unit list not deterministic");
    // Unit seeds differ by propagator, backend and replicate, not by learner.
    let seeds: BTreeSet<(String, String, u32, u64)> = units
        .iter()
        .map(|u| (u.propagator.clone(), u.backend.clone(), u.replicate, u.seed))
        .collect();
    let distinct: BTreeSet<u64> = seeds.iter().map(|t| t.3).collect();
    assert_eq!(distinct.len(), seeds.len(), "unit seeds collide");
    let ids: BTreeSet<&str> = units.iter().map(|u| u.id.as_str()).collect();
    assert_eq!(ids.len(), units.len());
    assert!(units[0].id.starts_with("timing-static-ekf-clarabel-r0"));
    // Plant seeds are shared across learners (common random numbers) but differ by run.
    assert_ne!(s.plant_seed(0, 1), s.plant_seed(0, 2));
    assert_ne!(s.plant_seed(0, 1), s.plant_seed(1, 1));
}

#[test]
fn resource_limits_are_checked_up_front() {
    let e = user_with("\"learner.alpha\" = [0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09, 0.1, 0.11, 0.12, 0.13, 0.14, 0.15, 0.16, 0.17, 0.18, 0.19, 0.2, 0.21, 0.22, 0.23, 0.24, 0.25, 0.26, 0.27, 0.28, 0.29, 0.3, 0.31, 0.32, 0.33, 0.34, 0.35, 0.36, 0.37, 0.38, 0.39, 0.4, 0.41, 0.42, 0.43, 0.44, 0.45, 0.46, 0.47, 0.48, 0.49]\n\"controller.r_c\" = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0, 2.1, 2.2, 2.3, 2.4, 2.5, 2.6, 2.7, 2.8, 2.9, 3.0, 3.1, 3.2, 3.3, 3.4, 3.5, 3.6, 3.7, 3.8, 3.9, 4.0, 4.1, 4.2, 4.3, 4.4, 4.5, 4.6, 4.7, 4.8, 4.9]\n\"controller.r_v\" = [0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5]").unwrap_err();
    assert!(e.contains("work units") && e.contains("100000"), "{e}");
    let small = user_with("").unwrap();
    assert!(small.memory_estimate(small.units().len()) < 1 << 30);
}
