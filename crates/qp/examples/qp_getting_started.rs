//! Getting started with `fastslow-qp`: one small QP, solved by every backend of
//! [`fastslow_qp::BACKEND_NAMES`], then re-solved with new values (an in-place update).
//!
//! `cargo run --release -p fastslow-qp --example qp_getting_started`

use fastslow_qp::{BACKEND_NAMES, CscMatrix, QpProblem, QpSettings, backend_by_name};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // min 1/2 z^T P z + q^T z  s.t.  l <= A z <= u, with
    //   P = [[4, 1], [1, 2]] (only the upper triangle is stored), q = [1, 1],
    //   z1 + z2 = 1 (an equality: l = u), 0 <= z1 <= 0.7, 0 <= z2 <= 0.7.
    // Matrices are compressed sparse column, built here from (row, column, value) triplets.
    let p = CscMatrix::from_triplets(2, 2, &[(0, 0, 4.0), (0, 1, 1.0), (1, 1, 2.0)])?;
    let a = CscMatrix::from_triplets(3, 2, &[(0, 0, 1.0), (0, 1, 1.0), (1, 0, 1.0), (2, 1, 1.0)])?;
    let mut problem = QpProblem {
        p,
        q: vec![1.0, 1.0],
        a,
        l: vec![1.0, 0.0, 0.0],
        u: vec![1.0, 0.7, 0.7],
    };
    // Known solution: z = [0.3, 0.7], objective 1.88.
    println!("backend   status  iterations  z                 objective");
    for name in BACKEND_NAMES {
        // Every backend sits behind the same `QpBackend` trait, chosen by name at run time.
        let mut backend = backend_by_name(name, QpSettings::default())?;
        let sol = backend.solve(&problem)?;
        // The solver's outcome is a status, not an error: check it before using `x`.
        assert!(sol.status.is_usable(), "{name}: {}", sol.status.name());
        println!(
            "{name:9} {:7} {:10}  [{:.4}, {:.4}]  {:.6}",
            sol.status.name(),
            sol.iterations,
            sol.x[0],
            sol.x[1],
            sol.objective
        );

        // MPC solves the same-shaped QP every step: change the values, keep the pattern, and
        // the backend updates its set-up in place instead of rebuilding it.
        problem.q = vec![1.0, -1.0];
        let again = backend.solve(&problem)?;
        let stats = backend.stats();
        println!(
            "{name:9} {:7} {:10}  [{:.4}, {:.4}]  {:.6}  (q changed: {} set-up, {} update)",
            again.status.name(),
            again.iterations,
            again.x[0],
            again.x[1],
            again.objective,
            stats.rebuilds,
            stats.updates
        );
        problem.q = vec![1.0, 1.0];
    }
    Ok(())
}
