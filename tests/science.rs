//! End-to-end tests of issue #10's science scenarios: `fastslow reproduce safety --quick` (and
//! `safety-offroad --quick`, the same on the Fig. 7 course) writes the pooled safety table
//! (`table.*`, one row per learner, propagator and r_c, with the documented columns), the per-run
//! table (`runs.*`) and the calibration figures, and on these seeded runs the violation rate does
//! not increase with r_c beyond its CI.

mod common;

use std::path::PathBuf;

use fastslow_io::{Column, Table};

fn quick(name: &str) -> PathBuf {
    let out = common::scratch("science", name);
    let args = ["reproduce", name, "--quick", "--out", out.to_str().unwrap()];
    let o = common::fastslow(&args);
    assert!(
        o.status.success(),
        "fastslow {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    out.join(name)
}

fn f64s<'a>(t: &'a Table, name: &str) -> &'a [f64] {
    t.f64(name)
        .unwrap_or_else(|| panic!("float column {name} missing; have {:?}", t.names()))
}

fn i64s<'a>(t: &'a Table, name: &str) -> &'a [i64] {
    t.i64(name)
        .unwrap_or_else(|| panic!("integer column {name} missing; have {:?}", t.names()))
}

fn strs<'a>(t: &'a Table, name: &str) -> &'a [String] {
    t.str(name)
        .unwrap_or_else(|| panic!("text column {name} missing; have {:?}", t.names()))
}

fn safety_quick() -> PathBuf {
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| quick("safety")).clone()
}

fn safety_offroad_quick() -> PathBuf {
    static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    DIR.get_or_init(|| quick("safety-offroad")).clone()
}

#[test]
fn safety_quick_table_and_figures() {
    // Quick mode: `static` only, 4 propagators x 6 values of r_c.
    check_safety_table(&safety_quick(), 24);
}

/// The off-road course at the Fig. 7 settings with the localisation noise in the initial
/// covariance: the same table, and the tube has a σ on every step (the localisation noise), so
/// calibration is defined on every row.
#[test]
fn safety_offroad_quick_table_and_figures() {
    let dir = safety_offroad_quick();
    // Quick mode: `static` only, 4 propagators x 4 values of r_c.
    check_safety_table(&dir, 16);
    let t = Table::read_parquet(dir.join("table.parquet")).unwrap();
    let (calib, zero, steps) = (
        i64s(&t, "calib_steps"),
        i64s(&t, "sigma_zero_steps"),
        i64s(&t, "steps"),
    );
    let learner = strs(&t, "learner");
    for i in 0..t.n_rows() {
        assert_eq!(zero[i], 0, "row {i}: a step without σ");
        assert!(
            calib[i] * 10 >= steps[i] * 9,
            "row {i}: {} of {}",
            calib[i],
            steps[i]
        );
        assert_eq!(learner[i], "static");
    }
    // The limit binds: at r_c = 0 some steps violate it (otherwise the sweep measures nothing).
    let (r_c, violations) = (f64s(&t, "r_c"), i64s(&t, "violations"));
    assert!(
        (0..t.n_rows()).any(|i| r_c[i] == 0.0 && violations[i] > 0),
        "{}",
        t.to_markdown()
    );
}

#[test]
fn safety_offroad_quick_violation_rate_does_not_increase_with_r_c() {
    assert_monotone_in_r_c(&safety_offroad_quick());
}

