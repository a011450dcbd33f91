//! `prepare` + `solve_prepared` (only some rows' bounds change after the preparation) gives
//! the solve of the whole problem: bit for bit with OSQP (which prepares: refactorisation and
//! warm start before, bounds after), and through the default with clarabel; it counts one
//! solve; bad rows are errors, not panics. The stage-wise split (`prepare_ocp`,
//! `solve_ocp_prepared`) gives the full stage-wise solve.

mod common;

use common::tight;
use fastslow_qp::synthetic::mpc_like_qp;
use fastslow_qp::{
    ClarabelBackend, OsqpBackend, QpBackend, QpError, QpProblem, QpSolution, QpStats, QpStatus,
};

/// The rows whose bounds change after the preparation: the initial-state equalities.
const ROWS: std::ops::Range<usize> = 0..6;

/// Step `t` of a sequence of problems with the pattern of `mpc_like_qp(10)`: every value of
/// $P$, $q$, $A$ and the bounds moves a little from step to step (as the QPs of successive
/// control steps do), the row kinds stay.
fn problem_at(base: &QpProblem, t: usize) -> QpProblem {
    let mut p = base.clone();
    let s = 0.05 * t as f64;
    for (k, v) in p.p.nzval.iter_mut().enumerate() {
        *v *= 1.0 + 0.1 * (s + k as f64).sin().abs();
    }
    for (i, q) in p.q.iter_mut().enumerate() {
        *q += 0.3 * (s + i as f64).cos();
    }
    for (k, a) in p.a.nzval.iter_mut().enumerate() {
        *a += 0.02 * (s + 0.7 * k as f64).sin();
    }
    for i in 0..p.m() {
        let shift = 0.01 * (s + 1.3 * i as f64).sin();
        if p.l[i] == p.u[i] {
            p.l[i] += shift;
            p.u[i] += shift;
        }
    }
    p
}

/// `problem` as known before the measurement: the bounds of `ROWS` are a prediction, off by a
/// few centimetres (equalities stay equalities).
fn predicted(problem: &QpProblem) -> QpProblem {
    let mut p = problem.clone();
    for i in ROWS {
        assert_eq!(p.l[i], p.u[i], "row {i} is an equality");
        p.l[i] += 0.04;
        p.u[i] += 0.04;
    }
    p
}

fn same(a: &QpSolution, b: &QpSolution, what: &str) {
    assert_eq!(a.status, b.status, "{what}");
    assert_eq!(a.iterations, b.iterations, "{what}");
    assert_eq!(a.x, b.x, "{what}: x");
    assert_eq!(a.y, b.y, "{what}: y");
    assert_eq!(a.objective.to_bits(), b.objective.to_bits(), "{what}");
}

fn sequence(make: impl Fn() -> Box<dyn QpBackend>) {
    let base = mpc_like_qp(10);
    let (mut full, mut split) = (make(), make());
    let name = full.name();
    for t in 0..12 {
        let qp = problem_at(&base, t);
        let a = full.solve(&qp).unwrap();
        split.prepare(&predicted(&qp)).unwrap();
        let b = split.solve_prepared(&qp, ROWS).unwrap();
        assert_eq!(a.status, QpStatus::Solved, "{name} step {t}");
        same(&a, &b, &format!("{name} step {t}"));
        assert_eq!(full.stats(), split.stats(), "{name} step {t}");
    }
    assert_eq!(
        split.stats(),
        QpStats {
            rebuilds: 1,
            updates: 11
        },
        "{name}: one count per solve"
    );
}

/// OSQP prepared: the answers (and iteration counts) are bit for bit those of full solves of
/// the same problems, over a sequence of warm-started in-place updates; the first preparation
/// sets the solver up and counts as the first solve's rebuild.
#[test]
fn osqp_prepared_solves_are_full_solves() {
    sequence(|| Box::new(OsqpBackend::new(tight()).unwrap()));
}

/// A backend without a preparation of its own (clarabel) solves the whole problem in
/// `solve_prepared`: the same answers.
#[test]
fn default_prepared_solve_is_the_full_solve() {
    sequence(|| Box::new(ClarabelBackend::new(tight()).unwrap()));
}

/// The predicted bounds really are replaced: solving the prepared (predicted) problem itself
/// gives another answer.
#[test]
fn osqp_prepared_solve_uses_the_new_rows() {
    let qp = problem_at(&mpc_like_qp(10), 3);
    let mut b = OsqpBackend::new(tight()).unwrap();
    let pred = predicted(&qp);
    b.prepare(&pred).unwrap();
    let x_new = b.solve_prepared(&qp, ROWS).unwrap().x;
    let mut c = OsqpBackend::new(tight()).unwrap();
    let x_pred = c.solve(&pred).unwrap().x;
    let d = x_new
        .iter()
        .zip(&x_pred)
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(d > 1e-3, "prepared answer ignores the new rows ({d:e})");
}

