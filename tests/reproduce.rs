//! End-to-end tests of `fastslow reproduce --quick` (every experiment, fixed seeds): the tables'
//! schemas, finiteness, the files each experiment writes, the direction of each claim of the
//! paper, and that a sharded-then-merged sweep gives the same table as an unsharded one.

mod common;

use std::path::{Path, PathBuf};

use fastslow_io::{Column, Table};

fn scratch(name: &str) -> PathBuf {
    common::scratch("repro", name)
}

/// Runs `fastslow ARGS` and asserts it succeeds.
fn fastslow(args: &[&str]) {
    let o = common::fastslow(args);
    assert!(
        o.status.success(),
        "fastslow {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Runs `reproduce NAME --quick` into a fresh folder and returns the experiment's folder.
fn quick(name: &str, extra: &[&str]) -> PathBuf {
    let out = scratch(name);
    let mut args = vec!["reproduce", name, "--quick", "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    fastslow(&args);
    out.join(name)
}

fn table(dir: &Path) -> Table {
    for f in ["table.parquet", "table.csv", "summary.md", "manifest.json"] {
        assert!(dir.join(f).is_file(), "{} missing", dir.join(f).display());
    }
    let t = Table::read_parquet(dir.join("table.parquet")).unwrap();
    assert!(t.n_rows() > 0);
    for name in t.names() {
        if let Some(Column::F64(v)) = t.column(name) {
            assert!(
                v.iter().all(|x| x.is_finite()),
                "column {name} has a non-finite value"
            );
        }
    }
    t
}

fn has_columns(t: &Table, cols: &[&str]) {
    for c in cols {
        assert!(
            t.column(c).is_some(),
            "column {c} missing; have {:?}",
            t.names()
        );
    }
}

/// Rows of `metric` for `learner`, as (run, value).
fn rows(t: &Table, learner: &str, metric: &str) -> Vec<(i64, f64)> {
    let l = t.str("learner").unwrap();
    let r = t.i64("run").unwrap();
    let m = t.f64(metric).unwrap();
    (0..t.n_rows())
        .filter(|&i| l[i] == learner)
        .map(|i| (r[i], m[i]))
        .collect()
}

fn figures(dir: &Path, names: &[&str]) {
    for n in names {
        for ext in ["png", "svg"] {
            let f = dir.join(format!("{n}.{ext}"));
            assert!(
                std::fs::metadata(&f)
                    .map(|m| m.len() > 2000)
                    .unwrap_or(false),
                "{} missing or empty",
                f.display()
            );
        }
    }
}

#[test]
fn fig4_quick_prediction_claims() {
    let dir = quick("fig4", &["--seed", "4"]);
    let t = table(&dir);
    has_columns(
        &t,
        &[
            "run",
            "learner",
            "config",
            "mrmse_median",
            "mrmse_q25",
            "mrmse_q75",
            "mrmsz_median",
            "mrmsz_q25",
            "mrmsz_q75",
        ],
    );
    figures(&dir, &["fig4"]);
    // Quartiles are ordered.
    for m in ["mrmse", "mrmsz"] {
        let (a, b, c) = (
            t.f64(&format!("{m}_q25")).unwrap(),
            t.f64(&format!("{m}_median")).unwrap(),
            t.f64(&format!("{m}_q75")).unwrap(),
        );
        assert!((0..t.n_rows()).all(|i| a[i] <= b[i] && b[i] <= c[i]));
    }
    // Direction of the claims: on the loaded runs (2-4), fast adaptation + long-term learning
    // predict better than fast adaptation alone, and the BLR z-scores are near 1 (calibrated),
    // nowhere near the over-confidence of a model that ignores its uncertainty.
    let loaded = |l: &str, m: &str| {
        let v: Vec<f64> = rows(&t, l, m)
            .into_iter()
            .filter(|(r, _)| (2..=4).contains(r))
            .map(|(_, v)| v)
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    assert!(loaded("fastslow", "mrmse_median") < loaded("fast", "mrmse_median"));
    for l in ["fast", "fastslow"] {
        for (_, z) in rows(&t, l, "mrmsz_median") {
            assert!((0.5..1.6).contains(&z), "{l}: M-RMSZ {z}");
        }
    }
}

#[test]
fn fig5_fig6_quick_closed_loop_claims() {
    let dir = quick("fig5", &["--seed", "5"]);
    let t = table(&dir);
    has_columns(
        &t,
        &[
            "run",
            "learner",
            "rms_lateral_m",
            "max_lateral_m",
            "mean_speed_mps",
            "step_ms_median",
            "fallbacks",
            "finished",
        ],
    );
    figures(&dir, &["fig5", "fig6"]);
    assert!(
        t.i64("finished").unwrap().iter().all(|f| *f == 1),
        "every run finishes the two laps"
    );
    assert!(
        t.f64("max_lateral_m").unwrap().iter().all(|e| *e < 2.0),
        "|e_c| < 2 m everywhere"
    );
    let mean = |l: &str| {
        let v = rows(&t, l, "rms_lateral_m");
        v.iter().map(|(_, x)| x).sum::<f64>() / v.len() as f64
    };
    // After the disturbance the static model is worst; the paper's method beats it.
    assert!(
        mean("fastslow") < mean("static"),
        "fastslow {} vs static {}",
        mean("fastslow"),
        mean("static")
    );
    let lt = rows(&t, "longterm", "rms_lateral_m");
    assert!(lt[1].1 < lt[0].1, "longterm improves after run 1: {lt:?}");
    let summary = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    assert!(summary.contains("The paper's claims") && summary.contains("fig5.png"));

    let dir6 = quick("fig6", &["--seed", "5"]);
    let t6 = table(&dir6);
    figures(&dir6, &["fig6"]);
    // fig5 and fig6 drive the same runs (same base seed): same per-run lateral errors.
    assert_eq!(
        rows(&t6, "static", "rms_lateral_m"),
        rows(&t, "static", "rms_lateral_m")
    );
}

#[test]
fn fig7_quick_high_speed() {
    let dir = quick("fig7", &["--seed", "7"]);
    let t = table(&dir);
    figures(&dir, &["fig7"]);
    assert!(t.i64("finished").unwrap().iter().all(|f| *f == 1));
    for (run, rms) in rows(&t, "fastslow", "rms_lateral_m") {
        assert!(
            rms < 0.25,
            "run {run}: RMS lateral error {rms} m (paper: 0.25 m)"
        );
    }
    for (run, v) in rows(&t, "fastslow", "mean_speed_mps") {
        assert!(v > 1.6, "run {run}: average speed {v} m/s (paper: 1.6 m/s)");
    }
}

#[test]
fn timing_quick() {
    let dir = quick("timing", &[]);
    let t = table(&dir);
    // The step-time distribution per backend and propagator, the paper's 70 ms marked.
    figures(&dir, &["timing"]);
    let summary = std::fs::read_to_string(dir.join("summary.md")).unwrap();
    assert!(
        summary.contains("fastslow reproduce timing --quick"),
        "{summary}"
    );
    has_columns(
        &t,
        &[
            "backend",
            "learner",
            "propagator",
            "step_ms_median",
            "step_ms_p99",
        ],
    );
    let backends: std::collections::BTreeSet<&str> = t
        .str("backend")
        .unwrap()
        .iter()
        .map(String::as_str)
        .collect();
    assert_eq!(
        backends,
        ["clarabel", "osqp", "riccati"].into_iter().collect()
    );
    let medians = t.f64("step_ms_median").unwrap();
    assert!(medians.iter().all(|m| *m > 0.0));
    // Timing claims are about optimised code (the README's test command is `--release`); an
    // unoptimised build of the solvers is 10-30x slower and says nothing about the paper's 70 ms.
    if !cfg!(debug_assertions) {
        assert!(
            medians.iter().all(|m| *m < 70.0),
            "median step times (ms): {medians:?}"
        );
    }
}

#[test]
fn sharded_then_merged_equals_unsharded() {
    let base = scratch("shards");
    let (a, b, m, whole) = (
        base.join("a"),
        base.join("b"),
        base.join("merged"),
        base.join("whole"),
    );
    for (shard, out) in [("1/2", &a), ("2/2", &b)] {
        fastslow(&[
            "reproduce",
            "fig4",
            "--quick",
            "--shard",
            shard,
            "--out",
            out.to_str().unwrap(),
        ]);
    }
    fastslow(&[
        "merge",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--out",
        m.to_str().unwrap(),
    ]);
    fastslow(&[
        "reproduce",
        "fig4",
        "--quick",
        "--out",
        whole.to_str().unwrap(),
    ]);
    let (tm, tw) = (table(&m.join("fig4")), table(&whole.join("fig4")));
    assert_eq!(tm, tw, "merged shards differ from the unsharded run");
    figures(&m.join("fig4"), &["fig4"]);
    // Resume: a second run recomputes nothing and writes the same table.
    fastslow(&[
        "reproduce",
        "fig4",
        "--quick",
        "--out",
        whole.to_str().unwrap(),
    ]);
    assert_eq!(table(&whole.join("fig4")), tw);
}
