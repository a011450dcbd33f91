//! Criterion benchmarks of fastslow; see `benches/`.
