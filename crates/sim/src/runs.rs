//! Simulated data collection: runs of the baseline follower on a course, as log records.

use crate::course::Course;
use crate::error::SimError;
use crate::follower::PurePursuit;
use crate::params::Configuration;
use crate::plant::{Plant, PlantConfig};
use fastslow_dynamics::VertexTracker;

/// One logged sample, as a robot log has it (the io crate writes these as CSV/Parquet rows).
///
/// Row $k$ holds the measurement at $t_k = k\\,dt$ and the command sent at $t_k$ (computed from
/// that measurement), so the actuator target of row $k$ is
/// $(v_{k+1} - v_k)/dt$ from rows $k$ and $k+1$ of the same run. The state columns are
/// **measured** (localisation and rate noise included); `vertex` is the nearest vertex of the
/// measured position (forward-only tracking), as a teach-and-repeat localiser reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct SimSample {
    /// Run number, **1-based** (matches the paper's run numbers).
    pub run: u32,
    /// Time since the start of the run, s.
    pub t: f64,
    /// Commanded speed, m/s.
    pub v_cmd: f64,
    /// Commanded turn rate, rad/s.
    pub omega_cmd: f64,
    /// Measured speed, m/s.
    pub v: f64,
    /// Measured turn rate, rad/s.
    pub omega: f64,
    /// Vertex of the measured position.
    pub vertex: usize,
    /// Measured x, m.
    pub x: f64,
    /// Measured y, m.
    pub y: f64,
    /// Measured heading, rad.
    pub theta: f64,
    /// Configuration name (a label learners never read).
    pub config: String,
    /// Terrain under the robot (a label learners never read).
    pub terrain: String,
}

/// The paper's Fig. 4 sequence of 20 runs (index 0 is run 1): runs 1 and 5 Nominal, 2–4
/// Loaded, 6–8 Nominal, 9–12 Loaded & Understeer, 13–16 Loaded & Oversteer, 17–20 Oversteer.
pub fn fig4_sequence() -> Vec<Configuration> {
    (1..=20)
        .map(|run| match run {
            2..=4 => Configuration::Loaded,
            9..=12 => Configuration::LoadedUndersteer,
            13..=16 => Configuration::LoadedOversteer,
            17..=20 => Configuration::Oversteer,
            _ => Configuration::Nominal,
        })
        .collect()
}

/// Seed of run `run` derived from a base seed (SplitMix64 of both), so runs are independent and
/// any run can be reproduced alone.
pub fn run_seed(base: u64, run: u32) -> u64 {
    let mut z = base ^ (u64::from(run)).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Result of one run of the follower.
#[derive(Debug, Clone, PartialEq)]
pub struct RunLog {
    /// The samples, one per control period.
    pub samples: Vec<SimSample>,
    /// Whether the robot reached the end of the course.
    pub finished: bool,
    /// RMS of the true lateral error over the run, m.
    pub rms_lateral_error: f64,
    /// Largest absolute true lateral error, m.
    pub max_lateral_error: f64,
    /// Mean true speed over the run, m/s.
    pub mean_speed: f64,
}

/// Drive one run (number `run`, 1-based) of `follower` on `plant` from the start until the end
/// of the course or `max_time` seconds. The plant is reset (not re-seeded) first.
///
/// # Errors
/// [`SimError::InvalidSetting`] for a bad follower setting or `max_time`.
pub fn simulate_run(
    plant: &mut Plant,
    follower: &PurePursuit,
    run: u32,
    max_time: f64,
) -> Result<RunLog, SimError> {
    follower.validate()?;
    if !(max_time.is_finite() && max_time > 0.0) {
        return Err(SimError::InvalidSetting {
            name: "max_time",
            value: max_time,
            reason: "must be positive and finite",
        });
    }
    plant.reset_to_start();
    let mut follower = follower.clone();
    follower.reset();
    let mut tracker = VertexTracker::default();
    let max_steps = (max_time / fastslow_dynamics::DT).ceil() as usize;
    let mut samples = Vec::with_capacity(max_steps.min(100_000));
    let (mut sq, mut max_e, mut speed) = (0.0, 0.0_f64, 0.0);
    for _ in 0..max_steps {
        if plant.finished() {
            break;
        }
        let m = plant.measure();
        let path = plant.course().path();
        let vertex = tracker.update(path, &nalgebra::Vector2::new(m[0], m[1]));
        let cmd = follower.command(path, &m);
        let terrain = plant.current_terrain().name().to_string();
        // The configuration in force now: a payload change relabels the rest of the run.
        let config = plant.configuration().name().to_string();
        samples.push(SimSample {
            run,
            t: plant.time(),
            v_cmd: cmd[0],
            omega_cmd: cmd[1],
            v: m[3],
            omega: m[4],
            vertex,
            x: m[0],
            y: m[1],
            theta: m[2],
            config,
            terrain,
        });
        plant.step(cmd)?;
        let e = plant.lateral_error();
        sq += e * e;
        max_e = max_e.max(e.abs());
        speed += plant.true_state()[3];
    }
    let n = samples.len().max(1) as f64;
    Ok(RunLog {
        finished: plant.finished(),
        rms_lateral_error: (sq / n).sqrt(),
        max_lateral_error: max_e,
        mean_speed: speed / n,
        samples,
    })
}

/// Simulate one run per entry of `configurations` (run numbers 1, 2, …) on `course`, each with
/// a fresh plant built from `base` with that configuration and seed
/// [`run_seed`]`(base.seed, run)`, driven by `follower`, and return all samples in run order.
///
/// # Errors
/// [`SimError::DidNotFinish`] if a run does not reach the end within `max_time` seconds, and
/// the errors of [`Plant::new`] and [`simulate_run`].
pub fn simulate_runs(
    course: &Course,
    configurations: &[Configuration],
    base: &PlantConfig,
    follower: &PurePursuit,
    max_time: f64,
) -> Result<Vec<SimSample>, SimError> {
    let mut out = Vec::new();
    for (i, &configuration) in configurations.iter().enumerate() {
        let run = i as u32 + 1;
        let cfg = PlantConfig {
            configuration,
            seed: run_seed(base.seed, run),
            ..base.clone()
        };
        let mut plant = Plant::new(course, cfg)?;
        let log = simulate_run(&mut plant, follower, run, max_time)?;
        if !log.finished {
            return Err(SimError::DidNotFinish {
                run,
                course: course.name().to_string(),
                max_time,
                vertex: plant.current_vertex(),
            });
        }
        out.extend(log.samples);
    }
    Ok(out)
}
