//! The Riccati backend in the controller: every SQP iteration's stage-wise QP solved by
//! riccati agrees with clarabel, the stage-wise and the sparse form are one problem, and the
//! closed loop tracks as with OSQP.

mod common;

use std::sync::{Arc, Mutex};

use common::{SimPlant, max_abs, rms, static_model};
use fastslow_mpc::assembly::{AssemblySettings, QpAssembly};
use fastslow_mpc::{MpcConfig, MpcController, run_closed_loop};
use fastslow_qp::{
    ClarabelBackend, OcpQp, QpBackend, QpCapabilities, QpError, QpProblem, QpSettings, QpSolution,
    QpStatus, RiccatiBackend,
};
use fastslow_sim::{Course, Plant, PlantConfig};

/// Riccati's settings: $10^{-9}$, where an interior point in double precision still converges
/// cleanly (at $10^{-10}$ the barrier weights reach $10^{15}$ and the last iterations can only
/// end `AlmostSolved`).
fn tight() -> QpSettings {
    QpSettings {
        eps_abs: 1e-9,
        eps_rel: 1e-9,
        max_iter: 200,
        ..QpSettings::default()
    }
}

/// The reference solver tighter still: the MPC's objective is about $-5700$ (the progress
/// reward), and clarabel's relative gap tolerance times that leaves the optimum's position free
/// by about $10^{-5}$ along the well-curved progress direction at $10^{-10}$.
fn tighter() -> QpSettings {
    QpSettings {
        eps_abs: 1e-11,
        eps_rel: 1e-13,
        max_iter: 400,
        ..QpSettings::default()
    }
}

/// Smallest $\max(\text{distance to the nearer bound}, |y_i|)$ over the inequality rows: how far
/// the solution is from degenerate. Below $10^{-3}$ (in the MPC: a command within 0.1 mm/s of
/// its tightened bound with a multiplier below $10^{-3}$) an interior point's solution is only
/// as accurate as (complementarity tolerance) / (multiplier), for clarabel as for riccati.
fn strict_complementarity_margin(problem: &QpProblem, x: &[f64], y: &[f64]) -> f64 {
    let az = problem.a.mul_vec(x);
    let mut margin = f64::INFINITY;
    for i in 0..problem.m() {
        let (l, u) = (problem.l[i], problem.u[i]);
        if l == u {
            continue;
        }
        let dist = (az[i] - l).min(u - az[i]);
        if dist.is_finite() {
            margin = margin.min(dist.max(y[i].abs()));
        }
    }
    margin
}

/// The margin below which a QP counts as near-degenerate (see
/// [`strict_complementarity_margin`]).
const DEGENERATE: f64 = 1e-3;

fn rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let scale = 1.0 + b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

/// What the checking backend saw.
#[derive(Default)]
struct Log {
    /// Per SQP iteration: (riccati status, clarabel status, objective difference relative to
    /// 1 + |f|, solution difference relative to 1 + ‖x‖∞, riccati iterations, strict
    /// complementarity margin at clarabel's solution).
    solves: Vec<(QpStatus, QpStatus, f64, f64, u32, f64)>,
    /// The last riccati solution (stage-wise layout).
    last: Vec<f64>,
}

/// Solves with riccati (whose answer the controller uses) and checks it against clarabel on
/// the same OcpQp's sparse form.
struct Checked {
    riccati: RiccatiBackend,
    clarabel: ClarabelBackend,
    log: Arc<Mutex<Log>>,
}

impl QpBackend for Checked {
    fn name(&self) -> &'static str {
        "checked-riccati"
    }
    fn solve(&mut self, problem: &QpProblem) -> Result<QpSolution, QpError> {
        self.riccati.solve(problem)
    }
    fn capabilities(&self) -> QpCapabilities {
        self.riccati.capabilities()
    }
    fn shift_warm_start(&mut self) {
        self.riccati.shift_warm_start();
    }
    fn solve_ocp(&mut self, ocp: &OcpQp) -> Result<QpSolution, QpError> {
        let r = self.riccati.solve_ocp(ocp)?;
        let c = self.clarabel.solve(&ocp.to_qp_problem()?)?;
        let df = (r.objective - c.objective).abs() / (1.0 + c.objective.abs());
        let dx = rel_diff(&r.x, &c.x);
        let margin = strict_complementarity_margin(&ocp.to_qp_problem()?, &c.x, &c.y);
        let mut log = self.log.lock().unwrap();
        log.solves
            .push((r.status, c.status, df, dx, r.iterations, margin));
        log.last.clone_from(&r.x);
        Ok(r)
    }
}

