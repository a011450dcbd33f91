//! The [`ActuatorLearner`] trait, its inputs, and the four BLR learners (`static`, `fast`,
//! `longterm`, `fastslow`).
//!
//! Protocol, per run: [`ActuatorLearner::start_run`]; then at every control step $k$ first
//! [`ActuatorLearner::observe`] the newest *complete* sample (the regressor of step $k-1$ and
//! its rate $y_{k-1} = (s_k - s_{k-1})/dt$, known once $s_k$ is measured), then
//! [`ActuatorLearner::model`] for the horizon starting at $k$; finally
//! [`ActuatorLearner::finish_run`], which moves the live run into the experience store. A
//! learner never sees data of step $k$ or later before the model for step $k$ is built.
//! [`ActuatorLearner::discard_run`] instead of `finish_run` drops a run that is known to be bad
//! (a fault, a wrong payload log): it never becomes experience.
//!
//! # Data gate
//! Long-term learning keeps every run for ever, so one gross outlier would bias every later
//! prediction at its vertex. The BLR learners therefore check each live sample of each actuator
//! before it enters fast adaptation or the experience store:
//! 1. **Non-finite** values are refused ([`LearnError::NonFinite`], nothing learnt) and counted.
//! 2. **Gross outliers** (only with `gate_z` $> 0$; default off, the paper's method): the
//!    sample's z-score $z = (y - \mu)/\sigma$ under the current fast-adaptation model's
//!    predictive (for `longterm` and `static`, which do not use one, a fast-adaptation model
//!    kept for the gate alone) is computed *before* the sample updates it. $|z| \le$ `gate_z`:
//!    learnt. $|z| >$ `gate_z`: held back.
//! 3. **A genuine change is learnt.** A sudden change of the dynamics (a payload, ice) makes
//!    *consecutive* samples outliers, whereas a spike or a glitch is isolated. When `gate_run`
//!    consecutive samples are outliers, the held-back ones are learnt (in their order) and so is
//!    every further outlier of the streak: a change is adopted `gate_run` − 1 samples late and
//!    loses no data. A sample back inside the band ends the streak; the held-back outliers of a
//!    streak shorter than `gate_run` are then dropped and counted as rejected (also when the run
//!    ends first).
//!
//! With $z$ Student-t with $\nu = 2a \ge 100$ degrees of freedom, a clean sample is beyond
//! $|z| = 6$ with probability below $10^{-7}$, so the gate practically never drops good data,
//! while a block of wrong data longer than `gate_run` is taken as a change: such a run is
//! what [`ActuatorLearner::discard_run`] is for. Counts: [`ActuatorLearner::gate_stats`].

use fastslow_blr::Nig;
use fastslow_dynamics::{ActuatorModel, RobotModel};
use nalgebra::Vector2;

use crate::gp::Gp;
use crate::selection::{
    DofCache, LiveWindow, RunIndex, Selection, SelectionParams, WeakPrior, select_runs_indexed,
};
use crate::store::{EXPERIENCE_SCHEMA_VERSION, ExperienceStore, LivePoint, Section, StoreExport};
use crate::{LearnError, LearnerConfig};

/// One of the two actuators.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Axis {
    /// Translational: $x^v = [v^{cmd}, v]$, $y = \dot v$.
    V,
    /// Rotational: $x^\omega = [\omega^{cmd}, \omega]$, $y = \dot\omega$.
    Omega,
}

impl Axis {
    /// Both axes, translational first.
    pub const BOTH: [Axis; 2] = [Axis::V, Axis::Omega];

    /// Index 0 (v) or 1 (ω).
    pub fn index(self) -> usize {
        match self {
            Axis::V => 0,
            Axis::Omega => 1,
        }
    }

    /// This axis' model of a [`RobotModel`].
    pub fn of(self, m: &RobotModel) -> ActuatorModel {
        match self {
            Axis::V => m.v,
            Axis::Omega => m.omega,
        }
    }

    /// Lower-case name (`v`, `omega`).
    pub fn name(self) -> &'static str {
        match self {
            Axis::V => "v",
            Axis::Omega => "omega",
        }
    }
}

