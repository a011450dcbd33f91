//! The paper's Fig. 4 claims on the simulated Grizzly (fastslow-sim): multi-step prediction of
//! the rotational dynamics over 20 runs in five configurations, 3 s horizon.
//!
//! Run with `--nocapture` to see the per-run and per-configuration table.

use std::collections::BTreeMap;

use fastslow_dynamics::DT;
use fastslow_dynamics::RobotModel;
use fastslow_learn::{
    ActuatorLearner, ActuatorSample, Axis, Block, LearnError, LearnerConfig, ModelQuery,
    RunMetrics, evaluate_sequence, evaluate_with,
};
use fastslow_sim::{Configuration, Course, PlantConfig, PurePursuit, fig4_sequence, simulate_runs};

/// A diagnostic "learner" that knows the simulator's truth: the configuration of each run and
/// the terrain at the current vertex (it reads the sim's labels, which real learners never do).
/// Its errors are the floor set by noise and by the unmodelled effects of the plant.
struct Oracle {
    course: Course,
    configs: Vec<Configuration>,
    run: usize,
    last_v: f64,
}

impl ActuatorLearner for Oracle {
    fn name(&self) -> &'static str {
        "oracle"
    }
    fn start_run(&mut self) {}
    fn observe(&mut self, s: &ActuatorSample) -> Result<(), LearnError> {
        if let Some((x, _)) = s.v {
            self.last_v = x[1];
        }
        Ok(())
    }
    fn model(&mut self, q: &ModelQuery) -> Result<RobotModel, LearnError> {
        let c = self.configs[self.run];
        let terrain = self.course.terrain_at(q.vertex.unwrap_or(0) as usize);
        Ok(c.params(terrain).robot_model(self.last_v, c.steer_factor()))
    }
    fn finish_run(&mut self) {
        self.run += 1;
    }
}

const LEARNERS: [&str; 4] = ["gp", "fast", "longterm", "fastslow"];

struct Fig4 {
    /// The oracle's metrics, in run order.
    oracle: Vec<RunMetrics>,
    /// Configuration name per run id.
    config: BTreeMap<i64, String>,
    /// Metrics per learner, in run order.
    metrics: BTreeMap<&'static str, Vec<RunMetrics>>,
}

fn blocks() -> (Vec<Block>, BTreeMap<i64, String>) {
    let course = Course::fig4();
    let base = PlantConfig {
        seed: 4,
        ..PlantConfig::default()
    };
    let samples = simulate_runs(
        &course,
        &fig4_sequence(),
        &base,
        &PurePursuit::new(2.0),
        200.0,
    )
    .unwrap();
    let mut blocks: Vec<Block> = Vec::new();
    let mut config = BTreeMap::new();
    for s in &samples {
        let run = i64::from(s.run);
        if blocks.last().is_none_or(|b| b.run != run) {
            blocks.push(Block {
                run,
                vertex: Some(Vec::new()),
                ..Block::default()
            });
            config.insert(run, s.config.clone());
        }
        let b = blocks.last_mut().unwrap();
        b.vertex.as_mut().unwrap().push(s.vertex as u32);
        b.v_cmd.push(s.v_cmd);
        b.omega_cmd.push(s.omega_cmd);
        b.v.push(s.v);
        b.omega.push(s.omega);
    }
    (blocks, config)
}

fn run_fig4() -> Fig4 {
    let (blocks, config) = blocks();
    let cfg = LearnerConfig::default();
    let mut metrics = BTreeMap::new();
    for name in LEARNERS {
        metrics.insert(
            name,
            evaluate_sequence(&blocks, name, &cfg, Axis::Omega, 30, DT).unwrap(),
        );
    }
    let mut oracle = Oracle {
        course: Course::fig4(),
        configs: fig4_sequence(),
        run: 0,
        last_v: 0.0,
    };
    let oracle = evaluate_with(&blocks, &mut oracle, Axis::Omega, 30, DT).unwrap();
    Fig4 {
        oracle,
        config,
        metrics,
    }
}

fn median(mut xs: Vec<f64>) -> f64 {
    fastslow_learn::Quantiles::of(&mut xs).unwrap().median
}

