//! End-to-end tests of issue #10's science scenarios: `fastslow reproduce safety --quick` writes
//! the pooled safety table (`table.*`, one row per learner, propagator and r_c, with the
//! documented columns), the per-run table (`runs.*`) and the calibration figures, and on this
//! seeded run the violation rate does not increase with r_c beyond its CI.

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

#[test]
fn safety_quick_table_figures_and_monotonicity() {
    let dir = quick("safety");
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
    // Quick mode: `static` only, 4 propagators x 6 values of r_c.
    assert_eq!(t.n_rows(), 24, "{}", t.to_markdown());
    let propagator = strs(&t, "propagator");
    let learner = strs(&t, "learner");
    let r_c = f64s(&t, "r_c");
    let e_c_max = f64s(&t, "e_c_max");
    let steps = i64s(&t, "steps");
    let violations = i64s(&t, "violations");
    let rate = f64s(&t, "violation_rate");
    let low = f64s(&t, "violation_ci_low");
    let high = f64s(&t, "violation_ci_high");
    let nominal = f64s(&t, "nominal_risk");
    for c in ["rms_lateral_m", "mean_speed_mps", "rms_z", "sigma_ec_mean"] {
        assert!(f64s(&t, c).iter().all(|x| x.is_finite()), "{c} not finite");
    }
    for c in ["slack_steps", "fallbacks", "calib_steps"] {
        assert!(i64s(&t, c).iter().all(|&x| x >= 0), "{c} negative");
    }
    for i in 0..t.n_rows() {
        assert_eq!(learner[i], "static");
        assert!(steps[i] > 0);
        let expect = violations[i] as f64 / steps[i] as f64;
        assert!((rate[i] - expect).abs() < 1e-12, "row {i}");
        assert!(low[i] <= rate[i] && rate[i] <= high[i], "row {i}: CI");
        assert!(e_c_max[i] > 0.0 && e_c_max[i] <= 0.15);
        // 1 - Phi(r_c): 0.5 at 0, 0.00621 at 2.5.
        let expect = match r_c[i] {
            x if x == 0.0 => 0.5,
            x if x == 2.5 => 0.006_209_665,
            _ => nominal[i],
        };
        assert!(
            (nominal[i] - expect).abs() < 1e-8,
            "row {i}: nominal {}",
            nominal[i]
        );
    }
    // Monotonicity: for r_c' > r_c (same propagator) rate(r_c') <= ci_high(r_c).
    let mut breaks = Vec::new();
    for a in 0..t.n_rows() {
        for b in 0..t.n_rows() {
            if propagator[a] == propagator[b] && r_c[b] > r_c[a] && rate[b] > high[a] {
                breaks.push(format!(
                    "{}: rate {} at r_c {} > CI high {} at r_c {}",
                    propagator[a], rate[b], r_c[b], high[a], r_c[a]
                ));
            }
        }
    }
    assert!(breaks.is_empty(), "{breaks:#?}");
    // The per-run table is the usual closed-loop table.
    let runs = Table::read_parquet(dir.join("runs.parquet")).unwrap();
    assert_eq!(runs.n_rows(), 24);
    assert!(matches!(runs.column("rms_lateral_m"), Some(Column::F64(_))));
}
