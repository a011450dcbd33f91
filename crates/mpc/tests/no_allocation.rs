//! The controller's hot-path promise: once constructed (and its solver set up), a control step
//! — [`MpcController::prepare`] + [`MpcController::feedback`] — allocates nothing of its own, in
//! the SQP and the RTI mode. Checked with a counting global allocator (per thread, so the test
//! harness's threads do not interfere).
//!
//! With the Riccati backend, which solves in place into the controller's solution
//! ([`fastslow_qp::QpBackend::solve_ocp_into`]), the whole step is counted, the backend
//! included. A sparse backend returns its solution as an owned [`fastslow_qp::QpSolution`] (two
//! vectors per solve, as [`fastslow_qp::QpBackend::solve`] fixes): OSQP is counted behind a
//! wrapper that pauses the count while it solves. (The OSQP C library itself allocates nothing
//! per solve once set up.)

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use common::static_model;
use fastslow_mpc::{MpcConfig, MpcController};
use fastslow_qp::{
    OsqpBackend, QpBackend, QpError, QpProblem, QpSolution, QpStats, RiccatiBackend,
};
use fastslow_sim::{Course, Plant, PlantConfig};

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
    static PAUSED: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if !PAUSED.with(|p| p.get()) {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

/// OSQP with the allocation count paused during its solves.
struct Uncounted(OsqpBackend);

impl QpBackend for Uncounted {
    fn name(&self) -> &'static str {
        self.0.name()
    }
    fn solve(&mut self, problem: &QpProblem) -> Result<QpSolution, QpError> {
        PAUSED.with(|p| p.set(true));
        let r = self.0.solve(problem);
        PAUSED.with(|p| p.set(false));
        r
    }
    fn stats(&self) -> QpStats {
        self.0.stats()
    }
    // The real-time iteration's split: OSQP prepares in `prepare` and solves in
    // `solve_prepared` (paused the same way).
    fn prepare(&mut self, problem: &QpProblem) -> Result<(), QpError> {
        PAUSED.with(|p| p.set(true));
        let r = self.0.prepare(problem);
        PAUSED.with(|p| p.set(false));
        r
    }
    fn solve_prepared(
        &mut self,
        problem: &QpProblem,
        rows: std::ops::Range<usize>,
    ) -> Result<QpSolution, QpError> {
        PAUSED.with(|p| p.set(true));
        let r = self.0.solve_prepared(problem, rows);
        PAUSED.with(|p| p.set(false));
        r
    }
}

/// Allocations of 40 closed-loop control steps (`prepare` + `feedback`, a single model or
/// per-stage models) after the first two, which size the workspaces.
fn allocations_of_steps(mpc: &mut MpcController, per_stage: bool) -> usize {
    let course = Course::circle();
    let model = static_model();
    // Per-stage models too: the stage slice is borrowed and copied into the workspace.
    let stages = vec![model; MpcConfig::default().horizon];
    let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
    let mut counted = 0;
    for k in 0..40 {
        let s = plant.measure();
        let before = allocations();
        let out = if per_stage {
            mpc.prepare(&stages).unwrap();
            mpc.feedback(&s, &stages).unwrap()
        } else {
            mpc.prepare(&model).unwrap();
            mpc.feedback(&s, &model).unwrap()
        };
        let n = allocations() - before;
        assert!(out.status.is_usable());
        if k >= 2 {
            counted += n;
        }
        plant.step(out.command).unwrap();
    }
    counted
}

#[test]
fn control_step_does_not_allocate() {
    let course = Course::circle();
    for (rti, per_stage) in [(false, false), (true, false), (false, true), (true, true)] {
        for propagator in ["ekf", "sigma-point"] {
            let cfg = MpcConfig {
                rti,
                propagator: propagator.into(),
                ..MpcConfig::default()
            };
            let backend = Box::new(Uncounted(OsqpBackend::new(cfg.qp).unwrap()));
            let mut mpc = MpcController::with_backend(cfg, course.path().clone(), backend).unwrap();
            let counted = allocations_of_steps(&mut mpc, per_stage);
            assert_eq!(
                counted, 0,
                "rti {rti}, per-stage {per_stage}, {propagator}: the control step allocated {counted} times"
            );
        }
    }
}

/// A controller on `course` with a Riccati backend it was given (so that `reset` keeps it).
fn riccati_controller(course: &Course, rti: bool) -> MpcController {
    let cfg = MpcConfig {
        rti,
        backend: "riccati".into(),
        ..MpcConfig::default()
    };
    let backend = Box::new(RiccatiBackend::new(cfg.qp).unwrap());
    MpcController::with_backend(cfg, course.path().clone(), backend).unwrap()
}