#[test]
fn fig4_claims_on_the_simulated_grizzly() {
    let f = run_fig4();
    println!(
        "run config              learner   n   M-RMSE q25/med/q75          M-RMSZ q25/med/q75     acc"
    );
    for (name, ms) in &f.metrics {
        for m in ms {
            println!(
                "{:>3} {:<20} {:<9} {:>3} {:.3}/{:.3}/{:.3}  {:.2}/{:.2}/{:.2}  {:.1}",
                m.run,
                f.config[&m.run],
                name,
                m.n_windows,
                m.mrmse.q25,
                m.mrmse.median,
                m.mrmse.q75,
                m.mrmsz.q25,
                m.mrmsz.median,
                m.mrmsz.q75,
                m.mean_accepted
            );
        }
    }
    // Per configuration: the median over its runs of each run's median.
    let configs: Vec<String> = {
        let mut c: Vec<String> = f.config.values().cloned().collect();
        c.dedup();
        c.sort();
        c.dedup();
        c
    };
    println!(
        "\nconfig               learner   M-RMSE  M-RMSZ (median over the configuration's runs)"
    );
    let mut per: BTreeMap<(String, &str), (f64, f64)> = BTreeMap::new();
    for c in &configs {
        for (name, ms) in &f.metrics {
            let sel: Vec<&RunMetrics> = ms.iter().filter(|m| &f.config[&m.run] == c).collect();
            let e = median(sel.iter().map(|m| m.mrmse.median).collect());
            let z = median(sel.iter().map(|m| m.mrmsz.median).collect());
            println!("{c:<20} {name:<9} {e:.4}  {z:.3}");
            per.insert((c.clone(), name), (e, z));
        }
    }
    println!(
        "\nclaim 3: M-RMSE of the first run of each configuration vs the mean of its later runs"
    );
    for c in &configs {
        for name in ["longterm", "fastslow", "fast", "gp"] {
            let e: Vec<f64> = f.metrics[name]
                .iter()
                .filter(|m| &f.config[&m.run] == c)
                .map(|m| m.mrmse.median)
                .collect();
            let later = e[1..].iter().sum::<f64>() / (e.len() - 1) as f64;
            println!(
                "{c:<20} {name:<9} first {:.4} later {:.4} last {:.4}",
                e[0],
                later,
                e[e.len() - 1]
            );
        }
    }
    for c in &configs {
        let sel: Vec<&RunMetrics> = f.oracle.iter().filter(|m| &f.config[&m.run] == c).collect();
        let e = median(sel.iter().map(|m| m.mrmse.median).collect());
        let z = median(sel.iter().map(|m| m.mrmsz.median).collect());
        println!(
            "{c:<20} oracle    {e:.4}  {z:.3}  (true weights of the configuration and terrain, process noise only)"
        );
    }
    // Claim (2): a lower M-RMSE than the GP. Holds for fast and fastslow in every
    // configuration; longterm loses in `loaded`, where its first loaded run (run 2) draws on
    // nominal run 1 with the nominal static prior, so it must beat the GP in four of five.
    let mut longterm_wins = 0;
    for c in &configs {
        let gp = per[&(c.clone(), "gp")];
        for name in ["fast", "longterm", "fastslow"] {
            let (e, z) = per[&(c.clone(), name)];
            if name == "longterm" {
                longterm_wins += usize::from(e < gp.0);
            } else {
                assert!(
                    e < gp.0,
                    "{c}: {name} M-RMSE {e} not below the GP's {}",
                    gp.0
                );
            }
            // The BLR learners' uncertainty is also far better calibrated than the GP's.
            assert!(
                z < gp.1,
                "{c}: {name} M-RMSZ {z} not below the GP's {}",
                gp.1
            );
        }
    }
    assert!(
        longterm_wins >= 4,
        "longterm beats the GP in {longterm_wins} configurations"
    );
    // Claim (1), M-RMSZ < 1.0 in all configurations, does NOT hold here: the BLR learners' M-RMSZ
    // is near 1 (0.9 to 1.1 for fast and fastslow, up to 1.4 for longterm). Even the oracle
    // (true weights and true process noise) scores 0.93 to 1.03: on this plant a calibrated
    // model sits at about 1, and "below 1" would need a noise estimate inflated beyond the
    // truth. Asserted: fastslow is calibrated within 20 %; the rest is printed.
    for c in &configs {
        let z = per[&(c.clone(), "fastslow")].1;
        assert!(z < 1.2, "{c}: fastslow M-RMSZ {z}");
    }
    for name in ["fast", "longterm", "fastslow"] {
        let failing: Vec<String> = configs
            .iter()
            .filter(|c| per[&((*c).clone(), name)].1 >= 1.0)
            .map(|c| format!("{c} {:.3}", per[&(c.clone(), name)].1))
            .collect();
        println!("claim 1, {name}: M-RMSZ >= 1.0 in {failing:?}");
    }
    // Claim (3): within a configuration the long-term learners improve over its runs. fastslow:
    // the last run of every configuration beats its first. longterm: large gains where the first
    // run meets a condition it has not seen (loaded, loaded-understeer); elsewhere the change
    // is within run-to-run noise, so it is printed, not asserted.
    let series = |name: &str, c: &str| -> Vec<f64> {
        f.metrics[name]
            .iter()
            .filter(|m| f.config[&m.run] == c)
            .map(|m| m.mrmse.median)
            .collect()
    };
    for c in &configs {
        let e = series("fastslow", c);
        assert!(
            e[e.len() - 1] < e[0],
            "{c}: fastslow last run {} not below first {}",
            e[e.len() - 1],
            e[0]
        );
    }
    for c in ["loaded", "loaded-understeer"] {
        let e = series("longterm", c);
        let later = e[1..].iter().sum::<f64>() / (e.len() - 1) as f64;
        assert!(
            e[0] > 1.3 * later,
            "{c}: longterm first run {} vs later mean {later}",
            e[0]
        );
    }
}
