//! Named alternatives of long-term learning where the paper's Sec. IV-B.2 leaves a choice open
//! (issue #10, item 4: why `fastslow` tracks worse than `fast` in Figs. 5-6). Every option's
//! default is the reading the learners used before these options existed, so the paper's
//! figures do not change unless a scenario sets one.
//!
//! | Option ([`crate::LearnerConfig`] field) | Default | What it changes |
//! |---|---|---|
//! | `upcoming_scale` | 1 | the upcoming section is $v \ldots v + \lceil s\,u\rceil$ with $u$ the vertices the horizon covers ([`crate::ModelQuery::upcoming`]); $s < 1$ keeps only the near part of the horizon |
//! | `selection_threshold` | `fit-prior` | the model an accepted run must beat in likelihood on $\mathcal D_n^-$: the prior of the fit (the fast model for `fastslow`, which has already been updated with those very points) or `static` |
//! | `past_run_weight` | 1 | a factor $c$ on every accepted run's weight, $l_i \to c\,l_i$: how much the fit trusts past runs against its prior (the live fast model for `fastslow`); 0 turns long-term learning off |
//! | `horizon_models` | `whole` | `per-stage`: one long-term model per horizon stage, from the vertices that stage will visit ([`HorizonModels`]) instead of one from the whole upcoming section |
//! | `stage_window` | 1 | with `per-stage`: the smallest number of vertices in a stage's section |
//!
//! # Which reading is the paper's: one model per horizon, or one per stage?
//! Eq. (1) writes the actuator model over the look-ahead horizon as $\mathbf W_k^T\mathbf x_k$,
//! "the subscript $k$ indicates the time step", and Fig. 2 stores the data "in small sets at each
//! vertex" to predict "the dynamics on the upcoming section": weights that vary along the horizon
//! with where the robot will be. Sec. IV-B.2 only says the fit uses the data "over the upcoming
//! section" and hands one posterior to the MPC per step. `whole` (the default, the learners as
//! they were) is the literal one-posterior reading; `per-stage` is the reading of (1) and Fig. 2,
//! and the one that cannot mix a past run's data from beyond an edge (ice) into the stages still
//! before it (the mechanism behind `fastslow` trailing `fast` in Fig. 5, see the science
//! scenarios' README). Run selection (the binomial test and the run posterior on the recently
//! traversed data) does not depend on the upcoming section, so both readings select the same
//! runs with the same weights; they differ only in which of those runs' statistics each stage's
//! fit (8)-(11) uses.

use fastslow_blr::SuffStats;

use crate::store::Section;
use crate::{LearnError, ModelQuery};

/// Which model a past run must be more likely than to be accepted
/// ([`crate::LearnerConfig::selection_threshold`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SelectionThreshold {
    /// The prior of the long-term fit: the static prior for `longterm`, the fast-adaptation
    /// model for `fastslow` (the paper: "runs that are less likely than the prior").
    #[default]
    FitPrior,
    /// The static prior for every learner: a run is compared against the nominal model, not
    /// against the fast model that has already seen the test points $\mathcal D_n^-$.
    Static,
}

/// How many long-term models one control step hands to the MPC
/// ([`crate::LearnerConfig::horizon_models`]; see the module docs for which reading is the
/// paper's).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HorizonModels {
    /// One model for the whole horizon, fitted on the whole upcoming section
    /// ([`ModelQuery::section`], scaled by `upcoming_scale`).
    #[default]
    Whole,
    /// One model per stage $k$, fitted on the section $[v_k, \max(v_{k+1}, v_k + w))$ of the
    /// vertices $v_k$ the stage is expected to start at ([`crate::StageQuery`]) with
    /// $w$ = `stage_window`; stages with the same section share one fit.
    PerStage,
}

/// The long-term options of one learner, copied out of its [`crate::LearnerConfig`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LongTermVariants {
    /// Fraction of the horizon's vertices in the upcoming section.
    pub upcoming_scale: f64,
    /// The rejection threshold of run selection.
    pub threshold: SelectionThreshold,
    /// Factor on the accepted runs' weights.
    pub past_run_weight: f64,
    /// One model for the horizon, or one per stage.
    pub horizon_models: HorizonModels,
    /// Smallest section of a stage (vertices), with per-stage models.
    pub stage_window: u32,
}

