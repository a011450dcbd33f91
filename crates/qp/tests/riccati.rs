//! The Riccati interior-point backend: known answers, agreement with clarabel on random
//! stage-structured QPs, infeasible and unbounded problems, and its trait surface.
//!
//! Agreement, stated: clarabel at $\varepsilon = 10^{-11}$, riccati at $10^{-10}$ (see
//! `very_tight` and `riccati_tight` on why these); objectives agree to
//! $10^{-6}(1 + |f|)$ and solutions to $10^{-6}(1 + \|x\|_\infty)$ in the max norm. The
//! problems are strictly convex ($\delta = 0.5$) with random data, so the solution is unique.
//! An interior-point method's solution is accurate to about (complementarity tolerance) /
//! (smallest active multiplier), so near-degenerate draws (an active row with a multiplier, or
//! an inactive row with a distance to its bound, below $10^{-3}$, measured at clarabel's
//! solution) are rejected rather than the tolerance loosened; the test counts how many pass.

mod common;

use common::{OcpDims, max_abs_diff, max_violation, random_ocp};
use fastslow_qp::{
    ClarabelBackend, OcpQp, OcpStage, QpBackend, QpError, QpSettings, QpStatus, RiccatiBackend,
    backend_by_name,
};
use proptest::prelude::*;

/// $10^{-11}$ for clarabel (the reference). Clarabel's gap tolerance is on the duality gap
/// relative to the objective: at $10^{-10}$ on random_ocp seed 14840946110566154 (23 stages,
/// $f = 72.9$) it stopped with a complementarity of $3 \cdot 10^{-9}$ and a solution
/// $8.5 \cdot 10^{-6}$ from the converged one (at a strict-complementarity margin of
/// $1.1 \cdot 10^{-3}$): most of the $5.6 \cdot 10^{-6}$ disagreement once reported against
/// riccati. At $10^{-11}$ its complementarity is below $3 \cdot 10^{-10}$; at $10^{-12}$ it
/// sometimes ends in `NumericalError` (random_ocp seed 17535882769649800244, 1 stage).
fn very_tight() -> QpSettings {
    QpSettings {
        eps_abs: 1e-11,
        eps_rel: 1e-11,
        max_iter: 200,
        ..QpSettings::default()
    }
}

/// $10^{-10}$ for riccati. A solution's error is about (complementarity) / (strict-complementarity
/// margin): at $10^{-9}$ (complementarity up to $10^{-9}$) and the margin of $10^{-3}$ below
/// that is $10^{-6}$, no margin for a $10^{-6}$ test, and seed 14840946110566154 was
/// $2.9 \cdot 10^{-6}$ off (the other part of the reported disagreement). At $10^{-10}$ it
/// converges cleanly on all but about 1 in 5,000 random draws (swept over 10 proptest seeds ×
/// 500 cases), where the last factorisation breaks down at barrier weights near $10^{15}$ and
/// the solve ends `AlmostSolved` with the solution still within $3 \cdot 10^{-9}$ (random_ocp
/// seed 2879394185490556732, 37 stages); at $10^{-11}$ that happens on a few per cent.
fn riccati_tight() -> QpSettings {
    QpSettings {
        eps_abs: 1e-10,
        eps_rel: 1e-10,
        max_iter: 200,
        ..QpSettings::default()
    }
}

fn agree(ocp: &OcpQp) -> Result<(), TestCaseError> {
    agree_with_margin(ocp, 1e-3)
}

/// As [`agree`], rejecting draws whose strict-complementarity margin is below `margin`.
fn agree_with_margin(ocp: &OcpQp, margin: f64) -> Result<(), TestCaseError> {
    let qp = ocp.to_qp_problem().unwrap();
    let mut c = ClarabelBackend::new(very_tight()).unwrap();
    let mut r = RiccatiBackend::new(riccati_tight()).unwrap();
    let sc = c.solve(&qp).unwrap();
    prop_assert_eq!(sc.status, QpStatus::Solved);
    prop_assume!(common::strict_complementarity_margin(&qp, &sc.x, &sc.y) > margin);
    let sr = r.solve_ocp(ocp).unwrap();
    prop_assert_eq!(
        sr.status,
        QpStatus::Solved,
        "riccati after {} iterations",
        sr.iterations
    );
    let f_tol = 1e-6 * (1.0 + sc.objective.abs());
    prop_assert!(
        (sc.objective - sr.objective).abs() <= f_tol,
        "objective clarabel {} riccati {}",
        sc.objective,
        sr.objective
    );
    let x_scale = 1.0 + sc.x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let dx = max_abs_diff(&sc.x, &sr.x);
    prop_assert!(dx <= 1e-6 * x_scale, "max |x_c - x_r| = {dx:e}");
    prop_assert!(max_violation(&qp, &sr.x) <= 1e-8);
    // Duals in the same (OSQP) convention.
    let y_scale = 1.0 + sc.y.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let dy = max_abs_diff(&sc.y, &sr.y);
    prop_assert!(dy <= 1e-5 * y_scale, "max |y_c - y_r| = {dy:e}");
    Ok(())
}

