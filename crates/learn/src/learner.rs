//! The [`ActuatorLearner`] trait, its inputs, and the four BLR learners (`static`, `fast`,
//! `longterm`, `fastslow`).
//!
//! Protocol, per run: [`ActuatorLearner::start_run`]; then at every control step $k$ first
//! [`ActuatorLearner::observe`] the newest *complete* sample (the regressor of step $k-1$ and
//! its rate $y_{k-1} = (s_k - s_{k-1})/dt$, known once $s_k$ is measured), then
//! [`ActuatorLearner::model`] for the horizon starting at $k$; finally
//! [`ActuatorLearner::finish_run`], which moves the live run into the experience store. A
//! learner never sees data of step $k$ or later before the model for step $k$ is built.

use fastslow_blr::Nig;
use fastslow_dynamics::{ActuatorModel, RobotModel};
use nalgebra::Vector2;

use crate::gp::Gp;
use crate::selection::{DofCache, LiveWindow, Selection, SelectionParams, WeakPrior, select_runs};
use crate::store::{ExperienceStore, LivePoint, Section};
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
    /// $x^v = [v^{cmd}_k, v_k]$, $y^v = (v_{k+1} - v_k)/dt$ and likewise for $\omega$. An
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

/// A one-actuator predictor for the multi-step evaluation: a linear-Gaussian model (the BLR
/// learners) or a GP evaluated as a GP.
#[derive(Debug, Clone, Copy)]
pub enum Predictor<'a> {
    /// $y = \mathbf w^T\mathbf x + \eta$ with weight covariance and noise variance.
    Linear(ActuatorModel),
    /// A fitted GP.
    Gp(&'a Gp),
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

    /// The run is over: its data become past experience.
    fn finish_run(&mut self);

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
    n0: f64,
    params: SelectionParams,
    variants: crate::LongTermVariants,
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
            n0: cfg.n0,
            params: SelectionParams {
                alpha: cfg.alpha,
                sigma_bound: cfg.sigma_bound,
                min_live_points: cfg.min_live_points,
                min_local_points: cfg.min_local_points,
            },
            variants: crate::LongTermVariants::of(cfg),
        })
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
        let stats = select_runs(
            &self.stores[i],
            &self.live,
            &threshold,
            &self.weak[i],
            self.variants.section(query),
            &self.params,
            &mut self.cache,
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

fn check_sample(s: &ActuatorSample) -> Result<(), LearnError> {
    for (x, y) in [s.v, s.omega].into_iter().flatten() {
        if !(x.iter().all(|v| v.is_finite()) && y.is_finite()) {
            return Err(LearnError::NonFinite {
                what: "live sample",
            });
        }
    }
    Ok(())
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
        self.fast = self.static_prior;
        for s in &mut self.stores {
            s.start_run();
        }
        self.selection = Selection::default();
    }

    fn observe(&mut self, sample: &ActuatorSample) -> Result<(), LearnError> {
        check_sample(sample)?;
        for axis in Axis::BOTH {
            let Some((x, y)) = sample.axis(axis) else {
                continue;
            };
            let i = axis.index();
            if self.kind.fast() {
                // Checked finite above; adapt can then only fail on round-off overflow.
                self.fast[i].adapt(&x, y, self.n0)?;
            }
            if self.kind.longterm() {
                self.stores[i].push(LivePoint {
                    x,
                    y,
                    vertex: sample.vertex,
                })?;
            }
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

    fn finish_run(&mut self) {
        if self.kind.longterm() {
            for s in &mut self.stores {
                s.finish_run();
            }
        }
    }

    fn selection(&self) -> Option<&Selection> {
        self.kind.longterm().then_some(&self.selection)
    }
}
