//! `fastslow reproduce`, `fastslow run`, `fastslow merge` and `fastslow report`: the paper's
//! experiments on the simulated Grizzly, a user's scenario, the union of a sharded sweep, and the
//! tables, claims and figures of a results folder recomputed without rerunning anything.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use fastslow_experiments::closed_loop::ClosedLoopUnit;
use fastslow_experiments::experience::Memory;
use fastslow_experiments::report::{Finished, report, run_experiment, top_summary};
use fastslow_experiments::scenario::{
    ABLATION_NAMES, BUILTIN_NAMES, ExperienceOverride, Kind, Overrides, RELIABILITY_NAMES,
    SCIENCE_NAMES,
};
use fastslow_experiments::{Manifest, Scenario, Shard, output};

/// Arguments of `fastslow reproduce`.
#[derive(clap::Args, Debug)]
pub struct ReproduceArgs {
    /// Experiment: fig4, fig5, fig6, fig7, timing, all (the paper's), or ablations (the shipped
    /// ablation sweeps; not part of all), or one ablation scenario by name, or science (issue
    /// #10's safety and memory scenarios: safety, safety-localisation, safety-input,
    /// safety-offroad, patches, patches-offroad, moving-patch, payload-drop, per-stage,
    /// per-stage-patches; not part of all) or one of them by name, or faults (issue #11's fault
    /// injection: one setting per fault kind, a table per fault; not part of all).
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
    /// Persistent experience (closed-loop and timing scenarios): each unit keeps its memory in
    /// DIR/<unit-id>/, loads it before its first run, drives the runs of the sequence after
    /// those it holds (same seeds and configurations as an uninterrupted sequence) and saves it
    /// after every run, so a crash loses at most the run in progress. A memory made under other
    /// settings, or a corrupt or incompatible one, is an error before anything runs.
    #[arg(long, value_name = "DIR")]
    experience: Option<PathBuf>,
    /// With --experience: drive the sequence only up to run K (continue later with a higher K
    /// or without it).
    #[arg(long, value_name = "K", requires = "experience")]
    until_run: Option<u32>,
    #[command(flatten)]
    common: CommonArgs,
}

/// Flags shared by `reproduce` and `run`.
#[derive(clap::Args, Debug)]
pub struct CommonArgs {
    /// Output folder; each experiment goes to OUT/<name>/.
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// Reduced runs, replicates and learners (for tests and a first look; not the paper's experiment).
    #[arg(long)]
    quick: bool,
    /// QP backend(s) instead of the scenario's, comma separated.
    #[arg(long, value_delimiter = ',')]
    backend: Option<Vec<String>>,
    /// Parallel work units (threads); at most the number of cores unless --oversubscribe.
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    /// Allow --jobs above the number of cores.
    #[arg(long)]
    oversubscribe: bool,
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
    /// Replace results already in --out.
    #[arg(long)]
    force: bool,
}

/// Arguments of `fastslow report`.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// A results folder: one experiment's (it holds manifest.json) or a folder of them (a --out).
    dir: PathBuf,
}

/// Most memory the unit results of one invocation may be estimated to need.
const MEMORY_LIMIT_BYTES: u64 = 8 << 30;

impl CommonArgs {
    fn overrides(&self) -> Overrides {
        Overrides {
            learners: None,
            propagators: None,
            backends: self.backend.clone(),
            seed: self.seed,
            quick: self.quick,
            experience: None,
        }
    }

    /// `--jobs`, checked against the machine.
    fn jobs(&self) -> Result<usize> {
        if self.jobs == 0 {
            bail!("--jobs: must be at least 1");
        }
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        if self.jobs > cores && !self.oversubscribe {
            bail!(
                "--jobs {}: this machine has {cores} cores; more threads than cores only slow the units down (pass --oversubscribe to insist)",
                self.jobs
            );
        }
        Ok(self.jobs)
    }
}

/// Creates `out` and checks it can be written, before any unit runs.
fn ensure_writable(out: &Path) -> Result<()> {
    fastslow_io::ensure_writable_dir(out).with_context(|| format!("--out {}", out.display()))
}

/// Checks the resources of the scenarios before anything runs.
fn check_resources(scenarios: &[Scenario], shard: Shard) -> Result<()> {
    let mut bytes: u64 = 0;
    for s in scenarios {
        let units = shard.select(s.units()).len();
        bytes = bytes.saturating_add(s.memory_estimate(units));
    }
    if bytes > MEMORY_LIMIT_BYTES {
        bail!(
            "the unit results would need about {:.1} GiB of memory (limit {} GiB): fewer runs, replicates, settings or timing steps, or split the work with --shard",
            bytes as f64 / (1u64 << 30) as f64,
            MEMORY_LIMIT_BYTES >> 30
        );
    }
    Ok(())
}

