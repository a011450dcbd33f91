//! Small QPs whose answers are known by hand, infeasible and unbounded QPs.

mod common;

use common::{backends, csc_from_dense, max_abs_diff, tight};
use fastslow_qp::{QpProblem, QpSettings, QpStatus, backend_by_name, objective_value};

/// $\min (z_1-1)^2 + (z_2-2)^2 + z_3^2$ (constant dropped) s.t. $z_1 + z_2 \le 2$, $z_1 \ge 0$,
/// $z_3 = 0.25$, and a free row $-\infty \le z_1 - z_2 \le \infty$.
///
/// By hand: the unconstrained optimum $(1, 2)$ violates $z_1 + z_2 \le 2$; projecting onto
/// $z_1 + z_2 = 2$ gives $(0.5, 1.5)$ (with $z_1 \ge 0$ inactive), and $z_3 = 0.25$.
/// Objective $\tfrac12 (2 \cdot 0.25 + 2 \cdot 2.25 + 2 \cdot 0.0625) - 2 \cdot 0.5 - 4 \cdot 1.5
/// = -4.4375$. Duals from $P z + q + A^T y = 0$: $y_1 = 1$ (upper bound active, positive),
/// $y_2 = 0$, $y_3 = -0.5$, $y_4 = 0$.
fn hand_qp() -> QpProblem {
    let p = csc_from_dense(3, 3, |_, _| 2.0, |r, c| r == c);
    let a_rows = [
        [1.0, 1.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, -1.0, 0.0],
    ];
    let a = csc_from_dense(4, 3, |r, c| a_rows[r][c], |r, c| a_rows[r][c] != 0.0);
    QpProblem {
        p,
        q: vec![-2.0, -4.0, 0.0],
        a,
        l: vec![f64::NEG_INFINITY, 0.0, 0.25, f64::NEG_INFINITY],
        u: vec![2.0, f64::INFINITY, 0.25, f64::INFINITY],
    }
}

#[test]
fn hand_solved_qp_both_backends() {
    let problem = hand_qp();
    for mut b in backends(tight()) {
        let sol = b.solve(&problem).unwrap();
        assert_eq!(sol.status, QpStatus::Solved, "{}", b.name());
        assert!(
            max_abs_diff(&sol.x, &[0.5, 1.5, 0.25]) < 1e-7,
            "{}: x = {:?}",
            b.name(),
            sol.x
        );
        assert!(
            (sol.objective + 4.4375).abs() < 1e-7,
            "{}: objective {}",
            b.name(),
            sol.objective
        );
        assert!(
            max_abs_diff(&sol.y, &[1.0, 0.0, -0.5, 0.0]) < 1e-6,
            "{}: y = {:?}",
            b.name(),
            sol.y
        );
        assert!(sol.iterations > 0);
    }
}

#[test]
fn objective_counts_off_diagonal_upper_entries_twice() {
    // P = [[2, 1], [1, 4]] stored as its upper triangle; z = (1, -2): z^T P z = 2 - 4 + 16 = 14.
    let p = csc_from_dense(2, 2, |r, c| [[2.0, 1.0], [0.0, 4.0]][r][c], |r, c| r <= c);
    let f = objective_value(&p, &[1.0, 1.0], &[1.0, -2.0]);
    assert!((f - (7.0 - 1.0)).abs() < 1e-12, "{f}");
}

#[test]
fn infeasible_qp_is_primal_infeasible_for_both() {
    // z_1 >= 1 and z_1 + z_2 <= 0 and z_2 >= 0: impossible.
    let p = csc_from_dense(2, 2, |_, _| 1.0, |r, c| r == c);
    let a_rows = [[1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    let a = csc_from_dense(3, 2, |r, c| a_rows[r][c], |r, c| a_rows[r][c] != 0.0);
    let problem = QpProblem {
        p,
        q: vec![0.3, -0.2],
        a,
        l: vec![1.0, f64::NEG_INFINITY, 0.0],
        u: vec![f64::INFINITY, 0.0, f64::INFINITY],
    };
    for mut b in backends(QpSettings::default()) {
        let sol = b.solve(&problem).unwrap();
        assert_eq!(sol.status, QpStatus::PrimalInfeasible, "{}", b.name());
        assert!(!sol.status.is_usable());
        assert_eq!(sol.objective, f64::INFINITY, "{}", b.name());
        assert_eq!(sol.x.len(), 2);
        assert!(
            sol.x.iter().all(|v| v.is_nan()),
            "{}: {:?}",
            b.name(),
            sol.x
        );
    }
}

#[test]
fn unbounded_qp_is_dual_infeasible_for_both() {
    // min -z_1 + z_2^2 with only z_2 <= 1: z_1 -> infinity.
    let p = csc_from_dense(2, 2, |_, _| 2.0, |r, c| r == 1 && c == 1);
    let a = csc_from_dense(1, 2, |_, _| 1.0, |_, c| c == 1);
    let problem = QpProblem {
        p,
        q: vec![-1.0, 0.0],
        a,
        l: vec![f64::NEG_INFINITY],
        u: vec![1.0],
    };
    for mut b in backends(QpSettings::default()) {
        let sol = b.solve(&problem).unwrap();
        assert_eq!(sol.status, QpStatus::DualInfeasible, "{}", b.name());
        assert_eq!(sol.objective, f64::NEG_INFINITY, "{}", b.name());
    }
}

#[test]
fn iteration_limit_is_a_status_not_an_error() {
    let problem = fastslow_qp::synthetic::mpc_like_qp(10);
    let settings = QpSettings {
        max_iter: 3,
        ..tight()
    };
    for mut b in backends(settings) {
        let sol = b.solve(&problem).unwrap();
        assert_eq!(sol.status, QpStatus::MaxIterations, "{}", b.name());
        assert_eq!(sol.x.len(), problem.n());
    }
}

#[test]
fn backend_by_name_knows_both_and_rejects_others() {
    for name in fastslow_qp::BACKEND_NAMES {
        let b = backend_by_name(name, QpSettings::default()).unwrap();
        assert_eq!(b.name(), name);
    }
    let err = backend_by_name("gurobi", QpSettings::default())
        .err()
        .expect("an unknown name is an error");
    assert!(
        matches!(err, fastslow_qp::QpError::UnknownBackend(ref n) if n == "gurobi"),
        "{err}"
    );
}

#[test]
fn bad_settings_are_errors() {
    let bad = [
        QpSettings {
            eps_abs: 0.0,
            ..QpSettings::default()
        },
        QpSettings {
            eps_rel: f64::NAN,
            ..QpSettings::default()
        },
        QpSettings {
            max_iter: 0,
            ..QpSettings::default()
        },
        QpSettings {
            time_limit: Some(-1.0),
            ..QpSettings::default()
        },
    ];
    for s in bad {
        for name in fastslow_qp::BACKEND_NAMES {
            assert!(
                matches!(backend_by_name(name, s), Err(fastslow_qp::QpError::Data(_))),
                "{name} accepted {s:?}"
            );
        }
    }
}

#[test]
fn time_limit_is_a_status_not_an_error() {
    // A limit no solve can meet (1 ns): the status mapping, not a timing claim.
    let problem = fastslow_qp::synthetic::mpc_like_qp(60);
    let settings = QpSettings {
        time_limit: Some(1e-9),
        ..tight()
    };
    for mut b in backends(settings) {
        let sol = b.solve(&problem).unwrap();
        assert_eq!(sol.status, QpStatus::TimeLimit, "{}", b.name());
    }
}