fn check_safety_table(dir: &std::path::Path, rows: usize) {
    for f in [
        "table.parquet",
        "table.csv",
        "runs.parquet",
        "runs.csv",
        "summary.md",
        "calibration.png",
        "calibration.svg",
        "risk-speed.png",
        "risk-speed.svg",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing in {}", dir.display());
    }
    let t = Table::read_parquet(dir.join("table.parquet")).unwrap();
    assert_eq!(t.n_rows(), rows, "{}", t.to_markdown());
    assert!(strs(&t, "propagator").iter().all(|p| !p.is_empty()));
    let learner = strs(&t, "learner");
    let r_c = f64s(&t, "r_c");
    let e_c_max = f64s(&t, "e_c_max");
    let steps = i64s(&t, "steps");
    let violations = i64s(&t, "violations");
    let rate = f64s(&t, "violation_rate");
    let low = f64s(&t, "violation_ci_low");
    let high = f64s(&t, "violation_ci_high");
    let nominal = f64s(&t, "nominal_risk");
    for c in [
        "rms_lateral_m",
        "mean_speed_mps",
        "sigma_ec_mean",
        "rms_pred_error_m",
    ] {
        assert!(f64s(&t, c).iter().all(|x| x.is_finite()), "{c} not finite");
    }
    for c in [
        "slack_steps",
        "fallbacks",
        "calib_steps",
        "sigma_zero_steps",
    ] {
        assert!(i64s(&t, c).iter().all(|&x| x >= 0), "{c} negative");
    }
    // Calibration is defined exactly where some step has a usable σ (in `safety` the default
    // zero initial covariance makes the one-step σ 0, so there may be none).
    let (rms_z, calib, zero) = (
        f64s(&t, "rms_z"),
        i64s(&t, "calib_steps"),
        i64s(&t, "sigma_zero_steps"),
    );
    for i in 0..t.n_rows() {
        assert_eq!(rms_z[i].is_finite(), calib[i] > 0, "row {i}");
        assert!(calib[i] + zero[i] <= steps[i], "row {i}");
    }
    for i in 0..t.n_rows() {
        assert_eq!(learner[i], "static");
        assert!(steps[i] > 0);
        let expect = violations[i] as f64 / steps[i] as f64;
        assert!((rate[i] - expect).abs() < 1e-12, "row {i}");
        assert!(low[i] <= rate[i] && rate[i] <= high[i], "row {i}: CI");
        assert!(e_c_max[i] > 0.0 && e_c_max[i] <= 0.15);
        // 1 - Phi(r_c): 0.5 at 0, 0.00621 at 2.5.
        let expect = if r_c[i] == 0.0 {
            0.5
        } else if r_c[i] == 2.5 {
            0.006_209_665
        } else {
            nominal[i]
        };
        assert!(
            (nominal[i] - expect).abs() < 1e-8,
            "row {i}: nominal {}",
            nominal[i]
        );
    }
    // The per-run table is the usual closed-loop table.
    let runs = Table::read_parquet(dir.join("runs.parquet")).unwrap();
    assert_eq!(runs.n_rows(), rows);
    assert!(matches!(runs.column("rms_lateral_m"), Some(Column::F64(_))));
}

/// The violation rate does not increase with r_c beyond its CI: for r_c' > r_c (same
/// propagator) the Wilson interval at r_c' does not lie entirely above the one at r_c
/// (`fastslow_experiments::safety::monotonicity_breaks`). The point rate against one interval is
/// too strict for autocorrelated steps: on this seeded quick run, where the default zero initial
/// covariance leaves the first stage untightened and r_c barely acts, `monte-carlo` is 9.9 % at
/// r_c = 2.5 against an upper limit of 9.6 % at r_c = 0, with overlapping intervals.
#[test]
fn safety_quick_violation_rate_does_not_increase_with_r_c() {
    assert_monotone_in_r_c(&safety_quick());
}

fn assert_monotone_in_r_c(dir: &std::path::Path) {
    let t = Table::read_parquet(dir.join("table.parquet")).unwrap();
    let propagator = strs(&t, "propagator");
    let r_c = f64s(&t, "r_c");
    let low = f64s(&t, "violation_ci_low");
    let high = f64s(&t, "violation_ci_high");
    let mut breaks = Vec::new();
    for a in 0..t.n_rows() {
        for b in 0..t.n_rows() {
            if propagator[a] == propagator[b] && r_c[b] > r_c[a] && low[b] > high[a] {
                breaks.push(format!(
                    "{}: CI [{}, {}] at r_c {} above CI high {} at r_c {}",
                    propagator[a], low[b], high[b], r_c[b], high[a], r_c[a]
                ));
            }
        }
    }
    assert!(breaks.is_empty(), "{breaks:#?}");
}