proptest! {
    // A fixed seed, as every random draw of the project (the proofs crate does the same): CI
    // must not depend on which problems a run happens to draw. The former counterexample of
    // another seed (random_ocp seed 14840946110566154, 23 stages: 5.6e-6 apart) was the two
    // solvers' tolerances, see `very_tight` and `riccati_tight`; it is a regression test below.
    #![proptest_config(ProptestConfig {
        cases: 1000,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x0c0f_fee5_eed5),
        ..ProptestConfig::default()
    })]

    #[test]
    fn riccati_agrees_with_clarabel_on_random_ocps(
        seed in any::<u64>(),
        stages in 1usize..=40,
        nx_max in 1usize..=6,
        nu_max in 1usize..=3,
    ) {
        agree(&random_ocp(seed, OcpDims { stages, nx_max, nu_max }))?;
    }
}

/// Former counterexamples, by `random_ocp` seed and dimensions: the 23-stage problem that
/// disagreed by 5.6e-6 with the former tolerances (its margin is $0.96 \cdot 10^{-3}$ at
/// clarabel's new tolerance, so the proptest would now reject it; here it is checked at a
/// margin of $0.9 \cdot 10^{-3}$), a 25-stage one whose duals were $5 \cdot 10^{-4}$ apart with
/// the former tolerances, and a 2-stage problem on which riccati
/// cycled to `MaxIterations` (μ bouncing by a factor of 3 with the residuals at 1e-11) until
/// the centred fallback step was shortened to make μ fall.
#[test]
fn former_counterexamples_agree() {
    for (seed, stages, nx_max, nu_max) in [
        (14840946110566154, 23, 6, 2),
        (6187464696536515630, 2, 1, 1),
        (17066603327716155280, 25, 6, 1),
    ] {
        let ocp = random_ocp(
            seed,
            OcpDims {
                stages,
                nx_max,
                nu_max,
            },
        );
        agree_with_margin(&ocp, 0.9e-3).unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        let sr = RiccatiBackend::new(riccati_tight())
            .unwrap()
            .solve_ocp(&ocp)
            .unwrap();
        assert!(
            sr.iterations < 30,
            "seed {seed}: {} iterations",
            sr.iterations
        );
    }
}

/// The proptest above rejects near-degenerate draws: most draws are not, so the agreement is
/// tested on nearly all of what the generator makes (98 of these 100).
#[test]
fn most_random_ocps_are_not_near_degenerate() {
    let mut kept = 0;
    let total = 100;
    for seed in 0..total {
        let ocp = random_ocp(
            1000 + seed,
            OcpDims {
                stages: 1 + (seed as usize * 7) % 40,
                nx_max: 1 + (seed as usize) % 6,
                nu_max: 1 + (seed as usize) % 3,
            },
        );
        let qp = ocp.to_qp_problem().unwrap();
        let sc = ClarabelBackend::new(very_tight())
            .unwrap()
            .solve(&qp)
            .unwrap();
        assert_eq!(sc.status, QpStatus::Solved);
        if common::strict_complementarity_margin(&qp, &sc.x, &sc.y) > 1e-3 {
            kept += 1;
        }
    }
    eprintln!("{kept} of {total} random OcpQps have a strict-complementarity margin above 1e-3");
    assert!(kept * 10 >= total * 9, "only {kept} of {total} kept");
}

