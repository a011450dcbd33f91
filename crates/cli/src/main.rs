//! `fastslow`: reproduce the paper's experiments, run scenarios, evaluate learners on logs, fit
//! a weighted BLR model, simulate the Grizzly, and merge sharded results.
//!
//! Every failure is one clear line on stderr naming the file, column or flag, and a non-zero
//! exit status.

mod eval;
mod fit;
mod reproduce;
mod simulate;

use clap::{Parser, Subcommand};

/// Safe predictive learning control: "Learn Fast, Forget Slow" reproduced and benchmarked.
#[derive(Parser, Debug)]
#[command(name = "fastslow", version, about, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Fit one weighted Bayesian linear regression model (eqs. 8-11) and print its posterior as JSON.
    Fit(fit::FitArgs),
    /// Evaluate learners' multi-step predictions (M-RMSE, M-RMSZ; paper Fig. 4) on a log.
    Eval(eval::EvalArgs),
    /// Reproduce the paper's experiments (fig4, fig5, fig6, fig7, timing, all) on the simulated Grizzly.
    Reproduce(reproduce::ReproduceArgs),
    /// Run a scenario file (closed loop, predictive or timing) and write its results.
    Run(reproduce::RunArgs),
    /// Merge the result folders of a sharded sweep into the same tables and figures.
    Merge(reproduce::MergeArgs),
    /// Recompute the tables, claims and figures of a results folder without rerunning anything.
    Report(reproduce::ReportArgs),
    /// Drive the simulated Grizzly with the baseline follower and write a log (CSV or Parquet).
    Simulate(simulate::SimulateArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Fit(args) => fit::run(&args),
        Command::Eval(args) => eval::run(&args),
        Command::Reproduce(args) => reproduce::reproduce(&args),
        Command::Run(args) => reproduce::run(&args),
        Command::Merge(args) => reproduce::merge(&args),
        Command::Report(args) => reproduce::report_dir(&args),
        Command::Simulate(args) => simulate::run(&args),
    };
    if let Err(e) = result {
        // `{:#}` prints the whole context chain on one line.
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
