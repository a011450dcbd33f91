//! The stage kernels compiled for fixed dimensions ([`crate::dims::Fixed`]) against the same
//! kernels with run-time dimensions: the same operations in the same order, so every solve
//! must give the same bits.

use super::RiccatiBackend;
use crate::ocp::{OcpQp, OcpStage};
use crate::problem::{QpBackend, QpSettings, QpSolution, QpStatus};
use crate::synthetic::mpc_like_ocp;

/// A deterministic pseudo-random number in $[-1, 1)$ (a 64-bit LCG).
fn next(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
}

/// An OCP shaped like the MPC's (first stage without a state, then $n_x = 9$, $n_u = 3$,
/// two general rows and one soft row, a last stage without an input), with random convex
/// data and bounds that are active at the solution.
fn mpc_shaped(seed: u64, horizon: usize) -> OcpQp {
    let mut r = seed;
    let (nx, nu) = (9, 3);
    let mut stages = Vec::new();
    for k in 0..=horizon {
        let sx = if k == 0 { 0 } else { nx };
        let (su, sx1, ng) = if k < horizon { (nu, nx, 2) } else { (0, 0, 0) };
        let ns = usize::from(k > 0);
        let mut st = OcpStage::new(sx, su, sx1, ng, ns);
        for i in 0..sx {
            st.q_mat[i * sx + i] = 1.0 + next(&mut r).abs();
            st.q_vec[i] = 2.0 * next(&mut r);
        }
        if sx > 1 {
            let v = 0.3 * next(&mut r);
            st.q_mat[1] = v;
            st.q_mat[sx] = v;
        }
        for i in 0..su {
            st.r_mat[i * su + i] = 0.5 + next(&mut r).abs();
            st.r_vec[i] = next(&mut r);
            st.lbu[i] = -0.5 - 0.5 * next(&mut r).abs();
            st.ubu[i] = 0.5 + 0.5 * next(&mut r).abs();
            if sx > 0 {
                st.s_mat[i * sx + i] = 0.1 * next(&mut r);
            }
        }
        for i in 0..sx1 {
            st.b_vec[i] = 0.1 * next(&mut r);
            for j in 0..sx {
                if i == j || (i + 1) % sx == j {
                    st.a[i * sx + j] = if i == j { 1.0 } else { 0.1 * next(&mut r) };
                }
            }
        }
        for i in 0..sx1.min(nu) {
            st.b[(sx1 - nu + i) * su + i] = 1.0;
            st.b[i * su + i] = 0.1 * next(&mut r);
        }
        for i in 0..ng {
            st.d[i * su + i] = 1.0;
            if sx > 0 {
                st.c[i * sx + sx - nu + i] = -1.0;
            }
            st.lg[i] = -0.2;
            st.ug[i] = 0.2;
        }
        for j in 0..ns {
            for c in [0, 1, 5] {
                st.cs[j * sx + c] = next(&mut r);
            }
            st.ls[j] = -0.3;
            st.us[j] = 0.3;
            st.z_lin[j] = 50.0;
            st.z_quad[j] = 0.1;
        }
        stages.push(st);
    }
    OcpQp { stages }
}

/// New values of the same finite bounds (the workspace is updated in place, not rebuilt) are
/// the next solve's bounds: a warm solve after the old problem gives a fresh backend's solution
/// of the new one, far from the old problem's solution.
#[test]
fn bounds_changed_in_place_are_the_next_solves_bounds() {
    let settings = QpSettings {
        eps_abs: 1e-10,
        eps_rel: 1e-10,
        ..QpSettings::default()
    };
    let old = mpc_shaped(3, 12);
    let mut new = old.clone();
    for st in &mut new.stages {
        for b in [
            &mut st.lbu,
            &mut st.ubu,
            &mut st.lg,
            &mut st.ug,
            &mut st.ls,
            &mut st.us,
        ] {
            b.iter_mut()
                .filter(|v| v.is_finite())
                .for_each(|v| *v *= 0.5);
        }
    }
    let solve = |backend: &mut RiccatiBackend, ocp: &OcpQp| {
        let sol = backend.solve_ocp(ocp).unwrap();
        assert_eq!(sol.status, QpStatus::Solved);
        sol.x
    };
    let mut warm = RiccatiBackend::new(settings).unwrap();
    let x_old = solve(&mut warm, &old);
    let x_new = solve(&mut warm, &new);
    assert_eq!(warm.stats().rebuilds, 1, "updated in place");
    let x_fresh = solve(&mut RiccatiBackend::new(settings).unwrap(), &new);
    let diff = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max)
    };
    assert!(
        diff(&x_old, &x_fresh) > 1e-2,
        "the new bounds move the solution"
    );
    assert!(
        diff(&x_new, &x_fresh) < 1e-6,
        "{:e}",
        diff(&x_new, &x_fresh)
    );
}

