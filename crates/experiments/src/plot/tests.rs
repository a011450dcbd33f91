//! Every figure renders to PNG and SVG with its text, from synthetic data.

use super::*;
use crate::testutil::scratch_dir;

/// Deterministic pseudo-noise in (-1, 1) (no RNG needed for test pictures).
fn wiggle(i: u32, k: u32) -> f64 {
    (((i * 7919 + k * 104_729) % 1000) as f64 / 500.0) - 1.0
}

fn fig4_configs() -> Vec<&'static str> {
    let mut c = Vec::new();
    for run in 1..=20u32 {
        c.push(match run {
            1 | 5..=8 => "Nominal",
            2..=4 => "Loaded",
            9..=12 => "Loaded & Understeer",
            13..=16 => "Loaded & Oversteer",
            _ => "Oversteer",
        });
    }
    c
}

pub(crate) fn fig4_data() -> Fig4Data {
    let learners = [
        ("gp", 0.30, 1.6),
        ("fast", 0.12, 0.7),
        ("longterm", 0.10, 0.8),
        ("fastslow", 0.08, 0.75),
    ];
    let series = |z: bool| {
        learners
            .iter()
            .enumerate()
            .map(|(k, &(l, e, zz))| Fig4Series {
                learner: l.to_string(),
                points: (1..=20)
                    .map(|r| {
                        let m = if z { zz } else { e } * (1.0 + 0.3 * wiggle(r, k as u32));
                        RunQuartiles::from((r, m * 0.7, m, m * 1.35))
                    })
                    .collect(),
            })
            .collect::<Vec<_>>()
    };
    Fig4Data {
        title: "Fig. 4: multi-step prediction of the turn rate (3 s horizon)".into(),
        rmse: series(false),
        rmsz: series(true),
        spans: ConfigSpan::from_sequence(&fig4_configs()),
        rmse_unit: "rad/s".into(),
    }
}

fn assert_written(files: &FigureFiles, title: &str) {
    let svg = std::fs::read_to_string(&files.svg).unwrap();
    assert!(svg.contains(title), "SVG lacks its title");
    assert!(svg.contains("<text"), "SVG has no text");
    let png = std::fs::read(&files.png).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    assert!(
        png.len() > 30_000,
        "PNG suspiciously small: {} bytes",
        png.len()
    );
    let dir = files.png.parent().unwrap();
    for e in std::fs::read_dir(dir).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(
            !n.contains(crate::atomic::TEMP_MARKER),
            "temporary file left: {n}"
        );
    }
}

#[test]
fn config_spans_merge_consecutive_runs() {
    let spans = ConfigSpan::from_sequence(&fig4_configs());
    let got: Vec<_> = spans
        .iter()
        .map(|s| (s.name.as_str(), s.first_run, s.last_run))
        .collect();
    assert_eq!(
        got,
        vec![
            ("Nominal", 1, 1),
            ("Loaded", 2, 4),
            ("Nominal", 5, 8),
            ("Loaded & Understeer", 9, 12),
            ("Loaded & Oversteer", 13, 16),
            ("Oversteer", 17, 20),
        ]
    );
}

#[test]
fn fig4_renders_png_and_svg() {
    let dir = scratch_dir("fig4");
    let d = fig4_data();
    let files = fig4_prediction(&dir, "fig4", &d).unwrap();
    assert_written(&files, &d.title);
    let svg = std::fs::read_to_string(&files.svg).unwrap();
    for t in [
        "M-RMSE [rad/s]",
        "M-RMSZ [−]",
        "Loaded &amp; Understeer",
        "fastslow",
        "run",
    ] {
        assert!(svg.contains(t), "SVG lacks `{t}`");
    }
}

#[test]
fn fig4_rejects_nan_and_unordered_quartiles() {
    let dir = scratch_dir("fig4-bad");
    let mut d = fig4_data();
    d.rmse[1].points[3].median = f64::NAN;
    let e = fig4_prediction(&dir, "fig4", &d).unwrap_err().to_string();
    assert!(
        e.contains("`fast`") && e.contains("run 4") && e.contains("non-finite"),
        "{e}"
    );
    let mut d = fig4_data();
    d.rmsz[0].points[0].q25 = 10.0;
    let e = fig4_prediction(&dir, "fig4", &d).unwrap_err().to_string();
    assert!(e.contains("q25 <= median"), "{e}");
    assert!(!dir.join("fig4.png").exists());
}

pub(crate) fn fig5_data() -> Fig5Data {
    let learners = [
        ("static", 0.9),
        ("longterm", 0.5),
        ("fast", 0.35),
        ("fastslow", 0.15),
    ];
    Fig5Data {
        title: "Fig. 5: lateral error over two laps, mean ± 1 std over 8 runs".into(),
        series: learners
            .iter()
            .enumerate()
            .map(|(k, &(l, amp))| Fig5Series {
                learner: l.into(),
                points: (0..200u32)
                    .map(|v| {
                        let base = 0.04 * (v as f64 / 9.0).sin();
                        let m = if v >= 100 {
                            base + amp
                                * (-(v as f64 - 100.0) / (12.0 + 25.0 * amp)).exp()
                                * (1.0 + 0.05 * wiggle(v, k as u32))
                        } else {
                            base
                        };
                        VertexStat::from((v, m, 0.03 + 0.3 * m.abs()))
                    })
                    .collect(),
            })
            .collect(),
        disturbance: Some(Disturbance {
            vertex: 100,
            label: "turn-rate commands × 0.5 from here (lap 2)".into(),
        }),
    }
}

