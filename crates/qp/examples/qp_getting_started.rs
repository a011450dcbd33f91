//! Getting started with `fastslow-qp`: one small optimal-control QP, solved by every backend of
//! [`fastslow_qp::BACKEND_NAMES`], then re-solved from another initial state (an in-place update).
//!
//! `cargo run --release -p fastslow-qp --example qp_getting_started`

use fastslow_qp::{BACKEND_NAMES, OcpQp, OcpStage, QpSettings, backend_by_name};

/// Steer a cart (position p, speed s; input: acceleration a, |a| <= 1) from p = `p0` at rest to
/// the origin in N = 20 steps of 0.1 s: min sum (p^2 + 0.1 s^2 + 0.01 a^2) / 2 subject to the
/// dynamics. Stage 0 has no state variables (the measured state is folded into b_0).
fn cart_problem(p0: f64) -> OcpQp {
    let (n, dt) = (20, 0.1);
    let mut stages = Vec::with_capacity(n + 1);
    // Stage 0: x_1 = A x_0 + B a_0 with x_0 = [p0, 0] known, so x_1 = b_0 + B a_0.
    let mut s0 = OcpStage::new(0, 1, 2, 0, 0);
    (s0.r_mat, s0.b, s0.b_vec) = (vec![0.01], vec![0.0, dt], vec![p0, 0.0]);
    (s0.lbu, s0.ubu) = (vec![-1.0], vec![1.0]);
    stages.push(s0);
    for k in 1..=n {
        let last = k == n;
        // Dense blocks, row-major: Q (2x2), A (2x2), B (2x1); the last stage has no input.
        let mut s = OcpStage::new(2, usize::from(!last), if last { 0 } else { 2 }, 0, 0);
        s.q_mat = vec![1.0, 0.0, 0.0, 0.1];
        if !last {
            (s.r_mat, s.a, s.b) = (vec![0.01], vec![1.0, dt, 0.0, 1.0], vec![0.0, dt]);
            (s.lbu, s.ubu) = (vec![-1.0], vec![1.0]);
        }
        stages.push(s);
    }
    OcpQp { stages }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let problem = cart_problem(1.0);
    // The same problem in the general sparse form min 1/2 z'Pz + q'z s.t. l <= Az <= u.
    let sparse = problem.to_qp_problem()?;
    println!("{} variables, {} constraint rows", sparse.n(), sparse.m());
    println!(
        "backend   status   iterations  a_0      objective   then p0 = 0.05: a_0, set-ups/updates"
    );
    for name in BACKEND_NAMES {
        // Every backend sits behind the same `QpBackend` trait, chosen by name at run time; a
        // backend says what input it takes through `capabilities()` (never by its name).
        let mut backend = backend_by_name(name, QpSettings::default())?;
        let sol = backend.solve_ocp(&problem)?;
        // The solver's outcome is a status, not an error: check it before using `x`.
        assert!(sol.status.is_usable(), "{name}: {}", sol.status.name());
        let a0 = sol.x[problem.var_offsets(0).u];
        // The controller's case: same shape, new values; the backend updates in place.
        let again = backend.solve_ocp(&cart_problem(0.05))?;
        let stats = backend.stats();
        println!(
            "{name:9} {:8} {:10}  {a0:+.4}  {:.6}    {:+.4}, {}/{} (sparse input: {})",
            sol.status.name(),
            sol.iterations,
            sol.objective,
            again.x[problem.var_offsets(0).u],
            stats.rebuilds,
            stats.updates,
            backend.capabilities().sparse
        );
    }
    Ok(())
}