/// A warm start saved after one solve and loaded after others gives the next solve the bits it
/// would have had right after the saving solve; a load of the wrong length is refused and
/// changes nothing; nothing is saved before a usable solve or after a shift.
#[test]
fn a_loaded_warm_start_is_the_saved_one() {
    let settings = QpSettings::default();
    let (a, b) = (mpc_shaped(5, 12), mpc_shaped(6, 12));
    let mut c = a.clone();
    for st in &mut c.stages {
        st.b_vec.iter_mut().for_each(|v| *v *= 0.9);
        st.q_vec.iter_mut().for_each(|v| *v += 0.05);
    }
    let fresh = || RiccatiBackend::new(settings).unwrap();
    let bits =
        |backend: &mut RiccatiBackend, ocp: &OcpQp| sol_bits(&backend.solve_ocp(ocp).unwrap());
    let mut saved = vec![1.0; 3];
    let mut backend = fresh();
    assert!(!backend.save_warm_start(&mut saved));
    assert!(saved.is_empty(), "nothing saved before a solve");
    assert!(!backend.load_warm_start(&[0.0; 4]), "nothing to load into");
    // Straight on from a's solve, and with b's solve in between.
    let mut reference = fresh();
    bits(&mut reference, &a);
    let expected = bits(&mut reference, &c);
    let mut moved = fresh();
    bits(&mut moved, &a);
    bits(&mut moved, &b);
    let moved = bits(&mut moved, &c);
    assert_ne!(moved, expected, "the solve in between changes the start");
    bits(&mut backend, &a);
    assert!(backend.save_warm_start(&mut saved));
    let mut refused = fresh();
    bits(&mut refused, &a);
    bits(&mut refused, &b);
    assert!(
        !refused.load_warm_start(&saved[1..]),
        "a short warm start is refused"
    );
    assert_eq!(
        bits(&mut refused, &c),
        moved,
        "a refused load changes nothing"
    );
    // A row moved from stage 1 to stage 2: the same total length, another shape.
    let mut moved_row = a.clone();
    moved_row.stages[1].lbu[0] = f64::NEG_INFINITY;
    moved_row.stages[2].ubx[0] = 10.0;
    let mut other_shape = fresh();
    bits(&mut other_shape, &moved_row);
    let mut saved_there = Vec::new();
    assert!(other_shape.save_warm_start(&mut saved_there));
    assert_eq!(saved_there.len(), saved.len(), "the same length");
    assert!(
        !other_shape.load_warm_start(&saved),
        "another shape is refused"
    );
    bits(&mut backend, &b);
    assert!(backend.load_warm_start(&saved));
    assert_eq!(bits(&mut backend, &c), expected);
    backend.shift_warm_start();
    assert!(
        !backend.save_warm_start(&mut saved),
        "a shifted start is not a solve's"
    );
}

/// A prepared solve meets a problem whose bound vector is shorter than its stage's state (but
/// has as many finite bounds as the prepared one) with the dimension error, not a panic.
#[test]
fn a_prepared_solve_refuses_a_bound_vector_of_the_wrong_length() {
    let mut ocp = mpc_shaped(3, 4);
    let st = &mut ocp.stages[1];
    st.lbx.iter_mut().for_each(|v| *v = f64::NEG_INFINITY);
    st.ubx.iter_mut().for_each(|v| *v = f64::INFINITY);
    st.lbx[8] = -1e3;
    let mut backend = RiccatiBackend::new(QpSettings::default()).unwrap();
    backend.solve_ocp(&ocp).unwrap();
    backend.prepare_ocp(&ocp).unwrap();
    let mut short = ocp.clone();
    short.stages[1].lbx = vec![-1e3];
    match backend.solve_ocp_prepared(&short) {
        Err(crate::problem::QpError::Dimension(msg)) => assert!(msg.contains("stage 1"), "{msg}"),
        other => panic!("expected a dimension error, got {other:?}"),
    }
}

/// A backend asked for the primal solution only solves exactly as one asked for all of it
/// (same status, iterations and bits of `x`, warm-started from each other over a sequence of
/// problems, the warm start shifted in between as the MPC does), leaves `y` empty and the
/// objective NaN; asked for everything again, it writes the same `y` and objective.
#[test]
fn a_primal_only_solve_is_the_full_solve_without_duals() {
    let problems: Vec<OcpQp> = (1..4).map(|s| mpc_shaped(s, 30)).collect();
    let mut full = RiccatiBackend::new(QpSettings::default()).unwrap();
    let mut primal = RiccatiBackend::new(QpSettings::default()).unwrap();
    primal.set_primal_only(true);
    let (mut a, mut b) = (QpSolution::unsolved(), QpSolution::unsolved());
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for (i, p) in problems.iter().cycle().take(9).enumerate() {
        if i % 3 == 2 {
            full.shift_warm_start();
            primal.shift_warm_start();
        }
        full.solve_ocp_into(p, &mut a).unwrap();
        primal.solve_ocp_into(p, &mut b).unwrap();
        assert!(a.status.is_usable(), "solve {i}: {:?}", a.status);
        assert_eq!(
            (a.status, a.iterations),
            (b.status, b.iterations),
            "solve {i}"
        );
        assert_eq!(bits(&a.x), bits(&b.x), "solve {i}: x");
        assert_eq!(a.y.len(), p.nrow(), "solve {i}");
        assert!(b.y.is_empty(), "solve {i}: {} duals", b.y.len());
        assert!(a.objective.is_finite() && b.objective.is_nan(), "solve {i}");
    }
    primal.set_primal_only(false);
    let p = &problems[0];
    full.solve_ocp_into(p, &mut a).unwrap();
    primal.solve_ocp_into(p, &mut b).unwrap();
    assert_eq!(bits(&a.y), bits(&b.y));
    assert_eq!(a.objective.to_bits(), b.objective.to_bits());
}

/// Solves `problems` in turn (warm-started from each other) with the fixed-dimension and
/// the run-time-dimension kernels, and compares every solution bit for bit.
fn same_bits(problems: &[OcpQp]) {
    let mut fixed = RiccatiBackend::new(QpSettings::default()).unwrap();
    let mut generic = RiccatiBackend::new(QpSettings::default()).unwrap();
    generic.force_generic_kernels = true;
    let (mut a, mut b) = (QpSolution::unsolved(), QpSolution::unsolved());
    for (i, p) in problems.iter().cycle().take(3 * problems.len()).enumerate() {
        fixed.solve_ocp_into(p, &mut a).unwrap();
        generic.solve_ocp_into(p, &mut b).unwrap();
        assert!(a.status.is_usable(), "solve {i}: {:?}", a.status);
        assert_eq!(a.status, b.status, "solve {i}");
        assert_eq!(a.iterations, b.iterations, "solve {i}");
        assert_eq!(a.objective.to_bits(), b.objective.to_bits(), "solve {i}");
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.x), bits(&b.x), "solve {i}: x");
        assert_eq!(bits(&a.y), bits(&b.y), "solve {i}: y");
    }
}

