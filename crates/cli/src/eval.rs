//! `fastslow eval`: the predictive comparison of learners (paper Fig. 4) on a log.

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use fastslow_experiments::experience::{Memory, settings_fingerprint};
use fastslow_experiments::plot::{ConfigSpan, Fig4Data, Fig4Series, RunQuartiles, fig4_prediction};
use fastslow_io::{Log, ReadOptions, Table};
use fastslow_learn::{
    Axis, Block, LEARNER_NAMES, LearnerConfig, RunMetrics, evaluate_sequence, evaluate_with,
    learner_by_name,
};
use rayon::prelude::*;

use fastslow_experiments::aggregate::median;

/// Arguments of `fastslow eval`.
#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    /// Log(s) to evaluate (`.csv` or `.parquet`, SPEC §6). Give it several times to evaluate the
    /// files as ONE sequence of runs (later files' runs are renumbered to follow the earlier
    /// ones), so long-term learners must pick the right past runs.
    #[arg(long, required = true)]
    dataset: Vec<PathBuf>,
    /// Learners, comma separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "static,fast,longterm,fastslow,gp"
    )]
    learners: Vec<String>,
    /// Actuator to predict: `omega` (rotational, as Fig. 4) or `v`.
    #[arg(long, default_value = "omega")]
    axis: String,
    /// Prediction horizon, seconds.
    #[arg(long, default_value_t = 3.0)]
    horizon: f64,
    /// Output folder: table.parquet, table.csv, summary.md, fig4.png, fig4.svg.
    #[arg(long, default_value = "results/eval")]
    out: PathBuf,
    /// Worker threads (learners run in parallel).
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    /// Persistent experience (learners static, fast, longterm, fastslow): each learner keeps
    /// its memory in DIR/eval-<learner>-<axis>/, starts from it (the log's runs follow the runs
    /// it holds, as if the logs of several invocations were one sequence) and saves it after
    /// every run. A memory of other settings (learner configuration, axis, sample period), or a
    /// corrupt or incompatible one, is an error before anything runs.
    #[arg(long, value_name = "DIR")]
    experience: Option<PathBuf>,
}

/// What an eval memory's settings are: it is used only under the same.
#[derive(serde::Serialize)]
struct EvalMemorySettings<'a> {
    command: &'static str,
    learner: &'a str,
    axis: &'a str,
    sample_period_s: f64,
    config: &'a LearnerConfig,
}

/// Evaluates `learner_name` over `blocks` starting from `memory`, saving it after each run.
fn evaluate_remembering(
    memory: &mut Memory,
    blocks: &[Block],
    learner_name: &str,
    cfg: &LearnerConfig,
    axis: Axis,
    steps: usize,
    dt: f64,
) -> Result<Vec<RunMetrics>> {
    let mut learner = learner_by_name(learner_name, cfg)?;
    memory.restore(learner.as_mut())?;
    let mut out = Vec::new();
    let mut seen = std::collections::HashSet::new();
    let mut i = 0;
    while i < blocks.len() {
        let run = blocks[i].run;
        if !seen.insert(run) {
            bail!("run {run}: its blocks are not contiguous in the log");
        }
        let j = i + blocks[i..].iter().take_while(|b| b.run == run).count();
        // One run per call: `evaluate_with` starts and finishes each run it meets, so this is
        // the call over all blocks, with a save after each run.
        out.extend(evaluate_with(
            &blocks[i..j],
            learner.as_mut(),
            axis,
            steps,
            dt,
        )?);
        let next = memory.runs() + 1;
        memory.save(learner.as_ref(), next, &format!("run {run}"))?;
        i = j;
    }
    Ok(out)
}

/// The logs as one sequence of learner blocks, the per-run labels (value when constant over the
/// run, `mixed` otherwise), and the sample period.
struct Sequence {
    blocks: Vec<Block>,
    labels: BTreeMap<String, BTreeMap<i64, String>>,
    runs: Vec<i64>,
    dt: f64,
    missing: String,
    /// Per value column: missing values and the first one as "`file`: data row N".
    gaps: BTreeMap<&'static str, (usize, String)>,
}

