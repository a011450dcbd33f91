//! End-to-end tests of `fastslow eval` on bad input: one clear error line naming the real cause.

mod common;

use std::path::{Path, PathBuf};

use common::fastslow;

fn scratch(name: &str) -> PathBuf {
    common::scratch("eval", name)
}

/// Runs `eval` on `dataset` expecting failure; returns stderr, which must be one line.
fn fails(dataset: &Path, out: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "eval",
        "--dataset",
        dataset.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--learners",
        "static,fast",
    ];
    args.extend_from_slice(extra);
    let o = fastslow(&args);
    let err = String::from_utf8_lossy(&o.stderr).trim().to_string();
    assert!(!o.status.success(), "expected failure, stderr: {err}");
    assert_eq!(
        err.lines().count(),
        1,
        "one error line expected, got: {err}"
    );
    err
}

/// A 10 Hz log of `runs` runs of `n` samples; `omega(run, i)` gives each omega cell's text.
fn log(runs: usize, n: usize, omega: impl Fn(usize, usize) -> String) -> String {
    let mut s = String::from("run,t,v_cmd,omega_cmd,v,omega,vertex\n");
    for r in 0..runs {
        for i in 0..n {
            let w = 0.3 * (i as f64 * 0.2).sin();
            s.push_str(&format!(
                "{r},{:.1},1.0,{w},0.9,{},{}\n",
                i as f64 * 0.1,
                omega(r, i),
                i / 4
            ));
        }
    }
    s
}

#[test]
fn a_missing_file_prints_the_os_error_once() {
    let d = scratch("absent");
    let e = fails(&d.join("nope.csv"), &d.join("out"), &[]);
    assert!(e.contains("nope.csv"), "{e}");
    assert_eq!(e.matches("No such file").count(), 1, "{e}");
}

#[test]
fn missing_omega_values_are_named_not_blamed_on_the_horizon() {
    let d = scratch("gaps");
    let p = d.join("gaps.csv");
    // Every third omega is missing: no 1 s window is complete, though runs last 6 s.
    std::fs::write(
        &p,
        log(3, 60, |_, i| {
            if i % 3 == 2 {
                String::new()
            } else {
                format!("{}", 0.1 * i as f64)
            }
        }),
    )
    .unwrap();
    let e = fails(&p, &d.join("out"), &["--horizon", "1"]);
    assert!(
        e.contains("`omega`") && e.contains("missing") && e.contains("data row 3"),
        "{e}"
    );
    assert!(!e.contains("shorter --horizon"), "{e}");
}

#[test]
fn a_horizon_longer_than_every_block_fails_before_any_work() {
    let d = scratch("horizon");
    let p = d.join("ok.csv");
    std::fs::write(&p, log(2, 30, |_, i| format!("{}", 0.01 * i as f64))).unwrap();
    for h in ["5", "1e8"] {
        let e = fails(&p, &d.join("out"), &["--horizon", h]);
        assert!(e.contains("--horizon") && e.contains("3.00 s"), "{e}");
    }
}

#[test]
fn bad_files_give_the_real_cause() {
    let d = scratch("bad");
    let out = d.join("out");
    let dup = d.join("dup.csv");
    std::fs::write(&dup, "run,t,v_cmd,omega_cmd,v,omega,v\n0,0,1,0,0,0,0\n").unwrap();
    let e = fails(&dup, &out, &[]);
    assert!(
        e.contains("dup.csv") && e.contains("`v` occurs more than once"),
        "{e}"
    );

    let big = d.join("vertex.csv");
    let mut text = log(1, 10, |_, i| format!("{}", 0.01 * i as f64));
    text = text.replacen(",0.9,0,0\n", ",0.9,0,5000000000\n", 1);
    std::fs::write(&big, text).unwrap();
    let e = fails(&big, &out, &[]);
    assert!(
        e.contains("data row 1, column `vertex`") && e.contains("out of range"),
        "{e}"
    );
    assert!(!e.contains("negative"), "{e}");

    let ms = d.join("ms.csv");
    let text: String = log(1, 10, |_, _| "0".into())
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                format!("{l}\n")
            } else {
                let mut f: Vec<String> = l.split(',').map(str::to_owned).collect();
                f[1] = format!("{}", (i - 1) * 100);
                format!("{}\n", f.join(","))
            }
        })
        .collect();
    std::fs::write(&ms, text).unwrap();
    let e = fails(&ms, &out, &[]);
    assert!(e.contains("milliseconds"), "{e}");
}

#[test]
fn an_unwritable_out_fails_before_loading() {
    let d = scratch("out");
    let blocker = d.join("file");
    std::fs::write(&blocker, "x").unwrap();
    // The dataset does not exist either: the --out problem must be the one reported (first).
    let e = fails(&d.join("nope.csv"), &blocker, &[]);
    assert!(e.contains("--out") && e.contains("not a directory"), "{e}");
}