/// Along a closed loop on the circle, every SQP iteration's QP: riccati and clarabel agree to
/// 1e-6 relative (objective and solution). And after each step the sparse form the controller
/// hands OSQP and clarabel (its last SQP iteration) has the same solution as the stage-wise form
/// riccati solved: one problem in two layouts.
#[test]
fn every_sqp_iteration_agrees_with_clarabel() {
    let course = Course::circle();
    let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
    let log = Arc::new(Mutex::new(Log::default()));
    let backend = Checked {
        riccati: RiccatiBackend::new(tight()).unwrap(),
        clarabel: ClarabelBackend::new(tighter()).unwrap(),
        log: Arc::clone(&log),
    };
    let config = MpcConfig {
        desired_speed: 2.0,
        ..MpcConfig::default()
    };
    let horizon = config.horizon;
    let mut mpc =
        MpcController::with_backend(config.clone(), course.path().clone(), Box::new(backend))
            .unwrap();
    assert!(
        mpc.qp_offset().is_none(),
        "no warm-start shift for an interior point"
    );
    // Only the layout maps are used (they depend on the horizon alone).
    let layout = QpAssembly::new(
        horizon,
        &AssemblySettings {
            dt: config.dt,
            weights: config.weights,
            e_c_max: config.e_c_max,
            dv_max: 1.0,
            domega_max: 1.0,
            progress_max: 1.0,
            slack_linear: 1.0,
            slack_quadratic: 1.0,
        },
    )
    .unwrap();
    let model = static_model();
    let mut sparse_checked = 0;
    let mut worst_layout: f64 = 0.0;
    for k in 0..300 {
        let out = mpc.step(&plant.measure(), &model).unwrap();
        assert!(!out.fallback, "step {k}");
        if k % 5 == 0 {
            let sol = ClarabelBackend::new(tighter())
                .unwrap()
                .solve(mpc.qp())
                .unwrap();
            assert!(sol.status.is_usable(), "step {k}: {:?}", sol.status);
            let last = log.lock().unwrap().last.clone();
            let mapped: Vec<f64> = (0..sol.x.len())
                .map(|i| last[layout.stagewise_index(i)])
                .collect();
            if strict_complementarity_margin(mpc.qp(), &sol.x, &sol.y) < DEGENERATE {
                continue;
            }
            let d = rel_diff(&mapped, &sol.x);
            worst_layout = worst_layout.max(d);
            assert!(
                d <= 1e-6,
                "step {k}: sparse and stage-wise forms differ by {d:e}"
            );
            sparse_checked += 1;
        }
        plant.step(out.command).unwrap();
    }
    let log = log.lock().unwrap();
    let (mut worst_f, mut worst_x) = (0.0f64, 0.0f64);
    let mut iters: Vec<u32> = Vec::new();
    let mut almost = 0;
    let mut near_degenerate = 0;
    for (i, &(sr, sc, df, dx, it, margin)) in log.solves.iter().enumerate() {
        assert_eq!(sr, QpStatus::Solved, "solve {i}");
        // The reference may end `AlmostSolved` at these tolerances (its reduced ones are still
        // 1e-8); the agreement below is what is checked.
        assert!(sc.is_usable(), "solve {i}: clarabel {sc:?}");
        almost += usize::from(sc == QpStatus::AlmostSolved);
        assert!(df <= 1e-6, "solve {i}: objective differs by {df:e}");
        if margin < DEGENERATE {
            // Near-degenerate: the solution is determined only to the solvers' accuracy;
            // the objective still agrees (above), the solution is not compared.
            near_degenerate += 1;
            iters.push(it);
            continue;
        }
        assert!(dx <= 1e-6, "solve {i}: solution differs by {dx:e}");
        worst_f = worst_f.max(df);
        worst_x = worst_x.max(dx);
        iters.push(it);
    }
    iters.sort_unstable();
    eprintln!(
        "{} SQP iterations: worst objective difference {worst_f:.1e}, solution {worst_x:.1e}; \
         sparse vs stage-wise form (every 5th step, {sparse_checked}) {worst_layout:.1e}; \
         riccati iterations median {} max {}; clarabel almost-solved {almost}; \
         near-degenerate (solution not compared) {near_degenerate}",
        log.solves.len(),
        iters[iters.len() / 2],
        iters[iters.len() - 1]
    );
    assert_eq!(log.solves.len(), 900);
    assert!(
        sparse_checked >= 40,
        "only {sparse_checked} sparse-form comparisons"
    );
    assert!(
        near_degenerate * 10 <= log.solves.len(),
        "{near_degenerate} of {} QPs near-degenerate: the comparison would say little",
        log.solves.len()
    );
}

