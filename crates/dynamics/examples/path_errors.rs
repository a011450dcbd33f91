//! Getting started with `fastslow-dynamics`: a path from a few waypoints, its reference
//! (heading, curvature) and the lag/contouring errors of a robot position, plus one step of the
//! robot model (31).
//!
//! `cargo run --release -p fastslow-dynamics --example path_errors`

use fastslow_dynamics::{
    ActuatorWeights, DEFAULT_VERTEX_SPACING, Input, Path, ProgressTracker, State,
    first_order_weights, step,
};
use nalgebra::Vector2;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // Coarse waypoints (metres) of an L-shaped route; `from_polyline` passes a C2 spline through
    // them and places vertices every ~0.4 m, as a teach-and-repeat map would store them.
    let waypoints = [
        Vector2::new(0.0, 0.0),
        Vector2::new(5.0, 0.0),
        Vector2::new(10.0, 0.0),
        Vector2::new(14.0, 1.5),
        Vector2::new(16.5, 5.0),
        Vector2::new(17.5, 10.0),
    ];
    let path = Path::from_polyline(&waypoints, DEFAULT_VERTEX_SPACING)?;
    println!(
        "path: {:.2} m, {} vertices, mean spacing {:.3} m",
        path.length(),
        path.num_vertices(),
        path.mean_spacing()
    );

    // The reference at a few path parameters d (arc length).
    for d in [0.0, 8.0, 14.0, path.length()] {
        let pt = path.point(d);
        println!(
            "d = {d:5.2} m: r = ({:6.2}, {:6.2}), heading {:5.1} deg, curvature {:+.3} 1/m",
            pt.position.x,
            pt.position.y,
            pt.heading.to_degrees(),
            pt.curvature
        );
    }

    // Errors of a robot position: project it on the path (nearest point, forward only), then
    // decompose the offset into lag (along the tangent) and contouring (along the left normal).
    let robot = Vector2::new(12.0, 1.5);
    let mut tracker = ProgressTracker::new(5.0);
    let d0 = tracker.update(&path, robot.x, robot.y);
    let at_d0 = path.lag_contouring(&robot, d0);
    let behind = path.lag_contouring(&robot, d0 + 1.0);
    println!(
        "robot at (12, 1.5): progress d0 = {d0:.3} m, e_lag = {:+.2e} m, e_c = {:+.3} m (+: left of the path)",
        at_d0.e_lag, at_d0.e_c
    );
    println!(
        "same robot against r(d0 + 1): e_lag = {:+.3} m (behind), e_c = {:+.3} m",
        behind.e_lag, behind.e_c
    );

    // One step of the robot model (31): state [x, y, theta, v, omega], command [v_cmd, omega_cmd],
    // each actuator a first-order lag (gain, time constant) as its weights [K/tau, -1/tau].
    let w = ActuatorWeights {
        v: first_order_weights(1.0, 0.5),
        omega: first_order_weights(0.9, 0.3),
    };
    let mut s = State::zeros();
    for _ in 0..10 {
        s = step(&s, &Input::new(1.0, 0.2), &w, 0.1);
    }
    println!(
        "after 1 s at command (1.0 m/s, 0.2 rad/s): x = {:.3}, y = {:.3}, theta = {:.3}, v = {:.3}, omega = {:.3}",
        s[0], s[1], s[2], s[3], s[4]
    );
    Ok(())
}