/// Runs `scenarios` into `out` and reports each on stderr.
fn run_all(scenarios: &[Scenario], common: &CommonArgs) -> Result<Vec<Finished>> {
    let shard = Shard::parse(&common.shard).context("--shard")?;
    let jobs = common.jobs()?;
    check_resources(scenarios, shard)?;
    ensure_writable(&common.out)?;
    let mut finished = Vec::new();
    for scenario in scenarios {
        let f = run_experiment(scenario, &common.out, shard, jobs)?;
        let outside = f.total_s - f.units_s;
        eprintln!(
            "{}: {} units ({} computed, {} resumed) in {:.1} s ({:.2} s = {:.1} % outside the units: tables, claims, figures) -> {}",
            f.name,
            f.units,
            f.computed,
            f.units - f.computed,
            f.total_s,
            outside,
            100.0 * outside / f.total_s.max(1e-9),
            f.dir.display()
        );
        finished.push(f);
    }
    Ok(finished)
}

/// Fails when a run spent most of its steps on the fallback plan (the summary lists them).
fn check_flagged(finished: &[Finished]) -> Result<()> {
    let flagged: Vec<&String> = finished
        .iter()
        .filter(|f| !f.scenario.expect_fallbacks)
        .flat_map(|f| f.flagged.iter())
        .collect();
    if let Some(first) = flagged.first() {
        bail!(
            "{} run(s) spent most control steps on the fallback plan (the controller failed to solve): {first}{}; see the summary",
            flagged.len(),
            if flagged.len() > 1 { ", …" } else { "" }
        );
    }
    Ok(())
}

/// The `reproduce` argument that names these experiments: `all`, `ablations` or `science` when
/// they are exactly one of those sets, otherwise their names (for `merge`/`report` of a folder).
fn experiments_command(finished: &[Finished]) -> String {
    let mut names: Vec<&str> = finished.iter().map(|f| f.name.as_str()).collect();
    names.sort_unstable();
    let same = |set: &[&str]| {
        let mut set = set.to_vec();
        set.sort_unstable();
        set == names
    };
    if same(&BUILTIN_NAMES) {
        "all".into()
    } else if same(&ABLATION_NAMES) {
        "ablations".into()
    } else if same(&SCIENCE_NAMES) {
        "science".into()
    } else {
        names.join(" / ")
    }
}

fn write_top_summary(out: &Path, finished: &[Finished], quick: bool, secs: f64) -> Result<()> {
    let command = experiments_command(finished);
    let md = top_summary(finished, quick, secs, "", &command);
    fastslow_io::write_atomic(out.join("summary.md"), md.as_bytes())?;
    // The same text with links from the repository root, to be copied to REPRODUCTION.md.
    let prefix = format!("{}/", out.display());
    let md = top_summary(finished, quick, secs, &prefix, &command);
    fastslow_io::write_atomic(out.join("REPRODUCTION.md"), md.as_bytes())?;
    Ok(())
}

pub fn reproduce(args: &ReproduceArgs) -> Result<()> {
    let names: Vec<&str> = match args.experiment.as_str() {
        "all" => BUILTIN_NAMES.to_vec(),
        "ablations" => ABLATION_NAMES.to_vec(),
        "science" => SCIENCE_NAMES.to_vec(),
        n if BUILTIN_NAMES.contains(&n)
            || ABLATION_NAMES.contains(&n)
            || SCIENCE_NAMES.contains(&n)
            || RELIABILITY_NAMES.contains(&n) =>
        {
            vec![n]
        }
        n => bail!(
            "unknown experiment '{n}' (expected one of {}, all, ablations, science, or one of {}, {}, {})",
            BUILTIN_NAMES.join(", "),
            ABLATION_NAMES.join(", "),
            SCIENCE_NAMES.join(", "),
            RELIABILITY_NAMES.join(", ")
        ),
    };
    let start = Instant::now();
    let overrides = args.common.overrides();
    let scenarios: Vec<Scenario> = names
        .iter()
        .map(|n| Scenario::builtin(n)?.with_overrides(&overrides))
        .collect::<fastslow_experiments::Result<_>>()?;
    eprintln!(
        "planned {} scenario(s), {} units, in {:.2} s",
        scenarios.len(),
        scenarios.iter().map(|s| s.units().len()).sum::<usize>(),
        start.elapsed().as_secs_f64()
    );
    let finished = run_all(&scenarios, &args.common)?;
    if names.len() > 1 {
        let secs = start.elapsed().as_secs_f64();
        write_top_summary(&args.common.out, &finished, args.common.quick, secs)?;
        eprintln!(
            "{}: {secs:.1} s; summary in {}",
            args.experiment,
            args.common.out.join("summary.md").display()
        );
    }
    check_flagged(&finished)
}

