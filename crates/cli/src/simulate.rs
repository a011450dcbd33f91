//! `fastslow simulate`: drive the simulated Grizzly with the baseline pure-pursuit follower and
//! write a log in the format of SPEC §6.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use fastslow_io::{Log, LogColumns};
use fastslow_sim::{
    Configuration, Course, PlantConfig, PurePursuit, SimSample, fig4_sequence, simulate_runs,
};

/// Arguments of `fastslow simulate`.
#[derive(clap::Args, Debug)]
pub struct SimulateArgs {
    /// Course: `fig4` (65 m over sand, gravel, concrete), `circle` (two laps), `offroad` (175 m).
    #[arg(
        long,
        required_unless_present = "scenario",
        conflicts_with = "scenario"
    )]
    course: Option<String>,
    /// Operating configuration (with --course; default nominal): nominal, loaded, understeer,
    /// oversteer, loaded-understeer, loaded-oversteer.
    #[arg(long)]
    config: Option<String>,
    /// A named run sequence instead of --course/--config: `fig4` (the paper's 20 runs of Fig. 4
    /// on the fig4 course).
    #[arg(long)]
    scenario: Option<String>,
    /// Number of runs (with --course; default 1).
    #[arg(long)]
    runs: Option<u32>,
    /// Speed set-point of the follower, m/s (at most the follower's speed limit, 3 m/s).
    #[arg(long, default_value_t = 1.5)]
    speed: f64,
    /// Base seed; each run's seed is derived from it and the run number.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output log, `.csv` or `.parquet`.
    #[arg(long)]
    out: PathBuf,
}

/// Most runs one call simulates (each takes up to [`MAX_RUN_TIME`] of simulated time).
const MAX_RUNS: u32 = 1000;

/// Longest a single run may take before it counts as not finished, seconds.
const MAX_RUN_TIME: f64 = 600.0;

pub fn run(args: &SimulateArgs) -> Result<()> {
    if !(args.speed.is_finite() && args.speed > 0.0) {
        bail!(
            "--speed: must be a positive number of m/s, got {}",
            args.speed
        );
    }
    let follower = PurePursuit::new(args.speed);
    let limit = follower.limits.v_max;
    if args.speed > limit {
        // The follower would clamp every command to the limit: the log would not be what was
        // asked for.
        bail!(
            "--speed {}: above the follower's speed limit of {limit} m/s (limits.v_max); give at most {limit}",
            args.speed
        );
    }
    if let Some(s) = &args.scenario {
        // A named scenario fixes its runs and configurations: a flag it would ignore is an error.
        for (flag, given) in [
            ("--runs", args.runs.is_some()),
            ("--config", args.config.is_some()),
        ] {
            if given {
                bail!(
                    "{flag}: not used with --scenario {s} (the scenario fixes its runs and configurations); drop {flag} or use --course"
                );
            }
        }
    }
    let (course, configurations) = match (&args.scenario, &args.course) {
        (Some(s), _) if s == "fig4" => (Course::fig4(), fig4_sequence()),
        (Some(s), _) => bail!("--scenario: unknown scenario '{s}' (expected: fig4)"),
        (None, Some(c)) => {
            let course = Course::by_name(c).with_context(|| format!("--course {c}"))?;
            let name = args.config.as_deref().unwrap_or("nominal");
            let config: Configuration = name
                .parse()
                .map_err(|e| anyhow::anyhow!("--config {name}: {e}"))?;
            let runs = args.runs.unwrap_or(1);
            if !(1..=MAX_RUNS).contains(&runs) {
                bail!("--runs {runs}: give 1 to {MAX_RUNS} runs");
            }
            (course, vec![config; runs as usize])
        }
        (None, None) => bail!("give --course or --scenario"),
    };
    fastslow_io::Format::from_path(&args.out).context("--out")?;
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        fastslow_io::ensure_writable_dir(dir).context("--out")?;
    }
    let base = PlantConfig {
        seed: args.seed,
        ..PlantConfig::default()
    };
    let samples = simulate_runs(&course, &configurations, &base, &follower, MAX_RUN_TIME)?;
    let log = to_log(&samples)?;
    log.write(&args.out)?;
    eprintln!(
        "wrote {} samples of {} runs on course '{}' to {}",
        log.len(),
        configurations.len(),
        course.name(),
        args.out.display()
    );
    Ok(())
}

/// Simulated samples as a log (SPEC §6), with `config` and `terrain` label columns.
pub fn to_log(samples: &[SimSample]) -> Result<Log> {
    let mut labels = BTreeMap::new();
    labels.insert(
        "config".to_string(),
        samples.iter().map(|s| s.config.clone()).collect(),
    );
    labels.insert(
        "terrain".to_string(),
        samples.iter().map(|s| s.terrain.clone()).collect(),
    );
    let f = |g: fn(&SimSample) -> f64| samples.iter().map(g).collect::<Vec<f64>>();
    let cols = LogColumns {
        run: samples.iter().map(|s| i64::from(s.run)).collect(),
        t: f(|s| s.t),
        v_cmd: f(|s| s.v_cmd),
        omega_cmd: f(|s| s.omega_cmd),
        v: f(|s| s.v),
        omega: f(|s| s.omega),
        segment: None,
        vertex: Some(samples.iter().map(|s| s.vertex as i64).collect()),
        x: Some(f(|s| s.x)),
        y: Some(f(|s| s.y)),
        theta: Some(f(|s| s.theta)),
        labels,
        extras: BTreeMap::new(),
    };
    Ok(Log::from_columns(cols)?)
}