#[test]
fn fixed_and_generic_kernels_give_the_same_bits_on_mpc_shaped_problems() {
    let problems: Vec<OcpQp> = (1..4).map(|s| mpc_shaped(s, 30)).collect();
    // The draws exercise the inequalities: on each, some input bound is active.
    for p in &problems {
        let mut backend = RiccatiBackend::new(QpSettings::default()).unwrap();
        let mut sol = QpSolution::unsolved();
        backend.solve_ocp_into(p, &mut sol).unwrap();
        let active = (0..p.len()).any(|k| {
            let (st, o) = (&p.stages[k], p.var_offsets(k));
            (0..st.nu).any(|i| {
                let u = sol.x[o.u + i];
                (u - st.lbu[i]).abs() < 1e-6 || (u - st.ubu[i]).abs() < 1e-6
            })
        });
        assert!(active, "no active input bound");
    }
    same_bits(&problems);
}

#[test]
fn fixed_and_generic_kernels_give_the_same_bits_on_mpc_like_ocp() {
    let a = mpc_like_ocp(30);
    let mut b = a.clone();
    for st in &mut b.stages {
        for (i, q) in st.q_vec.iter_mut().enumerate() {
            *q += 0.05 * (0.7 * i as f64).sin();
        }
    }
    same_bits(&[a, b]);
}

/// The prepared path is taken (the equality of its answer with the full solve's is tested in
/// `tests/prepared.rs`): after a warm solve, `prepare_ocp` leaves a factorised set-up that the
/// prepared solve uses up; without a warm start it prepares nothing.
#[test]
fn prepare_ocp_factorises_ahead_only_from_a_warm_start() {
    let ocp = mpc_shaped(3, 12);
    let mut b = RiccatiBackend::new(QpSettings::default()).unwrap();
    b.prepare_ocp(&ocp).unwrap();
    assert!(b.prepared.is_none(), "a cold start is not prepared");
    let cold = b.solve_ocp_prepared(&ocp).unwrap();
    assert_eq!(cold.status, QpStatus::Solved);
    b.prepare_ocp(&ocp).unwrap();
    assert!(b.prepared.is_some_and(|p| p.factorised));
    let warm = b.solve_ocp_prepared(&ocp).unwrap();
    assert_eq!(warm.status, QpStatus::Solved);
    assert!(b.prepared.is_none(), "the set-up is used up");
    assert!(warm.iterations < cold.iterations);
}

/// A preparation does the first direction's backward pass above stage 0, and the prepared solve
/// of a new measurement (a changed stage-0 `b_vec`, so that it iterates) uses it and gives the
/// full solve's bits; a prepared solve that needs no iteration leaves it unused, and it does not
/// carry over into the next solve.
#[test]
fn a_prepared_solve_uses_the_backward_pass_done_ahead_and_gives_the_full_solves_bits() {
    let ocp = mpc_shaped(5, 12);
    let mut measured = ocp.clone();
    for v in measured.stages[0].b_vec.iter_mut() {
        *v += 0.05;
    }
    let mut full = RiccatiBackend::new(QpSettings::default()).unwrap();
    let mut prepped = RiccatiBackend::new(QpSettings::default()).unwrap();
    for b in [&mut full, &mut prepped] {
        b.solve_ocp(&ocp).unwrap();
        b.solve_ocp(&ocp).unwrap();
    }
    let want = full.solve_ocp(&measured).unwrap();
    prepped.prepare_ocp(&ocp).unwrap();
    assert_eq!(
        prepped.ws.as_ref().unwrap().backward_done_from,
        1,
        "prepared ahead above stage 0"
    );
    let got = prepped.solve_ocp_prepared(&measured).unwrap();
    let nstages = ocp.len();
    assert_eq!(
        prepped.ws.as_ref().unwrap().backward_done_from,
        nstages,
        "used up"
    );
    assert!(
        got.iterations >= 1,
        "the new measurement needs an iteration"
    );
    assert_eq!(got.status, QpStatus::Solved);
    assert_eq!(
        (got.iterations, got.objective.to_bits()),
        (want.iterations, want.objective.to_bits())
    );
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&got.x), bits(&want.x));
    assert_eq!(bits(&got.y), bits(&want.y));
    // The same problem again: its warm start is the solution, 0 iterations, nothing used.
    prepped.prepare_ocp(&measured).unwrap();
    let again = prepped.solve_ocp_prepared(&measured).unwrap();
    assert_eq!(again.iterations, 0);
    assert_eq!(
        prepped.ws.as_ref().unwrap().backward_done_from,
        nstages,
        "not carried over"
    );
    // A primal guess starts with t λ ≥ 1 ≫ eps_abs: the first direction prepared is the
    // predictor's (target 0), and again the bits are the full solve's.
    let guess = vec![0.0; ocp.nvar()];
    full.set_initial_guess(&guess);
    prepped.set_initial_guess(&guess);
    let want = full.solve_ocp(&measured).unwrap();
    prepped.prepare_ocp(&ocp).unwrap();
    let ws = prepped.ws.as_ref().unwrap();
    let (_, _, _, mu) = ws.summary(&prepped.prepared.unwrap().norms);
    assert!(mu > QpSettings::default().eps_abs, "the predictor's branch");
    assert_eq!(ws.backward_done_from, 1);
    let got = prepped.solve_ocp_prepared(&measured).unwrap();
    assert!(got.iterations > 1);
    assert_eq!(
        (got.iterations, got.objective.to_bits()),
        (want.iterations, want.objective.to_bits())
    );
    assert_eq!(bits(&got.x), bits(&want.x));
    assert_eq!(bits(&got.y), bits(&want.y));
}

/// `st` (one component of each kind: state, input, general row, soft row) with bound `b` of
/// (lbx, ubx, lbu, ubu, lg, ug, ls, us) finite (±1) where bit `b` of `pattern` is set and
/// infinite elsewhere: the 256 patterns of finite bounds of such a stage.
fn with_bound_pattern(mut st: OcpStage, pattern: u32) -> OcpStage {
    let side = |bit: u32, value: f64| {
        if pattern & (1 << bit) != 0 {
            value
        } else {
            value * f64::INFINITY
        }
    };
    st.lbx[0] = side(0, -1.0);
    st.ubx[0] = side(1, 1.0);
    st.lbu[0] = side(2, -1.0);
    st.ubu[0] = side(3, 1.0);
    st.lg[0] = side(4, -1.0);
    st.ug[0] = side(5, 1.0);
    st.ls[0] = side(6, -1.0);
    st.us[0] = side(7, 1.0);
    st
}

