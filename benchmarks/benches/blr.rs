//! BLR core: recursive update + re-weighting (fast adaptation, once per control step), batch fit
//! from data, and predictive evaluation. Target (d = 2): adapt ≤ 50 ns median.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use fastslow_blr::{Nig, SuffStats};
use nalgebra::{Matrix2, Vector2};
use std::hint::black_box;

/// Deterministic pseudo-random data of a first-order actuator (a small LCG: bench inputs must be
/// the same on every run, and need no RNG crate).
fn data(n: usize) -> Vec<(Vector2<f64>, f64)> {
    let mut s: u64 = 0x1234_5678;
    let mut next = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    (0..n)
        .map(|_| {
            let x = Vector2::new(2.0 * next(), 1.5 * next());
            (x, 2.0 * x[0] - 2.5 * x[1] + 0.1 * next())
        })
        .collect()
}

fn prior() -> Nig<2> {
    Nig::from_strength(
        Vector2::new(2.0, -2.0),
        0.05,
        100.0,
        Matrix2::new(1.0, 0.5, 0.5, 1.0),
    )
    .unwrap()
}

fn bench_blr(c: &mut Criterion) {
    let pts = data(4096);
    let mut g = c.benchmark_group("blr");
    g.bench_function("adapt_update_plus_reweight", |b| {
        let mut m = prior();
        let mut i = 0usize;
        b.iter(|| {
            let (x, y) = &pts[i & 4095];
            i += 1;
            m.adapt(black_box(x), black_box(*y), 100.0).unwrap();
        })
    });
    for n in [30usize, 300, 3000] {
        g.bench_with_input(BenchmarkId::new("batch_fit", n), &n, |b, &n| {
            let p = prior();
            b.iter(|| {
                let mut s = SuffStats::zero();
                for (x, y) in &pts[..n] {
                    s.add_point(x, *y, 1.0).unwrap();
                }
                black_box(p.posterior(&s).unwrap())
            })
        });
    }
    g.bench_function("predictive", |b| {
        let m = prior();
        let mut i = 0usize;
        b.iter(|| {
            i += 1;
            black_box(m.predictive(black_box(&pts[i & 4095].0)).variance())
        })
    });
    g.finish();
}

criterion_group!(benches, bench_blr);
criterion_main!(benches);
