//! The Warthog configuration: its table is what the identification gives on the DRIVE logs
//! (when they are present), and the simulated Warthog, identified back with the same
//! procedure, gives the table's gains and time constants back.

use std::path::PathBuf;

use fastslow_dynamics::{DT, Input};
use fastslow_sim::identify::fit_first_order;
use fastslow_sim::robot::identify_drive_log;
use fastslow_sim::{
    Configuration, Course, DriveParams, Plant, PlantConfig, Robot, SimError, Terrain, WARTHOG,
    warthog_params,
};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

fn data_dir() -> PathBuf {
    std::env::var_os("FASTSLOW_DRIVE_WARTHOG")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/datasets/drive-warthog")
        })
}

/// The shipped constants are the identification's output on the real files, to the printed
/// precision (3 decimals; 2 for σ_ω).
#[test]
fn table_is_the_identification_of_the_drive_logs() {
    let dir = data_dir();
    if !dir.is_dir() {
        eprintln!(
            "SKIPPED: no DRIVE Warthog data at {} (set FASTSLOW_DRIVE_WARTHOG)",
            dir.display()
        );
        return;
    }
    for (terrain, file) in [
        (Terrain::Concrete, "warthog_asphalt_rawlog.csv"),
        (Terrain::Grass, "warthog_grass_rawlog.csv"),
        (Terrain::Ice, "warthog_ice_windows.csv"),
        (Terrain::Sand, "warthog_sand_windows.csv"),
    ] {
        let text = std::fs::read_to_string(dir.join(file)).unwrap();
        let got = identify_drive_log(&text).unwrap().params();
        let want = warthog_params(terrain);
        let close = |a: f64, b: f64, tol: f64| (a - b).abs() <= tol;
        assert!(close(got.v_gain, want.v_gain, 5e-4), "{file}: {got:?}");
        assert!(close(got.v_tau, want.v_tau, 5e-4), "{file}: {got:?}");
        assert!(
            close(got.omega_gain, want.omega_gain, 5e-4),
            "{file}: {got:?}"
        );
        assert!(
            close(got.omega_tau, want.omega_tau, 5e-4),
            "{file}: {got:?}"
        );
        assert!(
            close(got.sigma_omega, want.sigma_omega, 5e-3),
            "{file}: {got:?}"
        );
    }
}

/// DRIVE-like excitation of the simulated Warthog on one terrain (turn-rate commands held 6 s,
/// speed command fixed), exact rate measurements, process noise on; returns the fits of the
/// yaw rate and the speed on [command applied, rate] at the simulator's period, and the mean
/// true speed.
fn identify_simulated(terrain: Terrain, seed: u64, minutes: f64) -> (f64, f64, f64, f64, f64) {
    let course = Course::new("flat", Course::circle().path().clone(), terrain, vec![]).unwrap();
    let cfg = PlantConfig {
        measurement_noise_scale: 0.0,
        seed,
        ..PlantConfig::warthog()
    };
    let mut plant = Plant::new(&course, cfg).unwrap();
    let mut rng = StdRng::seed_from_u64(seed);
    let steps = (minutes * 60.0 / DT) as usize;
    let (mut uw, mut w, mut uv, mut v) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut cmd = Input::new(1.0, 0.0);
    let mut speed = 0.0;
    for k in 0..steps {
        if k % 60 == 0 {
            // A new held step: speed 0.6–1.4 m/s, turn rate ±2 rad/s.
            cmd = Input::new(rng.random_range(0.6..1.4), rng.random_range(-2.0..2.0));
        }
        let before = plant.measure();
        let info = plant.step(cmd).unwrap();
        uw.push(info.applied[1]);
        w.push(before[4]);
        uv.push(info.applied[0]);
        v.push(before[3]);
        speed += plant.true_state()[3].abs();
    }
    // The last command has no next sample in the arrays: pad with the final state.
    uw.push(0.0);
    w.push(plant.measure()[4]);
    uv.push(0.0);
    v.push(plant.measure()[3]);
    let fw = fit_first_order(&[(&uw, &w)], DT, 1).unwrap();
    let fv = fit_first_order(&[(&uv, &v)], DT, 1).unwrap();
    (fw.gain, fw.tau, fv.gain, fv.tau, speed / steps as f64)
}

/// The simulated Warthog's yaw gain (at the run's mean speed, the simulator's gain falling
/// 4 %/(m/s)) and time constants come back from two hours of simulated data per terrain and
/// seed, three seeds: $K_\omega$ within 3 %, $\tau_\omega$ within 4 %, $K_v$ and $\tau_v$
/// within 1 %. Over 12 seeds the relative errors had means ≤ 0.2 % (no bias) and standard
/// deviations ≤ 0.7 % ($K_\omega$), ≤ 1.1 % ($\tau_\omega$), ≤ 0.2 % (speed), so each bound is
/// at least 3.5 σ.
#[test]
fn simulated_warthog_gives_its_table_back() {
    for entry in WARTHOG {
        let p: DriveParams = entry.params;
        for seed in 1..=3 {
            let (kw, tw, kv, tv, speed) = identify_simulated(entry.terrain, seed, 120.0);
            let rel = |got: f64, want: f64| (got - want).abs() / want;
            let what = format!(
                "{} seed {seed}: K_ω {kw:.4} vs {:.4}, τ_ω {tw:.3} vs {:.3}, K_v {kv:.4} vs {:.4}, \
                 τ_v {tv:.3} vs {:.3}",
                entry.terrain,
                p.omega_gain_at(speed),
                p.omega_tau,
                p.v_gain,
                p.v_tau
            );
            assert!(rel(kw, p.omega_gain_at(speed)) < 0.03, "{what}");
            assert!(rel(tw, p.omega_tau) < 0.04, "{what}");
            assert!(rel(kv, p.v_gain) < 0.01, "{what}");
            assert!(rel(tv, p.v_tau) < 0.01, "{what}");
        }
    }
}