/// A stage's workspace fits a stage exactly when the dimensions and the pattern of finite
/// bounds are its own: every pair of the 256 patterns of a stage with one bound pair of each
/// kind (state, input, general, soft). The check that loads the bounds on its way says the
/// same, and leaves the $h$ a fresh load gives.
#[test]
fn a_stage_workspace_fits_exactly_its_pattern_of_finite_bounds() {
    let stage = |pattern: u32| {
        let mut st = with_bound_pattern(OcpStage::new(1, 1, 1, 1, 1), pattern);
        // Bounds of other values than the workspace's, to see them loaded.
        for b in [&mut st.lbx, &mut st.lbu, &mut st.lg, &mut st.ls] {
            b[0] *= 2.0;
        }
        st
    };
    for a in 0..256 {
        let ws = super::StageWs::new(&with_bound_pattern(OcpStage::new(1, 1, 1, 1, 1), a), 0);
        for b in 0..256 {
            let st = stage(b);
            assert_eq!(ws.fits(&st), a == b, "workspace of {a:08b}, stage {b:08b}");
            let mut loading = ws.clone();
            assert_eq!(
                loading.fits_loading_bounds(&st),
                a == b,
                "loading workspace of {a:08b}, stage {b:08b}"
            );
            if a == b {
                let mut fresh = ws.clone();
                fresh.load_bounds(&st);
                assert_eq!(loading.h, fresh.h, "pattern {a:08b}");
                assert!(loading.h.iter().any(|&h| h.abs() == 2.0) || a & 0b0101_0101 == 0);
            }
        }
        assert!(!ws.fits(&OcpStage::new(1, 2, 1, 1, 1)));
        assert!(
            !ws.clone()
                .fits_loading_bounds(&OcpStage::new(1, 2, 1, 1, 1))
        );
    }
}

/// `take_step` tells whether the new iterate is finite: a NaN or infinite entry in any of the
/// six directions it steps along, or finite entries whose sum overflows, make it say no;
/// subnormal, zero and the largest finite values do not.
#[test]
fn take_step_reports_an_iterate_that_is_not_finite() {
    let ocp = mpc_shaped(3, 4);
    let fresh = || {
        let mut ws = super::Workspace::new(&ocp);
        ws.initialise(&ocp, None, None);
        ws
    };
    for fine in [0.0, -0.0, 5e-324, -1e-310, f64::MAX, -f64::MAX] {
        let mut ws = fresh();
        ws.stages[2].dlam[0] = fine;
        ws.stages[3].x[1] = fine;
        assert!(ws.take_step(0.5), "{fine}");
    }
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for which in 0..6 {
            let mut ws = fresh();
            let st = &mut ws.stages[2];
            let d = [
                &mut st.dx,
                &mut st.du,
                &mut st.dsg,
                &mut st.dpi,
                &mut st.dt,
                &mut st.dlam,
            ];
            d.into_iter().nth(which).expect("six directions")[0] = bad;
            assert!(!ws.take_step(0.5), "{bad} in direction {which}");
        }
    }
    let mut ws = fresh();
    ws.stages[1].u[2] = f64::MAX;
    ws.stages[1].du[2] = f64::MAX;
    assert!(!ws.take_step(1.0), "an overflow of finite entries");
}

/// `shift_warm_start` moves the warm start one stage earlier (primal point, costates and the
/// multipliers of the rows two stages share), rolls the last state out through the next
/// problem's last dynamics, and does not change the answer of the next solve; it undoes an
/// unused preparation first, and does nothing without a warm start.
#[test]
fn shift_warm_start_moves_the_iterate_one_stage_earlier() {
    let horizon = 8;
    let ocp = mpc_shaped(5, horizon);
    // Tight, so that the answers of two starts agree to far below the test's 1e-6.
    let tight = QpSettings {
        eps_abs: 1e-10,
        eps_rel: 1e-10,
        ..QpSettings::default()
    };
    let mut b = RiccatiBackend::new(tight).unwrap();
    b.shift_warm_start(); // nothing to shift yet
    assert!(!b.has_guess && !b.roll_out_last);
    let sol = b.solve_ocp(&ocp).unwrap();
    assert_eq!(sol.status, QpStatus::Solved);
    // A preparation left unused is put back before the shift.
    let old_ws = b.ws.clone().unwrap();
    b.prepare_ocp(&ocp).unwrap();
    b.shift_warm_start();
    assert!(b.prepared.is_none() && b.has_guess && b.dual_warm && b.roll_out_last);
    let offsets: Vec<usize> = (0..=horizon).map(|k| ocp.var_offsets(k).x).collect();
    let ws = b.ws.as_ref().unwrap();
    for k in 0..horizon {
        let (cur, next) = (&ocp.stages[k], &ocp.stages[k + 1]);
        let (at, from) = (offsets[k], offsets[k + 1]);
        if cur.nx == next.nx {
            assert_eq!(
                b.guess[at..at + cur.nx],
                sol.x[from..from + next.nx],
                "x of {k}"
            );
            assert_eq!(ws.stages[k].pi, old_ws.stages[k + 1].pi, "pi of {k}");
        }
        if cur.nu == next.nu {
            let (a, f) = (at + cur.nx, from + next.nx);
            assert_eq!(b.guess[a..a + cur.nu], sol.x[f..f + next.nu], "u of {k}");
        }
        for (i, r) in ws.stages[k].rows.iter().enumerate() {
            let shared = old_ws.stages[k + 1]
                .rows
                .iter()
                .position(|q| (q.kind, q.idx, q.sign) == (r.kind, r.idx, r.sign));
            let want = match shared {
                Some(j) => old_ws.stages[k + 1].lam_warm[j],
                None => old_ws.stages[k].lam_warm[i],
            };
            assert_eq!(ws.stages[k].lam_warm[i], want, "lambda {i} of {k}");
        }
    }
    // The set-up of the next solve rolls the last state out of the (shifted) one before it.
    let mut rolled = RiccatiBackend::new(tight).unwrap();
    rolled.solve_ocp(&ocp).unwrap();
    rolled.shift_warm_start();
    assert_eq!(rolled.guess, b.guess);
    rolled.set_up(&ocp, true).expect("a valid problem");
    let (prev, last) = (&ocp.stages[horizon - 1], &ocp.stages[horizon]);
    let (xp, xl) = (offsets[horizon - 1], offsets[horizon]);
    for i in 0..last.nx {
        let mut want = prev.b_vec[i];
        for j in 0..prev.nx {
            want += prev.a[i * prev.nx + j] * b.guess[xp + j];
        }
        for j in 0..prev.nu {
            want += prev.b[i * prev.nu + j] * b.guess[xp + prev.nx + j];
        }
        let got = rolled.guess[xl + i];
        assert!(
            (got - want).abs() <= 1e-12 * want.abs().max(1.0),
            "x_N[{i}]: {got} vs {want}"
        );
    }
    // The shifted start does not change the answer.
    let again = b.solve_ocp(&ocp).unwrap();
    assert_eq!(again.status, QpStatus::Solved);
    let cold = RiccatiBackend::new(tight).unwrap().solve_ocp(&ocp).unwrap();
    let dx = again
        .x
        .iter()
        .zip(&cold.x)
        .fold(0.0f64, |m, (a, c)| m.max((a - c).abs()));
    assert!(dx < 1e-6, "max |x_shifted - x_cold| = {dx:e}");
}

