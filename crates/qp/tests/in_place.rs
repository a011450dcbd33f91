//! The in-place update path is taken when the pattern is unchanged (counted), the rebuild path
//! when it is not, and the answers stay right on both paths.

mod common;

use common::{max_abs_diff, random_feasible_qp, tight};
use fastslow_qp::synthetic::mpc_like_qp;
use fastslow_qp::{
    ClarabelBackend, CscMatrix, OsqpBackend, QpBackend, QpProblem, QpStats, QpStatus,
    backend_by_name,
};

/// New values, same sparsity pattern, same row kinds (equality / one-sided / two-sided / free).
/// P is scaled uniformly (stays positive definite); the finite bounds of inequalities are
/// widened and equalities shifted a little, so the problem stays feasible.
fn new_values(problem: &QpProblem) -> QpProblem {
    let mut p = problem.clone();
    for v in p.p.nzval.iter_mut() {
        *v *= 1.1;
    }
    for (i, q) in p.q.iter_mut().enumerate() {
        *q += 0.3 * (i as f64).cos();
    }
    for (k, a) in p.a.nzval.iter_mut().enumerate() {
        *a += 0.05 * (k as f64).sin();
    }
    for i in 0..p.m() {
        if p.l[i] == p.u[i] {
            p.l[i] += 0.01;
            p.u[i] += 0.01;
        } else {
            if p.l[i].is_finite() {
                p.l[i] -= 0.5;
            }
            if p.u[i].is_finite() {
                p.u[i] += 0.5;
            }
        }
    }
    p
}

fn fresh_solution(name: &str, problem: &QpProblem) -> Vec<f64> {
    let mut b = backend_by_name(name, tight()).unwrap();
    let s = b.solve(problem).unwrap();
    assert_eq!(s.status, QpStatus::Solved, "{name} fresh");
    s.x
}

fn check_update_path(mut b: Box<dyn QpBackend>, first: &QpProblem, second: &QpProblem) {
    let name = b.name();
    assert_eq!(b.solve(first).unwrap().status, QpStatus::Solved, "{name}");
    assert_eq!(
        b.stats(),
        QpStats {
            rebuilds: 1,
            updates: 0
        }
    );
    let s = b.solve(second).unwrap();
    assert_eq!(s.status, QpStatus::Solved, "{name}");
    assert_eq!(
        b.stats(),
        QpStats {
            rebuilds: 1,
            updates: 1
        },
        "{name}: same pattern must update in place"
    );
    // The updated solver answers the new problem, not the old one: compare with fresh solves
    // of the new problem by both backends.
    for other in common::sparse_backend_names() {
        let x = fresh_solution(other, second);
        let scale = 1.0 + x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let d = max_abs_diff(&s.x, &x);
        assert!(d <= 1e-5 * scale, "{name} updated vs fresh {other}: {d:e}");
    }
    let x_old = fresh_solution(name, first);
    assert!(
        max_abs_diff(&s.x, &x_old) > 1e-3,
        "{name}: the test change must move the solution"
    );
}

#[test]
fn same_pattern_updates_in_place_and_stays_right_random() {
    for seed in 0..5 {
        let first = random_feasible_qp(seed, 6, 8, 0.5);
        let second = new_values(&first);
        for name in common::sparse_backend_names() {
            check_update_path(backend_by_name(name, tight()).unwrap(), &first, &second);
        }
    }
}

#[test]
fn same_pattern_updates_in_place_and_stays_right_mpc() {
    let first = mpc_like_qp(30);
    let mut second = first.clone();
    for (i, q) in second.q.iter_mut().enumerate() {
        *q += 0.5 * (0.3 * i as f64).sin();
    }
    for v in second.a.nzval.iter_mut() {
        if (v.abs() - 1.0).abs() > 1e-12 {
            *v *= 1.002;
        }
    }
    for name in common::sparse_backend_names() {
        check_update_path(backend_by_name(name, tight()).unwrap(), &first, &second);
    }
}

#[test]
fn many_steps_allocate_once() {
    // The MPC's claim: one set-up, then only in-place updates, step after step.
    let base = mpc_like_qp(10);
    for name in common::sparse_backend_names() {
        let mut b = backend_by_name(name, tight()).unwrap();
        for step in 0..20 {
            let mut p = base.clone();
            for q in p.q.iter_mut() {
                *q += 0.01 * step as f64;
            }
            assert!(
                b.solve(&p).unwrap().status.is_usable(),
                "{name} step {step}"
            );
        }
        assert_eq!(
            b.stats(),
            QpStats {
                rebuilds: 1,
                updates: 19
            },
            "{name}"
        );
    }
}