impl Default for LongTermVariants {
    fn default() -> Self {
        Self {
            upcoming_scale: 1.0,
            threshold: SelectionThreshold::FitPrior,
            past_run_weight: 1.0,
            horizon_models: HorizonModels::Whole,
            stage_window: 1,
        }
    }
}

impl LongTermVariants {
    /// The options of `cfg`.
    pub fn of(cfg: &crate::LearnerConfig) -> Self {
        Self {
            upcoming_scale: cfg.upcoming_scale,
            threshold: cfg.selection_threshold,
            past_run_weight: cfg.past_run_weight,
            horizon_models: cfg.horizon_models,
            stage_window: cfg.stage_window,
        }
    }

    /// Checks the ranges of the options' table.
    ///
    /// # Errors
    /// [`LearnError::InvalidConfig`] naming the bad field.
    pub fn check(&self) -> Result<(), LearnError> {
        if !(self.upcoming_scale.is_finite() && (0.0..=10.0).contains(&self.upcoming_scale)) {
            return Err(LearnError::InvalidConfig {
                field: "upcoming_scale",
                reason: format!("must be in [0, 10], got {}", self.upcoming_scale),
            });
        }
        if !(self.past_run_weight.is_finite() && (0.0..=1e3).contains(&self.past_run_weight)) {
            return Err(LearnError::InvalidConfig {
                field: "past_run_weight",
                reason: format!("must be in [0, 1000], got {}", self.past_run_weight),
            });
        }
        if !(1..=1000).contains(&self.stage_window) {
            return Err(LearnError::InvalidConfig {
                field: "stage_window",
                reason: format!("must be in 1..=1000, got {}", self.stage_window),
            });
        }
        Ok(())
    }

    /// The section of each stage for per-stage models: stage $k$ starting at vertex $v_k$
    /// (`stage_vertices[k]`, non-decreasing) gets $[v_k, \max(v_{k+1}, v_k + w))$ with
    /// $w$ = `stage_window` (the last stage: $[v_k, v_k + w)$), written into `out`.
    pub fn stage_sections(&self, stage_vertices: &[u32], out: &mut Vec<(u32, u32)>) {
        out.clear();
        for (k, &v0) in stage_vertices.iter().enumerate() {
            let next = stage_vertices.get(k + 1).copied().unwrap_or(v0);
            out.push((v0, next.max(v0.saturating_add(self.stage_window))));
        }
    }

    /// The upcoming section of `query` under `upcoming_scale` (exactly
    /// [`ModelQuery::section`] at the default 1).
    pub fn section(&self, query: &ModelQuery) -> Section {
        if self.upcoming_scale == 1.0 {
            return query.section();
        }
        let upcoming = (self.upcoming_scale * f64::from(query.upcoming)).ceil() as u32;
        ModelQuery { upcoming, ..*query }.section()
    }

    /// The accepted runs' statistics with `past_run_weight` applied (unchanged at 1).
    pub fn weigh(&self, stats: SuffStats<2>) -> SuffStats<2> {
        if self.past_run_weight == 1.0 {
            stats
        } else {
            stats.scaled(self.past_run_weight)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_identity_and_scale_shortens_the_window() {
        let q = ModelQuery {
            vertex: Some(90),
            upcoming: 24,
        };
        let d = LongTermVariants::default();
        assert_eq!(d.section(&q), Section::Vertices(90, 115));
        let near = LongTermVariants {
            upcoming_scale: 0.25,
            ..d
        };
        assert_eq!(near.section(&q), Section::Vertices(90, 97));
        let mut s = SuffStats::zero();
        s.add_point(&nalgebra::Vector2::new(1.0, 0.5), 0.2, 1.0)
            .unwrap();
        assert_eq!(d.weigh(s), s);
        let half = LongTermVariants {
            past_run_weight: 0.5,
            ..d
        };
        assert!((half.weigh(s).sum_w - 0.5).abs() < 1e-15);
        assert!(
            LongTermVariants {
                upcoming_scale: -1.0,
                ..d
            }
            .check()
            .is_err()
        );
    }
}
