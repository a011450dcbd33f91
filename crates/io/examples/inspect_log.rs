//! Loads robot logs and prints what the loader found, or the one-line error.
//!
//! `cargo run -p fastslow-io --example inspect_log -- FILE.csv [FILE.parquet ...]`

fn main() {
    let mut failed = false;
    for path in std::env::args().skip(1) {
        match fastslow_io::Log::read(&path) {
            Ok(log) => println!(
                "{path}: {} rows, {} runs, {} contiguous blocks, dt = {} s, missing: {}, labels: {:?}, extras: {:?}",
                log.len(),
                log.runs().len(),
                log.blocks().count(),
                log.sample_period,
                log.missing,
                log.labels.keys().collect::<Vec<_>>(),
                log.extras.keys().collect::<Vec<_>>(),
            ),
            Err(e) => {
                failed = true;
                println!("error: {e}");
            }
        }
    }
    if failed {
        std::process::exit(1);
    }
}