/// Labels too long or too specific to be useful columns of a results table.
const SKIPPED_LABELS: [&str; 1] = ["source_file"];

/// Columns of a log that `eval` never reads: not loaded at all (saves memory on large logs).
const UNUSED_COLUMNS: [&str; 3] = ["x", "y", "theta"];

/// The value columns of the learner blocks.
const VALUE_COLUMNS: [&str; 4] = ["v_cmd", "omega_cmd", "v", "omega"];

/// Loads the logs as one sequence. Memory: each log is read without the columns `eval` never
/// uses, and its columns are moved into the blocks one at a time (each freed once copied), so
/// the peak is about one log's parsed columns plus one column's copy.
fn load(paths: &[PathBuf]) -> Result<Sequence> {
    let mut seq = Sequence {
        blocks: Vec::new(),
        labels: BTreeMap::new(),
        runs: Vec::new(),
        dt: 0.0,
        missing: String::new(),
        gaps: BTreeMap::new(),
    };
    let options = ReadOptions {
        skip: UNUSED_COLUMNS
            .iter()
            .chain(&SKIPPED_LABELS)
            .map(|s| s.to_string())
            .collect(),
    };
    let mut offset = 0i64;
    for path in paths {
        let mut log = Log::read_with(path, &options)?;
        if seq.dt == 0.0 {
            seq.dt = log.sample_period;
        } else if (log.sample_period - seq.dt).abs() > 0.05 * seq.dt {
            bail!(
                "{}: sample period {} s differs from the first file's {} s; evaluate them separately",
                path.display(),
                log.sample_period,
                seq.dt
            );
        }
        if log.missing.total() > 0 {
            seq.missing.push_str(&format!(
                "{}: missing values {}; ",
                path.display(),
                log.missing
            ));
        }
        for name in VALUE_COLUMNS {
            let col = log.numeric(name).unwrap_or_default();
            if let Some(i) = col.iter().position(|x| x.is_nan()) {
                let n = col.iter().filter(|x| x.is_nan()).count();
                let entry = seq
                    .gaps
                    .entry(name)
                    .or_insert_with(|| (0, format!("{}: data row {}", path.display(), i + 1)));
                entry.0 += n;
            }
        }
        let shift = if seq.runs.is_empty() {
            0
        } else {
            offset - log.run.iter().copied().min().unwrap_or(0)
        };
        let ranges: Vec<fastslow_io::Block> = log.blocks().collect();
        let first_block = seq.blocks.len();
        for block in &ranges {
            let vertex = match &log.vertex {
                Some(v) => Some(
                    block
                        .slice(v)
                        .iter()
                        .enumerate()
                        .map(|(k, &x)| {
                            u32::try_from(x).with_context(|| {
                                format!(
                                    "{}: data row {}, column `vertex`: {x} is out of range (vertices are 0 to {})",
                                    path.display(),
                                    block.rows.start + k + 1,
                                    u32::MAX
                                )
                            })
                        })
                        .collect::<Result<Vec<u32>>>()?,
                ),
                None => None,
            };
            let run = block.run + shift;
            if seq.runs.last() != Some(&run) {
                seq.runs.push(run);
            }
            seq.blocks.push(Block {
                run,
                segment: block.segment.unwrap_or(0),
                vertex,
                v_cmd: Vec::new(),
                omega_cmd: Vec::new(),
                v: Vec::new(),
                omega: Vec::new(),
            });
            for (name, values) in &log.labels {
                let vals = block.slice(values);
                let uniform = vals.iter().all(|v| v == &vals[0]);
                let value = if uniform {
                    vals[0].clone()
                } else {
                    "mixed".to_string()
                };
                let entry = seq.labels.entry(name.clone()).or_default();
                match entry.get(&run) {
                    Some(prev) if prev != &value => {
                        entry.insert(run, "mixed".into());
                    }
                    _ => {
                        entry.insert(run, value);
                    }
                }
            }
        }
        log.vertex = None;
        log.labels.clear();
        // One column at a time: copy into the blocks, then free the log's column.
        type Field = fn(&mut Block) -> &mut Vec<f64>;
        let moves: [(Vec<f64>, Field); 4] = [
            (std::mem::take(&mut log.v_cmd), |b| &mut b.v_cmd),
            (std::mem::take(&mut log.omega_cmd), |b| &mut b.omega_cmd),
            (std::mem::take(&mut log.v), |b| &mut b.v),
            (std::mem::take(&mut log.omega), |b| &mut b.omega),
        ];
        drop(log);
        for (column, field) in moves {
            for (b, r) in seq.blocks[first_block..].iter_mut().zip(&ranges) {
                *field(b) = r.slice(&column).to_vec();
            }
        }
        offset = seq.runs.iter().copied().max().unwrap_or(0) + 1;
    }
    if seq.blocks.is_empty() {
        bail!("--dataset: no samples");
    }
    Ok(seq)
}

