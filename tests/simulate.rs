//! End-to-end tests of `fastslow simulate`: determinism and the committed Fig. 4 log.

mod common;

use std::path::PathBuf;

use common::{fastslow, repo};

#[test]
fn same_seed_gives_a_byte_identical_log_and_another_seed_does_not() {
    let d = scratch("det");
    let run = |seed: &str, file: &str| {
        let out = d.join(file);
        let o = fastslow(&[
            "simulate",
            "--course",
            "circle",
            "--config",
            "loaded-oversteer",
            "--runs",
            "2",
            "--speed",
            "2.0",
            "--seed",
            seed,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read(out).unwrap()
    };
    let (a, b, c) = (run("11", "a.csv"), run("11", "b.csv"), run("12", "c.csv"));
    assert_eq!(a, b, "same seed, different bytes");
    assert_ne!(a, c, "different seeds, same bytes");
    // Parquet is deterministic too.
    let (p, q) = (run("11", "a.parquet"), run("11", "b.parquet"));
    assert_eq!(p, q);
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn committed_fig4_log_loads_with_expected_runs_and_labels() {
    let log = fastslow_io::Log::read(repo().join("datasets/sim/fig4.parquet")).unwrap();
    let runs: Vec<i64> = log.runs().iter().map(|(r, _)| *r).collect();
    assert_eq!(runs, (1..=20).collect::<Vec<i64>>());
    assert!((log.sample_period - 0.1).abs() < 1e-9);
    let config = &log.labels["config"];
    for (run, rows) in log.runs() {
        let expected = match run {
            2..=4 => "loaded",
            9..=12 => "loaded-understeer",
            13..=16 => "loaded-oversteer",
            17..=20 => "oversteer",
            _ => "nominal",
        };
        assert!(config[rows].iter().all(|c| c == expected), "run {run}");
    }
    let terrains: std::collections::BTreeSet<&str> =
        log.labels["terrain"].iter().map(String::as_str).collect();
    assert_eq!(
        terrains,
        ["concrete", "gravel", "sand"].into_iter().collect()
    );
    assert!(log.vertex.is_some() && log.x.is_some() && log.theta.is_some());
}

#[test]
fn committed_fig4_log_is_what_the_command_makes() {
    let d = scratch("regen");
    let out = d.join("fig4.parquet");
    let o = fastslow(&[
        "simulate",
        "--scenario",
        "fig4",
        "--speed",
        "2.0",
        "--seed",
        "4",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let fresh = fastslow_io::Log::read(&out).unwrap();
    let committed = fastslow_io::Log::read(repo().join("datasets/sim/fig4.parquet")).unwrap();
    assert!(
        fresh.data_eq(&committed),
        "datasets/sim/fig4.parquet is stale: regenerate it (see its README)"
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn bad_settings_are_one_line_errors() {
    for args in [
        vec!["simulate", "--course", "moon", "--out", "/tmp/x.csv"],
        vec![
            "simulate",
            "--course",
            "circle",
            "--config",
            "heavy",
            "--out",
            "/tmp/x.csv",
        ],
        vec![
            "simulate",
            "--course",
            "circle",
            "--speed=-1",
            "--out",
            "/tmp/x.csv",
        ],
        vec!["simulate", "--course", "circle", "--out", "/tmp/x.txt"],
    ] {
        let o = fastslow(&args);
        assert!(!o.status.success(), "{args:?}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(e.trim().lines().count(), 1, "{e}");
    }
}

fn scratch(name: &str) -> PathBuf {
    common::scratch("sim", name)
}

#[test]
fn flags_a_scenario_ignores_and_a_clamped_speed_are_errors() {
    let d = scratch("flags");
    let out = d.join("x.csv");
    let out = out.to_str().unwrap();
    let one_line = |args: &[&str]| {
        let o = fastslow(args);
        assert!(!o.status.success(), "{args:?}");
        let e = String::from_utf8_lossy(&o.stderr).trim().to_string();
        assert_eq!(e.lines().count(), 1, "{e}");
        e
    };
    let e = one_line(&[
        "simulate",
        "--scenario",
        "fig4",
        "--runs",
        "5",
        "--out",
        out,
    ]);
    assert!(e.contains("--runs") && e.contains("--scenario fig4"), "{e}");
    let e = one_line(&[
        "simulate",
        "--scenario",
        "fig4",
        "--config",
        "loaded",
        "--out",
        out,
    ]);
    assert!(e.contains("--config"), "{e}");
    let e = one_line(&[
        "simulate", "--course", "circle", "--speed", "100", "--out", out,
    ]);
    assert!(e.contains("--speed 100") && e.contains("3 m/s"), "{e}");
    let e = one_line(&[
        "simulate", "--course", "circle", "--runs", "5000000", "--out", out,
    ]);
    assert!(e.contains("--runs 5000000"), "{e}");
    assert!(
        !d.join("x.csv").exists(),
        "nothing is written on a bad flag"
    );
    // The limit itself is allowed.
    let o = fastslow(&[
        "simulate", "--course", "circle", "--speed", "3", "--out", out,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::remove_dir_all(&d).ok();
}
