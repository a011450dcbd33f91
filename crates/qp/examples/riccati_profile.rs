//! A fixed amount of Riccati work for instruction counting (`valgrind --tool=callgrind`):
//! solves `synthetic::mpc_like_ocp(30)` and a copy with a changed linear cost alternately, as
//! the `qp_three_backends/riccati/30` bench does, and prints the iterations per solve.
//!
//! `cargo run --release -p fastslow-qp --example riccati_profile [solves]`

use fastslow_qp::synthetic::mpc_like_ocp;
use fastslow_qp::{QpBackend, QpSettings, QpSolution, RiccatiBackend};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let solves: usize = std::env::args()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or(100);
    let a = mpc_like_ocp(30);
    let mut b = a.clone();
    for st in &mut b.stages {
        for (i, q) in st.q_vec.iter_mut().enumerate() {
            *q += 0.05 * (0.7 * i as f64).sin();
        }
    }
    let problems = [a, b];
    let mut backend = RiccatiBackend::new(QpSettings::default())?;
    let mut out = QpSolution::unsolved();
    let mut iterations = 0;
    for i in 0..solves {
        backend.solve_ocp_into(&problems[i % 2], &mut out)?;
        if !out.status.is_usable() {
            return Err(format!("solve {i}: {:?}", out.status).into());
        }
        iterations += out.iterations;
    }
    println!(
        "{solves} solves, {:.2} iterations per solve, last objective {:.9}",
        iterations as f64 / solves as f64,
        out.objective
    );
    Ok(())
}
