//! End-to-end tests of `fastslow fit`: its JSON matches an independent computation of (8)-(11)
//! written here with plain 2×2 arithmetic, and bad input gives one clear error line.

mod common;

use std::path::PathBuf;

use common::{fastslow, repo};

/// Eqs. (8)-(11) for d = 2 written out by hand: Λ0 = V0⁻¹ by the 2×2 adjugate formula,
/// Λ_N = Λ0 + Σ l x xᵀ, w_N = Λ_N⁻¹ (Λ0 w0 + Σ l x y), a_N = a0 + Σl/2,
/// b_N = b0 + ½ (w0ᵀΛ0w0 + Σ l y² − w_Nᵀ Λ_N w_N).
#[allow(clippy::type_complexity)]
fn reference(
    rows: &[(f64, f64, f64, f64)],
    w0: [f64; 2],
    v0: [[f64; 2]; 2],
    a0: f64,
    b0: f64,
) -> ([f64; 2], [[f64; 2]; 2], f64, f64, f64) {
    let inv = |m: [[f64; 2]; 2]| {
        let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
        [
            [m[1][1] / det, -m[0][1] / det],
            [-m[1][0] / det, m[0][0] / det],
        ]
    };
    let l0 = inv(v0);
    let mut ln = l0;
    let mut rhs = [
        l0[0][0] * w0[0] + l0[0][1] * w0[1],
        l0[1][0] * w0[0] + l0[1][1] * w0[1],
    ];
    let prior_quad = w0[0] * rhs[0] + w0[1] * rhs[1];
    let (mut yy, mut n) = (0.0, 0.0);
    for &(x0, x1, y, l) in rows {
        ln[0][0] += l * x0 * x0;
        ln[0][1] += l * x0 * x1;
        ln[1][0] += l * x1 * x0;
        ln[1][1] += l * x1 * x1;
        rhs[0] += l * x0 * y;
        rhs[1] += l * x1 * y;
        yy += l * y * y;
        n += l;
    }
    let vn = inv(ln);
    let wn = [
        vn[0][0] * rhs[0] + vn[0][1] * rhs[1],
        vn[1][0] * rhs[0] + vn[1][1] * rhs[1],
    ];
    let post_quad = wn[0] * rhs[0] + wn[1] * rhs[1];
    (
        wn,
        vn,
        a0 + n / 2.0,
        b0 + 0.5 * (prior_quad + yy - post_quad),
        n,
    )
}

fn read_rows() -> Vec<(f64, f64, f64, f64)> {
    let text = std::fs::read_to_string(repo().join("datasets/fit/actuator.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
            (f[0], f[1], f[2], f[3])
        })
        .collect()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + b.abs())
}

#[test]
fn weighted_fit_matches_hand_computation() {
    let out = fastslow(&[
        "fit",
        "--dataset",
        "datasets/fit/actuator.csv",
        "--x",
        "v_cmd,v",
        "--y",
        "rate",
        "--weight",
        "weight",
        "--prior",
        "datasets/fit/prior.json",
    ]);
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let (wn, vn, an, bn, n) = reference(
        &read_rows(),
        [1.0, -1.0],
        [[1.0, 0.0], [0.0, 1.0]],
        5.0,
        0.0125,
    );
    for i in 0..2 {
        assert!(
            close(j["w_n"][i].as_f64().unwrap(), wn[i]),
            "w_n[{i}]: {} vs {}",
            j["w_n"][i],
            wn[i]
        );
        for k in 0..2 {
            assert!(
                close(j["v_n"][i][k].as_f64().unwrap(), vn[i][k]),
                "v_n[{i}][{k}]"
            );
        }
    }
    assert!(close(j["a_n"].as_f64().unwrap(), an));
    assert!(
        close(j["b_n"].as_f64().unwrap(), bn),
        "b_n {} vs {bn}",
        j["b_n"]
    );
    assert!(close(j["n_eff"].as_f64().unwrap(), n));
    assert!(close(j["sigma2_mean"].as_f64().unwrap(), bn / (an - 1.0)));
    // The data came from w = [1.6, -1.7]: the posterior must have found it.
    assert!(
        (wn[0] - 1.6).abs() < 0.1 && (wn[1] + 1.7).abs() < 0.15,
        "{wn:?}"
    );
}

#[test]
fn default_prior_is_weak() {
    let out = fastslow(&[
        "fit",
        "--dataset",
        "datasets/fit/actuator.csv",
        "--x",
        "v_cmd,v",
        "--y",
        "rate",
    ]);
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let unit: Vec<_> = read_rows()
        .into_iter()
        .map(|(a, b, c, _)| (a, b, c, 1.0))
        .collect();
    let (wn, _, an, bn, _) = reference(&unit, [0.0, 0.0], [[1e4, 0.0], [0.0, 1e4]], 0.01, 0.01);
    assert!(
        close(j["w_n"][0].as_f64().unwrap(), wn[0]) && close(j["w_n"][1].as_f64().unwrap(), wn[1])
    );
    assert!(close(j["a_n"].as_f64().unwrap(), an) && close(j["b_n"].as_f64().unwrap(), bn));
    assert_eq!(j["n_eff"].as_f64().unwrap(), 60.0);
}

