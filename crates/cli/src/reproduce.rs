//! `fastslow reproduce`, `fastslow run` and `fastslow merge`: the paper's experiments on the
//! simulated Grizzly, a user's scenario, and the union of a sharded sweep.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use fastslow_experiments::closed_loop::{ClosedLoopUnit, fig5_data, fig6_data, fig7_data};
use fastslow_experiments::plot::{FigureFiles, fig5_lateral_error, fig6_rms_per_run, fig7_paths};
use fastslow_experiments::predictive::{PredictiveRun, reproduce_predictive};
use fastslow_experiments::scenario::{BUILTIN_NAMES, Kind};
use fastslow_experiments::{Manifest, Scenario, Shard, UnitSpec, drive, output, run_units, tables};

use crate::claims;

/// Arguments of `fastslow reproduce`.
#[derive(clap::Args, Debug)]
pub struct ReproduceArgs {
    /// Experiment: fig4, fig5, fig6, fig7, timing, or all.
    #[arg(default_value = "all")]
    experiment: String,
    #[command(flatten)]
    common: CommonArgs,
}

/// Arguments of `fastslow run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Scenario file (TOML; see crates/experiments/scenarios/ for the schema and examples).
    scenario: PathBuf,
    /// Learner(s) to use instead of the scenario's, comma separated.
    #[arg(long, value_delimiter = ',')]
    learner: Option<Vec<String>>,
    /// Propagator(s) instead of the scenario's: ekf, ekf-no-cross, sigma-point, monte-carlo.
    #[arg(long, value_delimiter = ',')]
    propagator: Option<Vec<String>>,
    #[command(flatten)]
    common: CommonArgs,
}

/// Flags shared by `reproduce` and `run`.
#[derive(clap::Args, Debug)]
pub struct CommonArgs {
    /// Output folder; each experiment goes to OUT/<name>/.
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// Reduced runs and learners (for tests and a first look; not the paper's experiment).
    #[arg(long)]
    quick: bool,
    /// QP backend instead of the scenario's: clarabel or osqp.
    #[arg(long)]
    backend: Option<String>,
    /// Parallel work units (threads).
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    /// Base seed instead of the scenario's.
    #[arg(long)]
    seed: Option<u64>,
    /// Run only the K-th of N deterministic parts of the units (e.g. 2/8), for batch schedulers.
    #[arg(long, default_value = "1/1")]
    shard: String,
}

/// Arguments of `fastslow merge`.
#[derive(clap::Args, Debug)]
pub struct MergeArgs {
    /// Shard output folders (each a `--out` of `reproduce --shard K/N`, or one experiment's folder).
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    /// Where the merged experiments go.
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// Parallel threads for redrawing (nothing is recomputed).
    #[arg(long, default_value_t = 2)]
    jobs: usize,
}

/// What one experiment produced, for the top-level summary.
pub struct Outcome {
    pub name: String,
    pub dir: PathBuf,
    pub claims: Vec<claims::Claim>,
    pub complete: bool,
}

fn apply_overrides(mut s: Scenario, common: &CommonArgs) -> Result<Scenario> {
    if common.quick {
        s = s.quick()?;
    }
    if let Some(b) = &common.backend {
        s.backends = vec![b.clone()];
    }
    if let Some(seed) = common.seed {
        s.seeds.base = seed;
    }
    s.validate(Path::new(&format!("scenario {}", s.name)))?;
    Ok(s)
}

pub fn reproduce(args: &ReproduceArgs) -> Result<()> {
    let names: Vec<&str> = match args.experiment.as_str() {
        "all" => BUILTIN_NAMES.to_vec(),
        n if BUILTIN_NAMES.contains(&n) => vec![n],
        n => bail!(
            "unknown experiment '{n}' (expected one of {}, all)",
            BUILTIN_NAMES.join(", ")
        ),
    };
    let shard = Shard::parse(&args.common.shard).context("--shard")?;
    let start = Instant::now();
    let mut outcomes = Vec::new();
    for name in &names {
        let scenario = apply_overrides(Scenario::builtin(name)?, &args.common)?;
        let t = Instant::now();
        let o = run_scenario(
            &scenario,
            &args.common.out,
            shard,
            args.common.jobs,
            args.common.quick,
        )?;
        eprintln!(
            "{name}: done in {:.1} s -> {}",
            t.elapsed().as_secs_f64(),
            o.dir.display()
        );
        outcomes.push(o);
    }
    if args.experiment == "all" {
        let secs = start.elapsed().as_secs_f64();
        let md = claims::top_summary(&outcomes, args.common.quick, secs, "");
        fastslow_io::write_atomic(args.common.out.join("summary.md"), md.as_bytes())?;
        // The same text with links from the repository root, to be copied to REPRODUCTION.md.
        let prefix = format!("{}/", args.common.out.display());
        let md = claims::top_summary(&outcomes, args.common.quick, secs, &prefix);
        fastslow_io::write_atomic(args.common.out.join("REPRODUCTION.md"), md.as_bytes())?;
        eprintln!(
            "all: {:.1} s; summary in {}",
            start.elapsed().as_secs_f64(),
            args.common.out.join("summary.md").display()
        );
    }
    Ok(())
}