/// One live sample: per actuator the regressor $\mathbf x$ and the rate $y$, or `None` when a
/// value needed for it is missing (e.g. a log with an empty `v`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorSample {
    /// Path vertex of the sample (of its regressor's time), if known.
    pub vertex: Option<u32>,
    /// $(x^v, y^v)$.
    pub v: Option<(Vector2<f64>, f64)>,
    /// $(x^\omega, y^\omega)$.
    pub omega: Option<(Vector2<f64>, f64)>,
}

impl ActuatorSample {
    /// The sample of step $k$ from the commands and rates at $k$ and the rates at $k+1$:
    /// $x^v = [v^{cmd}\_k, v_k]$, $y^v = (v_{k+1} - v_k)/dt$ and likewise for $\omega$. An
    /// actuator whose inputs include a NaN gets `None`.
    #[allow(clippy::too_many_arguments)]
    pub fn from_measurements(
        vertex: Option<u32>,
        v_cmd: f64,
        v: f64,
        v_next: f64,
        omega_cmd: f64,
        omega: f64,
        omega_next: f64,
        dt: f64,
    ) -> Self {
        let make = |c: f64, s: f64, n: f64| {
            let y = (n - s) / dt;
            (c.is_finite() && s.is_finite() && y.is_finite()).then(|| (Vector2::new(c, s), y))
        };
        Self {
            vertex,
            v: make(v_cmd, v, v_next),
            omega: make(omega_cmd, omega, omega_next),
        }
    }

    /// The sample of one axis.
    pub fn axis(&self, axis: Axis) -> Option<(Vector2<f64>, f64)> {
        match axis {
            Axis::V => self.v,
            Axis::Omega => self.omega,
        }
    }
}

/// Where the horizon is: the current path vertex and how many vertices ahead it covers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ModelQuery {
    /// Current vertex (`None`: no path, all of a past run is candidate experience).
    pub vertex: Option<u32>,
    /// Number of vertices ahead of `vertex` the horizon reaches; the upcoming section is
    /// `vertex ..= vertex + upcoming`.
    pub upcoming: u32,
}

impl ModelQuery {
    /// The upcoming section as a half-open vertex window, or [`Section::Whole`].
    pub fn section(&self) -> Section {
        match self.vertex {
            Some(v) => Section::Vertices(v, v.saturating_add(self.upcoming).saturating_add(1)),
            None => Section::Whole,
        }
    }
}

/// Where each stage of the horizon is expected to be, for per-stage models
/// ([`ActuatorLearner::stage_models`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StageQuery<'a> {
    /// The query of the whole horizon (what [`ActuatorLearner::model`] gets).
    pub whole: ModelQuery,
    /// The vertex each stage $k = 0..N-1$ is expected to start at (e.g. from the previous plan's
    /// progress), non-decreasing; its length is the horizon $N$.
    pub stage_vertices: &'a [u32],
}

/// A one-actuator predictor for the multi-step evaluation: a linear-Gaussian model (the BLR
/// learners) or a GP evaluated as a GP.
#[derive(Debug, Clone, Copy)]
pub enum Predictor<'a> {
    /// $y = \mathbf w^T\mathbf x + \eta$ with weight covariance and noise variance.
    Linear(ActuatorModel),
    /// A fitted GP.
    Gp(&'a Gp),
}

/// What the data gate of one actuator did since the learner was built (see the module docs,
/// *Data gate*). Counts are of samples of that actuator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GateStats {
    /// Samples that entered learning.
    pub accepted: u64,
    /// Samples refused for a NaN or infinite value.
    pub rejected_non_finite: u64,
    /// Outliers dropped (isolated, or a streak shorter than `gate_run`).
    pub rejected_outliers: u64,
    /// Streaks of `gate_run` outliers taken as a change of the dynamics (their samples are in
    /// `accepted`).
    pub changes: u64,
    /// Outliers held back right now (the current streak, shorter than `gate_run`).
    pub held: u64,
    /// Runs dropped by [`ActuatorLearner::discard_run`] (the same for both actuators).
    pub discarded_runs: u64,
}

/// A learner's past experience, both actuators, as plain arrays (for a file format outside this
/// crate; see [`StoreExport`]). Importing it into a fresh learner of the same configuration
/// gives the models an uninterrupted learner would give (tested bit for bit).
#[derive(Debug, Clone, PartialEq)]
pub struct ExperienceExport {
    /// [`EXPERIENCE_SCHEMA_VERSION`] of the writer.
    pub schema_version: u32,
    /// Translational actuator.
    pub v: StoreExport,
    /// Rotational actuator.
    pub omega: StoreExport,
}

