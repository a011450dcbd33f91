//! The model the controller plans with: one [`RobotModel`] for the whole horizon (the common
//! case) or one per stage ([`HorizonModel::PerStage`]), e.g. a long-term model per stage built
//! from the vertices that stage will visit (`fastslow_learn`'s `horizon_models = "per-stage"`).
//!
//! With per-stage models, stage $k$ (the step from $s_k$ to $s_{k+1}$) is rolled out and
//! linearised with its own mean weights, its command references use its own steady-state gains,
//! and the covariance is propagated with its own weight covariance and noise variance. The
//! weights of the stages are treated as **one draw, fully correlated along the horizon**,
//! $\mathbf w_k = \bar{\mathbf w}_k + L_k\boldsymbol\xi$ (see `fastslow_propagate`'s
//! *Per-stage models*): it reduces to today's single-model propagation when all stages are
//! equal (to round-off, tested) and keeps the state–weight cross-covariance that the single
//! model carries across stages.

use fastslow_dynamics::RobotModel;

/// The actuator model(s) of one control step: see the [module docs](self).
///
/// `&RobotModel` and `&[RobotModel]` convert into it, so [`crate::MpcController::step`] and
/// friends take either.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HorizonModel<'a> {
    /// One model for every stage.
    Single(&'a RobotModel),
    /// One model per stage $k = 0..N-1$ (exactly the horizon's length).
    PerStage(&'a [RobotModel]),
}

impl<'a> From<&'a RobotModel> for HorizonModel<'a> {
    fn from(m: &'a RobotModel) -> Self {
        HorizonModel::Single(m)
    }
}

impl<'a> From<&'a [RobotModel]> for HorizonModel<'a> {
    fn from(m: &'a [RobotModel]) -> Self {
        HorizonModel::PerStage(m)
    }
}

impl<'a> From<&'a Vec<RobotModel>> for HorizonModel<'a> {
    fn from(m: &'a Vec<RobotModel>) -> Self {
        HorizonModel::PerStage(m)
    }
}

impl HorizonModel<'_> {
    /// True for [`HorizonModel::PerStage`].
    pub fn is_per_stage(&self) -> bool {
        matches!(self, HorizonModel::PerStage(_))
    }
}