pub fn run(args: &RunArgs) -> Result<()> {
    let mut scenario = Scenario::load(&args.scenario)?;
    if let Some(l) = &args.learner {
        scenario.learners = l.clone();
    }
    if let Some(p) = &args.propagator {
        scenario.propagators = p.clone();
    }
    let scenario = apply_overrides(scenario, &args.common)?;
    let shard = Shard::parse(&args.common.shard).context("--shard")?;
    let o = run_scenario(
        &scenario,
        &args.common.out,
        shard,
        args.common.jobs,
        args.common.quick,
    )?;
    if scenario.kind != Kind::Predictive {
        for u in shard.select(scenario.units()) {
            let unit: ClosedLoopUnit = fastslow_experiments::harness::read_unit(&o.dir, &u.id)
                .with_context(|| {
                    format!("{}: unit {} has no readable result", o.dir.display(), u.id)
                })?;
            let path = o.dir.join("steps").join(format!("{}.parquet", u.id));
            step_log(&unit)?.write(&path)?;
            eprintln!("per-step log: {}", path.display());
        }
    }
    let summary = std::fs::read_to_string(o.dir.join("summary.md")).unwrap_or_default();
    println!("{summary}");
    Ok(())
}
/// A unit's per-step closed-loop log in the log format of SPEC §6 (measured state and commands,
/// `vertex`, `x`, `y`, `theta`) plus the controller's view as extra columns (true lateral error,
/// predicted σ of the contouring error, slack, step time, fallback) and labels (`config`,
/// `learner`, `qp_status`).
fn step_log(unit: &ClosedLoopUnit) -> Result<fastslow_io::Log> {
    use std::collections::BTreeMap;
    let mut c = fastslow_io::LogColumns {
        run: Vec::new(),
        t: Vec::new(),
        v_cmd: Vec::new(),
        omega_cmd: Vec::new(),
        v: Vec::new(),
        omega: Vec::new(),
        segment: None,
        vertex: Some(Vec::new()),
        x: Some(Vec::new()),
        y: Some(Vec::new()),
        theta: Some(Vec::new()),
        labels: BTreeMap::new(),
        extras: BTreeMap::new(),
    };
    let (mut vertex, mut x, mut y, mut theta) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for r in &unit.runs {
        let s = &r.steps;
        let n = s.t.len();
        if n != r.vertex.len() {
            bail!(
                "run {}: the per-step log is missing (a result file from an older version?)",
                r.run
            );
        }
        c.run.extend(std::iter::repeat_n(i64::from(r.run), n));
        c.t.extend(&s.t);
        c.v_cmd.extend(&s.v_cmd);
        c.omega_cmd.extend(&s.omega_cmd);
        c.v.extend(&s.v);
        c.omega.extend(&s.omega);
        vertex.extend(r.vertex.iter().map(|&v| i64::from(v)));
        x.extend(&s.x);
        y.extend(&s.y);
        theta.extend(&s.theta);
        let mut extra = |name: &str, values: &mut dyn Iterator<Item = f64>| {
            c.extras.entry(name.into()).or_default().extend(values)
        };
        extra("lateral_error_m", &mut r.lateral_error.iter().copied());
        extra("sigma_ec_m", &mut s.sigma_ec.iter().copied());
        extra("slack_m", &mut s.slack.iter().copied());
        extra("step_time_ms", &mut r.step_time.iter().map(|t| t * 1e3));
        extra(
            "fallback",
            &mut s.fallback.iter().map(|&f| f64::from(u8::from(f))),
        );
        c.labels
            .entry("qp_status".into())
            .or_default()
            .extend(s.qp_status.iter().cloned());
        c.labels
            .entry("config".into())
            .or_default()
            .extend(std::iter::repeat_n(r.config.clone(), n));
        c.labels
            .entry("learner".into())
            .or_default()
            .extend(std::iter::repeat_n(unit.learner.clone(), n));
    }
    c.vertex = Some(vertex);
    c.x = Some(x);
    c.y = Some(y);
    c.theta = Some(theta);
    Ok(fastslow_io::Log::from_columns(c)?)
}