/// A learner of the two actuator models; see the module docs for the call protocol.
pub trait ActuatorLearner: Send {
    /// The learner's name (as accepted by [`learner_by_name`]).
    fn name(&self) -> &'static str;

    /// A new run starts (the live data are cleared; `fast` resets to the static prior).
    fn start_run(&mut self);

    /// The newest complete live sample.
    ///
    /// # Errors
    /// [`LearnError::NonFinite`] for NaN or infinite values inside a `Some`; the learner is
    /// unchanged then.
    fn observe(&mut self, sample: &ActuatorSample) -> Result<(), LearnError>;

    /// The model of both actuators for the horizon described by `query`.
    ///
    /// # Errors
    /// Numerical failures of the BLR core or the GP (not expected for accepted data).
    fn model(&mut self, query: &ModelQuery) -> Result<RobotModel, LearnError>;

    /// The model(s) for the horizon of `query`, into `out` (cleared first): either one model for
    /// every stage (`out.len() == 1`), or one per stage (`out.len()` = the number of
    /// `stage_vertices`). By default one model, exactly [`ActuatorLearner::model`] of
    /// `query.whole`; the long-term BLR learners with `horizon_models = "per-stage"` give one per
    /// stage (see [`BlrLearner`]). No allocation once `out` has the capacity.
    ///
    /// # Errors
    /// As [`ActuatorLearner::model`].
    fn stage_models(
        &mut self,
        query: &StageQuery<'_>,
        out: &mut Vec<RobotModel>,
    ) -> Result<(), LearnError> {
        let m = self.model(&query.whole)?;
        out.clear();
        out.push(m);
        Ok(())
    }

    /// The run is over: its data become past experience.
    fn finish_run(&mut self);

    /// The run is over and invalid (e.g. a fault was detected or its data are known to be
    /// wrong): its data are dropped and never become past experience, and the learner is as
    /// after [`ActuatorLearner::start_run`]. By default exactly `start_run` (which clears the
    /// live data of every learner of this crate).
    fn discard_run(&mut self) {
        self.start_run();
    }

    /// The past experience as plain arrays, for learners that keep one (`longterm`,
    /// `fastslow`); `None` otherwise.
    fn export_experience(&self) -> Option<ExperienceExport> {
        None
    }

    /// Replaces the past experience by `e` (validated first: on error nothing changes) and
    /// starts a new live run.
    ///
    /// # Errors
    /// [`LearnError::InvalidExperience`] for a malformed export or another schema version;
    /// [`LearnError::NoExperience`] for a learner without an experience store.
    fn import_experience(&mut self, e: &ExperienceExport) -> Result<(), LearnError> {
        let _ = e;
        Err(LearnError::NoExperience(self.name()))
    }

    /// What the data gate of `axis` did (zeros for learners without a gate).
    fn gate_stats(&self, axis: Axis) -> GateStats {
        let _ = axis;
        GateStats::default()
    }

    /// The run selection behind the latest [`ActuatorLearner::model`] call (long-term learners
    /// only).
    fn selection(&self) -> Option<&Selection> {
        None
    }

    /// The predictor of one actuator for the multi-step evaluation; by default the linear model
    /// of [`ActuatorLearner::model`].
    ///
    /// # Errors
    /// As [`ActuatorLearner::model`].
    fn predictor(&mut self, query: &ModelQuery, axis: Axis) -> Result<Predictor<'_>, LearnError> {
        Ok(Predictor::Linear(axis.of(&self.model(query)?)))
    }
}

/// The names [`learner_by_name`] accepts.
pub const LEARNER_NAMES: [&str; 5] = ["static", "fast", "longterm", "fastslow", "gp"];

/// Builds a learner by name: `static`, `fast`, `longterm`, `fastslow` ([`BlrLearner`]) or `gp`
/// ([`crate::GpLearner`]).
///
/// # Errors
/// [`LearnError::UnknownLearner`], or the config's [`LearnerConfig::check`] error.
pub fn learner_by_name(
    name: &str,
    cfg: &LearnerConfig,
) -> Result<Box<dyn ActuatorLearner>, LearnError> {
    let kind = match name {
        "static" => BlrKind::Static,
        "fast" => BlrKind::Fast,
        "longterm" => BlrKind::LongTerm,
        "fastslow" => BlrKind::FastSlow,
        "gp" => return Ok(Box::new(crate::GpLearner::new(cfg)?)),
        other => return Err(LearnError::UnknownLearner(other.to_string())),
    };
    Ok(Box::new(BlrLearner::new(kind, cfg)?))
}

