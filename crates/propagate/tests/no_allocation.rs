//! The hot-path promise: once a propagator and a `Trajectory` exist, `propagate` allocates
//! nothing. Checked with a counting global allocator (per thread, so the test harness's own
//! threads do not interfere).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use common::{grizzly_model, initial_belief, weaving_commands};
use fastslow_propagate::{
    Ekf, Feedback, MonteCarlo, PropagationInput, Propagator, SigmaPoint, Trajectory,
};

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

#[test]
fn propagate_does_not_allocate() {
    let (mean, cov) = initial_belief();
    let commands = weaving_commands();
    let input = PropagationInput::new(mean, cov, grizzly_model(0.1, 0.1), &commands)
        .with_feedback(Feedback::PAPER);
    let mut out = Trajectory::new(commands.len());
    let mut ekf = Ekf::new();
    let mut ut = SigmaPoint::default();
    let mut mc = MonteCarlo::new(200, 3).unwrap();
    let props: [&mut dyn Propagator; 3] = [&mut ekf, &mut ut, &mut mc];
    for p in props {
        let before = allocations();
        for _ in 0..3 {
            p.propagate(&input, &mut out).unwrap();
        }
        let n = allocations() - before;
        assert_eq!(n, 0, "{} allocated {n} times", p.name());
    }
    // Per-stage models too (the stage slice is borrowed, the ξ buffers preallocated).
    let stages = vec![grizzly_model(0.1, 0.1); commands.len()];
    let staged = input.with_stage_models(&stages);
    let props: [&mut dyn Propagator; 3] = [&mut ekf, &mut ut, &mut mc];
    for p in props {
        let before = allocations();
        for _ in 0..3 {
            p.propagate(&staged, &mut out).unwrap();
        }
        let n = allocations() - before;
        assert_eq!(n, 0, "{} with stage models allocated {n} times", p.name());
    }
    // The counter is live: the allocating convenience method is seen.
    let before = allocations();
    let t = Ekf::new().trajectory(&input).unwrap();
    assert!(allocations() > before);
    assert_eq!(t.horizon(), 30);
}
