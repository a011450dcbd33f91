//! Getting started with `fastslow-mpc`: one closed-loop run of the tube MPC on the simulated
//! Grizzly (loaded, turn-rate commands × 0.7) around the paper's circle, with a learner
//! (`fast` adaptation, or any name of `fastslow_learn::LEARNER_NAMES`) giving the model each step.
//!
//! `cargo run --release -p fastslow-mpc --example mpc_getting_started [learner] [osqp|clarabel|riccati]`

use fastslow_dynamics::{DT, Input, State};
use fastslow_learn::{ActuatorSample, LearnerConfig, ModelQuery, learner_by_name};
use fastslow_mpc::{MpcConfig, MpcController};
use fastslow_sim::{Configuration, Course, Plant, PlantConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let name = std::env::args().nth(1).unwrap_or_else(|| "fast".into());
    let backend = std::env::args().nth(2).unwrap_or_else(|| "osqp".into());
    let course = Course::circle();
    let plant_cfg = PlantConfig {
        configuration: Configuration::LoadedUndersteer,
        seed: 1,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(&course, plant_cfg)?;

    // The learner (static prior of the nominal Grizzly) and the controller (paper settings,
    // 2 m/s desired) following the course's path.
    let mut learner = learner_by_name(&name, &LearnerConfig::default())?;
    let config = MpcConfig {
        backend,
        ..MpcConfig::paper()
    };
    let horizon_m = config.desired_speed * config.horizon as f64 * DT;
    let mut mpc = MpcController::new(config, course.path().clone())?;
    // The upcoming section the learner is asked about: the vertices the horizon covers.
    let upcoming = (horizon_m / course.path().mean_spacing()).ceil() as u32;

    // Set the solver up and make a first plan before the first measurement.
    let query0 = ModelQuery {
        vertex: Some(0),
        upcoming,
    };
    mpc.warm_up(&plant.measure(), &learner.model(&query0)?)?;
    learner.start_run();

    let (mut lateral, mut fallbacks, mut slack_steps) = (Vec::new(), 0, 0);
    let mut previous: Option<(State, Input, u32)> = None;
    while !plant.finished() && plant.time() < 60.0 {
        let m = plant.measure();
        let vertex = plant.current_vertex() as u32;
        // 1. Tell the learner what the last command did: x = [cmd, rate], y = rate change / dt.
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
        // 2. Ask it for the model of the section ahead, 3. solve the tube MPC, 4. apply.
        let model = learner.model(&ModelQuery {
            vertex: Some(vertex),
            upcoming,
        })?;
        let out = mpc.step(&m, &model)?;
        plant.step(out.command)?;
        previous = Some((m, out.command, vertex));
        lateral.push(plant.lateral_error());
        fallbacks += usize::from(out.fallback);
        slack_steps += usize::from(out.slack_used > 1e-3);
    }
    learner.finish_run();

    let rms = (lateral.iter().map(|e| e * e).sum::<f64>() / lateral.len() as f64).sqrt();
    let max = lateral.iter().fold(0.0f64, |a, e| a.max(e.abs()));
    let stats = mpc.stats();
    println!(
        "learner {name}, backend {}: {} steps ({:.1} s), finished {}",
        mpc.backend_name(),
        lateral.len(),
        plant.time(),
        plant.finished()
    );
    println!("true lateral error: RMS {rms:.3} m, max {max:.3} m");
    println!(
        "fallback steps {fallbacks}, steps using contouring slack {slack_steps}, QP steps {}",
        stats.steps
    );
    Ok(())
}
