//! Simulator hot paths: one plant step (limits, terrain lookup, actuators, arc integration,
//! vertex tracking, projection, measurement noise), the forward-only nearest-vertex lookup,
//! the reference evaluation at a path parameter, and the local projection.

use criterion::{Criterion, criterion_group, criterion_main};
use fastslow_dynamics::VertexTracker;
use fastslow_sim::{Configuration, Course, Disturbance, Plant, PlantConfig, PurePursuit};
use nalgebra::Vector2;
use std::hint::black_box;

fn bench_sim(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim");
    let course = Course::offroad();
    let cfg = PlantConfig {
        configuration: Configuration::LoadedOversteer,
        disturbance: Some(Disturbance::ice_patch()),
        latency: true,
        seed: 1,
        ..PlantConfig::default()
    };
    // One plant step along the course, driven by the follower's commands, recorded once so the
    // timed loop is the plant alone; the plant is reset when it reaches the end.
    let mut plant = Plant::new(&course, cfg).unwrap();
    let mut follower = PurePursuit::new(2.0);
    let mut cmds = Vec::new();
    while !plant.finished() {
        let u = follower.command(course.path(), &plant.measure());
        plant.step(u).unwrap();
        cmds.push(u);
    }
    plant.reset_to_start();
    let mut k = 0;
    g.bench_function("plant_step", |b| {
        b.iter(|| {
            if k == cmds.len() {
                plant.reset_to_start();
                k = 0;
            }
            let info = plant.step(black_box(cmds[k])).unwrap();
            k += 1;
            black_box(info)
        })
    });

    // Nearest-vertex lookup: positions 0.2 m apart along the path, 0.3 m to the side.
    let path = course.path().clone();
    let pts: Vec<Vector2<f64>> = (0..(path.length() / 0.2) as usize)
        .map(|i| {
            let p = path.point(i as f64 * 0.2);
            p.position + 0.3 * p.normal
        })
        .collect();
    let mut tracker = VertexTracker::default();
    let mut i = 0;
    g.bench_function("vertex_tracker_update", |b| {
        b.iter(|| {
            if i == pts.len() {
                tracker.reset();
                i = 0;
            }
            let v = tracker.update(&path, black_box(&pts[i]));
            i += 1;
            v
        })
    });

    let mut d = 0.0;
    g.bench_function("path_point", |b| {
        b.iter(|| {
            d = if d > path.length() { 0.0 } else { d + 0.37 };
            black_box(path.point(black_box(d)))
        })
    });

    let mut j = 0;
    g.bench_function("path_project", |b| {
        b.iter(|| {
            j = (j + 1) % pts.len();
            black_box(path.project(black_box(&pts[j]), j as f64 * 0.2 - 0.1))
        })
    });
    g.finish();
}

criterion_group!(benches, bench_sim);
criterion_main!(benches);
