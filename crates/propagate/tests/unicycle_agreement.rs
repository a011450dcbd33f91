//! Full unicycle (nonlinear in heading, bilinear in weights and states): the EKF and the
//! sigma-point propagator against a 50,000-sample Monte Carlo reference, on a 3 s (30-step)
//! weaving manoeuvre of a Grizzly-like model, with and without the paper's feedback.
//!
//! The figure of merit is the relative Frobenius error of the final position covariance,
//! $\|\Sigma^{xy}_{30} - \Sigma^{xy}_{MC}\|_F / \|\Sigma^{xy}_{MC}\|_F$. The Monte Carlo
//! reference itself is uncertain by about $\sqrt{2/M} \approx 0.6\,\%$ (measured 0.1-0.4 %
//! between two seeds at small heading uncertainty, 1.5-3 % at 0.5 rad where the position
//! distribution is far from Gaussian). Bounds, per uncertainty level, with the measured errors:
//!
//! | weights sd | heading sd | bound | measured EKF / UT |
//! |---|---|---|---|
//! | 5 % | 0.02 rad | 2 % | 0.6-0.7 % |
//! | 10 % | 0.02 rad | 5 % | 1.2-1.9 % |
//! | 20 % | 0.2 rad | 15 % | 3.5-11.4 % |
//!
//! The errors grow with the uncertainty as they must for a linearisation (second-order terms);
//! the 15 % bound at the large level is the brief's 10-20 % band for "small" uncertainty
//! stretched to a deliberately large one.
//!
//! The heading, speed and turn-rate variances are held to twice the position bound at the two
//! small levels (measured at most 7.5 %, the heading variance under feedback, which is small and
//! so relatively sensitive). At the large level with $K = -5$ they are **not** bounded: the
//! nominal closed-loop speed pole is $1 + dt(w^v_1 + w^v_0K_v) = -0.2$ and a 20 % weight
//! uncertainty puts about 0.04 % of the draws past $-1$, where the deviation grows like
//! $|\mathrm{pole}|^k$. Those rare draws dominate the Monte Carlo speed variance (EKF and UT
//! about 94 % below it), a heavy tail no Gaussian propagator can represent; see also
//! `weight_uncertainty.rs`. The test checks that explanation: without the unstable draws the
//! EKF speed variance is back within 15 % of the Monte Carlo one.

mod common;

use common::{grizzly_model, initial_belief, position_rel_error, weaving_commands};
use fastslow_propagate::{
    Ekf, Feedback, Matrix5, MonteCarlo, PropagationInput, Propagator, SigmaPoint, Trajectory,
};

const MC_SAMPLES: usize = 50_000;

struct Errors {
    ekf: f64,
    ut: f64,
}

fn errors(rel_sd: f64, heading_sd: f64, feedback: Feedback) -> Errors {
    let (mean, mut cov) = initial_belief();
    cov[(2, 2)] = heading_sd * heading_sd;
    let commands = weaving_commands();
    let model = grizzly_model(rel_sd, 0.1);
    let input = PropagationInput::new(mean, cov, model, &commands).with_feedback(feedback);
    let mut mc_prop = MonteCarlo::new(MC_SAMPLES, 3).unwrap();
    let mc = mc_prop.trajectory(&input).unwrap();
    let ekf = Ekf::new().trajectory(&input).unwrap();
    let ut = SigmaPoint::default().trajectory(&input).unwrap();
    let r = |t: &Trajectory| position_rel_error(&t.covs()[30], &mc.covs()[30]);
    let e = Errors {
        ekf: r(&ekf),
        ut: r(&ut),
    };
    eprintln!(
        "weights sd {rel_sd}, heading sd {heading_sd}, K {}: EKF {:.2} %, UT {:.2} %",
        feedback.k_v,
        100.0 * e.ekf,
        100.0 * e.ut
    );
    // Heading, speed and turn-rate variances: twice the position bound, up to 10 % weight
    // uncertainty (see the module docs for the large level).
    for i in [2, 3, 4] {
        let m = mc.covs()[30][(i, i)];
        for (name, t) in [("EKF", &ekf), ("UT", &ut)] {
            let signed = (t.covs()[30][(i, i)] - m) / m;
            let rel = signed.abs();
            eprintln!("    {name} var of state {i}: {:+.2} %", 100.0 * signed);
            if rel_sd <= 0.1 {
                assert!(rel <= 2.0 * bound(rel_sd), "{name} var of state {i}: {rel}");
            }
        }
    }
    if rel_sd > 0.1 && feedback.k_v != 0.0 {
        // The heavy tail explained in the module docs: drop the draws whose closed-loop speed
        // pole is unstable and the speed variance agrees with the EKF again.
        let stable: Vec<f64> = mc_prop
            .final_samples()
            .iter()
            .zip(mc_prop.weight_samples())
            .filter(|(_, w)| (1.0_f64 + 0.1 * (w[1] + w[0] * feedback.k_v)).abs() < 1.0)
            .map(|(s, _)| s[3])
            .collect();
        let unstable = MC_SAMPLES - stable.len();
        let n = stable.len() as f64;
        let mean = stable.iter().sum::<f64>() / n;
        let var = stable.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        let rel = (ekf.covs()[30][(3, 3)] - var) / var;
        eprintln!(
            "    {unstable} unstable draws; EKF speed variance vs the stable draws: {:+.2} %",
            100.0 * rel
        );
        assert!((1..=100).contains(&unstable), "{unstable} unstable draws");
        assert!(rel.abs() < 0.15, "{rel}");
    }
    e
}