/// Without a pending preparation (none yet, consumed by a solve, or dropped with the warm
/// start) `solve_prepared` solves in full.
#[test]
fn osqp_solve_prepared_without_preparation_solves_in_full() {
    let base = mpc_like_qp(10);
    let (mut a, mut b) = (
        OsqpBackend::new(tight()).unwrap(),
        OsqpBackend::new(tight()).unwrap(),
    );
    let q0 = problem_at(&base, 0);
    same(
        &a.solve(&q0).unwrap(),
        &b.solve_prepared(&q0, ROWS).unwrap(),
        "no preparation",
    );
    let q1 = problem_at(&base, 1);
    b.prepare(&predicted(&q1)).unwrap();
    QpBackend::reset_warm_start(&mut b);
    QpBackend::reset_warm_start(&mut a);
    same(
        &a.solve(&q1).unwrap(),
        &b.solve_prepared(&q1, ROWS).unwrap(),
        "after reset_warm_start",
    );
    assert_eq!(a.stats(), b.stats());
}

/// Bad rows: a lower bound above its upper bound is `QpError::Data`, rows beyond the problem
/// `QpError::Dimension`; the backend then still solves.
#[test]
fn osqp_prepared_bad_rows_are_errors() {
    let qp = problem_at(&mpc_like_qp(10), 2);
    let mut b = OsqpBackend::new(tight()).unwrap();
    b.prepare(&qp).unwrap();
    let mut bad = qp.clone();
    bad.l[2] = bad.u[2] + 1.0;
    assert!(matches!(
        b.solve_prepared(&bad, ROWS),
        Err(QpError::Data(_))
    ));
    b.prepare(&qp).unwrap();
    let m = qp.m();
    assert!(matches!(
        b.solve_prepared(&qp, m - 2..m + 1),
        Err(QpError::Dimension(_))
    ));
    b.prepare(&qp).unwrap();
    assert_eq!(
        b.solve_prepared(&qp, ROWS).unwrap().status,
        QpStatus::Solved
    );
}

/// Step `t` of a sequence of stage-wise problems with the shape of `mpc_like_ocp(10)`: the
/// costs, the dynamics offsets and the initial state move a little from step to step.
fn ocp_at(base: &fastslow_qp::OcpQp, t: usize) -> fastslow_qp::OcpQp {
    let mut ocp = base.clone();
    let s = 0.05 * t as f64;
    for (k, st) in ocp.stages.iter_mut().enumerate() {
        for (i, q) in st.q_vec.iter_mut().enumerate() {
            *q += 0.3 * (s + (k + i) as f64).cos();
        }
        for (i, b) in st.b_vec.iter_mut().enumerate() {
            *b += 0.02 * (10.0 * s + (k + i) as f64).sin();
        }
    }
    ocp
}

/// A riccati backend with the tests' tight tolerances.
fn riccati() -> fastslow_qp::RiccatiBackend {
    fastslow_qp::RiccatiBackend::new(tight()).unwrap()
}

/// Two riccati backends that have both solved `q0` (so that the next solve is warm).
fn warm_riccati_pair(
    q0: &fastslow_qp::OcpQp,
) -> (fastslow_qp::RiccatiBackend, fastslow_qp::RiccatiBackend) {
    let (mut a, mut b) = (riccati(), riccati());
    a.solve_ocp(q0).unwrap();
    b.solve_ocp(q0).unwrap();
    (a, b)
}

/// The stage-wise preparation (`prepare_ocp`, then `solve_ocp_prepared` with only stage 0's
/// `b_vec` changed) gives the full `solve_ocp` of the same problem, bit for bit, on the
/// stage-structured backend, over a warm-started sequence whose first solve is cold (nothing
/// prepared) and whose later ones are prepared (factorised before the measurement).
#[test]
fn riccati_prepared_ocp_solves_are_full_solves() {
    let base = fastslow_qp::synthetic::mpc_like_ocp(10);
    let (mut full, mut split) = (riccati(), riccati());
    for t in 0..12 {
        let ocp = ocp_at(&base, t);
        let mut pred = ocp.clone();
        pred.stages[0].b_vec.iter_mut().for_each(|b| *b += 0.03);
        let a = full.solve_ocp(&ocp).unwrap();
        split.prepare_ocp(&pred).unwrap();
        let b = split.solve_ocp_prepared(&ocp).unwrap();
        assert_eq!(a.status, QpStatus::Solved, "step {t}");
        same(&a, &b, &format!("riccati step {t}"));
        assert_eq!(full.stats(), split.stats(), "step {t}");
    }
}

