//! QP backends on MPC-shaped QPs (`fastslow_qp::synthetic::mpc_like_qp`: 6 states + 3 inputs
//! per stage, dynamics equalities, input boxes, a slackened contouring band) of horizon
//! 10 / 30 / 60.
//!
//! One solve per iteration, alternating between the QP and a copy with a slightly changed
//! linear cost (as from one control step to the next), so every solve has work to do:
//! - `clarabel`: set up once, values updated in place (clarabel has no warm start).
//! - `osqp_warm`: set up once, updated in place, warm-started from the previous solution.
//! - `osqp_cold`: set up once, updated in place, warm start off (starts from zero).
//! - `*_fresh`: a new backend per solve (set-up + factorisation + solve), to show what
//!   updating in place saves.
//!
//! Group `qp_three_backends`: the three backends on one stage-structured QP
//! (`fastslow_qp::synthetic::mpc_like_ocp`, the same problem with $x_0$ eliminated), osqp and
//! clarabel on its sparse form (`OcpQp::to_qp_problem`), riccati on the stages, alternating
//! with a copy with a changed linear cost as above.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use fastslow_qp::synthetic::{mpc_like_ocp, mpc_like_qp};
use fastslow_qp::{
    ClarabelBackend, OcpQp, OsqpBackend, QpBackend, QpProblem, QpSettings, QpSolution,
    RiccatiBackend,
};
use std::hint::black_box;
use std::time::Duration;

fn pair(horizon: usize) -> [QpProblem; 2] {
    let a = mpc_like_qp(horizon);
    let mut b = a.clone();
    for (i, q) in b.q.iter_mut().enumerate() {
        *q += 0.05 * (0.7 * i as f64).sin();
    }
    [a, b]
}

fn alternate(backend: &mut dyn QpBackend, problems: &[QpProblem; 2], turn: &mut usize) -> f64 {
    *turn ^= 1;
    let s = backend.solve(&problems[*turn]).expect("valid QP");
    assert!(s.status.is_usable(), "{}: {:?}", backend.name(), s.status);
    s.objective
}

fn bench_qp(c: &mut Criterion) {
    let settings = QpSettings::default();
    let cold = QpSettings {
        warm_start: false,
        ..settings
    };
    let mut g = c.benchmark_group("qp");
    g.sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for horizon in [10, 30, 60] {
        let problems = pair(horizon);
        let mut turn = 0;

        let mut b = ClarabelBackend::new(settings).unwrap();
        g.bench_with_input(
            BenchmarkId::new("clarabel", horizon),
            &problems,
            |bch, p| bch.iter(|| black_box(alternate(&mut b, p, &mut turn))),
        );
        let mut b = OsqpBackend::new(settings).unwrap();
        g.bench_with_input(
            BenchmarkId::new("osqp_warm", horizon),
            &problems,
            |bch, p| bch.iter(|| black_box(alternate(&mut b, p, &mut turn))),
        );
        let mut b = OsqpBackend::new(cold).unwrap();
        g.bench_with_input(
            BenchmarkId::new("osqp_cold", horizon),
            &problems,
            |bch, p| bch.iter(|| black_box(alternate(&mut b, p, &mut turn))),
        );
        g.bench_with_input(
            BenchmarkId::new("clarabel_fresh", horizon),
            &problems,
            |bch, p| {
                bch.iter(|| {
                    let mut b = ClarabelBackend::new(settings).unwrap();
                    black_box(alternate(&mut b, p, &mut turn))
                })
            },
        );
        g.bench_with_input(
            BenchmarkId::new("osqp_fresh", horizon),
            &problems,
            |bch, p| {
                bch.iter(|| {
                    let mut b = OsqpBackend::new(cold).unwrap();
                    black_box(alternate(&mut b, p, &mut turn))
                })
            },
        );
    }
    g.finish();
}

fn ocp_pair(horizon: usize) -> [OcpQp; 2] {
    let a = mpc_like_ocp(horizon);
    let mut b = a.clone();
    for st in &mut b.stages {
        for (i, q) in st.q_vec.iter_mut().enumerate() {
            *q += 0.05 * (0.7 * i as f64).sin();
        }
    }
    [a, b]
}

fn bench_three(c: &mut Criterion) {
    let settings = QpSettings::default();
    let mut g = c.benchmark_group("qp_three_backends");
    g.sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for horizon in [10, 30, 60] {
        let ocps = ocp_pair(horizon);
        let sparse = [
            ocps[0].to_qp_problem().unwrap(),
            ocps[1].to_qp_problem().unwrap(),
        ];
        let mut turn = 0;
        let mut b = OsqpBackend::new(settings).unwrap();
        g.bench_with_input(BenchmarkId::new("osqp", horizon), &sparse, |bch, p| {
            bch.iter(|| black_box(alternate(&mut b, p, &mut turn)))
        });
        let mut b = ClarabelBackend::new(settings).unwrap();
        g.bench_with_input(BenchmarkId::new("clarabel", horizon), &sparse, |bch, p| {
            bch.iter(|| black_box(alternate(&mut b, p, &mut turn)))
        });
        // Riccati into a caller-lent solution: the solve itself allocates nothing.
        let mut b = RiccatiBackend::new(settings).unwrap();
        let mut out = QpSolution::unsolved();
        g.bench_with_input(BenchmarkId::new("riccati", horizon), &ocps, |bch, p| {
            bch.iter(|| {
                turn ^= 1;
                b.solve_ocp_into(&p[turn], &mut out).expect("valid QP");
                assert!(out.status.is_usable(), "riccati: {:?}", out.status);
                black_box(out.objective)
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench_qp, bench_three);
criterion_main!(benches);
