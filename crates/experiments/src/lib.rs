//! Experiments of fastslow: scenario configs, the work-unit harness (sharding, resume, parallel
//! execution, manifests) and the paper's figures.
//!
//! - [`scenario`]: the TOML [`Scenario`] schema, validation and seed derivation.
//! - [`harness`]: work units, `--shard K/N`, resumable parallel execution with [`run_units`].
//! - [`manifest`]: the `manifest.json` written next to every experiment's results.
//! - [`plot`]: Figs. 4-7 as PNG and SVG.
//! - [`predictive`]: the `predictive` scenarios (Fig. 4): simulated runs, learner evaluation.
//! - [`aggregate`]: per-vertex mean ± std over runs, RMS (figure inputs from per-run results).
//! - [`closed_loop`]: closed-loop and timing run records, their summaries and Figs. 5-7 inputs.
//! - [`output`]: an experiment's folder (table, summary, manifest) and merging sharded folders.
//! - [`tables`]: the result tables of each scenario kind.
//! - [`safety`]: the chance-constraint calibration table of `safety` scenarios.
//! - [`atomic`]: atomic file writes (temporary file + rename).
//!
//! # How `fastslow reproduce` uses this crate
//!
//! ```text
//! let scenarios = BUILTIN_NAMES.map(Scenario::builtin)          // or Scenario::load(file)
//!     .map(|s| if quick { s.quick() } else { Ok(s) });
//! for (scenario, units) in shard_plan(&scenarios, shard) {     // --shard K/N (Shard::parse)
//!     let dir = out.join(&scenario.name);
//!     // one unit = one learner's run sequence; resumable, parallel over units (--jobs)
//!     let outcomes = run_units(&units, jobs, &dir, |u| run_unit(scenario, u))?;
//!     // figures from the results: predictive::fig4_data, closed_loop::fig5_data/fig6_data/fig7_data
//!     let fig = plot::fig4_prediction(&dir, "fig4", &data)?;
//!     output::write_experiment(&dir, &table, &[fig], &Manifest::new(scenario, quick, shard), notes)?;
//! }
//! // after a Slurm array (benchmarks/slurm/reproduce.sbatch):
//! let merged = output::merge(&shard_dirs, &out)?;             // then redraw figures per experiment
//! ```
//!
//! Unit results live in `OUT/<name>/units/<unit-id>.json`, so a killed sweep resumes where it
//! stopped and shards can be merged without recomputation.
//!
//! # Examples
//!
//! Run from the repository root with
//! `cargo run --release -p fastslow-experiments --example NAME` (every example of the workspace:
//! `EXAMPLES.md` at the repository root):
//!
//! | example | what it shows |
//! |---|---|
//! | `fig7_follower` | a Fig. 7 style picture of five pure-pursuit traverses (`-- OUT_DIR`) |

pub mod aggregate;
pub mod atomic;
pub mod claims;
pub mod closed_loop;
pub mod drive;
mod error;
pub mod experience;
pub mod faults;
pub mod harness;
pub mod manifest;
pub mod output;
pub mod plot;
pub mod predictive;
pub mod report;
pub mod safety;
pub mod scenario;
pub mod stats;
pub mod sweep;
pub mod tables;

pub use error::{ExperimentError, Result};
pub use harness::{Shard, UnitOutcome, WorkUnit, run_units};
pub use manifest::Manifest;
pub use scenario::{Scenario, UnitSpec};

#[cfg(test)]
mod testutil;