pub fn merge(args: &MergeArgs) -> Result<()> {
    let merged = output::merge(&args.dirs, &args.out)?;
    let mut outcomes = Vec::new();
    for m in &merged {
        // Every unit file is now in out/<name>/units: running the scenario resumes them all,
        // recomputing nothing, and redraws the tables, figures and summary.
        let o = run_scenario(
            &m.manifest.scenario,
            &args.out,
            Shard::ALL,
            args.jobs,
            m.manifest.quick,
        )?;
        eprintln!(
            "merged {} ({} units) -> {}",
            m.name,
            m.units,
            o.dir.display()
        );
        outcomes.push(o);
    }
    if merged.len() > 1 {
        let quick = merged.iter().any(|m| m.manifest.quick);
        let md = claims::top_summary(&outcomes, quick, 0.0, "");
        fastslow_io::write_atomic(args.out.join("summary.md"), md.as_bytes())?;
    }
    Ok(())
}

/// Runs this shard's units of one scenario into `out/<name>/` and writes its table, figures,
/// summary and manifest.
pub fn run_scenario(
    scenario: &Scenario,
    out: &Path,
    shard: Shard,
    jobs: usize,
    quick: bool,
) -> Result<Outcome> {
    if jobs == 0 {
        bail!("--jobs: must be at least 1");
    }
    let dir = out.join(&scenario.name);
    let all_units = scenario.units();
    let units: Vec<UnitSpec> = shard.select(all_units.iter().cloned());
    let complete = units.len() == all_units.len();
    let manifest = Manifest::new(scenario, quick, shard);
    match scenario.kind {
        Kind::Predictive => {
            let o = reproduce_predictive(scenario, &units, quick, shard, jobs, &dir)?;
            let results: Vec<Vec<PredictiveRun>> = predictive_results(&dir, &units)?;
            let claims = if complete {
                claims::fig4(&results)
            } else {
                Vec::new()
            };
            // Rewrite the summary with the claims on top (same table and figure).
            let notes = claims::notes(&claims, complete, &manifest);
            output::write_experiment(&dir, &o.table, o.figure.as_slice(), &manifest, &notes)?;
            Ok(Outcome {
                name: scenario.name.clone(),
                dir,
                claims,
                complete,
            })
        }
        Kind::ClosedLoop | Kind::Timing => {
            let outcomes = run_units(&units, jobs, &dir, |u: &UnitSpec| {
                drive::run_closed_loop_unit(scenario, u)
            })?;
            let results: Vec<(String, ClosedLoopUnit)> =
                outcomes.into_iter().map(|o| (o.id, o.result)).collect();
            let table = tables::closed_loop_table(&results)?;
            let unit_results: Vec<ClosedLoopUnit> =
                results.iter().map(|(_, u)| u.clone()).collect();
            let mut figures: Vec<FigureFiles> = Vec::new();
            let mut claims = Vec::new();
            if complete && !unit_results.is_empty() {
                match (scenario.kind, scenario.name.as_str()) {
                    (Kind::Timing, _) => claims = claims::timing(&unit_results),
                    (_, "fig7") => {
                        figures.push(fig7_paths(
                            &dir,
                            "fig7",
                            &fig7_data(scenario, &unit_results[0])?,
                        )?);
                        claims = claims::fig7(&unit_results[0]);
                    }
                    (_, "fig6") => {
                        figures.push(fig6_rms_per_run(
                            &dir,
                            "fig6",
                            &fig6_data(scenario, &unit_results)?,
                        )?);
                        claims = claims::fig56(scenario, &unit_results);
                    }
                    _ => {
                        figures.push(fig5_lateral_error(
                            &dir,
                            "fig5",
                            &fig5_data(scenario, &unit_results)?,
                        )?);
                        if scenario.disturbance.is_some() {
                            figures.push(fig6_rms_per_run(
                                &dir,
                                "fig6",
                                &fig6_data(scenario, &unit_results)?,
                            )?);
                        }
                        claims = claims::fig56(scenario, &unit_results);
                    }
                }
            }
            let notes = claims::notes(&claims, complete, &manifest);
            output::write_experiment(&dir, &table, &figures, &manifest, &notes)?;
            Ok(Outcome {
                name: scenario.name.clone(),
                dir,
                claims,
                complete,
            })
        }
    }
}

fn predictive_results(dir: &Path, units: &[UnitSpec]) -> Result<Vec<Vec<PredictiveRun>>> {
    units
        .iter()
        .map(|u| {
            fastslow_experiments::harness::read_unit::<Vec<PredictiveRun>>(dir, &u.id)
                .with_context(|| format!("{}: unit {} has no readable result", dir.display(), u.id))
        })
        .collect()
}