pub fn run(args: &EvalArgs) -> Result<()> {
    let axis = match args.axis.as_str() {
        "omega" => Axis::Omega,
        "v" => Axis::V,
        a => bail!("--axis: expected omega or v, got '{a}'"),
    };
    for l in &args.learners {
        if !LEARNER_NAMES.contains(&l.as_str()) {
            bail!(
                "--learners: unknown learner '{l}' (expected one of {})",
                LEARNER_NAMES.join(", ")
            );
        }
    }
    if !(args.horizon.is_finite() && args.horizon > 0.0) {
        bail!(
            "--horizon: must be a positive number of seconds, got {}",
            args.horizon
        );
    }
    if args.jobs == 0 {
        bail!("--jobs: must be at least 1");
    }
    fastslow_io::ensure_writable_dir(&args.out).context("--out")?;
    let seq = load(&args.dataset)?;
    let longest_len = seq.blocks.iter().map(Block::len).max().unwrap_or(0);
    let longest = longest_len as f64 * seq.dt;
    let steps_f = (args.horizon / seq.dt).round().max(1.0);
    if steps_f >= longest_len as f64 {
        bail!(
            "--horizon {} s: no prediction window fits, the longest contiguous block (run/segment) lasts {longest:.2} s; give a shorter --horizon",
            args.horizon
        );
    }
    let steps = steps_f as usize;
    let cfg = LearnerConfig::default();
    // Every memory is opened (and checked) before any learner runs.
    let memories: Vec<Option<Memory>> = match &args.experience {
        None => args.learners.iter().map(|_| None).collect(),
        Some(dir) => {
            fastslow_io::ensure_writable_dir(dir)
                .with_context(|| format!("--experience {}", dir.display()))?;
            args.learners
                .iter()
                .map(|l| {
                    let id = format!("eval-{l}-{}", args.axis);
                    let fingerprint = settings_fingerprint(&EvalMemorySettings {
                        command: "eval",
                        learner: l,
                        axis: &args.axis,
                        sample_period_s: seq.dt,
                        config: &cfg,
                    });
                    Memory::open_in(dir.join(&id), &id, l, &fingerprint, None)
                        .map(Some)
                        .context("--experience")
                })
                .collect::<Result<_>>()?
        }
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs)
        .build()?;
    let results: Vec<(String, Vec<RunMetrics>)> = pool.install(|| {
        args.learners
            .par_iter()
            .zip(memories.into_par_iter())
            .map(|(l, memory)| {
                match memory {
                    None => evaluate_sequence(&seq.blocks, l, &cfg, axis, steps, seq.dt)
                        .map_err(anyhow::Error::from),
                    Some(mut m) => {
                        evaluate_remembering(&mut m, &seq.blocks, l, &cfg, axis, steps, seq.dt)
                    }
                }
                .map(|m| (l.clone(), m))
                .with_context(|| format!("learner {l}"))
            })
            .collect::<Result<Vec<_>>>()
    })?;
    if results.iter().all(|(_, m)| m.is_empty()) {
        let (cmd, out) = match axis {
            Axis::Omega => ("omega_cmd", "omega"),
            Axis::V => ("v_cmd", "v"),
        };
        for name in [out, cmd] {
            if let Some((n, first)) = seq.gaps.get(name) {
                bail!(
                    "column `{name}`: {n} missing values (the first at {first}) leave no complete prediction window of {} s on axis `{}`; fill the gaps or evaluate a part of the log without them",
                    args.horizon,
                    args.axis
                );
            }
        }
        bail!(
            "--horizon {} s: no prediction window fits, the longest contiguous block (run/segment) lasts {longest:.2} s; give a shorter --horizon",
            args.horizon
        );
    }
    let table = metrics_table(&results, &seq)?;
    table.write_parquet(args.out.join("table.parquet"))?;
    table.write_csv(args.out.join("table.csv"))?;
    let unit = if axis == Axis::Omega { "rad/s" } else { "m/s" };
    let names: Vec<String> = args
        .dataset
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    let fig = fig4_prediction(
        &args.out,
        "fig4",
        &figure_data(&results, &seq, unit, &names.join(" + "), args.horizon)?,
    )?;
    let summary = summary_markdown(&results, &seq, &table, args, steps, unit);
    fastslow_io::write_atomic(args.out.join("summary.md"), summary.as_bytes())?;
    eprintln!(
        "wrote {} rows to {} (figure {})",
        table.n_rows(),
        args.out.display(),
        fig.png.display()
    );
    print!("{}", aggregate_markdown(&results, &seq, unit));
    Ok(())
}