/// A guess set after a shift (or a reset of the warm start after it) is not rolled out: the
/// caller's point is the start. (Found in review.)
#[test]
fn a_guess_after_a_shift_is_the_start_as_given() {
    let ocp = mpc_shaped(5, 8);
    let z: Vec<f64> = (0..ocp.nvar()).map(|i| 0.001 * i as f64).collect();
    for reset in [false, true] {
        let mut b = RiccatiBackend::new(QpSettings::default()).unwrap();
        b.solve_ocp(&ocp).unwrap();
        b.shift_warm_start();
        if reset {
            b.reset_warm_start();
        }
        b.set_initial_guess(&z);
        b.set_up(&ocp, true).expect("a valid problem");
        assert_eq!(b.guess, z, "reset {reset}");
    }
}

/// An unused preparation, undone, leaves the next start as it would have been without it,
/// also when the next problem's rows differ from the prepared one's (the warm start floors the
/// multipliers against the rows of the problem it starts), and after a shift the roll-out of
/// the last state goes through the dynamics of the problem actually solved. (Found in review:
/// the preparation's floors and roll-out were kept.)
#[test]
fn an_undone_preparation_leaves_the_next_start_as_without_it() {
    let q0 = mpc_shaped(5, 8);
    let mut q1 = q0.clone();
    for st in &mut q1.stages {
        st.q_vec.iter_mut().for_each(|v| *v += 0.01);
        st.b_vec.iter_mut().for_each(|v| *v += 0.02);
    }
    let mut q2 = q1.clone();
    for st in &mut q2.stages {
        st.lbu.iter_mut().for_each(|v| *v -= 1.5);
        st.ubu.iter_mut().for_each(|v| *v += 1.5);
        st.b_vec.iter_mut().for_each(|v| *v -= 0.05);
    }
    for shift in [false, true] {
        let (mut plain, mut prepped) = (
            RiccatiBackend::new(QpSettings::default()).unwrap(),
            RiccatiBackend::new(QpSettings::default()).unwrap(),
        );
        plain.solve_ocp(&q0).unwrap();
        prepped.solve_ocp(&q0).unwrap();
        if shift {
            plain.shift_warm_start();
            prepped.shift_warm_start();
        }
        prepped.prepare_ocp(&q1).unwrap();
        prepped.undo_preparation();
        plain.set_up(&q2, true).expect("a valid problem");
        prepped.set_up(&q2, true).expect("a valid problem");
        assert_eq!(plain.guess, prepped.guess, "shift {shift}: the start point");
        let (a, b) = (plain.ws.as_ref().unwrap(), prepped.ws.as_ref().unwrap());
        for (k, (sa, sb)) in a.stages.iter().zip(&b.stages).enumerate() {
            assert_eq!(
                sa.lam, sb.lam,
                "shift {shift}: stage {k}'s starting multipliers"
            );
            assert_eq!(sa.t, sb.t, "shift {shift}: stage {k}'s starting slacks");
        }
    }
}

/// Stages too large for the workspace's 32-bit indices are refused with a dimension error
/// (checked on the dimensions alone: such a stage's blocks could not be allocated here), and
/// the largest that fit are accepted.
#[test]
fn stages_beyond_32_bit_indices_are_refused() {
    let with_dims = |nx: usize, nu: usize| {
        let mut ocp = mpc_like_ocp(2);
        ocp.stages[1].nx = nx;
        ocp.stages[1].nu = nu;
        ocp
    };
    assert!(super::fits_32_bit_indices(&with_dims(65_535, 65_535)).is_ok());
    for (nx, nu) in [(65_536, 0), (1, 1 << 32), (usize::MAX, 2)] {
        match super::fits_32_bit_indices(&with_dims(nx, nu)) {
            Err(crate::problem::QpError::Dimension(msg)) => assert!(msg.contains("stage 1")),
            other => panic!("nx {nx}, nu {nu}: {other:?}"),
        }
    }
    assert!(super::fits_32_bit_indices(&mpc_like_ocp(30)).is_ok());
}

