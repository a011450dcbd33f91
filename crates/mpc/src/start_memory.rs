//! The start memory: the QP backend's warm starts of a run's first control steps, kept for the
//! same steps of the next run.
//!
//! A run starts from rest, and its first steps are a transient: the robot accelerates, the plan
//! changes from step to step and with it the QP's active set (which rows of the speed and rate
//! limits bind), so the warm start shifted from the last step is a poor start for an
//! interior-point solver there. The path and the start are the same in every run of a task,
//! so the same step of the last run solved nearly the same QP: its warm start is the better
//! start. With [`MpcConfig::start_memory_steps`](crate::MpcConfig::start_memory_steps) $= K$
//! the controller saves the backend's warm start after each of a run's first $K$ steps
//! ([`fastslow_qp::QpBackend::save_warm_start`]) and, in the next run, loads step $k$'s in
//! place of the shifted one before step $k$'s first solve
//! ([`fastslow_qp::QpBackend::load_warm_start`]), for $1 \le k < K$. Step 0 keeps the plan
//! of [`crate::MpcController::warm_up`] when there is one (a solve at the measured start
//! itself). A warm start only moves where the solver's iterations begin, so the commands are
//! the solutions of the same QPs to the solver's tolerance (tested).
//!
//! On the timing scenario's runs (riccati, 200 steps after a run of experience) the third
//! slowest step of a run (its p99) took 5 or 6 interior-point iterations without the memory
//! and 3 or 4 with it, over 12 runs; all steps together 2211 instead of 2315 with $K = 12$,
//! while $K = 20$, 40 and 200 gave 2235, 2275 and 2568 (past the transient the shifted warm
//! start is the better one).
//!
//! A backend that cannot save its warm start (osqp, clarabel: the default of the trait) saves
//! nothing and the memory stays empty; nor is it used with a backend whose warm start the
//! controller translates (`QpCapabilities::warm_start`, osqp), whose start would then not be
//! the loaded one. The buffers of both runs are sized at the first save (step 1 of the first
//! run); later saves allocate nothing (tested over several runs, every step counted).

use fastslow_qp::QpBackend;

/// The warm starts of the last run's first steps and those of the run under way.
#[derive(Debug, Default)]
pub(crate) struct StartMemory {
    /// $K$: how many first steps are remembered.
    steps: usize,
    /// The last run's warm starts by step (empty: none saved).
    previous: Vec<Vec<f64>>,
    /// This run's, so far.
    current: Vec<Vec<f64>>,
    /// [`StartMemory::forget`] was called during this run: it saves nothing more.
    forgotten: bool,
}

impl StartMemory {
    /// An empty memory of the first `steps` steps (its slots allocated here, empty).
    pub(crate) fn new(steps: usize) -> Self {
        Self {
            steps,
            previous: vec![Vec::new(); steps],
            current: vec![Vec::new(); steps],
            ..Self::default()
        }
    }

    /// A run ends: when it saved anything, its warm starts become the last run's; the slots
    /// of the next run are emptied (their capacity kept).
    pub(crate) fn next_run(&mut self) {
        self.forgotten = false;
        if self.current.iter().any(|saved| !saved.is_empty()) {
            std::mem::swap(&mut self.previous, &mut self.current);
        }
        self.current.iter_mut().for_each(Vec::clear);
    }

    /// Forgets every run, the one under way too (it saves nothing more).
    pub(crate) fn forget(&mut self) {
        self.forgotten = true;
        self.previous.iter_mut().for_each(Vec::clear);
        self.current.iter_mut().for_each(Vec::clear);
    }

    /// Loads the last run's warm start of step `k` (when it has one: `0 < k < K`, see
    /// [`StartMemory::save`]) into `backend`; returns whether the backend took it.
    pub(crate) fn load(&self, k: u64, backend: &mut dyn QpBackend) -> bool {
        let slot = usize::try_from(k).ok().and_then(|k| self.previous.get(k));
        match slot {
            Some(saved) if !saved.is_empty() => backend.load_warm_start(saved),
            _ => false,
        }
    }

    /// Saves `backend`'s warm start as step `k`'s of this run (for `0 < k < K`: step 0 is
    /// never loaded).
    pub(crate) fn save(&mut self, k: u64, backend: &dyn QpBackend) {
        let Some(k) = usize::try_from(k)
            .ok()
            .filter(|&k| k > 0 && k < self.steps && !self.forgotten)
        else {
            return;
        };
        if !backend.save_warm_start(&mut self.current[k]) {
            return;
        }
        // Size every slot of both runs at the first save, so that no later save allocates
        // (`next_run` swaps the two).
        let len = self.current[k].len();
        for slot in self.current.iter_mut().chain(self.previous.iter_mut()) {
            slot.reserve(len.saturating_sub(slot.len()));
        }
    }
}