fn bound(rel_sd: f64) -> f64 {
    if rel_sd <= 0.05 {
        0.02
    } else if rel_sd <= 0.1 {
        0.05
    } else {
        0.15
    }
}

#[test]
fn ekf_and_sigma_point_agree_with_monte_carlo() {
    for (rel_sd, heading_sd) in [(0.05, 0.02), (0.1, 0.02), (0.2, 0.2)] {
        for feedback in [Feedback::NONE, Feedback::PAPER] {
            let e = errors(rel_sd, heading_sd, feedback);
            let b = bound(rel_sd);
            assert!(e.ekf <= b, "EKF {} > {b}", e.ekf);
            assert!(e.ut <= b, "UT {} > {b}", e.ut);
        }
    }
}

/// Without feedback a 0.5 rad heading spread keeps the position distribution curved (a banana,
/// not an ellipse); the sigma points capture part of that the linearisation cannot. Measured:
/// EKF 28 %, sigma-point 12 % off the Monte Carlo position covariance.
#[test]
fn sigma_point_beats_ekf_for_large_heading_uncertainty() {
    let e = errors(0.05, 0.5, Feedback::NONE);
    assert!(e.ut < 0.6 * e.ekf, "UT {} vs EKF {}", e.ut, e.ekf);
}

/// Same input twice through the same Monte Carlo propagator and through a fresh one with the
/// same seed: bit-identical. Another seed: different.
#[test]
fn monte_carlo_is_reproducible_from_its_seed() {
    let (mean, cov) = initial_belief();
    let commands = weaving_commands();
    let input = PropagationInput::new(mean, cov, grizzly_model(0.1, 0.1), &commands)
        .with_feedback(Feedback::PAPER);
    let mut mc = MonteCarlo::new(500, 42).unwrap();
    let a = mc.trajectory(&input).unwrap();
    let b = mc.trajectory(&input).unwrap();
    let c = MonteCarlo::new(500, 42)
        .unwrap()
        .trajectory(&input)
        .unwrap();
    let d = MonteCarlo::new(500, 43)
        .unwrap()
        .trajectory(&input)
        .unwrap();
    assert_eq!(a, b);
    assert_eq!(a, c);
    assert_ne!(a.covs()[30], d.covs()[30]);
}

/// The preallocated trajectory is reused: same buffers, same numbers on every call.
#[test]
fn trajectory_buffers_are_reused_across_calls() {
    let (mean, cov) = initial_belief();
    let commands = weaving_commands();
    let input = PropagationInput::new(mean, cov, grizzly_model(0.1, 0.1), &commands);
    let mut out = Trajectory::new(commands.len());
    let ptr = out.covs().as_ptr();
    let mut props: Vec<Box<dyn Propagator>> = vec![
        Box::new(Ekf::new()),
        Box::new(SigmaPoint::default()),
        Box::new(MonteCarlo::new(100, 1).unwrap()),
    ];
    for p in props.iter_mut() {
        p.propagate(&input, &mut out).unwrap();
        let first: Vec<Matrix5> = out.covs().to_vec();
        p.propagate(&input, &mut out).unwrap();
        assert_eq!(first, out.covs(), "{}", p.name());
        assert_eq!(ptr, out.covs().as_ptr());
    }
}