/// Some of the random problems really have active bounds, general rows and used slack (the
/// agreement above is not only on unconstrained problems).
#[test]
fn random_ocps_have_active_constraints_and_slack() {
    let (mut active, mut slack) = (0, 0);
    for seed in 0..40 {
        let ocp = random_ocp(
            seed,
            OcpDims {
                stages: 10,
                nx_max: 4,
                nu_max: 3,
            },
        );
        let qp = ocp.to_qp_problem().unwrap();
        let sol = RiccatiBackend::new(very_tight())
            .unwrap()
            .solve_ocp(&ocp)
            .unwrap();
        assert_eq!(sol.status, QpStatus::Solved);
        let az = qp.a.mul_vec(&sol.x);
        active += (0..qp.m())
            .filter(|&i| {
                qp.l[i] < qp.u[i]
                    && ((az[i] - qp.l[i]).abs() < 1e-7 || (az[i] - qp.u[i]).abs() < 1e-7)
            })
            .count();
        for k in 0..ocp.len() {
            let o = ocp.var_offsets(k);
            slack += (0..ocp.stages[k].ns())
                .filter(|&j| sol.x[o.s + j] > 1e-4)
                .count();
        }
    }
    assert!(active > 100, "active inequality rows: {active}");
    assert!(slack > 20, "soft rows with slack in use: {slack}");
}

fn one_input(r: f64, rr: f64, lo: f64, hi: f64) -> OcpQp {
    let mut s = OcpStage::new(0, 1, 0, 0, 0);
    s.r_mat = vec![r];
    s.r_vec = vec![rr];
    s.lbu = vec![lo];
    s.ubu = vec![hi];
    OcpQp { stages: vec![s] }
}

#[test]
fn known_answers() {
    let mut b = RiccatiBackend::new(very_tight()).unwrap();
    // min ½u² − u, u ≤ 0.5: u = 0.5, f = −0.375, multiplier 0.5 on the upper bound.
    let sol = b
        .solve_ocp(&one_input(1.0, -1.0, f64::NEG_INFINITY, 0.5))
        .unwrap();
    assert_eq!(sol.status, QpStatus::Solved);
    assert!((sol.x[0] - 0.5).abs() < 1e-9, "{:?}", sol.x);
    assert!((sol.objective + 0.375).abs() < 1e-9);
    assert!((sol.y[0] - 0.5).abs() < 1e-8, "{:?}", sol.y);

    // Two stages: x_1 = u_0, min ½u_0² + ½(x_1 − 1)²: u_0 = 0.5.
    let mut s0 = OcpStage::new(0, 1, 1, 0, 0);
    s0.r_mat = vec![1.0];
    s0.b = vec![1.0];
    let mut s1 = OcpStage::new(1, 0, 0, 0, 0);
    s1.q_mat = vec![1.0];
    s1.q_vec = vec![-1.0];
    let sol = b
        .solve_ocp(&OcpQp {
            stages: vec![s0, s1],
        })
        .unwrap();
    assert_eq!(sol.status, QpStatus::Solved);
    assert!((sol.x[0] - 0.5).abs() < 1e-9 && (sol.x[1] - 0.5).abs() < 1e-9);
    // The dynamics row's multiplier: y = −π_1 with π_1 = ∂/∂x_1 = x_1 − 1 = −0.5.
    assert!((sol.y[0] - 0.5).abs() < 1e-8, "{:?}", sol.y);

    // Soft: min ½u² + 0.5σ + ½σ² with u + σ ≥ 1: u = 0.75, σ = 0.25.
    let mut s = OcpStage::new(0, 1, 0, 0, 1);
    s.r_mat = vec![1.0];
    s.ds = vec![1.0];
    s.ls = vec![1.0];
    s.z_lin = vec![0.5];
    s.z_quad = vec![1.0];
    let sol = b.solve_ocp(&OcpQp { stages: vec![s] }).unwrap();
    assert_eq!(sol.status, QpStatus::Solved);
    assert!(
        (sol.x[0] - 0.75).abs() < 1e-9 && (sol.x[1] - 0.25).abs() < 1e-9,
        "{:?}",
        sol.x
    );
    assert!((sol.objective - (0.28125 + 0.125 + 0.03125)).abs() < 1e-9);

    // An exact penalty: with z^l = 10 above the multiplier, the soft row holds exactly.
    let mut s = OcpStage::new(0, 1, 0, 0, 1);
    s.r_mat = vec![1.0];
    s.ds = vec![1.0];
    s.ls = vec![1.0];
    s.z_lin = vec![10.0];
    let sol = b.solve_ocp(&OcpQp { stages: vec![s] }).unwrap();
    assert_eq!(sol.status, QpStatus::Solved);
    assert!(
        (sol.x[0] - 1.0).abs() < 1e-9 && sol.x[1].abs() < 1e-9,
        "{:?}",
        sol.x
    );
}

