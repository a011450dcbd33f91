//! End-to-end tests of the evidence machinery with the `fastslow` command: a user's scenario
//! with a sweep and replicates (tables, aggregate, seeds), zip mode, shards and merge of a sweep,
//! `report`, and every way a stale result could sneak into a results folder.

mod common;

use std::path::{Path, PathBuf};

use fastslow_io::Table;

fn scratch(name: &str) -> PathBuf {
    common::scratch("evidence", name)
}

fn ok(args: &[&str]) -> String {
    let o = common::fastslow(args);
    assert!(
        o.status.success(),
        "fastslow {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn fails(args: &[&str]) -> String {
    let o = common::fastslow(args);
    assert!(!o.status.success(), "fastslow {args:?} should have failed");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The acceptance scenario of the evidence issue: `[learner] n0 = 50`, a sweep of n0, three
/// replicates, two learners on the circle (short: one run each).
const SWEEP: &str = r#"
name = "mini"
description = "n0 sweep on the circle"
kind = "closed_loop"
course = "circle"
desired_speed = 2.0
runs = 1
replicates = 3
learners = ["fast", "fastslow"]
propagators = ["ekf"]
backends = ["osqp"]

[seeds]
base = 11

[[configurations]]
runs = "1"
config = "nominal"

[learner]
n0 = 50

[controller]
horizon_s = 1.0

[sweep]
"learner.n0" = [30, 300]

[[claims]]
id = "fastslow-vs-fast"
paper = "fastslow and fast alike on a nominal lap"
metric = "rms_lateral_m"
a = { learner = "fastslow" }
b = { learner = "fast" }
direction = "less"
"#;

fn write_scenario(dir: &Path, text: &str) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    let p = dir.join("mini.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn run(scenario: &Path, out: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "run",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    ok(&args)
}

#[test]
fn a_swept_replicated_scenario_writes_tidy_and_aggregate_tables() {
    let base = scratch("sweep");
    let file = write_scenario(&base, SWEEP);
    let out = base.join("out");
    run(&file, &out, &[]);
    let dir = out.join("mini");
    let t = Table::read_parquet(dir.join("table.parquet")).unwrap();
    // One row per run per unit: 2 settings x 2 learners x 3 replicates x 1 run.
    assert_eq!(t.n_rows(), 12);
    let n0 = t.i64("learner.n0").expect("a column per swept key");
    let rep = t.i64("replicate").unwrap();
    let seed = t.str("seed").unwrap();
    let learner = t.str("learner").unwrap();
    assert!(n0.iter().all(|v| *v == 30 || *v == 300));
    for i in 0..t.n_rows() {
        for j in 0..t.n_rows() {
            // Common random numbers: the same replicate has the same seed under every setting
            // and learner, different replicates different seeds.
            assert_eq!(rep[i] == rep[j], seed[i] == seed[j], "rows {i} and {j}");
        }
    }
    // Different settings gave different results (n0 matters to `fast`).
    let rms = t.f64("rms_lateral_m").unwrap();
    let pick = |l: &str, n: i64, r: i64| {
        (0..t.n_rows())
            .find(|&i| learner[i] == l && n0[i] == n && rep[i] == r)
            .map(|i| rms[i])
            .unwrap()
    };
    assert_ne!(pick("fast", 30, 0), pick("fast", 300, 0));

    let agg = Table::read_parquet(dir.join("aggregate.parquet")).unwrap();
    assert!(dir.join("aggregate.csv").is_file());
    for c in [
        "setting",
        "learner.n0",
        "learner",
        "metric",
        "n",
        "mean",
        "std",
        "ci_low",
        "ci_high",
    ] {
        assert!(
            agg.column(c).is_some(),
            "aggregate column {c} missing: {:?}",
            agg.names()
        );
    }
    let metric = agg.str("metric").unwrap();
    let (n, mean, lo, hi) = (
        agg.i64("n").unwrap(),
        agg.f64("mean").unwrap(),
        agg.f64("ci_low").unwrap(),
        agg.f64("ci_high").unwrap(),
    );
    let rows: Vec<usize> = (0..agg.n_rows())
        .filter(|&i| metric[i] == "rms_lateral_m")
        .collect();
    assert_eq!(rows.len(), 4, "one row per (setting, learner)");
    for &i in &rows {
        assert_eq!(n[i], 3);
        assert!(
            lo[i] <= mean[i] && mean[i] <= hi[i],
            "CI [{}, {}] around {}",
            lo[i],
            hi[i],
            mean[i]
        );
    }
    // The mean equals the mean of the per-run table's replicates.
    let agg_n0 = agg.i64("learner.n0").unwrap();
    let agg_l = agg.str("learner").unwrap();
    let i = rows
        .iter()
        .copied()
        .find(|&i| agg_l[i] == "fast" && agg_n0[i] == 30)
        .unwrap();
    let want = (0..3).map(|r| pick("fast", 30, r)).sum::<f64>() / 3.0;
    assert!((mean[i] - want).abs() < 1e-12, "{} vs {want}", mean[i]);
    // The summary states the claim with its difference, CI, p and n, and how to reproduce.
    let summary = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    assert!(summary.contains("fastslow-vs-fast") || summary.contains("fastslow and fast alike"));
    assert!(
        summary.contains("95 %") && summary.contains("Wilcoxon"),
        "{summary}"
    );
    assert!(
        summary.contains(&format!("fastslow run {}", file.display())),
        "{summary}"
    );
    assert!(dir.join("sweep-learner-n0-rms_lateral_m.png").is_file());

    // `report` recomputes the same tables from the folder without running anything.
    let before = std::fs::read(dir.join("aggregate.csv")).unwrap();
    std::fs::remove_file(dir.join("aggregate.csv")).unwrap();
    std::fs::remove_file(dir.join("summary.md")).unwrap();
    ok(&["report", dir.to_str().unwrap()]);
    assert_eq!(std::fs::read(dir.join("aggregate.csv")).unwrap(), before);
    assert!(dir.join("summary.md").is_file());
}

#[test]
fn zip_mode_pairs_the_lists() {
    let base = scratch("zip");
    let text = SWEEP.replace(
        "\"learner.n0\" = [30, 300]",
        "\"learner.n0\" = [30, 300]\n\"learner.alpha\" = [0.01, 0.1]\nmode = \"zip\"",
    );
    let file = write_scenario(&base, &text.replace("replicates = 3", "replicates = 1"));
    let out = base.join("out");
    run(&file, &out, &["--learner", "fast"]);
    let t = Table::read_parquet(out.join("mini/table.parquet")).unwrap();
    let pairs: Vec<(i64, f64)> = (0..t.n_rows())
        .map(|i| {
            (
                t.i64("learner.n0").unwrap()[i],
                t.f64("learner.alpha").unwrap()[i],
            )
        })
        .collect();
    assert_eq!(pairs, [(30, 0.01), (300, 0.1)]);
}

#[test]
fn a_sharded_sweep_merges_into_the_unsharded_tables() {
    let base = scratch("shards");
    let file = write_scenario(&base, &SWEEP.replace("replicates = 3", "replicates = 2"));
    let (a, b, m, whole) = (
        base.join("a"),
        base.join("b"),
        base.join("m"),
        base.join("whole"),
    );
    run(&file, &a, &["--shard", "1/3"]);
    run(&file, &b, &["--shard", "2/3"]);
    let c = base.join("c");
    run(&file, &c, &["--shard", "3/3"]);
    // A merge with a shard missing is refused and writes nothing.
    let e = fails(&[
        "merge",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--out",
        m.to_str().unwrap(),
    ]);
    assert!(e.contains("incomplete"), "{e}");
    assert!(
        !m.join("mini/units").exists(),
        "a refused merge left files behind"
    );
    ok(&[
        "merge",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        c.to_str().unwrap(),
        "--out",
        m.to_str().unwrap(),
    ]);
    run(&file, &whole, &[]);
    let read = |d: &Path, f: &str| Table::read_parquet(d.join("mini").join(f)).unwrap();
    // Everything but the wall-clock step times is equal.
    let untimed = |t: Table| {
        let mut out = Table::new();
        for name in t.names() {
            if !name.starts_with("step_ms") {
                out.push_column(name, t.column(name).unwrap().clone())
                    .unwrap();
            }
        }
        out
    };
    assert_eq!(
        untimed(read(&m, "table.parquet")),
        untimed(read(&whole, "table.parquet"))
    );
    let untimed_rows = |t: Table| {
        let metric = t.str("metric").unwrap().to_vec();
        let mut rows = Vec::new();
        for (i, m) in metric.iter().enumerate() {
            if m.starts_with("step_ms") {
                continue;
            }
            let row: Vec<String> = t
                .names()
                .iter()
                .map(|n| match t.column(n).unwrap() {
                    fastslow_io::Column::F64(v) => v[i].to_string(),
                    fastslow_io::Column::I64(v) => v[i].to_string(),
                    fastslow_io::Column::Str(v) => v[i].clone(),
                })
                .collect();
            rows.push(row);
        }
        rows
    };
    assert_eq!(
        untimed_rows(read(&m, "aggregate.parquet")),
        untimed_rows(read(&whole, "aggregate.parquet"))
    );
    // Merging again over a full folder needs --force.
    let e = fails(&[
        "merge",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        c.to_str().unwrap(),
        "--out",
        m.to_str().unwrap(),
    ]);
    assert!(e.contains("--force"), "{e}");
    ok(&[
        "merge",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        c.to_str().unwrap(),
        "--out",
        m.to_str().unwrap(),
        "--force",
    ]);
}

/// The unit files' modification times, by name.
fn unit_times(dir: &Path) -> Vec<(String, std::time::SystemTime)> {
    let mut v: Vec<_> = std::fs::read_dir(dir.join("units"))
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                e.metadata().unwrap().modified().unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

#[test]
fn stale_results_never_survive_into_a_folder() {
    let base = scratch("stale");
    let file = write_scenario(&base, &SWEEP.replace("replicates = 3", "replicates = 1"));
    let out = base.join("out");
    let dir = out.join("mini");
    let table = || Table::read_parquet(dir.join("table.parquet")).unwrap();
    run(&file, &out, &[]);
    let first = table();

    // 1. The same command again reuses everything.
    let log = run(&file, &out, &[]);
    assert!(log.contains("0 computed"), "{log}");
    assert_eq!(table(), first);

    // 2. Another --seed into the same folder recomputes every unit.
    let log = run(&file, &out, &["--seed", "12"]);
    assert!(log.contains("recomputing"), "{log}");
    assert!(log.contains("4 computed"), "{log}");
    let reseeded = table();
    assert_ne!(reseeded.f64("rms_lateral_m"), first.f64("rms_lateral_m"));
    let manifest = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
    assert!(manifest.contains("\"base_seed\": 12"));

    // 3. An edited scenario (same name, other setting) recomputes.
    std::fs::write(
        &file,
        SWEEP
            .replace("replicates = 3", "replicates = 1")
            .replace("horizon_s = 1.0", "horizon_s = 1.0\nr_c = 2.0"),
    )
    .unwrap();
    let log = run(&file, &out, &[]);
    assert!(
        log.contains("recomputing") && log.contains("4 computed"),
        "{log}"
    );

    // 4. --quick results never stand in for the full ones (the fig5 --quick case of the issue).
    let q = base.join("q");
    let quick_text = SWEEP
        .replace("replicates = 3", "replicates = 1\n")
        .replace("runs = 1\n", "runs = 2\n")
        .replace("runs = \"1\"", "runs = \"1-2\"")
        + "\n[quick]\nruns = 1\n";
    let qfile = write_scenario(&base.join("qq"), &quick_text);
    run(&qfile, &q, &["--quick"]);
    let before = unit_times(&q.join("mini"));
    let log = run(&qfile, &q, &[]);
    assert!(log.contains("recomputing"), "{log}");
    let t = Table::read_parquet(q.join("mini/table.parquet")).unwrap();
    assert_eq!(t.n_rows(), 2 * 2 * 2, "the full run has 2 runs per unit");
    assert_ne!(unit_times(&q.join("mini")), before);
    let manifest = std::fs::read_to_string(q.join("mini/manifest.json")).unwrap();
    assert!(manifest.contains("\"quick\": false"));

    // 5. `report` refuses a folder whose unit files do not match its manifest.
    let unit = std::fs::read_dir(dir.join("units"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let text = std::fs::read_to_string(&unit).unwrap();
    let fp_start = text.find("\"fingerprint\": \"").unwrap() + 16;
    let mut tampered = text.clone();
    tampered.replace_range(fp_start..fp_start + 4, "0000");
    std::fs::write(&unit, tampered).unwrap();
    let e = fails(&["report", dir.to_str().unwrap()]);
    assert!(e.contains("other settings"), "{e}");
}

#[test]
fn resources_and_outputs_are_checked_before_work_starts() {
    let base = scratch("limits");
    let file = write_scenario(&base, SWEEP);
    let out = base.join("out");
    let e = fails(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "100000",
    ]);
    assert!(e.contains("--jobs") && e.contains("cores"), "{e}");
    let e = fails(&[
        "run",
        write_scenario(
            &base.join("h"),
            &SWEEP.replace("horizon_s = 1.0", "horizon_s = 1e9"),
        )
        .to_str()
        .unwrap(),
    ]);
    assert!(
        e.contains("controller.horizon_s") && e.contains("limit"),
        "{e}"
    );
    let e = fails(&[
        "run",
        write_scenario(
            &base.join("s"),
            &SWEEP.replace("desired_speed = 2.0", "desired_speed = 100.0"),
        )
        .to_str()
        .unwrap(),
    ]);
    assert!(e.contains("desired_speed"), "{e}");
    // An unwritable --out is found before any unit runs (a file where the folder should be).
    let blocker = base.join("blocker");
    std::fs::write(&blocker, b"x").unwrap();
    let t = std::time::Instant::now();
    let e = fails(&[
        "run",
        file.to_str().unwrap(),
        "--out",
        blocker.join("sub").to_str().unwrap(),
    ]);
    assert!(e.contains("--out"), "{e}");
    assert!(
        t.elapsed().as_secs_f64() < 5.0,
        "the units ran before the --out check"
    );
}