/// Which of the BLR learners.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BlrKind {
    /// Fixed nominal prior, no learning.
    Static,
    /// Fast adaptation only.
    Fast,
    /// Long-term learning on top of the static prior.
    LongTerm,
    /// Long-term learning on top of the fast-adaptation model (the paper's method).
    FastSlow,
}

impl BlrKind {
    fn fast(self) -> bool {
        matches!(self, BlrKind::Fast | BlrKind::FastSlow)
    }
    fn longterm(self) -> bool {
        matches!(self, BlrKind::LongTerm | BlrKind::FastSlow)
    }
    fn name(self) -> &'static str {
        match self {
            BlrKind::Static => "static",
            BlrKind::Fast => "fast",
            BlrKind::LongTerm => "longterm",
            BlrKind::FastSlow => "fastslow",
        }
    }
}

/// The BLR learners.
///
/// - *Fast adaptation* (Sec. IV-B.1): each live point updates the model recursively with
///   weight 1 and (14)-(15) keep its strength at $N_0$. It starts every run from the static
///   prior (each run is a fresh traverse; the past is the long-term part's job).
/// - *Long-term learning* (Sec. IV-B.2): [`crate::selection`] picks past runs and weights;
///   their statistics over the upcoming section update the prior (the static prior, or the
///   fast model for `fastslow`) by (8)-(11). That posterior is used for the returned model only:
///   it never feeds back into the fast model or the next step.
///
/// The model handed out per actuator: mean $\mathbf w_N$, weight covariance
/// $(b_N/a_N)V_N$ (the Student-t scale of (13)), noise variance $b_N/a_N$ (see
/// [`fastslow_blr::Nig::noise_var`] for why not $b_N/(a_N-1)$).
///
/// **Per-stage models** (`horizon_models = "per-stage"`, [`ActuatorLearner::stage_models`]):
/// run selection runs once per step and actuator (it depends on the recent data only, not on the
/// upcoming section); then each distinct stage section $[v_k, \max(v_{k+1}, v_k + w))$
/// ([`crate::LongTermVariants::stage_sections`]) gets its own fit: the prior updated by
/// $\sum_i l_i S_i^{\text{section}}$ of the accepted runs, in run order as the whole fit sums
/// them. Consecutive stages with the same section share one fit, so the cost is one selection
/// plus (distinct sections) × (accepted runs) O(1) window look-ups and 2×2 posteriors. Nothing is
/// cached across steps: the prior of the fit (the fast model) and the selection change with
/// every live sample.
#[derive(Debug, Clone)]
pub struct BlrLearner {
    kind: BlrKind,
    static_prior: [Nig<2>; 2],
    weak: [WeakPrior; 2],
    fast: [Nig<2>; 2],
    stores: [ExperienceStore; 2],
    live: LiveWindow,
    selection: Selection,
    cache: DofCache,
    index: [RunIndex; 2],
    n0: f64,
    params: SelectionParams,
    gate: [Gate; 2],
    gate_z: f64,
    gate_run: usize,
    /// Fast-adaptation models kept for the gate of learners that do not use one.
    gate_ref: [Nig<2>; 2],
    prior_floor: f64,
    /// Share $\alpha_t$ of the static prior in each fast model (see
    /// [`Nig::adapt_with_floor`]).
    prior_share: [f64; 2],
    variants: crate::LongTermVariants,
    /// Per-stage scratch: the stage sections and one axis' models (kept for their capacity).
    sections: Vec<(u32, u32)>,
    stage_axis: Vec<ActuatorModel>,
}

/// The gate's state and counts of one actuator.
#[derive(Debug, Clone, Default)]
struct Gate {
    stats: GateStats,
    /// Length of the current streak of outliers.
    streak: usize,
    /// The streak's samples while it is shorter than `gate_run`.
    held: Vec<LivePoint>,
}

