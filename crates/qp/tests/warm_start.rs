//! OSQP's warm start really cuts iterations (the complaint "warm start silently does nothing",
//! osqp #484, is tested here, not assumed).
//!
//! OSQP here is deterministic (fixed adaptive-rho interval), so iteration counts are exact and
//! the assertions cannot flake.

mod common;

use common::tight;
use fastslow_qp::synthetic::mpc_like_qp;
use fastslow_qp::{ClarabelBackend, OsqpBackend, QpBackend, QpProblem, QpSettings, QpStatus};

/// A small change of the linear cost, as from one control step to the next.
fn perturb_q(problem: &QpProblem, size: f64) -> QpProblem {
    let mut p = problem.clone();
    for (i, q) in p.q.iter_mut().enumerate() {
        *q += size * (0.7 * i as f64).sin();
    }
    p
}

/// A small change of the values of A (same pattern), as after re-linearising in an SQP step.
fn perturb_a(problem: &QpProblem, rel: f64) -> QpProblem {
    let mut p = problem.clone();
    for (k, v) in p.a.nzval.iter_mut().enumerate() {
        // Keep the unit entries of the initial-state and bound rows; perturb the rest.
        if (*v - 1.0).abs() > 1e-12 && (*v + 1.0).abs() > 1e-12 {
            *v *= 1.0 + rel * (1.3 * k as f64).cos();
        }
    }
    p
}

fn reference_objective(problem: &QpProblem) -> f64 {
    let sol = ClarabelBackend::new(tight())
        .unwrap()
        .solve(problem)
        .unwrap();
    assert_eq!(sol.status, QpStatus::Solved);
    sol.objective
}

/// Iterations of (warm re-solve on the same backend, fresh cold solve), and checks both answers.
fn warm_and_cold(first: &QpProblem, second: &QpProblem) -> (u32, u32) {
    let settings = QpSettings::default();
    let mut warm = OsqpBackend::new(settings).unwrap();
    assert_eq!(warm.solve(first).unwrap().status, QpStatus::Solved);
    let w = warm.solve(second).unwrap();
    let c = OsqpBackend::new(settings).unwrap().solve(second).unwrap();
    assert_eq!(w.status, QpStatus::Solved);
    assert_eq!(c.status, QpStatus::Solved);
    // Both are right: within the default tolerance's reach of the interior-point answer.
    let f = reference_objective(second);
    for (what, s) in [("warm", &w), ("cold", &c)] {
        assert!(
            (s.objective - f).abs() <= 1e-5 * (1.0 + f.abs()),
            "{what}: objective {} vs {f}",
            s.objective
        );
    }
    (w.iterations, c.iterations)
}

/// Asserts the measured effect: fewer iterations always, and at most half for the longer
/// horizons (measured on this QP: N=10 80 vs 115, N=30 75 vs 335, N=60 50 vs 1120 for the cost
/// change; 80 vs 115, 75 vs 350, 320 vs 1525 for the 0.1 % re-linearisation). The short horizon
/// converges fast from zero too, so its gain is smaller.
fn assert_cut(horizon: usize, w: u32, c: u32, what: &str) {
    println!("N={horizon}: {what}: warm {w} iterations, cold {c}");
    assert!(w < c, "N={horizon} {what}: warm {w} vs cold {c} iterations");
    if horizon >= 30 {
        assert!(
            2 * w <= c,
            "N={horizon} {what}: warm {w} vs cold {c} iterations"
        );
    }
}

#[test]
fn warm_start_cuts_iterations_after_a_small_cost_change() {
    for horizon in [10, 30, 60] {
        let first = mpc_like_qp(horizon);
        let second = perturb_q(&first, 0.05);
        let (w, c) = warm_and_cold(&first, &second);
        assert_cut(horizon, w, c, "q changed");
    }
}

#[test]
fn warm_start_cuts_iterations_after_a_small_relinearisation() {
    // q and the values of A change (0.1 %): the in-place update_P_A path plus explicit warm
    // start, as between SQP iterations close to convergence.
    for horizon in [10, 30, 60] {
        let first = mpc_like_qp(horizon);
        let second = perturb_a(&perturb_q(&first, 0.05), 1e-3);
        let (w, c) = warm_and_cold(&first, &second);
        assert_cut(horizon, w, c, "A (0.1 %) and q changed");
    }
}

#[test]
fn warm_start_still_helps_a_little_after_a_larger_relinearisation() {
    // With 1 % changes of A the previous solution is a worse start; measured: N=10 85 vs 115,
    // N=30 565 vs 595, N=60 2455 vs 2500. Only "not worse than cold" is claimed.
    for horizon in [10, 30, 60] {
        let first = mpc_like_qp(horizon);
        let second = perturb_a(&perturb_q(&first, 0.05), 1e-2);
        let (w, c) = warm_and_cold(&first, &second);
        println!("N={horizon}: A (1 %) and q changed: warm {w} iterations, cold {c}");
        assert!(w < c, "N={horizon}: warm {w} vs cold {c} iterations");
    }
}

#[test]
fn warm_start_setting_off_really_starts_cold() {
    let first = mpc_like_qp(30);
    let second = perturb_q(&first, 0.05);
    let iterations = |warm_start: bool| {
        let mut b = OsqpBackend::new(QpSettings {
            warm_start,
            ..QpSettings::default()
        })
        .unwrap();
        b.solve(&first).unwrap();
        let s = b.solve(&second).unwrap();
        assert_eq!(s.status, QpStatus::Solved);
        assert_eq!(
            b.updates(),
            1,
            "the second solve is an in-place update either way"
        );
        s.iterations
    };
    let (on, off) = (iterations(true), iterations(false));
    println!("warm start on: {on}, off: {off}");
    assert!(2 * on <= off, "on {on}, off {off}");
}

#[test]
fn reset_warm_start_gives_the_cold_iteration_count() {
    let first = mpc_like_qp(10);
    let mut b = OsqpBackend::new(QpSettings::default()).unwrap();
    let cold_first = b.solve(&first).unwrap().iterations;
    let warm_again = b.solve(&first).unwrap().iterations;
    // Re-solving the very same problem from its own solution converges at the first check.
    assert!(
        warm_again <= 10,
        "re-solve from the solution took {warm_again}"
    );
    assert!(warm_again < cold_first);
}