/// From a warm start the finiteness of the entries is read off the residuals at the start
/// instead of checked entry by entry before it: a non-finite entry anywhere (each block and
/// cost vector, on the diagonal, off it, in the last stages) is refused with
/// `OcpQp::validate`'s own error, and the refusal leaves the warm start as a refusal before
/// the set-up would: the solves after it give the bits of a backend that never saw the bad
/// problem, with and without a pending roll-out of the last state after a shift (and with
/// the shifts of the steps after the refusal).
#[test]
fn a_non_finite_entry_is_refused_from_a_warm_start_as_by_validate() {
    type Defect = fn(&mut OcpQp, f64);
    let defects: [(&str, Defect); 12] = [
        ("a", |o, v| o.stages[3].a[10] = v),
        ("b", |o, v| o.stages[1].b[4] = v),
        ("q_mat diagonal", |o, v| o.stages[2].q_mat[0] = v),
        ("q_mat zero entry", |o, v| {
            let n = o.stages[2].nx;
            o.stages[2].q_mat[3 * n + 5] = v;
            o.stages[2].q_mat[5 * n + 3] = v;
        }),
        ("s_mat", |o, v| o.stages[4].s_mat[7] = v),
        ("r_mat", |o, v| o.stages[1].r_mat[4] = v),
        ("q_vec of the last stage", |o, v| {
            let last = o.len() - 1;
            o.stages[last].q_vec[2] = v;
        }),
        ("r_vec", |o, v| o.stages[0].r_vec[1] = v),
        ("b_vec of the stage before the last", |o, v| {
            let k = o.len() - 2;
            o.stages[k].b_vec[8] = v;
        }),
        ("c", |o, v| o.stages[2].c[1] = v),
        ("ds", |o, v| o.stages[3].ds[2] = v),
        ("z_quad", |o, v| o.stages[1].z_quad[0] = v),
    ];
    let ocp = mpc_shaped(17, 8);
    let mut next_ocp = ocp.clone();
    for st in &mut next_ocp.stages {
        for v in st.q_vec.iter_mut() {
            *v += 0.01;
        }
    }
    let bits = |s: &QpSolution| {
        let b = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        (s.status, s.iterations, b(&s.x), b(&s.y))
    };
    for shift in [false, true] {
        for (what, defect) in defects {
            for bad_value in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                let mut bad = ocp.clone();
                defect(&mut bad, bad_value);
                let want = bad.validate().expect_err("a non-finite entry");
                let mut clean = RiccatiBackend::new(QpSettings::default()).unwrap();
                let mut refused = RiccatiBackend::new(QpSettings::default()).unwrap();
                for b in [&mut clean, &mut refused] {
                    b.solve_ocp(&ocp).unwrap();
                    b.solve_ocp(&ocp).unwrap();
                    if shift {
                        b.shift_warm_start();
                    }
                }
                let got = refused.solve_ocp(&bad).expect_err(what);
                assert_eq!(got.to_string(), want.to_string(), "{what} = {bad_value}");
                assert_eq!(refused.stats().updates, clean.stats().updates, "{what}");
                for problem in [&next_ocp, &ocp] {
                    if shift {
                        // As the MPC's next step would: the warm start moves on again.
                        clean.shift_warm_start();
                        refused.shift_warm_start();
                    }
                    let (a, b) = (clean.solve_ocp(problem), refused.solve_ocp(problem));
                    assert_eq!(
                        bits(&a.unwrap()),
                        bits(&b.unwrap()),
                        "{what} = {bad_value}, shift {shift}: after the refusal"
                    );
                }
            }
        }
    }
}
/// Stages of assorted shapes: nx = 0 / nu = 0 in the middle, unbounded general rows, soft
/// rows with one or no finite side. `dense`: every block entry nonzero.
fn odd_shaped(seed: u64, dense: bool) -> OcpQp {
    let mut r = seed;
    let dims: [(usize, usize, usize, usize); 7] = [
        (0, 2, 1, 1),
        (3, 0, 2, 2),
        (2, 2, 2, 2),
        (0, 1, 1, 0),
        (2, 1, 0, 2),
        (3, 2, 2, 1),
        (3, 0, 1, 2),
    ];
    let n = dims.len();
    let mut stages = Vec::new();
    for k in 0..n {
        let (nx, nu, ng, ns) = dims[k];
        let nx1 = if k + 1 < n { dims[k + 1].0 } else { 0 };
        let mut st = OcpStage::new(nx, nu, nx1, ng, ns);
        let fill = |v: &mut [f64], scale: f64, r: &mut u64| {
            for (i, x) in v.iter_mut().enumerate() {
                if dense || i % 3 == 0 {
                    *x = scale * next(r);
                }
            }
        };
        for i in 0..nx {
            st.q_mat[i * nx + i] = 2.0 + next(&mut r).abs();
            st.q_vec[i] = next(&mut r);
        }
        for i in 0..nx {
            for j in 0..i {
                if dense || (i + j) % 2 == 1 {
                    let v = 0.05 * next(&mut r);
                    st.q_mat[i * nx + j] = v;
                    st.q_mat[j * nx + i] = v;
                }
            }
        }
        for i in 0..nu {
            st.r_mat[i * nu + i] = 1.0 + next(&mut r).abs();
            st.r_vec[i] = next(&mut r);
            st.lbu[i] = -1.0;
            if i % 2 == 0 {
                st.ubu[i] = 1.0;
            }
        }
        for i in 0..nu {
            for j in 0..i {
                if dense {
                    let v = 0.05 * next(&mut r);
                    st.r_mat[i * nu + j] = v;
                    st.r_mat[j * nu + i] = v;
                }
            }
        }
        fill(&mut st.s_mat, 0.05, &mut r);
        fill(&mut st.a, 0.3, &mut r);
        for i in 0..nx1.min(nx) {
            st.a[i * nx + i] = 1.0;
        }
        fill(&mut st.b, 0.5, &mut r);
        fill(&mut st.b_vec, 0.1, &mut r);
        for i in 0..nx {
            if i % 2 == 1 {
                st.lbx[i] = -5.0;
                st.ubx[i] = 5.0;
            } else if i % 3 == 0 {
                st.ubx[i] = 5.0;
            }
        }
        fill(&mut st.c, 1.0, &mut r);
        fill(&mut st.d, 1.0, &mut r);
        for g in 0..ng {
            if g == 0 {
                st.lg[g] = -2.0;
                st.ug[g] = 2.0;
            }
            // g == 1: both sides infinite (no row).
        }
        fill(&mut st.cs, 1.0, &mut r);
        fill(&mut st.ds, 1.0, &mut r);
        for j in 0..ns {
            if j == 0 {
                st.ls[j] = -0.5;
            }
            // j == 1: only the slack's own row.
            st.z_lin[j] = 1.0 + next(&mut r).abs();
            st.z_quad[j] = 0.5;
        }
        stages.push(st);
    }
    let o = OcpQp { stages };
    o.validate().unwrap();
    o
}

