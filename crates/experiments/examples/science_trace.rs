//! Diagnostics of the learners inside the closed loop (issue #10 item 4): for every control step
//! of a closed-loop scenario, the rotational model handed to the MPC and how well it predicts
//! what the robot then did over the horizon.
//!
//! ```text
//! cargo run --release -p fastslow-experiments --example science_trace -- \
//!     SCENARIO.toml REPLICATES LEARNER[,LEARNER..] > trace.csv
//! ```
//!
//! One CSV row per step: `learner, setting, replicate, run, vertex, lateral_m, k_omega, tau_omega,
//! pred1_err, predh_rmse, accepted, fit_points` where `k_omega` = $-w_0/w_1$ is the model's
//! steady-state yaw gain, `tau_omega` its time constant, `pred1_err` the one-step error of
//! $\dot\omega$ (rad/s²) on the next measured sample, and `predh_rmse` the RMS error of $\omega$
//! (rad/s) predicted open loop over the horizon from the measured $\omega_k$ with the commands
//! the controller then applied (steps beyond the run's end are left out). Units run in
//! sequence; no result is written anywhere but stdout.

use std::path::Path;

use fastslow_dynamics::DT;
use fastslow_experiments::Scenario;
use fastslow_experiments::drive::{StepTrace, run_closed_loop_unit_traced};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        return Err("usage: science_trace SCENARIO.toml REPLICATES LEARNER[,LEARNER..]".into());
    }
    let scenario = Scenario::load(Path::new(&args[1]))?;
    let replicates: u32 = args[2].parse()?;
    let learners: Vec<&str> = args[3].split(',').collect();
    let horizon = 30usize;
    println!(
        "learner,setting,replicate,run,vertex,lateral_m,k_omega,tau_omega,pred1_err,predh_rmse,accepted,fit_points"
    );
    for unit in scenario.units() {
        if unit.replicate >= replicates || !learners.contains(&unit.learner.as_str()) {
            continue;
        }
        let mut steps: Vec<StepTrace> = Vec::new();
        let out = run_closed_loop_unit_traced(&scenario, &unit, &mut |t| steps.push(*t))?;
        let mut k = 0usize;
        for run in &out.runs {
            let n = run.lateral_error.len();
            let tr = &steps[k..k + n];
            k += n;
            for (j, t) in tr.iter().enumerate() {
                let w = t.model.omega.w;
                let k_omega = -w[0] / w[1];
                let a = 1.0 + w[1] * DT;
                let tau = if a > 0.0 && a < 1.0 {
                    -DT / a.ln()
                } else {
                    f64::NAN
                };
                let (mut pred1, mut se, mut cnt) = (f64::NAN, 0.0, 0usize);
                let mut om = t.measured[4];
                for h in 0..horizon {
                    let Some(next) = tr.get(j + h + 1) else { break };
                    let u = tr[j + h].command[1];
                    let rate = w[0] * u + w[1] * om;
                    if h == 0 {
                        pred1 = rate - (next.measured[4] - t.measured[4]) / DT;
                    }
                    om += DT * rate;
                    se += (om - next.measured[4]).powi(2);
                    cnt += 1;
                }
                let predh = if cnt > 0 {
                    (se / cnt as f64).sqrt()
                } else {
                    f64::NAN
                };
                println!(
                    "{},{},{},{},{},{:.6},{:.5},{:.5},{:.6},{:.6},{},{:.2}",
                    unit.learner,
                    unit.setting,
                    unit.replicate,
                    run.run,
                    t.vertex,
                    run.lateral_error[j],
                    k_omega,
                    tau,
                    pred1,
                    predh,
                    t.omega_accepted,
                    t.omega_fit_points
                );
            }
        }
    }
    Ok(())
}