impl Gate {
    /// The streak ended or the run did: its held-back outliers are dropped.
    fn drop_held(&mut self) {
        self.stats.rejected_outliers += self.held.len() as u64;
        self.stats.held = 0;
        self.held.clear();
        self.streak = 0;
    }
}

impl BlrLearner {
    /// A learner of the given kind.
    ///
    /// # Errors
    /// The config's [`LearnerConfig::check`] error.
    pub fn new(kind: BlrKind, cfg: &LearnerConfig) -> Result<Self, LearnError> {
        cfg.check()?;
        let static_prior = [cfg.prior(Axis::V)?, cfg.prior(Axis::Omega)?];
        let weak_of = |axis| -> Result<WeakPrior, LearnError> {
            let p = cfg.prior_config(axis);
            Ok(WeakPrior::new(Nig::from_strength(
                p.w0,
                p.noise_var,
                cfg.local_prior_strength,
                p.second_moment,
            )?))
        };
        Ok(Self {
            kind,
            static_prior,
            weak: [weak_of(Axis::V)?, weak_of(Axis::Omega)?],
            fast: static_prior,
            stores: [
                ExperienceStore::new(cfg.n_recent),
                ExperienceStore::new(cfg.n_recent),
            ],
            live: LiveWindow::default(),
            selection: Selection::default(),
            cache: DofCache::default(),
            index: [RunIndex::default(), RunIndex::default()],
            n0: cfg.n0,
            params: SelectionParams {
                alpha: cfg.alpha,
                sigma_bound: cfg.sigma_bound,
                min_live_points: cfg.min_live_points,
                min_local_points: cfg.min_local_points,
            },
            gate: [Gate::default(), Gate::default()],
            gate_z: cfg.gate_z,
            gate_run: cfg.gate_run,
            gate_ref: static_prior,
            prior_floor: cfg.prior_floor,
            prior_share: [1.0; 2],
            variants: crate::LongTermVariants::of(cfg),
            sections: Vec::new(),
            stage_axis: Vec::new(),
        })
    }

    /// One accepted sample of actuator `i` into fast adaptation and the store.
    fn learn(&mut self, i: usize, p: LivePoint) -> Result<(), LearnError> {
        if self.kind.fast() {
            // Checked finite before; adapting can then only fail on round-off overflow.
            if self.prior_floor > 0.0 {
                self.prior_share[i] = self.fast[i].adapt_with_floor(
                    &p.x,
                    p.y,
                    self.n0,
                    &self.static_prior[i],
                    self.prior_floor,
                    self.prior_share[i],
                )?;
            } else {
                self.fast[i].adapt(&p.x, p.y, self.n0)?;
            }
        } else if self.gate_z > 0.0 {
            self.gate_ref[i].adapt(&p.x, p.y, self.n0)?;
        }
        if self.kind.longterm() {
            self.stores[i].push(p)?;
        }
        self.gate[i].stats.accepted += 1;
        Ok(())
    }

    /// The gate of actuator `i` (module docs, *Data gate*) and then [`BlrLearner::learn`].
    fn gated(&mut self, i: usize, p: LivePoint) -> Result<(), LearnError> {
        if self.gate_z <= 0.0 {
            return self.learn(i, p);
        }
        let reference = if self.kind.fast() {
            &self.fast[i]
        } else {
            &self.gate_ref[i]
        };
        let t = reference.predictive(&p.x);
        let z = (p.y - t.loc) / t.std_dev();
        // A NaN z (cannot happen for finite data and a proper model) counts as an outlier.
        if z.abs() <= self.gate_z {
            self.gate[i].drop_held();
            return self.learn(i, p);
        }
        let g = &mut self.gate[i];
        g.streak += 1;
        if g.streak < self.gate_run {
            g.held.push(p);
            g.stats.held = g.held.len() as u64;
            return Ok(());
        }
        if g.streak == self.gate_run {
            g.stats.changes += 1;
            g.stats.held = 0;
            let held = std::mem::take(&mut g.held);
            for q in &held {
                self.learn(i, *q)?;
            }
            // Keep the buffer's allocation for the next streak.
            self.gate[i].held = held;
            self.gate[i].held.clear();
        }
        self.learn(i, p)
    }

