//! Fig. 7 style picture of five baseline pure-pursuit traverses of the off-road course (a
//! stand-in for the MPC until the closed loop is wired): exercises the figure on the real 175 m
//! geometry.
//!
//! `cargo run --release -p fastslow-experiments --example fig7_follower -- OUT_DIR`

use std::path::PathBuf;

use fastslow_experiments::Scenario;
use fastslow_experiments::closed_loop::{ClosedLoopRun, ClosedLoopUnit, fig7_data};
use fastslow_experiments::plot::fig7_paths;
use fastslow_sim::{Course, Plant, PlantConfig, PurePursuit, simulate_run};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: fig7_follower OUT_DIR")?,
    );
    let s = Scenario::builtin("fig7")?;
    let course = Course::by_name(&s.course)?;
    let path = course.path();
    let mut unit = ClosedLoopUnit {
        learner: "pure pursuit (baseline)".into(),
        ..ClosedLoopUnit::default()
    };
    for run in 1..=s.runs {
        let cfg = PlantConfig {
            seed: s.plant_seed(0, run),
            ..PlantConfig::default()
        };
        let mut plant = Plant::new(&course, cfg)?;
        let log = simulate_run(&mut plant, &PurePursuit::new(s.desired_speed()), run, 600.0)?;
        let mut r = ClosedLoopRun {
            run,
            config: "nominal".into(),
            finished: log.finished,
            ..ClosedLoopRun::default()
        };
        for smp in &log.samples {
            let p = nalgebra::Vector2::new(smp.x, smp.y);
            let d = path.project(&p, path.arc_length_at(smp.vertex));
            r.vertex.push(smp.vertex as u32);
            r.lateral_error.push(path.lag_contouring(&p, d).e_c);
            r.x.push(smp.x);
            r.y.push(smp.y);
            r.speed.push(smp.v);
            r.step_time.push(0.0);
        }
        unit.runs.push(r);
    }
    for sum in unit.summaries()? {
        println!(
            "run {}: RMS lateral {:.3} m, max {:.3} m, mean speed {:.2} m/s, top {:.2} m/s",
            sum.run, sum.rms_lateral, sum.max_lateral, sum.mean_speed, sum.top_speed
        );
    }
    let files = fig7_paths(&out, "fig7", &fig7_data(&s, &unit)?)?;
    eprintln!("wrote {}", files.png.display());
    Ok(())
}
