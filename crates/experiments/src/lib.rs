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
//! - [`atomic`]: atomic file writes (temporary file + rename).

pub mod aggregate;
pub mod atomic;
pub mod closed_loop;
mod error;
pub mod harness;
pub mod manifest;
pub mod plot;
pub mod predictive;
pub mod scenario;

pub use error::{ExperimentError, Result};
pub use harness::{Shard, UnitOutcome, WorkUnit, run_units};
pub use manifest::Manifest;
pub use scenario::{Scenario, UnitSpec};

#[cfg(test)]
mod testutil;
