//! Getting started with `fastslow-learn`: learners observe two runs of the simulated Grizzly
//! (loaded, turn-rate commands × 0.7, driven by the measurement-only pure-pursuit follower) and
//! hand out a model of both actuators for the section of path ahead.
//!
//! `cargo run --release -p fastslow-learn --example learner_getting_started`

use fastslow_dynamics::{ActuatorModel, DT, Input, State};
use fastslow_learn::{ActuatorSample, LearnerConfig, ModelQuery, learner_by_name};
use fastslow_sim::{Configuration, Course, Plant, PlantConfig, PurePursuit};

/// Gain $K$ and time constant $\tau$ of a model's weights, inverting the zero-order-hold
/// discretisation of `fastslow_learn::config::zoh_weights`: $\mathbf w = [(1-a)K, -(1-a)]/dt$,
/// $a = e^{-dt/\tau}$.
fn gain_tau(m: &ActuatorModel) -> (f64, f64) {
    let a = 1.0 + m.w[1] * DT;
    (-m.w[0] / m.w[1], -DT / a.ln())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let course = Course::circle();
    // The defaults are the paper's: a static prior of the nominal Grizzly on concrete, N0 = 100.
    let cfg = LearnerConfig::default();
    // The horizon covers about 12 vertices (3 s at 1.5 m/s is 4.5 m, vertices 0.4 m apart).
    let upcoming = 12;
    println!("learner   run  vertex  K_v    K_omega  tau_omega  sigma_omega^2");
    for name in ["static", "fast", "fastslow"] {
        let mut learner = learner_by_name(name, &cfg)?;
        for run in 1..=2u64 {
            let config = PlantConfig {
                configuration: Configuration::LoadedUndersteer,
                seed: run,
                ..PlantConfig::default()
            };
            let mut plant = Plant::new(&course, config)?;
            let mut follower = PurePursuit::new(1.5);
            learner.start_run();
            // The previous step's measurement, command and vertex: with this step's measurement
            // they make one sample, x = [command, rate], y = (rate change) / dt.
            let mut previous: Option<(State, Input, u32)> = None;
            while !plant.finished() && plant.time() < 60.0 {
                let m = plant.measure();
                if let Some((pm, pu, pv)) = previous {
                    let sample = ActuatorSample::from_measurements(
                        Some(pv),
                        pu[0],
                        pm[3],
                        m[3],
                        pu[1],
                        pm[4],
                        m[4],
                        DT,
                    );
                    learner.observe(&sample)?;
                }
                let vertex = plant.current_vertex() as u32;
                // What the controller would ask for at each step: the model of the section
                // `vertex ..= vertex + upcoming` (printed here twice per run).
                if plant.steps() == 30 || plant.steps() == 250 {
                    let model = learner.model(&ModelQuery {
                        vertex: Some(vertex),
                        upcoming,
                    })?;
                    let (kv, _) = gain_tau(&model.v);
                    let (kw, tw) = gain_tau(&model.omega);
                    let nv = model.omega.noise_var;
                    println!(
                        "{name:9} {run:3}  {vertex:6}  {kv:.3}  {kw:.3}    {tw:.3}      {nv:.5}"
                    );
                }
                let u = follower.command(course.path(), &m);
                plant.step(u)?;
                previous = Some((m, u, vertex));
            }
            // The run's data become experience that long-term learning can select from.
            learner.finish_run();
        }
    }
    // The truth the learners do not see: the plant's parameters on this course and configuration.
    let plant = Plant::new(
        &course,
        PlantConfig {
            configuration: Configuration::LoadedUndersteer,
            ..PlantConfig::default()
        },
    )?;
    let p = plant.true_params();
    let steer = Configuration::LoadedUndersteer.steer_factor();
    println!(
        "true plant: K_v {:.3}, K_omega {:.3} at 1.5 m/s (x {steer} steer factor), tau_omega {:.3}",
        p.v_gain,
        p.omega_gain_at(1.5) * steer,
        p.omega_tau
    );
    Ok(())
}
