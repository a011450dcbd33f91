//! Actuator learners of fastslow (paper Sec. IV-B): fast adaptation, long-term learning from
//! past runs with run selection, their combination, and the GP baseline of Fig. 4 — all behind
//! [`ActuatorLearner`] and selectable by name ([`learner_by_name`]) — plus the multi-step
//! predictive evaluation of Fig. 4 ([`eval`]).
//!
//! | name | learner |
//! |---|---|
//! | `static` | the fixed nominal prior, no learning |
//! | `fast` | recursive update with the newest live point, then (14)-(15) |
//! | `longterm` | run selection + weighted fit on the upcoming section, on the static prior |
//! | `fastslow` | the same on the fast-adaptation model as prior (the paper's method) |
//! | `gp` | exact GP on the previous run's data over the upcoming section |
//!
//! Decisions (details in each module):
//! - **Model handed to the controller**: mean $\mathbf w_N$, weight covariance
//!   $(b_N/a_N)V_N$, noise variance $b_N/a_N$ (the Student-t scale of (13); with $a \ge 50$ it is
//!   within 2 % of the posterior mean $b_N/(a_N-1)$).
//! - **Fast adaptation** restarts every run from the static prior.
//! - **Local models of run selection** are fitted on a weak prior: the static prior's mean and
//!   noise variance with a strength of 2 points ([`LearnerConfig::local_prior_strength`]), so
//!   they are essentially each run's own fit; runs with fewer than 10 points in the recent
//!   section are no candidates, and selection waits for 10 live points.
//! - **Binomial test**: $p$ is the local model's own Student-t probability beyond ±2 standard
//!   deviations; reject when $P(K \ge k) < \alpha = 0.05$.
//! - **Upcoming section** = vertices `vertex ..= vertex + upcoming` of [`ModelQuery`]; without
//!   vertices, whole runs. Option `horizon_models = "per-stage"`: one model per horizon stage
//!   from the vertices that stage visits ([`StageQuery`], [`ActuatorLearner::stage_models`]).
//! - **GP**: nominal linear mean plus an SE-ARD GP with fixed hyperparameters
//!   ([`GpHyper`]), previous run only, at most 300 points; linearised for the controller.
//!   Options (defaults are the paper's): ML-II hyperparameters ([`GpFit`]) and a zero or
//!   fitted linear mean ([`GpMean`]); its uncertainty reaches the controller as white noise
//!   or, like BLR's, as weight covariance ([`GpUncertainty`]).
//! - **Evaluation**: EKF on $[y; \mathbf w]$ for the BLR learners (weight uncertainty included),
//!   mean through the GP with first-order variance for the GP ([`eval`]).
//!
//! Modules: [`config`] (parameters and their table), [`learner`] (trait, samples, BLR
//! learners), [`store`] (per-(run, vertex) statistics with prefix sums), [`selection`]
//! (binomial test, run posterior (16)-(17), weights), [`gp`], [`eval`], [`variants`]
//! (named alternatives of long-term learning).
//!
//! # Examples
//!
//! Run from the repository root with
//! `cargo run --release -p fastslow-learn --example NAME` (every example of the workspace:
//! `EXAMPLES.md` at the repository root):
//!
//! | example | what it shows |
//! |---|---|
//! | `learner_getting_started` | learners observe two simulated runs and give the model of the section ahead |

pub mod config;
mod error;
pub mod eval;
pub mod gp;
pub mod learner;
pub mod selection;
mod special;
pub mod store;
pub mod variants;

pub use config::{GpFit, GpHyper, GpMean, GpUncertainty, LearnerConfig, PriorConfig};
pub use error::LearnError;
pub use eval::{Block, Quantiles, RunMetrics, evaluate_sequence, evaluate_with};
pub use gp::{Gp, GpFitCounts, GpLearner};
pub use learner::{
    ActuatorLearner, ActuatorSample, Axis, BlrKind, BlrLearner, ExperienceExport, GateStats,
    LEARNER_NAMES, ModelQuery, Predictor, StageQuery, learner_by_name,
};
pub use selection::{AxisSelection, DofCache, RunIndex, RunVerdict, Selection, Verdict, WeakPrior};
pub use special::{binomial_upper_tail, student_t_two_sided_tail, tail_beyond_k_sigma};
pub use store::{
    EXPERIENCE_SCHEMA_VERSION, ExperienceStore, LivePoint, MAX_RUN_SPAN, RunExport, STATS_FIELDS,
    Section, StoreExport,
};
pub use variants::{HorizonModels, LongTermVariants, SelectionThreshold};