fn circle_rms(backend: &str) -> (f64, f64, usize) {
    let course = Course::circle();
    let plant = Plant::new(&course, PlantConfig::default()).unwrap();
    let mut sim = SimPlant::new(plant);
    let config = MpcConfig {
        backend: backend.into(),
        desired_speed: 2.0,
        ..MpcConfig::default()
    };
    let mut mpc = MpcController::new(config, course.path().clone()).unwrap();
    let model = static_model();
    let run = run_closed_loop(&mut mpc, &mut sim, |_| model, 600).unwrap();
    assert!(run.finished, "{backend} finished both laps");
    assert_eq!(run.fallbacks(), 0, "{backend}");
    (
        rms(&sim.true_lateral),
        max_abs(&sim.true_lateral),
        run.records.len(),
    )
}

/// The closed loop with riccati tracks as with OSQP: RMS lateral error within 5 %.
#[test]
fn closed_loop_rms_matches_osqp() {
    let (r, rmax, rn) = circle_rms("riccati");
    let (o, omax, on) = circle_rms("osqp");
    eprintln!(
        "true lateral RMS: riccati {r:.4} (max {rmax:.3}, {rn} steps), osqp {o:.4} (max {omax:.3}, {on} steps)"
    );
    assert!((r - o).abs() <= 0.05 * o, "riccati {r} vs osqp {o}");
}

/// The start transient stays short (issue #12, the closed-loop tail): from rest on the circle,
/// steps 1 to 9 (after the cold first step) take 44 interior-point iterations summed over their
/// SQP iterations, where the steady state takes 1 or 2 per step. The plan then changes fast
/// while the robot accelerates, and a row of the speed bound leaves the active set with a
/// multiplier that must fall by orders of magnitude: with a fixed fraction 0.995 to the boundary
/// each short step cut it 200-fold only, and these steps took 58 (see the module docs of
/// `fastslow_qp::riccati_backend`, "Centring target and step"). The count is deterministic;
/// the bound leaves room for small changes of the iterates.
#[test]
fn the_start_transient_takes_few_interior_point_iterations() {
    let course = Course::circle();
    let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
    let config = MpcConfig {
        backend: "riccati".into(),
        ..MpcConfig::default()
    };
    let mut mpc = MpcController::new(config, course.path().clone()).unwrap();
    let model = static_model();
    let mut per_step = Vec::new();
    for _ in 0..10 {
        let out = mpc.step(&plant.measure(), &model).unwrap();
        assert!(
            out.statuses.iter().all(|s| *s == QpStatus::Solved),
            "{:?}",
            out.statuses
        );
        per_step.push(out.iterations.iter().sum::<u32>());
        plant.step(out.command).unwrap();
    }
    let transient: u32 = per_step[1..].iter().sum();
    eprintln!("interior-point iterations per step: {per_step:?}; steps 1-9: {transient}");
    assert!(transient <= 48, "steps 1-9 took {transient}: {per_step:?}");
}

/// The start memory (`MpcConfig::start_memory_steps`): a second run starts its first steps
/// from the first run's warm starts and takes fewer interior-point iterations in its start
/// transient than without the memory, with the same commands to the solver's tolerance; the
/// first run, a run without the memory and a run after `forget_runs` are each the run of a
/// fresh controller, bit for bit.
#[test]
fn the_start_memory_saves_iterations_in_the_next_runs_transient() {
    let course = Course::circle();
    let model = static_model();
    let start = common::at_rest_at_start(&course);
    // `forget_at`: the step before which the run calls `forget_runs`.
    let run_forgetting = |mpc: &mut MpcController, forget_at: Option<usize>| {
        mpc.reset();
        mpc.warm_up(&start, &model).unwrap();
        let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
        let (mut commands, mut transient) = (Vec::new(), 0);
        for k in 0..40 {
            if forget_at == Some(k) {
                mpc.forget_runs();
            }
            let out = mpc.step(&plant.measure(), &model).unwrap();
            assert!(out.statuses.iter().all(|s| *s == QpStatus::Solved));
            if (1..12).contains(&k) {
                transient += out.iterations.iter().sum::<u32>();
            }
            commands.push(out.command);
            plant.step(out.command).unwrap();
        }
        (commands, transient)
    };
    let run = |mpc: &mut MpcController| run_forgetting(mpc, None);
    let controller = |steps| {
        let config = MpcConfig {
            backend: "riccati".into(),
            start_memory_steps: steps,
            ..MpcConfig::default()
        };
        MpcController::new(config, course.path().clone()).unwrap()
    };
    let (mut with, mut without) = (controller(12), controller(0));
    let first = run(&mut with);
    let second = run(&mut with);
    let plain = run(&mut without);
    assert_eq!(first, plain, "nothing to remember in the first run");
    assert_eq!(
        run(&mut without),
        plain,
        "without the memory every run is the first"
    );
    eprintln!(
        "steps 1-11: {} interior-point iterations without the memory, {} with it",
        plain.1, second.1
    );
    assert!(
        second.1 * 4 <= plain.1 * 3,
        "{} with the memory against {} without",
        second.1,
        plain.1
    );
    let most = first
        .0
        .iter()
        .zip(&second.0)
        .flat_map(|(a, b)| a.iter().zip(b.iter()).map(|(p, q)| (p - q).abs()))
        .fold(0.0, f64::max);
    assert!(most < 1e-4, "the commands moved by {most:e}");
    with.forget_runs();
    assert_eq!(run(&mut with), first, "forgotten: a fresh controller's run");
    // Forgotten during a run: that run saves nothing more either.
    run(&mut with);
    assert_ne!(
        run_forgetting(&mut with, Some(5)),
        first,
        "remembered until step 5"
    );
    assert_eq!(
        run(&mut with),
        first,
        "forgotten at step 5: a fresh controller's run"
    );
}

