//! The closed loop of `closed_loop` and `timing` scenarios: a learner inside the tube MPC on the
//! simulated Grizzly, run after run (Figs. 5-7, Sec. VI-A).
//!
//! Each control step, in this order:
//! 1. measure the robot (localisation noise; the controller never sees the true state);
//! 2. give the learner the previous transition (command applied at $k-1$, measured $v$, $\omega$
//!    at $k-1$ and $k$) — a learner never sees the future;
//! 3. ask the learner for the model of the upcoming section: from the current vertex, as many
//!    vertices as the horizon covers at the desired speed (with `learner.horizon_models =
//!    "per-stage"`, one model per stage from the vertex each stage is expected at: where the
//!    previous plan put it);
//! 4. solve the MPC with that model and apply its command to the plant.
//!
//! One learner persists over the unit's runs (`start_run` / `finish_run` around each), so the
//! long-term learners see the earlier runs. With `--experience` the learner starts from the
//! unit's persistent memory and the unit drives the runs after those it holds, saving it after
//! each run ([`crate::experience`]). Every fault that acts (`[[faults]]`, [`crate::faults`]) is
//! recorded per step ([`crate::closed_loop::StepLog::faults`]) and counted per run. A learner error does not stop the run: the step uses
//! the static prior's model instead and the event is counted (`learner_fallbacks`), a documented
//! safe fallback; the MPC has its own (see `fastslow_mpc`).

use std::time::Instant;

use fastslow_dynamics::{DT, RobotModel};
use fastslow_learn::{ActuatorSample, HorizonModels, ModelQuery, StageQuery, learner_by_name};
use fastslow_mpc::{HorizonModel, MpcController};
use fastslow_sim::{Configuration, Course, Disturbance, Plant, PlantConfig};

use crate::closed_loop::{ClosedLoopRun, ClosedLoopUnit};
use crate::error::{ExperimentError, Result};
use crate::experience::Memory;
use crate::scenario::{Kind, Scenario, UnitSpec};

/// Longest a closed-loop run may take before it counts as not finished (s).
pub const MAX_RUN_TIME: f64 = 400.0;

fn failed(what: &str, e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Run {
        what: what.to_string(),
        message: e.to_string(),
    }
}

/// Names of the measurement faults that acted on a measurement.
fn fault_names(f: &fastslow_sim::FaultFlags) -> Vec<&'static str> {
    let mut v = Vec::new();
    for (on, name) in [
        (f.nan_measurement, "nan-measurement"),
        (f.missing_measurement, "missing-measurement"),
        (f.dropout, "dropout"),
        (f.localisation_jump, "localisation-jump"),
    ] {
        if on {
            v.push(name);
        }
    }
    v
}

/// Contouring error of the plan's first predicted state $\bar s_1$ by the plant's path geometry
/// (projection started at the plan's own progress $d_1$); NaN without a plan.
fn predicted_ec(
    path: &fastslow_dynamics::Path,
    mpc: &MpcController,
    out: &fastslow_mpc::ControlSummary,
) -> f64 {
    let Some(s1) = mpc.plan().first() else {
        return f64::NAN;
    };
    let p = nalgebra::Vector2::new(s1[0], s1[1]);
    let guess = mpc.plan_progress().first().copied().unwrap_or(out.progress);
    let d = path.project(&p, guess);
    path.lag_contouring(&p, d).e_c
}

/// The vertex each horizon stage is expected to start at, into `out`: stage 0 at the robot's
/// `vertex`, stage $k \ge 1$ where the previous plan put it (its $d_{k+1}$ is this step's
/// $d_k$), never behind the stage before; without a moving plan, the `upcoming` vertices spread
/// evenly over the stages (the desired speed).
fn stage_vertices(
    path: &fastslow_dynamics::Path,
    mpc: &MpcController,
    vertex: u32,
    upcoming: u32,
    out: &mut Vec<u32>,
) {
    let n = mpc.config().horizon;
    let plan = mpc.plan_progress();
    let moving = plan.len() == n && n > 1 && plan[n - 1] > plan[0];
    out.clear();
    out.push(vertex);
    for k in 1..n {
        let guess = if moving {
            path.vertex_at(plan[k]) as u32
        } else {
            vertex + (k as u64 * u64::from(upcoming) / n as u64) as u32
        };
        out.push(guess.max(out[k - 1]));
    }
}