/// Block `b` (0..14, the order of `ocp::finite_blocks`) of `st`, with its name.
fn block_mut(st: &mut OcpStage, b: usize) -> (&'static str, &mut Vec<f64>) {
    match b {
        0 => ("q_mat", &mut st.q_mat),
        1 => ("s_mat", &mut st.s_mat),
        2 => ("r_mat", &mut st.r_mat),
        3 => ("q_vec", &mut st.q_vec),
        4 => ("r_vec", &mut st.r_vec),
        5 => ("a", &mut st.a),
        6 => ("b", &mut st.b),
        7 => ("b_vec", &mut st.b_vec),
        8 => ("c", &mut st.c),
        9 => ("d", &mut st.d),
        10 => ("cs", &mut st.cs),
        11 => ("ds", &mut st.ds),
        12 => ("z_lin", &mut st.z_lin),
        _ => ("z_quad", &mut st.z_quad),
    }
}

/// A solution's status, iterations and the bits of its numbers.
fn sol_bits(s: &QpSolution) -> (QpStatus, usize, u64, Vec<u64>, Vec<u64>) {
    let b = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    (
        s.status,
        s.iterations as usize,
        s.objective.to_bits(),
        b(&s.x),
        b(&s.y),
    )
}

/// An operation on a backend after a refusal, with the solution it gives if any.
type Operation = dyn Fn(&mut RiccatiBackend) -> Option<QpSolution>;

/// Puts a backend into start state `kind` (0..6) on `ocp`.
fn start_state(b: &mut RiccatiBackend, ocp: &OcpQp, kind: usize) {
    let s = b.solve_ocp(ocp).unwrap();
    assert!(s.status.is_usable(), "{:?}", s.status);
    match kind {
        0 => {
            b.solve_ocp(ocp).unwrap();
        }
        1 => {
            b.solve_ocp(ocp).unwrap();
            b.shift_warm_start();
        }
        2 => b.set_initial_guess(&vec![0.0; ocp.nvar()]),
        3 => {
            b.set_initial_guess(&s.x);
            b.shift_warm_start();
        }
        4 => {
            b.solve_ocp(ocp).unwrap();
            b.prepare_ocp(ocp).unwrap();
        }
        5 => {
            b.solve_ocp(ocp).unwrap();
            b.shift_warm_start();
            b.prepare_ocp(ocp).unwrap();
        }
        _ => unreachable!(),
    }
}

/// Every position of every block of every stage, set to NaN or ±∞, is refused with
/// `validate`'s own error from each kind of start (warm, warm and shifted, a primal guess, a
/// guess and a shift, an undone preparation with and without a shift), with fixed and generic
/// kernels, on problems with odd shapes (stages without states or inputs in the middle,
/// general rows without a finite bound, soft rows with one finite side or none, dense blocks).
/// Afterwards the backend is as after a plain `validate` refusal, and the next operations
/// (shift and solve, prepare and prepared solve, shifts around a preparation, a plain solve)
/// give the same bits. Written by the review of the deferred finiteness check.
#[test]
fn every_non_finite_entry_is_refused_from_any_start_and_leaves_no_trace() {
    let problems = [
        ("mpc_shaped", mpc_shaped(3, 5)),
        ("odd sparse", odd_shaped(11, false)),
        ("odd dense", odd_shaped(12, true)),
        ("mpc_like", mpc_like_ocp(4)),
    ];
    let mut refusals = 0usize;
    for (pname, ocp) in &problems {
        let mut next_ocp = ocp.clone();
        for st in &mut next_ocp.stages {
            for v in st.q_vec.iter_mut() {
                *v += 0.01;
            }
        }
        let mut measured = ocp.clone();
        for v in measured.stages[0].b_vec.iter_mut() {
            *v += 0.02;
        }
        for generic in [false, true] {
            for kind in 0..6 {
                let what0 = format!("{pname} kind {kind} generic {generic}");
                let mut clean = RiccatiBackend::new(QpSettings::default()).unwrap();
                let mut refused = RiccatiBackend::new(QpSettings::default()).unwrap();
                clean.force_generic_kernels = generic;
                refused.force_generic_kernels = generic;
                start_state(&mut clean, ocp, kind);
                start_state(&mut refused, ocp, kind);
                // The clean one gets a plain validate refusal (which undoes a preparation).
                let mut plain_bad = ocp.clone();
                plain_bad.stages[0].lbu.clear();
                assert!(clean.solve_ocp(&plain_bad).is_err());
                for k in 0..ocp.len() {
                    for blk in 0..14 {
                        let len = block_mut(&mut ocp.clone().stages[k], blk).1.len();
                        for i in 0..len {
                            for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                                let mut bad = ocp.clone();
                                let (name, m) = block_mut(&mut bad.stages[k], blk);
                                m[i] = v;
                                // Q and R kept symmetric: the one-pass check's path.
                                if blk == 0 || blk == 2 {
                                    let n = if blk == 0 {
                                        bad.stages[k].nx
                                    } else {
                                        bad.stages[k].nu
                                    };
                                    let (a, c) = (i / n, i % n);
                                    let (_, m) = block_mut(&mut bad.stages[k], blk);
                                    m[c * n + a] = v;
                                }
                                let want = bad.validate().expect_err("non-finite");
                                match refused.solve_ocp(&bad) {
                                    Err(e) => assert_eq!(e.to_string(), want.to_string()),
                                    Ok(s) => panic!(
                                        "{what0}: stage {k} {name}[{i}] = {v} solved: {:?}",
                                        s.status
                                    ),
                                }
                                refusals += 1;
                            }
                        }
                    }
                }
                let what = what0.as_str();
                assert_eq!(clean.guess, refused.guess, "{what}: guess");
                assert_eq!(clean.has_guess, refused.has_guess, "{what}");
                assert_eq!(clean.dual_warm, refused.dual_warm, "{what}");
                assert_eq!(clean.roll_out_last, refused.roll_out_last, "{what}");
                assert_eq!(
                    clean.prepared.is_some(),
                    refused.prepared.is_some(),
                    "{what}"
                );
                assert_eq!(clean.stats().updates, refused.stats().updates, "{what}");
                assert_eq!(clean.stats().rebuilds, refused.stats().rebuilds, "{what}");
                // The next operations, bit for bit.
                let mut ops: Vec<Box<Operation>> = Vec::new();
                let (o1, o2, o3) = (ocp.clone(), next_ocp.clone(), measured.clone());
                ops.push(Box::new(move |b| {
                    b.shift_warm_start();
                    Some(b.solve_ocp(&o2).unwrap())
                }));
                let o = o1.clone();
                ops.push(Box::new(move |b| {
                    b.prepare_ocp(&o).unwrap();
                    None
                }));
                ops.push(Box::new(move |b| Some(b.solve_ocp_prepared(&o3).unwrap())));
                let o = o1.clone();
                ops.push(Box::new(move |b| {
                    b.shift_warm_start();
                    b.prepare_ocp(&o).unwrap();
                    b.shift_warm_start();
                    Some(b.solve_ocp(&o).unwrap())
                }));
                let o = o1.clone();
                ops.push(Box::new(move |b| Some(b.solve_ocp(&o).unwrap())));
                for (j, op) in ops.iter().enumerate() {
                    let (a, b) = (op(&mut clean), op(&mut refused));
                    assert_eq!(
                        a.as_ref().map(sol_bits),
                        b.as_ref().map(sol_bits),
                        "{what}: op {j}"
                    );
                }
                // And from the refused state directly, the first solve being the very next.
                let mut c2 = RiccatiBackend::new(QpSettings::default()).unwrap();
                let mut r2 = RiccatiBackend::new(QpSettings::default()).unwrap();
                c2.force_generic_kernels = generic;
                r2.force_generic_kernels = generic;
                start_state(&mut c2, ocp, kind);
                start_state(&mut r2, ocp, kind);
                let mut bad = ocp.clone();
                let last = bad.len() - 1;
                if bad.stages[last].q_vec.is_empty() {
                    bad.stages[1].a[0] = f64::NAN;
                } else {
                    bad.stages[last].q_vec[0] = f64::NAN;
                }
                assert!(r2.solve_ocp(&bad).is_err());
                assert!(c2.solve_ocp(&plain_bad).is_err());
                for op in [0usize, 4] {
                    let (a, b) = (ops[op](&mut c2), ops[op](&mut r2));
                    assert_eq!(
                        a.as_ref().map(sol_bits),
                        b.as_ref().map(sol_bits),
                        "{what}: direct op {op}"
                    );
                }
            }
        }
    }
    assert!(refusals > 70_000, "{refusals} refusals checked");
}