/// Riccati without [`QpCapabilities::fixed_point_repeats`]: the controller then runs every SQP
/// iteration.
struct NoFixedPoints(RiccatiBackend);

impl QpBackend for NoFixedPoints {
    fn name(&self) -> &'static str {
        "riccati-every-sqp-iteration"
    }
    fn solve(&mut self, problem: &QpProblem) -> Result<QpSolution, QpError> {
        self.0.solve(problem)
    }
    fn capabilities(&self) -> QpCapabilities {
        QpCapabilities {
            fixed_point_repeats: false,
            ..self.0.capabilities()
        }
    }
    fn shift_warm_start(&mut self) {
        self.0.shift_warm_start();
    }
    fn reset_warm_start(&mut self) {
        self.0.reset_warm_start();
    }
    fn set_primal_only(&mut self, primal_only: bool) {
        self.0.set_primal_only(primal_only);
    }
    fn save_warm_start(&self, out: &mut Vec<f64>) -> bool {
        self.0.save_warm_start(out)
    }
    fn load_warm_start(&mut self, from: &[f64]) -> bool {
        self.0.load_warm_start(from)
    }
    fn solve_ocp_into(&mut self, ocp: &OcpQp, out: &mut QpSolution) -> Result<(), QpError> {
        self.0.solve_ocp_into(ocp, out)
    }
    fn solve_ocp(&mut self, ocp: &OcpQp) -> Result<QpSolution, QpError> {
        self.0.solve_ocp(ocp)
    }
    fn stats(&self) -> fastslow_qp::QpStats {
        self.0.stats()
    }
}

/// An SQP iteration whose QP returns its start unchanged is a fixed point: the controller stops
/// the SQP there. Every output of every step (plan, command, statuses and iterations, slack,
/// tightening, errors: all but the timing) and the controller's counters are the bits of the
/// controller that runs all `sqp_iterations`, over two laps of the circle, with both
/// deterministic propagators; and the stop happens (fewer solves).
#[test]
fn stopping_at_a_fixed_point_changes_no_output() {
    let course = Course::circle();
    let model = static_model();
    for propagator in ["ekf", "sigma-point"] {
        let config = MpcConfig {
            backend: "riccati".into(),
            propagator: propagator.into(),
            ..MpcConfig::default()
        };
        let mut stopping = MpcController::new(config.clone(), course.path().clone()).unwrap();
        let every = Box::new(NoFixedPoints(RiccatiBackend::new(config.qp).unwrap()));
        let mut reference =
            MpcController::with_backend(config, course.path().clone(), every).unwrap();
        let mut plant = Plant::new(&course, PlantConfig::default()).unwrap();
        let mut steps = 0;
        loop {
            let s = plant.measure();
            let mut a = stopping.step(&s, &model).unwrap();
            let mut b = reference.step(&s, &model).unwrap();
            a.timing = Default::default();
            b.timing = Default::default();
            // Debug prints every f64 exactly (shortest round trip), -0.0 and NaN included.
            assert_eq!(
                format!("{a:?}"),
                format!("{b:?}"),
                "{propagator}, step {steps}"
            );
            if steps % 25 == 0 {
                // The step's last QP, which the sparse form shows.
                let (qa, qb) = (
                    format!("{:?}", stopping.qp()),
                    format!("{:?}", reference.qp()),
                );
                assert_eq!(qa, qb, "{propagator}, step {steps}: the last QP");
            }
            steps += 1;
            if a.finished {
                break;
            }
            plant.step(a.command).unwrap();
        }
        // The controller's counters too (only the backend's, below, count the skipped solves).
        assert_eq!(
            format!("{:?}", stopping.stats()),
            format!("{:?}", reference.stats()),
            "{propagator}: the controller's counters"
        );
        let (solves, all) = (stopping.backend_stats(), reference.backend_stats());
        let (solves, all) = (solves.rebuilds + solves.updates, all.rebuilds + all.updates);
        eprintln!("{propagator}: {steps} steps, {solves} solves instead of {all}");
        assert!(steps > 300, "{propagator}: {steps} steps");
        assert!(
            solves < all,
            "{propagator}: no SQP stopped at a fixed point ({solves} solves)"
        );
    }
}
