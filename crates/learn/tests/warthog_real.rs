//! The learners on real skid-steer data (Clearpath Warthog, public DRIVE logs) when the shared
//! dataset is present: no path, so a past run's candidate experience is the whole run. Skips
//! with a message otherwise. Run with `--nocapture` for the numbers.

use std::path::Path;

use fastslow_learn::{Axis, Block, LearnerConfig, evaluate_sequence};

const DIR: &str = "../../../shared/datasets/drive-warthog";

/// Blocks from a DRIVE rawlog CSV (`run` col 3, `v_cmd` 5, `omega_cmd` 6, `v` 7, `omega` 8; an
/// empty field is NaN).
fn load(path: &Path) -> Vec<Block> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (ci, cvc, cwc, cv, cw) = (
        col("run"),
        col("v_cmd"),
        col("omega_cmd"),
        col("v"),
        col("omega"),
    );
    let num = |s: &str| {
        if s.is_empty() {
            f64::NAN
        } else {
            s.parse::<f64>().unwrap()
        }
    };
    let mut blocks: Vec<Block> = Vec::new();
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let run: i64 = f[ci].parse().unwrap();
        if blocks.last().is_none_or(|b| b.run != run) {
            blocks.push(Block {
                run,
                ..Block::default()
            });
        }
        let b = blocks.last_mut().unwrap();
        b.v_cmd.push(num(f[cvc]));
        b.omega_cmd.push(num(f[cwc]));
        b.v.push(num(f[cv]));
        b.omega.push(num(f[cw]));
    }
    blocks
}

#[test]
fn learners_run_on_warthog_logs() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(DIR);
    let file = dir.join("warthog_grass_rawlog.csv");
    if !file.exists() {
        eprintln!(
            "skipped: {} not found (the shared DRIVE dataset is absent)",
            file.display()
        );
        return;
    }
    // The first 8 runs: the exact GP's O(n²) predictive variance over 60-step horizons makes
    // the whole file take half a minute.
    let mut blocks = load(&file);
    let keep: Vec<i64> = {
        let mut ids: Vec<i64> = blocks.iter().map(|b| b.run).collect();
        ids.dedup();
        ids.into_iter().take(8).collect()
    };
    blocks.retain(|b| keep.contains(&b.run));
    let cfg = LearnerConfig::default();
    // 20 Hz logs: a 3 s horizon is 60 steps.
    let (dt, h) = (0.05, 60);
    let mut medians = Vec::new();
    for name in ["static", "fast", "longterm", "fastslow", "gp"] {
        let m = evaluate_sequence(&blocks, name, &cfg, Axis::Omega, h, dt).unwrap();
        assert!(!m.is_empty());
        let e: Vec<f64> = m.iter().map(|r| r.mrmse.median).collect();
        let z: Vec<f64> = m.iter().map(|r| r.mrmsz.median).collect();
        assert!(e.iter().chain(z.iter()).all(|v| v.is_finite()));
        let med = |mut v: Vec<f64>| fastslow_learn::Quantiles::of(&mut v).unwrap().median;
        let (me, mz) = (med(e), med(z));
        let acc = m.iter().map(|r| r.mean_accepted).sum::<f64>() / m.len() as f64;
        println!(
            "warthog grass, {name:<9} runs {:>2}  M-RMSE {me:.4}  M-RMSZ {mz:.3}  mean accepted runs {acc:.1}",
            m.len()
        );
        medians.push((name, me));
    }
    // The Grizzly-nominal static prior is far from the Warthog's yaw response (gain 0.15-0.5):
    // fast adaptation must improve on it.
    let get = |n: &str| medians.iter().find(|(m, _)| *m == n).unwrap().1;
    assert!(get("fast") < get("static"), "{medians:?}");
}