/// One model for every stage, or one per stage.
fn horizon(models: &[RobotModel]) -> HorizonModel<'_> {
    match models {
        [m] => HorizonModel::Single(m),
        ms => HorizonModel::PerStage(ms),
    }
}

/// Runs one unit (a learner's run sequence with one propagator and backend) in closed loop.
/// A `timing` scenario stops each run after `timing_steps` control steps.
///
/// # Errors
/// [`ExperimentError::ScenarioInvalid`] for a predictive scenario, [`ExperimentError::Run`]
/// when the course, plant, controller or learner cannot be set up, or the plant rejects a
/// command (never expected: commands are clamped by the controller).
pub fn run_closed_loop_unit(scenario: &Scenario, unit: &UnitSpec) -> Result<ClosedLoopUnit> {
    run_closed_loop_unit_traced(scenario, unit, &mut |_| {})
}

/// What [`run_closed_loop_unit_traced`] reports of each control step (diagnostics of the
/// learners inside the loop; nothing of it is stored in the unit's tables).
#[derive(Debug, Clone, Copy)]
pub struct StepTrace {
    /// Run number (from 1).
    pub run: u32,
    /// Vertex the model was queried at.
    pub vertex: u32,
    /// Measured state at the step.
    pub measured: fastslow_dynamics::State,
    /// Command applied.
    pub command: fastslow_dynamics::Input,
    /// Model handed to the MPC.
    pub model: RobotModel,
    /// Rotational axis: accepted past runs and effective points of the long-term fit (0 for
    /// learners without long-term learning).
    pub omega_accepted: usize,
    /// As `omega_accepted`: $\sum_i l_i n_i$.
    pub omega_fit_points: f64,
}