pub fn run(args: &RunArgs) -> Result<()> {
    let overrides = Overrides {
        learners: args.learner.clone(),
        propagators: args.propagator.clone(),
        ..args.common.overrides()
    };
    let planned = Instant::now();
    let base = Scenario::load(&args.scenario)?;
    let mut scenario = base.with_overrides(&overrides)?;
    if let Some(dir) = &args.experience {
        let shard = Shard::parse(&args.common.shard).context("--shard")?;
        let experience = plan_experience(&scenario, shard, dir, args.until_run)?;
        scenario = base.with_overrides(&Overrides {
            experience: Some(experience),
            ..overrides
        })?;
    }
    eprintln!(
        "planned {} units in {:.2} s",
        scenario.units().len(),
        planned.elapsed().as_secs_f64()
    );
    let finished = run_all(std::slice::from_ref(&scenario), &args.common)?;
    let f = &finished[0];
    if scenario.kind != Kind::Predictive {
        for u in Shard::parse(&args.common.shard)?.select(scenario.units()) {
            let unit: ClosedLoopUnit =
                fastslow_experiments::harness::read_unit(&f.dir, &u.id, &u.fingerprint)
                    .with_context(|| {
                        format!("{}: unit {} has no readable result", f.dir.display(), u.id)
                    })?;
            let path = f.dir.join("steps").join(format!("{}.parquet", u.id));
            step_log(&unit)?.write(&path)?;
        }
        eprintln!("per-step logs: {}", f.dir.join("steps").display());
    }
    let summary = std::fs::read_to_string(f.dir.join("summary.md")).unwrap_or_default();
    println!("{summary}");
    check_flagged(&finished)
}

/// Opens every unit's memory before anything runs (a corrupt, incompatible or foreign memory is
/// an error now, not after other units computed) and records how many runs each holds.
fn plan_experience(
    scenario: &Scenario,
    shard: Shard,
    dir: &Path,
    until_run: Option<u32>,
) -> Result<ExperienceOverride> {
    if scenario.kind == Kind::Predictive {
        bail!(
            "--experience: `{}` is a predictive scenario, which drives no closed-loop sequence; persistent experience of a log is `fastslow eval --experience`",
            scenario.name
        );
    }
    let until = until_run.unwrap_or(scenario.runs);
    if until == 0 || until > scenario.runs {
        bail!(
            "--until-run {until}: the scenario's sequence has runs 1 to {}",
            scenario.runs
        );
    }
    fastslow_io::ensure_writable_dir(dir)
        .with_context(|| format!("--experience {}", dir.display()))?;
    let mut held = std::collections::BTreeMap::new();
    for u in shard.select(scenario.units()) {
        let m = Memory::open(dir, scenario, &u).context("--experience")?;
        if m.runs() >= until {
            bail!(
                "--experience: unit {} already holds runs 1 to {} in {}, nothing is left to drive up to run {until} (raise --until-run up to the scenario's {} runs, or start a new memory in another folder)",
                u.id,
                m.runs(),
                dir.display(),
                scenario.runs
            );
        }
        held.insert(u.id.clone(), m.runs());
    }
    let since_epoch = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    Ok(ExperienceOverride {
        dir: dir.to_path_buf(),
        until_run,
        held,
        session: format!("{}-{since_epoch}", std::process::id()),
    })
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
        let mut faults = s.faults.clone();
        faults.resize(n, String::new()); // records written before faults were logged
        c.labels.entry("faults".into()).or_default().extend(faults);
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
    ensure_writable(&args.out)?;
    let merged = output::merge(&args.dirs, &args.out, args.force)?;
    let mut finished = Vec::new();
    for m in &merged {
        let f = report(&m.dir)?;
        eprintln!(
            "merged {} ({} units) -> {}",
            m.name,
            m.units,
            f.dir.display()
        );
        finished.push(f);
    }
    if merged.len() > 1 {
        let quick = merged.iter().any(|m| m.manifest.quick);
        write_top_summary(&args.out, &finished, quick, 0.0)?;
    }
    Ok(())
}

pub fn report_dir(args: &ReportArgs) -> Result<()> {
    let dirs: Vec<PathBuf> = if Manifest::path(&args.dir).is_file() {
        vec![args.dir.clone()]
    } else {
        let mut v: Vec<PathBuf> = std::fs::read_dir(&args.dir)
            .with_context(|| format!("cannot read {}", args.dir.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| Manifest::path(p).is_file())
            .collect();
        v.sort();
        v
    };
    if dirs.is_empty() {
        bail!(
            "{} holds no results (no manifest.json in it or its subfolders)",
            args.dir.display()
        );
    }
    let mut finished = Vec::new();
    for d in &dirs {
        let f = report(d)?;
        eprintln!(
            "{}: {} units -> {}",
            f.name,
            f.units,
            f.dir.join("summary.md").display()
        );
        finished.push(f);
    }
    if dirs.len() > 1 {
        let quick = finished.iter().any(|f| f.scenario.is_quick());
        write_top_summary(&args.dir, &finished, quick, 0.0)?;
    }
    Ok(())
}
