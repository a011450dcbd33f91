//! Identify the simulated Warthog's parameter table ([`fastslow_sim::WARTHOG`]) from the real
//! DRIVE logs, by the procedure of `crates/sim/docs/warthog.md`.
//!
//! ```text
//! cargo run --release -p fastslow-sim --example identify_warthog -- [DIR]
//! ```
//! `DIR` defaults to `../shared/datasets/drive-warthog` beside the workspace (or
//! `$FASTSLOW_DRIVE_WARTHOG`). The data is read, never copied into the project.

use std::path::PathBuf;

use fastslow_sim::robot::{DriveLogFit, identify_drive_log};

const FILES: [(&str, &str); 4] = [
    ("concrete (asphalt)", "warthog_asphalt_rawlog.csv"),
    ("grass", "warthog_grass_rawlog.csv"),
    ("ice", "warthog_ice_windows.csv"),
    ("sand", "warthog_sand_windows.csv"),
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("FASTSLOW_DRIVE_WARTHOG").map(PathBuf::from))
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/datasets/drive-warthog")
        });
    if !dir.is_dir() {
        return Err(format!(
            "no DRIVE Warthog data at {} (give the folder)",
            dir.display()
        )
        .into());
    }
    println!(
        "| terrain | segments | ω pairs (skipped) | K_ω fit | τ_ω (s) | ω resid 0.05 s / 0.1 s (rad/s²) \
         | gyro σ (rad/s) | mean |v| | K_ω(0) | σ_ω @2 m/s | v pairs (missing, unheld) | K_v | τ_v (s) |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (label, file) in FILES {
        let path = dir.join(file);
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let fit: DriveLogFit = identify_drive_log(&text).map_err(|e| format!("{file}: {e}"))?;
        let p = fit.params();
        println!(
            "| {label} | {} | {} ({}) | {:.3} | {:.3} | {:.3} / {:.3} | {:.4} | {:.3} | {:.3} | {:.2} | {} ({}, {}) | {:.3} | {:.3} |",
            fit.segments,
            fit.omega.samples,
            fit.omega.skipped,
            fit.omega.gain,
            fit.omega.tau,
            fit.omega.residual_std,
            fit.omega_at_sim_period.residual_std,
            fit.gyro_noise,
            fit.mean_speed,
            p.omega_gain,
            p.sigma_omega,
            fit.v.samples,
            fit.v.skipped,
            fit.v.unheld,
            p.v_gain,
            p.v_tau,
        );
    }
    Ok(())
}
