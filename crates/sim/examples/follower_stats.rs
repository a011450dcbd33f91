//! Print how the baseline follower does on every course and configuration.
//!
//! `cargo run --release -p fastslow-sim --example follower_stats`

use fastslow_sim::{Configuration, Course, Plant, PlantConfig, PurePursuit, simulate_run};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("course    configuration        finished  time(s)  mean v  rms e_c  max e_c");
    for name in Course::NAMES {
        let course = Course::by_name(name)?;
        for c in Configuration::ALL {
            let cfg = PlantConfig {
                configuration: c,
                seed: 7,
                ..PlantConfig::default()
            };
            let mut plant = Plant::new(&course, cfg)?;
            let follower = PurePursuit::new(if name == "offroad" { 2.0 } else { 1.5 });
            let log = simulate_run(&mut plant, &follower, 1, 300.0)?;
            println!(
                "{name:9} {:20} {:8}  {:7.1}  {:6.2}  {:7.3}  {:7.3}",
                c.name(),
                log.finished,
                plant.time(),
                log.mean_speed,
                log.rms_lateral_error,
                log.max_lateral_error
            );
        }
    }
    Ok(())
}
