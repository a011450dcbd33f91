//! The tube: the ancillary feedback (32) bounds the predicted contouring uncertainty, and more
//! model uncertainty means more tightening.

mod common;

use fastslow_dynamics::State;
use fastslow_mpc::{MpcConfig, MpcController, TubeGains};
use fastslow_sim::Course;
use nalgebra::Matrix2;

fn sigma_max(tube: TubeGains, w_var: f64) -> (f64, f64) {
    let mut model = common::static_model();
    model.v.w_cov = Matrix2::from_diagonal(&nalgebra::Vector2::new(w_var, w_var));
    model.omega.w_cov = model.v.w_cov;
    let cfg = MpcConfig {
        tube,
        ..MpcConfig::default()
    };
    let mut mpc = MpcController::new(cfg, Course::circle().path().clone()).unwrap();
    let mut out = mpc
        .step(&State::new(0.0, 0.0, 0.0, 2.0, 0.3), &model)
        .unwrap();
    for _ in 0..5 {
        out = mpc
            .step(&State::new(0.0, 0.0, 0.0, 2.0, 0.3), &model)
            .unwrap();
    }
    assert!(out.status.is_usable());
    (out.sigma_ec_max, out.sigma_ec)
}

#[test]
fn feedback_shrinks_and_uncertainty_grows_the_tube() {
    let paper = TubeGains::default();
    let open = TubeGains {
        k_v: 0.0,
        k_theta: 0.0,
    };
    let (with_fb, _) = sigma_max(paper, 1e-3);
    let (without_fb, _) = sigma_max(open, 1e-3);
    eprintln!(
        "sigma_ec over the horizon: with feedback {with_fb:.4} m, open loop {without_fb:.4} m"
    );
    assert!(with_fb < 0.5 * without_fb, "{with_fb} vs {without_fb}");
    let (more, _) = sigma_max(paper, 1e-2);
    assert!(more > with_fb, "{more} vs {with_fb}");
}