/// x_1 = x_0 + u_0 with x_0, u_0 in [0, 1] cannot reach x_1 ≥ 3.
fn infeasible() -> OcpQp {
    let mut s0 = OcpStage::new(1, 1, 1, 0, 0);
    s0.q_mat = vec![1.0];
    s0.r_mat = vec![1.0];
    s0.a = vec![1.0];
    s0.b = vec![1.0];
    s0.lbx = vec![0.0];
    s0.ubx = vec![1.0];
    s0.lbu = vec![0.0];
    s0.ubu = vec![1.0];
    let mut s1 = OcpStage::new(1, 0, 0, 0, 0);
    s1.q_mat = vec![1.0];
    s1.lbx = vec![3.0];
    OcpQp {
        stages: vec![s0, s1],
    }
}

#[test]
fn primal_infeasible_is_detected() {
    for settings in [QpSettings::default(), very_tight()] {
        let ocp = infeasible();
        let sol = RiccatiBackend::new(settings)
            .unwrap()
            .solve_ocp(&ocp)
            .unwrap();
        assert_eq!(
            sol.status,
            QpStatus::PrimalInfeasible,
            "{} iterations",
            sol.iterations
        );
        assert!(sol.x.iter().all(|v| v.is_nan()) && sol.objective == f64::INFINITY);
        let c = ClarabelBackend::new(settings)
            .unwrap()
            .solve(&ocp.to_qp_problem().unwrap())
            .unwrap();
        assert_eq!(c.status, QpStatus::PrimalInfeasible);
    }
    // Infeasible through a general row over a horizon, with the rest of the problem random.
    let mut ocp = random_ocp(
        7,
        OcpDims {
            stages: 12,
            nx_max: 3,
            nu_max: 2,
        },
    );
    let st = &mut ocp.stages[5];
    let (nx, nu) = (st.nx, st.nu);
    *st = {
        let mut s = st.clone();
        s.c.extend(std::iter::repeat_n(0.0, nx));
        s.d.extend((0..nu).map(|i| if i == 0 { 1.0 } else { 0.0 }));
        s.lg.push(5.0);
        s.ug.push(6.0);
        s.lbu[0] = -1.0;
        s.ubu[0] = 1.0;
        s
    };
    let sol = RiccatiBackend::new(QpSettings::default())
        .unwrap()
        .solve_ocp(&ocp)
        .unwrap();
    assert_eq!(
        sol.status,
        QpStatus::PrimalInfeasible,
        "{} iterations",
        sol.iterations
    );
}

#[test]
fn unbounded_is_detected() {
    // min −u, u ≥ 0, no quadratic term.
    let ocp = one_input(0.0, -1.0, 0.0, f64::INFINITY);
    let sol = RiccatiBackend::new(QpSettings::default())
        .unwrap()
        .solve_ocp(&ocp)
        .unwrap();
    assert_eq!(
        sol.status,
        QpStatus::DualInfeasible,
        "{} iterations",
        sol.iterations
    );
    assert_eq!(sol.objective, f64::NEG_INFINITY);
    // Unbounded along a trajectory: x_1 = x_0 + u_0, cost −x_1, u_0 ∈ [0, 1], x_0 free.
    let mut s0 = OcpStage::new(1, 1, 1, 0, 0);
    s0.a = vec![1.0];
    s0.b = vec![1.0];
    s0.r_mat = vec![1.0];
    s0.lbu = vec![0.0];
    s0.ubu = vec![1.0];
    s0.lbx = vec![0.0];
    let mut s1 = OcpStage::new(1, 0, 0, 0, 0);
    s1.q_vec = vec![-1.0];
    let ocp = OcpQp {
        stages: vec![s0, s1],
    };
    let sol = RiccatiBackend::new(QpSettings::default())
        .unwrap()
        .solve_ocp(&ocp)
        .unwrap();
    assert_eq!(
        sol.status,
        QpStatus::DualInfeasible,
        "{} iterations",
        sol.iterations
    );
    let c = ClarabelBackend::new(QpSettings::default())
        .unwrap()
        .solve(&ocp.to_qp_problem().unwrap())
        .unwrap();
    assert_eq!(c.status, QpStatus::DualInfeasible);
}

#[test]
fn max_iterations_is_a_status() {
    let ocp = random_ocp(
        3,
        OcpDims {
            stages: 20,
            nx_max: 4,
            nu_max: 3,
        },
    );
    let sol = RiccatiBackend::new(QpSettings {
        max_iter: 2,
        ..very_tight()
    })
    .unwrap()
    .solve_ocp(&ocp)
    .unwrap();
    assert_eq!(sol.status, QpStatus::MaxIterations);
    assert_eq!(sol.iterations, 2);
    assert!(sol.x.iter().all(|v| v.is_finite()));
}