fn metrics_table(results: &[(String, Vec<RunMetrics>)], seq: &Sequence) -> Result<Table> {
    let rows: Vec<&RunMetrics> = results.iter().flat_map(|(_, m)| m.iter()).collect();
    let f = |g: fn(&RunMetrics) -> f64| rows.iter().map(|r| g(r)).collect::<Vec<f64>>();
    let mut t = Table::new()
        .with_column("run", rows.iter().map(|r| r.run).collect::<Vec<i64>>())?
        .with_column(
            "learner",
            rows.iter()
                .map(|r| r.learner.clone())
                .collect::<Vec<String>>(),
        )?
        .with_column(
            "n_windows",
            rows.iter()
                .map(|r| r.n_windows as i64)
                .collect::<Vec<i64>>(),
        )?
        .with_column("mrmse_median", f(|r| r.mrmse.median))?
        .with_column("mrmse_q25", f(|r| r.mrmse.q25))?
        .with_column("mrmse_q75", f(|r| r.mrmse.q75))?
        .with_column("mrmsz_median", f(|r| r.mrmsz.median))?
        .with_column("mrmsz_q25", f(|r| r.mrmsz.q25))?
        .with_column("mrmsz_q75", f(|r| r.mrmsz.q75))?
        .with_column("mean_accepted_runs", f(|r| r.mean_accepted))?;
    for (name, per_run) in &seq.labels {
        // A label that shares a metric column's name (e.g. a closed-loop log's `learner`) is
        // kept under a prefixed name rather than dropped.
        let name = if t.column(name).is_some() {
            format!("log_{name}")
        } else {
            name.clone()
        };
        let name = &name;
        let col: Vec<String> = rows
            .iter()
            .map(|r| per_run.get(&r.run).cloned().unwrap_or_default())
            .collect();
        t = t.with_column(name, col)?;
    }
    Ok(t)
}

/// The label that groups runs in the summary and the figure bands: `config`, else `terrain`.
fn group_label(seq: &Sequence) -> Option<&BTreeMap<i64, String>> {
    seq.labels
        .get("config")
        .or_else(|| seq.labels.get("terrain"))
}