/// A prepared riccati solve refuses a non-finite or mis-sized `b_vec` of stage 0 (the only
/// data it reads) with an error naming it, and the warm start survives the refusal: the next
/// prepared solve is the one a backend that never saw the bad problem gives.
#[test]
fn riccati_prepared_bad_initial_state_is_an_error() {
    let base = fastslow_qp::synthetic::mpc_like_ocp(10);
    let (mut clean, mut hit) = warm_riccati_pair(&ocp_at(&base, 0));
    let q1 = ocp_at(&base, 1);
    let mut nan = q1.clone();
    nan.stages[0].b_vec[2] = f64::NAN;
    hit.prepare_ocp(&q1).unwrap();
    match hit.solve_ocp_prepared(&nan) {
        Err(QpError::Data(msg)) => assert!(msg.contains("b_vec[2]"), "{msg}"),
        other => panic!("expected a data error, got {other:?}"),
    }
    let mut short = q1.clone();
    short.stages[0].b_vec.pop();
    hit.prepare_ocp(&q1).unwrap();
    assert!(matches!(
        hit.solve_ocp_prepared(&short),
        Err(QpError::Dimension(_))
    ));
    clean.prepare_ocp(&q1).unwrap();
    hit.prepare_ocp(&q1).unwrap();
    same(
        &clean.solve_ocp_prepared(&q1).unwrap(),
        &hit.solve_ocp_prepared(&q1).unwrap(),
        "after the refusals",
    );
}

/// Without a preparation (none yet, or one undone by `reset_warm_start` or a full solve) a
/// prepared riccati solve is the full solve.
#[test]
fn riccati_solve_ocp_prepared_without_preparation_solves_in_full() {
    let base = fastslow_qp::synthetic::mpc_like_ocp(10);
    let (mut a, mut b) = (riccati(), riccati());
    let (q0, q1) = (ocp_at(&base, 0), ocp_at(&base, 1));
    same(
        &a.solve_ocp(&q0).unwrap(),
        &b.solve_ocp_prepared(&q0).unwrap(),
        "never prepared",
    );
    b.prepare_ocp(&q1).unwrap();
    b.reset_warm_start();
    a.reset_warm_start();
    same(
        &a.solve_ocp(&q1).unwrap(),
        &b.solve_ocp_prepared(&q1).unwrap(),
        "after reset_warm_start",
    );
    b.prepare_ocp(&q0).unwrap();
    same(
        &a.solve_ocp(&q0).unwrap(),
        &b.solve_ocp(&q0).unwrap(),
        "full solve",
    );
    same(
        &a.solve_ocp(&q1).unwrap(),
        &b.solve_ocp_prepared(&q1).unwrap(),
        "after a full solve",
    );
}

/// An unused preparation of another shape (same number of variables, one bound fewer) is
/// undone as a solve of that shape would have started: its fresh duals are not taken for the
/// last solve's (a review found the undo restoring the "warm duals" flag of before the
/// preparation, which floored the fresh duals at 1e-6). And a guess set after a preparation
/// replaces it.
#[test]
fn riccati_unused_preparation_of_another_shape_is_undone_as_a_cold_dual_start() {
    let base = fastslow_qp::synthetic::mpc_like_ocp(10);
    let q0 = ocp_at(&base, 0);
    let mut q1 = ocp_at(&base, 1);
    let k = (1..q1.len())
        .find(|&k| q1.stages[k].ubx.iter().any(|v| v.is_finite()))
        .expect("a finite state bound to drop");
    let i = q1.stages[k].ubx.iter().position(|v| v.is_finite()).unwrap();
    q1.stages[k].ubx[i] = f64::INFINITY;
    assert_eq!(q0.nvar(), q1.nvar());
    let (mut plain, mut prepped) = warm_riccati_pair(&q0);
    let want = plain.solve_ocp(&q1).unwrap();
    prepped.prepare_ocp(&q1).unwrap();
    same(
        &want,
        &prepped.solve_ocp(&q1).unwrap(),
        "prepare, then a full solve",
    );
    let (mut plain, mut prepped) = warm_riccati_pair(&q0);
    prepped.prepare_ocp(&q1).unwrap();
    prepped.prepare_ocp(&q1).unwrap();
    same(
        &plain.solve_ocp(&q1).unwrap(),
        &prepped.solve_ocp_prepared(&q1).unwrap(),
        "prepared twice",
    );
    let guess = want.x.clone();
    let (mut plain, mut prepped) = warm_riccati_pair(&q0);
    prepped.prepare_ocp(&q0).unwrap();
    plain.set_initial_guess(&guess);
    prepped.set_initial_guess(&guess);
    same(
        &plain.solve_ocp(&q0).unwrap(),
        &prepped.solve_ocp(&q0).unwrap(),
        "a guess after a preparation",
    );
}
