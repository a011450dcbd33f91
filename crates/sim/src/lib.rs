//! # fastslow-sim: the simulated Clearpath Grizzly
//!
//! The "true" plant of every experiment: a 900 kg skid-steer robot modelled as a unicycle with
//! first-order speed and yaw-rate actuators (the structure of paper eq. (31)), whose gains and
//! time constants depend on the **operating configuration** and the **terrain** under the
//! robot, plus what a real robot adds: actuator limits, heteroscedastic process noise,
//! stereo-VT&R-like localisation noise, an optional one-step command latency, and the paper's
//! repeatable "ice patch" disturbance. The controller never sees the configuration or the
//! terrain. Everything random is drawn from one seeded `StdRng`: same seed, same run, bit for
//! bit. Beyond the paper: location-dependent **disturbance patches** (repeatable or moving from
//! run to run) and **payload changes** ([`events`]), scheduled sensor and actuator **faults**
//! ([`faults`]), and a second, harder **robot**, a Warthog identified from real data
//! ([`robot`], `docs/warthog.md`). Their randomness has streams of its own, so with none of them
//! set the plant is bit-identical to the paper's (a test pins it).
//!
//! - [`Plant`] (built from a [`Course`] and a [`PlantConfig`]): `reset_to_start`, `measure`
//!   (and `measurement`, which tells a missing or stale measurement apart), `step` (returning a
//!   [`StepInfo`]: applied command, factors, active patches, configuration and faults),
//!   `true_state`, `current_vertex`, `finished`; see [`plant`] for the order of effects in a
//!   step.
//! - [`DisturbancePatch`], [`PayloadChange`], [`Fault`]: the lists `patches`,
//!   `payload_changes`, `faults` of [`PlantConfig`], with their TOML forms in [`events`] and
//!   [`faults`]; [`Robot`] (`grizzly`, `warthog`) and [`PlantConfig::warthog`].
//! - [`identify::fit_first_order`]: the first-order least-squares fit used to identify the
//!   Warthog (and to check the simulated one gives its table back).
//! - [`Course`]: [`Course::fig4`], [`Course::circle`], [`Course::offroad`] (pictures below).
//! - [`PurePursuit`]: a baseline follower that uses only measurements, and [`simulate_runs`],
//!   which turns runs into log records ([`SimSample`]); [`fig4_sequence`] is the paper's Fig. 4
//!   sequence of 20 configurations.
//!
//! ```
//! use fastslow_sim::{Configuration, Course, Disturbance, Plant, PlantConfig, PurePursuit};
//!
//! let course = Course::circle();
//! let mut plant = Plant::new(&course, PlantConfig {
//!     configuration: Configuration::Loaded,
//!     disturbance: Some(Disturbance::ice_patch()),
//!     seed: 1,
//!     ..PlantConfig::default()
//! })?;
//! let mut follower = PurePursuit::new(2.0);
//! while !plant.finished() && plant.time() < 120.0 {
//!     let cmd = follower.command(course.path(), &plant.measure());
//!     let info = plant.step(cmd)?;
//!     assert_eq!(info.omega_factor, if info.vertex >= 100 { 0.5 } else { 1.0 });
//! }
//! assert!(plant.finished());
//! # Ok::<(), fastslow_sim::SimError>(())
//! ```
//!
//! ## The actuators
//! For $y \in \\{v, \omega\\}$ with command $u$: $\dot y = (K u - y)/\tau + \eta$, discretised
//! exactly (zero-order hold) at $dt = 0.1$ s: $y_{k+1} = a y_k + (1-a) K u_k + dt\\,\eta_k$ with
//! $a = e^{-dt/\tau}$. This is exactly linear in $[u_k, y_k]$, so it is the regression model of
//! eq. (31) with $\mathbf w = [(1-a)K/dt, -(1-a)/dt]$ ([`DriveParams::discrete_weights`]); the
//! learners' job is to find $K$ and $\tau$ as they change along the path and between runs. Two
//! mild effects beyond the model make the truth only *locally* linear, as the paper assumes:
//! the yaw gain falls with speed, $K_\omega(v) = K_\omega(1 - 0.04|v|)$ (skid-steer yaw slip
//! grows with lateral acceleration: −8 % at 2 m/s), and the gains change with the terrain under
//! the robot. The pose integrates the step's mean $v$ and $\omega$ along an exact arc (the
//! model uses the start-of-step values), a small unmodelled kinematic effect.
//!
//! ## Parameter table
//! Effective parameter = nominal × terrain factor × load factor; the understeer/oversteer
//! factor multiplies the turn-rate *command* between the controller and the robot (as in the
//! paper, where it was done in software).
//!
//! | | $K_v$ | $\tau_v$ (s) | $K_\omega$ | $\tau_\omega$ (s) | $\sigma_v$ (m/s²) | $\sigma_\omega$ (rad/s²) |
//! |---|---|---|---|---|---|---|
//! | **Nominal, concrete** | 0.98 | 0.50 | 0.85 | 0.30 | 0.08 | 0.10 |
//! | × gravel | 0.95 | 1.15 | 0.80 | 1.30 | 0.25 | 0.35 |
//! | × sand | 0.90 | 1.40 | 0.65 | 1.60 | 0.20 | 0.30 |
//! | × grass | 0.95 | 1.10 | 0.75 | 1.20 | 0.15 | 0.20 |
//! | × ice | 0.85 | 1.20 | 0.50 | 1.00 | 0.10 | 0.12 |
//! | × Loaded (6 gravel bags) | 0.97 | 1.30 | 0.85 | 1.60 | — | — |
//!
//! | configuration | turn-rate command factor | loaded |
//! |---|---|---|
//! | `nominal` | 1.0 | no |
//! | `loaded` | 1.0 | yes |
//! | `understeer` | 0.7 | no |
//! | `oversteer` | 1.2 | no |
//! | `loaded-understeer` | 0.7 | yes |
//! | `loaded-oversteer` | 1.2 | yes |
//!
//! Names parse case-insensitively with `-`, `_`, spaces or `&` between the words
//! (`"Loaded & Understeer"` works). The noise columns are the standard deviations of the
//! process noise $\eta$ **at 2 m/s**; they scale with $0.5 + 0.25|v|$ (a faster ride is
//! rougher), and terrain sets them rather than multiplying them.
//!
//! Why these numbers:
//! - **Speed, nominal.** The Grizzly's wheel-speed loop tracks well on concrete (gain 0.98: a
//!   little slip) and a 900 kg robot with ~2 kW per side reaches 2 m/s in about 1.5 s, i.e.
//!   $3\tau_v$: $\tau_v = 0.5$ s.
//! - **Yaw, nominal.** Skid-steer turning scrubs the wheels sideways, so the yaw response
//!   loses gain even on concrete (0.85) and is faster than the speed response (0.3 s: yaw
//!   inertia is small relative to the available differential torque).
//! - **Terrain.** The Warthog data in `shared/datasets/drive-warthog/` (a 470 kg skid-steer)
//!   shows time constants of 0.2–2 s and a steady-state $\omega/\omega^{cmd}$ of only
//!   0.15–0.5 on loose ground (a first-order fit of the whole logs, `docs/warthog.md`, finds
//!   gains of 0.41–0.56 and yaw time constants of 1.3–3.9 s: the simulated Warthog uses those);
//!   the Grizzly's tighter yaw loop and our "nominal = concrete" reference put its yaw gains at 0.85 (concrete) down to 0.55 (sand) and 0.43 (ice), with
//!   loose ground also slowing the response (sand bulldozing: $\tau$ × 1.4–1.6). Loose,
//!   uneven ground (gravel most of all) adds the most process noise; ice is smooth but
//!   slippery. Over all configurations and terrains the effective time constants span
//!   0.30–0.91 s and the gains 0.36–0.98 (a test keeps them inside the Warthog's 0.2–2 s).
//! - **Loaded.** Six gravel bags (~150 kg, +17 % mass) at the rear add mass and much more yaw
//!   inertia and normal load on the rear wheels, which scrub harder when turning: speed a bit
//!   slower ($\tau_v$ × 1.3), yaw clearly slower and weaker ($\tau_\omega$ × 1.6,
//!   $K_\omega$ × 0.85). The paper says the rotational dynamics differ most between
//!   configurations; so do ours.
//!
//! ## Limits and noise
//! | quantity | value | why |
//! |---|---|---|
//! | $\lvert v^{cmd}\rvert$ | ≤ 3.0 m/s | the paper's fastest set-point; with $K_v<1$ the top speed stays below 3 m/s (paper: 2.7 m/s) |
//! | $\lvert\omega^{cmd}\rvert$ | ≤ 1.5 rad/s | a 4 m radius turn at 3 m/s needs 0.75 rad/s of yaw, before gain loss |
//! | $\lvert\Delta v^{cmd}\rvert/dt$ | ≤ 2.5 m/s² | ~0.25 g, what the drive train delivers |
//! | $\lvert\Delta\omega^{cmd}\rvert/dt$ | ≤ 5 rad/s² | yaw rate command slew of the low-level controller |
//! | position noise | 3 cm per axis | stereo VT&R repeat localisation is accurate to a few cm |
//! | heading noise | 0.5° | under a degree |
//! | pose-error correlation time | 1 s | VT&R errors drift slowly rather than being white |
//! | speed / turn-rate noise | 0.01 m/s / 0.005 rad/s | wheel odometry and gyro, averaged over the 0.1 s period |
//! | latency (switch) | one step (0.1 s) | an unmodelled delay for robustness studies |
//!
//! Measured rates enter a one-step regression both as regressor ($\omega_k$) and in the target
//! ($(\omega_{k+1}-\omega_k)/dt$), so measurement noise biases a least-squares fit of the weights
//! (errors in variables): with these defaults, on the follower's fig4 runs, both yaw weights
//! come out about 6 % too large (the response looks slightly faster) while the steady-state gain
//! is right within 1 % (tested in `tests/plant.rs`). Set `measurement_noise_scale` to 0 for
//! exact rates.
//!
//! Limits are enforced on the command interface (rate limit against the previously applied
//! command, then magnitude); the under/oversteer and disturbance factors act after them, as a
//! property of the vehicle.
//!
//! ## Courses
//! All use [`fastslow_dynamics::DEFAULT_VERTEX_SPACING`] = 0.4 m between vertices.
//!
//! | course | picture | what |
//! |---|---|---|
//! | `fig4` | `docs/fig4.svg` | 65 m open path, gentle left/right curves (radii 7–10 m), concrete → sand → gravel → concrete |
//! | `circle` | `docs/circle.svg` | two laps of a 6.37 m radius circle, 100 vertices a lap, vertex 100 = start of lap 2, concrete |
//! | `offroad` | `docs/offroad.svg` | 175 m open course, 4–5 m radius turns between 18–30 m straights, grass with gravel and sand |
//!
//! The pictures are committed under `crates/sim/docs/` and regenerated with
//! `cargo run -p fastslow-sim --example course_svgs` (a test checks they are current).
//!
//! ## Disturbances, faults, robots (second stage)
//! | what | setting (`[plant]` in a scenario) | repeatable? | reported in |
//! |---|---|---|---|
//! | factors on commands, gains, time constants over vertices `[from, to)` | `[[plant.patches]]` | yes | [`StepInfo::patches`], `v_factor`, `omega_factor` |
//! | the same patch moved by up to ±`shift` vertices per run | `[[plant.patches]]` with `shift` | no (seeded per run) | [`Plant::patch_ranges`] |
//! | configuration change (payload dropped / added) at `at_s` | `[[plant.payload_changes]]` | yes | [`StepInfo::configuration`], `payload_change` |
//! | the same at a time uniform in `[at_s, latest_s]` | with `latest_s` | no (seeded per run) | [`Plant::payload_change_times`] |
//! | NaN / missing (optionally intermittent) measurement, dropout, localisation jump | `[[plant.faults]]`, `kind = …` | yes | [`StepInfo::faults`], [`Plant::measurement`] |
//! | stuck or saturated actuator | `[[plant.faults]]` | yes | [`StepInfo::faults`], [`StepInfo::applied`] |
//! | the Warthog instead of the Grizzly | `robot = "warthog"` | — | [`Plant::true_params`] |
//!
//! The legacy [`Disturbance`] (`disturbance = { from_vertex, omega_factor }`) still works: it is
//! one open-ended patch, applied after the list.
//!
//! ## Log records
//! [`SimSample`] rows are 1-based in `run` (run 1 is the paper's run 1), one per 0.1 s, with the
//! measured state and the command sent at that time.
//!
//! # Examples
//!
//! Run from the repository root with
//! `cargo run --release -p fastslow-sim --example NAME` (every example of the workspace:
//! `EXAMPLES.md` at the repository root):
//!
//! | example | what it shows |
//! |---|---|
//! | `follower_stats` | the plant driven by the pure-pursuit follower on every course and configuration (getting started) |
//! | `course_svgs` | writes the course pictures `crates/sim/docs/*.svg` |
//! | `identify_warthog` | identifies the Warthog's parameter table from the real DRIVE logs |

pub mod course;
pub mod error;
pub mod events;
pub mod faults;
pub mod follower;
pub mod identify;
pub mod params;
pub mod plant;
pub mod robot;
pub mod runs;
pub mod svg;

pub use course::{Course, TerrainPatch};
pub use error::SimError;
pub use events::{DisturbancePatch, PayloadChange};
pub use faults::{Fault, FaultFlags, Measurement};
pub use follower::PurePursuit;
pub use params::{
    ActuatorLimits, Configuration, DriveParams, LOADED, MeasurementNoise, Terrain, TerrainFactors,
    YAW_GAIN_LOSS_PER_SPEED,
};
pub use plant::{Disturbance, Plant, PlantConfig, StepInfo};
pub use robot::{Robot, WARTHOG, WARTHOG_LIMITS, WARTHOG_TURN_RATE_NOISE, warthog_params};
pub use runs::{RunLog, SimSample, fig4_sequence, run_seed, simulate_run, simulate_runs};
pub use svg::course_svg;
