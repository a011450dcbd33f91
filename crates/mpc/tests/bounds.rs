//! Sizes that come from the caller (a Python config, a hand-drawn path) are bounded before
//! anything is allocated: a huge horizon, SQP iteration count or vertex count is an error, not
//! an aborted process (issue #11 item 2).

use fastslow_dynamics::{MAX_VERTICES, Path};
use fastslow_mpc::{MAX_HORIZON, MAX_SQP_ITERATIONS, MpcConfig, MpcController};
use fastslow_sim::Course;
use nalgebra::Vector2;

#[test]
fn a_huge_horizon_or_iteration_count_is_refused_before_allocating() {
    let path = Course::circle().path().clone();
    for (cfg, what) in [
        (
            MpcConfig {
                horizon: usize::MAX / 2,
                ..MpcConfig::default()
            },
            "horizon",
        ),
        (
            MpcConfig {
                horizon: MAX_HORIZON + 1,
                ..MpcConfig::default()
            },
            "horizon",
        ),
        (
            MpcConfig {
                sqp_iterations: usize::MAX,
                ..MpcConfig::default()
            },
            "sqp_iterations",
        ),
        (
            MpcConfig {
                sqp_iterations: MAX_SQP_ITERATIONS + 1,
                ..MpcConfig::default()
            },
            "sqp_iterations",
        ),
    ] {
        let e = match MpcController::new(cfg, path.clone()) {
            Ok(_) => panic!("{what}: accepted"),
            Err(e) => e.to_string(),
        };
        assert!(e.contains(what), "{e}");
    }
}

#[test]
fn a_tiny_vertex_spacing_is_refused_before_allocating() {
    let pts = [
        Vector2::new(0.0, 0.0),
        Vector2::new(10.0, 0.0),
        Vector2::new(20.0, 5.0),
    ];
    // 22 m at 1e-9 m would be 2e10 vertices.
    let e = Path::from_polyline(&pts, 1e-9).unwrap_err().to_string();
    assert!(e.contains("spacing") && e.contains("10 million"), "{e}");
    // At the limit's scale it still works (22 m at 1 cm: about 2,200 vertices).
    let p = Path::from_polyline(&pts, 0.01).unwrap();
    assert!(p.num_vertices() > 2000 && p.num_vertices() < MAX_VERTICES);
}
