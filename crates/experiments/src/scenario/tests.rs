use super::*;

fn inline_err(text: &str) -> String {
    Scenario::from_toml_str(text, Path::new("bad.toml"))
        .unwrap_err()
        .to_string()
}

/// The shipped fig5 scenario text with one `key = value` line replaced.
fn fig5_with(key: &str, value: &str) -> String {
    let text = BUILTIN_FILES.iter().find(|(n, _)| *n == "fig5").unwrap().1;
    let mut found = false;
    let out: Vec<String> = text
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

#[test]
fn every_shipped_scenario_parses_and_validates() {
    for name in BUILTIN_NAMES {
        let s = Scenario::builtin(name).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.name, name);
        let q = s.quick().unwrap();
        q.validate(Path::new("quick")).unwrap();
        assert!(q.units().len() <= s.units().len());
        // The files on disk are the embedded ones.
        let on_disk = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenarios/{name}.toml"));
        assert_eq!(Scenario::load(&on_disk).unwrap(), s);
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
    // Predictive: one unit per learner.
    assert_eq!(s.units().len(), 4);
}

#[test]
fn closed_loop_scenarios_match_the_paper() {
    for name in ["fig5", "fig6"] {
        let s = Scenario::builtin(name).unwrap();
        assert_eq!(
            (s.course.as_str(), s.desired_speed, s.runs),
            ("circle", 2.0, 8)
        );
        assert_eq!(
            s.disturbance,
            Some(DisturbanceSpec {
                factor: 0.5,
                from_vertex: 100
            })
        );
        assert_eq!(s.learners, ["static", "longterm", "fast", "fastslow"]);
    }
    // fig5 and fig6 are the same runs.
    let (a, b) = (
        Scenario::builtin("fig5").unwrap(),
        Scenario::builtin("fig6").unwrap(),
    );
    assert_eq!(a.plant_seed(0, 3), b.plant_seed(0, 3));
    let s = Scenario::builtin("fig7").unwrap();
    assert_eq!(
        (s.course.as_str(), s.desired_speed, s.runs),
        ("offroad", 3.0, 5)
    );
    assert_eq!(s.weights.omega_cmd_rate, Some(20.0));
    assert_eq!(s.weights.set_fields(), vec![("omega_cmd_rate", 20.0)]);
    let t = Scenario::builtin("timing").unwrap();
    assert_eq!(t.units().len(), 2 * 4 * 2);
    assert_eq!(t.quick().unwrap().units().len(), 2 * 2 * 2);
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
}

#[test]
fn bad_values_name_the_file_and_field() {
    for (key, value, field, needle) in [
        ("runs", "0", "runs", "at least 1"),
        ("desired_speed", "-2.0", "desired_speed", "positive speed"),
        ("desired_speed", "nan", "desired_speed", "positive speed"),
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
        ("horizon_s", "3.05", "horizon_s", "whole number"),
        ("horizon_s", "0.0", "horizon_s", "positive time"),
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
fn configuration_gaps_and_overlaps_are_errors() {
    let text = BUILTIN_FILES.iter().find(|(n, _)| *n == "fig5").unwrap().1;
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
    let text = BUILTIN_FILES.iter().find(|(n, _)| *n == "fig5").unwrap().1;
    let e = inline_err(&text.replace("desired_speed = 2.0", "desired_sped = 2.0"));
    assert!(e.contains("bad.toml") && e.contains("desired_sped"), "{e}");
    let e = inline_err(&text.replace("kind = \"closed_loop\"", "kind = \"open_loop\""));
    assert!(e.contains("open_loop"), "{e}");
    let e = inline_err(&text.replace("from_vertex = 100", "from_vertex = 100\nfromvertex = 1"));
    assert!(e.contains("fromvertex"), "{e}");
    let e = inline_err(&text.replace("replicates = 1\n", ""));
    assert!(e.contains("replicates"), "{e}");
}

#[test]
fn quick_mode_may_not_enlarge() {
    let text = BUILTIN_FILES.iter().find(|(n, _)| *n == "fig5").unwrap().1;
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
fn seeds_are_deterministic_distinct_and_documented() {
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
    let seeds: BTreeSet<u64> = units.iter().map(|u| u.seed).collect();
    assert_eq!(seeds.len(), units.len(), "unit seeds collide");
    assert_eq!(s.units(), units, "unit list not deterministic");
    let ids: BTreeSet<&str> = units.iter().map(|u| u.id.as_str()).collect();
    assert_eq!(ids.len(), units.len());
    assert!(units[0].id.starts_with("timing-static-ekf-clarabel-r0"));
    // Plant seeds are shared across learners (common random numbers) but differ by run.
    assert_ne!(s.plant_seed(0, 1), s.plant_seed(0, 2));
    assert_ne!(s.plant_seed(0, 1), s.plant_seed(1, 1));
}

#[test]
fn name_lists_match_the_crates_that_implement_them() {
    assert_eq!(COURSES, fastslow_sim::Course::NAMES);
    let configs: Vec<&str> = fastslow_sim::Configuration::ALL
        .iter()
        .map(|c| c.name())
        .collect();
    assert_eq!(CONFIGURATIONS.to_vec(), configs);
    assert_eq!(LEARNERS, fastslow_learn::LEARNER_NAMES);
    assert_eq!(DT, fastslow_dynamics::DT);
}
