//! The loop of `docs/use-on-your-robot.md`, complete: your own path (waypoints), prior (a
//! first-order identification of your robot), limits, the learner and the tube MPC in
//! real-time-iteration form, the safe fallbacks, and a log that `fastslow eval --dataset` reads.
//! A stand-in robot (the model (31) with other parameters than the prior, measurement noise and
//! one lost measurement) takes the place of yours.
//!
//! `cargo run --release -p fastslow-mpc --example your_robot`

use fastslow_dynamics::{ActuatorWeights, DT, Input, Path, State, first_order_weights, step};
use fastslow_learn::config::zoh_weights;
use fastslow_learn::{ActuatorSample, LearnerConfig, ModelQuery, PriorConfig, learner_by_name};
use fastslow_mpc::{InputFaultPolicy, Limits, MpcConfig, MpcController};
use nalgebra::{Matrix2, Vector2};
use std::io::Write;

/// Stands in for your robot: `measure` is your localisation + odometry, `apply` your command
/// interface. Its yaw responds slower and weaker than the prior says.
struct StandIn {
    s: State,
    w: ActuatorWeights,
    k: u64,
}

impl StandIn {
    fn measure(&self) -> State {
        // Deterministic pseudo-noise of about 1 cm / 0.01 rad/s; step 120 loses the odometry.
        let n = |i: u64| 0.01 * (((self.k * 7919 + i * 104_729) % 1000) as f64 / 500.0 - 1.0);
        let mut m = self.s + State::new(n(1), n(2), n(3), 2.0 * n(4), n(5));
        if self.k == 120 {
            m[3] = f64::NAN;
        }
        m
    }

    fn apply(&mut self, u: &Input) {
        self.s = step(&self.s, u, &self.w, DT);
        self.k += 1;
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // 1. Your path: the waypoints of a taught route (m), resampled to vertices every 0.4 m.
    let waypoints: Vec<Vector2<f64>> = [
        [0.0, 0.0],
        [15.0, 0.0],
        [22.0, 6.0],
        [22.0, 16.0],
        [12.0, 20.0],
    ]
    .iter()
    .map(|p| Vector2::new(p[0], p[1]))
    .collect();
    let path = Path::from_polyline(&waypoints, 0.4)?;

    // 2. Your prior: a first-order identification (gain K, time constant tau) per actuator, the
    //    rate-noise variance, and the second moment of typical regressors [command, rate].
    let cfg = LearnerConfig {
        prior_v: PriorConfig {
            w0: zoh_weights(1.0, 0.4),
            noise_var: 0.05,
            second_moment: Matrix2::new(1.0, 0.95, 0.95, 1.0),
        },
        prior_omega: PriorConfig {
            w0: zoh_weights(0.9, 0.25),
            noise_var: 0.03,
            second_moment: Matrix2::new(0.04, 0.036, 0.036, 0.04),
        },
        ..LearnerConfig::default()
    };
    let mut learner = learner_by_name("fast", &cfg)?;

    // 3. Your limits and the controller: 1.2 m/s, real-time iteration, never fail on bad input.
    let limits = Limits {
        v_max: 1.5,
        omega_max: 0.8,
        v_rate_max: 1.0,
        omega_rate_max: 2.0,
        progress_max: 2.0,
    };
    let config = MpcConfig {
        limits,
        desired_speed: 1.2,
        rti: true,
        input_faults: InputFaultPolicy::Fallback,
        ..MpcConfig::default()
    };
    let upcoming =
        (config.desired_speed * config.horizon as f64 * DT / path.mean_spacing()).ceil() as u32;
    let mut mpc = MpcController::new(config, path.clone())?;

    let mut robot = StandIn {
        s: State::zeros(),
        w: ActuatorWeights {
            v: first_order_weights(0.95, 0.5),
            omega: first_order_weights(0.75, 0.4),
        },
        k: 0,
    };
    let log_path = std::env::temp_dir().join("your_robot_log.csv");
    let mut log = std::io::BufWriter::new(std::fs::File::create(&log_path)?);
    writeln!(log, "run,t,v_cmd,omega_cmd,v,omega,vertex,x,y,theta")?;

    // 4. The run: warm up before the first measurement, then one iteration per control period.
    let mut model = learner.model(&ModelQuery {
        vertex: Some(0),
        upcoming,
    })?;
    mpc.warm_up(&robot.measure(), &model)?;
    learner.start_run();
    let (mut previous, mut vertex, mut max_ec) = (None::<(State, Input, u32)>, 0u32, 0.0f64);
    let mut finished = false;
    for k in 0..600 {
        mpc.prepare(&model)?; // linearise about the shifted plan while waiting for the measurement
        let m = robot.measure();
        if let Some((pm, pu, pv)) = previous {
            // A NaN makes that axis's sample `None`: nothing is learned from it.
            learner.observe(&ActuatorSample::from_measurements(
                Some(pv),
                pu[0],
                pm[3],
                m[3],
                pu[1],
                pm[4],
                m[4],
                DT,
            ))?;
        }
        model = learner.model(&ModelQuery {
            vertex: Some(vertex),
            upcoming,
        })?;
        let out = mpc.feedback(&m, &model)?; // finite and within the limits, whatever happened
        robot.apply(&out.command);
        if out.measurement_predicted || out.fallback {
            println!(
                "step {k}: measurement predicted {}, solver fallback {}",
                out.measurement_predicted, out.fallback
            );
        }
        vertex = path.vertex_at(out.progress) as u32;
        let f = |x: f64| {
            if x.is_finite() {
                x.to_string()
            } else {
                String::new()
            }
        }; // empty = missing
        writeln!(
            log,
            "1,{:.1},{},{},{},{},{vertex},{},{},{}",
            k as f64 * DT,
            out.command[0],
            out.command[1],
            f(m[3]),
            f(m[4]),
            f(m[0]),
            f(m[1]),
            f(m[2])
        )?;
        max_ec = max_ec.max(out.e_c.abs());
        previous = Some((m, out.command, vertex));
        if out.finished {
            finished = true;
            break;
        }
    }
    learner.finish_run();
    log.flush()?;
    let omega = model.omega.w;
    println!(
        "path {:.1} m, finished {finished}, {} steps, max |e_c| {max_ec:.3} m",
        path.length(),
        robot.k
    );
    println!(
        "learned yaw gain {:.3} (prior 0.9, robot 0.75)",
        -omega[0] / omega[1]
    );
    println!(
        "log: {} (fastslow eval --dataset {0} --learners static,fast)",
        log_path.display()
    );
    Ok(())
}
