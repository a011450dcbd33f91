//! Every file of the DRIVE Warthog dataset loads with the row and run counts of its README.
//! Skipped (with a message) when the folder is absent; set `FASTSLOW_DRIVE_DIR` to point at it.

mod common;

use fastslow_io::Log;

/// (file, rows, runs, windows file?) from the dataset README.
const FILES: [(&str, usize, usize, bool); 4] = [
    ("warthog_grass_rawlog.csv", 12_623, 22, false),
    ("warthog_asphalt_rawlog.csv", 2_022, 47, false),
    ("warthog_ice_windows.csv", 11_880, 99, true),
    ("warthog_sand_windows.csv", 11_880, 99, true),
];

#[test]
fn every_drive_file_loads() {
    let Some(dir) = common::drive_dir() else {
        println!(
            "SKIPPED: DRIVE Warthog data not found (set FASTSLOW_DRIVE_DIR or place it at ../shared/datasets/drive-warthog)"
        );
        return;
    };
    for (name, rows, runs, windows) in FILES {
        let log = Log::read(dir.join(name)).unwrap_or_else(|e| panic!("{e}"));
        let n_blocks = log.blocks().count();
        println!(
            "{name}: {} rows, {} runs, {n_blocks} blocks, dt = {:.6} s, missing: {}, labels: {:?}, extras: {:?}",
            log.len(),
            log.runs().len(),
            log.sample_period,
            log.missing,
            log.labels.keys().collect::<Vec<_>>(),
            log.extras.keys().collect::<Vec<_>>(),
        );
        assert_eq!(log.len(), rows, "{name}");
        assert_eq!(log.runs().len(), runs, "{name}");
        assert!(
            (log.sample_period - 0.05).abs() < 1e-3,
            "{name}: dt {}",
            log.sample_period
        );
        assert_eq!(log.labels["terrain"].len(), rows);
        assert!(log.labels.contains_key("source_file") && log.labels.contains_key("robot"));
        assert!(log.extras.contains_key("omega_icp") && log.extras.contains_key("calib_step"));
        // Commands and gyro are complete in every file.
        for col in ["v_cmd", "omega_cmd", "omega"] {
            assert_eq!(log.missing.get(col), 0, "{name}: {col}");
        }
        if windows {
            // Three 2 s windows of 40 samples per 6 s step; `v` is empty at each window's start.
            assert_eq!(n_blocks, 3 * runs, "{name}");
            assert!(log.blocks().all(|b| b.len() == 40), "{name}");
            assert!(
                log.missing.get("v") > 0,
                "{name}: windows files have missing v"
            );
            let usable = log
                .present_mask(&["v", "omega"])
                .unwrap()
                .iter()
                .filter(|m| **m)
                .count();
            assert_eq!(usable, rows - log.missing.get("v"));
        } else {
            assert_eq!(n_blocks, runs, "{name}");
            assert!(log.segment.is_none());
            assert_eq!(log.missing.get("v"), 0, "{name}");
        }
    }
}
