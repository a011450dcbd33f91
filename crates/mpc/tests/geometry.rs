//! One geometry for what is controlled and what is reported: along every shipped course, the
//! contouring error the controller computes (its progress $d_0$, its lag/contouring function)
//! equals the lateral error the simulator reports (its own projection, the same function).

mod common;

use common::static_model;
use fastslow_mpc::path_ref::path_errors;
use fastslow_mpc::{MpcConfig, MpcController};
use fastslow_sim::{Course, Plant, PlantConfig};

/// Drives `course` with perfect measurements and compares, before every step, the controller's
/// $e^c$ and $d_0$ with the plant's lateral error and progress. Returns the largest differences.
fn compare(course: &Course) -> (f64, f64, usize) {
    let config = PlantConfig {
        measurement_noise_scale: 0.0,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(course, config).unwrap();
    let mut mpc = MpcController::new(MpcConfig::default(), course.path().clone()).unwrap();
    let model = static_model();
    let (mut max_ec, mut max_d, mut steps) = (0.0_f64, 0.0_f64, 0);
    for _ in 0..3000 {
        let s = plant.measure();
        assert_eq!(s, plant.true_state(), "perfect measurements");
        let out = mpc.step(&s, &model).unwrap();
        let reported = plant.lateral_error();
        // The same function at the same progress gives the same bits.
        let at_plant = path_errors(course.path(), s[0], s[1], plant.progress());
        assert_eq!(at_plant.contouring.to_bits(), reported.to_bits());
        max_ec = max_ec.max((out.e_c - reported).abs());
        // The controller's progress stays on the path ([0, L]); the plant's projection runs on
        // along the straight extension past the end (the errors agree there too).
        let d_plant = plant.progress().min(course.path().length());
        max_d = max_d.max((out.progress - d_plant).abs());
        steps += 1;
        if out.finished {
            break;
        }
        plant.step(out.command).unwrap();
    }
    (max_ec, max_d, steps)
}

#[test]
fn controller_contouring_error_equals_the_reported_one_on_every_course() {
    for course in [Course::fig4(), Course::circle(), Course::offroad()] {
        let (ec, d, steps) = compare(&course);
        let length = course.path().length();
        println!(
            "{}: {steps} steps, max |e_c(controller) - e_c(reported)| = {ec:.3e} m, max |d0 - d| = {d:.3e} m",
            course.name()
        );
        // The whole course was driven (to within the controller's 5 cm end margin).
        assert!(
            steps > (length / 2.0 / 0.1) as usize / 2,
            "{}",
            course.name()
        );
        assert!(
            ec < 1e-12,
            "{}: contouring errors differ by {ec}",
            course.name()
        );
        assert!(d < 1e-6, "{}: progress differs by {d}", course.name());
    }
}
