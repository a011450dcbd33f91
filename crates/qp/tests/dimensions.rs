//! One test per malformed problem: each is an error (never a panic, never a solve), for both
//! backends, and the backend is left untouched.

mod common;

use common::{backends, csc_from_dense};
use fastslow_qp::{CscMatrix, QpError, QpProblem, QpSettings};

/// A valid 2-variable, 2-row problem to break one piece at a time.
fn good() -> QpProblem {
    QpProblem {
        p: csc_from_dense(2, 2, |r, c| [[2.0, 0.5], [0.0, 1.0]][r][c], |r, c| r <= c),
        q: vec![1.0, -1.0],
        a: csc_from_dense(
            2,
            2,
            |r, c| [[1.0, 1.0], [1.0, 0.0]][r][c],
            |r, c| r == 0 || c == 0,
        ),
        l: vec![0.0, f64::NEG_INFINITY],
        u: vec![1.0, 0.5],
    }
}

enum Expect {
    Dimension,
    Data,
}

/// Every backend rejects `problem` with the expected error kind and counts no solve.
fn rejected(problem: QpProblem, expect: Expect, what: &str) {
    for mut b in backends(QpSettings::default()) {
        let err = b.solve(&problem).expect_err(what);
        let ok = match expect {
            Expect::Dimension => matches!(err, QpError::Dimension(_)),
            Expect::Data => matches!(err, QpError::Data(_)),
        };
        assert!(ok, "{}: {what}: wrong error kind: {err}", b.name());
        assert_eq!(b.stats().solves(), 0, "{}: {what}", b.name());
        // Still usable afterwards.
        assert!(b.solve(&good()).unwrap().status.is_usable(), "{}", b.name());
    }
}

#[test]
fn good_problem_is_accepted() {
    good().validate().unwrap();
}

#[test]
fn p_wrong_size() {
    let mut p = good();
    p.p = csc_from_dense(3, 3, |_, _| 1.0, |r, c| r == c);
    rejected(p, Expect::Dimension, "P is 3x3 for n = 2");
}

#[test]
fn p_not_square() {
    let mut p = good();
    p.p = csc_from_dense(2, 3, |_, _| 1.0, |r, c| r == c);
    rejected(p, Expect::Dimension, "P is 2x3");
}

#[test]
fn p_not_upper_triangular() {
    let mut p = good();
    p.p = csc_from_dense(2, 2, |_, _| 1.0, |_, _| true);
    rejected(p, Expect::Dimension, "P has a lower-triangle entry");
}

#[test]
fn p_broken_csc() {
    let mut p = good();
    p.p = CscMatrix {
        nrows: 2,
        ncols: 2,
        colptr: vec![0, 1, 1],
        rowval: vec![0, 1],
        nzval: vec![1.0, 1.0],
    };
    rejected(p, Expect::Dimension, "P colptr does not end at nnz");
}

#[test]
fn a_wrong_columns() {
    let mut p = good();
    p.a = csc_from_dense(2, 3, |_, _| 1.0, |_, _| true);
    rejected(p, Expect::Dimension, "A has 3 columns for n = 2");
}

#[test]
fn l_wrong_length() {
    let mut p = good();
    p.l.push(0.0);
    rejected(p, Expect::Dimension, "l has 3 entries, A 2 rows");
}

#[test]
fn u_wrong_length() {
    let mut p = good();
    p.u.pop();
    rejected(p, Expect::Dimension, "u has 1 entry, A 2 rows");
}

#[test]
fn lower_above_upper() {
    let mut p = good();
    p.l[0] = 2.0;
    rejected(p, Expect::Data, "l > u");
}

#[test]
fn lower_bound_at_plus_infinity() {
    let mut p = good();
    p.l[0] = f64::INFINITY;
    p.u[0] = f64::INFINITY;
    rejected(p, Expect::Data, "l = +inf");
}

#[test]
fn nan_in_q() {
    let mut p = good();
    p.q[1] = f64::NAN;
    rejected(p, Expect::Data, "NaN in q");
}

#[test]
fn nan_in_bounds() {
    let mut p = good();
    p.u[1] = f64::NAN;
    rejected(p, Expect::Data, "NaN in u");
}

#[test]
fn nan_in_a() {
    let mut p = good();
    p.a.nzval[0] = f64::NAN;
    rejected(p, Expect::Dimension, "NaN stored in A");
}