#[test]
fn trait_surface() {
    let mut b = backend_by_name("riccati", QpSettings::default()).unwrap();
    assert_eq!(b.name(), "riccati");
    let caps = b.capabilities();
    assert!(caps.stage_structured && !caps.sparse && !caps.warm_start);
    let ocp = random_ocp(
        1,
        OcpDims {
            stages: 5,
            nx_max: 3,
            nu_max: 2,
        },
    );
    // A generic sparse problem is refused, the OcpQp is solved.
    let e = b.solve(&ocp.to_qp_problem().unwrap()).unwrap_err();
    assert!(matches!(e, QpError::Unsupported { .. }), "{e}");
    assert!(b.solve_ocp(&ocp).unwrap().status.is_usable());
    assert!(b.solve_ocp(&ocp).unwrap().status.is_usable());
    assert_eq!(b.stats().rebuilds, 1);
    assert_eq!(b.stats().updates, 1);
    // The sparse backends solve the OcpQp through the default conversion.
    for name in ["clarabel", "osqp"] {
        let mut s = backend_by_name(name, QpSettings::default()).unwrap();
        assert!(s.capabilities().sparse && !s.capabilities().stage_structured);
        assert!(s.solve_ocp(&ocp).unwrap().status.is_usable());
    }
    assert!(
        backend_by_name("osqp", QpSettings::default())
            .unwrap()
            .capabilities()
            .warm_start
    );
    assert!(
        !backend_by_name("clarabel", QpSettings::default())
            .unwrap()
            .capabilities()
            .warm_start
    );
    // Bad problems are errors, not statuses.
    let mut bad = ocp.clone();
    bad.stages[0].r_vec.push(0.0);
    assert!(b.solve_ocp(&bad).is_err());
}

/// A good primal guess (the solution of a nearby problem) saves iterations; it never changes
/// the answer.
#[test]
fn initial_guess_keeps_the_answer() {
    let ocp = random_ocp(
        11,
        OcpDims {
            stages: 30,
            nx_max: 4,
            nu_max: 3,
        },
    );
    let mut b = RiccatiBackend::new(very_tight()).unwrap();
    let cold = b.solve_ocp(&ocp).unwrap();
    b.set_initial_guess(&cold.x);
    let warm = b.solve_ocp(&ocp).unwrap();
    assert_eq!(warm.status, QpStatus::Solved);
    eprintln!(
        "iterations cold {}, from the solution {}",
        cold.iterations, warm.iterations
    );
    assert!(max_abs_diff(&cold.x, &warm.x) < 1e-7);
}

/// The synthetic MPC-shaped QP in stage-wise form has the optimum of its sparse original (the
/// fixed $x_0$ eliminated), for riccati and clarabel alike.
#[test]
fn mpc_like_ocp_is_mpc_like_qp() {
    for horizon in [10, 30] {
        let sparse = fastslow_qp::synthetic::mpc_like_qp(horizon);
        let ocp = fastslow_qp::synthetic::mpc_like_ocp(horizon);
        let reference = ClarabelBackend::new(very_tight())
            .unwrap()
            .solve(&sparse)
            .unwrap();
        let r = RiccatiBackend::new(riccati_tight())
            .unwrap()
            .solve_ocp(&ocp)
            .unwrap();
        assert_eq!(r.status, QpStatus::Solved);
        // mpc_like_qp orders x_k, σ_k, u_k; the OcpQp x_k, u_k, σ_k, and has no x_0.
        let mut worst: f64 = 0.0;
        for k in 0..=horizon {
            let o = ocp.var_offsets(k);
            // Sparse layout: x_0 (6), u_0 (3), then per stage k ≥ 1: x_k (6), σ_k, u_k (3).
            let start = if k == 0 { 0 } else { 6 + 3 + (k - 1) * 10 };
            if k >= 1 {
                for j in 0..6 {
                    worst = worst.max((r.x[o.x + j] - reference.x[start + j]).abs());
                }
                worst = worst.max((r.x[o.s] - reference.x[start + 6]).abs());
            }
            if k < horizon {
                let su = if k == 0 { 6 } else { start + 7 };
                for j in 0..3 {
                    worst = worst.max((r.x[o.u + j] - reference.x[su + j]).abs());
                }
            }
        }
        assert!(
            worst < 1e-6,
            "horizon {horizon}: largest difference {worst:e}"
        );
        // x_0 carries no cost there: the objectives are the same number.
        let df = (r.objective - reference.objective).abs();
        assert!(df < 1e-6 * (1.0 + reference.objective.abs()), "{df:e}");
    }
}