fn figure_data(
    results: &[(String, Vec<RunMetrics>)],
    seq: &Sequence,
    unit: &str,
    name: &str,
    horizon: f64,
) -> Result<Fig4Data> {
    // The x axis is the run's position in the sequence (1-based), so renumbered or sparse run
    // ids still give one point per run.
    let ordinal: BTreeMap<i64, u32> = seq
        .runs
        .iter()
        .enumerate()
        .map(|(i, r)| (*r, i as u32 + 1))
        .collect();
    let series = |pick: fn(&RunMetrics) -> (f64, f64, f64)| -> Vec<Fig4Series> {
        results
            .iter()
            .map(|(l, m)| Fig4Series {
                learner: l.clone(),
                points: m
                    .iter()
                    .map(|r| {
                        let (a, b, c) = pick(r);
                        RunQuartiles::from((ordinal[&r.run], a, b, c))
                    })
                    .collect(),
            })
            .filter(|s| !s.points.is_empty())
            .collect()
    };
    let spans = match group_label(seq) {
        Some(g) => ConfigSpan::from_sequence(
            &seq.runs
                .iter()
                .map(|r| g.get(r).cloned().unwrap_or_default())
                .collect::<Vec<_>>(),
        ),
        None => Vec::new(),
    };
    Ok(Fig4Data {
        title: format!("Multi-step prediction ({horizon} s) on {name}"),
        rmse: series(|r| (r.mrmse.q25, r.mrmse.median, r.mrmse.q75)),
        rmsz: series(|r| (r.mrmsz.q25, r.mrmsz.median, r.mrmsz.q75)),
        spans,
        rmse_unit: unit.to_string(),
    })
}

/// Per group (config/terrain, or all runs) and learner: the median over runs of the per-run
/// medians, as a Markdown table.
fn aggregate_markdown(results: &[(String, Vec<RunMetrics>)], seq: &Sequence, unit: &str) -> String {
    let group = group_label(seq);
    let mut groups: Vec<String> = Vec::new();
    for r in &seq.runs {
        let g = group
            .and_then(|g| g.get(r))
            .cloned()
            .unwrap_or_else(|| "all runs".into());
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    let mut md = format!(
        "| group | learner | runs | M-RMSE median of runs ({unit}) | M-RMSZ median of runs |\n|---|---|---|---|---|\n"
    );
    for g in &groups {
        for (l, m) in results {
            let sel: Vec<&RunMetrics> = m
                .iter()
                .filter(|r| {
                    group
                        .and_then(|gr| gr.get(&r.run))
                        .map_or(g == "all runs", |v| v == g)
                })
                .collect();
            if sel.is_empty() {
                continue;
            }
            md.push_str(&format!(
                "| {g} | {l} | {} | {} | {} |\n",
                sel.len(),
                fastslow_io::format_number(median(sel.iter().map(|r| r.mrmse.median).collect())),
                fastslow_io::format_number(median(sel.iter().map(|r| r.mrmsz.median).collect())),
            ));
        }
    }
    md
}

fn summary_markdown(
    results: &[(String, Vec<RunMetrics>)],
    seq: &Sequence,
    table: &Table,
    args: &EvalArgs,
    steps: usize,
    unit: &str,
) -> String {
    let files: Vec<String> = args
        .dataset
        .iter()
        .map(|p| format!("`{}`", p.display()))
        .collect();
    let mut md = format!(
        "# Predictive evaluation of learners\n\nData: {} ({} runs, {} blocks, dt = {} s). Axis: `{}`; horizon {} s = {steps} steps. \
         Each run sees only the earlier runs and its own past; no prediction crosses a run or segment boundary.\n\n",
        files.join(" + "),
        seq.runs.len(),
        seq.blocks.len(),
        seq.dt,
        args.axis,
        args.horizon,
    );
    if !seq.missing.is_empty() {
        md.push_str(&format!(
            "Missing values (samples skipped where needed): {}\n\n",
            seq.missing.trim_end_matches("; ")
        ));
    }
    md.push_str("M-RMSE: median over k of the RMS multi-step error; M-RMSZ: the same for the z-score (below 1: the predicted variance is conservative).\n\n");
    md.push_str("![fig4](fig4.png)\n\n([SVG](fig4.svg))\n\n## Per group\n\n");
    md.push_str(&aggregate_markdown(results, seq, unit));
    md.push_str("\n## Per run\n\n");
    md.push_str(&table.to_markdown());
    md
}
