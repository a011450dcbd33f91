//! Runs the `fig4` scenario (or its quick version with `--quick`) and draws its figure.
//!
//! `cargo run --release -p fastslow-experiments --example fig4 -- OUT_DIR [--quick]`

use std::path::PathBuf;

use fastslow_experiments::Scenario;
use fastslow_experiments::plot::fig4_prediction;
use fastslow_experiments::predictive::{fig4_data, run_predictive};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let out = PathBuf::from(args.next().ok_or("usage: fig4 OUT_DIR [--quick]")?);
    let full = Scenario::builtin("fig4")?;
    let s = if args.next().as_deref() == Some("--quick") {
        full.quick()?
    } else {
        full
    };
    let dir = out.join(&s.name);
    let t = std::time::Instant::now();
    let outcomes = run_predictive(&s, &s.units(), 0, &dir)?;
    eprintln!(
        "{} units in {:.1} s",
        outcomes.len(),
        t.elapsed().as_secs_f64()
    );
    let results: Vec<_> = outcomes.into_iter().map(|o| o.result).collect();
    for runs in &results {
        for r in runs {
            println!(
                "{:>2} {:<18} {:<9} M-RMSE {:.3}/{:.3}/{:.3}  M-RMSZ {:.2}/{:.2}/{:.2}",
                r.run,
                r.config,
                r.learner,
                r.mrmse[0],
                r.mrmse[1],
                r.mrmse[2],
                r.mrmsz[0],
                r.mrmsz[1],
                r.mrmsz[2]
            );
        }
    }
    let files = fig4_prediction(&dir, "fig4", &fig4_data(&s, &results)?)?;
    eprintln!("wrote {} and {}", files.png.display(), files.svg.display());
    Ok(())
}