    /// Clears the live state of a new or discarded run.
    fn reset_live(&mut self) {
        self.fast = self.static_prior;
        self.gate_ref = self.static_prior;
        self.prior_share = [1.0; 2];
        for s in &mut self.stores {
            s.start_run();
        }
        for g in &mut self.gate {
            g.drop_held();
        }
        self.selection = Selection::default();
    }

    /// Which learner this is.
    pub fn kind(&self) -> BlrKind {
        self.kind
    }

    /// The experience store of one actuator.
    pub fn store(&self, axis: Axis) -> &ExperienceStore {
        &self.stores[axis.index()]
    }

    /// The current fast-adaptation model of one actuator (the static prior for learners without
    /// fast adaptation).
    pub fn fast_model(&self, axis: Axis) -> &Nig<2> {
        &self.fast[axis.index()]
    }

    /// The full NIG posterior of one actuator for `query` (what [`ActuatorLearner::model`]
    /// summarises), updating the stored selection of that axis.
    ///
    /// # Errors
    /// As [`ActuatorLearner::model`].
    pub fn posterior(&mut self, query: &ModelQuery, axis: Axis) -> Result<Nig<2>, LearnError> {
        let i = axis.index();
        let base = self.fast[i];
        if !self.kind.longterm() {
            return Ok(base);
        }
        self.live.fill(&self.stores[i]);
        let out = match axis {
            Axis::V => &mut self.selection.v,
            Axis::Omega => &mut self.selection.omega,
        };
        let threshold = match self.variants.threshold {
            crate::SelectionThreshold::FitPrior => base,
            crate::SelectionThreshold::Static => self.static_prior[i],
        };
        let stats = select_runs_indexed(
            &self.stores[i],
            &self.live,
            &threshold,
            &self.weak[i],
            self.variants.section(query),
            &self.params,
            &mut self.cache,
            &mut self.index[i],
            out,
        )?;
        let stats = self.variants.weigh(stats);
        if stats.sum_w > 0.0 {
            Ok(base.posterior(&stats)?)
        } else {
            Ok(base)
        }
    }
}

impl BlrLearner {
    /// The per-stage models of one actuator into `self.stage_axis` (see the type's docs);
    /// `self.sections` holds the stage sections.
    fn stage_posteriors(&mut self, query: &ModelQuery, axis: Axis) -> Result<(), LearnError> {
        let i = axis.index();
        // Selection (and the whole-section fit, unused here) fills this axis' verdicts.
        self.posterior(query, axis)?;
        let base = self.fast[i];
        let sel = match axis {
            Axis::V => &self.selection.v,
            Axis::Omega => &self.selection.omega,
        };
        self.stage_axis.clear();
        let n = self.sections.len();
        let mut k = 0;
        while k < n {
            let (v0, v1) = self.sections[k];
            let mut end = k + 1;
            while end < n && self.sections[end] == (v0, v1) {
                end += 1;
            }
            let mut stats = fastslow_blr::SuffStats::zero();
            for r in sel.accepted() {
                stats += self.stores[i]
                    .section(r.run, Section::Vertices(v0, v1))
                    .scaled(r.weight);
            }
            let stats = self.variants.weigh(stats);
            let post = if stats.sum_w > 0.0 {
                base.posterior(&stats)?
            } else {
                base
            };
            let m = to_model(&post);
            for _ in k..end {
                self.stage_axis.push(m);
            }
            k = end;
        }
        Ok(())
    }
}

/// The actuators (by index) whose part of `s` holds a NaN or infinity.
fn non_finite(s: &ActuatorSample) -> [bool; 2] {
    let bad = |a: Option<(Vector2<f64>, f64)>| {
        a.is_some_and(|(x, y)| !(x.iter().all(|v| v.is_finite()) && y.is_finite()))
    };
    [bad(s.v), bad(s.omega)]
}

fn to_model(n: &Nig<2>) -> ActuatorModel {
    ActuatorModel {
        w: *n.mean(),
        w_cov: n.weight_cov(),
        noise_var: n.noise_var(),
    }
}

