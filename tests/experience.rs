//! End-to-end tests of persistent experience (`--experience DIR` on `run` and `eval`, issue #11
//! item 7): a sequence split over several processes gives the tables of one process, and
//! corrupt, incompatible or foreign memories are clear errors before anything runs.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use fastslow_io::{Column, Table};

fn scratch(name: &str) -> PathBuf {
    common::scratch("experience", name)
}

fn ok(args: &[&str]) -> String {
    let o = common::fastslow(args);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(o.status.success(), "fastslow {args:?} failed: {err}");
    err
}

/// Runs `fastslow ARGS` expecting failure; returns the error line.
fn fails(args: &[&str]) -> String {
    let o = common::fastslow(args);
    assert!(!o.status.success(), "fastslow {args:?} succeeded");
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    err.lines()
        .rfind(|l| l.starts_with("error"))
        .unwrap_or_else(|| panic!("no error line in {err}"))
        .to_string()
}

/// A four-run sequence, configuration changed at run 3, two learners (one with a store).
const SCENARIO: &str = r#"
name = "memory"
description = "persistent experience round trip"
kind = "closed_loop"
course = "circle"
desired_speed = 2.0
runs = 4
replicates = 1
learners = ["static", "fastslow"]
propagators = ["ekf"]
backends = ["osqp"]
timing_steps = 0
figures = ["fig5"]

[seeds]
base = 77

[[configurations]]
runs = "1-2"
config = "nominal"

[[configurations]]
runs = "3-4"
config = "oversteer"

[controller]
horizon_s = 3.0
"#;

/// Columns that are wall-clock measurements, not results.
const TIMING: [&str; 2] = ["step_ms_median", "step_ms_p99"];

/// The rows of a table by (unit, run) (or (learner, run) for eval tables), every value but the
/// timing columns as exact text (floats by their bits).
fn rows(t: &Table, key: &str) -> BTreeMap<(String, i64), Vec<String>> {
    let keys = t.str(key).unwrap();
    let runs = t.i64("run").unwrap();
    let mut out = BTreeMap::new();
    for i in 0..t.n_rows() {
        let mut row = Vec::new();
        for name in t.names() {
            if TIMING.contains(&name.as_str()) {
                continue;
            }
            row.push(match t.column(name).unwrap() {
                Column::F64(v) => format!("{name}={:016x}", v[i].to_bits()),
                Column::I64(v) => format!("{name}={}", v[i]),
                Column::Str(v) => format!("{name}={}", v[i]),
            });
        }
        assert!(out.insert((keys[i].clone(), runs[i]), row).is_none());
    }
    out
}