/// The whole control step with the Riccati backend, its solves included, allocates nothing
/// (after the first steps, which size the workspaces), in the SQP and the RTI mode. The
/// controller solves stage-wise into its own solution buffer; the counter does see the
/// backend's solves (`a_solve_into_an_empty_solution_is_counted`).
#[test]
fn control_step_with_riccati_does_not_allocate_at_all() {
    let course = Course::circle();
    for (rti, per_stage) in [(false, false), (true, false), (false, true), (true, true)] {
        let mut mpc = riccati_controller(&course, rti);
        let counted = allocations_of_steps(&mut mpc, per_stage);
        assert_eq!(
            counted, 0,
            "riccati, rti {rti}, per-stage {per_stage}: the control step allocated {counted} times"
        );
    }
}

/// Later runs allocate nothing in any step, the first one included: each run set up as the
/// experiments' driver does (`reset`, then `warm_up` before the first measurement), with the
/// start memory saving and loading the first steps' warm starts (its buffers are sized in the
/// first run).
#[test]
fn later_runs_with_the_start_memory_do_not_allocate_in_any_step() {
    let course = Course::circle();
    let model = static_model();
    let start = common::at_rest_at_start(&course);
    for rti in [false, true] {
        let mut mpc = riccati_controller(&course, rti);
        for run in 0..3 {
            mpc.reset();
            mpc.warm_up(&start, &model).unwrap();
            let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
            let mut counted = 0;
            for _ in 0..40 {
                let s = plant.measure();
                let before = allocations();
                mpc.prepare(&model).unwrap();
                let out = mpc.feedback(&s, &model).unwrap();
                counted += allocations() - before;
                assert!(out.status.is_usable());
                plant.step(out.command).unwrap();
            }
            if run > 0 {
                assert_eq!(counted, 0, "rti {rti}: run {run} allocated {counted} times");
            }
        }
    }
}

/// The counter sees the Riccati backend's own allocations: a solve into an empty solution
/// allocates its two vectors (so the test above would see a solve that did not reuse them).
#[test]
fn a_solve_into_an_empty_solution_is_counted() {
    let ocp = fastslow_qp::synthetic::mpc_like_ocp(10);
    let mut backend = RiccatiBackend::new(fastslow_qp::QpSettings::default()).unwrap();
    let mut out = QpSolution::unsolved();
    backend.solve_ocp_into(&ocp, &mut out).unwrap();
    backend.solve_ocp_into(&ocp, &mut out).unwrap();
    let before = allocations();
    backend.solve_ocp_into(&ocp, &mut out).unwrap();
    assert_eq!(allocations() - before, 0, "a reused solution");
    let mut empty = QpSolution::unsolved();
    let before = allocations();
    backend.solve_ocp_into(&ocp, &mut empty).unwrap();
    assert!(
        allocations() - before >= 2,
        "an empty solution's two vectors"
    );
    assert_eq!(empty, out);
}

/// `step_into` reuses the caller's output: after the first call it allocates nothing either,
/// and it fills the output as `step` does.
#[test]
fn step_into_reuses_the_output() {
    let course = Course::circle();
    let model = static_model();
    let cfg = MpcConfig::default();
    let make = || {
        let backend = Box::new(Uncounted(OsqpBackend::new(cfg.qp).unwrap()));
        MpcController::with_backend(cfg.clone(), course.path().clone(), backend).unwrap()
    };
    let (mut a, mut b) = (make(), make());
    let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
    let s = plant.measure();
    let mut out = a.step(&s, &model).unwrap();
    let mut first = b.step(&s, &model).unwrap();
    first.timing = out.timing;
    assert_eq!(out, first);
    plant.step(out.command).unwrap();
    let mut counted = 0;
    for _ in 0..20 {
        let s = plant.measure();
        let before = allocations();
        a.step_into(&s, &model, &mut out).unwrap();
        counted += allocations() - before;
        let mut expect = b.step(&s, &model).unwrap();
        expect.timing = out.timing;
        assert_eq!(out, expect);
        plant.step(out.command).unwrap();
    }
    assert_eq!(counted, 0, "step_into allocated {counted} times");
}

/// The counter works: a step through `step` (which copies the plan into an owned output)
/// is seen allocating.
#[test]
fn the_counter_sees_the_owned_output() {
    let course = Course::circle();
    let model = static_model();
    let cfg = MpcConfig::default();
    let backend = Box::new(Uncounted(OsqpBackend::new(cfg.qp).unwrap()));
    let mut mpc = MpcController::with_backend(cfg, course.path().clone(), backend).unwrap();
    let plant = Plant::new(&course, PlantConfig::default()).unwrap();
    mpc.step(&plant.measure(), &model).unwrap();
    let before = allocations();
    mpc.step(&plant.measure(), &model).unwrap();
    assert!(allocations() - before >= 5);
}