impl ActuatorLearner for BlrLearner {
    fn name(&self) -> &'static str {
        self.kind.name()
    }

    fn start_run(&mut self) {
        self.reset_live();
    }

    fn observe(&mut self, sample: &ActuatorSample) -> Result<(), LearnError> {
        let bad = non_finite(sample);
        if bad.iter().any(|&b| b) {
            for (g, b) in self.gate.iter_mut().zip(bad) {
                g.stats.rejected_non_finite += u64::from(b);
            }
            return Err(LearnError::NonFinite {
                what: "live sample",
            });
        }
        for axis in Axis::BOTH {
            let Some((x, y)) = sample.axis(axis) else {
                continue;
            };
            let p = LivePoint {
                x,
                y,
                vertex: sample.vertex,
            };
            self.gated(axis.index(), p)?;
        }
        Ok(())
    }

    fn model(&mut self, query: &ModelQuery) -> Result<RobotModel, LearnError> {
        let v = self.posterior(query, Axis::V)?;
        let omega = self.posterior(query, Axis::Omega)?;
        Ok(RobotModel {
            v: to_model(&v),
            omega: to_model(&omega),
        })
    }

    fn stage_models(
        &mut self,
        query: &StageQuery<'_>,
        out: &mut Vec<RobotModel>,
    ) -> Result<(), LearnError> {
        let per_stage = self.variants.horizon_models == crate::HorizonModels::PerStage
            && self.kind.longterm()
            && query.whole.vertex.is_some()
            && !query.stage_vertices.is_empty();
        if !per_stage {
            let m = self.model(&query.whole)?;
            out.clear();
            out.push(m);
            return Ok(());
        }
        self.variants
            .stage_sections(query.stage_vertices, &mut self.sections);
        out.clear();
        self.stage_posteriors(&query.whole, Axis::V)?;
        out.extend(self.stage_axis.iter().map(|&v| RobotModel { v, omega: v }));
        self.stage_posteriors(&query.whole, Axis::Omega)?;
        for (m, &w) in out.iter_mut().zip(&self.stage_axis) {
            m.omega = w;
        }
        Ok(())
    }

    fn finish_run(&mut self) {
        for g in &mut self.gate {
            g.drop_held();
        }
        if self.kind.longterm() {
            for s in &mut self.stores {
                s.finish_run();
            }
        }
    }

    fn discard_run(&mut self) {
        for g in &mut self.gate {
            g.stats.discarded_runs += 1;
        }
        for s in &mut self.stores {
            s.discard_run();
        }
        self.reset_live();
    }

    fn export_experience(&self) -> Option<ExperienceExport> {
        self.kind.longterm().then(|| ExperienceExport {
            schema_version: EXPERIENCE_SCHEMA_VERSION,
            v: self.stores[0].export(),
            omega: self.stores[1].export(),
        })
    }

    fn import_experience(&mut self, e: &ExperienceExport) -> Result<(), LearnError> {
        if !self.kind.longterm() {
            return Err(LearnError::NoExperience(self.name()));
        }
        let bad = |reason: String| LearnError::InvalidExperience { run: None, reason };
        if e.schema_version != EXPERIENCE_SCHEMA_VERSION {
            return Err(bad(format!(
                "schema version {} (this build reads version {EXPERIENCE_SCHEMA_VERSION})",
                e.schema_version
            )));
        }
        let ids = |s: &StoreExport| s.runs.iter().map(|r| r.id).collect::<Vec<_>>();
        if ids(&e.v) != ids(&e.omega) || e.v.next_id != e.omega.next_id {
            return Err(bad("the two actuators' stores hold different runs".into()));
        }
        // Import into copies, so that a bad second axis leaves the learner unchanged.
        let mut stores = self.stores.clone();
        stores[0].import(&e.v)?;
        stores[1].import(&e.omega)?;
        self.stores = stores;
        self.reset_live();
        Ok(())
    }

    fn gate_stats(&self, axis: Axis) -> GateStats {
        self.gate[axis.index()].stats
    }

    fn selection(&self) -> Option<&Selection> {
        self.kind.longterm().then_some(&self.selection)
    }

    /// Only the asked actuator's posterior: the evaluation scores one actuator, and the other's
    /// run selection would double its cost. The other axis' [`Selection`] is left empty.
    fn predictor(&mut self, query: &ModelQuery, axis: Axis) -> Result<Predictor<'_>, LearnError> {
        let other = match axis {
            Axis::V => &mut self.selection.omega,
            Axis::Omega => &mut self.selection.v,
        };
        *other = Default::default();
        let post = self.posterior(query, axis)?;
        Ok(Predictor::Linear(to_model(&post)))
    }
}