/// The warm-start shift's row matching (`StageWs::shift_from`, one merge over the two
/// stages' rows in `Row::order`) finds what a search of the next stage's rows for the same
/// kind, index and side finds, for every pair of the 256 patterns of finite bounds of a stage
/// with one bound pair of each kind and on problems with several components per kind and
/// changing stage shapes; and `StageWs::new` lays the rows out in strictly increasing
/// `Row::order`.
#[test]
fn the_shift_matches_rows_as_a_search_would() {
    let check = |ocp: &OcpQp, what: &str| {
        let ws = super::Workspace::new(ocp);
        for w in &ws.stages {
            assert!(
                w.rows.windows(2).all(|p| p[0].order() < p[1].order()),
                "{what}"
            );
        }
        for (k, pair) in ws.stages.windows(2).enumerate() {
            let (cur, next) = (&pair[0], &pair[1]);
            for (r, &from) in cur.rows.iter().zip(&cur.shift_from) {
                let searched = next
                    .rows
                    .iter()
                    .position(|q| q.kind == r.kind && q.idx == r.idx && q.sign == r.sign)
                    .map_or(super::NO_ROW, |j| j as u32);
                assert_eq!(from, searched, "{what}, stage {k}, row {r:?}");
            }
        }
    };
    for a in 0..256 {
        for b in 0..256 {
            let ocp = OcpQp {
                stages: vec![
                    with_bound_pattern(OcpStage::new(1, 1, 1, 1, 1), a),
                    with_bound_pattern(OcpStage::new(1, 1, 0, 1, 1), b),
                ],
            };
            check(&ocp, &format!("patterns {a:08b} -> {b:08b}"));
        }
    }
    // Several components per kind, and stages of different shapes one after the other.
    check(&mpc_shaped(3, 5), "mpc_shaped");
    check(&mpc_like_ocp(6), "mpc_like_ocp");
    check(&odd_shaped(11, false), "odd_shaped");
    check(&odd_shaped(12, true), "odd_shaped, dense");
}

/// The step to the boundary never reaches it: at a complementarity $\mu$ at rounding, zero or
/// below zero in rounding, $1 - \mu$ would be 1 or more and put the blocking slack or
/// multiplier on the boundary or past it (the fraction is capped below 1); near the solution
/// the fraction is $1 - \mu$, away from it 0.995.
#[test]
fn the_step_fraction_stops_short_of_the_boundary_for_every_mu() {
    let eps = 1e-6;
    for mu in [1e-7, 1e-9] {
        assert_eq!(super::step_fraction(mu, eps), 1.0 - mu);
    }
    for mu in [2e-6, 1.0, f64::NAN] {
        assert_eq!(super::step_fraction(mu, eps), super::STEP_FRACTION, "{mu}");
    }
    for mu in [1e-12, 1e-17, 5e-324, 0.0, -0.0, -1e-17, -1.0] {
        let frac = super::step_fraction(mu, eps);
        assert!((super::STEP_FRACTION..1.0).contains(&frac), "{mu}: {frac}");
        // A blocking entry t with the direction dt: the step α_max = t / -dt times the
        // fraction leaves it positive.
        for (t, dt) in [
            (1.0, -1.0),
            (1e-3, -1e-3),
            (0.3, -0.7),
            (1e-12, -5.0),
            (7.0, -1e-9),
        ] {
            let a = frac * (t / -dt);
            assert!(t + a * dt > 0.0, "mu {mu}, t {t}, dt {dt}: {}", t + a * dt);
        }
    }
}