#[test]
fn fig5_renders_png_and_svg() {
    let dir = scratch_dir("fig5");
    let d = fig5_data();
    let files = fig5_lateral_error(&dir, "fig5", &d).unwrap();
    assert_written(&files, &d.title);
    let svg = std::fs::read_to_string(&files.svg).unwrap();
    for t in ["lateral error [m]", "path vertex", "× 0.5", "longterm"] {
        assert!(svg.contains(t), "SVG lacks `{t}`");
    }
}

#[test]
fn fig5_rejects_negative_std() {
    let mut d = fig5_data();
    d.series[2].points[7].std = -0.1;
    let e = fig5_lateral_error(&scratch_dir("fig5-bad"), "fig5", &d)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`fast`") && e.contains("vertex 7"), "{e}");
}

pub(crate) fn fig6_data() -> Fig6Data {
    let learners = [
        ("static", 0.5, 0.0),
        ("longterm", 0.45, 0.6),
        ("fast", 0.2, 0.1),
        ("fastslow", 0.18, 0.5),
    ];
    Fig6Data {
        title: "Fig. 6: RMS lateral error per run after the disturbance".into(),
        series: learners
            .iter()
            .map(|&(l, a, rate)| Fig6Series {
                learner: l.into(),
                points: (1..=8u32)
                    .map(|r| (r, 0.06 + a * (-(rate * (r as f64 - 1.0))).exp()))
                    .collect(),
            })
            .collect(),
    }
}

#[test]
fn fig6_renders_png_and_svg() {
    let dir = scratch_dir("fig6");
    let d = fig6_data();
    let files = fig6_rms_per_run(&dir, "fig6", &d).unwrap();
    assert_written(&files, &d.title);
    assert!(
        std::fs::read_to_string(&files.svg)
            .unwrap()
            .contains("RMS lateral error [m]")
    );
}

#[test]
fn fig6_rejects_empty_series() {
    let mut d = fig6_data();
    d.series[1].points.clear();
    let e = fig6_rms_per_run(&scratch_dir("fig6-bad"), "fig6", &d)
        .unwrap_err()
        .to_string();
    assert!(e.contains("`longterm`") && e.contains("empty"), "{e}");
}

pub(crate) fn fig7_data() -> Fig7Data {
    // A rounded, elongated loop (about 175 m) with one tight corner.
    let n = 350;
    let reference: Vec<(f64, f64)> = (0..=n)
        .map(|i| {
            let t = i as f64 / n as f64 * std::f64::consts::TAU;
            (35.0 * t.cos() + 6.0 * (2.0 * t).sin(), 18.0 * t.sin())
        })
        .collect();
    let traverses = (0..5u32)
        .map(|k| Traverse {
            label: format!("traverse {}", k + 1),
            points: reference
                .iter()
                .enumerate()
                .map(|(i, &(x, y))| {
                    let t = i as f64 / n as f64 * std::f64::consts::TAU;
                    let corner = if (80..110).contains(&i) {
                        0.5 * ((i - 80) as f64 / 30.0 * std::f64::consts::PI).sin()
                    } else {
                        0.0
                    };
                    let e = 0.12 * (3.0 * t + k as f64).sin() + corner * (1.0 + 0.08 * k as f64);
                    // Offset outward along the radial direction by e.
                    let r = (x * x + y * y).sqrt().max(1e-9);
                    PathPoint {
                        x: x + e * x / r,
                        y: y + e * y / r,
                        lateral_error: e,
                    }
                })
                .collect(),
        })
        .collect();
    Fig7Data {
        title: "Fig. 7: five traverses of the off-road course (Nominal, 3 m/s desired)".into(),
        reference,
        traverses,
    }
}

#[test]
fn fig7_renders_png_and_svg() {
    let dir = scratch_dir("fig7");
    let d = fig7_data();
    let files = fig7_paths(&dir, "fig7", &d).unwrap();
    assert_written(&files, &d.title);
    let svg = std::fs::read_to_string(&files.svg).unwrap();
    // The annotation names the worst point, found here independently of the figure code.
    let (mut best, mut label) = (0.0_f64, "");
    for t in &d.traverses {
        for p in &t.points {
            if p.lateral_error.abs() > best {
                best = p.lateral_error.abs();
                label = &t.label;
            }
        }
    }
    let expected = format!("max lateral error {best:.2} m ({label})");
    assert!(svg.contains(&expected), "annotation `{expected}` missing");
    assert!(svg.contains("x [m]") && svg.contains("y [m]"));
}

#[test]
fn fig7_rejects_short_reference() {
    let mut d = fig7_data();
    d.reference.truncate(1);
    let e = fig7_paths(&scratch_dir("fig7-bad"), "fig7", &d)
        .unwrap_err()
        .to_string();
    assert!(e.contains("reference path"), "{e}");
}

#[test]
fn fig4_staggers_labels_of_narrow_bands() {
    // 40 runs alternating configurations every run or two: labels must not overlap.
    let names = [
        "Nominal",
        "Loaded & Understeer",
        "Loaded & Oversteer",
        "Oversteer",
    ];
    let configs: Vec<&str> = (0..40).map(|i| names[(i / 2 + i % 3) % 4]).collect();
    let spans = ConfigSpan::from_sequence(&configs);
    let mut d = fig4_data();
    for s in d.rmse.iter_mut().chain(d.rmsz.iter_mut()) {
        let p = s.points.clone();
        s.points = (1..=40)
            .map(|r| RunQuartiles {
                run: r,
                ..p[(r as usize - 1) % 20]
            })
            .collect();
    }
    d.spans = spans;
    let dir = scratch_dir("fig4-narrow");
    let files = fig4_prediction(&dir, "fig4", &d).unwrap();
    assert_written(&files, &d.title);
    // Too many short spans for labels: a colour key is drawn instead.
    let svg = std::fs::read_to_string(&files.svg).unwrap();
    assert!(svg.contains("background colour = configuration:"));
}