fn scenario_file(dir: &Path, text: &str) -> String {
    let p = dir.join("memory.toml");
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

fn run_table(out: &Path) -> BTreeMap<(String, i64), Vec<String>> {
    rows(
        &Table::read_parquet(out.join("memory/table.parquet")).unwrap(),
        "unit",
    )
}

#[test]
fn a_run_sequence_split_over_processes_gives_the_tables_of_one() {
    let d = scratch("split");
    let s = scenario_file(&d, SCENARIO);
    let mem = d.join("mem");
    let m = mem.to_str().unwrap();
    let whole = d.join("whole");
    ok(&["run", &s, "--out", whole.to_str().unwrap()]);
    let whole = run_table(&whole);
    assert_eq!(whole.len(), 8);
    // Runs 1, then 2-3, then 4, each in its own process continuing the memory.
    let mut parts = BTreeMap::new();
    for (i, until) in [Some("1"), Some("3"), None].into_iter().enumerate() {
        let out = d.join(format!("part{i}"));
        let mut args = vec!["run", &s, "--out", out.to_str().unwrap(), "--experience", m];
        if let Some(k) = until {
            args.extend(["--until-run", k]);
        }
        ok(&args);
        let t = run_table(&out);
        assert_eq!(t.len(), [2, 4, 2][i], "part {i}");
        parts.extend(t);
        // The per-step logs of the continued runs carry their own run numbers.
        let steps =
            Table::read_parquet(out.join("memory/steps/memory-fastslow-ekf-osqp-r0.parquet"))
                .unwrap();
        let first = [1, 2, 4][i];
        assert_eq!(steps.i64("run").unwrap()[0], first, "part {i}");
    }
    assert_eq!(
        parts.keys().collect::<Vec<_>>(),
        whole.keys().collect::<Vec<_>>()
    );
    for (k, row) in &whole {
        assert_eq!(
            &parts[k], row,
            "{k:?} differs between one process and three"
        );
    }
    // The memory holds the whole sequence, one folder per unit; nothing is left to drive.
    for unit in ["memory-static-ekf-osqp-r0", "memory-fastslow-ekf-osqp-r0"] {
        let rec: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(mem.join(unit).join("memory.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(rec["runs"], 4, "{unit}");
        assert_eq!(rec["configurations"][2], "oversteer");
    }
    let files: Vec<String> = std::fs::read_dir(mem.join("memory-fastslow-ekf-osqp-r0"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let mut files = files;
    files.sort();
    assert_eq!(files, ["memory.json", "omega.4.parquet", "v.4.parquet"]);
    let e = fails(&[
        "run",
        &s,
        "--out",
        d.join("again").to_str().unwrap(),
        "--experience",
        m,
    ]);
    assert!(e.contains("nothing is left to drive"), "{e}");
    // Another seed, another controller or another configuration of a held run: refused.
    let e = fails(&[
        "run",
        &s,
        "--seed",
        "78",
        "--out",
        d.join("x").to_str().unwrap(),
        "--experience",
        m,
    ]);
    assert!(
        e.contains("other settings") && e.contains("memory.json"),
        "{e}"
    );
    let edited = SCENARIO.replace("horizon_s = 3.0", "horizon_s = 2.0");
    let e = fails(&[
        "run",
        &scenario_file(&d, &edited),
        "--out",
        d.join("x").to_str().unwrap(),
        "--experience",
        m,
    ]);
    assert!(e.contains("other settings"), "{e}");
    let edited = SCENARIO
        .replace("runs = \"1-2\"", "runs = \"1\"")
        .replace("runs = \"3-4\"", "runs = \"2-4\"");
    let e = fails(&[
        "run",
        &scenario_file(&d, &edited),
        "--out",
        d.join("x").to_str().unwrap(),
        "--experience",
        m,
    ]);
    assert!(
        e.contains("run 2 was driven in configuration `nominal`"),
        "{e}"
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn corrupt_incompatible_or_misused_memories_are_clear_errors() {
    let d = scratch("corrupt");
    let s = scenario_file(
        &d,
        &SCENARIO.replace("[\"static\", \"fastslow\"]", "[\"fastslow\"]"),
    );
    let mem = d.join("mem");
    let m = mem.to_str().unwrap();
    let out = d.join("out");
    let o = out.to_str().unwrap();
    ok(&["run", &s, "--out", o, "--experience", m, "--until-run", "1"]);
    let unit = mem.join("memory-fastslow-ekf-osqp-r0");
    let record = unit.join("memory.json");
    let good = std::fs::read_to_string(&record).unwrap();
    let store = unit.join("omega.1.parquet");
    let bytes = std::fs::read(&store).unwrap();
    let continue_ = || fails(&["run", &s, "--out", o, "--experience", m]);

    // A truncated store file.
    std::fs::write(&store, &bytes[..bytes.len() / 2]).unwrap();
    let e = continue_();
    assert!(
        e.contains("omega.1.parquet") && e.contains("--experience"),
        "{e}"
    );
    // Not Parquet at all.
    std::fs::write(&store, b"run,t\n1,2\n").unwrap();
    assert!(continue_().contains("omega.1.parquet"));
    // A missing store file.
    std::fs::remove_file(&store).unwrap();
    assert!(continue_().contains("omega.1.parquet"));
    std::fs::write(&store, &bytes).unwrap();
    // Another memory format version, a garbage record, a record of another unit.
    std::fs::write(&record, good.replace("\"version\": 1", "\"version\": 99")).unwrap();
    let e = continue_();
    assert!(
        e.contains("memory format version 99") && e.contains("memory.json"),
        "{e}"
    );
    std::fs::write(&record, "{ not json").unwrap();
    assert!(continue_().contains("not a memory record"));
    std::fs::write(
        &record,
        good.replace("\"unit\": \"memory-", "\"unit\": \"other-"),
    )
    .unwrap();
    assert!(continue_().contains("never mixed"));
    // A store of another store schema version (the learner refuses it).
    std::fs::write(&record, &good).unwrap();
    let mut f = fastslow_io::ExperienceFile::read(&store).unwrap();
    f.store_version = 7;
    f.write(&store).unwrap();
    let e = continue_();
    assert!(e.contains("schema version 7"), "{e}");
    std::fs::write(&store, &bytes).unwrap();
    // Restored, it continues.
    ok(&["run", &s, "--out", o, "--experience", m, "--until-run", "2"]);

    // Misuse: --until-run without --experience or out of range, a predictive scenario, gp.
    let out = common::fastslow(&["run", &s, "--out", o, "--until-run", "2"]);
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && e.contains("--experience <DIR>"),
        "{e}"
    );
    let e = fails(&["run", &s, "--out", o, "--experience", m, "--until-run", "9"]);
    assert!(e.contains("runs 1 to 4"), "{e}");
    let fig4 = common::repo().join("crates/experiments/scenarios/fig4.toml");
    let e = fails(&[
        "run",
        fig4.to_str().unwrap(),
        "--quick",
        "--out",
        o,
        "--experience",
        m,
    ]);
    assert!(e.contains("predictive"), "{e}");
    let e = fails(&["run", &s, "--learner", "gp", "--out", o, "--experience", m]);
    assert!(e.contains("`gp`"), "{e}");
    std::fs::remove_dir_all(&d).ok();
}

/// Keeps the header and the rows of `runs` of a CSV log.
fn csv_runs(text: &str, runs: &[i64]) -> String {
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let col = header.split(',').position(|c| c == "run").unwrap();
    let mut out = format!("{header}\n");
    for l in lines {
        let run: i64 = l.split(',').nth(col).unwrap().parse().unwrap();
        if runs.contains(&run) {
            out.push_str(l);
            out.push('\n');
        }
    }
    out
}

#[test]
fn an_eval_sequence_split_over_processes_gives_the_table_of_one() {
    let d = scratch("eval");
    let log = d.join("log.csv");
    ok(&[
        "simulate",
        "--course",
        "circle",
        "--config",
        "loaded-oversteer",
        "--runs",
        "4",
        "--speed",
        "2.0",
        "--seed",
        "5",
        "--out",
        log.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&log).unwrap();
    let (a, b) = (d.join("a.csv"), d.join("b.csv"));
    std::fs::write(&a, csv_runs(&text, &[1, 2])).unwrap();
    std::fs::write(&b, csv_runs(&text, &[3, 4])).unwrap();
    let mem = d.join("mem");
    let eval = |data: &Path, out: &str, memory: bool| {
        let out = d.join(out);
        let mut args = vec![
            "eval",
            "--dataset",
            data.to_str().unwrap(),
            "--learners",
            "static,longterm,fastslow",
            "--horizon",
            "2",
            "--out",
            out.to_str().unwrap(),
        ];
        if memory {
            args.extend(["--experience", mem.to_str().unwrap()]);
        }
        ok(&args);
        rows(
            &Table::read_parquet(out.join("table.parquet")).unwrap(),
            "learner",
        )
    };
    let whole = eval(&log, "whole", false);
    let mut parts = eval(&a, "a", true);
    parts.extend(eval(&b, "b", true));
    assert!(whole.len() >= 9, "{}", whole.len());
    assert_eq!(parts, whole);
    // Without the memory the second half differs (the long-term learners forgot runs 1-2).
    let alone = eval(&b, "alone", false);
    let k = ("fastslow".to_string(), 3);
    assert_ne!(alone[&k], whole[&k]);
    // The memory is checked: another axis is another memory; gp has none.
    let e = fails(&[
        "eval",
        "--dataset",
        b.to_str().unwrap(),
        "--learners",
        "gp",
        "--out",
        d.join("x").to_str().unwrap(),
        "--experience",
        mem.to_str().unwrap(),
    ]);
    assert!(e.contains("`gp`"), "{e}");
    std::fs::remove_dir_all(&d).ok();
}