/// As [`run_closed_loop_unit`], calling `trace` once per control step.
///
/// # Errors
/// As [`run_closed_loop_unit`].
pub fn run_closed_loop_unit_traced(
    scenario: &Scenario,
    unit: &UnitSpec,
    trace: &mut dyn FnMut(&StepTrace),
) -> Result<ClosedLoopUnit> {
    if scenario.kind == Kind::Predictive {
        return Err(ExperimentError::ScenarioInvalid {
            file: format!("scenarios/{}.toml", scenario.name).into(),
            field: "kind".into(),
            message: "the closed-loop driver needs kind = \"closed_loop\" or \"timing\"".into(),
        });
    }
    let course = Course::by_name(&scenario.course).map_err(|e| failed("course", e))?;
    let configs = scenario.configuration_per_run()?;
    let setting = scenario.setting(unit);
    let cfg = setting.learner;
    let static_model = learner_by_name("static", &cfg)
        .and_then(|mut l| {
            l.model(&ModelQuery {
                vertex: None,
                upcoming: 0,
            })
        })
        .map_err(|e| failed("static prior", e))?;
    let mut learner = learner_by_name(&unit.learner, &cfg).map_err(|e| failed("learner", e))?;
    let mpc_cfg = scenario.mpc_config(unit);
    let mut mpc = MpcController::new(mpc_cfg.clone(), course.path().clone())
        .map_err(|e| failed("controller", e))?;
    // Vertices the horizon covers at the desired speed (the upcoming section of Sec. IV-B).
    let spacing = course.path().mean_spacing();
    let upcoming = ((setting.desired_speed * mpc_cfg.horizon as f64 * DT) / spacing).ceil() as u32;
    let per_stage = cfg.horizon_models == HorizonModels::PerStage;
    let mut stages: Vec<u32> = Vec::with_capacity(mpc_cfg.horizon);
    let max_steps = match scenario.kind {
        Kind::Timing => scenario.timing_steps as usize,
        _ => (MAX_RUN_TIME / DT) as usize,
    };
    // `--experience`: the unit's memory, loaded before its first run and saved after each.
    let experience = scenario.overrides.experience.as_ref();
    let mut memory = match experience {
        Some(e) => {
            let m = Memory::open(&e.dir, scenario, unit)?;
            m.restore(learner.as_mut())?;
            Some(m)
        }
        None => None,
    };
    let (first, last) = scenario.run_range(unit);
    if let (Some(e), Some(m)) = (experience, &memory)
        && m.runs() + 1 != first
    {
        return Err(ExperimentError::Experience {
            path: crate::experience::unit_dir(&e.dir, unit),
            message: format!(
                "held {} runs when the invocation started and holds {} now: another process is using it",
                first - 1,
                m.runs()
            ),
        });
    }
    let limits = mpc_cfg.limits;
    let mut runs = Vec::with_capacity(last.saturating_sub(first).saturating_add(1) as usize);
    for run in first..=last {
        let config = &configs[run as usize - 1];
        let configuration: Configuration =
            config.parse().map_err(|e| failed("configuration", e))?;
        let plant_cfg = PlantConfig {
            configuration,
            disturbance: setting.disturbance.map(|d| Disturbance {
                omega_factor: d.factor,
                from_vertex: d.from_vertex as usize,
            }),
            seed: scenario.plant_seed(unit.replicate, run),
            ..setting.plant.clone()
        };
        let mut plant = Plant::new(&course, plant_cfg).map_err(|e| failed("plant", e))?;
        mpc.reset();
        // Start the run warm: the solver set up and an initial plan made from the robot at rest
        // before the first measurement (the flat-tail item of the performance issue: otherwise
        // the first steps of every run are the slowest of the loop).
        let start = plant.measure();
        if start.iter().all(|x| x.is_finite()) {
            mpc.warm_up(&start, &static_model)
                .map_err(|e| failed("controller warm-up", e))?;
        }
        learner.start_run();
        // The model(s) of the last step: one, or one per stage.
        let mut models = vec![static_model];
        let mut rec = ClosedLoopRun {
            run,
            config: config.clone(),
            command_limits: [limits.v_max, limits.omega_max],
            ..ClosedLoopRun::default()
        };
        let mut payload_change: Option<usize> = None;
        let mut previous: Option<(fastslow_dynamics::State, fastslow_dynamics::Input, u32)> = None;
        let mut learner_fallbacks = 0usize;
        for _ in 0..max_steps {
            if plant.finished() {
                break;
            }
            // Real-time iteration: the preparation phase runs before the measurement arrives and
            // is not part of the timed feedback step.
            if mpc_cfg.rti {
                mpc.prepare(horizon(&models))
                    .map_err(|e| failed("controller preparation", e))?;
            }
            let t0 = Instant::now();
            // A measurement that did not arrive reaches the controller as NaN (so its fallback
            // policy sees it), not as the previous one repeated.
            let m = plant
                .measurement()
                .map_or(fastslow_dynamics::State::repeat(f64::NAN), |r| r.state);
            let mut faults = fault_names(&plant.measurement_faults());
            let vertex = plant.current_vertex() as u32;
            let start_s = plant.time();
            let learner_failed = setting.learner_faults.iter().any(|f| f.active(start_s));
            if learner_failed {
                // The injected learner error: its sample is lost and the model falls back.
                faults.push("learner-error");
                learner_fallbacks += 1;
            } else if let Some((pm, pu, pv)) = previous {
                let sample = ActuatorSample::from_measurements(
                    Some(pv),
                    pu[0],
                    pm[3],
                    m[3],
                    pu[1],
                    pm[4],
                    m[4],
                    DT,
                );
                if learner.observe(&sample).is_err() {
                    learner_fallbacks += 1;
                }
            }
            let whole = ModelQuery {
                vertex: Some(vertex),
                upcoming,
            };
            // An injected learner error (counted above) skips the learner: the static prior.
            let learnt = !learner_failed
                && if per_stage {
                    stage_vertices(course.path(), &mpc, vertex, upcoming, &mut stages);
                    let q = StageQuery {
                        whole,
                        stage_vertices: &stages,
                    };
                    learner.stage_models(&q, &mut models).is_ok()
                } else {
                    learner.model(&whole).is_ok_and(|model| {
                        models.clear();
                        models.push(model);
                        true
                    })
                }
                && models.iter().all(|m| m.v.is_valid() && m.omega.is_valid());
            if !learnt {
                if !learner_failed {
                    learner_fallbacks += 1;
                }
                models.clear();
                models.push(static_model);
            }
            // Stage 0's model (the only one unless per stage) for the trace.
            let model = models[0];
            let stops_before = mpc.stats().stops;
            let out = mpc
                .feedback(&m, horizon(&models))
                .map_err(|e| failed("controller step", e))?;
            let step_time = t0.elapsed().as_secs_f64();
            let info = plant
                .step(out.command)
                .map_err(|e| failed("plant step", e))?;
            if info.faults.actuator_stuck {
                faults.push("actuator-stuck");
            }
            if info.faults.actuator_saturated {
                faults.push("actuator-saturation");
            }
            if info.payload_change != payload_change {
                payload_change = info.payload_change;
                faults.push("payload-change");
            }
            for f in &faults {
                *rec.fault_steps.entry((*f).to_string()).or_default() += 1;
            }
            rec.predicted_steps += usize::from(out.measurement_predicted);
            rec.stops += usize::from(mpc.stats().stops > stops_before);
            let sel = learner.selection().map(|s| &s.omega);
            trace(&StepTrace {
                run,
                vertex,
                measured: m,
                command: out.command,
                model,
                omega_accepted: sel.map_or(0, |s| s.n_accepted()),
                omega_fit_points: sel.map_or(0.0, |s| s.fit_points),
            });
            previous = Some((m, out.command, vertex));
            let s = plant.true_state();
            rec.vertex.push(plant.current_vertex() as u32);
            rec.lateral_error.push(plant.lateral_error());
            rec.x.push(s[0]);
            rec.y.push(s[1]);
            rec.speed.push(s[3]);
            rec.step_time.push(step_time);
            rec.slack_steps += usize::from(out.slack_used > 1e-6);
            rec.fallbacks += usize::from(out.fallback);
            rec.relaxed_steps += usize::from(out.tightening_relaxed > 0);
            *rec.qp_status
                .entry(out.status.name().to_string())
                .or_default() += 1;
            let l = &mut rec.steps;
            l.t.push(plant.time() - DT);
            l.v_cmd.push(out.command[0]);
            l.omega_cmd.push(out.command[1]);
            l.x.push(m[0]);
            l.y.push(m[1]);
            l.theta.push(m[2]);
            l.v.push(m[3]);
            l.omega.push(m[4]);
            l.sigma_ec.push(out.sigma_ec);
            l.slack.push(out.slack_used);
            l.qp_status.push(out.status.name().to_string());
            l.fallback.push(out.fallback);
            l.ec_pred.push(predicted_ec(course.path(), &mpc, &out));
            l.ec_measured.push(out.e_c);
            l.omega_true.push(s[4]);
            l.faults.push(faults.join(","));
        }
        rec.learner_fallbacks = learner_fallbacks;
        rec.finished = plant.finished();
        learner.finish_run();
        if let Some(m) = memory.as_mut() {
            m.save(learner.as_ref(), run, config)?;
        }
        runs.push(rec);
    }
    Ok(ClosedLoopUnit {
        learner: unit.learner.clone(),
        propagator: unit.propagator.clone(),
        backend: unit.backend.clone(),
        runs,
    })
}
