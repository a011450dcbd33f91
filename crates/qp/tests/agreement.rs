//! The two backends agree on random feasible strictly convex QPs and on the MPC-shaped QP.
//!
//! Tolerance, stated: with both solvers at $\varepsilon = 10^{-9}$, objectives agree to
//! $10^{-6}(1 + |f|)$ and solutions to $10^{-5}(1 + \|x\|_\infty)$ in the max norm. ADMM (OSQP)
//! stops on residuals, not on the distance to the optimum; with $P \succeq \delta I$,
//! $\delta = 0.5$, a residual of $\varepsilon$ moves $x$ by about $\varepsilon/\delta$ times the
//! conditioning of the active constraints, which these bounds leave room for.

mod common;

use common::{max_abs_diff, max_violation, random_feasible_qp, tight};
use fastslow_qp::{ClarabelBackend, OsqpBackend, QpBackend, QpProblem, QpStatus};
use proptest::prelude::*;

fn agree(problem: &QpProblem) -> Result<(), TestCaseError> {
    let mut c = ClarabelBackend::new(tight()).unwrap();
    let mut o = OsqpBackend::new(tight()).unwrap();
    let sc = c.solve(problem).unwrap();
    let so = o.solve(problem).unwrap();
    prop_assert_eq!(sc.status, QpStatus::Solved);
    prop_assert_eq!(so.status, QpStatus::Solved);
    let f_tol = 1e-6 * (1.0 + sc.objective.abs());
    prop_assert!(
        (sc.objective - so.objective).abs() <= f_tol,
        "objective clarabel {} osqp {}",
        sc.objective,
        so.objective
    );
    let x_scale = 1.0 + sc.x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let dx = max_abs_diff(&sc.x, &so.x);
    prop_assert!(dx <= 1e-5 * x_scale, "max |x_c - x_o| = {dx:e}");
    prop_assert!(max_violation(problem, &sc.x) <= 1e-6);
    prop_assert!(max_violation(problem, &so.x) <= 1e-6);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn backends_agree_on_random_feasible_qps(
        seed in any::<u64>(),
        n in 1usize..10,
        m in 0usize..12,
    ) {
        agree(&random_feasible_qp(seed, n, m, 0.5))?;
    }
}

#[test]
fn backends_agree_on_the_mpc_shaped_qp() {
    for horizon in [10, 30] {
        agree(&fastslow_qp::synthetic::mpc_like_qp(horizon)).unwrap();
    }
}

#[test]
fn duals_agree_on_the_mpc_shaped_qp() {
    // The duals share one sign convention (see QpSolution::y).
    let problem = fastslow_qp::synthetic::mpc_like_qp(10);
    let yc = ClarabelBackend::new(tight())
        .unwrap()
        .solve(&problem)
        .unwrap()
        .y;
    let yo = OsqpBackend::new(tight())
        .unwrap()
        .solve(&problem)
        .unwrap()
        .y;
    let scale = 1.0 + yc.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let dy = max_abs_diff(&yc, &yo);
    assert!(
        dy <= 1e-4 * scale,
        "max |y_c - y_o| = {dy:e}, scale {scale}"
    );
}

#[test]
fn mpc_shaped_qp_has_active_bounds_and_slack() {
    // Guards the claim that the synthetic QP is not trivial: some two-sided (box) rows are at a
    // bound, and some slack is in use (its row sigma >= 0, the only rows with l = 0, u = inf
    // and a single entry, is strictly inactive).
    for horizon in [10, 30, 60] {
        let problem = fastslow_qp::synthetic::mpc_like_qp(horizon);
        let sol = ClarabelBackend::new(tight())
            .unwrap()
            .solve(&problem)
            .unwrap();
        let ax = problem.a.mul_vec(&sol.x);
        let (l, u) = (&problem.l, &problem.u);
        let active_boxes = (0..problem.m())
            .filter(|&i| l[i].is_finite() && u[i].is_finite() && l[i] < u[i])
            .filter(|&i| (ax[i] - l[i]).abs() < 1e-6 || (ax[i] - u[i]).abs() < 1e-6)
            .count();
        let mut row_len = vec![0usize; problem.m()];
        for &r in &problem.a.rowval {
            row_len[r] += 1;
        }
        let used_slacks = (0..problem.m())
            .filter(|&i| l[i] == 0.0 && u[i] == f64::INFINITY && row_len[i] == 1)
            .filter(|&i| ax[i] > 1e-3)
            .count();
        assert!(
            active_boxes >= 3,
            "N={horizon}: {active_boxes} active box rows"
        );
        assert!(used_slacks >= 1, "N={horizon}: no slack in use");
    }
}