/// The warm start and the centring target at work (see the backend's module docs, "Warm start"
/// and "Centring target and step"): solved again, an unchanged problem is returned after 0
/// iterations (the warm start already meets the tolerances); a neighbour (the linear cost
/// moved, as between control steps) is solved with one full Newton step. Both answers agree
/// with a cold solve at `riccati_tight` to 1e-6 relative. (Before the floor on the products
/// and the target, each of these warm solves took 2 iterations.)
#[test]
fn warm_solves_of_neighbours_take_one_full_step() {
    let a = fastslow_qp::synthetic::mpc_like_ocp(30);
    let mut b = a.clone();
    for st in &mut b.stages {
        for (i, q) in st.q_vec.iter_mut().enumerate() {
            *q += 0.05 * (0.7 * i as f64).sin();
        }
    }
    let reference = |ocp: &OcpQp| {
        let r = RiccatiBackend::new(riccati_tight())
            .unwrap()
            .solve_ocp(ocp)
            .unwrap();
        assert_eq!(r.status, QpStatus::Solved);
        r
    };
    let (ref_a, ref_b) = (reference(&a), reference(&b));
    let mut backend = RiccatiBackend::new(QpSettings::default()).unwrap();
    let first = backend.solve_ocp(&a).unwrap();
    assert_eq!(first.status, QpStatus::Solved);
    let again = backend.solve_ocp(&a).unwrap();
    assert_eq!(again.status, QpStatus::Solved);
    assert_eq!(again.iterations, 0, "an unchanged problem, warm");
    assert_eq!(again.x, first.x);
    let mut counts = Vec::new();
    for k in 0..6 {
        let (ocp, reference) = if k % 2 == 0 {
            (&b, &ref_b)
        } else {
            (&a, &ref_a)
        };
        let sol = backend.solve_ocp(ocp).unwrap();
        assert_eq!(sol.status, QpStatus::Solved);
        counts.push(sol.iterations);
        let scale = 1.0 + reference.x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let dx = max_abs_diff(&sol.x, &reference.x);
        assert!(dx <= 1e-6 * scale, "solve {k}: max |x - x_ref| = {dx:e}");
        let df = (sol.objective - reference.objective).abs();
        assert!(
            df <= 1e-6 * (1.0 + reference.objective.abs()),
            "solve {k}: {df:e}"
        );
    }
    eprintln!("warm iterations between the neighbours: {counts:?}");
    assert!(counts.iter().all(|&c| c == 1), "{counts:?}");
}

/// Interior-point iterations over 400 random problems (2 to 26 stages), each solved cold and
/// then warm three times, alternating with a neighbour (a changed linear cost), at the default
/// and at tight tolerances; prints the totals. A measurement, not a check (`--ignored`): it
/// compares rules of the method, e.g. the fraction to the boundary (module docs, "Centring
/// target and step").
#[test]
#[ignore = "a measurement: cargo test --release -p fastslow-qp --test riccati iteration_totals -- --ignored --nocapture"]
fn iteration_totals_over_random_problems() {
    let mut totals = [0u32; 4];
    for seed in 0..400u64 {
        let dims = OcpDims {
            stages: 2 + (seed % 25) as usize,
            nx_max: 6,
            nu_max: 3,
        };
        let a = random_ocp(seed * 7919 + 1, dims);
        let mut b = a.clone();
        for st in &mut b.stages {
            for (i, q) in st.q_vec.iter_mut().enumerate() {
                *q += 0.05 * (0.7 * i as f64 + seed as f64).sin();
            }
        }
        for (j, settings) in [QpSettings::default(), riccati_tight()]
            .into_iter()
            .enumerate()
        {
            let mut backend = RiccatiBackend::new(settings).unwrap();
            let cold = backend.solve_ocp(&a).unwrap();
            assert_eq!(cold.status, QpStatus::Solved, "seed {seed}");
            totals[2 * j] += cold.iterations;
            for p in [&b, &a, &b] {
                let warm = backend.solve_ocp(p).unwrap();
                assert_eq!(warm.status, QpStatus::Solved, "seed {seed}");
                totals[2 * j + 1] += warm.iterations;
            }
        }
    }
    eprintln!(
        "iterations, default tolerances: cold {} warm {}; tight: cold {} warm {}",
        totals[0], totals[1], totals[2], totals[3]
    );
}
