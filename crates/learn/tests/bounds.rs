//! Sizes that come from the caller are bounded before allocating (issue #11 item 2): a vertex
//! span from a log, and a horizon.
//!
//! A caller-given horizon is never an allocation size: `evaluate_sequence` with an absurd
//! `horizon_steps` (the Python binding passes it through) returns no windows instead of
//! aborting the process (issue #11 item 2).

use fastslow_learn::{
    Axis, Block, ExperienceStore, LearnError, LearnerConfig, LivePoint, MAX_RUN_SPAN,
    evaluate_sequence,
};
use nalgebra::Vector2;

#[test]
fn an_absurd_horizon_gives_no_window_not_an_abort() {
    let n = 50;
    let block = Block {
        run: 1,
        segment: 0,
        vertex: None,
        v_cmd: vec![1.0; n],
        omega_cmd: (0..n).map(|k| (k as f64 / 7.0).sin()).collect(),
        v: vec![1.0; n],
        omega: (0..n).map(|k| 0.8 * (k as f64 / 7.0).sin()).collect(),
    };
    for h in [usize::MAX, usize::MAX / 16, 1 << 40] {
        let m = evaluate_sequence(
            std::slice::from_ref(&block),
            "fastslow",
            &LearnerConfig::default(),
            Axis::Omega,
            h,
            0.1,
        )
        .unwrap();
        assert!(m.is_empty(), "horizon {h}: {m:?}");
    }
    // A horizon that fits still gives the run's metrics.
    let m = evaluate_sequence(
        &[block],
        "fastslow",
        &LearnerConfig::default(),
        Axis::Omega,
        10,
        0.1,
    )
    .unwrap();
    assert_eq!(m.len(), 1);
}

#[test]
fn a_vertex_span_beyond_the_limit_is_refused_not_allocated() {
    let mut s = ExperienceStore::new(10);
    s.start_run();
    let p = |v: u32| LivePoint {
        x: Vector2::new(1.0, 0.5),
        y: 0.2,
        vertex: Some(v),
    };
    s.push(p(5)).unwrap();
    // Growing to the right or to the left past the limit: refused, nothing recorded.
    for v in [u32::MAX, 5 + MAX_RUN_SPAN] {
        let e = s.push(p(v)).unwrap_err();
        assert!(
            matches!(e, LearnError::InvalidArgument { name: "vertex", .. }),
            "{e:?}"
        );
    }
    let mut t = ExperienceStore::new(10);
    t.start_run();
    t.push(p(u32::MAX)).unwrap();
    assert!(t.push(p(0)).is_err());
    assert_eq!(s.live_total().sum_w, 1.0);
    // The widest span allowed is kept.
    s.push(p(5 + MAX_RUN_SPAN - 1)).unwrap();
    assert_eq!(s.finish_run(), 0);
    assert_eq!(s.window(0, 0, u32::MAX).sum_w, 2.0);
}
