//! Weighted Bayesian linear regression (BLR) with the Normal-Inverse-Gamma (NIG) conjugate prior,
//! the learning core of fastslow (paper Sec. IV-A and IV-B.1).
//!
//! The model of one actuator is $y = \mathbf w^T \mathbf x + \eta$, $\eta \sim \mathcal N(0,
//! \sigma^2)$, with a weighted likelihood $\prod_i \mathcal N(y_i \mid \mathbf w^T \mathbf x_i,
//! \sigma^2)^{l_i}$, $l_i \in [0, 1]$, and the prior
//! $\mathbf w \mid \sigma^2 \sim \mathcal N(\mathbf w_0, \sigma^2 V_0)$,
//! $\sigma^2 \sim IG(a_0, b_0)$.
//!
//! - [`SuffStats`]: $X^T L X$, $X^T L \mathbf y$, $\mathbf y^T L \mathbf y$, $\mathrm{tr} L$ —
//!   everything the posterior needs; they add, subtract (for prefix sums) and scale.
//! - [`Nig`]: a NIG distribution (prior or posterior). [`Nig::posterior`] is eqs. (8)-(11);
//!   [`Nig::update`] the recursive one-point form; [`Nig::reweight`] eqs. (14)-(15);
//!   [`Nig::adapt`] both (fast adaptation); [`Nig::from_strength`] the prior that counts as
//!   $N_0$ points; [`Nig::log_marginal_likelihood`] the evidence of a weighted dataset.
//! - [`StudentT`]: the posterior predictive of a new output, and the marginal of each weight.
//!
//! The posterior is stored as its precision $\Lambda = V^{-1}$ (what data adds to) together with
//! $V$ obtained by a Cholesky solve, never by an explicit general inverse.
//!
//! # Examples
//!
//! Run from the repository root with
//! `cargo run --release -p fastslow-blr --example NAME` (every example of the workspace:
//! `EXAMPLES.md` at the repository root):
//!
//! | example | what it shows |
//! |---|---|
//! | `blr_getting_started` | a weighted fit (8)-(11) and its Student-t predictive, the recursive update, fast adaptation (14)-(15) |

mod error;
mod nig;
mod special;
mod stats;
mod student_t;

pub use error::BlrError;
pub use nig::Nig;
pub use special::ln_gamma;
pub use stats::SuffStats;
pub use student_t::StudentT;
