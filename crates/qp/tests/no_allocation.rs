//! The Riccati backend's promise: after the first solve of a shape, `solve_ocp_into` allocates
//! nothing. Checked with a counting global allocator (per thread, so the test harness's own
//! threads do not interfere).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use common::{OcpDims, random_ocp};
use fastslow_qp::{QpBackend, QpSettings, QpSolution, QpStatus, RiccatiBackend};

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
fn riccati_solve_does_not_allocate_after_set_up() {
    let dims = OcpDims {
        stages: 30,
        nx_max: 6,
        nu_max: 3,
    };
    let first = random_ocp(5, dims);
    // Same shape, other values: the same seed's dimensions with perturbed data.
    let mut second = first.clone();
    for st in &mut second.stages {
        st.q_vec.iter_mut().for_each(|v| *v *= -0.7);
        st.b_vec.iter_mut().for_each(|v| *v += 0.05);
    }
    for warm_start in [false, true] {
        let mut backend = RiccatiBackend::new(QpSettings {
            warm_start,
            ..QpSettings::default()
        })
        .unwrap();
        let mut out = QpSolution::unsolved();
        backend.solve_ocp_into(&first, &mut out).unwrap();
        assert_eq!(out.status, QpStatus::Solved);
        let before = allocations();
        for problem in [&second, &first, &second] {
            backend.solve_ocp_into(problem, &mut out).unwrap();
            assert!(out.status.is_usable());
            assert!(out.iterations > 3, "the solves did real work");
        }
        let n = allocations() - before;
        assert_eq!(
            n, 0,
            "warm start {warm_start}: {n} allocations in three solves"
        );
    }
}
