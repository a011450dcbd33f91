use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use super::*;
use crate::testutil::scratch_dir;

struct U(String);
impl WorkUnit for U {
    fn id(&self) -> &str {
        &self.0
    }
    fn fingerprint(&self) -> &str {
        "fp"
    }
}

/// A unit whose fingerprint is chosen by the test (the settings it stands for).
struct F(String, String);
impl WorkUnit for F {
    fn id(&self) -> &str {
        &self.0
    }
    fn fingerprint(&self) -> &str {
        &self.1
    }
}

#[test]
fn a_result_made_under_other_settings_is_recomputed() {
    let dir = scratch_dir("stale");
    let calls = AtomicUsize::new(0);
    let f = |u: &F| -> std::result::Result<String, String> {
        calls.fetch_add(1, Ordering::SeqCst);
        Ok(format!("{} under {}", u.0, u.1))
    };
    let under = |fp: &str| -> Vec<F> { (0..3).map(|i| F(format!("u{i}"), fp.into())).collect() };
    let first = run_units(&under("quick"), 2, &dir, f).unwrap();
    assert!(first.iter().all(|o| !o.resumed));
    // Same ids, other settings: nothing may be reused.
    let second = run_units(&under("full"), 2, &dir, f).unwrap();
    assert!(
        second.iter().all(|o| !o.resumed),
        "stale results were reused"
    );
    assert!(second.iter().all(|o| o.result.ends_with("under full")));
    assert_eq!(calls.load(Ordering::SeqCst), 6);
    // The same settings again: everything is reused.
    let third = run_units(&under("full"), 2, &dir, f).unwrap();
    assert!(third.iter().all(|o| o.resumed));
    assert_eq!(calls.load(Ordering::SeqCst), 6);
    assert_eq!(read_unit::<String>(&dir, "u1", "quick"), None);
    assert_eq!(
        read_unit::<String>(&dir, "u1", "full").as_deref(),
        Some("u1 under full")
    );
    // A file from before fingerprints existed (no field) is stale too.
    std::fs::write(unit_path(&dir, "u2"), r#"{"unit":"u2","result":"old"}"#).unwrap();
    assert!(matches!(
        stored_unit::<String>(&dir, "u2", "full"),
        Stored::Stale { .. }
    ));
}

fn units(n: usize) -> Vec<U> {
    (0..n).map(|i| U(format!("u{i:03}"))).collect()
}

#[test]
fn shard_parse_accepts_k_of_n() {
    assert_eq!(Shard::parse("3/8").unwrap(), Shard { index: 3, count: 8 });
    assert_eq!(Shard::parse(" 1 / 1 ").unwrap(), Shard::ALL);
    assert_eq!("2/5".parse::<Shard>().unwrap().to_string(), "2/5");
}

#[test]
fn shard_parse_errors_say_what_is_wrong() {
    for (text, needle) in [
        ("3", "expected K/N"),
        ("a/4", "K (before the /)"),
        ("1/x", "N (after the /)"),
        ("1/0", "N must be at least 1"),
        ("0/4", "1-based"),
        ("5/4", "must not exceed N"),
        ("-1/4", "K (before the /)"),
    ] {
        let e = Shard::parse(text).unwrap_err().to_string();
        assert!(e.contains(needle) && e.contains(text), "{text}: {e}");
    }
}

#[test]
fn shards_partition_the_units_exactly() {
    for n_units in [0, 1, 7, 16, 33] {
        for n in 1..=9 {
            let mut hits = vec![0usize; n_units];
            for k in 1..=n {
                let s = Shard { index: k, count: n };
                let mine = s.select(0..n_units);
                // Balanced: sizes differ by at most one.
                assert!(mine.len() >= n_units / n && mine.len() <= n_units.div_ceil(n));
                for i in mine {
                    hits[i] += 1;
                }
            }
            assert!(
                hits.iter().all(|&h| h == 1),
                "{n_units} units, {n} shards: {hits:?}"
            );
        }
    }
}

#[test]
fn run_units_returns_results_in_unit_order_and_writes_files() {
    let dir = scratch_dir("run-order");
    let us = units(12);
    let out = run_units(
        &us,
        3,
        &dir,
        |u: &U| -> std::result::Result<usize, String> {
            Ok(u.0[1..].parse::<usize>().unwrap() * 10)
        },
    )
    .unwrap();
    let got: Vec<_> = out
        .iter()
        .map(|o| (o.id.as_str(), o.result, o.resumed))
        .collect();
    let want: Vec<_> = us
        .iter()
        .enumerate()
        .map(|(i, u)| (u.0.as_str(), i * 10, false))
        .collect();
    assert_eq!(got, want);
    for u in &us {
        assert_eq!(
            read_unit::<usize>(&dir, &u.0, "fp"),
            Some(u.0[1..].parse::<usize>().unwrap() * 10)
        );
    }
}

#[test]
fn resume_skips_finished_units_and_reruns_corrupt_ones() {
    let dir = scratch_dir("resume");
    let us = units(10);
    let calls = AtomicUsize::new(0);
    let f = |u: &U| -> std::result::Result<String, String> {
        calls.fetch_add(1, Ordering::SeqCst);
        Ok(format!("done {}", u.0))
    };
    // First pass: units 3 and 7 fail, the rest are written.
    let failing = |u: &U| -> std::result::Result<String, String> {
        if u.0 == "u003" || u.0 == "u007" {
            return Err("simulated crash".into());
        }
        f(u)
    };
    let e = run_units(&us, 2, &dir, failing).unwrap_err().to_string();
    assert!(
        e.contains("u003") && e.contains("u007") && e.contains("simulated crash"),
        "{e}"
    );
    assert_eq!(calls.load(Ordering::SeqCst), 8);

    // Corrupt one finished file (a half-written file from a foreign tool, say).
    std::fs::write(unit_path(&dir, "u005"), b"{\"unit\": \"u005\", \"res").unwrap();

    calls.store(0, Ordering::SeqCst);
    let out = run_units(&us, 2, &dir, f).unwrap();
    // Only the two failed units and the corrupt one were run again.
    assert_eq!(calls.load(Ordering::SeqCst), 3);
    let rerun: Vec<_> = out
        .iter()
        .filter(|o| !o.resumed)
        .map(|o| o.id.as_str())
        .collect();
    assert_eq!(rerun, vec!["u003", "u005", "u007"]);
    assert!(out.iter().all(|o| o.result == format!("done {}", o.id)));

    // Third pass: nothing left to do.
    calls.store(0, Ordering::SeqCst);
    run_units(&us, 2, &dir, f).unwrap();
    assert_eq!(calls.load(Ordering::SeqCst), 0);
}

#[test]
fn a_result_file_of_another_unit_is_not_trusted() {
    let dir = scratch_dir("resume-foreign");
    let us = units(2);
    run_units(&us, 1, &dir, |_: &U| -> std::result::Result<u32, String> {
        Ok(1)
    })
    .unwrap();
    std::fs::copy(unit_path(&dir, "u000"), unit_path(&dir, "u001")).unwrap();
    std::fs::write(
        unit_path(&dir, "u001"),
        std::fs::read_to_string(unit_path(&dir, "u001"))
            .unwrap()
            .replace("u000", "other"),
    )
    .unwrap();
    assert_eq!(read_unit::<u32>(&dir, "u001", "fp"), None);
}

#[test]
fn atomic_results_leave_no_temporary_files() {
    let dir = scratch_dir("no-temp");
    let us = units(20);
    run_units(
        &us,
        4,
        &dir,
        |u: &U| -> std::result::Result<Vec<f64>, String> { Ok(vec![u.0.len() as f64; 100]) },
    )
    .unwrap();
    let names: Vec<String> = std::fs::read_dir(dir.join("units"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 20);
    assert!(
        names
            .iter()
            .all(|n| n.ends_with(".json") && !n.starts_with('.')),
        "{names:?}"
    );
}

#[test]
fn duplicate_and_unsafe_ids_are_rejected_before_running() {
    let dir = scratch_dir("dup");
    let ran = Mutex::new(0);
    let f = |_: &U| -> std::result::Result<u8, String> {
        *ran.lock().unwrap() += 1;
        Ok(0)
    };
    let e = run_units(&[U("a".into()), U("a".into())], 1, &dir, f).unwrap_err();
    assert!(
        matches!(e, ExperimentError::DuplicateUnit(ref id) if id == "a"),
        "{e}"
    );
    let e = run_units(&[U("../evil".into())], 1, &dir, f)
        .unwrap_err()
        .to_string();
    assert!(e.contains("../evil"), "{e}");
    assert_eq!(*ran.lock().unwrap(), 0);
}

#[test]
fn results_do_not_depend_on_jobs() {
    let us = units(9);
    let f = |u: &U| -> std::result::Result<u64, String> {
        Ok(crate::scenario::derive_seed(1, &[&u.0], &[]))
    };
    let a = run_units(&us, 1, &scratch_dir("jobs-1"), f).unwrap();
    let b = run_units(&us, 4, &scratch_dir("jobs-4"), f).unwrap();
    assert_eq!(a, b);
}

#[test]
fn shard_plan_partitions_a_multi_scenario_sweep() {
    let scenarios: Vec<crate::scenario::Scenario> = crate::scenario::BUILTIN_NAMES
        .iter()
        .map(|n| crate::scenario::Scenario::builtin(n).unwrap())
        .collect();
    let total: usize = scenarios.iter().map(|s| s.units().len()).sum();
    for n in [1, 3, 8, 40] {
        let mut seen = std::collections::HashMap::new();
        for k in 1..=n {
            for (s, units) in shard_plan(&scenarios, Shard { index: k, count: n }) {
                for u in units {
                    assert_eq!(u.scenario, s.name);
                    *seen.entry(u.id).or_insert(0) += 1;
                }
            }
        }
        assert_eq!(seen.len(), total, "{n} shards");
        assert!(seen.values().all(|&c| c == 1));
    }
}