/// The Warthog is its own robot: its parameters are the table (× the load factors when
/// loaded), the Grizzly's are unchanged, and `nominal` cannot be set for it.
#[test]
fn warthog_is_a_robot_level_choice() {
    for t in [
        Terrain::Concrete,
        Terrain::Grass,
        Terrain::Ice,
        Terrain::Sand,
    ] {
        let p = Robot::Warthog.params(Configuration::Nominal, &DriveParams::NOMINAL, t);
        assert_eq!(p, warthog_params(t));
        assert!(
            (0.15..=0.6).contains(&p.omega_gain),
            "low yaw gain on {t}: {p:?}"
        );
        let loaded = Robot::Warthog.params(Configuration::Loaded, &DriveParams::NOMINAL, t);
        assert!(loaded.omega_gain < p.omega_gain && loaded.omega_tau > p.omega_tau);
        assert_eq!(
            Robot::Grizzly.params(Configuration::Loaded, &DriveParams::NOMINAL, t),
            Configuration::Loaded.params(t)
        );
    }
    assert_eq!(
        warthog_params(Terrain::Gravel),
        warthog_params(Terrain::Grass)
    );
    let course = Course::circle();
    let plant = Plant::new(&course, PlantConfig::warthog()).unwrap();
    assert_eq!(plant.true_params(), warthog_params(Terrain::Concrete));
    let bad = PlantConfig {
        nominal: DriveParams {
            omega_gain: 0.5,
            ..DriveParams::NOMINAL
        },
        ..PlantConfig::warthog()
    };
    assert!(matches!(
        Plant::new(&course, bad),
        Err(SimError::InvalidSetting {
            name: "nominal",
            ..
        })
    ));
    let cfg: PlantConfig = toml::from_str("robot = \"warthog\"").unwrap();
    assert_eq!(cfg.robot, Robot::Warthog);
    assert!(toml::from_str::<PlantConfig>("robot = \"husky\"").is_err());
}

#[test]
fn bad_drive_logs_are_errors() {
    assert!(matches!(
        identify_drive_log(""),
        Err(SimError::BadLog { line: 1, .. })
    ));
    assert!(matches!(
        identify_drive_log("run,t,v_cmd\n0,0,1\n"),
        Err(SimError::BadLog { line: 1, .. })
    ));
    let header = "terrain,run,t,v_cmd,omega_cmd,v,omega\n";
    assert!(matches!(
        identify_drive_log(&format!("{header}ice,0,0,1,x,0,0\n")),
        Err(SimError::BadLog { line: 2, .. })
    ));
    assert!(matches!(
        identify_drive_log(&format!("{header}ice,0,0,1,0\n")),
        Err(SimError::BadLog { line: 2, .. })
    ));
    assert!(matches!(
        identify_drive_log(&format!("{header}ice,0,0,1,1,0,0\n")),
        Err(SimError::Identification { .. })
    ));
}

/// The baseline follower for a slow yaw response drives the simulated Warthog around every
/// course at 1 m/s, `fig4` at 1.5 m/s and `offroad` at 2 m/s (three seeds each), where the
/// Grizzly's follower loses the path. (Faster — the circle at 1.5, fig4 at 2 m/s — some seeds
/// lose it: RMS 0.7–2.4 m.)
#[test]
fn slow_yaw_follower_drives_the_warthog() {
    use fastslow_sim::{PurePursuit, WARTHOG_LIMITS, simulate_run};
    for name in Course::NAMES {
        let course = Course::by_name(name).unwrap();
        let speeds: &[f64] = match name {
            "circle" => &[1.0],
            "fig4" => &[1.0, 1.5],
            _ => &[1.0, 1.5, 2.0],
        };
        for (&speed, seed) in speeds.iter().flat_map(|s| [(s, 3), (s, 4), (s, 5)]) {
            let cfg = PlantConfig {
                seed,
                ..PlantConfig::warthog()
            };
            let mut plant = Plant::new(&course, cfg).unwrap();
            let follower = PurePursuit::for_slow_yaw(speed, WARTHOG_LIMITS);
            let log = simulate_run(&mut plant, &follower, 1, 600.0).unwrap();
            let what = format!(
                "{name} at {speed}, seed {seed}: finished {}, RMS {:.3}, max {:.3}",
                log.finished, log.rms_lateral_error, log.max_lateral_error
            );
            assert!(log.finished && log.rms_lateral_error < 0.2, "{what}");
            assert!(log.max_lateral_error < 0.6, "{what}");
        }
    }
    // The Grizzly's follower does lose it (so the test above is about the follower).
    let course = Course::circle();
    let mut plant = Plant::new(&course, PlantConfig::warthog()).unwrap();
    let log = simulate_run(&mut plant, &PurePursuit::new(1.5), 1, 600.0).unwrap();
    assert!(!log.finished || log.rms_lateral_error > 1.0);
}