#[test]
fn changed_pattern_rebuilds() {
    let first = random_feasible_qp(7, 5, 6, 0.5);
    // Same values but one more stored entry in A (a stored zero still changes the pattern).
    let mut triplets = Vec::new();
    for c in 0..first.a.ncols {
        for k in first.a.colptr[c]..first.a.colptr[c + 1] {
            triplets.push((first.a.rowval[k], c, first.a.nzval[k]));
        }
    }
    let missing = (0..first.a.nrows)
        .flat_map(|r| (0..first.a.ncols).map(move |c| (r, c)))
        .find(|&(r, c)| !triplets.iter().any(|&(tr, tc, _)| tr == r && tc == c))
        .expect("the random A is not full");
    triplets.push((missing.0, missing.1, 0.0));
    let mut second = first.clone();
    second.a = CscMatrix::from_triplets(first.a.nrows, first.a.ncols, &triplets).unwrap();
    assert!(!second.a.same_pattern(&first.a));

    let mut c = ClarabelBackend::new(tight()).unwrap();
    let mut o = OsqpBackend::new(tight()).unwrap();
    for b in [&mut c as &mut dyn QpBackend, &mut o] {
        let s1 = b.solve(&first).unwrap();
        let s2 = b.solve(&second).unwrap();
        assert_eq!(s2.status, QpStatus::Solved);
        // A stored zero changes nothing mathematically.
        assert!(max_abs_diff(&s1.x, &s2.x) < 1e-6, "{}", b.name());
        assert_eq!(
            b.stats(),
            QpStats {
                rebuilds: 2,
                updates: 0
            },
            "{}",
            b.name()
        );
    }
    assert_eq!((c.rebuilds(), c.updates()), (2, 0));
    assert_eq!((o.rebuilds(), o.updates()), (2, 0));
}

#[test]
fn clarabel_rebuilds_when_a_row_changes_kind_and_osqp_does_not() {
    // Turning an inequality into an equality changes clarabel's cones, not OSQP's data layout.
    let first = random_feasible_qp(3, 4, 5, 0.5);
    let i = (0..first.m())
        .find(|&i| first.l[i] < first.u[i] && first.l[i].is_finite() && first.u[i].is_finite())
        .expect("seed 3 has a two-sided row");
    let mut second = first.clone();
    second.u[i] = second.l[i];
    let mut c = ClarabelBackend::new(tight()).unwrap();
    let mut o = OsqpBackend::new(tight()).unwrap();
    c.solve(&first).unwrap();
    o.solve(&first).unwrap();
    let sc = c.solve(&second).unwrap();
    let so = o.solve(&second).unwrap();
    assert_eq!((c.rebuilds(), c.updates()), (2, 0));
    assert_eq!((o.rebuilds(), o.updates()), (1, 1));
    assert!(max_abs_diff(&sc.x, &so.x) < 1e-5);
    let ax = second.a.mul_vec(&sc.x);
    assert!((ax[i] - second.l[i]).abs() < 1e-7, "the new equality holds");
}

#[test]
fn recovers_after_an_infeasible_update() {
    // Feasible, then infeasible bounds through the update path, then feasible again: the last
    // solve is right, for both backends (OSQP restarts from the last good solution).
    let good = mpc_like_qp(10);
    let mut bad = good.clone();
    // Speed range row of stage 1 made impossible together with the dynamics: v_1 in [5, 6].
    let row = (0..bad.m())
        .find(|&i| bad.l[i] == -1.0 && bad.u[i] == 2.0)
        .expect("a speed-range row");
    bad.l[row] = 5.0;
    bad.u[row] = 6.0;
    for name in common::sparse_backend_names() {
        let mut b = backend_by_name(name, tight()).unwrap();
        let s1 = b.solve(&good).unwrap();
        let s2 = b.solve(&bad).unwrap();
        assert_eq!(s2.status, QpStatus::PrimalInfeasible, "{name}");
        let s3 = b.solve(&good).unwrap();
        assert_eq!(s3.status, QpStatus::Solved, "{name}");
        assert!(max_abs_diff(&s1.x, &s3.x) < 1e-6, "{name}");
        assert_eq!(b.stats().rebuilds, 1, "{name}: all in place");
    }
}