/// Runs `fit` expecting failure; returns stderr, which must be a single line.
fn fails(args: &[&str]) -> String {
    let out = fastslow(args);
    assert!(!out.status.success(), "expected failure for {args:?}");
    let err = String::from_utf8_lossy(&out.stderr).trim().to_string();
    assert_eq!(
        err.lines().count(),
        1,
        "one error line expected, got: {err}"
    );
    err
}

#[test]
fn bad_input_gives_one_clear_error_line() {
    let d = scratch("bad");
    let ds = "datasets/fit/actuator.csv";
    let e = fails(&["fit", "--dataset", ds, "--x", "v_cmd,nope", "--y", "rate"]);
    assert!(e.contains("nope") && e.contains("missing"), "{e}");

    let bad_cell = d.join("cell.csv");
    std::fs::write(&bad_cell, "a,b,y\n1,2,3\n1,oops,3\n").unwrap();
    let e = fails(&[
        "fit",
        "--dataset",
        bad_cell.to_str().unwrap(),
        "--x",
        "a,b",
        "--y",
        "y",
    ]);
    assert!(
        e.contains("row 2") && e.contains("`b`") && e.contains("oops"),
        "{e}"
    );

    let bad_w = d.join("weight.csv");
    std::fs::write(&bad_w, "a,y,w\n1,3,0.5\n2,3,1.5\n").unwrap();
    let e = fails(&[
        "fit",
        "--dataset",
        bad_w.to_str().unwrap(),
        "--x",
        "a",
        "--y",
        "y",
        "--weight",
        "w",
    ]);
    assert!(
        e.contains("row 2") && e.contains("`w`") && e.contains("[0, 1]"),
        "{e}"
    );

    let bad_prior = d.join("prior.json");
    std::fs::write(
        &bad_prior,
        r#"{"w0": [0, 0], "v0": [[1, 2], [2, 1]], "a0": 1, "b0": 1}"#,
    )
    .unwrap();
    let e = fails(&[
        "fit",
        "--dataset",
        ds,
        "--x",
        "v_cmd,v",
        "--y",
        "rate",
        "--prior",
        bad_prior.to_str().unwrap(),
    ]);
    assert!(
        e.contains("prior") && e.contains("positive definite"),
        "{e}"
    );

    std::fs::write(&bad_prior, r#"{"w0": [0], "v0": [[1]], "a0": 1, "b0": 1}"#).unwrap();
    let e = fails(&[
        "fit",
        "--dataset",
        ds,
        "--x",
        "v_cmd,v",
        "--y",
        "rate",
        "--prior",
        bad_prior.to_str().unwrap(),
    ]);
    assert!(e.contains("2x2"), "{e}");

    std::fs::write(&bad_prior, "{not json").unwrap();
    let e = fails(&[
        "fit",
        "--dataset",
        ds,
        "--x",
        "v_cmd,v",
        "--y",
        "rate",
        "--prior",
        bad_prior.to_str().unwrap(),
    ]);
    assert!(e.contains("--prior"), "{e}");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn all_zero_weights_are_an_error_not_a_null_variance() {
    let d = scratch("zero");
    let p = d.join("zero.csv");
    std::fs::write(&p, "a,y,w\n1,2,0\n2,4,0\n3,6,0\n").unwrap();
    let e = fails(&[
        "fit",
        "--dataset",
        p.to_str().unwrap(),
        "--x",
        "a",
        "--y",
        "y",
        "--weight",
        "w",
    ]);
    assert!(
        e.contains("zero.csv") && e.contains("every weight in column `w` is 0"),
        "{e}"
    );
    // One positive weight is data: a result, with a finite noise variance under the prior.
    std::fs::write(&p, "a,y,w\n1,2,0\n2,4,1\n3,6,0\n4,8,1\n5,10.5,1\n").unwrap();
    let out = fastslow(&[
        "fit",
        "--dataset",
        p.to_str().unwrap(),
        "--x",
        "a",
        "--y",
        "y",
        "--weight",
        "w",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["n_eff"].as_f64(), Some(3.0));
    assert!(j["sigma2_mean"].as_f64().is_some_and(f64::is_finite), "{j}");
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn missing_files_print_the_os_error_once() {
    let d = scratch("absent");
    let e = fails(&["fit", "--dataset", "nope.csv", "--x", "a", "--y", "y"]);
    assert!(e.contains("nope.csv"), "{e}");
    assert_eq!(e.matches("No such file").count(), 1, "{e}");
    let prior = d.join("nope.json");
    let e = fails(&[
        "fit",
        "--dataset",
        "datasets/fit/actuator.csv",
        "--x",
        "v_cmd,v",
        "--y",
        "rate",
        "--prior",
        prior.to_str().unwrap(),
    ]);
    assert!(e.contains("--prior") && e.contains("nope.json"), "{e}");
    assert_eq!(e.matches("No such file").count(), 1, "{e}");
    std::fs::remove_dir_all(&d).ok();
}

fn scratch(name: &str) -> PathBuf {
    common::scratch("fit", name)
}
